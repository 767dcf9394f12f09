"""A 3D structure for staged analysis: nodes, rods, struts, cables, joints, supports, loads.

This is the input type of the staged-analysis engine (:mod:`bendact_cli.mechanics.stages`). It is
always three-dimensional; a planar problem is a 3D one with held DoFs (:meth:`Structure.planar`).
A structure is a *state description*: named members (each one element group of the core), the
held DoFs with their target positions / frames, and the nodal loads. A stage returns a new
structure (members added, removed, jacked, locked; supports moved; loads replaced), so the state of
every member after every stage can be kept.

Member kinds (one element group each, see notes/CORE_API.md)
------------------------------------------------------------
* ``"rod"``: geometrically exact Reissner-Simo elements (:class:`~.elements.beam_gem.BeamGEM`);
  also used for rigidly connected deviators (a short stiff beam element);
* ``"strut"``: pinned two-node bars in tension and compression (:class:`~.elements.truss.Truss`);
* ``"cable"``: tension-only (:class:`~.elements.cable.Cable`), each element either a *jack*
  (force mode, prescribed tension) or *locked* (length mode, unstressed length L0);
* ``"joint"``: :class:`RigidLink` penalty links between two nodes, pinned (translations only) or
  rigid (translations and relative rotation), optionally *eccentric*: the second node sits at a
  rigid offset from the first, carried by the first node's frame (a strut end welded to a bracket
  on the rod).

Conventions: positions (3, n) [m], frames (3, 3, n) (columns a1, a2, a3), loads (6, n) [N, N m]
(spatial), held DoFs (6, n) bool in the rows ``ux, uy, uz, wx, wy, wz``. Nodes attached to no
member (e.g. the anchor of a cable added in a later stage) are held where they are when the
structure is compiled into a :class:`~.model.Model`.
"""

from __future__ import annotations

import functools
from dataclasses import MISSING, dataclass, fields, replace

import numpy as np

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements import _memo
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.elements.truss import Truss, chord
from bendact_cli.mechanics.model import DOF_NAMES, BeamSection, Model, _share_group_data

__all__ = ["RigidLink", "Member", "Structure", "StructureBuilder", "MEMBER_KINDS", "member_axial_force"]

MEMBER_KINDS = ("rod", "strut", "cable", "joint")
_DOF = {name: k for k, name in enumerate(DOF_NAMES)}


# ====================================================================== eccentric / rigid joints
@dataclass(frozen=True, eq=False)
class RigidLink:
    """Penalty links between node pairs (ElementGroup protocol), with an optional rigid offset.

    Node b is held at the point ``x_a + Λa ρ`` carried by node a's frame, ρ (3, k) the offset in
    a's material axes (zero: coincident nodes, a plain joint). Translational error
    ``d = x_b - x_a - Λa ρ``, force ``n = k_t d`` [N]; rotational error of the relative rotation
    ``E = Λb Qᵀ Λaᵀ`` (Q = Λaᵀ Λb of the reference state): θ = log E, ``m = k_r θ`` [N m]
    (k_r = 0: pinned). Internal end forces: ``f_a = -n, m_a = -m - (Λa ρ) × n, f_b = n, m_b = m``
    (the link force acts at the offset point: moment balance ``d × n = 0``). With ρ = 0 this is the
    JointGroup of formfind.

    Consistent tangent analytic (:meth:`tangent`, derivation there); ``newton.element_tangent_fd``
    (central differences of :meth:`end_forces`, batch_tiling) is kept as its test oracle. The errors
    (d, arm, θ) of the last state are kept in a one-entry memo (elements/_memo.py) for the tangent
    that follows the end forces at the same Newton iterate.

    nodes (2, k); k_t (k,) [N/m]; k_r (k,) [N m/rad]; Q (3, 3, k); offset ρ (3, k) [m].
    """

    nodes: np.ndarray
    k_t: np.ndarray
    k_r: np.ndarray
    Q: np.ndarray
    offset: np.ndarray
    name: str = "joints"
    uses_rotations: bool = True
    batch_tiling = True

    def __post_init__(self):
        object.__setattr__(self, "_memo", [None])

    @classmethod
    def from_state(cls, nodes, x, frames, k_t, k_r, name="joints") -> "RigidLink":
        """Links stress free in the state (x (3, n), frames (3, 3, n)): ρ = Λaᵀ (x_b - x_a), Q = Λaᵀ Λb."""
        nodes = np.asarray(nodes, int).reshape(2, -1)
        Ra, Rb = frames[:, :, nodes[0]], frames[:, :, nodes[1]]
        rho = np.einsum("kin,kn->in", Ra, x[:, nodes[1]] - x[:, nodes[0]])
        Q = np.einsum("kin,kjn->ijn", Ra, Rb)
        m = nodes.shape[1]
        return cls(nodes, np.broadcast_to(np.asarray(k_t, float), (m,)).copy(),
                   np.broadcast_to(np.asarray(k_r, float), (m,)).copy(), Q, rho, name)

    @property
    def n_elements(self) -> int:
        return self.nodes.shape[1]

    def _tiled(self, m: int):
        k = self.k_t.size
        reps = m // k if k else 1
        if reps == 1:
            return self.k_t, self.k_r, self.Q, self.offset
        return (np.tile(self.k_t, reps), np.tile(self.k_r, reps), np.tile(self.Q, (1, 1, reps)),
                np.tile(self.offset, reps))

    def _errors(self, xa, xb, Ra, Rb):
        """(d (3, m) [m], arm Λa ρ (3, m) [m], θ = log E (3, m) [rad], k_t, k_r (m,)) at the state;
        memoised for the batch of the links themselves (not for tiled FD batches)."""
        m = xa.shape[1]
        ref = (self.k_t, self.k_r, self.Q, self.offset)
        if m == self.k_t.size:
            key = _memo.state_key(xa, xb, Ra, Rb)
            hit = _memo.recall(self._memo, ref, key)
            if hit is not None:
                return hit + (self.k_t, self.k_r)
        kt, kr, Q, rho = self._tiled(m)
        arm = np.einsum("ikn,kn->in", Ra, rho)
        d = xb - xa - arm
        E = np.einsum("ikn,jkn->ijn", Rb, Q)
        E = np.einsum("ikn,jkn->ijn", E, Ra)
        out = (d, arm, rot.logm_so3(E))
        if m == self.k_t.size:
            _memo.store(self._memo, ref, key, out)     # (the stiffness arrays stay the group's, writable)
        return out + (kt, kr)

    def end_forces(self, xa, xb, Ra, Rb) -> np.ndarray:
        d, arm, theta, kt, kr = self._errors(xa, xb, Ra, Rb)
        n = kt * d
        m = kr * theta
        out = np.empty((12, xa.shape[1]))
        out[0:3], out[3:6], out[6:9], out[9:12] = -n, -m - rot._cross(arm, n), n, m
        return out

    def tangent(self, xa, xb, Ra, Rb) -> np.ndarray:
        """Consistent tangent (12, 12, k) of :meth:`end_forces` with respect to the element DoFs
        q = [u_a, w_a, u_b, w_b] (translations [m], spatial spins [rad] applied as Λ <- exp(ŵ) Λ, the
        solver's update), material and geometric parts.

        Linearisation (â = hat(Λa ρ), n̂ = hat(n), J⁻¹ = T⁻¹(θ) the inverse left differential of exp):

        * the arm turns with node a: δ(Λa ρ) = w_a × arm = -â w_a, so δd = δu_b - δu_a + â w_a, δn = k_t δd;
        * E = Λb Qᵀ Λaᵀ is perturbed on the left: exp(ŵ_b) E exp(-ŵ_a) = exp((w_b - E w_a)^) E, so
          δθ = J⁻¹(θ) (δw_b - E δw_a) and J⁻¹(θ) E = J⁻¹(θ)ᵀ (= T⁻¹(-θ)); δm = k_r δθ;
        * δ(arm × n) = δarm × n + arm × δn = n̂ â w_a + â δn (the geometric term n̂ â).

        Blocks (rows f_a, m_a, f_b, m_b; columns u_a, w_a, u_b, w_b)::

            f_a: [ k_t I,  -k_t â,                         -k_t I,  0       ]
            m_a: [ k_t â,   k_r J⁻ᵀ - k_t â â - n̂ â,       -k_t â,  -k_r J⁻¹ ]
            f_b: [-k_t I,   k_t â,                           k_t I,  0       ]
            m_b: [ 0,      -k_r J⁻ᵀ,                         0,      k_r J⁻¹ ]

        Not symmetric away from equilibrium (n̂ â, and J⁻¹ at finite θ), as the FD tangent it replaces."""
        d, arm, theta, kt, kr = self._errors(xa, xb, Ra, Rb)
        m = xa.shape[1]
        n = kt * d
        A = _hat(arm)
        Ji = rot.t_operator_inverse(theta)
        ktI = kt * _EYE3
        ktA = kt * A
        krJ = kr * Ji
        krJt = np.swapaxes(krJ, 0, 1)
        # â â = a aᵀ - |a|² I and n̂ â = a nᵀ - (n·a) I (no batched 3x3 products needed)
        aa = np.einsum("in,in->n", arm, arm)
        na = np.einsum("in,in->n", n, arm)
        AA = np.einsum("in,jn->ijn", arm, arm) - aa * _EYE3
        NA = np.einsum("in,jn->ijn", arm, n) - na * _EYE3
        K = np.zeros((12, 12, m))
        K[0:3, 0:3] = ktI
        K[0:3, 3:6] = -ktA
        K[0:3, 6:9] = -ktI
        K[6:9, 0:3] = -ktI
        K[6:9, 3:6] = ktA
        K[6:9, 6:9] = ktI
        K[3:6, 0:3] = ktA
        K[3:6, 3:6] = krJt - kt * AA - NA
        K[3:6, 6:9] = -ktA
        K[3:6, 9:12] = -krJ
        K[9:12, 3:6] = -krJt
        K[9:12, 9:12] = krJ
        return K

    def nodal_stiffness(self) -> np.ndarray:
        t = np.repeat(self.k_t[None, :], 3, axis=0)
        arm2 = np.sum(self.offset ** 2, axis=0)
        r = np.repeat((self.k_r + self.k_t * arm2)[None, :], 3, axis=0)
        return np.concatenate([t, r, t, np.repeat(self.k_r[None, :], 3, axis=0)], axis=0)

    def energy(self, xa, xb, Ra, Rb) -> np.ndarray:
        d, _, theta, kt, kr = self._errors(xa, xb, Ra, Rb)
        return 0.5 * (kt * np.einsum("in,in->n", d, d) + kr * np.einsum("in,in->n", theta, theta))

    def link_force(self, xa, xb, Ra, Rb):
        """Link force n (3, k) [N] (on node b) and moment m (3, k) [N m] (spatial)."""
        d, _, theta, kt, kr = self._errors(xa, xb, Ra, Rb)
        return kt * d, kr * theta

    def subset(self, mask) -> "RigidLink":
        return replace(self, nodes=self.nodes[:, mask], k_t=self.k_t[mask], k_r=self.k_r[mask],
                       Q=self.Q[:, :, mask], offset=self.offset[:, mask])


_EYE3 = np.eye(3)[:, :, None]


def _hat(v):
    """Skew matrices (3, 3, m) of vectors v (3, m) (v̂ u = v × u)."""
    z = np.zeros_like(v[0])
    return np.array([[z, -v[2], v[1]], [v[2], z, -v[0]], [-v[1], v[0], z]])


# ====================================================================== members
@dataclass(frozen=True, eq=False)
class Member:
    """A named member set: ``kind`` (one of MEMBER_KINDS) and its element group (``group.nodes``
    (2, n_el)). ``breaking_force`` etc. live on the group where the element kind has them."""

    name: str
    kind: str
    group: object

    @property
    def nodes(self) -> np.ndarray:
        nodes = self.group.nodes
        # (np.asarray of an ndarray is the array itself: returned without the call)
        return nodes if type(nodes) is np.ndarray else np.asarray(nodes)

    @property
    def n_elements(self) -> int:
        return self.nodes.shape[1]


def member_axial_force(member: Member, x, frames) -> np.ndarray:
    """Axial force (n_el,) [N], tension positive, along each element's chord: cables and struts their
    N; rods (and rigid beam deviators) the spatial stress resultant n = Λr N projected on the chord
    (for a rod whose a1 follows its tangent this is N1 up to the shear term; the material components
    are in ``MemberState.section_forces``); joints the magnitude |n| of the link force."""
    g = member.group
    nodes = member.nodes
    xa, xb, Ra, Rb = x[:, nodes[0]], x[:, nodes[1]], frames[:, :, nodes[0]], frames[:, :, nodes[1]]
    if member.kind in ("cable", "strut"):
        return g.axial_force(xa, xb)
    if member.kind == "rod":
        return rod_axial_force(g.section_resultants(xa, xb, Ra, Rb), xa, xb)
    n, _ = g.link_force(xa, xb, Ra, Rb)
    return np.sqrt(np.einsum("in,in->n", n, n))


def rod_axial_force(resultants: dict, xa, xb) -> np.ndarray:
    """Axial force (n_el,) [N] of rod elements from their ``section_resultants`` (the spatial resultant
    Λr N projected on the chord xa -> xb (3, n_el)): see :func:`member_axial_force`."""
    n_sp = np.einsum("ijn,jn->in", resultants["frame"], resultants["force"])
    _, e = chord(xa, xb)
    return np.einsum("in,in->n", n_sp, e)


def _check_member(m: Member, n: int):
    """DesignError unless ``m`` has a known kind and references nodes 0..n-1 only."""
    if m.kind not in MEMBER_KINDS:
        raise DesignError(f"member kind must be one of {', '.join(MEMBER_KINDS)}, got {m.kind!r}",
                          key=f"members.{m.name}")
    nodes = m.nodes
    if nodes.size and (nodes.min() < 0 or nodes.max() >= n):
        bad = int(nodes.max()) if nodes.max() >= n else int(nodes.min())
        raise DesignError(f"member {m.name!r} references node {bad}, which does not exist (0..{n - 1})",
                          key=f"members.{m.name}")


# ====================================================================== structure
@dataclass(frozen=True, eq=False)
class Structure:
    """Nodes, members, supports and loads (see the module docstring).

    positions (3, n) [m], frames (3, 3, n): the current state (the start of the next stage);
    members: tuple of :class:`Member` (unique names); fixed (6, n) bool held DoFs;
    support_positions (3, n) [m] targets of held translations (NaN: where the node is);
    support_frames (3, 3, n) targets of nodes whose three rotations are held (NaN: current frame);
    loads (6, n) [N, N m]; node_names: optional tuple of n labels (messages).
    """

    positions: np.ndarray
    frames: np.ndarray
    members: tuple
    fixed: np.ndarray
    support_positions: np.ndarray
    support_frames: np.ndarray
    loads: np.ndarray
    node_names: tuple | None = None

    def __post_init__(self):
        names = [m.name for m in self.members]
        if len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            raise DesignError(f"two members are named {dup!r}", key=f"members.{dup}")
        n = self.n_nodes
        for m in self.members:
            _check_member(m, n)

    @classmethod
    def _checked(cls, positions, frames, members, fixed, support_positions, support_frames, loads,
                 node_names=None) -> "Structure":
        """``Structure(...)`` without the member checks of ``__post_init__``, for members the caller has
        made of known kinds on existing nodes with distinct names (e.g. the tied arch's layout)."""
        new = object.__new__(cls)
        new.__dict__.update(positions=positions, frames=frames, members=members, fixed=fixed,
                            support_positions=support_positions, support_frames=support_frames, loads=loads,
                            node_names=node_names)
        return new

    def _vouch(self) -> "Structure":
        """Mark this structure as passing the checks of ``Model.__post_init__`` (frames and support frames
        are rotations, member nodes exist, no node is loose) without running them, for a builder that makes
        them so (the tied arch's layout). Kept for these members, held DoFs, support frames and frames (the
        objects: a copy that changes one of them is not vouched for); read by :meth:`_vouched`. Returns self."""
        self.__dict__["_vouched_for"] = (self.members, self.fixed, self.support_frames, self.frames)
        return self

    def _vouched(self, frames_checked: bool = False) -> bool:
        """True when :meth:`_vouch` marked this structure's members, held DoFs and support frames (the same
        objects) and its frames too, unless ``frames_checked`` (the caller checked them: a stage's
        ``initial_state``)."""
        v = self.__dict__.get("_vouched_for")
        return (v is not None and v[0] is self.members and v[1] is self.fixed and v[2] is self.support_frames
                and (frames_checked or v[3] is self.frames))

    def _evolve(self, **changes) -> "Structure":
        """A copy with ``changes`` made, *without* the member checks of ``__post_init__``: for copies
        whose members are this structure's (validated when it was made), reordered, or replaced by
        members checked by the caller, on the same nodes. ``dataclasses.replace`` re-runs the checks
        (a node-range reduction per member), a share of the set-up of every stage."""
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.__dict__.update(changes)
        return new

    # ------------------------------------------------------------------ lookup
    @property
    def n_nodes(self) -> int:
        return self.positions.shape[1]

    def names(self) -> list[str]:
        return [m.name for m in self.members]

    def member(self, name: str) -> Member:
        for m in self.members:
            if m.name == name:
                return m
        raise DesignError(f"no member named {name!r} (have {', '.join(self.names()) or 'none'})",
                          key=f"members.{name}")

    def node_label(self, k: int) -> str:
        return self.node_names[k] if self.node_names else str(k)

    # ------------------------------------------------------------------ copies
    def with_member(self, member: Member) -> "Structure":
        """Copy with ``member`` replacing the member of the same name (or appended)."""
        _check_member(member, self.n_nodes)
        ms = list(self.members)
        for i, m in enumerate(ms):
            if m.name == member.name:
                ms[i] = member
                return self._evolve(members=tuple(ms))
        return self._evolve(members=tuple(ms) + (member,))

    def without_member(self, name: str) -> "Structure":
        self.member(name)
        return self._evolve(members=tuple(m for m in self.members if m.name != name))

    def with_state(self, x, frames) -> "Structure":
        x, frames = np.asarray(x, float), np.asarray(frames, float)
        if x.shape != self.positions.shape:
            return replace(self, positions=x, frames=frames)    # another node count: check the members
        return self._evolve(positions=x, frames=frames)

    def with_loads(self, loads) -> "Structure":
        return self._evolve(loads=np.asarray(loads, float))

    def planar(self, normal_axis: int = 2) -> "Structure":
        """Copy held to the plane normal to axis ``normal_axis`` (default z: uz, wx, wy held)."""
        rows = {0: [0, 4, 5], 1: [1, 3, 5], 2: [2, 3, 4]}[normal_axis]
        fixed = self.fixed.copy()
        fixed[rows, :] = True
        return self._evolve(fixed=fixed)

    def rotated(self, R) -> "Structure":
        """The structure rigidly rotated by R (3, 3) about the origin: positions, frames, targets and
        loads rotated; members are frame-invariant (material quantities) except cable/strut/link
        data, which are invariant too (lengths, material offsets, relative rotations)."""
        R = np.asarray(R, float)
        pf = self.support_frames.copy()
        ok = np.all(np.isfinite(pf), axis=(0, 1))
        pf[:, :, ok] = np.einsum("ij,jkn->ikn", R, pf[:, :, ok])
        loads = np.concatenate([R @ self.loads[:3], R @ self.loads[3:]])
        if np.any(self.fixed[:, :] != self.fixed[[0, 0, 0, 3, 3, 3], :]):
            raise DesignError("only structures whose nodes hold all or none of their translations / rotations "
                              "can be rotated (held components are axis-aligned)", key="supports")
        return replace(self, positions=R @ self.positions, frames=np.einsum("ij,jkn->ikn", R, self.frames),
                       support_positions=R @ self.support_positions, support_frames=pf, loads=loads)

    # ------------------------------------------------------------------ compile
    def attached_nodes(self) -> np.ndarray:
        """(n,) bool: nodes attached to at least one member element."""
        a = np.zeros(self.n_nodes, bool)
        for m in self.members:
            a[m.nodes.ravel()] = True
        return a

    def model(self, extra_groups=(), *, check: bool = True) -> Model:
        """The core Model of the current state: member groups (+ ``extra_groups``), held DoFs
        (nodes attached to nothing held in all DoFs where they are), targets, loads.

        ``check=False``: the Model is made without the checks of ``Model.__post_init__`` (frames and
        prescribed frames are rotations, group nodes exist, no loose node): for a state known to pass
        them — the staged engine's states after the first stage (frames from the solver, supports and
        members checked where they are changed). About a tenth of a millisecond per stage."""
        fixed = self.fixed.copy()
        # (the nodes attached to no member and the groups with elements, kept for this members tuple: the
        # copies of a stage share it while their members are unchanged — a changed member makes a new tuple)
        kept = self.__dict__.get("_compiled_members")
        if kept is None or kept[0] is not self.members or kept[1] != self.n_nodes:
            loose = ~self.attached_nodes()
            kept = (self.members, self.n_nodes, loose, tuple(m.group for m in self.members if m.n_elements),
                    bool(loose.any()), [None])
            self.__dict__["_compiled_members"] = kept
        if kept[4]:
            fixed[:, kept[2]] = True
        groups = kept[3] + tuple(extra_groups) if extra_groups else kept[3]
        values = dict(positions=self.positions, frames=self.frames, groups=groups, fixed=fixed,
                      prescribed_positions=self.support_positions, prescribed_frames=self.support_frames,
                      nodal_loads=self.loads)
        if check or not _trusted(values):
            m = Model(**values)
        else:
            m = object.__new__(Model)
            d = m.__dict__
            for name, init, factory, default in _model_fields():
                d[name] = values[name] if init else factory() if factory is not MISSING else default
        if not extra_groups:
            # the held / free DoFs of the previous Model made here of these members (the groups) and of the
            # same held DoFs (by content: a structure's fixed array edited in place is a miss), computed by
            # that Model if it was asked: every load case from the erected state makes a Model of them
            key = fixed.tobytes()
            last = kept[5]
            prev = last[0]
            if prev is not None and prev[0] == key:
                cache = m._cache
                for k in _DOF_ENTRIES:
                    v = prev[1].get(k)
                    if v is not None:
                        cache[k] = v
            last[0] = (key, m._cache)
        return _share_group_data(m)


#: Model cache entries that depend on its held DoFs, groups and node count only (Model.held_dofs, free_dofs,
#: frame_held_nodes: read-only arrays), shared by Structure.model between Models of the same members
_DOF_ENTRIES = ("held", "free", "frame_held")


@functools.lru_cache(maxsize=1)
def _model_fields() -> tuple:
    """(name, init, default_factory, default) of Model's fields (set in the instance dict, as
    ``object.__setattr__`` does for a frozen dataclass without slots)."""
    return tuple((f.name, f.init, f.default_factory, f.default) for f in fields(Model))


_MODEL_SHAPES = (("positions", (3,)), ("frames", (3, 3)), ("prescribed_positions", (3,)),
                 ("prescribed_frames", (3, 3)), ("nodal_loads", (6,)))


def _trusted(values) -> bool:
    """The arrays are already what Model.__post_init__ makes of them (float / bool ndarrays of the
    model's shapes); otherwise the checked constructor runs (and names what is wrong)."""
    n = values["positions"].shape[-1]
    return (all(type(values[k]) is np.ndarray and values[k].dtype == np.float64 and values[k].shape == lead + (n,)
                for k, lead in _MODEL_SHAPES)
            and values["fixed"].dtype == np.bool_ and values["fixed"].shape == (6, n))


# ====================================================================== builder
class StructureBuilder:
    """Incremental construction of a :class:`Structure`.

    >>> b = StructureBuilder()
    >>> rod = b.add_nodes(x, F)                                   # doctest: +SKIP
    >>> b.rod("rod", np.vstack([rod[:-1], rod[1:]]), section)    # stress free as placed  # doctest: +SKIP
    >>> b.cables("cables", nodes, EA, force=T)                   # jacks                  # doctest: +SKIP
    >>> b.hold(rod[0], ["ux", "uy"]); s = b.build().planar()      # doctest: +SKIP
    """

    def __init__(self):
        self._x: list[np.ndarray] = []
        self._F: list[np.ndarray] = []
        self._names: list[str] = []
        self._members: list[Member] = []
        self._holds: list = []
        self._loads: list = []
        self._n = 0

    @property
    def n_nodes(self) -> int:
        return self._n

    def positions(self) -> np.ndarray:
        return np.concatenate(self._x, axis=1) if self._x else np.zeros((3, 0))

    def frames(self) -> np.ndarray:
        return np.concatenate(self._F, axis=2) if self._F else np.zeros((3, 3, 0))

    def add_nodes(self, x, frames=None, names=None) -> np.ndarray:
        """Add k nodes (x (3, k) [m], frames (3, 3, k), identity if None); returns their indices."""
        x = np.asarray(x, float)
        if x.ndim == 1:
            x = x[:, None]
        k = x.shape[1]
        F = np.repeat(np.eye(3)[:, :, None], k, axis=2) if frames is None else np.asarray(frames, float)
        if F.ndim == 2:
            F = F[:, :, None]
        if F.shape != (3, 3, k):
            raise DesignError(f"frames must have shape (3, 3, {k})", key="frames")
        self._x.append(x)
        self._F.append(F)
        self._names += list(names) if names is not None else [str(self._n + i) for i in range(k)]
        idx = np.arange(self._n, self._n + k)
        self._n += k
        return idx

    def _check_nodes(self, nodes, name):
        nodes = np.asarray(nodes, int).reshape(2, -1)
        if nodes.size and (nodes.min() < 0 or nodes.max() >= self._n):
            raise DesignError(f"member {name!r} references a node that does not exist (0..{self._n - 1})",
                              key=f"members.{name}")
        if np.any(nodes[0] == nodes[1]):
            raise DesignError(f"member {name!r} joins a node to itself", key=f"members.{name}")
        return nodes

    def add_member(self, member: Member) -> Member:
        self._check_nodes(member.nodes, member.name)
        self._members.append(member)
        return member

    def rod(self, name, nodes, section: BeamSection, rest_length=None, rest_curvature=None,
            rest_strain=None) -> Member:
        """GEM rod elements; stress free in the placed geometry unless ``rest_length`` (n_el,) [m]
        (and ``rest_curvature`` (3, n_el) [1/m], ``rest_strain`` (3, n_el)) are given."""
        nodes = self._check_nodes(nodes, name)
        if rest_length is None:
            g = BeamGEM.stress_free(nodes, section, self.positions(), self.frames(), name=name)
        else:
            g = BeamGEM(nodes, section, rest_length, rest_curvature, rest_strain, name=name)
        return self.add_member(Member(name, "rod", g))

    def struts(self, name, nodes, EA, rest_length=None) -> Member:
        """Pinned bars; unstressed at the placed length unless ``rest_length`` (n_el,) [m]."""
        nodes = self._check_nodes(nodes, name)
        if rest_length is None:
            g = Truss.from_positions(nodes, self.positions(), EA=EA, name=name)
        else:
            g = Truss(nodes, EA, rest_length, name)
        return self.add_member(Member(name, "strut", g))

    def cables(self, name, nodes, EA, force=None, rest_length=None, breaking_force=float("nan")) -> Member:
        """Tension-only cables: jacks with tension ``force`` [N], or of unstressed length
        ``rest_length`` [m] (default: the placed length, i.e. just taut)."""
        nodes = self._check_nodes(nodes, name)
        if force is not None:
            g = Cable.activated(nodes, EA, force, breaking_force=breaking_force, name=name)
        else:
            if rest_length is None:
                x = self.positions()
                rest_length, _ = chord(x[:, nodes[0]], x[:, nodes[1]])
            g = Cable.cut(nodes, EA, rest_length, breaking_force=breaking_force, name=name)
        return self.add_member(Member(name, "cable", g))

    def joints(self, name, nodes, kind="rigid", stiffness_factor: float = 1e3, k_t=None, k_r=None) -> Member:
        """Penalty joints between node pairs (2, k), stress free as placed (coincident nodes: a plain
        joint; separate nodes: an eccentric joint with a rigid offset carried by the first node).
        ``kind`` "rigid" or "pinned"; stiffness = ``stiffness_factor`` x the stiffest element end
        stiffness at either node among the members added so far (formfind's rule), unless
        ``k_t`` [N/m] / ``k_r`` [N m/rad] are given."""
        nodes = self._check_nodes(nodes, name)
        if kind not in ("rigid", "pinned"):
            raise DesignError(f"unknown joint kind {kind!r}; allowed: rigid, pinned", key=f"members.{name}.kind")
        node_kt, node_kr = np.zeros(self._n), np.zeros(self._n)
        for m in self._members:
            k = np.asarray(m.group.nodal_stiffness())
            for end, rows in ((0, slice(0, 6)), (1, slice(6, 12))):
                idx = m.nodes[end]
                np.maximum.at(node_kt, idx, k[rows][:3].max(axis=0))
                np.maximum.at(node_kr, idx, k[rows][3:].max(axis=0))
        if k_t is None:
            k_t = stiffness_factor * np.maximum(node_kt[nodes[0]], node_kt[nodes[1]])
        if k_r is None:
            k_r = stiffness_factor * np.maximum(node_kr[nodes[0]], node_kr[nodes[1]])
        if kind == "pinned":
            k_r = np.zeros(nodes.shape[1])
        if np.any(np.asarray(k_t) <= 0):
            raise DesignError(f"joint {name!r}: a joint needs members with stiffness at its nodes (or k_t)",
                              key=f"members.{name}")
        g = RigidLink.from_state(nodes, self.positions(), self.frames(), k_t, k_r, name=name)
        return self.add_member(Member(name, "joint", g))

    def hold(self, nodes, dofs="all", position=None, frame=None) -> "StructureBuilder":
        """Hold DoFs (``"all"``, ``"translations"``, ``"rotations"`` or a list of 'ux'..'wz') of nodes,
        at ``position`` (3,) / ``frame`` (3, 3) (default: where they are)."""
        nodes = np.atleast_1d(np.asarray(nodes, int))
        rows = _dof_rows(dofs)
        self._holds.append((nodes, rows, None if position is None else np.asarray(position, float),
                            None if frame is None else np.asarray(frame, float)))
        return self

    def load(self, nodes, force=(0.0, 0.0, 0.0), moment=(0.0, 0.0, 0.0)) -> "StructureBuilder":
        self._loads.append((np.atleast_1d(np.asarray(nodes, int)), np.asarray(force, float),
                            np.asarray(moment, float)))
        return self

    def build(self) -> Structure:
        if self._n == 0:
            raise DesignError("the structure has no nodes", key="nodes")
        n = self._n
        fixed = np.zeros((6, n), bool)
        pp = np.full((3, n), np.nan)
        pf = np.full((3, 3, n), np.nan)
        for nodes, rows, pos, frame in self._holds:
            if nodes.size and (nodes.min() < 0 or nodes.max() >= n):
                raise DesignError(f"support on a node that does not exist (0..{n - 1})", key="supports")
            fixed[np.ix_(rows, nodes)] = True
            if pos is not None:
                for r in rows:
                    if r < 3:
                        pp[r, nodes] = pos[r]
            if frame is not None:
                if not all(r in rows for r in (3, 4, 5)):
                    raise DesignError("a prescribed frame needs all three rotations held", key="supports")
                pf[:, :, nodes] = frame[:, :, None]
        loads = np.zeros((6, n))
        for nodes, f, mo in self._loads:
            np.add.at(loads, (slice(0, 3), nodes), f[:, None])
            np.add.at(loads, (slice(3, 6), nodes), mo[:, None])
        return Structure(self.positions(), self.frames(), tuple(self._members), fixed, pp, pf, loads,
                         tuple(self._names))


def _dof_rows(dofs) -> list[int]:
    if isinstance(dofs, str):
        if dofs in ("all", "translations", "rotations"):
            return {"all": [0, 1, 2, 3, 4, 5], "translations": [0, 1, 2], "rotations": [3, 4, 5]}[dofs]
        dofs = [dofs]
    out = []
    for d in dofs:
        if d not in _DOF:
            raise DesignError(f"unknown DoF {d!r}; allowed: all, translations, rotations, {', '.join(DOF_NAMES)}",
                              key="dofs")
        out.append(_DOF[d])
    return out


def structure_from_model(model: Model, names=None, kinds=None) -> Structure:
    """A Structure holding the groups of an existing core Model as members (``names`` / ``kinds``
    per group; defaults: the group names, kinds guessed from the element class)."""
    members = []
    for i, g in enumerate(model.groups):
        name = names[i] if names else getattr(g, "name", f"group{i}")
        if kinds:
            kind = kinds[i]
        elif isinstance(g, Cable):
            kind = "cable"
        elif isinstance(g, Truss):
            kind = "strut"
        elif isinstance(g, BeamGEM):
            kind = "rod"
        else:
            kind = "joint"
        members.append(Member(name, kind, g))
    return Structure(model.positions.copy(), model.frames.copy(), tuple(members), model.fixed.copy(),
                     model.prescribed_positions.copy(), model.prescribed_frames.copy(), model.nodal_loads.copy())


__all__.append("structure_from_model")
