"""Two-node axial (truss / strut) elements: translational coupling only.

A truss element carries an axial force ``N = EA (L - L0) / L0`` (tension positive, engineering
strain) along its chord and nothing else; it is pinned at both ends (``uses_rotations = False``),
which is how deviators are attached to the rod when the joint is free to rotate. A rigid deviator is
a beam element instead (ask the model for a beam deviator).

Conventions (mechanics/CORE_API.md): positions ``xa, xb`` (3, n_el); end forces (12, n_el) ordered
``[f_i, m_i, f_j, m_j]`` are the internal forces the element exerts on its nodes with
``residual = f_external - f_internal``: ``f_i = -N e``, ``f_j = +N e``, ``e = (xb - xa) / L``;
the moment rows are zero.

The consistent tangent is analytic (``tangent``), so Newton needs no finite differences:
``K_jj = k_a e e^T + N / L (I - e e^T)``, ``K_ii = K_jj``, ``K_ij = K_ji = -K_jj`` with
``k_a = EA / L0``.

The chord, force, end forces and tangent come from one pass (:mod:`._axial_kernel`, compiled with
numba when available, NumPy otherwise), kept in a one-entry memo (:mod:`._memo`): a Newton iterate
asks for the end forces and then the tangent at the same state, the stages for the axial forces.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from bendact_cli.mechanics import _assembly_kernel

from . import _axial_kernel as _ak
from . import _memo

__all__ = ["Truss", "axial_end_forces", "axial_tangent", "chord"]


def chord(xa: np.ndarray, xb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chord length L (n_el,) [m] and unit vector e (3, n_el) from xa to xb."""
    d = xb - xa
    L = np.sqrt(np.einsum("in,in->n", d, d))
    return L, d / L


def axial_end_forces(N: np.ndarray, e: np.ndarray) -> np.ndarray:
    """End forces (12, n_el) of axial forces N (n_el,) [N] along unit chords e (3, n_el)."""
    f = np.zeros((12, N.shape[0]))
    f[0:3] = -N * e
    f[6:9] = N * e
    return f


def axial_tangent(k_axial: np.ndarray, N: np.ndarray, L: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Tangent (12, 12, n_el) of an axial element: material k_axial e e^T + geometric N/L (I - e e^T)."""
    n = N.shape[0]
    ee = np.einsum("in,jn->ijn", e, e)
    eye = np.eye(3)[:, :, None]
    kjj = k_axial * ee + (N / L) * (eye - ee)
    K = np.zeros((12, 12, n))
    K[0:3, 0:3] = kjj
    K[6:9, 6:9] = kjj
    K[0:3, 6:9] = -kjj
    K[6:9, 0:3] = -kjj
    return K


def _element_values(v, n: int) -> np.ndarray:
    """``np.broadcast_to(np.asarray(v, float), (n,)).copy()``: a new (n,) float array of ``v`` (a scalar or
    (n,) values); a float (n,) ndarray is copied without the broadcast (a fifth of its cost)."""
    if type(v) is np.ndarray and v.dtype == np.float64 and v.shape == (n,):
        return v.copy()
    return np.broadcast_to(np.asarray(v, float), (n,)).copy()


@dataclass(frozen=True)
class Truss:
    """Linear elastic two-node bars / struts (tension and compression).

    Parameters
    ----------
    nodes: (2, n_el) int node indices
    EA: (n_el,) or scalar axial stiffness [N]
    rest_length: (n_el,) unstressed lengths L0 [m]
    name: group name used in outputs
    """

    nodes: np.ndarray
    EA: np.ndarray
    rest_length: np.ndarray
    name: str = "truss"
    uses_rotations: bool = field(default=False, init=False)

    def __post_init__(self):
        nodes = np.asarray(self.nodes, dtype=int).reshape(2, -1)
        n = nodes.shape[1]
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "EA", _element_values(self.EA, n))
        object.__setattr__(self, "rest_length", _element_values(self.rest_length, n))
        object.__setattr__(self, "_memo", [None])

    @classmethod
    def from_positions(cls, nodes, positions: np.ndarray, EA, name: str = "truss") -> "Truss":
        """Bars unstressed in the configuration ``positions`` (3, n_nodes)."""
        nodes = np.asarray(nodes, dtype=int).reshape(2, -1)
        L, _ = chord(positions[:, nodes[0]], positions[:, nodes[1]])
        return cls(nodes, EA, L, name)

    @property
    def n_elements(self) -> int:
        return self.nodes.shape[1]

    # ------------------------------------------------------------------ kernel
    def _evaluate(self, xa, xb, want_tangent: bool):
        """(L, e, N, f, K | None) at (xa, xb) (3, m), from the memo when the state is the last one.

        A batch that is not n_el wide (tiled copies of a numerical tangent) goes through unmemoised."""
        EA, L0 = self.EA, self.rest_length
        m = xa.shape[1]
        if m != EA.shape[0]:
            reps = m // max(EA.shape[0], 1)
            EA, L0 = np.tile(EA, reps), np.tile(L0, reps)
            L, e, N, _, f, K = _ak.axial_state(xa, xb, None, EA, L0, None, 0.0, want_tangent)
            return L, e, N, f, K
        ref = (EA, L0)
        key = _memo.state_key(xa, xb)
        hit = _memo.recall(self._memo, ref, key)
        if hit is not None:
            if hit[4] is not None or not want_tangent:
                return hit
            L, e, N, f, _ = hit          # NumPy path: the end forces were asked first, the tangent now
            K = _ak.tangent_numpy(L, e, N, None, None, EA, L0, 0.0)
            return _memo.store(self._memo, ref, key, (L, e, N, f, K))
        fn = _ak.kernel()
        L, e, N, _, f, K = _ak.axial_state(xa, xb, None, EA, L0, None, 0.0, want_tangent or fn is not None, fn)
        return _memo.store(self._memo, ref, key, (L, e, N, f, K))

    def _assembly_args(self):
        """The data of the compiled assembly pass (``_axial_kernel._assemble``, the loop of
        :meth:`end_forces` / :meth:`tangent`): all bars, (mode 0, EA, L0, T 0, slack fraction 0)."""
        modes, T = _ak.bar_data(self.EA.shape[0])
        return modes, self.EA, self.rest_length, T, 0.0

    def axial_force(self, xa, xb, Ra=None, Rb=None) -> np.ndarray:
        """Axial force N (n_el,) [N], tension positive."""
        return self._evaluate(xa, xb, False)[2].copy()

    def end_forces(self, xa, xb, Ra=None, Rb=None) -> np.ndarray:
        return self._evaluate(xa, xb, False)[3]

    def tangent(self, xa, xb, Ra=None, Rb=None) -> np.ndarray:
        return self._evaluate(xa, xb, True)[4]

    def nodal_stiffness(self) -> np.ndarray:
        k = np.zeros((12, self.n_elements))
        k[0:3] = self.EA / self.rest_length
        k[6:9] = self.EA / self.rest_length
        return k

    def energy(self, xa, xb, Ra=None, Rb=None) -> np.ndarray:
        L = self._evaluate(xa, xb, False)[0]
        return 0.5 * self.EA * (L - self.rest_length) ** 2 / self.rest_length

    def subset(self, mask) -> "Truss":
        """The elements selected by a boolean mask / index array."""
        return replace(self, nodes=self.nodes[:, mask], EA=self.EA[mask], rest_length=self.rest_length[mask])


_assembly_kernel.register(Truss, _assembly_kernel.AXIAL, Truss._assembly_args)
