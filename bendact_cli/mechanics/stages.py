"""Staged analysis: a list of stages run on a :class:`~bendact_cli.mechanics.structure.Structure`.

Each :class:`Stage` starts from the state left by the previous one (or by the stage named in
``start_from``, e.g. every load case from the erected state) and may

* ``add`` members (:class:`AddMember`): stress free in the current geometry, or with a given
  unstressed length (reached gradually over the stage: the rest length is ramped from the current
  distance), or — cables — as jacks with a force (ramped from zero);
* ``remove`` members (names, or ``(name, element indices)``): the member is deleted and the forces
  it exerted at the stage start are applied as external loads ramped to zero over the stage
  (forces released gradually);
* ``jack`` cables (:class:`Jack`): force mode with a prescribed tension, ramped from the current one;
* ``shorten`` cables or struts (:class:`Shorten`): unstressed length ramped to a prescribed value;
* ``lock`` cables (names): every jack element keeps the length it has at the stage start
  (L0 = L / (1 + T/EA), so the force is continuous);
* change ``supports`` (:class:`Support`): hold DoFs, move held nodes (positions / frames ramped), or
  release DoFs (the reaction is released gradually, like a removed member);
* replace the loads (``loads`` (6, n) [N, N m]) or add to them (``add_loads``), ramped from the
  previous loads;
* solve ``targets`` (:class:`Target`: a rise-to-span, a deviator perpendicular to the rod, a
  distance, ...) with as many ``unknowns`` (:class:`Unknown`: jack forces or cable lengths of chosen
  elements), by the bordered Newton of :mod:`~bendact_cli.mechanics.solvers.bordered`.

``solver="newton"`` follows the stage's path with adaptive steps; ``solver="dr"`` (dynamic
relaxation, ``solve_dr``) imposes the end of the stage at once, for far starts (no unknowns).

The history: :func:`run_stages` returns a :class:`StagedResult` (status, message, one
:class:`StageState` per converged stage: the structure after the stage, its reactions, loads, the
state of every member and the unknowns).
"""

from __future__ import annotations

import copy
import functools
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.elements.truss import Truss, chord
from bendact_cli.mechanics.model import BeamSection
from bendact_cli.mechanics.solvers.bordered import (BorderedPath, ParametricGroup, solve_path,
                                                    with_active_dof_tangents)
from bendact_cli.mechanics.structure import (Member, RigidLink, Structure, _dof_rows, member_axial_force,
                                             rod_axial_force)

__all__ = ["AddMember", "Jack", "Shorten", "Support", "Target", "Unknown", "Stage", "MemberState",
           "StageState", "StagedResult", "run_stages", "member_states"]


# ====================================================================== stage actions
@dataclass(frozen=True)
class AddMember:
    """A member added at the start of a stage.

    kind "rod" (``section``), "strut" / "cable" (``EA`` [N]) or "joint" (``joint`` "rigid" / "pinned",
    ``stiffness_factor``); nodes (2, k). ``rest_length`` (k,) [m]: None = stress free as placed (cables:
    just taut); given = reached over the stage. ``force`` (cables): jacks pulling ``force`` [N]
    (ramped from 0). ``breaking_force`` [N] for cable checks.
    """

    name: str
    kind: str
    nodes: np.ndarray
    EA: float | np.ndarray | None = None
    section: BeamSection | None = None
    rest_length: np.ndarray | None = None
    force: float | np.ndarray | None = None
    breaking_force: float | np.ndarray = float("nan")
    joint: str = "rigid"
    stiffness_factor: float = 1e3


@dataclass(frozen=True)
class Jack:
    """Cable elements ``elements`` (default all) of member ``member`` pull ``force`` [N] (scalar or
    per element) at the end of the stage (ramped from their current tension)."""

    member: str
    force: float | np.ndarray
    elements: np.ndarray | None = None


@dataclass(frozen=True)
class Shorten:
    """Unstressed length of ``elements`` of cable / strut ``member`` ramped to ``rest_length`` [m]."""

    member: str
    rest_length: float | np.ndarray
    elements: np.ndarray | None = None


@dataclass(frozen=True)
class Support:
    """Support change of nodes ``nodes``: ``release`` the DoFs ``dofs`` (reactions released gradually),
    or hold them, with held nodes moved to ``position`` (3,) [m] / by ``move`` (3,) [m] and frames to
    ``frame`` (3, 3) (needs all rotations held); unspecified targets stay where they are."""

    nodes: int | np.ndarray
    dofs: str | tuple = "all"
    position: np.ndarray | None = None
    move: np.ndarray | None = None
    frame: np.ndarray | None = None
    release: bool = False


@dataclass(frozen=True)
class Target:
    """A target of the bordered solve: ``quantity`` (a target object of
    :mod:`~bendact_cli.mechanics.solvers.bordered`: RiseToSpan, Perpendicular, Distance,
    Combination, ...) reaches ``value`` at the end of the stage (ramped from its value at the stage
    start when ``ramp``; otherwise held at ``value`` along the whole stage)."""

    quantity: object
    value: float
    ramp: bool = True


@dataclass(frozen=True)
class Unknown:
    """A bordered unknown μ: ``kind`` "force" (jack tension T_e = μ w_e [N]) or "length" (unstressed
    length L0_e = μ w_e [m]) of ``elements`` (default all) of cable member ``member``, w = ``weights``
    (default 1). ``guess``: μ at the end of the stage (default: from a Jack / Shorten of the same
    elements in the stage, else the current value)."""

    member: str
    kind: str = "force"
    elements: np.ndarray | None = None
    weights: np.ndarray | float = 1.0
    guess: float | None = None


@dataclass(frozen=True)
class Stage:
    """One stage (see the module docstring). ``options``: keyword settings of the solver
    (``solve_path``: tol, target_tol, initial_step, max_step, min_step, ...; plus ``max_target_step``:
    the largest change of a target value per step; ``solve_dr``: its own). ``initial_state``:
    (x (3, n), frames (3, 3, n)) to start the stage from instead of the inherited state (e.g. a
    designed shape near the wanted equilibrium); the members' unstressed references are kept, and
    members added / locked in the stage refer to this state."""

    name: str
    add: tuple = ()
    remove: tuple = ()
    jack: tuple = ()
    shorten: tuple = ()
    lock: tuple = ()
    supports: tuple = ()
    loads: np.ndarray | None = None
    add_loads: np.ndarray | None = None
    targets: tuple = ()
    unknowns: tuple = ()
    solver: str = "newton"
    options: dict = field(default_factory=dict)
    start_from: str | None = None
    initial_state: tuple | None = None


# ====================================================================== results
@dataclass
class MemberState:
    """State of one member after a stage: ``kind``, ``nodes`` (2, n_el), ``axial_force`` (n_el,) [N]
    (tension +; rods: material N1 at the Gauss points); cables: ``slack`` (n_el,) bool, ``jack``
    (n_el,) bool (force mode), ``rest_length`` (n_el,) [m] (the locked length L / (1 + T/EA) for
    jacks); struts: ``rest_length``; rods: ``section_forces`` (6, n_el) material (N1, V2, V3, T, M2, M3)
    [N, N m] at the Gauss points and ``midpoints`` (3, n_el) [m]."""

    kind: str
    nodes: np.ndarray
    axial_force: np.ndarray
    slack: np.ndarray | None = None
    jack: np.ndarray | None = None
    rest_length: np.ndarray | None = None
    section_forces: np.ndarray | None = None
    midpoints: np.ndarray | None = None


@dataclass
class StageState:
    """A converged stage: ``structure`` after it (positions/frames = the state), ``reactions`` (6, n)
    and ``loads`` (6, n) [N, N m], ``members`` {name: MemberState}, ``unknowns`` (m,) and ``targets``
    (m,) values reached, solver ``iterations`` / ``steps``, ``residual``, ``wall_time`` [s];
    ``negative_eigenvalues`` (steps,): n₋ + n₀ of the tangent at each converged step (Newton stages;
    the stability watch of ``solve_path``: recorded, and only a load-controlled stage is stopped);
    ``history`` / ``snapshots`` / ``message``: the stage solver's (``SolverResult.history``: one entry
    per Newton iteration or DR step, stage-local step numbers; ``snapshots`` [(step, x (3, n))])."""

    name: str
    structure: Structure
    reactions: np.ndarray
    loads: np.ndarray
    members: dict
    unknowns: np.ndarray
    targets: np.ndarray
    iterations: int
    steps: int
    residual: float
    wall_time: float
    solver: str = "newton"
    negative_eigenvalues: np.ndarray | None = None
    history: dict | None = None
    snapshots: list | None = None
    message: str = ""

    @property
    def x(self):
        return self.structure.positions

    @property
    def frames(self):
        return self.structure.frames

    def equilibrium_error(self) -> float:
        """Global equilibrium: |Σ reactions + Σ loads| (force components) [N] relative to the larger of
        Σ|loads| + Σ|reactions| and the largest member axial force (a self-stressed stage, e.g. an
        activation by jacks, has no loads and no reactions)."""
        tot = self.reactions[:3].sum(axis=1) + self.loads[:3].sum(axis=1)
        ref = max(np.abs(self.loads[:3]).sum() + np.abs(self.reactions[:3]).sum(),
                  max((float(np.abs(m.axial_force).max(initial=0.0)) for m in self.members.values()), default=0.0))
        return float(np.abs(tot).max() / ref) if ref > 0 else 0.0


@dataclass
class StagedResult:
    """Outcome of :func:`run_stages`: ``success`` / ``status`` (0 converged, 2 bad input or stopped by
    the hook, 3 a stage did not converge) / ``message``; ``states``: one StageState per converged stage
    (the stages done, also on failure); ``failed_stage`` name; ``wall_time`` [s]; ``partial``: the
    stable part of a load stage stopped at a critical point (its last stable state, loads at the load
    factor reached, ``critical`` the :class:`~.solvers.stability.CriticalPoint`), else None;
    ``failed``: the solver result of the stage that did not converge (its last state, status, history
    up to the failure), else None."""

    success: bool
    status: int
    message: str
    states: list
    failed_stage: str | None = None
    wall_time: float = 0.0
    partial: StageState | None = None
    critical: object = None
    failed: object = None

    def state(self, name: str) -> StageState:
        for s in self.states:
            if s.name == name:
                return s
        raise KeyError(name)

    @property
    def final(self) -> StageState:
        return self.states[-1]


class _LazyMembers(dict):
    """The ``members`` of a StageState: a dict {name: MemberState} evaluated on first use (an optimiser
    reads the members of a few stages only; each evaluation costs the section resultants of the rods)."""

    def __init__(self, structure: Structure):
        super().__init__()
        self._structure = structure

    def _fill(self):
        if getattr(self, "_structure", None) is not None:
            st, self._structure = self._structure, None
            dict.update(self, member_states(st))
        return self


def _lazy(name):
    def method(self, *args, **kwargs):
        return getattr(dict, name)(self._fill(), *args, **kwargs)
    method.__name__ = name
    return method


for _name in ("__getitem__", "__iter__", "__len__", "__contains__", "__repr__", "__eq__", "__ne__", "keys",
              "values", "items", "get", "copy", "__reversed__", "__or__", "__reduce__", "__reduce_ex__"):
    setattr(_LazyMembers, _name, _lazy(_name))
del _name


def member_states(structure: Structure, x=None, frames=None) -> dict:
    """{name: MemberState} of every member at (x, frames) (default: the structure's state)."""
    x = structure.positions if x is None else x
    F = structure.frames if frames is None else frames
    out = {}
    for mb in structure.members:
        g = mb.group
        nodes = mb.nodes
        xa, xb = x[:, nodes[0]], x[:, nodes[1]]
        if mb.kind == "rod":   # the section resultants once, for the axial force and the section forces
            sr = g.section_resultants(xa, xb, F[:, :, nodes[0]], F[:, :, nodes[1]])
            st = MemberState("rod", nodes.copy(), rod_axial_force(sr, xa, xb) if mb.n_elements else np.zeros(0))
            st.section_forces = np.concatenate([sr["force"], sr["moment"]])
            st.midpoints = sr["midpoint"]
            out[mb.name] = st
            continue
        st = MemberState(mb.kind, nodes.copy(), member_axial_force(mb, x, F) if mb.n_elements else np.zeros(0))
        if mb.kind == "cable":
            st.slack = g.is_slack(xa, xb)
            st.jack = g.force_mode.copy()
            L, _ = chord(xa, xb)
            st.rest_length = np.where(g.force_mode, L / (1.0 + np.nan_to_num(g.prescribed_force) / g.EA),
                                      g.rest_length)
        elif mb.kind == "strut":
            st.rest_length = g.rest_length.copy()
        out[mb.name] = st
    return out


# ====================================================================== stage preparation
def _elements(member: Member, elements, where):
    n = member.n_elements
    if type(elements) is np.ndarray and elements.ndim == 1 and elements.dtype == np.intp:
        # (an index array as the design code makes them, e.g. np.flatnonzero: what np.atleast_1d(np.asarray(
        # elements, int)) returns for it, the same object, and its bounds by the reductions min / max run)
        idx = elements
        if idx.size and (np.minimum.reduce(idx) < 0 or np.maximum.reduce(idx) >= n):
            raise DesignError(f"element index out of range 0..{n - 1} of member {member.name!r}", key=where)
        return idx
    idx = np.arange(n) if elements is None else np.atleast_1d(np.asarray(elements, int))
    if idx.size and (idx.min() < 0 or idx.max() >= n):
        raise DesignError(f"element index out of range 0..{n - 1} of member {member.name!r}", key=where)
    return idx


def _cable_tension(g: Cable, x):
    return g.axial_force(x[:, g.nodes[0]], x[:, g.nodes[1]])


class _ParamState:
    """Start / end data of one parametric cable or strut member along a stage."""

    def __init__(self, member: Member, x):
        g = member.group
        self.member = member
        self.kind = member.kind
        n = member.n_elements
        if member.kind == "cable":
            # the jacks' tension is their prescribed force, exactly (the element pass copies it: N = T),
            # so no evaluation of the cables at x is needed
            self.force_mode = g.force_mode.copy()
            self.f0 = np.where(self.force_mode, g.prescribed_force, np.nan)
            self.L00 = g.rest_length.copy()
        else:
            self.force_mode = np.zeros(n, bool)
            self.f0 = np.full(n, np.nan)
            self.L00 = g.rest_length.copy()
        self.f1 = self.f0.copy()
        self.L01 = self.L00.copy()
        self.unknowns: list = []   # (k, idx, weights, kind)
        self.wrapper = ParametricGroup(g)

    def to_force_mode(self, idx, x):
        """Elements idx become jacks at their current tension (continuous)."""
        g = self.member.group
        idx = idx[~self.force_mode[idx]]
        if idx.size == 0:
            return
        if self.kind != "cable":
            raise DesignError(f"only cables can be jacks; {self.member.name!r} is a {self.kind}",
                              key=f"members.{self.member.name}")
        T = _cable_tension(g, x)[idx]
        self.__dict__.pop("_ramp", None)   # (group_at's kept ramp: of the old modes)
        self.force_mode[idx] = True
        self.f0[idx] = T
        self.f1[idx] = T
        self.L00[idx] = np.nan
        self.L01[idx] = np.nan

    def to_length_mode(self, idx, x):
        """Jack elements idx are locked at their current length."""
        idx = idx[self.force_mode[idx]]
        if idx.size == 0:
            return
        g = self.member.group
        L, _ = chord(x[:, g.nodes[0, idx]], x[:, g.nodes[1, idx]])
        L0 = L / (1.0 + self.f0[idx] / g.EA[idx])
        self.__dict__.pop("_ramp", None)   # (group_at's kept ramp: of the old modes)
        self.force_mode[idx] = False
        self.L00[idx] = L0
        self.L01[idx] = L0
        self.f0[idx] = np.nan
        self.f1[idx] = np.nan

    def group_at(self, t, mu):
        """The member's group at path parameter t and unknowns mu: prescribed forces and rest lengths
        ramped from their start to their end values, the unknowns' elements set to mu_k w.

        Called at every Newton iterate of a stage with parameters (``set_parameters``): the ramped
        arrays of the latest t (one per step) are kept with the masked writes of each unknown, so an
        iterate costs two copies and the unknowns' writes; the numbers of :meth:`_group_at_full`
        (a jack force unknown written where the element is a jack, a length unknown where it is not:
        what the ``np.where`` of the force mode keeps). The kept data belong to the stage's
        force modes, start / end values and unknowns: :meth:`to_force_mode` / :meth:`to_length_mode`,
        a new ``f1`` / ``L01`` array or another unknown drop them (``_prepare`` writes into ``f1`` /
        ``L01`` before the stage's first ``group_at``)."""
        key = self.__dict__.get("_ramp")
        if key is None or key[0] != t or key[1] is not self.f1 or key[2] is not self.L01 \
                or key[6] != len(self.unknowns):
            key = self._ramp = self._ramp_at(t)
        pf, rl, writes = key[3], key[4], key[5]
        pf = None if pf is None else pf.copy()
        rl = rl.copy()
        for k, into_force, idx, w in writes:
            if into_force:
                pf[idx] = mu[k] * w
            else:
                rl[idx] = mu[k] * w
        g = _copy_group(self.member.group)
        if pf is not None:
            object.__setattr__(g, "prescribed_force", pf)
        object.__setattr__(g, "rest_length", rl)
        return g

    def _ramp_at(self, t):
        """(t, f1, L01, prescribed forces (n_el,) | None (a strut), rest lengths (n_el,), the unknowns'
        writes ((k, into the forces?, element indices, weights), ...), number of unknowns) at path
        parameter t."""
        f = self.f0 + t * (self.f1 - self.f0)
        L0 = self.L00 + t * (self.L01 - self.L00)
        writes = []
        if self.kind == "cable":
            fm = self.force_mode
            pf, rl = np.where(fm, f, np.nan), np.where(fm, np.nan, L0)
            for k, idx, w, kind in self.unknowns:
                # (the elements the full version's np.where keeps of this unknown's write)
                keep = fm[idx] if kind == "force" else ~fm[idx]
                writes.append((k, kind == "force", idx[keep], np.asarray(w)[keep]))
        else:
            pf, rl = None, L0
            for k, idx, w, kind in self.unknowns:
                if kind == "force":
                    continue   # (a strut's forces are not used: the full version writes a dropped array)
                writes.append((k, False, idx, w))
        return t, self.f1, self.L01, pf, rl, tuple(writes), len(self.unknowns)

    def _group_at_full(self, t, mu):
        """:meth:`group_at` without the kept ramp (the reference the tests compare it with)."""
        f = self.f0 + t * (self.f1 - self.f0)
        L0 = self.L00 + t * (self.L01 - self.L00)
        for k, idx, w, kind in self.unknowns:
            if kind == "force":
                f[idx] = mu[k] * w
            else:
                L0[idx] = mu[k] * w
        g = _copy_group(self.member.group)
        if self.kind == "cable":
            object.__setattr__(g, "prescribed_force", np.where(self.force_mode, f, np.nan))
            object.__setattr__(g, "rest_length", np.where(self.force_mode, np.nan, L0))
        else:
            object.__setattr__(g, "rest_length", L0)
        return g


def _copy_group(g):
    """``copy.copy`` of a parametric member's group, made at every ``set_parameters`` (each Newton
    iterate of a stage with jacks or unknowns): for a Cable or Truss (plain frozen dataclasses) a new
    instance sharing the instance dict's values — what ``copy.copy`` does for them, at a fifth of its
    cost (no ``__reduce_ex__`` round trip); anything else by ``copy.copy``."""
    if type(g) in (Cable, Truss):
        new = object.__new__(type(g))
        new.__dict__.update(g.__dict__)
        return new
    return copy.copy(g)


def _param_state(params: dict, member: Member, x) -> _ParamState:
    """The member's _ParamState in ``params``, made on first use (not ``setdefault``: that would build
    one, with its cable tensions, for every action on the member)."""
    ps = params.get(member.name)
    if ps is None:
        ps = params[member.name] = _ParamState(member, x)
    return ps


def _build_added(spec: AddMember, x, F, structure: Structure, where) -> tuple[Member, np.ndarray | None]:
    """Member stress free at (x, F), and the unstressed length to reach over the stage (or None)."""
    nodes = np.asarray(spec.nodes, int).reshape(2, -1)
    n = x.shape[1]
    if nodes.size and (nodes.min() < 0 or nodes.max() >= n):
        bad = int(nodes.max() if nodes.max() >= n else nodes.min())
        raise DesignError(f"member {spec.name!r} references node {bad}, which does not exist (0..{n - 1})",
                          key=f"{where}.nodes")
    if np.any(nodes[0] == nodes[1]):
        raise DesignError(f"member {spec.name!r} joins a node to itself", key=f"{where}.nodes")
    L, _ = chord(x[:, nodes[0]], x[:, nodes[1]])
    target_L0 = None if spec.rest_length is None else np.broadcast_to(np.asarray(spec.rest_length, float),
                                                                      L.shape).copy()
    if spec.kind == "rod":
        if spec.section is None:
            raise DesignError("a rod needs a section", key=f"{where}.section")
        if target_L0 is not None:
            raise DesignError("added rods are stress free as placed (no rest_length)", key=f"{where}.rest_length")
        return Member(spec.name, "rod", BeamGEM.stress_free(nodes, spec.section, x, F, name=spec.name)), None
    if spec.kind in ("strut", "cable"):
        if spec.EA is None:
            raise DesignError(f"a {spec.kind} needs EA", key=f"{where}.EA")
        if spec.kind == "strut":
            if spec.force is not None:
                raise DesignError("only cables can be jacks", key=f"{where}.force")
            return Member(spec.name, "strut", Truss(nodes, spec.EA, L, spec.name)), target_L0
        if spec.force is not None:
            g = Cable.activated(nodes, spec.EA, 0.0, breaking_force=spec.breaking_force, name=spec.name)
            return Member(spec.name, "cable", g), None
        return Member(spec.name, "cable", Cable.cut(nodes, spec.EA, L, spec.breaking_force, spec.name)), target_L0
    if spec.kind == "joint":
        tmp = Structure(x, F, structure.members, structure.fixed, structure.support_positions,
                        structure.support_frames, structure.loads)
        node_kt, node_kr = np.zeros(n), np.zeros(n)
        for m in tmp.members:
            k = np.asarray(m.group.nodal_stiffness())
            for end, rows in ((0, slice(0, 6)), (1, slice(6, 12))):
                np.maximum.at(node_kt, m.nodes[end], k[rows][:3].max(axis=0))
                np.maximum.at(node_kr, m.nodes[end], k[rows][3:].max(axis=0))
        kt = spec.stiffness_factor * np.maximum(node_kt[nodes[0]], node_kt[nodes[1]])
        kr = (spec.stiffness_factor * np.maximum(node_kr[nodes[0]], node_kr[nodes[1]]) if spec.joint == "rigid"
              else np.zeros(nodes.shape[1]))
        return Member(spec.name, "joint", RigidLink.from_state(nodes, x, F, kt, kr, spec.name)), None
    raise DesignError(f"member kind must be rod, strut, cable or joint, got {spec.kind!r}", key=f"{where}.kind")


def _scatter_forces(group, x, F, n):
    nodes = np.asarray(group.nodes, int)
    dof = np.arange(6)[:, None]
    idx = np.concatenate([dof * n + nodes[0][None, :], dof * n + nodes[1][None, :]], axis=0)
    f = group.end_forces(x[:, nodes[0]], x[:, nodes[1]], F[:, :, nodes[0]], F[:, :, nodes[1]])
    return np.bincount(idx.ravel(), weights=f.ravel(), minlength=6 * n).reshape(6, n)


def _prepare(structure: Structure, stage: Stage, si: int):
    """The stage's structure at t = 0 (with parametric members), loads at t = 0 and t = 1, targets
    and unknowns. Returns (structure0, params {name: _ParamState}, loads0, loads1, unknown specs)."""
    key = f"stages[{si}]"
    x, F = structure.positions, structure.frames
    n = structure.n_nodes
    s = structure
    loads_prev = structure.loads
    # (the reactions of released supports and the end forces of removed members, as loads ramped to zero:
    # None when the stage has none — the usual case — instead of zero arrays added to the loads)
    released = None
    # ---- supports released: their reactions become loads ramped to zero (before members change)
    reac_prev = structure.model().reactions(x, F) if any(sup.release for sup in stage.supports) else None
    if stage.supports:       # (copies of the held DoFs and targets only for a stage that changes them)
        fixed = s.fixed.copy()
        pp = s.support_positions.copy()
        pf = s.support_frames.copy()
    for k, sup in enumerate(stage.supports):
        where = f"{key}.supports[{k}]"
        nodes = np.atleast_1d(np.asarray(sup.nodes, int))
        if nodes.size and (nodes.min() < 0 or nodes.max() >= n):
            raise DesignError(f"support on node {int(nodes.max())}, which does not exist (0..{n - 1})", key=where)
        rows = _dof_rows(sup.dofs)
        if sup.release:
            if released is None:
                released = np.zeros((6, n))
            for r in rows:
                held = fixed[r, nodes]
                released[r, nodes[held]] += reac_prev[r, nodes[held]]
                fixed[r, nodes] = False
                if r < 3:
                    pp[r, nodes] = np.nan   # held again later: where the node is then
            if any(r >= 3 for r in rows):
                pf[:, :, nodes] = np.nan
            continue
        for r in rows:
            fixed[r, nodes] = True
        for node in nodes:
            base = np.where(np.isfinite(pp[:, node]), pp[:, node], x[:, node])
            if sup.position is not None:
                base = np.asarray(sup.position, float).reshape(3)
            if sup.move is not None:
                base = base + np.asarray(sup.move, float).reshape(3)
            if sup.position is not None or sup.move is not None:
                for r in rows:
                    if r < 3:
                        pp[r, node] = base[r]
            if sup.frame is not None:
                if not all(r in rows for r in (3, 4, 5)):
                    raise DesignError("a prescribed frame needs all three rotations held", key=where)
                R = np.asarray(sup.frame, float)
                if not rot.is_rotation(R, tol=1e-6):
                    raise DesignError("support frame is not a rotation matrix", key=f"{where}.frame")
                pf[:, :, node] = R
    if stage.supports:
        s = s._evolve(fixed=fixed, support_positions=pp, support_frames=pf)
    # ---- members removed: their end forces become loads ramped to zero (element indices refer to
    # the members at the stage start, whatever the order of the entries)
    removed_forces = None
    gone: dict = {}
    for k, item in enumerate(stage.remove):
        where = f"{key}.remove[{k}]"
        name, elements = (item, None) if isinstance(item, str) else item
        mb = s.member(name)
        idx = _elements(mb, elements, where)
        gone[name] = np.union1d(gone.get(name, np.zeros(0, int)), idx).astype(int)
    for name, idx in gone.items():
        mb = s.member(name)
        if idx.size < mb.n_elements and not hasattr(mb.group, "subset"):
            raise DesignError(f"member {name!r} ({mb.kind}) can only be removed whole", key=f"{key}.remove")
        sub = mb.group.subset(idx) if idx.size < mb.n_elements else mb.group
        if removed_forces is None:
            removed_forces = np.zeros((6, n))
        removed_forces += _scatter_forces(sub, x, F, n)
        if idx.size == mb.n_elements:
            s = s.without_member(name)
        else:
            keep = np.setdiff1d(np.arange(mb.n_elements), idx)
            s = s.with_member(Member(mb.name, mb.kind, mb.group.subset(keep)))
    # ---- cables locked at the stage start
    for name in stage.lock:
        mb = s.member(name)
        if mb.kind != "cable":
            raise DesignError(f"only cables can be locked; {name!r} is a {mb.kind}", key=f"{key}.lock")
        g = mb.group
        # (the locked copy keeps the group's node array: replaced without re-checking its nodes)
        s = _with_same_nodes(s, Member(mb.name, mb.kind, g.lock(x[:, g.nodes[0]], x[:, g.nodes[1]])))
    # ---- members added (stress free now)
    params: dict = {}
    for k, spec in enumerate(stage.add):
        where = f"{key}.add[{k}]"
        if spec.name in s.names():
            raise DesignError(f"a member named {spec.name!r} exists already", key=f"{where}.name")
        mb, target_L0 = _build_added(spec, x, F, s, where)
        s = s.with_member(mb)
        if target_L0 is not None:
            ps = _param_state(params, mb, x)
            ps.L01 = target_L0
        if spec.kind == "cable" and spec.force is not None:
            ps = _param_state(params, mb, x)
            ps.f1 = np.broadcast_to(np.asarray(spec.force, float), (mb.n_elements,)).copy()
    # ---- jacks and shortening
    for k, jk in enumerate(stage.jack):
        where = f"{key}.jack[{k}]"
        mb = s.member(jk.member)
        if mb.kind != "cable":
            raise DesignError(f"only cables can be jacks; {jk.member!r} is a {mb.kind}", key=where)
        idx = _elements(mb, jk.elements, where)
        ps = _param_state(params, mb, x)
        ps.to_force_mode(idx, x)
        force = jk.force
        if type(force) in (float, np.float64):
            # (one force for the elements: the scalar assigned, as its broadcast would be; NaN passes here as
            # it passes the array test below)
            if force < 0:
                raise DesignError("a cable cannot push: jack forces must be >= 0", key=f"{where}.force")
            ps.f1[idx] = float(force)
            continue
        force = np.broadcast_to(np.asarray(force, float), idx.shape)
        if (force < 0).any():
            raise DesignError("a cable cannot push: jack forces must be >= 0", key=f"{where}.force")
        ps.f1[idx] = force
    for k, sh in enumerate(stage.shorten):
        where = f"{key}.shorten[{k}]"
        mb = s.member(sh.member)
        if mb.kind not in ("cable", "strut"):
            raise DesignError(f"only cables and struts can be shortened; {sh.member!r} is a {mb.kind}", key=where)
        idx = _elements(mb, sh.elements, where)
        ps = _param_state(params, mb, x)
        if mb.kind == "cable":
            ps.to_length_mode(idx, x)
        L0 = np.broadcast_to(np.asarray(sh.rest_length, float), idx.shape)
        if np.any(L0 <= 0):
            raise DesignError("unstressed lengths must be positive", key=f"{where}.rest_length")
        ps.L01[idx] = L0
    # ---- unknowns
    if len(stage.unknowns) != len(stage.targets):
        raise DesignError(f"a stage needs as many unknowns as targets (got {len(stage.unknowns)} unknowns, "
                          f"{len(stage.targets)} targets)", key=f"{key}.unknowns")
    mu0, mu1, scale = [], [], []
    for k, uk in enumerate(stage.unknowns):
        where = f"{key}.unknowns[{k}]"
        mb = s.member(uk.member)
        if mb.kind != "cable" and uk.kind == "force":
            raise DesignError(f"force unknowns belong to cables; {uk.member!r} is a {mb.kind}", key=where)
        if uk.kind not in ("force", "length"):
            raise DesignError(f"unknown kind must be 'force' or 'length', got {uk.kind!r}", key=f"{where}.kind")
        idx = _elements(mb, uk.elements, where)
        wk = uk.weights
        # (a scalar weight: a new (k,) array of it, what the broadcast's copy makes)
        w = (np.full(idx.shape, float(wk)) if type(wk) in (float, int, np.float64) else
             np.broadcast_to(np.asarray(wk, float), idx.shape).copy())
        ps = _param_state(params, mb, x)
        if uk.kind == "force":
            ps.to_force_mode(idx, x)
            start = _mean(ps.f0[idx] / w)
            end_given = _mean(ps.f1[idx] / w)
            # (np.nanmax of a float array is this fmax reduction; with initial=0 it cannot be NaN)
            sc = max(abs(end_given), abs(start), float(np.fmax.reduce(np.abs(ps.f1), initial=0.0)), 1.0)
        else:
            if mb.kind == "cable":
                ps.to_length_mode(idx, x)
            start = _mean(ps.L00[idx] / w)
            end_given = _mean(ps.L01[idx] / w)
            sc = max(abs(start), 1e-12)
        ps.unknowns.append((k, idx, w, uk.kind))
        mu0.append(start)
        mu1.append(end_given if uk.guess is None else float(uk.guess))
        scale.append(sc)
    # ---- loads
    loads1 = loads_prev.copy() if stage.loads is None else np.asarray(stage.loads, float)
    if loads1.shape != (6, n):
        raise DesignError(f"stage loads must have shape (6, {n})", key=f"{key}.loads")
    if stage.add_loads is not None:
        loads1 = loads1 + np.asarray(stage.add_loads, float)
    # loads0 = loads_prev - removed_forces + released, element by element; a missing term is +0, and
    # (v - 0) + 0 is v + 0 in IEEE arithmetic for every v (-0 - 0 = -0, then -0 + 0 = +0): the same bits
    # as the sum with zero arrays, in one operation
    loads0 = loads_prev - removed_forces if removed_forces is not None else loads_prev
    loads0 = loads0 + released if released is not None else loads0 + 0.0
    s = s.with_loads(loads1)
    return s, params, loads0, loads1, (np.array(mu0), np.array(mu1), np.array(scale))


def _mean(v) -> float:
    """``float(v.mean())`` of a float (k,) array: ndarray.mean's sum (np.add.reduce, pairwise) divided by
    the count, without its dispatch (the same bits; an empty array goes to ndarray.mean: NaN, warned)."""
    if v.ndim != 1 or not v.size or v.dtype != np.float64:
        return float(v.mean())
    return float(np.add.reduce(v) / v.size)


def _unknown_sensitivity(params, t, mu, x, m, n):
    """∂f_int/∂μ (6, n, m) of the bordered unknowns, analytic: a jack force unknown adds w e to the
    tip end and -w e to the root end of each of its elements (unit-force end forces); a length
    unknown changes N by -EA L / L0² w (taut cables and struts; zero for slack cables).

    Called once per Newton iteration of a stage with unknowns: the element nodes of all unknowns of a
    member and one scatter index into S (6 n, m) are made on the first call and kept on its _ParamState
    (fixed along a stage); each iteration then takes one chord over them and one bincount (each column
    of S belongs to one unknown, filled in its elements' order: the sums of the per-unknown scatter).
    Jack force unknowns alone (the activations): the chord and the scatter in one compiled pass
    (``solvers._bordered_kernel``, the same numbers; BENDACT_NO_NUMBA=1: these NumPy lines)."""
    S = None
    for ps in params.values():
        if not ps.unknowns:
            continue
        index = ps.__dict__.get("_sensitivity_index")
        if index is None:
            index = ps._sensitivity_index = _sensitivity_index(ps, m, n)
        nodes, gi, ends, forces_only, w_all, gi_force = index
        kern = None
        if forces_only:
            from bendact_cli.mechanics.solvers import _bordered_kernel as _bk   # (the compiled pass)
            kern = _bk.kernels() if x.dtype == np.float64 else None
        if kern is not None:
            # (the NumPy lines below in one compiled pass: the same numbers)
            add = kern.force_sensitivity(x, nodes, w_all, gi_force, 6 * n * m)
        elif forces_only:
            # jack force unknowns only: the end forces -w e, +w e (rows 0-2 and 6-8 of the (12, n_el)
            # end forces; the zero rows add nothing to a sum that starts at +0: the same bincount)
            L_all, e_all = chord(x[:, nodes[0]], x[:, nodes[1]])
            f = np.empty((2, 3, w_all.size))
            np.multiply(-w_all, e_all, out=f[0])
            np.multiply(w_all, e_all, out=f[1])
            add = np.bincount(gi_force, weights=f.ravel(), minlength=6 * n * m)
        else:
            L_all, e_all = chord(x[:, nodes[0]], x[:, nodes[1]])
            g = ps.group_at(t, mu)
            f = np.zeros((12, nodes.shape[1]))
            for j, (k, idx, w, kind) in enumerate(ps.unknowns):
                sl = slice(ends[j], ends[j + 1])
                L, e = L_all[sl], e_all[:, sl]
                if kind == "force":
                    dN = w
                else:
                    L0 = g.rest_length[idx]
                    dN = -g.EA[idx] * L / L0**2 * w
                    if ps.kind == "cable":
                        dN = np.where(L > L0, dN, 0.0)
                f[0:3, sl] = -dN * e
                f[6:9, sl] = dN * e
            add = np.bincount(gi, weights=f.ravel(), minlength=6 * n * m)
        # (a bincount starts at +0 and never returns -0: the first member's sums are S = 0 + them)
        S = add if S is None else S + add
    if S is None:
        S = np.zeros(6 * n * m)
    return S.reshape(6, n, m)


def _sensitivity_index(ps, m, n):
    """Kept on a _ParamState (fixed along a stage): (element nodes (2, N) of all its unknowns, the
    scatter index (12 N,) of their end forces into S (6 n, m), the unknowns' bounds in N, whether all
    are force unknowns, their weights (N,) and the scatter index (6 N,) of the force rows alone)."""
    dof = np.arange(6)[:, None]
    nodes = np.concatenate([ps.member.group.nodes[:, idx] for _, idx, _, _ in ps.unknowns], axis=1)
    cols = []
    for k, idx, w, kind in ps.unknowns:
        nd = ps.member.group.nodes[:, idx]
        gi = np.concatenate([dof * n + nd[0][None, :], dof * n + nd[1][None, :]], axis=0)
        cols.append(gi * m + k)    # (12, n_el of the unknown): entries of column k of S (6 n, m)
    gi = np.concatenate(cols, axis=1)
    ends = np.cumsum([0] + [idx.size for _, idx, _, _ in ps.unknowns])
    forces_only = all(kind == "force" for _, _, _, kind in ps.unknowns)
    w_all = np.concatenate([np.asarray(w, float) for _, _, w, _ in ps.unknowns])
    gi_force = np.concatenate([gi[0:3], gi[6:9]], axis=0).ravel()
    return nodes, gi.ravel(), ends, forces_only, w_all, gi_force


# ====================================================================== running
@functools.lru_cache(maxsize=8)
def _keyword_options(fn) -> frozenset:
    """The keyword-only parameter names of a solver function (``inspect.signature`` once per
    function object: it costs ~50 µs, once per stage otherwise)."""
    import inspect

    return frozenset(k for k, v in inspect.signature(fn).parameters.items() if v.kind == v.KEYWORD_ONLY)


@functools.lru_cache(maxsize=8)
def _allowed_options(fn, extra: frozenset) -> frozenset:
    """The stage options a solver function takes: its keyword-only parameters and ``extra``."""
    return _keyword_options(fn) | extra


def _check_options(stage: Stage, si: int):
    """Unknown solver settings are bad input (DesignError naming the key), not a TypeError."""
    if not stage.options:
        return
    if stage.solver == "dr":
        from bendact_cli.mechanics.solvers.dynamic_relaxation import solve_dr as fn
        extra = frozenset()
    else:
        fn, extra = solve_path, frozenset({"max_target_step"})
    allowed = _allowed_options(fn, extra)
    if allowed.issuperset(stage.options):
        return
    bad = sorted(set(stage.options) - allowed)
    if bad:
        raise DesignError(f"unknown {stage.solver} option {bad[0]!r}; allowed: {', '.join(sorted(allowed))}",
                          key=f"stages[{si}].options.{bad[0]}")


def _name_mechanism(model, x, F, structure: Structure, si: int):
    """Raise DesignError naming the node and DoF of the zero-stiffness mode of a stage whose tangent
    is singular before its first step (a stage that leaves a mechanism); return if none is found."""
    import re

    from bendact_cli.mechanics.solvers.newton import find_mechanism

    try:
        find_mechanism(model, x, F)
    except DesignError as exc:
        m = re.search(r"node (\d+) (\w+)", exc.message)
        where = f"node {structure.node_label(int(m.group(1)))} {m.group(2)}" if m else "a node"
        raise DesignError(f"stage {si} leaves a mechanism (zero-stiffness mode, largest at {where}): hold more "
                          "DoFs, make a joint rigid or add a member", key=f"stages[{si}]") from None


def _with_same_nodes(structure: Structure, member: Member) -> Structure:
    """``structure.with_member(member)`` for a member that replaces the member of its name on the same node
    array (the same object: a parametric member's wrapper or its group at the stage end, copies of the group
    at the stage start): its nodes were checked when that member was; otherwise with_member (checked)."""
    ms = structure.members
    for i, m in enumerate(ms):
        if m.name == member.name:
            if member.group.nodes is m.group.nodes:
                return structure._evolve(members=ms[:i] + (member,) + ms[i + 1:])
            break
    return structure.with_member(member)


def run_stages(structure: Structure, stages, *, on_step: Callable | None = None) -> StagedResult:
    """Run ``stages`` (sequence of :class:`Stage`) from ``structure``'s state.

    Stage ``k`` starts from the end of stage ``k - 1`` (or of ``start_from``). Bad input raises
    DesignError (also a stage that leaves a mechanism: the message names the node and DoF); a stage
    that does not converge ends the run with status 3 (the stages done are kept).
    ``on_step(stage_name, info)``: called after every converged Newton step (limit-point monitors).
    """
    t_start = time.perf_counter()
    states: list[StageState] = []
    current = structure
    # the first stage's Model checks the input structure (frames are rotations, member nodes exist, no loose
    # node) unless its builder vouched for them (Structure._vouch: these members, held DoFs, support frames
    # and frames, or other frames checked here as a stage's initial_state) and the stage keeps its members
    # and supports (what it adds, removes or holds is checked where it is changed, as in later stages)
    stages = stages if type(stages) in (list, tuple) else list(stages)
    first = stages[0] if stages else None
    vouched = (first is not None and not (first.add or first.remove or first.supports)
               and structure._vouched(frames_checked=first.initial_state is not None))
    for si, stage in enumerate(stages):
        if stage.start_from is not None:
            try:
                current = next(st.structure for st in states if st.name == stage.start_from)
            except StopIteration:
                raise DesignError(f"start_from {stage.start_from!r}: no earlier stage of that name",
                                  key=f"stages[{si}].start_from") from None
        if stage.initial_state is not None:
            xi, Fi = (np.asarray(a, float) for a in stage.initial_state)
            if xi.shape != current.positions.shape or Fi.shape != current.frames.shape:
                raise DesignError(f"initial_state must be (x (3, {current.n_nodes}), frames (3, 3, {current.n_nodes}))",
                                  key=f"stages[{si}].initial_state")
            if not rot.is_rotation(Fi, tol=1e-6):
                raise DesignError("initial_state frames are not rotation matrices", key=f"stages[{si}].initial_state")
            current = current.with_state(xi, Fi)
        t0 = time.perf_counter()
        s0, params, loads0, loads1, (mu0, mu1, mu_scale) = _prepare(current, stage, si)
        x0, F0 = s0.positions, s0.frames
        names = s0.names()
        # members with parametric data are wrapped; the rest go in as they are
        wrapped = s0
        for name, ps in params.items():
            ps.wrapper.update(ps.group_at(0.0, mu0))
            wrapped = _with_same_nodes(wrapped, Member(name, ps.member.kind, ps.wrapper))
        # the first stage's Model checks the input structure (frames are rotations, ...) unless vouched for
        # (above); later stages start from solver states (or an initial_state checked above) on members
        # checked as changed
        model = wrapped.model(check=si == 0 and not vouched)
        # (the Model's group indices of the parametric members: none for a stage without them)
        param_idx = (tuple(i for i, m in enumerate([m for m in wrapped.members if m.n_elements]) if m.name in params)
                     if params else ())

        def set_parameters(t, mu, _params=params):
            for ps in _params.values():
                ps.wrapper.update(ps.group_at(t, mu))

        def sensitivity(t, mu, x, F, _params=params, _m=len(mu0), _n=s0.n_nodes):
            return _unknown_sensitivity(_params, t, mu, x, _m, _n)

        targets = tuple(tg.quantity for tg in stage.targets)
        c_end = np.array([tg.value for tg in stage.targets], float)
        c_start = np.array([tg.quantity.value(x0, F0) if tg.ramp else tg.value for tg in stage.targets], float)
        _check_options(stage, si)
        if stage.solver == "dr":
            if stage.targets:
                raise DesignError("targets need the Newton solver (solver: newton)", key=f"stages[{si}].solver")
            from bendact_cli.mechanics.solvers.dynamic_relaxation import solve_dr

            set_parameters(1.0, mu1)
            res = solve_dr(model.with_loads(loads1), x0, F0, **stage.options)
            steps = 1
            mu_end, tv = mu1, np.zeros(0)
        elif stage.solver == "newton":
            path = BorderedPath(model=with_active_dof_tangents(model), loads_start=loads0, loads_end=loads1,
                                set_parameters=set_parameters if params else None, parametric=param_idx,
                                targets=targets, target_start=c_start, target_end=c_end,
                                unknowns_start=mu0, unknowns_guess=mu1, unknowns_scale=mu_scale,
                                sensitivity=sensitivity if len(mu0) else None)
            hook = None if on_step is None else (lambda info, _n=stage.name: on_step(_n, info))
            opts = dict(stage.options)
            max_dc = opts.pop("max_target_step", None)
            # (the targets' largest change: only for a stage that limits it)
            dc = float(np.abs(c_end - c_start).max(initial=0.0)) if max_dc is not None else 0.0
            if max_dc is not None and dc > 0:
                # targets move by at most max_target_step per step (keeps the path on one branch)
                opts["max_step"] = min(opts.get("max_step", 1.0), float(max_dc) / dc)
            res = solve_path(path, x0, F0, on_step=hook, **opts)
            steps, mu_end, tv = res.steps, res.unknowns, res.targets
        else:
            raise DesignError(f"unknown solver {stage.solver!r}; allowed: newton, dr", key=f"stages[{si}].solver")
        if not res.success and steps == 0 and stage.solver == "newton" and "singular" in res.message:
            _name_mechanism(model, x0, F0, wrapped, si)
        critical = getattr(res, "critical", None)
        if not res.success and critical is not None:
            # a watched load stage passed a limit point / bifurcation: not converged (status 3), the
            # stable part kept (no parametric members in a watched stage: the structure as it is)
            t_r = float(res.load_factor)
            loads_t = loads0 + t_r * (loads1 - loads0)
            part = s0.with_state(res.x, res.frames).with_loads(loads_t)
            part = part._evolve(members=tuple(part.member(nm) for nm in names))
            partial = StageState(stage.name, part, np.asarray(res.reactions, float), loads_t, member_states(part),
                                 np.zeros(0), np.zeros(0), int(res.iterations), int(res.steps),
                                 float(res.residual), time.perf_counter() - t0, stage.solver,
                                 res.negative_eigenvalues)
            return StagedResult(False, 3, f"stage {stage.name!r} did not converge: {res.message}", states,
                                failed_stage=stage.name, wall_time=time.perf_counter() - t_start,
                                partial=partial, critical=critical, failed=res)
        if not res.success:
            return StagedResult(False, 3 if res.status != 2 or stage.solver == "dr" else 2,
                                f"stage {stage.name!r} did not converge: {res.message}", states,
                                failed_stage=stage.name, wall_time=time.perf_counter() - t_start, failed=res)
        # the structure after the stage: parametric members frozen at their end values
        done = s0.with_state(res.x, res.frames)
        for name, ps in params.items():
            g_end = ps.group_at(1.0, mu_end)
            if ps.kind == "cable" and np.any(g_end.prescribed_force[g_end.force_mode] < 0):
                k = int(np.flatnonzero(g_end.force_mode & (g_end.prescribed_force < 0))[0])
                raise DesignError(f"stage {stage.name!r}: the targets need a negative force "
                                  f"{g_end.prescribed_force[k] / 1e3:.4g} kN in cable {name}[{k}]: a cable would "
                                  "have to push", key=f"stages[{si}].targets")
            done = _with_same_nodes(done, Member(name, ps.member.kind, g_end))
        if params:
            # the stage's member order (a stage without parametric members has s0's members tuple as it is:
            # kept, so the next stage's Model finds the data Structure.model keeps for it)
            done = done._evolve(members=tuple(done.member(nm) for nm in names))
        reactions = np.asarray(res.reactions, float)   # at the end values of the parametric members
        states.append(StageState(stage.name, done, reactions, loads1.copy(), _LazyMembers(done),
                                 np.asarray(mu_end, float), np.asarray(tv, float), int(res.iterations), int(steps),
                                 float(res.residual), time.perf_counter() - t0, stage.solver,
                                 getattr(res, "negative_eigenvalues", None), res.history, res.snapshots,
                                 str(res.message)))
        current = done
    return StagedResult(True, 0, f"{len(states)} stages converged", states,
                        wall_time=time.perf_counter() - t_start)
