"""One Newton (issue 12) and the engine's speed-ups (issue 14): ``solve_newton`` is ``solve_path`` with
no unknowns; the step control of load levels; tangent patterns shared across models of the same
topology; lazily evaluated member states; the converged state's tangent taken from the last iterate;
the honest residual of the one measure."""

import numpy as np
import pytest

from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod
from bendact_cli.mechanics.solvers import stability as stab
from bendact_cli.mechanics.solvers.bordered import BorderedPath, relative_residual, solve_path
from bendact_cli.mechanics.solvers.newton import _Pattern, assemble_tangent, roundoff_floor, solve_newton
from bendact_cli.mechanics.stages import Jack, Stage, member_states, run_stages
from bendact_cli.mechanics.structure import StructureBuilder

SEC = BeamSection(EA=1e8, GA2=4e7, GA3=4e7, GJ=8e3, EI2=1e4, EI3=1.5e4)


def cantilever(n=8, force=(0.0, 3.0e3, 2.0e3), length=4.0, section=SEC):
    x, F = straight_rod((0, 0, 0), (length, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, section, length / n))
    b.hold(0, "all")
    b.add_load(n, force=force)
    return b.build()


@pytest.mark.parametrize("n, steps", [(6, 1), (8, 3), (12, (0.2, 0.7, 1.0))])
def test_solve_newton_is_solve_path_without_unknowns(n, steps):
    """The same iterates: solve_newton against solve_path on the path 0 -> p with the load steps as levels
    (large loads, several steps: the secant predictor and the line-search retry are exercised; past the
    lateral buckling load of this cantilever, so unwatched: the comparison is of the two code paths)."""
    m = cantilever(n, force=(0.0, 2.0e3, 1.5e3))
    a = solve_newton(m, load_steps=steps, tol=1e-10, stability="off")
    levels = list(np.arange(1, steps + 1) / steps) if isinstance(steps, int) else list(steps)
    path = BorderedPath(model=m, loads_start=np.zeros_like(m.nodal_loads), loads_end=m.nodal_loads)
    b = solve_path(path, m.positions, m.frames, tol=1e-10, max_iterations=50, initial_step=levels[0],
                   min_step=levels[0] / 2 ** 12, easy_iterations=50, max_rotation=np.inf, max_translation=np.inf,
                   branch_guard=False, levels=levels, singular_start="stop", stability="off")
    assert a.success and b.success, (a.message, b.message)
    assert a.iterations == b.iterations and np.array_equal(a.x, b.x)
    assert np.array_equal(a.history["residual_norm"], b.history["residual_norm"])
    assert len(a.snapshots) == len(levels)        # one per load step
    # the large deflection is real (not a linear answer): the tip moved by a sizeable fraction of L
    assert np.abs(a.x[:, -1] - m.positions[:, -1]).max() > 0.1


def test_failed_steps_are_retried_at_their_targets():
    """With levels, a failed step is halved and the steps then climb back to the failed target (the load
    factors of the history land on the level), instead of growing past it."""
    m = cantilever(8, force=(0.0, 3.0e3, 2.0e3))
    res = solve_newton(m, load_steps=2, max_iterations=3, stability="off")
    assert res.success, res.message
    lam = np.unique(res.history["load_factor"])
    assert lam.size > 2                       # steps were cut
    assert {0.5, 1.0} <= set(lam.tolist())    # ... and the levels were reached exactly
    ref = solve_newton(m, load_steps=16, tol=1e-8, stability="off")
    assert np.abs(res.x - ref.x).max() < 1e-6


def test_solve_path_levels_are_checked():
    m = cantilever(4)
    path = BorderedPath(model=m, loads_start=np.zeros_like(m.nodal_loads), loads_end=m.nodal_loads)
    with pytest.raises(Exception, match="levels"):
        solve_path(path, m.positions, m.frames, levels=(0.5, 0.4, 1.0))
    with pytest.raises(Exception, match="levels"):
        solve_path(path, m.positions, m.frames, levels=(0.5, 0.9))


def test_cached_pattern_binds_the_groups_of_its_model():
    """Two models of one mesh with different sections share the scatter indices, never the groups:
    each assembled tangent is that model's own (the stiffer section gives the larger stiffness)."""
    m1 = cantilever(6)
    m2 = cantilever(6, section=BeamSection(EA=3e8, GA2=1.2e8, GA3=1.2e8, GJ=2.4e4, EI2=3e4, EI3=4.5e4))
    p1, p2 = _Pattern(m1, m1.free_dofs()), _Pattern(m2, m2.free_dofs())
    assert p1.free_idx is p2.free_idx                            # shared (cached) indices
    assert p1.groups[0][0] is m1.groups[0] and p2.groups[0][0] is m2.groups[0]
    K1 = assemble_tangent(m1, m1.positions, m1.frames, p1)
    K2 = assemble_tangent(m2, m2.positions, m2.frames, p2)
    assert np.allclose(K2, 3.0 * K1, rtol=1e-12, atol=1e-12 * np.abs(K1).max())   # all stiffnesses x 3
    assert not np.allclose(K1, K2)
    fresh = _Pattern._build(m2.n_nodes, m2.free_dofs(), list(m2.groups))
    assert np.array_equal(fresh[0], p2.free_idx)


def _jacked_frame():
    b = StructureBuilder()
    x, F = straight_rod((0, 0, 0), (2, 0, 0), 6)
    rod = b.add_nodes(x, F)
    A = b.add_nodes(np.array([2.0, 0.0, -1.0]))[0]
    b.rod("rod", np.vstack([rod[:-1], rod[1:]]), SEC)
    b.cables("tie", [[rod[-1]], [A]], 2e6, force=0.0)
    b.hold([rod[0]], "all")
    b.hold([A], "translations")
    return b.build(), rod


def test_member_states_are_evaluated_lazily_and_equal_the_direct_ones():
    s, rod = _jacked_frame()
    loads = np.zeros((6, s.n_nodes))
    loads[2, rod[3]] = -500.0
    res = run_stages(s, [Stage("jack", jack=(Jack("tie", 800.0),)), Stage("load", loads=loads)])
    assert res.success, res.message
    for st in res.states:
        lazy = st.members
        assert type(lazy).__name__ == "_LazyMembers" and lazy._structure is not None   # not evaluated yet
        direct = member_states(st.structure)
        assert set(lazy) == set(direct) and len(lazy) == len(direct)
        for name, ms in direct.items():
            assert np.allclose(lazy[name].axial_force, ms.axial_force, rtol=1e-14, atol=0.0)
        assert isinstance(lazy, dict) and "tie" in lazy
    assert res.state("jack").members["tie"].axial_force[0] == pytest.approx(800.0, rel=1e-9)


def test_reported_inertia_is_that_of_the_converged_state():
    """The n₋ + n₀ reported per converged step (taken from the last iterate's tangent when its correction
    was small) equals the count of a tangent assembled at the converged state — on a stable stage and on
    a von Mises truss held past its limit point by a prescribed motion (one negative eigenvalue)."""
    s, rod = _jacked_frame()
    res = run_stages(s, [Stage("jack", jack=(Jack("tie", 800.0),))])
    st = res.state("jack")
    model = st.structure.model()
    K = assemble_tangent(model, st.x, st.frames)
    assert st.negative_eigenvalues[-1] == stab.critical_count(K) == 0
    # a prescribed-motion solve that ends on an unstable state: a straight pinned rod pushed in by 5 %
    # of its length, held straight (~200 x its Euler load: several n₋). (The §3.6.3 bend used here
    # before is stable: its symmetric part's n₋ was an artefact, tests/unit/test_stability_nonsymmetric.py)
    n, L = 12, 2.0
    x, F = straight_rod((0, 0, 0), (L, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, BeamSection(EA=1e7, GA2=1e7, GA3=1e7, GJ=80.0, EI2=100.0, EI3=150.0), L / n))
    b.hold(0, ["ux", "uy"])
    b.hold(n, ["ux", "uy"], position=(0.95 * L, 0.0, 0.0))
    m = b.build().planar()
    r = solve_newton(m, load_steps=4, record_energy=False)
    assert r.success
    reported = r.history["negative_eigenvalues"]
    assert reported[np.isfinite(reported)][-1] == stab.critical_count(assemble_tangent(m, r.x, r.frames)) > 0


def test_residual_at_the_rounding_floor_is_reported_as_reached():
    """The one residual measure reports the residual reached at the rounding floor (it passes any
    tolerance), never a value made up from the tolerance; above the floor it is the plain ratio."""
    m = cantilever(6, force=(0.0, 0.0, 0.0))
    free6 = m.free_dofs()
    Lc = m.characteristic_length()
    floor = roundoff_floor(m, m.positions)
    for bump, at_floor in ((1e-3 * floor / SEC.EA, True), (1e-6, False)):
        x = m.positions.copy()
        x[0, -1] += bump                           # stretch the last element
        res, r = relative_residual(m, x, m.frames, m.nodal_loads, free6, Lc, floor, 1e-9)
        f_int, (sf, sm) = m.internal_forces(x, m.frames, return_scale=True)
        num = max(np.abs(r[:3]).max(), np.abs(r[3:]).max() / Lc)
        assert num > 0.0 and float(res) == pytest.approx(num / max(sf, sm / Lc), rel=1e-12)
        assert (res <= 1e-14) == at_floor          # at the floor it passes even 1e-14; above, not


def _planar_cantilever(n=10, P=4.0e3):
    """A 4 m cantilever in the x-y plane under a large in-plane tip load (stable, stiffening: no
    critical point on the way; the tip turns by ~60 deg)."""
    x, F = straight_rod((0, 0, 0), (4.0, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, SEC, 4.0 / n))
    b.hold(0, "all")
    b.add_load(n, force=(0.0, -P, 0.0))
    return b.build().planar()


@pytest.mark.parametrize("case", ["bathe_bolourchi", "planar_cantilever"])
def test_large_corrections_on_a_stable_path_are_not_halved(case):
    """Issue 14: the watch's trust region halved the Bathe-Bolourchi bend's steps (75 iterations against
    38 unwatched) although its path is stable; a large first correction is now accepted when the stiffness
    along it stays positive (the overloaded arch of tests/verification/test_limit_points.py, whose leap
    crosses the snap-through, is still halved and located). Watched = unwatched: same iterations, same
    states, on the bend and on a flexible cantilever whose first corrections leave the trust region."""
    if case == "bathe_bolourchi":
        from tests.verification.test_ch3_formfinding import bathe_model
        m, steps = bathe_model(8), (0.5, 0.75, 1.0)
    else:
        m, steps = _planar_cantilever(), 2
    watched = solve_newton(m, load_steps=steps, record_energy=False)
    plain = solve_newton(m, load_steps=steps, record_energy=False, stability="off")
    assert watched.success and plain.success, watched.message
    extent = float(np.linalg.norm(np.ptp(m.positions, axis=1)))
    assert np.abs(plain.x - m.positions).max() > 4 * stab.LEAP_TRANSLATION * extent   # large corrections
    assert watched.iterations == plain.iterations
    assert np.abs(watched.x - plain.x).max() < 1e-9 * extent
    assert np.nanmax(watched.history["negative_eigenvalues"]) == 0
