"""Planar bending-active tied arch: rod + n deviators + cables; activation and load cases (thesis ch. 5-6).

The model (built on :mod:`bendact_cli.mechanics.model` with the core's Reissner-Simo beam element)
-------------------------------------------------------------------------------------------------
* The rod (length ``L``) lies initially straight on the x axis from (0, 0) to (L, 0), frames
  a1 = e_x, a2 = e_y, a3 = e_z, so in-plane bending is about a3 (``EI3 = EI``, ``GA2 = GA``).
  It is meshed with break points at the rod ends, the deviators and the quarter / midspan points
  (the deflection stations), with ``elements_per_segment`` elements per deviator spacing.
* Deviator k (arc-length position ``s_k``, length ``h_k``) is a strut from the rod node at ``s_k``
  to a tip node at (s_k, -h_k): a pinned truss (translational coupling only; default) or, with
  ``deviator_joint="rigid"``, a beam element rigidly connected to the rod.
* Cables run rod end -> tip 1 -> ... -> tip n -> other rod end (n + 1 cables). Cable c belongs to
  the symmetric *family* ``min(c, n - c)``: family 0 are the outer cables (force ``T0``), family 1
  the next ones (``T1``), ...
* Supports: pin at the first rod end (ux, uy), roller at the other (uy). The model is held planar
  (uz, wx, wy held everywhere), so each rod node has 3 unknowns and each pinned tip 2.

Activation (stage 1)
--------------------
Cables are in force mode (constant tensions). Either every family force is given, or
``perpendicular=True`` solves the inner family forces so that the deviators stay perpendicular to
the rod (a1 director at the deviator node orthogonal to the deviator; averaged over each mirror pair,
so the layout must be symmetric), and/or ``rise_to_span`` solves T0 so that (y_mid - y_end) / span
equals the target. The unknown forces are solved *together with* the displacements by an augmented
Newton method (bordered Jacobian ``[[K, S], [G, 0]]`` with S the cable force sensitivities and G the
analytic constraint gradients), with load stepping on the prescribed forces (warm started, adaptive
step halving). After activation the cables are locked at the length reached
(``L0 = L / (1 + T / EA)``).

Load cases (stage 2, each from the activated state)
---------------------------------------------------
Nodal loads (from :mod:`bendact_cli.design.loads`) are applied with load stepping from the
activated state; cables are tension-only elastic members (slack reported).

Members between stages: ``TiedArchParams.added_members`` (struts / bracing cables between two existing
nodes, thesis ch. 7) are inserted after activation, stress-free in the activated geometry (unstressed
length = current distance between their end nodes), and act in every load case; a load case may
remove cables (``LoadCaseDef.removed_cables``, forces released gradually).

Lean entry point for sweeps / GA: :func:`analyse_tied_arch`.
"""

from __future__ import annotations

import functools
import time
from contextlib import nullcontext
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg as sla

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.elements.truss import Truss, chord
from bendact_cli.mechanics.model import BeamSection, Model, ModelBuilder
from bendact_cli.mechanics.solvers.newton import FD_STEP, element_tangent_fd

__all__ = [
    "TiedArchParams",
    "TiedArchModel",
    "ArchState",
    "TiedArchResult",
    "LoadCase",
    "build_tied_arch",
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


def _blas_limit():
    """A context that runs BLAS / LAPACK on one thread (threadpoolctl), or a no-op if it cannot.

    Why: a Newton step solves a small dense system (10^2-10^3 unknowns); a multi-threaded OpenBLAS only
    adds synchronisation to it (1.2x slower on a quiet 2-core machine, up to 22x when the other core is
    busy: its threads spin waiting for a core; benchmarks/bench_verify.py). The limit is scoped to the
    engine call and restored afterwards, so the caller's own BLAS settings are untouched. It is process
    wide while active (threadpoolctl changes the libraries' global thread count)."""
    global _BLAS_CONTROLLER
    try:
        if _BLAS_CONTROLLER is None:
            import scipy.linalg  # noqa: F401 - load scipy's own OpenBLAS before the libraries are listed
            from threadpoolctl import ThreadpoolController

            _BLAS_CONTROLLER = ThreadpoolController()  # ~10 ms once; each limit then costs ~0.04 ms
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
    """Newton controls: relative residual ``tol`` (accepted down to ``stall_tol`` when the update is at
    round-off level, |du| < 1e-11 of the element length, or stops decreasing: the rotation kernels
    limit the attainable residual to about 1e-12 EA); ``max_iterations`` per step; the first step is
    ``initial_step`` of the load / force path (1.0 = try all at once) and steps are halved on
    failure down to ``min_step``, and grown by ``growth`` after an easy step. ``stability``: load
    cases are watched for critical points (:mod:`bendact_cli.mechanics.solvers.stability`): a
    step whose converged tangent changed its inertia or that jumped to another branch is refused,
    and a limit point / bifurcation is bracketed to ``critical_rtol`` (relative) and reported as
    non-convergence; the activation (force-controlled, bordered) is not watched."""

    tol: float = 1e-8
    constraint_tol: float = 1e-10
    stall_tol: float = 1e-6
    max_iterations: int = 25
    initial_step: float = 1.0
    min_step: float = 1.0 / 256
    growth: float = 2.0
    fd_step: float = FD_STEP   # central-difference step of the beam tangent (relative to the element chord)
    stability: bool = True     # watch load cases for limit points / bifurcations (stop there, exit 3)
    critical_rtol: float = 1e-3   # relative bracket width of a located critical load factor


@dataclass(frozen=True)
class LoadCase:
    """A load case: nodal loads (6, n_nodes) [N, N m] applied on the activated state.

    ``kind`` is a free tag ("sls", "uls", ...), ``pattern`` e.g. "symmetric", "half_span"."""

    name: str
    nodal_loads: np.ndarray
    kind: str = "sls"
    pattern: str = ""
    description: str = ""


# ====================================================================== model
@dataclass(eq=False)
class TiedArchModel:
    """The assembled arch model and its index maps.

    rod_nodes (n_rod,), tip_nodes (n,), rod_s (n_rod,) arc-length of the rod nodes [m],
    deviator_rod_nodes (n,), cable_nodes (2, n + 1), cable_family (n + 1,), mid_node, quarter_nodes (2,),
    support_nodes (n_supports,); after :func:`insert_members` the group indices of the added struts /
    cables and, for each, the positions of its elements in ``params.added_members``.
    """

    params: TiedArchParams
    model: Model
    rod_nodes: np.ndarray
    rod_s: np.ndarray
    tip_nodes: np.ndarray
    deviator_rod_nodes: np.ndarray
    cable_family: np.ndarray
    mid_node: int
    quarter_nodes: np.ndarray
    beam_index: int
    deviator_index: int
    cable_index: int
    support_nodes: np.ndarray | None = None
    added_strut_index: int | None = None  # group of the added struts (after insert_members)
    added_cable_index: int | None = None  # group of the added cables
    added_strut_ids: np.ndarray | None = None  # positions in params.added_members
    added_cable_ids: np.ndarray | None = None

    @property
    def cables(self) -> Cable:
        return self.model.groups[self.cable_index]

    @property
    def beam(self):
        return self.model.groups[self.beam_index]

    @property
    def deviators(self):
        return self.model.groups[self.deviator_index]

    def with_cables(self, cables: Cable) -> "TiedArchModel":
        groups = list(self.model.groups)
        groups[self.cable_index] = cables
        return replace(self, model=self.model.with_groups(groups))

    def with_loads(self, loads) -> "TiedArchModel":
        return replace(self, model=self.model.with_loads(loads))

    def station_nodes(self) -> dict:
        """Rod nodes of the deflection stations {"quarter_left", "midspan", "quarter_right"}."""
        return {"quarter_left": int(self.quarter_nodes[0]), "midspan": int(self.mid_node),
                "quarter_right": int(self.quarter_nodes[1])}


def _beam_class():
    from bendact_cli.mechanics.elements.beam_gem import BeamGEM  # the core's element

    return BeamGEM


def _make_beam(nodes, section, x, frames, name):
    return _beam_class().stress_free(nodes, section, x, frames, name=name)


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
    if np.any(s <= 0) or np.any(s >= L):
        raise DesignError(f"deviator positions must lie strictly inside the rod (0, {L:g}) m", key="deviators.positions")
    if np.any(np.diff(s) <= 1e-9 * L):
        raise DesignError("deviator positions must be strictly increasing (overlapping deviators)",
                          key="deviators.positions")
    if np.any(h <= 0) or np.any(h > 2.0 * L):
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
    if np.any(forces < 0) or not np.all(np.isfinite(forces)):
        raise DesignError("cable forces must be finite and >= 0 (a cable cannot push)", key="activation.cable_forces")
    if (p.perpendicular or p.rise_to_span is not None) and not p.per_cable:
        sym_s = np.allclose(s, L - s[::-1], atol=1e-9 * L, rtol=0)
        sym_h = np.allclose(h, h[::-1], rtol=1e-12, atol=0)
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


def build_tied_arch(p: TiedArchParams) -> TiedArchModel:
    """Assemble the flat (unstressed) tied-arch model with cables in force mode at ``cable_forces``."""
    _validate(p)
    L = float(p.rod_length)
    s_dev = np.asarray(p.deviator_positions, float)
    h = np.asarray(p.deviator_lengths, float)
    n = s_dev.size
    sup_s = [float(w) for _, w in p.supports if not isinstance(w, str)]
    sup_s += [float(v) for m in p.added_members for v in (m.start, m.end) if not isinstance(v, str)]
    s = _rod_mesh(L, s_dev, int(p.elements_per_segment), sup_s)
    n_rod = s.size
    x_rod = np.vstack([s, np.zeros(n_rod), np.zeros(n_rod)])
    F_rod = np.repeat(np.eye(3)[:, :, None], n_rod, axis=2)  # a1 = e_x, a2 = e_y, a3 = e_z
    b = ModelBuilder()
    rod_idx = b.add_nodes(x_rod, F_rod)
    tips_x = np.vstack([s_dev, -h, np.zeros(n)])
    tip_idx = b.add_nodes(tips_x, np.repeat(np.eye(3)[:, :, None], n, axis=2))
    x_all = np.concatenate([x_rod, tips_x], axis=1)
    F_all = np.repeat(np.eye(3)[:, :, None], n_rod + n, axis=2)

    def node_at(sv):
        k = int(np.argmin(np.abs(s - sv)))
        return int(rod_idx[k])

    dev_rod = np.array([node_at(v) for v in s_dev], int)
    EI, EA, GA = float(p.EI), float(p.EA), float(p.GA)
    rod_sec = BeamSection(EA=EA, GA2=GA, GA3=GA, GJ=EI / 1.3, EI2=EI, EI3=EI,
                          mass_per_length=float(p.rod_mass_per_length))
    beam_nodes = np.vstack([rod_idx[:-1], rod_idx[1:]])
    dev_EA = float(p.deviator_EA) if p.deviator_EA is not None else 1e3 * EA
    dev_nodes = np.vstack([dev_rod, tip_idx])
    if p.deviator_joint == "rigid":
        dEI = float(p.deviator_EI) if p.deviator_EI is not None else 1e3 * EI
        dsec = BeamSection(EA=dev_EA, GA2=dev_EA, GA3=dev_EA, GJ=dEI, EI2=dEI, EI3=dEI)
        # stress-free in the flat configuration (tip frames = identity, reference strain from the
        # chord), i.e. rigidly joined to the rod node
        deviators = _make_beam(dev_nodes, dsec, x_all, F_all, "deviators")
    else:
        deviators = Truss.from_positions(dev_nodes, x_all, EA=dev_EA, name="deviators")
    beam = _make_beam(beam_nodes, rod_sec, x_all, F_all, "rod")
    cab_a = np.concatenate([[rod_idx[0]], tip_idx])
    cab_b = np.concatenate([tip_idx, [rod_idx[-1]]])
    family = np.arange(n + 1) if p.per_cable else np.minimum(np.arange(n + 1), n - np.arange(n + 1))
    forces = np.asarray(p.cable_forces, float)
    per_cable = forces[family]
    cab_EA = np.broadcast_to(np.asarray(p.cable_EA, float), (n + 1,))
    if np.any(cab_EA <= 0) or not np.all(np.isfinite(cab_EA)):
        raise DesignError("cable EA must be positive", key="cables.EA")
    cables = Cable.activated(np.vstack([cab_a, cab_b]), cab_EA, per_cable,
                             breaking_force=p.cable_breaking_force, name="cables")
    b.add_group(beam)
    b.add_group(deviators)
    b.add_group(cables)
    sup_nodes = {"pin": [], "roller": []}
    sup_order = []
    for kind, where in p.supports:
        if isinstance(where, str):
            node = int(tip_idx[int(where.split(":")[1])])
        else:
            node = node_at(float(where))
        sup_nodes[kind].append(node)
        sup_order.append(node)
        b.hold(node, ["ux", "uy"] if kind == "pin" else ["uy"])
    pins = sorted(set(sup_nodes["pin"]))
    xs_pin = x_all[0, pins]
    xs_roll = x_all[0, sorted(set(sup_nodes["roller"]))]
    if len(pins) < 2 and not np.any(np.abs(xs_roll - xs_pin[0]) > 1e-9 * L):
        raise DesignError("the supports leave a rigid-body mechanism (a rotation about the pin): add a roller "
                          "away from the pin's vertical or a second pin", key="supports")
    model = b.build().planar()
    q = [node_at(0.25 * L), node_at(0.75 * L)]
    return TiedArchModel(p, model, rod_idx, s, tip_idx, dev_rod, family, node_at(0.5 * L), np.array(q),
                         beam_index=0, deviator_index=1, cable_index=2, support_nodes=np.array(sup_order, int))


def insert_members(am: TiedArchModel) -> TiedArchModel:
    """Insert ``params.added_members`` into a (locked, activated) arch model, stress-free in its current
    state ``am.model.positions``: unstressed length = current distance between the end nodes, so the
    state stays in equilibrium with zero force in them. Struts become a :class:`Truss` group
    ("added_struts"), cables a tension-only :class:`Cable` group ("added_cables") in length mode.
    Returns the model with the extra groups (the input model if there are none)."""
    p = am.params
    members = tuple(p.added_members)
    if not members:
        return am
    L = float(p.rod_length)

    def node_of(ref, key):
        kind, v = _member_ref(ref, L, p.n_deviators, len(p.supports), key)
        if kind == "tip":
            return int(am.tip_nodes[v])
        if kind == "support":
            return int(am.support_nodes[v])
        return int(am.rod_nodes[int(np.argmin(np.abs(am.rod_s - v)))])

    nodes = np.array([[node_of(m.start, f"added_members[{i}].start"), node_of(m.end, f"added_members[{i}].end")]
                      for i, m in enumerate(members)], int).T  # (2, m)
    if np.any(nodes[0] == nodes[1]):
        i = int(np.flatnonzero(nodes[0] == nodes[1])[0])
        raise DesignError("both member ends fall on the same node", key=f"added_members[{i}]")
    x = am.model.positions
    EA = np.array([float(m.EA) for m in members])
    is_cable = np.array([m.kind == "cable" for m in members])
    groups = list(am.model.groups)
    fields = {}
    strut_ids, cable_ids = np.flatnonzero(~is_cable), np.flatnonzero(is_cable)
    if strut_ids.size:
        groups.append(Truss.from_positions(nodes[:, strut_ids], x, EA=EA[strut_ids], name="added_struts"))
        fields.update(added_strut_index=len(groups) - 1, added_strut_ids=strut_ids)
    if cable_ids.size:
        cn = nodes[:, cable_ids]
        L0, _ = chord(x[:, cn[0]], x[:, cn[1]])
        groups.append(Cable.cut(cn, EA[cable_ids], L0, name="added_cables"))
        fields.update(added_cable_index=len(groups) - 1, added_cable_ids=cable_ids)
    return replace(am, model=am.model.with_groups(groups), **fields)


# ====================================================================== Newton machinery
class _Assembler:
    """Free-DoF numbering, internal forces and dense tangent of a (planar) model.

    Works on a mutable list of element groups (the cable group is swapped when cable forces change)
    with the model's held DoFs. Beam tangents are central differences of the element kernel over
    the active element DoFs, batched in one kernel call; trusses and cables have analytic tangents.
    """

    def __init__(self, model: Model, fd_step: float):
        self.model = model
        self.groups = list(model.groups)
        n = model.n_nodes
        self.n_nodes = n
        free = model.free_dofs()
        self.free = free
        dof_id = -np.ones((6, n), int)
        dof_id[free] = np.arange(int(free.sum()))
        self.dof_id = dof_id
        self.n_free = int(free.sum())
        self.scatter = []
        self.elem_dofs = []
        dof = np.arange(6)[:, None]
        for g in self.groups:
            nodes = np.asarray(g.nodes, int)
            self.scatter.append(np.concatenate([dof * n + nodes[0][None, :], dof * n + nodes[1][None, :]], axis=0))
            self.elem_dofs.append(np.concatenate([dof_id[:, nodes[0]], dof_id[:, nodes[1]]], axis=0))
        self.lc = model.characteristic_length()
        self.fd_step = fd_step
        # scatter indices of the tangent per group
        nf = self.n_free
        self._scatter_K = []
        for ed in self.elem_dofs:
            rows = np.broadcast_to(ed[:, None, :], (12, 12, ed.shape[1]))
            cols = np.broadcast_to(ed[None, :, :], (12, 12, ed.shape[1]))
            m = (rows >= 0) & (cols >= 0)
            self._scatter_K.append((m, rows[m] * nf + cols[m], np.flatnonzero(np.any(ed >= 0, axis=1))))

    def internal(self, x, R) -> np.ndarray:
        """Assembled internal forces (6, n)."""
        n = self.n_nodes
        total = np.zeros(6 * n)
        for g, idx in zip(self.groups, self.scatter):
            if idx.shape[1] == 0:
                continue
            nodes = g.nodes
            f = g.end_forces(x[:, nodes[0]], x[:, nodes[1]], R[:, :, nodes[0]], R[:, :, nodes[1]])
            total += np.bincount(idx.ravel(), weights=f.ravel(), minlength=6 * n)
        return total.reshape(6, n)

    def tangent(self, x, R) -> np.ndarray:
        """Dense tangent (n_free, n_free) d(internal)/d(free DoFs)."""
        nf = self.n_free
        flat_idx = []
        vals = []
        for g, (m, idx, active) in zip(self.groups, self._scatter_K):
            nodes = g.nodes
            if nodes.shape[1] == 0:
                continue
            args = (x[:, nodes[0]], x[:, nodes[1]], R[:, :, nodes[0]], R[:, :, nodes[1]])
            Ke = g.tangent(*args) if hasattr(g, "tangent") else element_tangent_fd(g, *args, step=self.fd_step, active=active)
            flat_idx.append(idx)
            vals.append(Ke[m])
        K = np.bincount(np.concatenate(flat_idx), weights=np.concatenate(vals), minlength=nf * nf)
        return K.reshape(nf, nf)

    def apply(self, x, R, du):
        """State + increment du (n_free,): translations added, spins applied as exp(w) Lambda (eq. 47)."""
        d = np.zeros((6, self.n_nodes))
        d[self.free] = du
        x2 = x + d[:3]
        w = d[3:]
        moving = np.any(w != 0.0, axis=0)
        R2 = R.copy()
        if np.any(moving):
            Q = rot.expm_so3(w[:, moving])
            R2[:, :, moving] = np.einsum("ijn,jkn->ikn", Q, R[:, :, moving])
        return x2, R2


@dataclass
class _Unknowns:
    """Cable-force unknowns (family indices) and constraints of an augmented activation solve."""

    families: list
    perpendicular: bool
    rise_to_span: float | None


def _deviator_cosines(am: TiedArchModel, x, R) -> np.ndarray:
    """cos of the angle between each deviator and the rod director a1 at its node (n,) (0 = perpendicular)."""
    r = am.deviator_rod_nodes
    t = am.tip_nodes
    d = x[:, t] - x[:, r]
    d = d / np.linalg.norm(d, axis=0)
    return np.einsum("in,in->n", d, R[:, 0, r])


def _perpendicularity(am: TiedArchModel, x, R, k: int, asm: _Assembler):
    """cos(deviator k, rod director a1 at its node) and its gradient (n_free,) over the free DoFs."""
    r = am.deviator_rod_nodes[k]
    t = am.tip_nodes[k]
    dvec = x[:, t] - x[:, r]
    ell = float(np.linalg.norm(dvec))
    dd = dvec / ell
    a1 = R[:, 0, r]
    dg_dxt = (a1 - dd * (dd @ a1)) / ell       # d cos / d x_tip (= -d cos / d x_rod)
    dg_dw = np.cross(a1, dd)                    # d cos / d spin of the rod node
    grad = np.zeros(asm.n_free)
    for comp in range(3):
        for i, value in ((asm.dof_id[comp, t], dg_dxt[comp]), (asm.dof_id[comp, r], -dg_dxt[comp]),
                         (asm.dof_id[3 + comp, r], dg_dw[comp])):
            if i >= 0:
                grad[i] += value
    return float(dd @ a1), grad


def _constraints(am: TiedArchModel, x, R, unk: _Unknowns, asm: _Assembler):
    """Constraint values c (m,) and analytic gradients G (m, n_free)."""
    n = am.params.n_deviators
    vals = []
    grads = []
    if unk.perpendicular and am.params.per_cable:
        for k in range(n):  # every deviator on its own
            val, grad = _perpendicularity(am, x, R, k, asm)
            vals.append(val)
            grads.append(grad)
    elif unk.perpendicular:
        for k in range(n // 2):  # mirror pairs: the mean of the two cosines (opposite signs by symmetry)
            val_a, grad_a = _perpendicularity(am, x, R, k, asm)
            val_b, grad_b = _perpendicularity(am, x, R, n - 1 - k, asm)
            vals.append(0.5 * (val_a - val_b))
            grads.append(0.5 * (grad_a - grad_b))
    if unk.rise_to_span is not None:
        n0, nN, nm = int(am.rod_nodes[0]), int(am.rod_nodes[-1]), int(am.mid_node)
        a = x[0, nN] - x[0, n0]
        f = x[1, nm] - 0.5 * (x[1, n0] + x[1, nN])
        c = f / a
        g_tot = np.zeros(asm.n_free)
        for node, comp, dv in ((nm, 1, 1.0 / a), (n0, 1, -0.5 / a), (nN, 1, -0.5 / a),
                               (nN, 0, -c / a), (n0, 0, c / a)):
            i = asm.dof_id[comp, node]
            if i >= 0:
                g_tot[i] += dv
        vals.append(c - unk.rise_to_span)
        grads.append(g_tot)
    if not vals:
        return np.zeros(0), np.zeros((0, asm.n_free))
    return np.array(vals), np.array(grads)


def _family_sensitivity(am: TiedArchModel, x, families, asm: _Assembler) -> np.ndarray:
    """S (n_free, m): d(internal forces)/d(family force) for the force-mode cables."""
    cab = asm.groups[am.cable_index]
    nodes = cab.nodes
    sens = cab.force_sensitivity(x[:, nodes[0]], x[:, nodes[1]])  # (12, n_c)
    ed = asm.elem_dofs[am.cable_index]
    S = np.zeros((asm.n_free, len(families)))
    for j, fam in enumerate(families):
        for c in np.flatnonzero(am.cable_family == fam):
            m = ed[:, c] >= 0
            np.add.at(S[:, j], ed[m, c], sens[m, c])
    return S


@dataclass
class _Outcome:
    x: np.ndarray
    R: np.ndarray
    family_forces: np.ndarray | None
    converged: bool
    iterations: int
    residual: float
    message: str = ""
    inertia: int | None = None          # n₋ + n₀ of the last tangent (watched load steps)
    compliance: np.ndarray | None = None  # K⁻¹ Δf̂ at the last tangent (Δf̂ the unit-step load change)
    rejected: str = ""                  # why a converged watched step was refused (left the branch)
    critical: object = None             # CriticalPoint of a stopped load path


def _newton(am: TiedArchModel, asm: _Assembler, x, R, loads, family_forces, unk: _Unknowns | None,
            opts: NewtonOptions, force_ref: float, monitor: dict | None = None) -> _Outcome:
    """Newton iterations at a fixed load level ``loads`` (6, n).

    In activation (``family_forces`` given) the force-mode cables carry ``family_forces[family]``;
    the families listed in ``unk`` are unknowns solved with the constraints (bordered system).
    Convergence: |r| / force_ref < tol (moments scaled by the characteristic length) and
    |constraints| < constraint_tol.

    ``monitor`` (watched load steps, no unknowns): {"dload": (n_free,) load change per unit of the
    path parameter, "dt": the step, "n_ref": n₋ + n₀ of the stable path (None: set from the first
    tangent), "comp_base" / "comp_start": K⁻¹ dload at the base state / the path start (None: the
    first tangent's), "strict": refuse an iterate whose inertia differs}. Each tangent's inertia
    comes from a symmetric LDLᵀ (:func:`stability.tangent_inertia`) and K⁻¹ dload from the same
    solve; a converged step is refused (``rejected``) when its tangent changed inertia or the
    branch-jump ratio (:func:`stability.jump_ratio`) is out of range.
    """
    from bendact_cli.mechanics.solvers import stability as stab

    base_cab = asm.groups[am.cable_index]
    fam = None if family_forces is None else np.array(family_forces, float)
    lc = asm.lc
    scale_rows = np.where(np.arange(6)[:, None] < 3, 1.0, 1.0 / lc) * np.ones((6, asm.n_nodes))
    scale_rows = scale_rows[asm.free]
    rot_mask = np.zeros((6, asm.n_nodes), bool)
    rot_mask[3:] = True
    rot_mask = rot_mask[asm.free]
    m = len(unk.families) if unk is not None else 0
    watch = monitor is not None and m == 0
    x_base, R_base = x, R
    extent = float(np.linalg.norm(np.ptp(x, axis=1))) or lc   # structure size [m] (trust region)
    count = None
    K_last = None
    path_du = 0.0
    comp = []
    res = np.inf
    last_du = np.inf
    prev_res = np.inf

    def outcome(converged, it, message=""):
        nonlocal count, K_last
        fresh = False
        if watch and converged and (K_last is None or last_du > 1e-3 * path_du):
            # the last tangent is not the converged state's (a step converged in one large
            # correction): the converged state is judged by its own tangent
            K_last = asm.tangent(x, R)
            comp.append(np.linalg.solve(K_last, monitor["dload"]))
            fresh = True
        if watch and converged and K_last is not None and (fresh or not monitor.get("strict")):
            inert = stab.tangent_inertia(K_last)   # the converged state: counted by its pivots
            count = inert.negative + inert.zero
        out = _Outcome(x, R, fam, converged, it, res, message, inertia=count, compliance=comp[-1] if comp else None)
        if not (watch and converged):
            return out
        if count is not None and monitor["n_ref"] is not None and count != monitor["n_ref"]:
            out.converged = False
            out.rejected = out.message = (f"the tangent's inertia changed ({count} negative/zero eigenvalues, "
                                          f"{monitor['n_ref']} on the stable path)")
            return out
        cb = monitor.get("comp_base")
        cb = comp[0] if cb is None and comp else cb
        if comp and cb is not None and monitor["n_ref"] == 0 and monitor["dt"] > 0:
            du = np.vstack([x - x_base, rot.logm_so3(np.einsum("ijn,kjn->ikn", R, R_base))])[asm.free]
            dt = monitor["dt"]
            cs = monitor.get("comp_start")
            ratio = stab.jump_ratio(dt * monitor["dload"], du, dt * cb, dt * comp[-1],
                                    None if cs is None else dt * cs)
            if not (-1e-6 < ratio <= stab.JUMP_RATIO):
                out.converged = False
                out.rejected = out.message = (f"the step jumped to another branch (conjugate displacement "
                                              f"{ratio:.3g} times its linear prediction)")
        return out

    for it in range(opts.max_iterations + 1):
        if fam is not None:
            asm.groups[am.cable_index] = base_cab.with_forces(fam[am.cable_family])
        r = (asm.internal(x, R) - loads)[asm.free]
        res = float(np.linalg.norm(r * scale_rows)) / force_ref
        c = np.zeros(0)
        if m:
            c, G = _constraints(am, x, R, unk, asm)
        cnorm = float(np.max(np.abs(c))) if c.size else 0.0
        if not np.isfinite(res):
            return outcome(False, it, "diverged (non-finite residual)")
        stalled = res < opts.stall_tol and (last_du < 1e-11 * lc or res > 0.3 * prev_res)
        if cnorm < opts.constraint_tol and (res < opts.tol or stalled):
            return outcome(True, it)
        prev_res = res
        if it == opts.max_iterations:
            break
        K = asm.tangent(x, R)
        if m:
            S = _family_sensitivity(am, x, unk.families, asm)
            J = np.zeros((asm.n_free + m, asm.n_free + m))
            J[:asm.n_free, :asm.n_free] = K
            J[:asm.n_free, asm.n_free:] = S
            J[asm.n_free:, :asm.n_free] = G
            rhs = -np.concatenate([r, c])
        else:
            J, rhs = K, -r
        if watch:
            # every iterate keeps the inertia of the stable path (checks (iii) of the stability module):
            # in the bisection (strict) an iterate past it marks the target as beyond the critical point,
            # otherwise the step is only halved (a large step may wander on a stable path)
            # (counted by LDLᵀ pivots at the path start and in the bisection; otherwise by the sign of
            # det K from the LU of the solve, which flips when one eigenvalue crosses zero: free)
            K_last = K
            first_of_path = monitor["n_ref"] is None
            if first_of_path or monitor.get("strict"):
                inert = stab.tangent_inertia(K)
                count = inert.negative + inert.zero
                if first_of_path:
                    monitor["n_ref"] = count
                if count != monitor["n_ref"]:
                    msg = "an iterate left the stable region"
                    return _Outcome(x, R, fam, False, it, res, msg, inertia=count,
                                    rejected=msg if monitor.get("strict") else "")
            rhs = np.column_stack([rhs, monitor["dload"]])
        try:
            if watch:
                lu, piv = sla.lu_factor(J, check_finite=False)
                if not np.all(np.isfinite(lu)) or np.abs(np.diag(lu)).min(initial=np.inf) == 0.0:
                    raise np.linalg.LinAlgError("singular")
                swaps = int(np.count_nonzero(piv != np.arange(piv.size)))
                sign = (-1.0) ** swaps * float(np.prod(np.sign(np.diag(lu))))
                if monitor.get("det_sign") is None:
                    monitor["det_sign"] = sign
                elif sign != monitor["det_sign"]:
                    return _Outcome(x, R, fam, False, it, res, "an iterate left the stable region (det K changed "
                                    "sign)", inertia=count)
                sol = sla.lu_solve((lu, piv), rhs, check_finite=False)
            else:
                sol = np.linalg.solve(J, rhs)
        except np.linalg.LinAlgError:
            return outcome(False, it, "singular tangent (a mechanism or a slack cable system)")
        if watch:
            sol, lin = sol[:, 0], sol[:, 1]
            first = not comp
            comp = [lin] if not comp else [comp[0], lin]
            if monitor.get("comp_start") is None:
                monitor["comp_start"] = lin
            d0 = sol[:asm.n_free]
            if first and (
                    np.abs(d0[rot_mask]).max(initial=0.0) > stab.LEAP_ROTATION
                    or np.abs(d0[~rot_mask]).max(initial=0.0) > stab.LEAP_TRANSLATION * extent):
                # trust region (check (iv)): a larger first correction can leap over a snap-through
                msg = "the first Newton correction is too large to certify the step (halved)"
                return _Outcome(x, R, fam, False, it, res, msg, inertia=count,
                                rejected=msg if monitor.get("strict") else "")
        if not np.all(np.isfinite(sol)):
            return outcome(False, it, "non-finite Newton increment")
        du = sol[:asm.n_free]
        w = np.abs(du[rot_mask])
        t = np.abs(du[~rot_mask])
        step = 1.0
        if w.size and w.max() > 0.3:
            step = min(step, 0.3 / w.max())
        if t.size and t.max() > 0.5 * lc * 10:
            step = min(step, 5.0 * lc / t.max())
        x, R = asm.apply(x, R, step * du)
        last_du = step * float(np.max(np.abs(du))) if du.size else 0.0
        path_du += last_du
        if m:
            fam = fam.copy()
            fam[unk.families] += step * sol[asm.n_free:]
    return outcome(False, opts.max_iterations,
                   f"no convergence in {opts.max_iterations} Newton iterations (relative residual {res:.3g})")


def _continuation(solve_at, x0, R0, forces0, opts: NewtonOptions, extrapolate_forces=None, max_step=1.0,
                  locate=None):
    """Path following in a parameter t from 0 to 1 with adaptive steps.

    ``solve_at(t, x, R, forces) -> _Outcome``. On failure the step is halved (down to ``min_step``);
    after a converged step in few iterations it grows by ``growth`` (up to ``max_step``). With force
    unknowns, a converged step whose forces differ from the prediction by more than a factor 2 is
    treated as a jump to another branch of equilibria and retried with a smaller step.

    Watched paths (``locate`` given, load cases): ``solve_at(t, x, R, forces, t_from, base)`` with
    ``base`` the last accepted outcome; a step refused by the stability monitor (``out.rejected``)
    or a step cut below ``min_step`` calls ``locate(t_lo, x, R, base, t_hi, out)`` -> (CriticalPoint
    | None, t, (x, R, outcome)); a confirmed critical point ends the path (``out.critical``); a
    refused step that was only too large (false alarm) goes on from the state returned, while a
    step-cut failure that is no critical point stays a plain failure (``min_step`` is respected).
    Returns (outcome, steps, iterations, t reached).
    """
    t = 0.0
    dt = min(opts.initial_step, max_step)
    x, R, forces = x0, R0, forces0
    total_it = 0
    steps = 0
    last = None
    while t < 1.0 - 1e-14:
        t_new = min(1.0, t + dt)
        guess = forces if extrapolate_forces is None else extrapolate_forces(forces, t, t_new)
        out = solve_at(t_new, x, R, guess) if locate is None else solve_at(t_new, x, R, guess, t, last)
        total_it += out.iterations
        jumped = False
        if out.converged and guess is not None and out.family_forces is not None and t > 0:
            g = np.asarray(guess, float)
            f = np.asarray(out.family_forces, float)
            big = np.abs(g) > 1e-9 * np.max(np.abs(g))
            jumped = bool(np.any(np.abs(f[big] / g[big] - 1.0) > 1.0))
        if out.converged and not jumped:
            t, x, R, forces = t_new, out.x, out.R, out.family_forces
            steps += 1
            last = out
            if out.iterations <= 6:
                dt = min(dt * opts.growth, max_step)
            continue
        if jumped:
            out.converged = False
            out.message = "the force unknowns jumped to another branch of equilibria"
        if locate is not None and (out.rejected or 0.5 * dt < opts.min_step):
            cp, t_r, (x_r, R_r, out_r) = locate(t, x, R, last, t_new, out)
            total_it += cp.evaluations if cp is not None else 0
            if cp is None and out.rejected:   # false alarm: the step was too large, the path goes on
                t, x, R, last = t_r, x_r, R_r, out_r
                steps += 1
                dt = max(0.5 * dt, opts.min_step)
                continue
            if cp is not None and cp.kind:      # a confirmed critical point ends the path
                out.converged = False
                out.critical = cp
                out.message = cp.describe()
                return out, steps, total_it, cp.lower
        dt *= 0.5
        if dt < opts.min_step:
            out.message = (f"{out.message}; step cut below {opts.min_step:g} of the path at "
                           f"{t:.4g} (limit point or mechanism?)")
            return out, steps, total_it, t
    return last, steps, total_it, t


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
    (cables locked) TiedArchModel; ``newton_iterations`` total, ``newton_steps`` total load/force
    steps; ``timings`` [s].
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
    n0, nN, nm = int(am.rod_nodes[0]), int(am.rod_nodes[-1]), int(am.mid_node)
    a = float(x[0, nN] - x[0, n0])
    f = float(x[1, nm] - 0.5 * (x[1, n0] + x[1, nN]))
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
    Ra, Rb = R[:, :, bn[0]], R[:, :, bn[1]]
    fe = beam.end_forces(x[:, bn[0]], x[:, bn[1]], Ra, Rb)
    n_sp = fe[6:9]                                   # spatial force, constant along the element
    Na = np.einsum("kin,kn->in", Ra, n_sp)
    Nb = np.einsum("kin,kn->in", Rb, n_sp)
    Ma = np.einsum("kin,kn->in", Ra, -fe[3:6])       # section moment at the first node: -m_i
    Mb = np.einsum("kin,kn->in", Rb, fe[9:12])       # ... at the second node: m_j
    return np.vstack([Na[0], Nb[0]]), np.vstack([Na[1], Nb[1]]), np.vstack([Ma[2], Mb[2]])


def state_of(am: TiedArchModel, asm: _Assembler, x, R, name: str, loads, iterations=0, steps=0) -> ArchState:
    """Post-process a converged state into an :class:`ArchState`."""
    groups = asm.groups
    beam = groups[am.beam_index]
    cab = groups[am.cable_index]
    dev = groups[am.deviator_index]
    bn = beam.nodes
    Ra, Rb = R[:, :, bn[0]], R[:, :, bn[1]]
    sr = beam.section_resultants(x[:, bn[0]], x[:, bn[1]], Ra, Rb)
    N_ends, V_ends, M_ends = _element_end_section_forces(beam, x, R)
    cn = cab.nodes
    cf = cab.axial_force(x[:, cn[0]], x[:, cn[1]])
    slack = cab.is_slack(x[:, cn[0]], x[:, cn[1]])
    dn = dev.nodes
    if hasattr(dev, "axial_force"):
        df = dev.axial_force(x[:, dn[0]], x[:, dn[1]])
    else:
        dsr = dev.section_resultants(x[:, dn[0]], x[:, dn[1]], R[:, :, dn[0]], R[:, :, dn[1]])
        n_sp = np.einsum("ijn,jn->in", dsr["frame"], dsr["force"])  # spatial force, projected on the chord
        _, e_dev = chord(x[:, dn[0]], x[:, dn[1]])
        df = np.einsum("in,in->n", n_sp, e_dev)
    internal = asm.internal(x, R)
    reac = internal - loads
    reac[asm.free] = 0.0
    a, f = _geometry(am, x)
    s_mid = 0.5 * (am.rod_s[:-1] + am.rod_s[1:])
    n_add = len(am.params.added_members)
    add_f, add_slack = np.zeros(n_add), np.zeros(n_add, bool)
    for gi, ids in ((am.added_strut_index, am.added_strut_ids), (am.added_cable_index, am.added_cable_ids)):
        if gi is not None:
            g = groups[gi]
            gn = g.nodes
            add_f[ids] = g.axial_force(x[:, gn[0]], x[:, gn[1]])
            if hasattr(g, "is_slack"):
                add_slack[ids] = g.is_slack(x[:, gn[0]], x[:, gn[1]])
    return ArchState(name=name, x=x, frames=R, cable_forces=cf, cable_slack=slack, deviator_forces=df,
                     rod_s=s_mid, rod_xy=sr["midpoint"][:2].copy(), N=sr["force"][0].copy(),
                     V=sr["force"][1].copy(), M=sr["moment"][2].copy(), reactions=reac, span=a, rise=f,
                     rise_to_span=f / a, deviator_cosines=_deviator_cosines(am, x, R),
                     iterations=iterations, steps=steps, load_total=loads.sum(axis=1), added_forces=add_f,
                     added_slack=add_slack, node_s=am.rod_s.copy(), node_xy=x[:2, am.rod_nodes].copy(),
                     N_ends=N_ends, V_ends=V_ends, M_ends=M_ends)


# ====================================================================== activation
def _initial_T0(p: TiedArchParams) -> float:
    """Starting T0 for a rise-to-span target: the force of a shallow arch, f/a = min(target, 0.03), by the
    Table 24 scaling f/a ~ 0.0096 T0 L^2 / EI (thesis proportions). The continuation on f/a then
    takes the arch to the target (starting shallow keeps the first force path easy)."""
    return min(float(p.rise_to_span), 0.03) * float(p.EI) / (0.0096 * p.rod_length**2)


def _initial_state(am: TiedArchModel):
    """Start of the activation solve: the flat model, or ``params.initial_shape``."""
    x0, R0 = am.model.positions.copy(), am.model.frames.copy()
    shape = am.params.initial_shape
    if shape is None:
        return x0, R0
    s, xs, ys, th, tips = (np.asarray(v, float) for v in shape)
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


@_single_threaded_blas
def activate(am: TiedArchModel, opts: NewtonOptions = NewtonOptions()):
    """Activation stage: solve the prestressed equilibrium (with the force unknowns of the targets).

    Phase A steps the prescribed forces from zero (T0 and the given inner forces; the inner forces
    are unknowns with ``perpendicular``); with a ``rise_to_span`` target, phase B then moves the f/a
    target from the value reached to the requested one with T0 unknown as well.

    Returns (state, locked TiedArchModel, family_forces, iterations, steps). Raises DesignError for
    infeasible targets (a cable that would have to push); returns ``state=None`` with a message in the
    second slot on non-convergence, including an f/a target not reached (``(None, message, None,
    iterations, steps)``).
    """
    p = am.params
    forces_in = np.asarray(p.cable_forces, float)
    nf = forces_in.size  # families: symmetric pairs, or one per cable
    fam_target = forces_in.copy()
    asm = _Assembler(am.model, opts.fd_step)
    loads = np.zeros((6, am.model.n_nodes))
    x0, R0 = _initial_state(am)
    if p.initial_shape is not None:
        opts = replace(opts, initial_step=1.0)
    unknown = list(range(1, nf)) if (p.perpendicular and nf > 1) else []
    total_it = 0
    total_steps = 0
    T0_target = fam_target[0]
    if p.rise_to_span is not None and not T0_target > 0:
        T0_target = _initial_T0(p)
        fam_target = fam_target.copy()
        fam_target[0] = T0_target
        fam_target[1:] = np.where(fam_target[1:] > 0, fam_target[1:], T0_target)
    if not T0_target > 0:
        raise DesignError("the outer cable force T0 must be positive", key="activation.cable_forces")
    ratio0 = np.where(fam_target > 0, fam_target / T0_target, 1.0)
    unk = _Unknowns(unknown, bool(unknown), None)

    def solve_a(t, x, R, guess):
        fam = t * fam_target if guess is None else guess.copy()
        fam[[k for k in range(nf) if k not in unknown]] = t * fam_target[[k for k in range(nf) if k not in unknown]]
        return _newton(am, asm, x, R, loads, fam, unk if unknown else None, opts, max(t * T0_target, 1e-12))

    def extrap(forces, t, t_new):
        if forces is None or t <= 0:
            return t_new * T0_target * ratio0
        return forces * (t_new / t)

    out, steps, its, t_end = _continuation(solve_a, x0, R0, None, opts, extrap)
    total_it += its
    total_steps += steps
    if out is None or not out.converged:
        return None, (out.message if out else "activation failed"), None, total_it, total_steps
    x, R, fam_final = out.x, out.R, out.family_forces
    if p.rise_to_span is not None:
        a0, f0 = _geometry(am, x)
        c0 = f0 / a0
        target = float(p.rise_to_span)
        unk_b = _Unknowns([0] + unknown, bool(unknown), target)

        def solve_b(t, x, R, guess):
            c_t = c0 + t * (target - c0)
            u = _Unknowns(unk_b.families, unk_b.perpendicular, c_t)
            return _newton(am, asm, x, R, loads, guess, u, opts, max(float(guess[0]), 1e-12))

        def extrap_b(forces, t, t_new):
            c_old = c0 + t * (target - c0)
            c_new = c0 + t_new * (target - c0)
            return forces * (c_new / c_old) if c_old > 0 else forces

        # f/a moves by at most 0.06 per step (continuation on the shape; keeps to one branch)
        out, steps, its, t_end = _continuation(solve_b, x, R, fam_final, opts, extrap_b,
                                               max_step=min(1.0, 0.06 / max(abs(target - c0), 1e-12)))
        total_it += its
        total_steps += steps
        if out is None or not out.converged:
            msg = out.message if out else "activation failed"
            return (None, f"rise-to-span target {target:g} not reached (from {c0:.4g}, at {c0 + t_end * (target - c0):.4g}):"
                    f" {msg}", None, total_it, total_steps)
        x, R, fam_final = out.x, out.R, out.family_forces
    if np.any(fam_final < 0):
        k = int(np.flatnonzero(fam_final < 0)[0])
        raise DesignError(f"the targets need a negative force T{k} = {fam_final[k] / 1e3:.4g} kN in cable family "
                          f"{k}: a cable would have to push", key="activation")
    asm.groups[am.cable_index] = am.cables.with_forces(np.asarray(fam_final)[am.cable_family])
    state = state_of(am, asm, x, R, "activation", loads, total_it, total_steps)
    cab = asm.groups[am.cable_index]
    locked = cab.lock(x[:, cab.nodes[0]], x[:, cab.nodes[1]])
    am_locked = am.with_cables(locked)
    am_locked.model = am_locked.model.with_state(x, R)
    return state, am_locked, np.asarray(fam_final, float), total_it, total_steps


@_single_threaded_blas
def analyse_load_case(am_locked: TiedArchModel, loads: np.ndarray, name: str, opts: NewtonOptions = NewtonOptions(),
                      removed_cables=()):
    """Apply nodal loads (6, n) [N] on the activated, locked model (its positions/frames are the
    activated state). ``removed_cables``: indices of cables removed in this stage (e.g. a cable
    failure): their forces at the start are applied as external loads that are ramped to zero with the
    load path (the usual element-removal technique), and they are reported slack. Returns
    (ArchState | None, message, iterations, steps, load factor reached)."""
    am = am_locked
    x0, R0 = am.model.positions.copy(), am.model.frames.copy()
    path_loads = loads
    start_loads = np.zeros_like(loads)
    removed = np.asarray(removed_cables, int).reshape(-1)
    if removed.size:
        cab = am.cables
        if np.any(removed < 0) or np.any(removed >= cab.n_elements):
            raise DesignError(f"removed cable index out of range 0..{cab.n_elements - 1}", key=f"load_cases.{name}")
        f_rem = np.zeros(6 * am.model.n_nodes)
        nodes = cab.nodes[:, removed]
        fe = cab.subset(removed).end_forces(x0[:, nodes[0]], x0[:, nodes[1]])
        n = am.model.n_nodes
        idx = np.concatenate([np.arange(6)[:, None] * n + nodes[0][None, :], np.arange(6)[:, None] * n + nodes[1][None, :]])
        f_rem += np.bincount(idx.ravel(), weights=fe.ravel(), minlength=6 * n)
        start_loads = -f_rem.reshape(6, n)  # what the removed cables exerted, as external loads
        L0 = cab.rest_length.copy()
        L0[removed] = 1e30  # permanently slack: carries nothing
        am = am.with_cables(replace(cab, rest_length=L0))
    asm = _Assembler(am.model, opts.fd_step)
    ref = max(float(np.max(np.abs(loads))), float(np.max(am_locked.cables.axial_force(
        x0[:, am_locked.cables.nodes[0]], x0[:, am_locked.cables.nodes[1]]))), 1e-12)
    # stability watch (NewtonOptions.stability): the load path is t -> t path_loads + (1 - t) start_loads
    dload = (path_loads - start_loads)[asm.free]
    path = {"n_ref": None, "comp_start": None, "det_sign": None}

    def solve_at(t, x, R, _, t_from=None, base=None, strict=False):
        mon = None
        if t_from is not None:
            mon = {"dload": dload, "dt": t - t_from, "n_ref": path["n_ref"], "comp_start": path["comp_start"],
                   "comp_base": None if base is None else base.compliance, "strict": strict,
                   "det_sign": path["det_sign"]}
        out = _newton(am, asm, x, R, t * path_loads + (1.0 - t) * start_loads, None, None, opts, ref, mon)
        if mon is not None:   # the first tangent of the path (the activated state) sets the references
            path["n_ref"] = mon["n_ref"] if path["n_ref"] is None else path["n_ref"]
            path["comp_start"] = mon["comp_start"] if path["comp_start"] is None else path["comp_start"]
            path["det_sign"] = mon["det_sign"] if path["det_sign"] is None else path["det_sign"]
        return out

    def locate(t_lo, x, R, base, t_hi, failed):
        from bendact_cli.mechanics.solvers import stability as stab

        def advance(t_from, state, t_to):
            out = solve_at(t_to, state[0], state[1], None, t_from, state[2], strict=True)
            return out.converged, (out.x, out.R, out)

        cp, t_r, st = stab.locate_critical_point(advance, t_lo, (x, R, base), t_hi, rtol=opts.critical_rtol)
        if cp is None:
            return None, t_r, st
        xl, Rl, _ = cp.state
        scale = np.where(np.arange(6)[:, None] < 3, 1.0, 1.0 / asm.lc) * np.ones((6, asm.n_nodes))
        scale = scale[asm.free]
        mu0, _ = stab.lowest_mode(asm.tangent(x0, R0), scale)
        kind, cp.alignment, mu = stab.classify_critical_point(asm.tangent(xl, Rl), dload, scale,
                                                              mu_floor=np.sqrt(opts.critical_rtol) * abs(mu0))
        cp.stiffness_ratio = mu / mu0 if mu0 else float("nan")
        cp.negative = int(path["n_ref"] or 0)
        # a step-cut failure far from any loss of stiffness is not a critical point (slack cables, ...)
        cp.kind = kind if (failed.rejected or abs(cp.stiffness_ratio) < 0.2) else ""
        return cp, cp.lower, cp.state

    out, steps, its, t_end = _continuation(solve_at, x0, R0, None, opts,
                                           locate=locate if opts.stability else None)
    if out is not None and out.critical is not None:
        cp = out.critical
        msg = (f"load case {name!r}: {cp.describe('load factor')} of the load case — the tangent stiffness "
               f"stops being positive definite there ({'snap-through' if cp.kind == 'limit point' else 'buckling'}; "
               f"lowest stiffness {cp.stiffness_ratio:.2g} of the activated state's), so load control "
               f"cannot pass it: not an ordinary state beyond")
        return None, msg, its, steps, cp.lower
    if out is None or not out.converged:
        msg = out.message if out else "no converged step"
        return None, f"load case {name!r}: {msg} (reached {t_end:.3g} of the load)", its, steps, t_end
    return state_of(am, asm, out.x, out.R, name, loads, its, steps), "", its, steps, 1.0


@_single_threaded_blas
def analyse_tied_arch(params: TiedArchParams, load_cases=(), *, options: NewtonOptions = NewtonOptions(),
                      keep_states: bool = True) -> TiedArchResult:
    """Activation + every load case of a planar tied arch: the lean entry point for sweeps / GA.

    Parameters
    ----------
    params: TiedArchParams (SI units)
    load_cases: iterable of :class:`bendact_cli.design.loads.LoadCaseDef` (built on the rod mesh)
    options: Newton controls
    keep_states: keep full states (positions, frames) of every case (set False in sweeps to save memory;
        the section forces and deflections are always kept)

    Returns
    -------
    TiedArchResult with ``status`` 0 (converged), 2 (infeasible input / target: DesignError message,
    e.g. overlapping deviators, a cable that would have to push, an unreachable rise-to-span) or 3 (a
    Newton solve did not converge; the activation or the cases converged so far are kept). This
    function does not raise for an infeasible or non-converged point. BLAS runs on one thread during
    the call (threadpoolctl, restored on return): the dense solves are small, threads only cost.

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
    try:
        am = build_tied_arch(params)
        act, am_locked, fam, its, steps = activate(am, options)
    except DesignError as exc:
        return TiedArchResult(False, STATUS_INFEASIBLE, exc.one_line(), timings={"total": time.perf_counter() - t0})
    t1 = time.perf_counter()
    if act is None:
        return TiedArchResult(False, STATUS_NOT_CONVERGED, f"activation: {am_locked}", newton_iterations=its,
                              newton_steps=steps, timings={"activation": t1 - t0, "total": t1 - t0})
    try:
        am_locked = insert_members(am_locked)  # members added after activation, stress-free
    except DesignError as exc:
        return TiedArchResult(False, STATUS_INFEASIBLE, exc.one_line(), timings={"total": time.perf_counter() - t0})
    result = TiedArchResult(True, STATUS_OK, "converged", activation=act, family_forces=fam, arch=am_locked,
                            newton_iterations=its, newton_steps=steps, flat_positions=am.model.positions)
    stations = am_locked.station_nodes()
    x_act = act.x
    for case in load_cases:
        try:
            loads = nodal_loads(case, am_locked.rod_nodes, am_locked.rod_s, am_locked.model.n_nodes,
                                params.rod_mass_per_length)
        except DesignError as exc:
            result.success, result.status, result.message = False, STATUS_INFEASIBLE, exc.one_line()
            break
        try:
            st, msg, its, steps, lf = analyse_load_case(am_locked, loads, case.name, options,
                                                        getattr(case, "removed_cables", ()))
        except DesignError as exc:
            result.success, result.status, result.message = False, STATUS_INFEASIBLE, exc.one_line()
            break
        result.newton_iterations += its
        result.newton_steps += steps
        if st is None:
            result.success, result.status, result.message = False, STATUS_NOT_CONVERGED, msg
            result.failed_case, result.load_factor_reached = case.name, lf
            break
        result.cases[case.name] = st
        result.deflections[case.name] = {k: float(x_act[1, v] - st.x[1, v]) for k, v in stations.items()}
        if not keep_states:
            st.x = st.x[:, am_locked.rod_nodes].copy()
            st.frames = None
    t2 = time.perf_counter()
    result.timings = {"activation": t1 - t0, "load_cases": t2 - t1, "total": t2 - t0}
    return result
