"""The compiled assembly passes (mechanics/_assembly_kernel.py; issue #14, goals 2 and 4).

``Model.internal_forces`` and ``newton.assemble_tangent`` make one compiled call per element group
(gather, element loop, scatter into the nodal array / the dense tangent / the CSC data). Their
references are the NumPy assembly of the same element kernels (``_assembly_kernel.kernels`` off, the
groups' compiled loops on: what the code did before), which they must equal bit for bit — forces,
force scales, dense tangents and CSC matrices (data, indices, indptr) — on a family of models: planar
and 3D rods of 1 to 200 elements, stress-free curved rods, struts and cables (jacks, taut and slack
ties), rigid links with offsets, parametric groups (the stages' jacks) updated between calls, groups
with a central-difference tangent or no registered kernel, and nodes where 3 to 6 elements of one
group and of several groups meet (sums of three and more terms, where the order of the additions
shows in the bits). Newton iterates are the same bits on both. The full NumPy fallback
(``BENDACT_NO_NUMBA=1``) gives the same forces (rods: bitwise; struts / cables / links: to 1e-14)
and tangents to 1e-13 relative, like the element kernels' own tests.
"""

import contextlib

import numpy as np
import pytest
import scipy.sparse as sp

from bendact_cli.mechanics import _assembly_kernel as asm
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements import _axial_kernel as ak
from bendact_cli.mechanics.elements import _rod_kernel as rk
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.elements.truss import Truss
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, arc_rod, planar_arc_through, straight_rod
from bendact_cli.mechanics.solvers import newton as nw
from bendact_cli.mechanics.solvers.bordered import ParametricGroup
from bendact_cli.mechanics.structure import RigidLink, StructureBuilder
from tests.conftest import FDOnly

pytest.importorskip("numba")

#: full NumPy fallback vs compiled: the element kernels' agreement (matrix products associated
#: otherwise, axial and link arithmetic in another order: a few ulp)
FALLBACK_AGREEMENT = 1e-13

SECTION = BeamSection(EA=1e7, GA2=4e6, GA3=4e6, GJ=2e3, EI2=1e3, EI3=3e3)


@pytest.fixture
def compiled(monkeypatch):
    monkeypatch.delenv("BENDACT_NO_NUMBA", raising=False)
    assert asm.kernels() is not None, "numba imports but the assembly passes did not build"
    assert rk.kernel() is not None and ak.kernel() is not None


@contextlib.contextmanager
def numpy_assembly():
    """The NumPy assembly (np.bincount) over the same, compiled, element kernels: the code before
    the compiled assembly passes."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(asm, "kernels", lambda: None)
        yield


# ----------------------------------------------------------------------------- the family
class Spring:
    """A duck-typed translational group (no registered kernel, no tangent: central differences)."""

    name = "spring"
    uses_rotations = False

    def __init__(self, nodes, k=2.0e4):
        self.nodes = np.asarray(nodes, int).reshape(2, -1)
        self.k = k

    def end_forces(self, xa, xb, Ra=None, Rb=None):
        d = xb - xa
        f = np.zeros((12, d.shape[1]))
        f[0:3] = -self.k * d * (1.0 + d * d)
        f[6:9] = self.k * d * (1.0 + d * d)
        return f

    def nodal_stiffness(self):
        return np.full((12, self.nodes.shape[1]), self.k)

    def energy(self, xa, xb, Ra=None, Rb=None):
        return np.zeros(self.nodes.shape[1])


def planar(n):
    x, F = planar_arc_through((0, 0, 0), (4.0, 0, 0), 0.5, n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, SECTION, 4.3 / n))
    b.hold(0, "all")
    b.hold(n, ["ux", "uy"])
    return b.build().planar()


def cantilever3d(n):
    x, F = straight_rod((0, 0, 0), (2.0, 0.3, 0.1), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, SECTION, 2.0 / n * 1.01))
    b.hold(0, "all")
    b.add_load(n, force=(-300.0, 800.0, 150.0), moment=(50.0, 0, -80))
    return b.build()


def curved(n):
    x, F = arc_rod((1.0, 0, 0), 1.0, np.pi, 0.6 * np.pi, n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.array([np.arange(n), np.arange(1, n + 1)]), SECTION, x, F))
    b.hold(0, "all")
    return b.build()


def mixed(n=12, wrap=False):
    """Rod + struts + cables (jacks, a taut and a slack tie), the struts' and cables' ends at rod
    nodes and shared tips (3 to 4 contributions per entry there)."""
    x, F = planar_arc_through((0, 0, 0), (4.0, 0, 0), 0.4, n)
    b = ModelBuilder()
    idx = b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.array([idx[:-1], idx[1:]]), SECTION, x, F))
    xt = x[:, [3, 6, 9]] - np.array([[0.0], [0.3], [0.05]])
    tips = b.add_nodes(xt)
    struts = Truss(np.array([[3, 6, 9, 4], [tips[0], tips[1], tips[2], tips[0]]]), 2e6,
                   np.array([0.29, 0.31, 0.3, 0.45]))
    chain = np.array([0, tips[0], tips[1], tips[2], n])
    xs = np.concatenate([x, xt], axis=1)
    L = np.linalg.norm(xs[:, chain[1:]] - xs[:, chain[:-1]], axis=0)
    cables = Cable(np.vstack([chain[:-1], chain[1:]]), 5e6, [2e3, np.nan, np.nan, 1e3],
                   [np.nan, 0.99 * L[1], 1.02 * L[2], np.nan])
    if wrap:
        struts, cables = ParametricGroup(struts), ParametricGroup(cables)
    b.add_group(struts)
    b.add_group(cables)
    b.hold(0, "all")
    b.hold(n, ["uy", "uz", "wx", "wy"])
    return b.build()


def star(arms=5):
    """``arms`` rods of one group meeting at the centre node (a sum of ``arms`` tangent blocks and
    end forces there), springs between the tips (a duck-typed group),
    a FD-only rod between tips, and rigid links from the centre and a tip to a node on an offset."""
    ang = 2 * np.pi * np.arange(arms) / arms + 0.1
    tips = np.array([np.cos(ang), np.sin(ang), 0.2 * np.sin(3 * ang)])
    x = np.concatenate([np.zeros((3, 1)), tips, [[0.0], [0.0], [0.15]]], axis=1)
    F = rot.frame_from_tangent(np.concatenate([np.array([[0.3], [0.2], [0.9]]), tips, [[0.0], [1.0], [0.0]]], axis=1))
    t = np.arange(1, arms + 1)
    off = arms + 1
    b = ModelBuilder()
    b.add_nodes(x, F)
    # arms alternately from and to the centre: its entries sum i-end and j-end blocks of the group, in the
    # order of the selected entries (all i-end rows first), not element by element
    ends = np.array([np.where(t % 2 == 1, 0, t), np.where(t % 2 == 1, t, 0)])
    b.add_group(BeamGEM.stress_free(ends, SECTION, x, F, name="arms", length_factor=0.98))
    b.add_group(FDOnly(BeamGEM.stress_free(np.array([t[:2], t[1:3]]), SECTION, x, F, name="fd")))
    b.add_group(Spring(np.array([t[:-1], t[1:]])))
    b.add_group(RigidLink.from_state(np.array([[0, t[2]], [off, off]]), x, F, 1e6, 1e4))
    b.hold(t[-1], "all")
    b.add_load(off, force=(10.0, -20.0, 5.0))
    return b.build()


def links():
    """The eccentric bracket of the link tests: a rod with a rigid link from a rod node to a tip."""
    sec = BeamSection(EA=1e8, GA2=4e7, GA3=4e7, GJ=8e3, EI2=1e4, EI3=1.5e4)
    b = StructureBuilder()
    x, F = straight_rod((0, 0, 0), (2, 0, 0), 8)
    rod = b.add_nodes(x, F)
    b.rod("rod", np.vstack([rod[:-1], rod[1:]]), sec)
    b.hold(rod[0], "all")
    e = np.array([0.0, 0.15, 0.1])
    c = b.add_nodes(x[:, 6] + e, rot.frame_from_tangent(e))[0]
    b.joints("bracket", [[rod[6]], [c]], kind="rigid", stiffness_factor=1e2)
    b.load(c, np.array([0.0, -900.0, 600.0]))
    return b.build().model()


FAMILY = {
    **{f"planar {n}": (lambda n=n: planar(n)) for n in (1, 2, 7, 40, 200)},
    **{f"3d {n}": (lambda n=n: cantilever3d(n)) for n in (1, 3, 20, 200)},
    "curved 9": lambda: curved(9),
    "mixed": mixed,
    "mixed parametric": lambda: mixed(wrap=True),
    "star 3": lambda: star(3),
    "star 6": lambda: star(6),
    "links": links,
}


def states(model, rng):
    """The reference state, a small and a large disturbance of it (3D positions and spins)."""
    out = []
    for sx, sw in ((0.0, 0.0), (1e-3, 1e-3), (0.05, 0.6)):
        x = model.positions + sx * rng.normal(size=model.positions.shape)
        F = rot.rotate_frames(sw * rng.normal(size=(3, model.n_nodes)), model.frames)
        out.append((x, F))
    return out


def evaluate(model, x, F, dense_limit, monkeypatch):
    monkeypatch.setattr(nw, "DENSE_LIMIT", dense_limit)
    f, scale = model.internal_forces(x, F, return_scale=True)
    pat = nw._Pattern(model, model.free_dofs())
    return f, scale, nw.assemble_tangent(model, x, F, pat)


def same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a.view(np.uint8), b.view(np.uint8))


def same_matrix(K, K_ref):
    if sp.issparse(K_ref):
        return (sp.issparse(K) and K.format == "csc" and K.shape == K_ref.shape and same_bits(K.indptr, K_ref.indptr)
                and same_bits(K.indices, K_ref.indices) and same_bits(K.data, K_ref.data))
    return isinstance(K, np.ndarray) and same_bits(K, K_ref)


# ----------------------------------------------------------------------------- compiled = NumPy assembly, bitwise
@pytest.mark.parametrize("name", list(FAMILY))
@pytest.mark.parametrize("dense_limit", [nw.DENSE_LIMIT, 0])
def test_compiled_assembly_is_the_numpy_assembly_bit_for_bit(compiled, monkeypatch, name, dense_limit):
    model = FAMILY[name]()
    for k, (x, F) in enumerate(states(model, np.random.default_rng(len(name)))):
        f, scale, K = evaluate(model, x, F, dense_limit, monkeypatch)
        with numpy_assembly():
            f_ref, scale_ref, K_ref = evaluate(model, x, F, dense_limit, monkeypatch)
        assert same_bits(f, f_ref), (name, k)
        assert scale == scale_ref and all(type(v) is float for v in scale)
        assert same_matrix(K, K_ref), (name, k)
        assert np.abs(f).max() > 0 or k == 0
    if dense_limit == 0 and nw._Pattern(model, model.free_dofs()).nf:
        assert sp.issparse(K)


def test_parametric_group_follows_its_updates(compiled, monkeypatch):
    """A jack's force changed between two calls (``ParametricGroup.update``, as ``set_parameters``
    does between Newton iterates) changes the compiled forces and tangent exactly as the NumPy ones."""
    model = mixed(wrap=True)
    x, F = states(model, np.random.default_rng(3))[1]
    jacks = model.groups[2]
    before = evaluate(model, x, F, nw.DENSE_LIMIT, monkeypatch)
    jacks.update(jacks.current.with_forces(np.array([3.5e3, 0.0, 0.0, 0.5e3])))
    after = evaluate(model, x, F, nw.DENSE_LIMIT, monkeypatch)
    with numpy_assembly():
        ref = evaluate(model, x, F, nw.DENSE_LIMIT, monkeypatch)
    assert same_bits(after[0], ref[0]) and same_matrix(after[2], ref[2])
    assert not np.array_equal(after[0], before[0]) and not np.array_equal(after[2], before[2])


def test_nan_state_gives_nan_scale_on_both(compiled, monkeypatch):
    model = mixed()
    x = model.positions.copy()
    x[1, 5] = np.nan
    f, scale, _ = evaluate(model, x, model.frames, nw.DENSE_LIMIT, monkeypatch)
    with numpy_assembly():
        f_ref, scale_ref, _ = evaluate(model, x, model.frames, nw.DENSE_LIMIT, monkeypatch)
    assert np.isnan(scale[0]) and np.isnan(scale_ref[0])
    assert np.array_equal(f, f_ref, equal_nan=True)


@pytest.mark.parametrize("make, kw", [
    (lambda: planar(10), dict(load_steps=(1.0,))),
    (lambda: planar(40), dict(load_steps=(1.0,))),
    (lambda: cantilever3d(20), dict(load_steps=4, tol=1e-12)),
    (lambda: mixed(wrap=False), dict(load_steps=2)),
    (links, dict()),
])
def test_newton_iterates_are_the_same_bits(compiled, monkeypatch, make, kw):
    # (the compiled plain loop on the pattern's LU, as the NumPy path: its own band choice moves round-off,
    # tests/unit/test_plain_lu_choice.py)
    monkeypatch.setattr(nw.banded, "COMPILED_CHOICE", False)
    model = make()
    if not np.any(model.nodal_loads):
        model = model.with_loads(np.where(model.free_dofs(), 1.0, 0.0) * np.array([[0], [-30.0], [5], [0], [0], [0]]))
    res = nw.solve_newton(model, record_energy=False, **kw)
    with numpy_assembly():
        ref = nw.solve_newton(model, record_energy=False, **kw)
    assert res.success and ref.success
    assert res.iterations == ref.iterations
    assert same_bits(res.x, ref.x) and same_bits(res.frames, ref.frames)
    assert same_bits(np.asarray(res.history["residual_norm"]), np.asarray(ref.history["residual_norm"]))


# ----------------------------------------------------------------------------- the full NumPy fallback
@pytest.mark.parametrize("name", ["planar 7", "3d 20", "curved 9", "mixed parametric", "star 6", "links"])
def test_numpy_fallback_gives_the_same_results(compiled, monkeypatch, name):
    model = FAMILY[name]()
    for x, F in states(model, np.random.default_rng(11)):
        for limit in (nw.DENSE_LIMIT, 0):
            f, scale, K = evaluate(model, x, F, limit, monkeypatch)
            monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
            assert asm.kernels() is None and rk.kernel() is None
            f_np, scale_np, K_np = evaluate(model, x, F, limit, monkeypatch)
            monkeypatch.delenv("BENDACT_NO_NUMBA")
            fs = np.abs(f_np).max()
            assert np.abs(f - f_np).max() <= FALLBACK_AGREEMENT * fs
            assert np.allclose(scale, scale_np, rtol=FALLBACK_AGREEMENT, atol=0)
            Kd, Kd_np = (K.toarray(), K_np.toarray()) if sp.issparse(K_np) else (K, K_np)
            assert sp.issparse(K) == sp.issparse(K_np)
            assert np.abs(Kd - Kd_np).max() <= FALLBACK_AGREEMENT * np.abs(Kd_np).max()
    if name.startswith(("planar", "3d", "curved")):     # rods alone: the forces are the same bits
        assert same_bits(f, f_np)


# ----------------------------------------------------------------------------- every scatter copy = np.bincount
@pytest.mark.parametrize("m", [1, 5, 300])
def test_every_compiled_scatter_adds_in_bincounts_order(compiled, m):
    """Each copy of the scatter loops (rod file, axial file, assembly module) against np.bincount
    on repeated indices (up to ~30 terms per entry, of mixed signs and magnitudes, NaN peaks), the
    tangent entries over a subset of the (i, j) pairs with dropped (-1) positions; the axial copies'
    skipping of the rotation rows / columns when those are exact zeros."""
    rng = np.random.default_rng(m)
    size = 40
    f = rng.normal(size=(12, m)) * 10.0 ** rng.integers(-8, 8, size=(12, m))
    idx = rng.integers(0, size, size=(12, m)).astype(np.int64)
    K = rng.normal(size=(12, 12, m)) * 10.0 ** rng.integers(-8, 8, size=(12, 12, m))
    kpos = np.where(rng.random((12, 12, m)) < 0.3, -1, rng.integers(0, size, size=(12, 12, m))).astype(np.int64)
    kpos[rng.random(12) < 0.3, :, :] = -1                      # pairs dropped at every element
    pairs = np.flatnonzero((kpos >= 0).reshape(144, m).any(axis=1)).astype(np.int64)
    kp = np.ascontiguousarray(kpos.reshape(144, m)[pairs])

    def reference(K, f):
        sel = kpos.ravel() >= 0
        return (np.bincount(kpos.ravel()[sel], weights=K.ravel()[sel], minlength=size),
                np.bincount(idx.ravel(), weights=f.ravel(), minlength=size),
                np.abs(f).reshape(4, -1).max(axis=1))

    K_ref, f_ref, peak_ref = reference(K, f)
    rk.assembly()
    ak.assembly()
    for module in (rk, ak):
        total, peak = np.zeros(size), np.zeros(4)
        module._scatter_forces(idx, f, total, peak, False)
        assert same_bits(total, f_ref) and same_bits(peak, peak_ref)
        out = np.zeros(size)
        module._scatter_tangent(pairs, kp, K, out, False)
        assert same_bits(out, K_ref)
    out = np.zeros(size)
    asm.kernels().scatter_tangent(pairs, kp, K, out)
    assert same_bits(out, K_ref)
    # the rod pass's scatter from the eight distinct blocks of each element tangent (the other eight
    # their negatives) and the axial pass's from the one block K_jj: the bits of the full tangents'
    U = rng.normal(size=(m, 72)) * 10.0 ** rng.integers(-8, 8, size=(m, 72))
    K_rod = np.empty((12, 12, m))
    rk._expand_tangent(U, K_rod)
    assert np.array_equal(K_rod[6:9, 0:3], -K_rod[0:3, 0:3]) and np.array_equal(K_rod[9:12, 6:9], -K_rod[3:6, 0:3])
    out = np.zeros(size)
    rk._scatter_blocks(pairs, kp, U, out)
    assert same_bits(out, reference(K_rod, f)[0])
    kjj = rng.normal(size=(m, 9)) * 10.0 ** rng.integers(-8, 8, size=(m, 9))
    K_ax = np.zeros((12, 12, m))
    block = kjj.T.reshape(3, 3, m)
    K_ax[0:3, 0:3] = K_ax[6:9, 6:9] = block
    K_ax[0:3, 6:9] = K_ax[6:9, 0:3] = -block
    out = np.zeros(size)
    ak._scatter_block(pairs, kp, kjj, out)
    assert same_bits(out, reference(K_ax, f)[0])
    # axial elements: rotation rows / columns exact zeros (either sign), skipped
    rot_rows = (np.arange(12) % 6) >= 3
    Kt = K.copy()
    Kt[rot_rows] = 0.0
    Kt[:, rot_rows] = -0.0
    ft = f.copy()
    ft[rot_rows] = -0.0
    Kt_ref, ft_ref, peakt_ref = reference(Kt, ft)
    for module in (rk, ak):
        total, peak = np.zeros(size), np.zeros(4)
        module._scatter_forces(idx, ft, total, peak, True)
        assert same_bits(total, ft_ref) and same_bits(peak, peakt_ref)
        out = np.zeros(size)
        module._scatter_tangent(pairs, kp, Kt, out, True)
        assert same_bits(out, Kt_ref)
    f[4, 0] = np.nan
    for module in (rk, ak):
        peak = np.zeros(4)
        module._scatter_forces(idx, f, np.zeros(size), peak, False)
        assert np.isnan(peak[1]) and same_bits(peak[[0, 2, 3]], peak_ref[[0, 2, 3]])


def test_topology_and_maps_are_shared_by_the_models_of_a_mesh(compiled):
    """Stage copies of a Model (new groups, same mesh) share the mesh data; a new set of free DoFs
    gets its own tangent positions."""
    m1 = mixed()
    m2 = m1.with_groups(m1.groups).with_loads(2.0 * m1.nodal_loads)
    assert m1._assembly_plan() is not m2._assembly_plan()
    assert m1._assembly_plan().topology is m2._assembly_plan().topology
    topo = m1._assembly_plan().topology
    p1 = nw._Pattern(m1, m1.free_dofs())
    a = topo.tangent_maps(p1.free_idx, p1.nf, True)
    assert topo.tangent_maps(p1.free_idx.copy(), p1.nf, True) is a
    m3 = m1.planar()
    p3 = nw._Pattern(m3, m3.free_dofs())
    b = m3._assembly_plan().topology.tangent_maps(p3.free_idx, p3.nf, True)
    assert b is not a and b[1] == p3.nf ** 2
    # planar: the pairs of the rod's held DoFs (uz, wx, wy at both ends) are not visited at all
    assert max(pairs.size for pairs, _ in b[0]) < max(pairs.size for pairs, _ in a[0]) == 144


def test_rod_state_memo_serves_only_its_own_state_and_reference(compiled, monkeypatch):
    """The tangent pass takes the force part from the last force pass only at the very state and
    reference data of that pass: forces at A then the tangent at A (memo), at B (fresh), after
    forces at B the tangent at A (fresh), after the rest lengths changed (fresh), at a NaN state
    (fresh); every tangent equals the NumPy assembly's bit for bit."""
    model = cantilever3d(12)
    (xa, Fa), (xb, Fb) = states(model, np.random.default_rng(5))[1:]
    pat = nw._Pattern(model, model.free_dofs())

    def reference(x, F):
        with numpy_assembly():
            return nw.assemble_tangent(model, x, F, pat)

    ws = model._assembly_plan().items[0][5]
    model.internal_forces(xa, Fa)
    assert ws[-1] == 1.0
    assert same_bits(nw.assemble_tangent(model, xa, Fa, pat), reference(xa, Fa))
    assert same_bits(nw.assemble_tangent(model, xb, Fb, pat), reference(xb, Fb))
    model.internal_forces(xb, Fb)
    assert same_bits(nw.assemble_tangent(model, xa, Fa, pat), reference(xa, Fa))
    xc = xb.copy()
    xc[0, 3] = np.nextafter(xc[0, 3], np.inf)            # one ulp off the memo's state
    assert same_bits(nw.assemble_tangent(model, xc, Fb, pat), reference(xc, Fb))
    model.internal_forces(xa, Fa)
    g = model.groups[0]
    object.__setattr__(g, "rest_length", g.rest_length * 1.01)
    K = nw.assemble_tangent(model, xa, Fa, pat)
    assert same_bits(K, reference(xa, Fa))
    assert not same_bits(K, nw.assemble_tangent(cantilever3d(12), xa, Fa, pat))
    xn = xa.copy()
    xn[1, 4] = np.nan
    model.internal_forces(xn, Fa)
    assert np.array_equal(nw.assemble_tangent(model, xn, Fa, pat), reference(xn, Fa), equal_nan=True)
    # a tangent at another state clears the memo (its state slots now hold that state): a later
    # tangent at the forces' state is evaluated afresh, right
    object.__setattr__(g, "rest_length", g.rest_length / 1.01)
    model.internal_forces(xa, Fa)
    assert ws[-1] == 1.0
    assert same_bits(nw.assemble_tangent(model, xb, Fb, pat), reference(xb, Fb))
    assert ws[-1] == 0.0
    assert same_bits(nw.assemble_tangent(model, xa, Fa, pat), reference(xa, Fa))
    # a state equal to the memo's but for the sign of zeros (-0.0 == 0.0): the tangent is that of the
    # state given, to the bit
    xz, Fz = np.array(model.positions, dtype=float), np.array(model.frames, dtype=float)   # (node 0 at the origin)
    xz[xz == 0.0] = 0.0
    Fz[Fz == 0.0] = 0.0
    model.internal_forces(xz, Fz)
    xz[xz == 0.0] = -0.0
    Fz[Fz == 0.0] = -0.0
    assert (np.signbit(xz) & (xz == 0.0)).any() or (np.signbit(Fz) & (Fz == 0.0)).any()
    assert same_bits(nw.assemble_tangent(model, xz, Fz, pat), reference(xz, Fz))
