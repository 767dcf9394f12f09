"""Planar bending-active tied arch: rod + n deviators + cables; activation and load cases (thesis ch. 5-6).

The structure (a :class:`~bendact_cli.mechanics.structure.Structure`, held in its plane)
--------------------------------------------------------------------------------------
* The rod (length ``L``) lies initially straight on the x axis from (0, 0) to (L, 0), frames
  a1 = e_x, a2 = e_y, a3 = e_z, so in-plane bending is about a3 (``EI3 = EI``, ``GA2 = GA``).
  It is meshed with break points at the rod ends, the deviators and the quarter / midspan points
  (the deflection stations), with ``elements_per_segment`` elements per deviator spacing
  (member "rod", the core's Reissner-Simo element).
* Deviator k (arc-length position ``s_k``, length ``h_k``) is a strut from the rod node at ``s_k``
  to a tip node at (s_k, -h_k): a pinned truss (translational coupling only; default) or, with
  ``deviator_joint="rigid"``, a beam element rigidly connected to the rod (member "deviators").
* Cables run rod end -> tip 1 -> ... -> tip n -> other rod end (n + 1 cables, member "cables").
  Cable c belongs to the symmetric *family* ``min(c, n - c)``: family 0 are the outer cables
  (force ``T0``), family 1 the next ones (``T1``), ...; or every cable is its own family.
* Supports: pin at the first rod end (ux, uy), roller at the other (uy), or as given. The
  structure is held planar (uz, wx, wy held everywhere), so each rod node has 3 unknowns and each
  pinned tip 2.

The analysis is a list of stages run by the staged engine (:func:`bendact_cli.mechanics.stages.run_stages`,
one bordered Newton, :func:`bendact_cli.mechanics.solvers.bordered.solve_path`); this module only
generates the structure and the stages (:func:`tied_arch_stages`) and reads the stage states.

Activation (stages "activation" and "rise_to_span")
---------------------------------------------------
The cables are jacks (force mode) ramped from zero to the family forces. Either every family force
is given, or ``perpendicular=True`` solves the inner family forces (bordered unknowns) so that the
deviators stay perpendicular to the rod (:class:`~bendact_cli.mechanics.solvers.bordered.Perpendicular`:
the rod director a1 at the deviator node orthogonal to the deviator; the mean over each mirror pair, so
the layout must be symmetric, unless one force per cable is given). With a ``rise_to_span`` target the
stage "rise_to_span" then moves f/a from the value reached to the requested one (at most 0.06 per
step: one branch), with T0 unknown as well. With the default supports, no designed ``initial_shape`` and
f/a <= 0.3, the two are one stage "activation" instead: the f/a target and the perpendicular deviators at
once (T0 and the inner family forces unknown), solved at full force from the rod on a half sine of the
target f/a (:func:`_sine_start`) — the same equilibrium in a third of the iterations (benchmarks/RESULTS.md,
"tied arch activation start").

Erection (stage "erected")
--------------------------
The jacks are locked at the length reached (``L0 = L / (1 + T / EA)``) and
``TiedArchParams.added_members`` (struts / bracing cables between two existing nodes, thesis ch. 7) are
added, stress free in the activated geometry (unstressed length = current distance between their end
nodes): members "added_struts" and "added_cables".

Load cases (one stage each, all from "erected")
-----------------------------------------------
Nodal loads (from :mod:`bendact_cli.design.loads`) are ramped from zero on the erected state; cables
are tension-only elastic members (slack reported). A load case may remove cables
(``LoadCaseDef.removed_cables``: the engine releases their forces gradually). Load cases are watched
for limit points and bifurcations (the engine's stability watch): past one, the case is not converged.

Lean entry point for sweeps / GA: :func:`analyse_tied_arch`.
"""

from __future__ import annotations

import functools
import math
import re
import time
from contextlib import nullcontext
from dataclasses import dataclass, field, replace

import numpy as np

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.model import BeamSection, Model
from bendact_cli.mechanics.solvers.bordered import Combination, Perpendicular, RiseToSpan
from bendact_cli.mechanics.solvers.newton import FD_STEP
from bendact_cli.mechanics.stages import AddMember, Jack, Stage, StageState, Target, Unknown, run_stages
from bendact_cli.mechanics.elements import _axial_kernel, _rod_kernel
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.elements.truss import Truss
from bendact_cli.mechanics.structure import Member, Structure, member_axial_force

__all__ = [
    "TiedArchParams",
    "TiedArchModel",
    "ArchState",
    "TiedArchResult",
    "LoadCase",
    "build_tied_arch",
    "tied_arch_stages",
    "activation_stages",
    "erection_stage",
    "load_case_stage",
    "state_of",
    "activate",
    "analyse_load_case",
    "analyse_tied_arch",
    "NewtonOptions",
    "AddedMember",
    "insert_members",
]

STATUS_OK = 0
STATUS_INFEASIBLE = 2  # bad / impossible input (DesignError)
STATUS_NOT_CONVERGED = 3


# ====================================================================== BLAS threads
_BLAS_CONTROLLER = None
_BLAS_LIBRARIES: tuple = ()


def _blas_limit():
    """A context that runs BLAS / LAPACK on one thread (threadpoolctl), or a no-op if it cannot.

    Why: a Newton step solves a small dense system (10^2-10^3 unknowns); a multi-threaded OpenBLAS only
    adds synchronisation to it (1.2x slower on a quiet 2-core machine, up to 22x when the other core is
    busy: its threads spin waiting for a core; benchmarks/bench_verify.py). The limit is scoped to the
    engine call and restored afterwards, so the caller's own BLAS settings are untouched. It is process
    wide while active (threadpoolctl changes the libraries' global thread count)."""
    global _BLAS_CONTROLLER, _BLAS_LIBRARIES
    try:
        if _BLAS_CONTROLLER is None:
            import scipy.linalg  # noqa: F401 - load scipy's own OpenBLAS before the libraries are listed
            from threadpoolctl import ThreadpoolController

            _BLAS_CONTROLLER = ThreadpoolController()  # ~10 ms once; each limit then costs ~0.02-0.04 ms
            _BLAS_LIBRARIES = tuple(_BLAS_CONTROLLER.select(user_api="blas").lib_controllers)
        if all(lib.num_threads == 1 for lib in _BLAS_LIBRARIES):
            # already one thread (OPENBLAS_NUM_THREADS=1, a worker limited by its pool, an enclosing
            # limit): setting 1 and restoring 1 would change nothing (~2 us to ask instead of ~20 us)
            return nullcontext()
        return _BLAS_CONTROLLER.limit(limits=1, user_api="blas")
    except Exception:  # noqa: BLE001 - without thread control the engine is only slower
        return nullcontext()


def _single_threaded_blas(func):
    """Decorator: run ``func`` under :func:`_blas_limit`."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with _blas_limit():
            return func(*args, **kwargs)

    return wrapper


# ====================================================================== parameters
@dataclass(frozen=True)
class AddedMember:
    """A member inserted after activation, stress-free in the activated geometry.

    ``start`` / ``end``: an arc length s [m] on the rod (a rod node is put there), ``"tip:k"``
    (deviator tip k) or ``"support:k"`` (the node of ``TiedArchParams.supports[k]``);
    ``kind``: "strut" (linear truss, tension and compression) or "cable" (tension only, slack reported);
    ``EA`` [N] axial stiffness; ``name`` used in outputs. Resistances [N] for the limit-state checks
    (NaN: not checked): ``breaking_force`` of a cable; ``compression_resistance`` (e.g. the buckling
    resistance N_b,Rd) and ``tension_resistance`` of a strut.
    """

    start: float | str
    end: float | str
    EA: float
    kind: str = "strut"
    name: str = ""
    breaking_force: float = float("nan")
    compression_resistance: float = float("nan")
    tension_resistance: float = float("nan")


@dataclass(frozen=True)
class TiedArchParams:
    """Parameters of a planar n-deviator tied arch (SI units).

    Attributes
    ----------
    rod_length: developed rod length L [m]
    EI: in-plane bending stiffness [N m^2]; EA: axial [N]; GA: shear stiffness [N]
    deviator_positions: arc-length positions s_k along the rod (n,) [m], strictly inside (0, L)
    deviator_lengths: lengths h_k (n,) [m]
    cable_EA: axial stiffness of the cables, scalar or per cable (n + 1,) [N]
    cable_breaking_force: breaking strength [N] (scalar or per cable; NaN if unknown)
    deviator_EA: strut axial stiffness [N] (default 1000 EA: practically rigid, as the thesis assumes)
    deviator_joint: "pinned" (truss) or "rigid" (beam element, bending stiffness ``deviator_EI``)
    deviator_EI: bending stiffness of rigid deviators [N m^2] (default 1000 EI)
    elements_per_segment: rod elements per deviator spacing (mesh density)
    cable_forces: family forces (T0, T1, ...) [N] (ceil((n+1)/2) values, or n + 1 per-cable values).
        With ``perpendicular`` the inner ones are initial guesses; with ``rise_to_span`` T0 is one.
    perpendicular: solve the inner family forces for deviators perpendicular to the rod
    rise_to_span: target f / a (solve T0), or None
    rod_mass_per_length: [kg/m] (self-weight load cases only)
    initial_shape: optional start of the activation Newton solve, e.g. an archgen design:
        ``(s (m,), x (m,), y (m,), theta (m,), tips (2, n))`` rod polyline by arc length with the
        counter-clockwise tangent angle [rad] and the deviator tip positions [m]. The activation is then
        solved at full force from this shape (the flat shape stays the stress-free reference), which
        selects the equilibrium near the given design (pinned deviators admit several).
    supports: ((kind, where), ...) with kind "pin" (ux, uy held) or "roller" (uy held, a vertical
        support) and where an arc length s [m] on the rod (a node is put there) or "tip:k" (deviator
        tip k); default pin at s = 0 and roller at s = L. The structure must not be a mechanism.
    added_members: (AddedMember, ...) inserted after activation (stress-free in the activated state)
        and active in every load case (members added between stages).
    """

    rod_length: float
    EI: float
    EA: float
    GA: float
    deviator_positions: tuple
    deviator_lengths: tuple
    cable_EA: float | tuple
    cable_forces: tuple
    cable_breaking_force: float | tuple = float("nan")
    deviator_EA: float | None = None
    deviator_joint: str = "pinned"
    deviator_EI: float | None = None
    elements_per_segment: int = 8
    perpendicular: bool = True
    rise_to_span: float | None = None
    rod_mass_per_length: float = 0.0
    initial_shape: tuple | None = None
    supports: tuple = (("pin", 0.0), ("roller", None))
    added_members: tuple = ()

    def __post_init__(self):
        if self.supports and self.supports[-1][1] is None:  # default: roller at the far rod end
            sup = tuple(self.supports[:-1]) + ((self.supports[-1][0], float(self.rod_length)),)
            object.__setattr__(self, "supports", sup)

    @property
    def n_deviators(self) -> int:
        return len(self.deviator_positions)

    @property
    def n_families(self) -> int:
        """Symmetric cable families: ceil((n + 1) / 2)."""
        return (self.n_deviators + 2) // 2

    @property
    def per_cable(self) -> bool:
        """True when ``cable_forces`` gives one force per cable (every cable its own family)."""
        n = self.n_deviators
        return len(self.cable_forces) == n + 1 and n + 1 != self.n_families


@dataclass(frozen=True)
class NewtonOptions:
    """Controls of the staged engine's Newton (:func:`~bendact_cli.mechanics.solvers.bordered.solve_path`),
    mapped onto the stage options: relative residual ``tol`` (the engine's measure: max out-of-balance
    force, moments over the mean element length, relative to the largest load or element end force, with
    a rounding floor), ``constraint_tol`` the targets' tolerance (``target_tol``: deviator cosines, f/a);
    ``max_iterations`` per step; the first step is ``initial_step`` of the stage's path (1.0 = try all at
    once), steps are halved on failure down to ``min_step`` and grown by ``growth`` after an easy step.
    ``stability``: load cases are watched for critical points (:mod:`bendact_cli.mechanics.solvers.stability`;
    stage option ``stability="auto"``, else "off"): a step whose converged tangent changed its inertia or
    that jumped to another branch is refused, and a limit point / bifurcation is bracketed to
    ``critical_rtol`` (relative) and reported as non-convergence; the activation and erection stages
    are not watched. ``stall_tol`` and ``fd_step`` are kept for callers of the former private engine and
    are not used (the engine's rounding floor ends a stalled solve; the rod tangent is analytic)."""

    tol: float = 1e-8
    constraint_tol: float = 1e-10
    stall_tol: float = 1e-6
    max_iterations: int = 25
    initial_step: float = 1.0
    min_step: float = 1.0 / 256
    growth: float = 2.0
    fd_step: float = FD_STEP   # not used (see above)
    stability: bool = True     # watch load cases for limit points / bifurcations (stop there, exit 3)
    critical_rtol: float = 1e-3   # relative bracket width of a located critical load factor

    def stage_options(self, watched: bool) -> dict:
        """The options of one stage (``watched``: a load case, with the stability watch if ``stability``)."""
        return {"tol": self.tol, "target_tol": self.constraint_tol, "max_iterations": self.max_iterations,
                "initial_step": self.initial_step, "min_step": self.min_step, "growth": self.growth,
                "stability": "auto" if (watched and self.stability) else "off",
                "critical_rtol": self.critical_rtol}


@dataclass(frozen=True)
class LoadCase:
    """A load case: nodal loads (6, n_nodes) [N, N m] applied on the activated state.

    ``kind`` is a free tag ("sls", "uls", ...), ``pattern`` e.g. "symmetric", "half_span"."""

    name: str
    nodal_loads: np.ndarray
    kind: str = "sls"
    pattern: str = ""
    description: str = ""


# ====================================================================== structure
@dataclass(eq=False)
class TiedArchModel:
    """The arch's structure and its index maps.

    ``structure``: the :class:`~bendact_cli.mechanics.structure.Structure` (members "rod",
    "deviators", "cables" and, after erection, "added_struts" / "added_cables"; its positions and
    frames are the state it describes: flat from :func:`build_tied_arch`, activated in
    ``TiedArchResult.arch``); ``model`` the core Model of that state (the members' groups in that
    order: ``beam_index`` 0, ``deviator_index`` 1, ``cable_index`` 2, the added struts / cables next).
    rod_nodes (n_rod,), tip_nodes (n,), rod_s (n_rod,) arc-length of the rod nodes [m],
    deviator_rod_nodes (n,), cable_family (n + 1,), mid_node, quarter_nodes (2,), support_nodes
    (n_supports,); ``added_strut_ids`` / ``added_cable_ids``: for the elements of the added members,
    their positions in ``params.added_members``.
    """

    params: TiedArchParams
    structure: Structure
    rod_nodes: np.ndarray
    rod_s: np.ndarray
    tip_nodes: np.ndarray
    deviator_rod_nodes: np.ndarray
    cable_family: np.ndarray
    mid_node: int
    quarter_nodes: np.ndarray
    support_nodes: np.ndarray
    beam_index: int = 0
    deviator_index: int = 1
    cable_index: int = 2
    added_strut_index: int | None = None  # group of the added struts in ``model`` (after erection)
    added_cable_index: int | None = None  # group of the added cables
    added_strut_ids: np.ndarray | None = None  # positions in params.added_members
    added_cable_ids: np.ndarray | None = None

    @functools.cached_property
    def model(self) -> Model:
        return self.structure.model()

    @property
    def cables(self):
        return self.structure.member("cables").group

    @property
    def beam(self):
        return self.structure.member("rod").group

    @property
    def deviators(self):
        return self.structure.member("deviators").group

    def station_nodes(self) -> dict:
        """Rod nodes of the deflection stations {"quarter_left", "midspan", "quarter_right"}."""
        return {"quarter_left": int(self.quarter_nodes[0]), "midspan": int(self.mid_node),
                "quarter_right": int(self.quarter_nodes[1])}

    def with_structure(self, structure: Structure) -> "TiedArchModel":
        """The same arch in another state / stage (the added members' group indices from its members)."""
        names = [m.name for m in structure.members if m.n_elements]
        idx = {k: names.index(k) if k in names else None for k in ("added_struts", "added_cables")}
        # (dataclasses.replace of this plain dataclass without __post_init__: its fields copied, these three
        # changed, the cached ``model`` of the other structure dropped)
        new = object.__new__(TiedArchModel)
        d = new.__dict__
        d.update(self.__dict__)
        d.pop("model", None)
        d.update(structure=structure, added_strut_index=idx["added_struts"], added_cable_index=idx["added_cables"])
        return new


def _allclose(a: np.ndarray, b: np.ndarray, rtol: float, atol: float) -> bool:
    """``np.allclose(a, b, rtol, atol)`` of float arrays with finite tolerances: its formula
    (|a - b| <= atol + rtol |b| where b is finite, or a == b), without its argument handling (a tenth
    of an arch's validation); other tolerances go to np.allclose (its warning)."""
    if not (np.isfinite(rtol) and np.isfinite(atol)):
        return bool(np.allclose(a, b, rtol=rtol, atol=atol))
    with np.errstate(invalid="ignore"):
        return bool(((np.abs(a - b) <= atol + rtol * np.abs(b)) & np.isfinite(b) | (a == b)).all())


def _validate(p: TiedArchParams):
    L = float(p.rod_length)
    if not L > 0:
        raise DesignError("rod length must be positive", key="rod.length")
    for name in ("EI", "EA", "GA"):
        v = getattr(p, name)
        if not (np.isfinite(v) and v > 0):
            raise DesignError(f"rod {name} must be positive, got {v!r}", key=f"rod.{name}")
    s = np.asarray(p.deviator_positions, float)
    h = np.asarray(p.deviator_lengths, float)
    if s.ndim != 1 or s.size < 1 or h.shape != s.shape:
        raise DesignError("give one length per deviator position (at least one deviator)", key="deviators")
    # (the few positions and lengths as Python floats: the same IEEE comparisons and differences as the array
    # expressions, without a ufunc call each; NaN compares False everywhere: the finiteness test first, or a
    # NaN position passes every bound)
    sl, hl = s.tolist(), h.tolist()
    if not all(math.isfinite(v) and 0 < v < L for v in sl):
        raise DesignError(f"deviator positions must lie strictly inside the rod (0, {L:g}) m", key="deviators.positions")
    gap = 1e-9 * L
    if any(b - a <= gap for a, b in zip(sl[:-1], sl[1:])):      # np.diff
        raise DesignError("deviator positions must be strictly increasing (overlapping deviators)",
                          key="deviators.positions")
    if not all(math.isfinite(v) and 0 < v <= 2.0 * L for v in hl):
        raise DesignError("deviator lengths must be positive and not longer than twice the rod", key="deviators.lengths")
    if p.deviator_joint not in ("pinned", "rigid"):
        raise DesignError(f"deviator_joint must be 'pinned' or 'rigid', got {p.deviator_joint!r}",
                          key="deviators.joint")
    kinds = [k for k, _ in p.supports]
    if not kinds or any(k not in ("pin", "roller") for k in kinds) or "pin" not in kinds:
        raise DesignError("supports need at least one 'pin'; kinds are 'pin' or 'roller'", key="supports")
    for k, w in p.supports:
        if isinstance(w, str):
            if not (w.startswith("tip:") and w[4:].isdigit() and int(w[4:]) < s.size):
                raise DesignError(f"support position {w!r}: use an arc length or 'tip:k' with k < {s.size}",
                                  key="supports")
        elif not (0.0 <= float(w) <= L):
            raise DesignError(f"support at s = {w!r} m is not on the rod [0, {L:g}] m", key="supports")
    if int(p.elements_per_segment) < 1:
        raise DesignError("elements_per_segment must be >= 1", key="mesh.elements_per_segment")
    nf = p.n_families
    forces = np.asarray(p.cable_forces, float)
    if forces.size not in (nf, s.size + 1):
        raise DesignError(f"give {nf} cable family forces (T0, T1, ...) or {s.size + 1} per-cable forces",
                          key="activation.cable_forces")
    if not all(math.isfinite(v) and v >= 0 for v in forces.ravel().tolist()):
        raise DesignError("cable forces must be finite and >= 0 (a cable cannot push)", key="activation.cable_forces")
    if (p.perpendicular or p.rise_to_span is not None) and not p.per_cable:
        # (np.allclose's test |a - b| <= atol + rtol |b| on finite b, or a == b, element by element)
        sym_s = all(abs(a - b) <= gap + 0.0 * abs(b) and math.isfinite(b) or a == b
                    for a, b in zip(sl, [L - v for v in sl[::-1]]))
        sym_h = all(abs(a - b) <= 0.0 + 1e-12 * abs(b) and math.isfinite(b) or a == b for a, b in zip(hl, hl[::-1]))
        if not (sym_s and sym_h):
            raise DesignError(f"the deviator layout is not symmetric: give {s.size + 1} per-cable forces (initial "
                              "guesses) to solve for perpendicular deviators / a rise-to-span target", key="deviators")
    for i, m in enumerate(p.added_members):
        key = f"added_members[{i}]"
        if m.kind not in ("strut", "cable"):
            raise DesignError(f"member kind must be 'strut' or 'cable', got {m.kind!r}", key=f"{key}.kind")
        if not (np.isfinite(m.EA) and m.EA > 0):
            raise DesignError(f"member EA must be positive, got {m.EA!r}", key=f"{key}.EA")
        for end in ("start", "end"):
            _member_ref(getattr(m, end), L, s.size, len(p.supports), f"{key}.{end}")
        if m.start == m.end:
            raise DesignError("a member needs two different end nodes", key=key)
    if p.rise_to_span is not None and not (0.0 < p.rise_to_span < 0.5):
        raise DesignError(f"rise_to_span target must be in (0, 0.5), got {p.rise_to_span!r}",
                          key="activation.rise_to_span")


def _member_ref(ref, L, n_dev, n_sup, key):
    """Check a member end reference; returns ("s", s) | ("tip", k) | ("support", k)."""
    if isinstance(ref, str):
        kind, _, idx = ref.partition(":")
        limit = {"tip": n_dev, "support": n_sup}.get(kind)
        if limit is None or not idx.isdigit():
            raise DesignError(f"unknown node {ref!r}: use an arc length s [m], 'tip:k' or 'support:k'", key=key)
        if int(idx) >= limit:
            what = "deviator tip" if kind == "tip" else "support"
            raise DesignError(f"unknown node {ref!r}: there are {limit} {what}s (0..{limit - 1})", key=key)
        return kind, int(idx)
    v = float(ref)
    if not (0.0 <= v <= L):
        raise DesignError(f"member end at s = {v:g} m is not on the rod [0, {L:g}] m", key=key)
    return "s", v


def _rod_mesh(L, s_dev, n_per_seg, extra=()):
    """Rod node arc-lengths with break points at ends, deviators, quarters, midspan and ``extra``."""
    breaks = np.concatenate([[0.0, L], s_dev, [0.25 * L, 0.5 * L, 0.75 * L], np.asarray(extra, float)])
    breaks = np.unique(np.round(breaks / L, 12)) * L
    keep = np.concatenate([[True], np.diff(breaks) > 1e-6 * L])
    breaks = breaks[keep]
    spacing = np.diff(np.concatenate([[0.0], s_dev, [L]])).mean()
    # round half up with a tolerance, so that mirror-image pieces get the same number of elements
    pieces = [np.linspace(a, b, max(1, int(np.floor(n_per_seg * (b - a) / spacing + 0.5 + 1e-6))) + 1)[:-1]
              for a, b in zip(breaks[:-1], breaks[1:])]
    return np.concatenate(pieces + [[L]])


@dataclass(frozen=True, eq=False)
class _Layout:
    """The part of the flat arch that depends on its topology only (rod length, deviator positions, mesh
    density, supports, the arc lengths of added members' ends, one family per cable or not) — not on the
    deviator lengths, stiffnesses or forces: the rod mesh ``s`` (n_rod,), node indices, node names,
    the element node pairs, the held DoFs of the planar structure, the flat positions with the tips at
    y = 0 (3, n) and the identity frames (3, 3, n). Shared between analyses (:func:`_layout`): read
    only, copied where an arch keeps an array."""

    s: np.ndarray
    rest_length: np.ndarray        # np.diff(s): the rod's stress-free element lengths
    rod_idx: np.ndarray
    tip_idx: np.ndarray
    dev_rod: np.ndarray
    family: np.ndarray
    mid_node: int
    quarter_nodes: np.ndarray
    support_nodes: np.ndarray
    names: tuple
    rod_elements: np.ndarray       # (2, n_rod - 1)
    dev_elements: np.ndarray       # (2, n): rod node, tip
    cable_elements: np.ndarray     # (2, n + 1): rod end -> tips -> other rod end
    fixed: np.ndarray              # (6, n_nodes) bool: supports, then held planar (uz, wx, wy)
    x_flat: np.ndarray             # (3, n_nodes), tips at y = 0
    frames: np.ndarray             # (3, 3, n_nodes) identity
    mechanism: bool                # the supports leave a rotation about the pin


@functools.lru_cache(maxsize=32)
def _layout(L: float, s_dev: tuple, n_per_seg: int, supports: tuple, sup_s: tuple, per_cable: bool) -> _Layout:
    """The :class:`_Layout` of a validated arch (arguments: floats, tuples of floats and of (kind, where);
    cached: an optimiser or a sweep analyses many arches of one topology)."""
    sd = np.asarray(s_dev, float)
    n = sd.size
    s = _rod_mesh(L, sd, n_per_seg, list(sup_s))
    n_rod = s.size
    rod_idx = np.arange(n_rod)
    tip_idx = np.arange(n_rod, n_rod + n)

    def node_at(sv):
        return int(rod_idx[int(np.argmin(np.abs(s - sv)))])

    dev_rod = np.array([node_at(v) for v in sd], int)
    family = np.arange(n + 1) if per_cable else np.minimum(np.arange(n + 1), n - np.arange(n + 1))
    n_nodes = n_rod + n
    fixed = np.zeros((6, n_nodes), bool)
    kinds = {"pin": [], "roller": []}
    sup_order = []
    for kind, where in supports:
        node = int(tip_idx[int(where.split(":")[1])]) if isinstance(where, str) else node_at(float(where))
        kinds[kind].append(node)
        sup_order.append(node)
        fixed[[0, 1] if kind == "pin" else [1], node] = True
    fixed[[2, 3, 4], :] = True                          # held planar (Structure.planar)
    x = np.zeros((3, n_nodes))
    x[0, :n_rod] = s
    x[0, n_rod:] = sd
    pins = sorted(set(kinds["pin"]))
    xs_pin = x[0, pins]
    xs_roll = x[0, sorted(set(kinds["roller"]))]
    mechanism = bool(len(pins) < 2 and not np.any(np.abs(xs_roll - xs_pin[0]) > 1e-9 * L))
    q = [node_at(0.25 * L), node_at(0.75 * L)]
    names = tuple([f"rod.{k}" for k in range(n_rod)] + [f"tip.{k}" for k in range(n)])
    out = _Layout(s, np.diff(s), rod_idx, tip_idx, dev_rod, family, node_at(0.5 * L), np.array(q),
                  np.array(sup_order, int), names, np.vstack([rod_idx[:-1], rod_idx[1:]]), np.vstack([dev_rod, tip_idx]),
                  np.vstack([np.concatenate([[rod_idx[0]], tip_idx]), np.concatenate([tip_idx, [rod_idx[-1]]])]),
                  fixed, x, np.repeat(np.eye(3)[:, :, None], n_nodes, axis=2), mechanism)
    for v in vars(out).values():
        if isinstance(v, np.ndarray):
            v.flags.writeable = False     # shared between analyses
    return out


def build_tied_arch(p: TiedArchParams) -> TiedArchModel:
    """The flat (unstressed) tied arch: its Structure (held planar; the cables are jacks at zero force,
    which the activation stage ramps up) and index maps. Raises DesignError naming the key for bad input.

    Nodes: the rod nodes (names "rod.k") at the arc lengths of the mesh, then the deviator tips ("tip.k").
    The topology-only part (mesh, indices, held DoFs) comes from :func:`_layout` (cached per topology);
    the members are made here, in the order rod, deviators, cables."""
    _validate(p)
    L = float(p.rod_length)
    h = np.asarray(p.deviator_lengths, float)
    sup_s = [float(w) for _, w in p.supports if not isinstance(w, str)]
    sup_s += [float(v) for m in p.added_members for v in (m.start, m.end) if not isinstance(v, str)]
    lay = _layout(L, tuple(float(v) for v in np.asarray(p.deviator_positions, float)), int(p.elements_per_segment),
                  tuple((k, w if isinstance(w, str) else float(w)) for k, w in p.supports), tuple(sup_s),
                  bool(p.per_cable))
    n = lay.tip_idx.size
    x = lay.x_flat.copy()
    x[1, lay.tip_idx] = -h                  # tips at (s_k, -h_k)
    frames = lay.frames.copy()              # a1 = e_x, a2 = e_y, a3 = e_z (identity): in-plane bending about a3
    EI, EA, GA = float(p.EI), float(p.EA), float(p.GA)
    rod_sec = BeamSection(EA=EA, GA2=GA, GA3=GA, GJ=EI / 1.3, EI2=EI, EI3=EI,
                          mass_per_length=float(p.rod_mass_per_length))
    # stress free as placed: straight along e_x with identity frames, so L0 = the element lengths, K0 = 0 and
    # Γ0 = e1 exactly (what BeamGEM.stress_free computes, without its relative-rotation logarithms)
    members = [Member("rod", "rod", BeamGEM(lay.rod_elements.copy(), rod_sec, lay.rest_length, name="rod"))]
    dev_EA = float(p.deviator_EA) if p.deviator_EA is not None else 1e3 * EA
    dev_nodes = lay.dev_elements.copy()
    if p.deviator_joint == "rigid":
        dEI = float(p.deviator_EI) if p.deviator_EI is not None else 1e3 * EI
        # a stiff beam element, stress free in the flat configuration: rigidly joined to the rod node
        g = BeamGEM.stress_free(dev_nodes, BeamSection(EA=dev_EA, GA2=dev_EA, GA3=dev_EA, GJ=dEI, EI2=dEI, EI3=dEI),
                                x, frames, name="deviators")
        members.append(Member("deviators", "rod", g))
    else:
        members.append(Member("deviators", "strut", Truss.from_positions(dev_nodes, x, EA=dev_EA, name="deviators")))
    cab_EA = p.cable_EA
    if type(cab_EA) is float:      # (one EA, the usual case: checked as a number, broadcast by the Cable)
        if not (cab_EA > 0 and cab_EA < np.inf):
            raise DesignError("cable EA must be positive", key="cables.EA")
    else:
        cab_EA = np.broadcast_to(np.asarray(cab_EA, float), (n + 1,))
        if np.any(cab_EA <= 0) or not np.all(np.isfinite(cab_EA)):
            raise DesignError("cable EA must be positive", key="cables.EA")
    # (jacks at zero force on the layout's cable nodes, EA checked above: made without the Cable's checks)
    members.append(Member("cables", "cable", Cable._jacks_at_zero(lay.cable_elements.copy(), cab_EA,
                                                                  p.cable_breaking_force, name="cables")))
    if lay.mechanism:
        raise DesignError("the supports leave a rigid-body mechanism (a rotation about the pin): add a roller "
                          "away from the pin's vertical or a second pin", key="supports")
    n_nodes = x.shape[1]
    # (the members are of known kinds on the layout's nodes, distinct names: made without Structure's checks;
    # vouched for the Model's checks: identity frames, no support frames, every node on a member of the layout
    # — run_stages' first stage then makes its Model without them; tests/unit/test_stage_setup_costs.py)
    structure = Structure._checked(x, frames, tuple(members), lay.fixed.copy(), np.full((3, n_nodes), np.nan),
                                   np.full((3, 3, n_nodes), np.nan), np.zeros((6, n_nodes)), lay.names)._vouch()
    return TiedArchModel(p, structure, lay.rod_idx.copy(), lay.s.copy(), lay.tip_idx.copy(), lay.dev_rod.copy(),
                         lay.family.copy(), lay.mid_node, lay.quarter_nodes.copy(),
                         support_nodes=lay.support_nodes.copy())


def _added_member_nodes(am: TiedArchModel) -> np.ndarray:
    """End nodes (2, m) of ``params.added_members`` (references resolved; DesignError naming the key)."""
    p = am.params
    L = float(p.rod_length)

    def node_of(ref, key):
        kind, v = _member_ref(ref, L, p.n_deviators, len(p.supports), key)
        if kind == "tip":
            return int(am.tip_nodes[v])
        if kind == "support":
            return int(am.support_nodes[v])
        return int(am.rod_nodes[int(np.argmin(np.abs(am.rod_s - v)))])

    nodes = np.array([[node_of(m.start, f"added_members[{i}].start"), node_of(m.end, f"added_members[{i}].end")]
                      for i, m in enumerate(p.added_members)], int).T.reshape(2, -1)
    if np.any(nodes[0] == nodes[1]):
        i = int(np.flatnonzero(nodes[0] == nodes[1])[0])
        raise DesignError("both member ends fall on the same node", key=f"added_members[{i}]")
    return nodes


# ====================================================================== stages
_ACTIVATION = ("activation", "rise_to_span")   # the names of the activation stages


def _initial_T0(p: TiedArchParams) -> float:
    """Starting T0 for a rise-to-span target: the force of a shallow arch, f/a = min(target, 0.03), by the
    Table 24 scaling f/a ~ 0.0096 T0 L^2 / EI (thesis proportions). The rise-to-span stage then takes the
    arch to the target (starting shallow keeps the first force path easy)."""
    return min(float(p.rise_to_span), 0.03) * float(p.EI) / (0.0096 * p.rod_length**2)


def _initial_state(am: TiedArchModel):
    """(x (3, n), frames (3, 3, n)) of ``params.initial_shape`` = (s, x, y, theta, tips) on the arch's
    nodes: the rod polyline interpolated by arc length, scaled to the rod length; frames turned by theta
    about z."""
    x0, R0 = am.structure.positions.copy(), am.structure.frames.copy()
    s, xs, ys, th, tips = (np.asarray(v, float) for v in am.params.initial_shape)
    if tips.shape != (2, am.params.n_deviators):
        raise DesignError(f"initial shape needs tips of shape (2, {am.params.n_deviators})", key="design_json")
    scale = am.rod_s[-1] / s[-1]
    sr = am.rod_s / scale
    rod = am.rod_nodes
    x0[0, rod] = np.interp(sr, s, xs) * scale
    x0[1, rod] = np.interp(sr, s, ys) * scale
    ang = np.interp(sr, s, th)
    z = np.zeros_like(ang)
    R0[:, :, rod] = rot.expm_so3(np.vstack([z, z, ang]))
    x0[:2, am.tip_nodes] = tips * scale
    return x0, R0


def _family(am: TiedArchModel, k: int) -> np.ndarray:
    return (am.cable_family == k).nonzero()[0]      # np.flatnonzero of a 1-D mask


def _perpendicular_targets(am: TiedArchModel) -> list:
    """Deviators perpendicular to the rod: one target per deviator (one force per cable), else the mean
    cosine of each mirror pair (opposite signs by symmetry)."""
    n = am.params.n_deviators
    perp = [Perpendicular(int(am.deviator_rod_nodes[k]), int(am.tip_nodes[k])) for k in range(n)]
    if am.params.per_cable:
        return [Target(perp[k], 0.0) for k in range(n)]
    return [Target(Combination(((perp[k], 0.5), (perp[n - 1 - k], -0.5))), 0.0) for k in range(n // 2)]


def _sine_start(am: TiedArchModel):
    """(x (3, n), frames (3, 3, n)): the start of the one-stage activation to a rise-to-span target — the rod
    on the half sine y = f sin(pi x / a) of the target f/a and of the rod's length (inextensible, arc length
    by the trapezoidal rule on 2001 points), frames turned by its tangent angle about z, every deviator tip
    perpendicular to the rod at its length below its rod node (a rigid deviator's tip frame = the rod
    node's). Why a sine: it has the target f/a, zero curvature (zero moment) at the pinned rod ends and the
    deviators perpendicular, so only the bending between deviators and the axial strains are left to Newton
    (3.8 iterations instead of 5.3 from the flat rod, and 11.1 of the former two activation stages, on the
    24 ch. 6 genomes: benchmarks/bench_activation_start.py). A circular arc (end moments) does not help."""
    p = am.params
    x0, R0 = am.structure.positions.copy(), am.structure.frames.copy()
    rod = am.rod_nodes
    x_rod, th, R_rod = _sine_rod(float(p.rod_length), float(p.rise_to_span), np.asarray(am.rod_s, float).tobytes())
    x0[:2, rod] = x_rod
    R0[:, :, rod] = R_rod
    dn = am.deviator_rod_nodes
    i = np.searchsorted(rod, dn)
    h = np.asarray(p.deviator_lengths, float)
    x0[0, am.tip_nodes] = x0[0, dn] + h * np.sin(th[i])
    x0[1, am.tip_nodes] = x0[1, dn] - h * np.cos(th[i])
    if p.deviator_joint == "rigid":
        R0[:, :, am.tip_nodes] = R0[:, :, dn]
    return x0, R0


@functools.lru_cache(maxsize=32)
def _sine_rod(L: float, fa: float, rod_s: bytes) -> tuple:
    """(x, y (2, n_rod) [m], tangent angles (n_rod,) [rad], frames (3, 3, n_rod)) of the rod nodes on the half
    sine of :func:`_sine_start` (rod length L [m], target f/a, the rod nodes' arc lengths [m] as the bytes of
    a float array): they depend on the rod and its mesh only, not on the deviator lengths, sections or
    forces, so they are kept per rod (an optimiser's genomes of one layout share them; read only)."""
    u, S = _sine_arc_length(fa)
    a = L / S[-1]                                                      # span of the sine of length L
    ur = np.interp(np.frombuffer(rod_s, float) / a, S, u)
    x_rod = np.empty((2, ur.size))
    x_rod[0] = a * ur
    x_rod[1] = fa * a * np.sin(np.pi * ur)
    th = np.arctan(np.pi * fa * np.cos(np.pi * ur))
    z = np.zeros_like(th)
    R_rod = rot.expm_so3(np.vstack([z, z, th]))
    for v in (x_rod, th, R_rod):
        v.flags.writeable = False
    return x_rod, th, R_rod


@functools.lru_cache(maxsize=16)
def _sine_arc_length(fa: float) -> tuple:
    """(u (2001,), S (2001,)): the arc length S(u) / a of the half sine y = fa a sin(pi u), x = a u, by the
    trapezoidal rule (:func:`_sine_start`); it depends on f/a only, so it is kept per target (read only)."""
    u = np.linspace(0.0, 1.0, 2001)
    ds = np.sqrt(1.0 + (np.pi * fa * np.cos(np.pi * u)) ** 2)          # |d(x, y)/du| / a
    S = np.concatenate([[0.0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(u))])
    u.flags.writeable = S.flags.writeable = False
    return u, S


def _one_stage_activation(p: TiedArchParams) -> bool:
    """A rise-to-span target reached in one stage from the sine start (:func:`_sine_start`): with the default
    supports (pin at the first rod end, roller at the other), whose held coordinates the sine keeps (x = y = 0,
    y = 0), and no designed ``initial_shape``; f/a <= 0.3 (checked against the former stages, same state, on
    arches of 1-7 pinned or rigid deviators, short and long deviators, one force per cable, f/a 0.02-0.4; at
    0.45 one of them, 7 rigid deviators, did not converge from the sine at full force)."""
    return (p.rise_to_span is not None and p.initial_shape is None and float(p.rise_to_span) <= 0.3
            and tuple(p.supports) == (("pin", 0.0), ("roller", float(p.rod_length))))


def activation_stages(am: TiedArchModel, opts: NewtonOptions = NewtonOptions()) -> list:
    """Stage "activation" (jacks ramped from zero to the family forces; with ``perpendicular`` the inner
    families are unknowns of the perpendicular-deviator targets) and, with a ``rise_to_span`` target,
    stage "rise_to_span" (f/a moved to the target, T0 unknown too, at most 0.06 per step).

    With a rise-to-span target <= 0.3, the default supports and no ``initial_shape`` (:func:`_one_stage_activation`),
    one stage "activation" instead: the f/a target and the perpendicular deviators at once, T0 (and the inner
    families) unknown, solved at full force from the sine start (:func:`_sine_start`), the guesses of the
    unknowns as before. The same equilibrium (tests/unit/test_activation_start.py), in a third of the
    iterations."""
    p = am.params
    forces = np.asarray(p.cable_forces, float).copy()
    nf = forces.size
    if p.rise_to_span is not None and not forces[0] > 0:
        forces[0] = _initial_T0(p)
        forces[1:] = np.where(forces[1:] > 0, forces[1:], forces[0])
    if not forces[0] > 0:
        raise DesignError("the outer cable force T0 must be positive", key="activation.cable_forces")
    unknown = list(range(1, nf)) if (p.perpendicular and nf > 1) else []
    targets = _perpendicular_targets(am) if unknown else []
    opt = opts.stage_options(False)
    # an unknown family without a given force starts from T0 (a slack inner cable leaves the tips loose)
    guess = np.where(forces > 0, forces, forces[0])
    # (each family's cable indices once: the jacks and the unknowns of a family share the index array, which
    # the stages only read)
    family = [_family(am, k) for k in range(nf)]
    jacks = tuple(Jack("cables", forces[k], family[k]) for k in range(nf))
    if _one_stage_activation(p):
        rts = RiseToSpan(int(am.rod_nodes[0]), int(am.rod_nodes[-1]), int(am.mid_node))
        return [Stage("activation", jack=jacks, targets=(Target(rts, float(p.rise_to_span)),) + tuple(targets),
                      unknowns=tuple(Unknown("cables", "force", family[k], guess=float(guess[k]))
                                     for k in [0] + unknown),
                      options={**opt, "initial_step": 1.0}, initial_state=_sine_start(am))]
    init = None
    if p.initial_shape is not None:   # a designed shape: solved at full force from it (selects its branch)
        init = _initial_state(am)
        opt = {**opt, "initial_step": 1.0}
    stages = [Stage("activation", jack=jacks,
                    targets=tuple(targets),
                    unknowns=tuple(Unknown("cables", "force", family[k], guess=float(guess[k])) for k in unknown),
                    options=opt, initial_state=init)]
    if p.rise_to_span is not None:
        rts = RiseToSpan(int(am.rod_nodes[0]), int(am.rod_nodes[-1]), int(am.mid_node))
        stages.append(Stage("rise_to_span", targets=(Target(rts, float(p.rise_to_span)),) + tuple(targets),
                            unknowns=tuple(Unknown("cables", "force", _family(am, k)) for k in [0] + unknown),
                            options={**opts.stage_options(False), "max_target_step": 0.06}))
    return stages


def erection_stage(am: TiedArchModel, opts: NewtonOptions = NewtonOptions(), lock: bool = True,
                   add: bool = True) -> Stage:
    """Stage "erected": the jacks locked at their length (``lock``) and ``params.added_members`` added
    (``add``), stress free in the current state: struts as member "added_struts", cables (tension only)
    as "added_cables"."""
    members = tuple(am.params.added_members) if add else ()
    new = []
    if members:
        nodes = _added_member_nodes(am)
        is_cable = np.array([m.kind == "cable" for m in members])
        for name, kind, sel in (("added_struts", "strut", ~is_cable), ("added_cables", "cable", is_cable)):
            if np.any(sel):
                ids = np.flatnonzero(sel)
                new.append(AddMember(name, kind, nodes[:, ids], EA=np.array([float(members[i].EA) for i in ids]),
                                     breaking_force=np.array([float(members[i].breaking_force) for i in ids])))
    return Stage("erected", lock=("cables",) if lock else (), add=tuple(new), options=opts.stage_options(False))


def _added_ids(am: TiedArchModel) -> dict:
    kinds = np.array([m.kind == "cable" for m in am.params.added_members], bool)
    return {"added_strut_ids": np.flatnonzero(~kinds), "added_cable_ids": np.flatnonzero(kinds)}


def load_case_stage(am: TiedArchModel, name: str, loads: np.ndarray, opts: NewtonOptions = NewtonOptions(),
                    removed_cables=(), start_from: str | None = "erected") -> Stage:
    """One load case: nodal loads (6, n) [N, N m] ramped from zero on the state of ``start_from``
    (watched for limit points); ``removed_cables``: cable indices removed (forces released gradually)."""
    if name in _ACTIVATION + ("erected",):
        raise DesignError(f"load case name {name!r} is the name of a stage of the arch (activation, rise_to_span, "
                          "erected): rename the case", key=f"load_cases.{name}")
    if type(removed_cables) in (tuple, list) and not removed_cables:     # (none removed: nothing to check)
        return Stage(name, loads=np.asarray(loads, float), remove=(), start_from=start_from,
                     options=opts.stage_options(True))
    removed = np.asarray(removed_cables, int).reshape(-1)
    nc = am.cable_family.size
    if np.any(removed < 0) or np.any(removed >= nc):
        raise DesignError(f"removed cable index out of range 0..{nc - 1}", key=f"load_cases.{name}")
    return Stage(name, loads=np.asarray(loads, float), remove=(("cables", removed),) if removed.size else (),
                 start_from=start_from, options=opts.stage_options(True))


def tied_arch_stages(params: TiedArchParams, load_cases=(), options: NewtonOptions = NewtonOptions()):
    """(structure, stages, arch) of ``analyse_tied_arch(params, load_cases)``: the flat Structure, the
    stage list ("activation", "rise_to_span" with a target, "erected", then one stage per load case named
    after it, each from "erected") and the TiedArchModel (index maps). Raises DesignError for bad input."""
    from bendact_cli.design.loads import nodal_loads

    am = build_tied_arch(params)
    stages = activation_stages(am, options) + [erection_stage(am, options)]
    n = am.structure.n_nodes
    for case in load_cases:
        loads = nodal_loads(case, am.rod_nodes, am.rod_s, n, params.rod_mass_per_length)
        stages.append(load_case_stage(am, case.name, loads, options, getattr(case, "removed_cables", ())))
    return am.structure, stages, am


# ====================================================================== results
@dataclass
class ArchState:
    """A converged state of the arch (activation or a load case).

    x (3, n) [m], frames (3, 3, n); cable_forces (n+1,) [N] (tension), cable_slack (n+1,) bool,
    deviator_forces (n,) [N] (tension positive, compression negative);
    rod: ``rod_s`` (n_el,) reference arc length of the element midpoints [m], ``rod_xy`` (2, n_el)
    midpoint positions [m], ``N``, ``V``, ``M`` (n_el,) axial force [N] (tension +), shear [N],
    bending moment [N m] (material components at the Gauss points; M > 0 sagging for the initial
    frames a3 = e_z); at the rod nodes: ``node_s`` (n_el + 1,) reference arc length [m], ``node_xy``
    (2, n_el + 1) positions [m], ``N_ends``, ``V_ends``, ``M_ends`` (2, n_el) the section forces at the
    two ends of every element (row 0 at its first node, row 1 at its second), recovered from the element
    end forces (see :func:`_element_end_section_forces`): the peaks (at deviators, supports) are there,
    and N, V (and M at a rigid deviator joint) jump across a loaded node, so a node has a value on each
    side; the checks use these (:func:`bendact_cli.design.checks.rod_section_utilisation`);
    ``reactions`` (6, n) [N]; span a, rise f [m], rise_to_span;
    ``deviator_cosines`` (n,) (0 = perpendicular); iterations, steps of the solve;
    ``added_forces`` (m,) [N] axial forces of ``params.added_members`` (tension +; 0 before they are
    inserted), ``added_slack`` (m,) bool (slack added cables).
    """

    name: str
    x: np.ndarray
    frames: np.ndarray
    cable_forces: np.ndarray
    cable_slack: np.ndarray
    deviator_forces: np.ndarray
    rod_s: np.ndarray
    rod_xy: np.ndarray
    N: np.ndarray
    V: np.ndarray
    M: np.ndarray
    reactions: np.ndarray
    span: float
    rise: float
    rise_to_span: float
    deviator_cosines: np.ndarray
    iterations: int = 0
    steps: int = 0
    load_total: np.ndarray | None = None
    added_forces: np.ndarray | None = None
    added_slack: np.ndarray | None = None
    node_s: np.ndarray | None = None
    node_xy: np.ndarray | None = None
    N_ends: np.ndarray | None = None
    V_ends: np.ndarray | None = None
    M_ends: np.ndarray | None = None


@dataclass
class TiedArchResult:
    """Result of :func:`analyse_tied_arch`.

    success / status (0 ok, 2 infeasible input, 3 not converged) / message;
    ``activation`` ArchState; ``cases`` {name: ArchState}; ``deflections`` {case: {station: w [m]}}
    (vertical displacement from the activated state, downward positive) at "quarter_left",
    "midspan", "quarter_right"; ``family_forces`` (T0, T1, ...) [N]; ``arch`` the activated
    (cables locked, members added) TiedArchModel: its structure is the state after the "erected" stage;
    ``newton_iterations`` total, ``newton_steps`` total steps of the stages; ``timings`` [s];
    ``failed_case`` / ``load_factor_reached``: the load case that did not converge and the load factor
    of its last stable state (below a located limit point / bifurcation).
    """

    success: bool
    status: int
    message: str
    activation: ArchState | None = None
    cases: dict = field(default_factory=dict)
    deflections: dict = field(default_factory=dict)
    family_forces: np.ndarray | None = None
    arch: TiedArchModel | None = None
    newton_iterations: int = 0
    newton_steps: int = 0
    timings: dict = field(default_factory=dict)
    flat_positions: np.ndarray | None = None
    failed_case: str | None = None
    load_factor_reached: float = float("nan")

    @property
    def cable_force_outer(self) -> float:
        return float(self.family_forces[0]) if self.family_forces is not None else float("nan")

    @property
    def cable_force_ratio(self) -> float:
        """T1 / T0."""
        if self.family_forces is None or self.family_forces.size < 2:
            return float("nan")
        return float(self.family_forces[1] / self.family_forces[0])

    @property
    def span(self) -> float:
        return self.activation.span if self.activation else float("nan")

    @property
    def rise_to_span(self) -> float:
        return self.activation.rise_to_span if self.activation else float("nan")


def _geometry(am: TiedArchModel, x):
    """(span a, rise f) [m] of the positions x (3, n): the rod ends' horizontal distance and the midspan
    node's height over their mean (Python floats of the entries: the same IEEE operations as on NumPy
    scalars)."""
    n0, nN, nm = int(am.rod_nodes[0]), int(am.rod_nodes[-1]), int(am.mid_node)
    item = x.item
    a = item(0, nN) - item(0, n0)
    f = item(1, nm) - 0.5 * (item(1, n0) + item(1, nN))
    return a, f


def _element_end_section_forces(beam, x, R):
    """Section forces at both ends of every rod element, recovered from the element end forces.

    The GEM element has one Gauss point (its midpoint), where ``section_resultants`` gives N, V, M; but
    the rod's moment peaks at the nodes (deviators, supports, point loads), between Gauss points. Inside
    an element no load acts, so the stress resultants obey n' = 0 and m' + x' x n = 0: the force n is
    constant and the moment varies linearly with the chord. The internal end forces of the element
    (:meth:`BeamGEM.end_forces`, eq. 29, ``[f_i, m_i, f_j, m_j]``) are exactly those end values:
    n = f_j = -f_i, m(s_i) = -m_i = m + d x n / 2, m(s_j) = m_j = m - d x n / 2 (d = x_j - x_i), i.e. the
    moments the element exchanges with its nodes (statically exact for the discrete equilibrium: at a
    node without an external couple the two elements' values agree). Material components are taken in
    the frame of the end node (the cross-section there).

    Returns N_ends, V_ends, M_ends (2, n_el) [N, N, N m]: row 0 at the element's first node, row 1 at
    its second node (axial force N1, shear V2, bending moment M3; same signs as the Gauss values).
    """
    bn = beam.nodes
    return _end_section_forces(beam, x[:, bn[0]], x[:, bn[1]], R[:, :, bn[0]], R[:, :, bn[1]])


def _rod_resultants(beam, xa, xb, Ra, Rb):
    """(``beam.section_resultants(xa, xb, Ra, Rb)``, ``beam.end_forces(xa, xb, Ra, Rb)`` (12, n_el)) of the
    rod elements. With the compiled rod loop, from one pass of it: the strains pass
    (``_rod_kernel.rod_forces_strains``, what section_resultants runs) computes the end forces too, by the
    same loop on the same arguments as end_forces' forces-only pass (the same numbers; test_stage_reuse
    compares the two ways), and section_resultants' dict is made from its strains as that method makes it.
    Otherwise (NumPy kernel, another group type) the two methods."""
    fn = _rod_kernel.kernel()
    if fn is None or type(beam) is not BeamGEM or xa.shape[1] != beam.n_elements:
        return beam.section_resultants(xa, xb, Ra, Rb), beam.end_forces(xa, xb, Ra, Rb)
    L0, K0, G0, CG, CK = beam._tile(1)
    fe, gamma, kappa, Rr = _rod_kernel.rod_forces_strains(fn, xa, xb, Ra, Rb, L0, K0, G0, CG, CK)
    return {"strain": gamma, "curvature": kappa, "force": CG * gamma, "moment": CK * kappa,
            "midpoint": 0.5 * (xa + xb), "frame": Rr}, fe


def _rod_gauss_values(beam, xa, xb, Ra, Rb):
    """(N, V, M (n_el,) [N, N, N m], midpoints (2, n_el) [m] in the plane, end forces (12, n_el)) of the rod
    elements: what :func:`state_of` takes of :func:`_rod_resultants` (rows 0 and 1 of the material force,
    row 2 of the moment, the midpoints' x, y), new arrays. With the compiled rod loop only those rows are
    formed (each entry the same product C_Γ Γ, C_K K, ½ (xa + xb) as in the full arrays); otherwise the rows of
    :func:`_rod_resultants`' arrays, copied."""
    fn = _rod_kernel.kernel()
    if fn is None or type(beam) is not BeamGEM or xa.shape[1] != beam.n_elements:
        sr, fe = _rod_resultants(beam, xa, xb, Ra, Rb)
        return (sr["force"][0].copy(), sr["force"][1].copy(), sr["moment"][2].copy(), sr["midpoint"][:2].copy(),
                fe)
    L0, K0, G0, CG, CK = beam._tile(1)
    fe, gamma, kappa, _ = _rod_kernel.rod_forces_strains(fn, xa, xb, Ra, Rb, L0, K0, G0, CG, CK)
    mid = np.add(xa[:2], xb[:2], order="C")     # (C order, as the copy of the full midpoints' rows)
    mid *= 0.5
    return CG[0] * gamma[0], CG[1] * gamma[1], CK[2] * kappa[2], mid, fe


def _end_section_forces(beam, xa, xb, Ra, Rb, fe=None):
    """:func:`_element_end_section_forces` on the element states xa, xb (3, n_el), Ra, Rb (3, 3, n_el)
    (``fe``: the elements' end forces (12, n_el), when the caller has them)."""
    if fe is None:
        fe = beam.end_forces(xa, xb, Ra, Rb)
    # the four products Raᵀ n, Rbᵀ n (n = f_j: the spatial force, constant along the element), Raᵀ (-m_i)
    # (the section moment at the first node), Rbᵀ m_j (at the second) as one einsum over the four blocks
    # side by side: each output element is the same three-term sum of the same products as in an einsum
    # per block (tests/unit/test_stage_setup_costs.py compares the two bit for bit)
    n = fe.shape[1]
    R4 = np.concatenate((Ra, Rb, Ra, Rb), axis=2)
    v = np.empty((3, 4 * n))
    v[:, :n] = fe[6:9]
    v[:, n:2 * n] = fe[6:9]
    np.negative(fe[3:6], out=v[:, 2 * n:3 * n])
    v[:, 3 * n:] = fe[9:12]
    out = np.einsum("kin,kn->in", R4, v)
    return out[0, :2 * n].reshape(2, n), out[1, :2 * n].reshape(2, n), out[2, 2 * n:].reshape(2, n)


def _deviator_cosines(am: TiedArchModel, x, R) -> np.ndarray:
    """cos of the angle between each deviator and the rod director a1 at its node (n,) (0 = perpendicular)."""
    r = am.deviator_rod_nodes
    d = x.take(am.tip_nodes, axis=1) - x.take(r, axis=1)
    d = d / np.sqrt(np.add.reduce(d * d, axis=0))      # np.linalg.norm(d, axis=0), its formula without its checks
    return np.einsum("in,in->n", d, R[:, 0].take(r, axis=1))


def _axial_read(group, xa, xb):
    """(N (n_el,) [N], taut (n_el,) bool) of a Cable or Truss group at the element states xa, xb (3, n_el):
    with the compiled axial loop, one pass of it without the tangent and without the group's state memo
    (a state read is not followed by a tangent at that state: the memo's keys, read-only flags and the
    tangent the memoised pass adds are not needed; the loop computes N before and independently of the
    tangent, so these are the numbers ``axial_force`` / ``is_slack`` return); otherwise the group's own
    evaluation."""
    fn = _axial_kernel.kernel()
    kind = type(group)
    if fn is None or xa.shape[1] != group.n_elements or kind not in (Cable, Truss):
        if kind is Cable:
            _, _, N, taut, _, _ = group._evaluate(xa, xb, False)
            return N, taut
        return group._evaluate(xa, xb, False)[2], None
    if kind is Cable:
        mode, L0, T = group._kernel_data(group._reference())
        _, _, N, taut, _, _ = _axial_kernel.axial_state(xa, xb, mode, group.EA, L0, T, group.slack_tangent_fraction,
                                                        False, fn)
        return N, taut
    _, _, N, taut, _, _ = _axial_kernel.axial_state(xa, xb, None, group.EA, group.rest_length, None, 0.0, False, fn)
    return N, None


_NO_CABLES = np.zeros(0, int)
_NO_CABLES.flags.writeable = False


def state_of(am: TiedArchModel, state: StageState, name: str | None = None, removed_cables=()) -> ArchState:
    """The :class:`ArchState` of a converged stage (its structure's members "rod", "deviators", "cables",
    "added_struts", "added_cables"); ``removed_cables``: cable indices the stage removed (reported slack
    with zero force).

    The member quantities are those of ``state.members`` (:func:`~bendact_cli.mechanics.stages.member_states`:
    the same element calls on the same state), evaluated here for what an ArchState holds only: the rod's
    section resultants once (Gauss-point N, V, M and midpoints) and its end forces, the axial forces of the
    deviators, cables and added members and the cables' slack flags — not the rods' chord projections,
    the jack flags and unstressed lengths a MemberState also carries, which nothing here reads. The
    StageState's lazy ``members`` are left unevaluated (an optimiser reads four states per analysis)."""
    x, R = state.x, state.frames
    s = state.structure
    rod = s.member("rod")
    bn = rod.nodes
    # (np.take: the same gathers as fancy indexing, cheaper on these small arrays)
    xa, xb, Ra, Rb = x.take(bn[0], axis=1), x.take(bn[1], axis=1), R.take(bn[0], axis=2), R.take(bn[1], axis=2)
    # material N1, V2, M3 and the midpoints at the Gauss points, the end forces
    N_g, V_g, M_g, mid, fe = _rod_gauss_values(rod.group, xa, xb, Ra, Rb)
    N_ends, V_ends, M_ends = _end_section_forces(rod.group, xa, xb, Ra, Rb, fe)
    nc = am.cable_family.size
    cables = s.member("cables")
    cn = cables.nodes
    cxa, cxb = x.take(cn[0], axis=1), x.take(cn[1], axis=1)
    if cables.n_elements:
        # Cable.axial_force and Cable.is_slack from one evaluation
        c_N, c_taut = _axial_read(cables.group, cxa, cxb)
        c_force, c_slack = c_N.copy(), ~(cables.group.force_mode | c_taut)    # (not a jack and not taut)
    else:
        c_force, c_slack = np.zeros(0), np.zeros(0, bool)
    # (no cable removed, the usual case: nothing to convert)
    removed = (_NO_CABLES if type(removed_cables) in (tuple, list) and not removed_cables
               else np.asarray(removed_cables, int).reshape(-1))
    if removed.size:
        keep = np.ones(nc, bool)     # the cables left, in ascending order (as np.setdiff1d lists them)
        keep[removed] = False
        cf, slack = np.zeros(nc), np.ones(nc, bool)
        cf[keep] = c_force
        slack[keep] = c_slack
    else:
        cf, slack = c_force, c_slack
    a, f = _geometry(am, x)
    n_add = len(am.params.added_members)
    add_f, add_slack = np.zeros(n_add), np.zeros(n_add, bool)
    if n_add:
        ids = _added_ids(am)
        present = set(s.names())
        for member, key in (("added_struts", "added_strut_ids"), ("added_cables", "added_cable_ids")):
            if member in present:
                mb = s.member(member)
                add_f[ids[key]] = member_axial_force(mb, x, R) if mb.n_elements else np.zeros(0)
                if mb.kind == "cable":
                    mxa, mxb = x[:, mb.nodes[0]], x[:, mb.nodes[1]]
                    add_slack[ids[key]] = mb.group.is_slack(mxa, mxb)
    dev = s.member("deviators")
    dn = dev.nodes
    if not dn.shape[1]:
        dev_force = np.zeros(0)
    elif dev.kind == "strut":      # (member_axial_force's call of a strut, without its frame gathers)
        dev_force = _axial_read(dev.group, x.take(dn[0], axis=1), x.take(dn[1], axis=1))[0].copy()
    else:
        dev_force = member_axial_force(dev, x, R)
    return ArchState(name=name or state.name, x=x, frames=R, cable_forces=cf, cable_slack=slack,
                     deviator_forces=dev_force, rod_s=0.5 * (am.rod_s[:-1] + am.rod_s[1:]),
                     rod_xy=mid, N=N_g, V=V_g, M=M_g, reactions=state.reactions, span=a, rise=f, rise_to_span=f / a,
                     deviator_cosines=_deviator_cosines(am, x, R), iterations=state.iterations, steps=state.steps,
                     load_total=state.loads.sum(axis=1), added_forces=add_f, added_slack=add_slack,
                     node_s=am.rod_s.copy(), node_xy=x[:2, am.rod_nodes], N_ends=N_ends, V_ends=V_ends,
                     M_ends=M_ends)


# ====================================================================== running the stages
def _run(am: TiedArchModel, structure: Structure, stages: list):
    """run_stages with the tied arch's keys on bad input. Returns (StagedResult, {stage: path parameter t
    of its last converged step})."""
    reached: dict = {}

    def track(stage_name, info):
        reached[stage_name] = float(info.t)

    try:
        res = run_stages(structure, stages, on_step=track)
    except DesignError as exc:
        m = re.match(r"stages\[(\d+)\]", exc.key or "")
        stage = stages[int(m.group(1))].name if m else ""
        neg = re.search(r"negative force (-?[0-9.eE+-]+) kN in cable cables\[(\d+)\]", exc.message)
        if neg:
            k = int(am.cable_family[int(neg.group(2))])
            raise DesignError(f"the targets need a negative force T{k} = {neg.group(1)} kN in cable family {k}: a "
                              "cable would have to push", key="activation") from None
        key = ("activation" if stage in _ACTIVATION else "added_members" if stage == "erected" else
               f"load_cases.{stage}" if stage else exc.key)
        raise DesignError(exc.message, key=key) from None
    return res, reached


def _engine_message(res) -> str:
    """The solver's message without run_stages' "stage 'x' did not converge: " prefix."""
    return res.message.split(" did not converge: ", 1)[-1]


def _activation_failure(am: TiedArchModel, res, reached) -> str:
    msg = _engine_message(res)
    if res.failed_stage == "rise_to_span":
        a, f = _geometry(am, res.state("activation").x)
        c0 = f / a
        target = float(am.params.rise_to_span)
        c = c0 + reached.get("rise_to_span", 0.0) * (target - c0)
        return f"rise-to-span target {target:g} not reached (from {c0:.4g}, at {c:.4g}): {msg}"
    if res.failed_stage == "activation" and _one_stage_activation(am.params):
        return f"rise-to-span target {float(am.params.rise_to_span):g} not reached (one stage from the sine start): {msg}"
    return msg


def _case_failure(name: str, res, reached) -> tuple[str, float]:
    """(message, load factor reached) of a load case that did not converge."""
    cp = res.critical
    if cp is not None:
        return (f"load case {name!r}: {cp.describe('load factor')} of the load case — the tangent stiffness "
                f"stops being positive definite there ({'snap-through' if cp.kind == 'limit point' else 'buckling'}; "
                f"lowest stiffness {cp.stiffness_ratio:.2g} of the activated state's), so load control "
                "cannot pass it: not an ordinary state beyond"), float(cp.lower)
    t = reached.get(name, 0.0)
    return f"load case {name!r}: {_engine_message(res)} (reached {t:.3g} of the load)", t


def _family_forces(am: TiedArchModel, structure: Structure) -> np.ndarray:
    """(T0, T1, ...) [N]: the jack forces of the activated structure, one per family."""
    T = structure.member("cables").group.prescribed_force
    family = am.cable_family.tolist()
    # (the first cable of each family: the position of its first occurrence, as _family(am, k)[0])
    return np.array([T.item(family.index(k)) for k in range(max(family) + 1)], float)


def _activated(am, res) -> tuple:
    """(ArchState "activation", family forces, iterations, steps) of the activation stages of ``res``."""
    done = [st for st in res.states if st.name in _ACTIVATION]
    last = done[-1]
    its, steps = sum(st.iterations for st in done), sum(st.steps for st in done)
    state = state_of(am, last, "activation")
    state.iterations, state.steps = its, steps
    return state, _family_forces(am, last.structure), its, steps


# ====================================================================== entry points
@_single_threaded_blas
def activate(am: TiedArchModel, opts: NewtonOptions = NewtonOptions()):
    """The activation stages on their own, then the jacks locked (stage "erected" without the added
    members). Returns (state, locked TiedArchModel (its structure in the activated state), family_forces,
    iterations, steps). Raises DesignError for infeasible targets (a cable that would have to push); on
    non-convergence returns ``(None, message, None, iterations, steps)`` (also for an f/a target not
    reached)."""
    res, reached = _run(am, am.structure, activation_stages(am, opts) + [erection_stage(am, opts, add=False)])
    its, steps = sum(st.iterations for st in res.states), sum(st.steps for st in res.states)
    if not res.success:
        return None, _activation_failure(am, res, reached), None, its, steps
    state, fam, its, steps = _activated(am, res)
    return state, am.with_structure(res.final.structure), fam, its, steps


@_single_threaded_blas
def insert_members(am: TiedArchModel, opts: NewtonOptions = NewtonOptions()) -> TiedArchModel:
    """``params.added_members`` added to a (locked, activated) arch, stress free in its current state
    (unstressed length = current distance between the end nodes: the state stays in equilibrium with
    zero force in them). Returns the arch with members "added_struts" / "added_cables" (the input arch
    if there are none)."""
    if not am.params.added_members:
        return am
    res, _ = _run(am, am.structure, [erection_stage(am, opts, lock=False)])
    if not res.success:
        raise DesignError(f"inserting the added members: {_engine_message(res)}", key="added_members")
    return replace(am.with_structure(res.final.structure), **_added_ids(am))


@_single_threaded_blas
def analyse_load_case(am_locked: TiedArchModel, loads: np.ndarray, name: str, opts: NewtonOptions = NewtonOptions(),
                      removed_cables=()):
    """One load case (nodal loads (6, n) [N]) on the activated, locked arch (its structure's state), a
    stage of its own. ``removed_cables``: indices of cables removed in this stage (e.g. a cable failure):
    their forces are released gradually and they are reported slack. Returns (ArchState | None, message,
    iterations, steps, load factor reached)."""
    stage = load_case_stage(am_locked, name, loads, opts, removed_cables, start_from=None)
    res, reached = _run(am_locked, am_locked.structure, [stage])
    if not res.success:
        msg, lf = _case_failure(name, res, reached)
        part = res.partial
        return None, msg, (part.iterations if part else 0), (part.steps if part else 0), lf
    st = res.final
    return state_of(am_locked, st, name, removed_cables), "", st.iterations, st.steps, 1.0


@_single_threaded_blas
def analyse_tied_arch(params: TiedArchParams, load_cases=(), *, options: NewtonOptions = NewtonOptions(),
                      keep_states: bool = True) -> TiedArchResult:
    """Activation + every load case of a planar tied arch: the lean entry point for sweeps / GA.

    One run of the staged engine (:func:`tied_arch_stages`: "activation", "rise_to_span" (unless the
    activation is one stage, see :func:`activation_stages`), "erected",
    one stage per load case from "erected").

    Parameters
    ----------
    params: TiedArchParams (SI units)
    load_cases: iterable of :class:`bendact_cli.design.loads.LoadCaseDef` (built on the rod mesh)
    options: Newton controls (mapped onto the stage options, :meth:`NewtonOptions.stage_options`)
    keep_states: keep full states (positions, frames) of every case (set False in sweeps to save memory;
        the section forces and deflections are always kept)

    Returns
    -------
    TiedArchResult with ``status`` 0 (converged), 2 (infeasible input / target: DesignError message,
    e.g. overlapping deviators, a cable that would have to push, an unreachable rise-to-span) or 3 (a
    stage did not converge, or a load case passed a limit point / bifurcation; the activation or the
    cases converged so far are kept). This function does not raise for an infeasible or non-converged
    point. BLAS runs on one thread during the call (threadpoolctl, restored on return): the dense solves
    are small, threads only cost.

    Example
    -------
    >>> from bendact_cli.design.loads import eurocode_cases
    >>> p = TiedArchParams(4.0, 23.72e3, 3.06e7, 5e6, (1, 2, 3), (0.3, 0.4, 0.3), cable_EA=1e7,
    ...                    cable_forces=(7211.0, 7000.0))                          # doctest: +SKIP
    >>> r = analyse_tied_arch(p, eurocode_cases(4.0))                              # doctest: +SKIP
    >>> r.cable_force_ratio, r.span, r.deflections["sls_symmetric"]["midspan"]     # doctest: +SKIP
    """
    from bendact_cli.design.loads import nodal_loads

    t0 = time.perf_counter()

    def infeasible(exc):
        return TiedArchResult(False, STATUS_INFEASIBLE, exc.one_line(), timings={"total": time.perf_counter() - t0})

    try:
        am = build_tied_arch(params)
        stages = activation_stages(am, options) + [erection_stage(am, options)]
    except DesignError as exc:
        return infeasible(exc)
    bad_case = None
    removed = {}
    for case in load_cases:   # the cases up to the first bad one are run (then status 2)
        try:
            loads = nodal_loads(case, am.rod_nodes, am.rod_s, am.structure.n_nodes, params.rod_mass_per_length)
            removed[case.name] = tuple(getattr(case, "removed_cables", ()))
            stages.append(load_case_stage(am, case.name, loads, options, removed[case.name]))
        except DesignError as exc:
            bad_case = exc
            break
    try:
        res, reached = _run(am, am.structure, stages)
    except DesignError as exc:
        return infeasible(exc)
    t_act = time.perf_counter() - t0 - res.wall_time   # build and stage generation
    t_act += sum(st.wall_time for st in res.states if st.name in _ACTIVATION + ("erected",))
    if res.failed_stage is not None and res.failed_stage not in removed:
        # the activation (or the erection) did not converge: nothing to report but the message
        its, steps = sum(st.iterations for st in res.states), sum(st.steps for st in res.states)
        total = time.perf_counter() - t0
        msg = (_activation_failure(am, res, reached) if res.failed_stage in _ACTIVATION
               else f"{res.failed_stage}: {_engine_message(res)}")
        return TiedArchResult(False, STATUS_NOT_CONVERGED, f"activation: {msg}", newton_iterations=its,
                              newton_steps=steps, timings={"activation": total, "total": total})
    act, fam, its, steps = _activated(am, res)
    erected = res.state("erected")
    arch = am.with_structure(erected.structure)
    if params.added_members:
        arch = replace(arch, **_added_ids(am))
    result = TiedArchResult(True, STATUS_OK, "converged", activation=act, family_forces=fam, arch=arch,
                            newton_iterations=its + erected.iterations, newton_steps=steps + erected.steps,
                            flat_positions=am.structure.positions)
    stations = arch.station_nodes()
    x_act = act.x
    for st in res.states:
        if st.name not in removed:
            continue
        cs = state_of(arch, st, st.name, removed[st.name])
        result.newton_iterations += st.iterations
        result.newton_steps += st.steps
        result.cases[st.name] = cs
        result.deflections[st.name] = {k: float(x_act[1, v] - cs.x[1, v]) for k, v in stations.items()}
        if not keep_states:
            cs.x = cs.x[:, arch.rod_nodes].copy()
            cs.frames = None
    if not res.success:
        msg, lf = _case_failure(res.failed_stage, res, reached)
        if res.partial is not None:
            result.newton_iterations += res.partial.iterations
            result.newton_steps += res.partial.steps
        result.success, result.status, result.message = False, STATUS_NOT_CONVERGED, msg
        result.failed_case, result.load_factor_reached = res.failed_stage, lf
    elif bad_case is not None:
        result.success, result.status, result.message = False, STATUS_INFEASIBLE, bad_case.one_line()
    t2 = time.perf_counter()
    result.timings = {"activation": t_act, "load_cases": t2 - t0 - t_act, "total": t2 - t0}
    return result
