"""Analytic RigidLink tangent and the one-pass axial (cable / strut) kernel (issue #14, goals 1 and 2).

* RigidLink: the analytic consistent tangent against the central-difference tangent of its end forces
  (``newton.element_tangent_fd``, the oracle: perturbations x + h e_k, exp(h e_k^) Λ) on random 3D
  states with relative rotations up to 2.9 rad, offsets and pinned links; Newton with either tangent
  on an eccentric bracket with a large deflection (same path, same iteration count, fast tail).
* Axial kernel: the compiled loop (numba) against the NumPy reference on mixed bars / jacks / taut and
  slack ties; the one-entry state memo against fresh evaluations (group copies with new forces or
  rest lengths, as the stages make them, never see a stale entry).
"""

import copy

import numpy as np
import pytest

from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements import _axial_kernel as ak
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.elements.truss import Truss
from bendact_cli.mechanics.model import BeamSection, planar_arc_through, straight_rod
from bendact_cli.mechanics.solvers.newton import _Pattern, assemble_tangent, element_tangent_fd, solve_newton
from bendact_cli.mechanics.structure import RigidLink, StructureBuilder
from tests.conftest import FDOnly

FD_AGREEMENT = 1e-6          # the criterion (central differences, h ~ 6e-6)


def random_links(rng, k, rotation_scale, offset_scale, pinned=False, gap=0.05):
    """k links stress free in a random reference, then moved to a random state: node a anywhere with
    any frame, node b's frame off the rigid relative rotation by up to ``rotation_scale`` rad, node b
    off the offset point by ``gap`` m."""
    x0 = rng.normal(size=(3, 2 * k))
    x0[:, k:] = x0[:, :k] + offset_scale * rng.normal(size=(3, k))
    F0 = rot.expm_so3(rng.normal(scale=2.0, size=(3, 2 * k)))
    kr = np.zeros(k) if pinned else rng.uniform(1e2, 1e6, k)
    link = RigidLink.from_state(np.array([np.arange(k), np.arange(k) + k]), x0, F0, rng.uniform(1e3, 1e7, k), kr)
    Ra = rot.expm_so3(rng.normal(scale=2.0, size=(3, k)))
    axis = rng.normal(size=(3, k))
    axis /= np.linalg.norm(axis, axis=0)
    Rb = rot.compose(rot.expm_so3(axis * rng.uniform(0.0, rotation_scale, k)), rot.compose(Ra, link.Q))
    xa = rng.normal(size=(3, k))
    xb = xa + rot.matvec(Ra, link.offset) + gap * rng.normal(size=(3, k))
    return link, (xa, xb, Ra, Rb)


def relative_error(K, K_ref):
    return np.abs(K - K_ref).max(axis=(0, 1)) / np.abs(K_ref).max(axis=(0, 1))


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("rotation_scale", [1e-9, 0.3, 1.5, 2.9])
@pytest.mark.parametrize("offset_scale, pinned", [(0.0, False), (0.4, False), (0.4, True), (2.0, False)])
def test_rigid_link_tangent_matches_central_differences(seed, rotation_scale, offset_scale, pinned):
    rng = np.random.default_rng(100 * seed + int(10 * rotation_scale))
    link, state = random_links(rng, 30, rotation_scale, offset_scale, pinned)
    K = link.tangent(*state)
    K_fd = element_tangent_fd(link, *state)
    assert K.shape == (12, 12, 30)
    assert relative_error(K, K_fd).max() < FD_AGREEMENT
    # large relative rotations were really exercised
    d, arm, theta, kt, kr = link._errors(*state)
    assert np.linalg.norm(theta, axis=0).max() > 0.6 * rotation_scale


def test_rigid_link_geometric_terms_are_needed():
    """The tangent without its geometric part (n̂ â and the rotation of E) misses the FD tangent by far
    in a loaded state: the comparison above can fail."""
    rng = np.random.default_rng(7)
    link, state = random_links(rng, 20, 2.0, 0.5, gap=0.2)
    K = link.tangent(*state)
    K_fd = element_tangent_fd(link, *state)
    n = link.k_t * link._errors(*state)[0]
    arm = link._errors(*state)[1]
    K_mat = K.copy()
    K_mat[3:6, 3:6] += np.einsum("in,jn->ijn", arm, n) - np.einsum("in,in->n", n, arm) * np.eye(3)[:, :, None]
    assert relative_error(K_mat, K_fd).max() > 1e-3
    assert relative_error(K, K_fd).max() < FD_AGREEMENT


def test_rigid_link_memo_follows_the_state():
    """end_forces then tangent at one state (the memo) equals the tangent of a fresh group; a new state
    gives new forces."""
    rng = np.random.default_rng(3)
    link, state = random_links(rng, 5, 1.0, 0.3)
    f1 = link.end_forces(*state)
    K1 = link.tangent(*state)
    fresh = RigidLink(link.nodes, link.k_t, link.k_r, link.Q, link.offset)
    assert np.array_equal(K1, fresh.tangent(*state)) and np.array_equal(f1, fresh.end_forces(*state))
    xa, xb, Ra, Rb = state
    f2 = link.end_forces(xa, xb + 0.01, Ra, Rb)
    assert np.abs(f2 - f1).max() > 1e-3 * np.abs(f1).max()
    # the memo hands out its own arrays read-only, never the group's data
    assert link.k_t.flags.writeable and link.k_r.flags.writeable and link.offset.flags.writeable


def bracket_cantilever(stiffness_factor=1e2, load=(0.0, -900.0, 600.0)):
    """A clamped 2 m rod with an eccentric rigid bracket (RigidLink, offset from rod node 6) loaded at
    its tip: a 3D deflection of 0.05 .. 0.2 m carried through the link."""
    sec = BeamSection(EA=1e8, GA2=4e7, GA3=4e7, GJ=8e3, EI2=1e4, EI3=1.5e4)
    b = StructureBuilder()
    x, F = straight_rod((0, 0, 0), (2, 0, 0), 8)
    rod = b.add_nodes(x, F)
    b.rod("rod", np.vstack([rod[:-1], rod[1:]]), sec)
    b.hold(rod[0], "all")
    e = np.array([0.0, 0.15, 0.1])
    c = b.add_nodes(x[:, 6] + e, rot.frame_from_tangent(e))[0]
    b.joints("bracket", [[rod[6]], [c]], kind="rigid", stiffness_factor=stiffness_factor)
    b.load(c, np.array(load))
    return b.build()


@pytest.mark.parametrize("stiffness_factor, scale", [(1e2, 1.0), (1e3, 0.5), (1e4, 0.3)])
def test_newton_with_analytic_link_tangent(stiffness_factor, scale):
    """One load step, plain Newton: the analytic link tangent follows the FD-tangent path (the same
    iterates to rounding, no more iterations) and ends with a fast (super-linear) tail."""
    s = bracket_cantilever(stiffness_factor, (0.0, -900.0 * scale, 600.0 * scale))
    m = s.model()
    fd = m.with_groups(tuple(FDOnly(g) if isinstance(g, RigidLink) else g for g in m.groups))
    kw = dict(tol=1e-12, max_iterations=30, record_energy=False, stability="off", load_steps=(1.0,),
              adaptive=False, extrapolate=False, line_search=False)
    ra, rf = solve_newton(m, **kw), solve_newton(fd, **kw)
    assert ra.success and rf.success
    assert ra.iterations <= rf.iterations
    assert np.abs(ra.x - s.positions).max() > 0.04         # a nonlinear deflection (2 % of the span and more)
    assert np.abs(ra.x - rf.x).max() < 1e-8
    r = np.asarray(ra.history["residual_norm"])
    assert r[-1] < 1e-2 * r[-2]          # the last iteration gains two digits or more (to the rounding floor)


def deviator_tied_arch(stiffness_factor=1.0, span=4.0, n=16, deviators=(4, 8, 12), depth=0.25,
                       load=(0.0, -150.0, 30.0)):
    """A 3D tied arch (GEM rod, chord angle 0.45 rad) whose tie runs over three rigid deviators: each a
    RigidLink from a rod node to a tip ``depth`` m below it (an eccentric rigid strut carried by the
    rod node's frame), the tie cut 1 % short (pre-tensioned) from support to tip to tip to support;
    loads (N) on every inner rod node, out of plane too. Returns the Structure."""
    sec = BeamSection(EA=2.5e7, GA2=1e7, GA3=1e7, GJ=3000.0, EI2=6000.0, EI3=6000.0)
    b = StructureBuilder()
    x, F = planar_arc_through(np.zeros(3), np.array([span, 0.0, 0.0]), 0.45, n)
    rod = b.add_nodes(x, F)
    b.rod("arch", np.vstack([rod[:-1], rod[1:]]), sec)
    tips = b.add_nodes(x[:, list(deviators)] - np.array([[0.0], [depth], [0.0]]))
    b.joints("deviators", np.vstack([rod[list(deviators)], tips]), kind="rigid", stiffness_factor=stiffness_factor)
    chain = np.concatenate([[rod[0]], tips, [rod[-1]]])
    xs = b.positions()
    L = np.linalg.norm(xs[:, chain[1:]] - xs[:, chain[:-1]], axis=0)
    b.cables("tie", np.vstack([chain[:-1], chain[1:]]), 5e6, rest_length=0.99 * L)
    b.hold(rod[0], ["ux", "uy", "uz", "wx"])
    b.hold(rod[-1], ["uy", "uz", "wx"])
    b.load(rod[1:-1], load)
    return b.build()


def newton_trace(model, x, frames, iterations):
    """|r|∞ [N, N m] of the free DoFs before each of ``iterations`` plain Newton iterations (full steps,
    the solver's update x += Δu, Λ <- exp(Δw^) Λ) from (x, frames): the convergence rate without the
    solver's relative measure and rounding floor."""
    pattern = _Pattern(model, model.free_dofs())
    out = []
    for _ in range(iterations):
        r = pattern.reduce(model.residual(x, frames))
        out.append(np.abs(r).max())
        K = assemble_tangent(model, x, frames, pattern)
        d = pattern.expand(np.linalg.solve(K if isinstance(K, np.ndarray) else K.toarray(), r))
        x = x + d[:3]
        frames = np.einsum("ijn,jkn->ikn", rot.expm_so3(d[3:]), frames)
    return np.array(out)


@pytest.mark.parametrize("stiffness_factor", [1.0, 1e3])
def test_tied_arch_with_rigid_deviators_converges_like_the_fd_tangent(stiffness_factor):
    """From the converged state at 80 % load to 100 %: the analytic link tangent gives the FD tangent's
    iterates (both residual traces agree to 1e-3 relative, the FD error shows in the 4th digit of the
    near-converged residuals) and reaches
    the floor; the deviator tips moved with the rod frames (a 3D, nonlinear state)."""
    s = deviator_tied_arch(stiffness_factor)
    m = s.model()
    fd = m.with_groups(tuple(FDOnly(g) if isinstance(g, RigidLink) else g for g in m.groups))
    start = solve_newton(m.with_loads(0.8 * m.nodal_loads), record_energy=False, stability="off")
    assert start.success
    ta = newton_trace(m, start.x, start.frames, 7)
    tf = newton_trace(fd, start.x, start.frames, 7)
    above = ta > 1e-6 * ta[0]
    assert above.sum() >= 4
    assert np.all(np.abs(ta[above] - tf[above]) <= 1e-3 * ta[above])
    assert ta[-1] < 1e-5 * ta[0] * max(1.0, stiffness_factor)
    final = solve_newton(m, start.x, start.frames, record_energy=False, stability="off")
    assert final.success and np.abs(final.x - s.positions).max() > 0.05


# ====================================================================== axial kernel
def random_axial(rng, m):
    xa = rng.normal(size=(3, m))
    xb = xa + rng.normal(size=(3, m))
    L = np.linalg.norm(xb - xa, axis=0)
    mode = rng.integers(0, 3, m).astype(np.int64)
    L0 = L * rng.uniform(0.9, 1.1, m)                  # ties taut and slack
    EA = rng.uniform(1e5, 1e8, m)
    T = np.where(mode == ak.JACK, rng.uniform(0.0, 1e4, m), 0.0)
    return xa, xb, mode, EA, np.where(mode == ak.JACK, 1.0, L0), T


@pytest.mark.parametrize("m", [1, 7, 300])
def test_compiled_axial_kernel_matches_numpy(monkeypatch, m):
    pytest.importorskip("numba")
    monkeypatch.delenv("BENDACT_NO_NUMBA", raising=False)
    assert ak.kernel() is not None, "numba imports but the axial kernel did not build"
    rng = np.random.default_rng(m)
    args = random_axial(rng, m)
    ref = ak.axial_numpy(*args, 1e-6, True)
    got = ak.axial_state(*args, 1e-6, True)
    if m > 10:
        assert np.any(ref[3]) and np.any((args[2] == ak.TIE) & ~ref[3])     # taut and slack ties present
    for a, b in zip(ref, got):
        assert a.shape == b.shape
        scale = np.abs(a).max() if a.dtype != bool else 1
        assert np.abs(np.asarray(a, float) - np.asarray(b, float)).max() <= 1e-14 * scale
    fwd = ak.axial_state(*args, 1e-6, False)
    assert fwd[5] is None and np.array_equal(fwd[4], got[4])


@pytest.mark.parametrize("no_numba", ["1", "0"])
def test_cable_memo_never_serves_a_stale_state(monkeypatch, no_numba):
    if no_numba == "0":
        pytest.importorskip("numba")
    monkeypatch.setenv("BENDACT_NO_NUMBA", no_numba)
    rng = np.random.default_rng(5)
    xa = rng.normal(size=(3, 4))
    xb = xa + rng.normal(size=(3, 4))
    L = np.linalg.norm(xb - xa, axis=0)
    c = Cable(np.array([[0, 1, 2, 3], [4, 5, 6, 7]]), 1e6, [100.0, np.nan, np.nan, 50.0],
              [np.nan, 0.95 * L[1], 1.05 * L[2], np.nan])
    f = c.end_forces(xa, xb)
    K = c.tangent(xa, xb)
    fresh = Cable(c.nodes, c.EA, c.prescribed_force, c.rest_length)
    assert np.array_equal(K, fresh.tangent(xa, xb)) and np.array_equal(f, fresh.end_forces(xa, xb))
    # slack / taut unchanged: element 2 (longer unstressed length) is slack, carries nothing
    assert list(c.is_slack(xa, xb)) == [False, False, True, False]
    assert c.axial_force(xa, xb)[2] == 0.0 and np.all(f[:, 2] == 0.0)
    assert c.axial_force(xa, xb)[1] == pytest.approx(1e6 * (L[1] - 0.95 * L[1]) / (0.95 * L[1]), rel=1e-12)
    # new jack forces (Newton unknowns) and a stage-style copy with a new rest length: new answers
    c2 = c.with_forces(np.array([300.0, 0.0, 0.0, 60.0]))
    assert c2.axial_force(xa, xb)[0] == 300.0 and c.axial_force(xa, xb)[0] == 100.0
    c3 = copy.copy(c)
    object.__setattr__(c3, "rest_length", np.array([np.nan, 0.9 * L[1], 0.99 * L[2], np.nan]))
    N3 = c3.axial_force(xa, xb)
    assert N3[2] > 0.0 and N3[1] > c.axial_force(xa, xb)[1]
    assert c.end_forces(xa, xb)[0, 2] == 0.0
    # a new state
    assert not np.array_equal(c.end_forces(xa, xb + 0.1), f)
    assert c.EA.flags.writeable and c.rest_length.flags.writeable and c.prescribed_force.flags.writeable


def test_truss_memo_and_tiled_batches():
    """Tiled batches (central differences) bypass the memo; a stage-style copy with a new rest length
    gets its own forces."""
    rng = np.random.default_rng(9)
    xa = rng.normal(size=(3, 3))
    xb = xa + rng.normal(size=(3, 3))
    t = Truss(np.array([[0, 1, 2], [3, 4, 5]]), 1e7, np.linalg.norm(xb - xa, axis=0) * 0.98)
    f = t.end_forces(xa, xb)
    eye = np.repeat(np.eye(3)[:, :, None], 3, axis=2)
    K_fd = element_tangent_fd(t, xa, xb, eye, eye, active=[0, 1, 2, 6, 7, 8])
    K = t.tangent(xa, xb)
    assert relative_error(K, K_fd).max() < FD_AGREEMENT
    t2 = copy.copy(t)
    object.__setattr__(t2, "rest_length", t.rest_length * 1.01)
    assert np.all(t2.axial_force(xa, xb) < t.axial_force(xa, xb))
    assert np.array_equal(t.end_forces(xa, xb), f)
