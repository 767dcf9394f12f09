"""The structural model: nodes with positions and frames, element groups, supports, loads, stages.

Conventions (notes/CORE_API.md)
------------------------------
* 6 DoF per node, rows ``ux, uy, uz, wx, wy, wz``: translations and SPATIAL spin increments;
  a frame is updated as ``Lambda <- expm(w) Lambda`` (eq. 47).
* positions (3, n_nodes) [m]; frames (3, 3, n_nodes) with columns the directors a1 (tangent /
  section normal), a2, a3 (principal axes of the section).
* An element group returns its internal end forces (12, n_el) ordered ``[f_i, m_i, f_j, m_j]``
  (spatial components, N and N m), with ``residual = f_external - f_internal`` (zero at equilibrium).

A held DoF is prescribed: translations to ``prescribed_positions`` (NaN = keep the current value),
rotations of a node whose three rotation DoFs are all held to ``prescribed_frames`` (NaN = keep the
current frame). A node held in only some rotation components (e.g. the planar option) simply has
zero spin in those components. Rotation DoFs of nodes attached to no group with rotational
stiffness (pure cable / truss nodes) are held automatically.

Stages are modified copies: ``model.with_prescribed(...)``, ``model.with_loads(...)``,
``dataclasses.replace(model, groups=...)``; a solver is then started from the previous state
(``solve_*(model2, x0=res.x, frames0=res.frames)``).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field, replace
from typing import Protocol, runtime_checkable

import numpy as np

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import _assembly_kernel as _asm
from bendact_cli.mechanics import _kinematics_kernel as _kk
from bendact_cli.mechanics import rotations as rot

__all__ = [
    "DOF_NAMES",
    "BeamSection",
    "ElementGroup",
    "Model",
    "ModelBuilder",
    "straight_rod",
    "arc_rod",
    "rod_from_points",
    "planar_arc_through",
]

DOF_NAMES = ("ux", "uy", "uz", "wx", "wy", "wz")
_DOF_INDEX = {name: k for k, name in enumerate(DOF_NAMES)}


@dataclass(frozen=True)
class BeamSection:
    """Section stiffnesses of a rod (eq. 20); each a scalar or an (n_el,) array.

    EA [N], GA2, GA3 [N] (shear stiffnesses G*AQ2, G*AQ3), GJ, EI2, EI3 [N m^2];
    mass_per_length [kg/m] (only used for self-weight by the callers).
    """

    EA: float | np.ndarray
    GA2: float | np.ndarray
    GA3: float | np.ndarray
    GJ: float | np.ndarray
    EI2: float | np.ndarray
    EI3: float | np.ndarray
    mass_per_length: float | np.ndarray = 0.0

    @classmethod
    def from_properties(cls, E, G, A, AQ2, AQ3, J, I2, I3, density=0.0) -> "BeamSection":
        """From material moduli E, G [Pa] and section properties A, AQ2, AQ3 [m^2], J, I2, I3 [m^4]."""
        return cls(EA=E * A, GA2=G * AQ2, GA3=G * AQ3, GJ=G * J, EI2=E * I2, EI3=E * I3,
                   mass_per_length=density * A)

    def arrays(self, n_el: int) -> dict[str, np.ndarray]:
        """Stiffnesses broadcast to (n_el,) arrays; raises DesignError if any is not positive."""
        out = {}
        for name in ("EA", "GA2", "GA3", "GJ", "EI2", "EI3"):
            a = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (n_el,)).copy()
            if not np.all(np.isfinite(a)) or np.any(a <= 0.0):
                raise DesignError(f"section stiffness {name} must be positive and finite, got {a.min():g}",
                                  key=f"section.{name}")
            out[name] = a
        return out


@runtime_checkable
class ElementGroup(Protocol):
    """Any two-node element kind (beams, trusses, cables).

    Attributes: ``name`` (str), ``nodes`` (2, n_el) int, ``uses_rotations`` (bool: False for
    truss/cable, whose moment rows are zero and which add no rotational stiffness).
    Optional: ``tangent(xa, xb, Ra, Rb) -> (12, 12, n_el)`` (analytic tangent; otherwise Newton
    differentiates ``end_forces`` numerically).
    """

    name: str
    nodes: np.ndarray
    uses_rotations: bool

    def end_forces(self, xa, xb, Ra, Rb) -> np.ndarray: ...

    def nodal_stiffness(self) -> np.ndarray: ...

    def energy(self, xa, xb, Ra, Rb) -> np.ndarray: ...


def _nan_frames(n):
    return np.full((3, 3, n), np.nan)


@dataclass(frozen=True, eq=False)
class Model:
    """A structural model (see the module docstring).

    Attributes
    ----------
    positions: (3, n) initial positions [m]
    frames: (3, 3, n) initial frames
    groups: element groups (ElementGroup protocol)
    fixed: (6, n) bool, DoF held (user supports; see ``free_dofs`` for the derived holds)
    prescribed_positions: (3, n) targets of held translations [m] (NaN: keep the current value)
    prescribed_frames: (3, 3, n) targets of nodes whose 3 rotations are held (NaN: keep current)
    nodal_loads: (6, n) external forces [N] and moments [N m] (spatial), scaled by the load factor
    """

    positions: np.ndarray
    frames: np.ndarray
    groups: tuple
    fixed: np.ndarray
    prescribed_positions: np.ndarray
    prescribed_frames: np.ndarray
    nodal_loads: np.ndarray
    _cache: dict = field(default_factory=dict, repr=False, compare=False, init=False)

    def __post_init__(self):
        x = np.asarray(self.positions, dtype=float)
        n = x.shape[1] if x.ndim == 2 else -1
        if x.ndim != 2 or x.shape[0] != 3:
            raise DesignError(f"positions must have shape (3, n), got {x.shape}", key="positions")
        F = np.asarray(self.frames, dtype=float)
        if F.shape != (3, 3, n):
            raise DesignError(f"frames must have shape (3, 3, {n}), got {F.shape}", key="frames")
        if not rot.is_rotation(F, tol=1e-6):
            bad = _first_non_rotation(F)
            raise DesignError(f"frame of node {bad} is not a rotation matrix (orthonormal, det +1)",
                              key=f"frames[{bad}]")
        object.__setattr__(self, "positions", x)
        object.__setattr__(self, "frames", F)
        object.__setattr__(self, "groups", tuple(self.groups))
        fixed = np.asarray(self.fixed, dtype=bool)
        if fixed.shape != (6, n):
            raise DesignError(f"fixed must have shape (6, {n})", key="fixed")
        object.__setattr__(self, "fixed", fixed)
        pp = np.asarray(self.prescribed_positions, dtype=float)
        pf = np.asarray(self.prescribed_frames, dtype=float)
        loads = np.asarray(self.nodal_loads, dtype=float)
        if pp.shape != (3, n) or pf.shape != (3, 3, n) or loads.shape != (6, n):
            raise DesignError("prescribed_positions (3, n), prescribed_frames (3, 3, n) and nodal_loads "
                              "(6, n) must match the number of nodes", key="model")
        has_pf = np.all(np.isfinite(pf), axis=(0, 1))
        if np.any(has_pf) and not rot.is_rotation(pf[:, :, has_pf], tol=1e-6):
            idx = np.flatnonzero(has_pf)[_first_non_rotation(pf[:, :, has_pf])]
            raise DesignError(f"prescribed frame of node {idx} is not a rotation matrix", key=f"frames[{idx}]")
        object.__setattr__(self, "prescribed_positions", pp)
        object.__setattr__(self, "prescribed_frames", pf)
        object.__setattr__(self, "nodal_loads", loads)
        for g in self.groups:
            nodes = np.asarray(g.nodes)
            if nodes.ndim != 2 or nodes.shape[0] != 2:
                raise DesignError(f"group {g.name!r}: nodes must have shape (2, n_el)", key=g.name)
            if nodes.size and (nodes.min() < 0 or nodes.max() >= n):
                raise DesignError(f"group {g.name!r}: node index out of range 0..{n - 1}", key=g.name)
        connected = np.zeros(n, bool)
        for g in self.groups:
            connected[np.asarray(g.nodes).ravel()] = True
        loose = np.flatnonzero(~connected & ~np.all(fixed[:3], axis=0))
        if loose.size:
            raise DesignError(f"node {loose[0]} is attached to no element and not held: it would be a "
                              "mechanism", key=f"nodes[{loose[0]}]")
        object.__setattr__(self, "_cache", {})   # fresh for every copy (dataclasses.replace too)

    # ------------------------------------------------------------------ sizes and DoFs
    @property
    def n_nodes(self) -> int:
        return self.positions.shape[1]

    def rotational_nodes(self) -> np.ndarray:
        """(n,) bool: nodes attached to at least one group with rotational stiffness."""
        if "rotational" not in self._cache:
            r = np.zeros(self.n_nodes, bool)
            for g in self.groups:
                if g.uses_rotations:
                    r[np.asarray(g.nodes).ravel()] = True
            self._cache["rotational"] = r
        return self._cache["rotational"]

    def held_dofs(self) -> np.ndarray:
        """(6, n) bool: user holds plus automatic holds of rotations of nodes without rotational stiffness."""
        if "held" not in self._cache:
            h = self.fixed.copy()
            h[3:] |= ~self.rotational_nodes()     # (the rows broadcast: h[3:, ~rotational] = True, without the mask)
            h.flags.writeable = False     # shared by every caller: an edit in place would corrupt the model
            self._cache["held"] = h
        return self._cache["held"]

    def free_dofs(self) -> np.ndarray:
        """(6, n) bool: DoFs solved for (computed once per model; read-only)."""
        if "free" not in self._cache:
            f = ~self.held_dofs()
            f.flags.writeable = False
            self._cache["free"] = f
        return self._cache["free"]

    def frame_held_nodes(self) -> np.ndarray:
        """(n,) bool: nodes with all three rotation DoFs held by the user (their frame is prescribed;
        computed once per model; read-only)."""
        if "frame_held" not in self._cache:
            f = np.all(self.fixed[3:], axis=0)
            f.flags.writeable = False
            self._cache["frame_held"] = f
        return self._cache["frame_held"]

    def _active(self):
        """The groups with elements, each as (group, scatter indices (12, n_el)), computed once."""
        if "active" not in self._cache:
            self._cache["active"] = [(g, idx) for g, idx in zip(self.groups, self._scatter()) if idx.shape[1]]
        return self._cache["active"]

    def _rod_chords(self):
        """(i-end nodes, j-end nodes) int arrays of each group with rotational stiffness, computed once."""
        if "rod_chords" not in self._cache:
            self._cache["rod_chords"] = [
                (np.ascontiguousarray(np.asarray(g.nodes)[0], dtype=np.intp),
                 np.ascontiguousarray(np.asarray(g.nodes)[1], dtype=np.intp))
                for g in self.groups if g.uses_rotations]
        return self._cache["rod_chords"]

    # ------------------------------------------------------------------ assembly
    def _scatter(self):
        """Flat assembly indices (12, n_el) into the (6, n) row-major nodal array, per group."""
        if "scatter" not in self._cache:
            n = self.n_nodes
            dof = np.arange(6)[:, None]
            out = []
            for g in self.groups:
                nodes = np.asarray(g.nodes, dtype=int)
                # (the indices depend on the node numbers only: kept per topology across Models — every
                # stage and path makes a new Model of the same mesh; shared, never written: not flagged read-only,
                # which would give the compiled scatter kernel another array type to compile for)
                key = (n, nodes.shape, nodes.tobytes())
                idx = _SCATTER.get(key)
                if idx is None:
                    idx = np.concatenate([dof * n + nodes[0][None, :], dof * n + nodes[1][None, :]], axis=0)
                    if len(_SCATTER) >= _SCATTER_SIZE:
                        _SCATTER.pop(next(iter(_SCATTER)))
                    _SCATTER[key] = idx
                out.append(idx)
            self._cache["scatter"] = out
        return self._cache["scatter"]

    def _assembly_plan(self) -> "_asm.Plan":
        """The groups with elements and their mesh data for the compiled assembly passes
        (:mod:`._assembly_kernel`), computed once (the mesh data shared by the Models of a mesh)."""
        if "assembly" not in self._cache:
            active = self._active()
            topo = _asm.topology(self.n_nodes, [np.asarray(g.nodes) for g, _ in active], [idx for _, idx in active])
            self._cache["assembly"] = _asm.Plan([g for g, _ in active], topo)
        return self._cache["assembly"]

    def element_states(self, x, frames, group):
        """(xa, xb, Ra, Rb) of a group's elements from the nodal state."""
        # np.take: the same gather as fancy indexing, ~3x cheaper on the small arrays of a Newton iterate
        a, b = group.nodes
        return x.take(a, axis=1), x.take(b, axis=1), frames.take(a, axis=2), frames.take(b, axis=2)

    def internal_forces(self, x, frames, return_scale: bool = False):
        """Assembled internal forces and moments (6, n) [N, N m] at state (x (3, n), frames (3, 3, n)).

        With ``return_scale`` also returns (max |element end force| [N], max |element end moment|
        [N m]) over all elements: the force scale of relative residual norms."""
        n = self.n_nodes
        active = self._active()
        if not active:
            total = np.zeros(6 * n)
            return (total.reshape(6, n), (0.0, 0.0)) if return_scale else total.reshape(6, n)
        k = _asm.kernels()
        if k is not None:
            # one compiled pass per group (gather, element loop, scatter in bincount's order, peak end
            # forces): the same bits as the NumPy path below on the same element kernels
            total = np.zeros(6 * n)
            peak = np.zeros(4)
            _asm.forces(k, self._assembly_plan(), np.ascontiguousarray(x, dtype=float),
                        np.ascontiguousarray(frames, dtype=float), total, peak)
            if return_scale:
                p0, p1, p2, p3 = peak.tolist()
                return total.reshape(6, n), (max(p0, p2), max(p1, p3))
            return total.reshape(6, n)
        if "scatter_all" not in self._cache:
            self._cache["scatter_all"] = np.concatenate([idx.ravel() for _, idx in active])
        if len(active) == 1:
            g = active[0][0]
            forces = g.end_forces(*self.element_states(x, frames, g))
            f = forces.ravel()
        else:
            forces = [g.end_forces(*self.element_states(x, frames, g)) for g, _ in active]
            f = np.concatenate([fi.ravel() for fi in forces])
            forces = np.hstack(forces) if return_scale else None
        # one scatter of all groups' end forces (rows f_i, m_i, f_j, m_j of 3: forces and moments alternate)
        total = np.bincount(self._cache["scatter_all"], weights=f, minlength=6 * n)
        if return_scale:
            fm = np.abs(forces).reshape(4, -1).max(axis=1)
            return total.reshape(6, n), (float(max(fm[0], fm[2])), float(max(fm[1], fm[3])))
        return total.reshape(6, n)

    def residual(self, x, frames, load_factor: float = 1.0) -> np.ndarray:
        """Out-of-balance forces (6, n): loads*load_factor - internal, zero on held DoFs."""
        r = load_factor * self.nodal_loads - self.internal_forces(x, frames)
        r[self.held_dofs()] = 0.0
        return r

    def reactions(self, x, frames, load_factor: float = 1.0) -> np.ndarray:
        """Support reactions (6, n): internal - loads*load_factor on held DoFs, zero elsewhere."""
        r = self.internal_forces(x, frames) - load_factor * self.nodal_loads
        r[~self.held_dofs()] = 0.0
        return r

    def strain_energy(self, x, frames) -> float:
        """Total strain energy [J]."""
        return float(sum(np.sum(g.energy(*self.element_states(x, frames, g))) for g, _ in self._active()))

    def nodal_stiffness(self) -> np.ndarray:
        """(6, n) assembled diagonal stiffness estimates (material axes of the node frames for beams).

        The element estimates (12, n_el) of a frozen element group are kept across Models (every stage
        and path makes a new Model of mostly the same groups): see :func:`_group_nodal_stiffness`."""
        n = self.n_nodes
        total = np.zeros(6 * n)
        for g, idx in self._active():
            total += _group_assembled_stiffness(g, idx, n)
        return total.reshape(6, n)

    def curve_length(self, x) -> float:
        """Sum of element chord lengths [m] of the groups with rotational stiffness (the rods)."""
        total = 0.0
        k = _kk.kernels()
        for a, b in self._rod_chords():
            if k is not None:
                lengths = np.empty(a.shape[0])
                k.chords(np.ascontiguousarray(x, dtype=float), a, b, lengths)
            else:
                d = x.take(b, axis=1) - x.take(a, axis=1)
                lengths = np.sqrt(np.einsum("in,in->n", d, d))
            total += float(lengths.sum())
        return total

    def characteristic_length(self) -> float:
        """Mean element chord of the initial geometry [m] (scales moments to forces in norms)."""
        lc = self._cache.get("lc")
        if lc is None:
            # (kept per initial geometry beside the group-only entries: the load cases of a staged analysis
            # start from one state on the same groups; keyed by the positions' bytes, which fix the chords)
            by_geometry = self._cache.get("lc_of")
            if by_geometry is None:
                by_geometry = self._cache["lc_of"] = {}
            key = self.positions.tobytes()
            lc = by_geometry.get(key)
            if lc is not None:
                self._cache["lc"] = lc
                return lc
            lc = self._chord_mean()
            if len(by_geometry) >= 4:
                by_geometry.clear()
            by_geometry[key] = lc
            self._cache["lc"] = lc
        return lc

    def _chord_mean(self) -> float:
        """Mean element chord [m] of the initial geometry (:meth:`characteristic_length`), computed."""
        # the chords of all groups in one gather (the groups' order: the same lengths, the same mean);
        # the compiled chord loop sums d·d as einsum("in,in->n") does, and np.mean is the pairwise
        # sum (np.add.reduce) over the count: the same numbers at a fifth of the calls (every stage
        # and path makes a new Model, so this runs once per solve)
        nodes = [nd for nd in (np.asarray(g.nodes) for g in self.groups) if nd.shape[1]]
        if nodes:
            nd = nodes[0] if len(nodes) == 1 else np.concatenate(nodes, axis=1)
            k = _kk.kernels()
            if k is not None:
                lengths = np.empty(nd.shape[1])
                k.chords(np.ascontiguousarray(self.positions), np.ascontiguousarray(nd[0], dtype=np.intp),
                         np.ascontiguousarray(nd[1], dtype=np.intp), lengths)
            else:
                d = self.positions.take(nd[1], axis=1) - self.positions.take(nd[0], axis=1)
                lengths = np.sqrt(np.einsum("in,in->n", d, d))
            lc = float(np.add.reduce(lengths)) / lengths.size
        else:
            lc = 1.0
        lc = lc if lc > 0 else 1.0
        return lc

    # ------------------------------------------------------------------ prescribed states
    def target_positions(self, x_start) -> np.ndarray:
        """Positions (3, n) at full prescribed motion: held translations at their targets."""
        x = np.array(x_start, dtype=float, copy=True)
        # (the held translations with a finite target and their targets, once per model: its holds and
        # targets never change)
        kept = self._cache.get("held_targets")
        if kept is None:
            m = self.held_dofs()[:3] & np.isfinite(self.prescribed_positions)
            kept = self._cache["held_targets"] = (m, self.prescribed_positions[m], bool(m.any()))
        if kept[2]:
            x[kept[0]] = kept[1]
        return x

    def target_frames(self, frames_start) -> np.ndarray:
        """Frames (3, 3, n) at full prescribed motion: frame-held nodes at their prescribed frames."""
        F = np.array(frames_start, dtype=float, copy=True)
        m = self.frame_held_nodes() & np.all(np.isfinite(self.prescribed_frames), axis=(0, 1))
        F[:, :, m] = self.prescribed_frames[:, :, m]
        return F

    # ------------------------------------------------------------------ stage helpers
    def with_prescribed(self, positions=None, frames=None) -> "Model":
        """Copy with new targets: ``positions`` {node: (3,)} or (3, n); ``frames`` {node: (3, 3)} or (3, 3, n)."""
        pp = self.prescribed_positions.copy()
        pf = self.prescribed_frames.copy()
        if positions is not None:
            if isinstance(positions, dict):
                for k, v in positions.items():
                    pp[:, k] = v
            else:
                pp = np.asarray(positions, float)
        if frames is not None:
            if isinstance(frames, dict):
                for k, v in frames.items():
                    pf[:, :, k] = v
            else:
                pf = np.asarray(frames, float)
        return replace(self, prescribed_positions=pp, prescribed_frames=pf)

    def with_loads(self, nodal_loads) -> "Model":
        """Copy with new nodal loads (6, n)."""
        return replace(self, nodal_loads=np.asarray(nodal_loads, float))

    def with_fixed(self, fixed) -> "Model":
        """Copy with a new (6, n) bool support array."""
        return replace(self, fixed=np.asarray(fixed, bool))

    def with_groups(self, groups) -> "Model":
        """Copy with other element groups (e.g. a stage adding cables)."""
        return replace(self, groups=tuple(groups))

    def with_state(self, x, frames) -> "Model":
        """Copy whose initial state is (x, frames) (e.g. the result of the previous stage)."""
        return replace(self, positions=np.asarray(x, float), frames=np.asarray(frames, float))

    def planar(self, plane_z: float | None = None) -> "Model":
        """Copy held to the x-y plane: uz, wx, wy held on every node (cheap 3-DoF-per-node solves)."""
        fixed = self.fixed.copy()
        fixed[[2, 3, 4], :] = True
        pp = self.prescribed_positions.copy()
        if plane_z is not None:
            pp[2, :] = plane_z
        return replace(self, fixed=fixed, prescribed_positions=pp)


#: (n_nodes, node array shape, node numbers) -> flat assembly indices (12, n_el) of a group (Model._scatter)
_SCATTER: dict = {}
_SCATTER_SIZE = 256

#: id(group) -> (weak reference to the group, its element stiffness estimates (12, n_el), {n_nodes: (the
#: assembly indices, the estimates scattered onto the (6 n_nodes,) nodal array)}) of frozen groups
_NODAL_K: dict = {}

#: the ``Model._cache`` entries that depend on the element groups (their identities: a group's nodes and
#: kind never change) and the node count only — not on the supports, loads or state
_GROUP_ENTRIES = ("rotational", "active", "rod_chords", "scatter", "scatter_all", "assembly", "lc_of", "kmax")
# ("lc_of": the characteristic lengths per initial geometry, keyed by the positions; "kmax": newton's
# (groups, k_max, final) of these groups — final only when no group is a solver wrapper, else re-checked)
#: (n_nodes, id(group), ...) -> (weak references to the groups, the cache dict of the latest Model of them)
_GROUP_DATA: dict = {}
_GROUP_DATA_SIZE = 8


def _share_group_data(model: "Model") -> "Model":
    """Give ``model`` the group-only cache entries (:data:`_GROUP_ENTRIES`: scatter indices, the compiled
    assembly plan, ...) of the latest Model made here of the same element groups (the same objects, checked
    through weak references: a new group, also one that reuses a collected group's id, is a miss) and node
    count: the stages of a staged analysis that change nothing in the members (every load case from the
    erected state) make their Models of the same groups. The plan's rod-pass memo is then shared too: it
    is keyed by the exact element states and the groups' reference arrays, so a hit returns the numbers a
    new pass would compute. Returns ``model``."""
    groups = model.groups
    key = (model.n_nodes,) + tuple(id(g) for g in groups)
    hit = _GROUP_DATA.get(key)
    if hit is not None and len(hit[0]) == len(groups) and all(r() is g for r, g in zip(hit[0], groups)):
        cache = model._cache
        for k in _GROUP_ENTRIES:
            v = hit[1].get(k)
            if v is not None:
                cache[k] = v
        _GROUP_DATA[key] = (hit[0], model._cache)    # (entries this model adds are found by the next)
        return model
    try:
        refs = tuple(weakref.ref(g) for g in groups)
    except TypeError:        # (a group without weak-reference support: nothing shared)
        return model
    if len(_GROUP_DATA) >= _GROUP_DATA_SIZE:
        try:
            _GROUP_DATA.pop(next(iter(_GROUP_DATA)), None)
        except (RuntimeError, StopIteration):    # (emptied / changed by another thread meanwhile)
            pass
    _GROUP_DATA[key] = (refs, model._cache)
    return model


def _group_assembled_stiffness(g, idx, n: int) -> np.ndarray:
    """The group's element estimates scattered onto the (6 n,) nodal array (``np.bincount`` over its
    assembly indices ``idx`` (12, n_el)), kept beside the estimates of a frozen group (see
    :func:`_group_nodal_stiffness`) for the node count ``n`` and the index array it was made with (the
    scatter indices are per topology: the Models of a staged analysis share them): a new stage's Model of
    mostly the same groups (the rod, the deviators) then adds the kept sums, the same numbers in the same
    order. Anything else is scattered at every call."""
    k = _group_nodal_stiffness(g)
    hit = _NODAL_K.get(id(g))
    if hit is None or hit[0]() is not g or hit[1] is not k:   # (not kept: a group evaluated at every call)
        return np.bincount(idx.ravel(), weights=k.ravel(), minlength=6 * n)
    kept = hit[2]
    entry = kept.get(n)
    if entry is not None and entry[0] is idx:
        return entry[1]
    total = np.bincount(idx.ravel(), weights=k.ravel(), minlength=6 * n)
    total.flags.writeable = False       # (shared: added to a new array, never written)
    kept[n] = (idx, total)              # (holds idx: its id stays unique while kept)
    return total


def _group_nodal_stiffness(g) -> np.ndarray:
    """``g.nodal_stiffness()`` (12, n_el) as floats, kept for groups that are instances of frozen
    dataclasses (BeamGEM, Cable, Truss: their data are replaced only by making a new group —
    ``dataclasses.replace``, ``copy.copy`` before use — never changed in place), keyed by the group's
    identity and checked through a weak reference (an id reused by a new object is a miss; entries of
    collected groups are dropped). Anything else (ParametricGroup wrappers, which ``set_parameters``
    updates along a path, duck-typed groups) is evaluated at every call."""
    params = getattr(type(g), "__dataclass_params__", None)
    if params is None or not params.frozen:
        return np.asarray(g.nodal_stiffness(), float)
    hit = _NODAL_K.get(id(g))
    if hit is not None and hit[0]() is g:
        return hit[1]
    k = np.asarray(g.nodal_stiffness(), float)
    key = id(g)

    def forget(ref, key=key):
        if _NODAL_K.get(key, (None,))[0] is ref:
            del _NODAL_K[key]

    try:
        _NODAL_K[key] = (weakref.ref(g, forget), k, {})
    except TypeError:          # (a group without weak-reference support: not kept)
        pass
    return k


def _first_non_rotation(F) -> int:
    for k in range(F.shape[2]):
        if not rot.is_rotation(F[:, :, k], tol=1e-6):
            return k
    return 0


def _dof_rows(dofs) -> list[int]:
    if isinstance(dofs, str):
        if dofs == "all":
            return list(range(6))
        if dofs == "translations":
            return [0, 1, 2]
        if dofs == "rotations":
            return [3, 4, 5]
        dofs = [dofs]
    rows = []
    for d in dofs:
        if d not in _DOF_INDEX:
            raise DesignError(f"unknown DoF {d!r}; allowed: 'all', 'translations', 'rotations' or "
                              f"{', '.join(DOF_NAMES)}", key="dofs")
        rows.append(_DOF_INDEX[d])
    return rows


class ModelBuilder:
    """Incremental construction of a Model.

    >>> b = ModelBuilder()
    >>> x, F = straight_rod((0, 0, 0), (10, 0, 0), 10)
    >>> idx = b.add_nodes(x, F)
    >>> b.add_group(BeamGEM.stress_free(np.array([idx[:-1], idx[1:]]), section, x, F))  # doctest: +SKIP
    >>> b.hold(idx[0], "all"); b.hold(idx[-1], "all", frame=F_end)                       # doctest: +SKIP
    >>> model = b.build()                                                                # doctest: +SKIP
    """

    def __init__(self):
        self._x: list[np.ndarray] = []
        self._F: list[np.ndarray] = []
        self._groups: list = []
        self._holds: list[tuple[np.ndarray, list[int], object, object]] = []
        self._loads: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._n = 0

    @property
    def n_nodes(self) -> int:
        return self._n

    def add_nodes(self, x, frames=None) -> np.ndarray:
        """Add k nodes (x (3, k) [m], frames (3, 3, k), identity if None); returns their indices (k,)."""
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            x = x[:, None]
        k = x.shape[1]
        if frames is None:
            frames = np.repeat(np.eye(3)[:, :, None], k, axis=2)
        frames = np.asarray(frames, dtype=float)
        if frames.ndim == 2:
            frames = frames[:, :, None]
        if frames.shape != (3, 3, k):
            raise DesignError(f"frames must have shape (3, 3, {k}), got {frames.shape}", key="frames")
        self._x.append(x)
        self._F.append(frames)
        idx = np.arange(self._n, self._n + k)
        self._n += k
        return idx

    def add_group(self, group) -> "ModelBuilder":
        """Add an element group (beams, trusses, cables, ...)."""
        self._groups.append(group)
        return self

    def hold(self, node_idx, dofs="all", position=None, frame=None) -> "ModelBuilder":
        """Hold DoFs of node(s) ``node_idx`` (int or array).

        ``dofs``: "all" | "translations" | "rotations" | list of 'ux'..'wz'.
        ``position`` (3,) [m]: target position of the held translations (default: keep the current).
        ``frame`` (3, 3): target frame (requires all three rotations held; default: keep the current).
        """
        nodes = np.atleast_1d(np.asarray(node_idx, dtype=int))
        rows = _dof_rows(dofs)
        if frame is not None:
            if not all(r in rows for r in (3, 4, 5)):
                raise DesignError("a prescribed frame needs all three rotations held", key="frame")
            frame = np.asarray(frame, dtype=float)
            if not rot.is_rotation(frame, tol=1e-6):
                raise DesignError("prescribed frame is not a rotation matrix (orthonormal, det +1)", key="frame")
        if position is not None:
            position = np.asarray(position, dtype=float).reshape(3)
        self._holds.append((nodes, rows, position, frame))
        return self

    def add_load(self, node_idx, force=(0.0, 0.0, 0.0), moment=(0.0, 0.0, 0.0)) -> "ModelBuilder":
        """Add a nodal force (3,) [N] and moment (3,) [N m] (spatial) at node(s) ``node_idx``."""
        nodes = np.atleast_1d(np.asarray(node_idx, dtype=int))
        self._loads.append((nodes, np.asarray(force, float).reshape(3), np.asarray(moment, float).reshape(3)))
        return self

    def build(self) -> Model:
        if self._n == 0:
            raise DesignError("the model has no nodes", key="nodes")
        x = np.concatenate(self._x, axis=1)
        F = np.concatenate(self._F, axis=2)
        n = self._n
        fixed = np.zeros((6, n), bool)
        pp = np.full((3, n), np.nan)
        pf = _nan_frames(n)
        for nodes, rows, position, frame in self._holds:
            if nodes.size and (nodes.min() < 0 or nodes.max() >= n):
                raise DesignError(f"held node index out of range 0..{n - 1}", key="supports")
            for r in rows:
                fixed[r, nodes] = True
            if position is not None:
                for r in rows:
                    if r < 3:
                        pp[r, nodes] = position[r]
            if frame is not None:
                pf[:, :, nodes] = frame[:, :, None]
        loads = np.zeros((6, n))
        for nodes, f, m in self._loads:
            np.add.at(loads, (slice(0, 3), nodes), f[:, None])
            np.add.at(loads, (slice(3, 6), nodes), m[:, None])
        return Model(positions=x, frames=F, groups=tuple(self._groups), fixed=fixed,
                     prescribed_positions=pp, prescribed_frames=pf, nodal_loads=loads)


# ---------------------------------------------------------------------- rod geometry helpers
def straight_rod(start, end, n_elements: int, a2=(0.0, 0.0, 1.0)):
    """Nodes (3, n+1) [m] and frames (3, 3, n+1) of a straight rod with a1 along the rod and a2 the
    part of ``a2`` normal to it."""
    if int(n_elements) < 1:
        raise DesignError("n_elements must be >= 1", key="n_elements")
    start = np.asarray(start, float)
    end = np.asarray(end, float)
    if np.allclose(start, end):
        raise DesignError("rod start and end coincide", key="geometry")
    t = np.linspace(0.0, 1.0, int(n_elements) + 1)
    x = start[:, None] + (end - start)[:, None] * t[None, :]
    F = rot.frame_from_tangent(np.repeat((end - start)[:, None], t.size, axis=1), a2)
    return x, F


def arc_rod(center, radius: float, start_angle: float, end_angle: float, n_elements: int,
            normal=(0.0, 0.0, 1.0), reference=(1.0, 0.0, 0.0), a2=None):
    """Circular arc rod: nodes (3, n+1) and frames (3, 3, n+1).

    Points ``center + radius (cos p e1 + sin p e2)`` for p from ``start_angle`` to ``end_angle``
    [rad], with e1 = ``reference`` (made normal to ``normal``), e2 = normal x e1. a1 is the tangent
    in the direction of increasing node index; a2 = ``normal`` unless ``a2`` is given.
    """
    if int(n_elements) < 1:
        raise DesignError("n_elements must be >= 1", key="n_elements")
    if not radius > 0:
        raise DesignError("arc radius must be positive", key="radius")
    nrm = np.asarray(normal, float)
    nrm = nrm / np.linalg.norm(nrm)
    e1 = np.asarray(reference, float)
    e1 = e1 - e1.dot(nrm) * nrm
    e1 = e1 / np.linalg.norm(e1)
    e2 = np.cross(nrm, e1)
    p = np.linspace(start_angle, end_angle, int(n_elements) + 1)
    c = np.asarray(center, float)[:, None]
    x = c + radius * (np.cos(p)[None, :] * e1[:, None] + np.sin(p)[None, :] * e2[:, None])
    sgn = 1.0 if end_angle >= start_angle else -1.0
    t = sgn * (-np.sin(p)[None, :] * e1[:, None] + np.cos(p)[None, :] * e2[:, None])
    F = rot.frame_from_tangent(t, nrm if a2 is None else a2)
    return x, F


def planar_arc_through(start, end, end_tangent_angle: float, n_elements: int, a2=(0.0, 0.0, 1.0)):
    """Circular arc in the x-y plane from ``start`` to ``end`` whose tangent at ``start`` makes
    ``end_tangent_angle`` [rad] with the chord (counter-clockwise); symmetric about the chord's
    bisector. Zero angle gives a straight rod. Returns nodes and frames (a2 = ``a2``)."""
    start = np.asarray(start, float)
    end = np.asarray(end, float)
    if abs(end_tangent_angle) < 1e-12:
        return straight_rod(start, end, n_elements, a2)
    d = end - start
    c = np.linalg.norm(d)
    e = d / c
    nz = np.array([0.0, 0.0, 1.0])
    perp = np.cross(nz, e)
    R = c / (2.0 * np.sin(abs(end_tangent_angle)))
    sgn = np.sign(end_tangent_angle)
    center = start + 0.5 * d - sgn * perp * R * np.cos(end_tangent_angle)
    phi0 = np.arctan2(*(start - center)[[1, 0]])
    phi1 = np.arctan2(*(end - center)[[1, 0]])
    if sgn > 0:  # clockwise from start to end
        while phi1 > phi0:
            phi1 -= 2 * np.pi
    else:
        while phi1 < phi0:
            phi1 += 2 * np.pi
    return arc_rod(center, R, phi0, phi1, n_elements, normal=(0, 0, 1), reference=(1, 0, 0), a2=a2)


def rod_from_points(points, a2=(0.0, 0.0, 1.0), transport: bool = True):
    """Frames (3, 3, n) for a rod through ``points`` (3, n) [m].

    Nodal tangents are the normalised central differences (one-sided at the ends). With
    ``transport`` the a2 director is parallel-transported from the first node (a2 at the first node
    = part of ``a2`` normal to the tangent), which gives a twist-free frame field; otherwise a2 is
    the projection of ``a2`` at each node. Returns (points, frames).
    """
    x = np.asarray(points, float)
    if x.ndim != 2 or x.shape[0] != 3 or x.shape[1] < 2:
        raise DesignError("points must have shape (3, n) with n >= 2", key="points")
    d = np.diff(x, axis=1)
    ln = np.linalg.norm(d, axis=0)
    if np.any(ln <= 0):
        raise DesignError("consecutive rod points coincide", key="points")
    u = d / ln
    t = np.empty_like(x)
    t[:, 0] = u[:, 0]
    t[:, -1] = u[:, -1]
    t[:, 1:-1] = u[:, :-1] + u[:, 1:]
    if not transport:
        return x, rot.frame_from_tangent(t, a2)
    F = np.empty((3, 3, x.shape[1]))
    F[:, :, 0] = rot.frame_from_tangent(t[:, 0], a2)
    tn = t / np.linalg.norm(t, axis=0)
    # parallel transport: rotate the previous frame by the smallest rotation taking t_k-1 to t_k
    Q = rot.rotation_between(tn[:, :-1], tn[:, 1:])
    for k in range(1, x.shape[1]):  # geometry set-up only, not a hot path
        F[:, :, k] = Q[:, :, k - 1] @ F[:, :, k - 1]
    return x, F
