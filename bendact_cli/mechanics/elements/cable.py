"""Tension-only cable elements with an activation (prescribed-force) mode.

Each element is in one of two modes:

- **force mode** (``prescribed_force[e]`` finite, the activation stage): the cable pulls with a
  constant tension T [N] whatever its length; its tangent is the geometric stiffness
  ``T / L (I - e e^T)`` only (the cable is a jack).
- **length mode** (``rest_length[e]`` finite): an elastic tension-only bar,
  ``N = max(EA (L - L0) / L0, 0)``; a cable shorter than its unstressed length is *slack*
  (zero force, reported by :meth:`Cable.is_slack`).

:meth:`Cable.lock` turns force-mode elements into length-mode elements that keep the length reached:
``L0 = L / (1 + T / EA)``, so the force is continuous (``N = T``) across the lock. A cable can also be
created directly from an unstressed (cut) length.

End-force conventions as in :mod:`bendact_cli.mechanics.elements.truss` (12, n_el), moment rows zero,
``uses_rotations = False``. The tangent is analytic; for a slack cable it is the material stiffness
scaled by ``slack_tangent_fraction`` (default 1e-6) — the *forces* of a slack cable are exactly zero,
the small tangent only keeps Newton's matrix regular when a deviator tip hangs on slack cables.

Chord, tension, end forces and tangent come from one pass (:mod:`._axial_kernel`: a jack is mode
JACK, a length-mode cable TIE; compiled with numba when available), kept in a one-entry memo
(:mod:`._memo`) for the tangent / axial force that follow the end forces at the same state.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace

import numpy as np

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import _assembly_kernel

from . import _axial_kernel as _ak
from . import _memo
from .truss import _element_values, axial_end_forces, chord

__all__ = ["Cable"]


@dataclass(frozen=True)
class Cable:
    """Cable group.

    Parameters
    ----------
    nodes: (2, n_el) int node indices
    EA: (n_el,) axial stiffness [N]
    prescribed_force: (n_el,) activation tension [N] (NaN for length-mode elements)
    rest_length: (n_el,) unstressed length [m] (NaN for force-mode elements)
    breaking_force: (n_el,) breaking strength [N] (for checks; NaN if unknown)
    name: group name
    slack_tangent_fraction: see module docstring
    """

    nodes: np.ndarray
    EA: np.ndarray
    prescribed_force: np.ndarray
    rest_length: np.ndarray
    breaking_force: np.ndarray | float = float("nan")
    name: str = "cables"
    slack_tangent_fraction: float = 1e-6
    uses_rotations: bool = field(default=False, init=False)

    def __post_init__(self):
        nodes = np.asarray(self.nodes, dtype=int).reshape(2, -1)
        n = nodes.shape[1]
        object.__setattr__(self, "nodes", nodes)
        for name in ("EA", "prescribed_force", "rest_length", "breaking_force"):
            object.__setattr__(self, name, _element_values(getattr(self, name), n))
        # (the checks as masks over all elements, with ndarray methods: the same tests as on the selected
        # elements, without the gathers and np.any's dispatch; comparisons with NaN are False)
        pf, L0 = self.prescribed_force, self.rest_length
        force_mode = np.isfinite(pf)
        length_mode = np.isfinite(L0)
        clash = force_mode == length_mode
        if clash.any():
            bad = int(np.flatnonzero(clash)[0])
            raise DesignError("each cable needs exactly one of a prescribed force or an unstressed length",
                              key=f"{self.name}[{bad}]")
        if (force_mode & (pf < 0.0)).any():
            bad = int(np.flatnonzero(force_mode & (pf < 0))[0])
            raise DesignError(f"a cable cannot push: prescribed force {pf[bad]:.6g} N < 0",
                              key=f"{self.name}[{bad}]")
        if (length_mode & (L0 <= 0.0)).any() or (self.EA <= 0.0).any():
            raise DesignError("cable EA and unstressed lengths must be positive", key=self.name)
        object.__setattr__(self, "_memo", [None])
        object.__setattr__(self, "_modes", [None])

    # ------------------------------------------------------------------ construction
    @classmethod
    def activated(cls, nodes, EA, force, breaking_force=float("nan"), name="cables") -> "Cable":
        """Cables in force mode with tensions ``force`` (n_el,) [N]."""
        nodes = np.asarray(nodes, dtype=int).reshape(2, -1)
        n = nodes.shape[1]
        return cls(nodes, EA, np.broadcast_to(np.asarray(force, float), (n,)), np.full(n, np.nan),
                   breaking_force, name)

    @classmethod
    def _jacks_at_zero(cls, nodes: np.ndarray, EA, breaking_force=float("nan"), name="cables") -> "Cable":
        """``Cable.activated(nodes, EA, 0.0, breaking_force, name)`` for a builder that made ``nodes`` an int
        (2, n_el) array of distinct existing nodes and checked EA (scalar or (n_el,)) positive and finite: the
        same fields without the checks of ``__post_init__`` (every element a jack at +0 N: none can fail
        them). tests/unit/test_stage_setup_vouched.py compares it with the checked constructor."""
        n = nodes.shape[1]
        new = object.__new__(cls)
        stf = cls.__dataclass_fields__["slack_tangent_fraction"].default
        new.__dict__.update(nodes=nodes, EA=_element_values(EA, n), prescribed_force=np.zeros(n),
                            rest_length=np.full(n, np.nan), breaking_force=_element_values(breaking_force, n),
                            name=name, slack_tangent_fraction=stf, _memo=[None], _modes=[None])
        return new

    @classmethod
    def cut(cls, nodes, EA, rest_length, breaking_force=float("nan"), name="cables") -> "Cable":
        """Cables in length mode with unstressed (cut) lengths ``rest_length`` (n_el,) [m]."""
        nodes = np.asarray(nodes, dtype=int).reshape(2, -1)
        n = nodes.shape[1]
        return cls(nodes, EA, np.full(n, np.nan), np.broadcast_to(np.asarray(rest_length, float), (n,)),
                   breaking_force, name)

    @property
    def n_elements(self) -> int:
        return self.nodes.shape[1]

    @property
    def force_mode(self) -> np.ndarray:
        """(n_el,) bool: element is in activation (prescribed force) mode."""
        return np.isfinite(self.prescribed_force)

    def with_forces(self, force) -> "Cable":
        """Same cables with new prescribed forces for the force-mode elements (array (n_el,) or scalar).

        Not validated (cheap, used inside Newton iterations, where an iterate may be negative);
        check the final forces with :meth:`validated`."""
        force = np.broadcast_to(np.asarray(force, float), (self.n_elements,))
        new = copy.copy(self)
        object.__setattr__(new, "prescribed_force", np.where(self.force_mode, force, np.nan))
        object.__setattr__(new, "_memo", [None])
        object.__setattr__(new, "_modes", [None])
        return new

    def validated(self) -> "Cable":
        """A copy checked like a newly built group (no negative prescribed force, ...)."""
        return replace(self)

    def lock(self, xa, xb) -> "Cable":
        """Lock every force-mode element at its current length: L0 = L / (1 + T / EA).

        The locked copy is not validated again when its unstressed lengths are finite and positive: the
        rest of the group (EA > 0, the nodes, the breaking forces) was validated when this one was made,
        and all elements are then in length mode (the only other checks); otherwise the checked
        constructor runs and names the element (e.g. a zero-length cable)."""
        L, _ = chord(xa, xb)
        fm = self.force_mode
        L0 = np.where(fm, L / (1.0 + np.where(fm, self.prescribed_force, 0.0) / self.EA), self.rest_length)
        pf = np.full(self.n_elements, np.nan)
        if not (np.isfinite(L0).all() and (L0 > 0.0).all()):
            return replace(self, prescribed_force=pf, rest_length=L0)
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.__dict__.update(prescribed_force=pf, rest_length=L0, _memo=[None], _modes=[None])
        return new

    def subset(self, mask) -> "Cable":
        """The elements selected by a boolean mask / index array."""
        return replace(self, nodes=self.nodes[:, mask], EA=self.EA[mask], prescribed_force=self.prescribed_force[mask],
                       rest_length=self.rest_length[mask], breaking_force=self.breaking_force[mask])

    # ------------------------------------------------------------------ kernel
    def _reference(self):
        return (self.EA, self.prescribed_force, self.rest_length, self.slack_tangent_fraction)

    def _kernel_data(self, ref):
        """(mode (n_el,) int64: JACK / TIE, L0 with 1 for jacks, T with 0 for cut cables), kept
        while the reference arrays are the same objects."""
        hit = _memo.recall(self._modes, ref, ())
        if hit is None:
            pf = self.prescribed_force
            fm = np.isfinite(pf)
            n = fm.shape[0]
            if fm.all():
                # all jacks (an activation: a new group at every Newton iterate): the modes and L0 = 1 of
                # this size kept (the same values np.where makes), T = the forces (np.where's copy of them)
                uniform = _uniform_modes(n)
                hit = (uniform[0], uniform[1], pf.copy())
            elif not fm.any():
                # all locked (length mode): TIE and T = 0 kept, L0 the unstressed lengths (copied)
                uniform = _uniform_modes(n)
                hit = (uniform[2], self.rest_length.copy(), uniform[3])
            else:
                hit = (np.where(fm, _ak.JACK, _ak.TIE).astype(np.int64), np.where(fm, 1.0, self.rest_length),
                       np.where(fm, pf, 0.0))
            # kept writable (unlike _memo.store's payloads): private inputs of the compiled loops, never
            # handed out or written, and with the struts' writable arrays one compiled variant of each
            # loop serves both (a read-only array is another numba type: another compilation)
            self._modes[0] = (ref, (), hit)
        return hit

    def _evaluate(self, xa, xb, want_tangent: bool):
        """(L (n_el,), e (3, n_el), N (n_el,), taut (n_el,) bool, f (12, n_el), K (12, 12, n_el) | None)
        at (xa, xb), from the memo when the state is the last one asked for."""
        if xa.shape[1] != self.n_elements:     # tiled copies (numerical tangent of a test): no memo
            reps = xa.shape[1] // max(self.n_elements, 1)
            mode, L0, T = (np.tile(a, reps) for a in self._kernel_data(self._reference()))
            return _ak.axial_state(xa, xb, mode, np.tile(self.EA, reps), L0, T, self.slack_tangent_fraction,
                                   want_tangent)
        ref = self._reference()
        key = _memo.state_key(xa, xb)
        hit = _memo.recall(self._memo, ref, key)
        if hit is not None and (hit[5] is not None or not want_tangent):
            return hit
        mode, L0, T = self._kernel_data(ref)
        if hit is not None:
            L, e, N, taut, f, _ = hit     # NumPy path: the end forces were asked first, the tangent now
            K = _ak.tangent_numpy(L, e, N, taut, mode, self.EA, L0, self.slack_tangent_fraction)
            return _memo.store(self._memo, ref, key, (L, e, N, taut, f, K))
        fn = _ak.kernel()
        out = _ak.axial_state(xa, xb, mode, self.EA, L0, T, self.slack_tangent_fraction,
                              want_tangent or fn is not None, fn)
        return _memo.store(self._memo, ref, key, out)

    def _assembly_args(self):
        """The data of the compiled assembly pass (``_axial_kernel._assemble``, the loop of
        :meth:`end_forces` / :meth:`tangent`): (mode JACK / TIE, EA, L0 (1 for jacks), T (0 for cut
        cables), slack tangent fraction)."""
        mode, L0, T = self._kernel_data(self._reference())
        return mode, self.EA, L0, T, float(self.slack_tangent_fraction)

    def _state(self, xa, xb):
        """(L, e, N, L0 (1 for jacks), taut) at (xa, xb)."""
        L, e, N, taut, _, _ = self._evaluate(xa, xb, False)
        return L, e, N, self._kernel_data(self._reference())[1], taut

    def axial_force(self, xa, xb, Ra=None, Rb=None) -> np.ndarray:
        """Cable tension N (n_el,) [N] (>= 0)."""
        return self._evaluate(xa, xb, False)[2].copy()

    def is_slack(self, xa, xb, Ra=None, Rb=None) -> np.ndarray:
        """(n_el,) bool: a length-mode cable shorter than (or exactly at) its unstressed length."""
        return ~self.force_mode & ~self._evaluate(xa, xb, False)[3]

    def end_forces(self, xa, xb, Ra=None, Rb=None) -> np.ndarray:
        return self._evaluate(xa, xb, False)[4]

    def tangent(self, xa, xb, Ra=None, Rb=None) -> np.ndarray:
        """Analytic tangent (12, 12, n_el): material ``k_a e e^T`` (k_a = EA / L0 taut, the slack
        fraction of it slack, 0 for jacks) + geometric ``N / L (I - e e^T)``."""
        return self._evaluate(xa, xb, True)[5]

    def force_sensitivity(self, xa, xb, Ra=None, Rb=None) -> np.ndarray:
        """d(end forces)/d(prescribed force) (12, n_el): unit-force end forces of force-mode elements."""
        e = self._evaluate(xa, xb, False)[1]
        return axial_end_forces(self.force_mode.astype(float), e)

    def nodal_stiffness(self) -> np.ndarray:
        k = np.zeros((12, self.n_elements))
        L0 = np.where(self.force_mode, np.nan, self.rest_length)
        kk = np.where(np.isfinite(L0), self.EA / np.where(np.isfinite(L0), L0, 1.0), 0.0)
        k[0:3] = kk
        k[6:9] = kk
        return k

    def energy(self, xa, xb, Ra=None, Rb=None) -> np.ndarray:
        """Strain energy (n_el,) [J]: 0.5 N^2 L0 / EA (force mode: the energy of the elastic stretch a
        cable of stiffness EA would store at tension T, i.e. 0.5 T^2 L / EA)."""
        L, e, N, L0, taut = self._state(xa, xb)
        return 0.5 * N**2 * np.where(self.force_mode, L, L0) / self.EA

    def utilisation(self, xa, xb) -> np.ndarray:
        """N / breaking force (n_el,) [-] (NaN where the breaking force is unknown)."""
        return self.axial_force(xa, xb) / self.breaking_force


#: n_el -> (JACK modes (n_el,) int64, ones (n_el,), TIE modes, zeros): the kernel data of cables all in one
#: mode (:meth:`Cable._kernel_data`), shared by every such cable of that size — writable but never written
#: (private inputs of the compiled loops: a read-only array would be another numba type)
_UNIFORM: dict = {}


def _uniform_modes(n: int) -> tuple:
    hit = _UNIFORM.get(n)
    if hit is None:
        if len(_UNIFORM) >= 64:
            _UNIFORM.pop(next(iter(_UNIFORM)), None)
        hit = _UNIFORM[n] = (np.full(n, _ak.JACK, np.int64), np.ones(n), np.full(n, _ak.TIE, np.int64), np.zeros(n))
    return hit


_assembly_kernel.register(Cable, _assembly_kernel.AXIAL, Cable._assembly_args)
