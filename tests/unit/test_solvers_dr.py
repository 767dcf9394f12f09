"""Unit tests of dynamic relaxation (eqs. 39-48): same equilibrium as Newton, histories, options."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod
from bendact_cli.mechanics.solvers.dynamic_relaxation import _peak_state, dr_masses, dr_stiffness_mass, solve_dr
from bendact_cli.mechanics.solvers.newton import solve_newton

# a stocky rod so that the explicit scheme needs few steps in a unit test
SECTION = BeamSection(EA=1.0e4, GA2=5.0e3, GA3=5.0e3, GJ=80.0, EI2=100.0, EI3=150.0)
AGREEMENT = 1e-5  # DR stops at relative residual 1e-8 here; positions agree to ~1e-6 of the length


def model(n=6):
    x, F = straight_rod((0, 0, 0), (3, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, SECTION, 3.0 / n))
    b.hold(0, "all")
    b.add_load(n, force=(0.0, 20.0, 10.0), moment=(5.0, 0, 0))
    return b.build()


@pytest.mark.parametrize("mass", ["lumped", "stiffness"])
@pytest.mark.parametrize("damping", ["kinetic", "viscous"])
def test_dr_reaches_the_newton_equilibrium(damping, mass):
    m = model()
    ref = solve_newton(m, tol=1e-12)
    res = solve_dr(m, mass=mass, damping=damping, residual_tol=1e-8, max_steps=60000,
                   viscous_damping=0.02 if damping == "viscous" else None)
    assert res.success, res.message
    assert np.allclose(res.x, ref.x, atol=AGREEMENT * 3.0)
    assert rot.is_rotation(res.frames, tol=1e-12)
    ke = res.history["kinetic_translational"][-1] + res.history["kinetic_rotational"][-1]
    assert ke <= 1e-12 * max(res.history["kinetic_translational"].max(), 1e-300)


def test_histories_and_snapshots():
    m = model()
    res = solve_dr(m, snapshot_steps=(0, 10, 30), max_steps=20000)
    assert res.iterations > 30
    assert [s for s, _ in res.snapshots] == [0, 10, 30]
    h = res.history
    assert len({len(v) for v in h.values()}) == 1 and h["step"][-1] == res.iterations
    assert set(h) >= {"kinetic_translational", "kinetic_rotational", "residual_norm", "curve_length"}


def test_masses_follow_eq_40_scaling():
    m = model()
    mass, inertia, inv = dr_masses(m, m.positions, m.frames, dt=2.0)
    mass1, inertia1, _ = dr_masses(m, m.positions, m.frames, dt=1.0)
    assert np.allclose(mass, 4 * mass1) and np.allclose(inertia[:, :, 1:], 4 * inertia1[:, :, 1:])  # node 0 clamped
    assert np.allclose(np.einsum("ijn,jkn->ikn", inertia, inv), np.eye(3)[:, :, None])


def test_step_limit_and_bad_options():
    m = model()
    res = solve_dr(m, max_steps=5)
    assert not res.success and res.status == 1 and res.iterations == 5
    with pytest.raises(DesignError, match="damping"):
        solve_dr(m, damping="magic")
    with pytest.raises(DesignError, match="mass"):
        solve_dr(m, mass="consistent")
    with pytest.raises(TypeError, match="bogus"):
        solve_dr(m, bogus=True)


def test_stiffness_mass_is_the_scaled_material_stiffness():
    """M = mass_factor dt²/2 K_m on the free DoFs: symmetric, positive definite (the clamp removes
    the rigid-body motions), scaling with dt², and equal to the tangent for the unstressed
    straight rod (where the geometric part vanishes and T(Θ) = 1)."""
    m = model()
    M1 = dr_stiffness_mass(m, m.positions, m.frames, dt=1.0, mass_factor=2.0)
    M2 = dr_stiffness_mass(m, m.positions, m.frames, dt=2.0, mass_factor=2.0)
    assert np.allclose(M2, 4.0 * M1)
    assert np.allclose(M1, M1.T, rtol=0, atol=1e-12 * abs(M1).max())
    assert np.linalg.eigvalsh(M1).min() > 0
    from bendact_cli.mechanics.solvers.newton import assemble_tangent
    K = assemble_tangent(m, m.positions, m.frames)
    assert np.allclose(M1, K, atol=1e-6 * abs(K).max())


def test_peak_state_is_the_energy_minimum_on_the_last_move():
    """For a quadratic energy (linear residual r = k (a - x)) the secant peak correction lands on
    the minimum exactly (one residual evaluation, which the caller reuses for the next step); a
    move that did not pass the minimum is kept."""
    x_prev = np.zeros((3, 2))
    F = np.repeat(np.eye(3)[:, :, None], 2, axis=2)
    a = np.array([[0.3, -0.1], [0.2, 0.0], [0.0, 0.5]])
    d = np.array([[0.5, -0.2], [0.3, 0.0], [0.0, 0.8]])   # along a, overshooting
    def resid(x):
        r = np.zeros((6, 2))
        r[:3] = 4.0 * (a - x)
        return r
    calls = []
    def residual(xs, Fs):
        calls.append(1)
        r = resid(xs)
        return float(np.abs(r).max()), r
    x = x_prev + d
    t = np.sum(a * d) / np.sum(d * d)
    xp, Fp, measured = _peak_state(x, F, resid(x), resid(x_prev), (d, np.zeros((3, 2))), residual)
    assert np.allclose(xp, x_prev + t * d) and np.allclose(Fp, F)
    assert len(calls) == 1 and np.allclose(measured[1], resid(xp))
    xq, _, none = _peak_state(x, F, resid(x), resid(x_prev), (d, np.zeros((3, 2))))   # plain secant
    assert np.allclose(xq, x_prev + t * d) and none is None
    short = 0.1 * d
    xs, _, _ = _peak_state(x_prev + short, F, resid(x_prev + short), resid(x_prev), (short, np.zeros((3, 2))),
                           residual)
    assert np.array_equal(xs, x_prev + short)


def test_peak_search_finds_the_minimum_of_a_stiffening_energy():
    """Far from the equilibrium the energy along a move stiffens (the stretch of a linear move of
    the spins is of second order, its energy of fourth): for E(t) = -t + 20 t^4 along a unit move
    the secant alone stops at 1/80 of the move, far short of the minimum at t* = 80^(-1/3) = 0.232;
    Brent's method gets within the slope tolerance of it."""
    F = np.repeat(np.eye(3)[:, :, None], 1, axis=2)
    d = np.array([[1.0], [0.0], [0.0]])
    def resid(x):                       # r = -dE/dt along d, t = x[0]
        r = np.zeros((6, 1))
        r[0, 0] = 1.0 - 80.0 * x[0, 0] ** 3
        return r
    x0 = np.zeros((3, 1))
    residual = lambda xs, Fs: (0.0, resid(xs))   # noqa: E731
    x, _, _ = _peak_state(x0 + d, F, resid(x0 + d), resid(x0), (d, np.zeros((3, 1))))
    assert abs(x[0, 0] - 1.0 / 80.0) < 1e-12                   # the secant
    x, _, _ = _peak_state(x0 + d, F, resid(x0 + d), resid(x0), (d, np.zeros((3, 1))), residual)
    t_star = 80.0 ** (-1.0 / 3.0)
    assert abs(1.0 - 80.0 * x[0, 0] ** 3) <= 0.25              # |g(t)| <= 0.25 |g(0)|
    assert abs(x[0, 0] - t_star) < 0.1 * t_star


def test_coupled_mass_needs_far_fewer_steps_than_lumped_masses():
    """Same equilibrium; the step counts are deterministic (no timing involved)."""
    m = model()
    lumped = solve_dr(m, mass="lumped", residual_tol=1e-8, max_steps=60000)
    coupled = solve_dr(m, mass="stiffness", residual_tol=1e-8, max_steps=60000)
    assert lumped.success and coupled.success
    assert np.allclose(coupled.x, lumped.x, atol=AGREEMENT * 3.0)
    assert coupled.iterations * 10 <= lumped.iterations, (coupled.iterations, lumped.iterations)


def test_coupled_mass_dense_and_sparse_paths_agree(monkeypatch):
    from bendact_cli.mechanics.solvers import newton

    m = model()
    dense = solve_dr(m, mass="stiffness", residual_tol=1e-10)
    monkeypatch.setattr(newton, "DENSE_LIMIT", 0)
    M = dr_stiffness_mass(m, m.positions, m.frames)
    assert not isinstance(M, np.ndarray)
    sparse = solve_dr(m, mass="stiffness", residual_tol=1e-10)
    assert dense.success and sparse.success
    assert np.allclose(sparse.x, dense.x, atol=1e-9)



@settings(max_examples=12, deadline=None)
@given(fy=st.floats(-40.0, 40.0), fz=st.floats(-40.0, 40.0), mx=st.floats(-20.0, 20.0))
def test_coupled_mass_dr_matches_newton_for_any_tip_load(fy, fz, mx):
    """Large-displacement cantilever under a random tip force and torque: the coupled-mass DR
    reaches the Newton equilibrium (tip rotations up to ~1 rad for the stocky test rod)."""
    x, F = straight_rod((0, 0, 0), (3, 0, 0), 6)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, 6, SECTION, 0.5))
    b.hold(0, "all")
    b.add_load(6, force=(0.0, fy, fz), moment=(mx, 0.0, 0.0))
    m = b.build()
    ref = solve_newton(m, tol=1e-12, load_steps=4)
    res = solve_dr(m, mass="stiffness", residual_tol=1e-9, max_steps=5000)
    assert ref.success and res.success, res.message
    assert np.allclose(res.x, ref.x, atol=AGREEMENT * 3.0)


def tension_stiffened_cantilever(pull=1.0e4):
    """Cantilever pulled along its axis with a small side load: the tension's geometric stiffness
    (P L^2 / EI = 900 at 10 kN) dwarfs the material bending stiffness that the coupled mass is
    made of, so the coupled-mass DR makes no progress (a stall built on purpose)."""
    section = BeamSection(EA=1.0e8, GA2=5.0e7, GA3=5.0e7, GJ=80.0, EI2=100.0, EI3=150.0)
    x, F = straight_rod((0, 0, 0), (3, 0, 0), 8)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, 8, section, 3.0 / 8))
    b.hold(0, "all")
    b.add_load(8, force=(pull, 50.0, 0.0))
    return b.build()


def test_stagnation_stops_early_with_a_message_naming_what_to_try():
    from bendact_cli.mechanics.solvers.dynamic_relaxation import DEFAULT_MAX_STEPS, STATUS_STALLED

    m = tension_stiffened_cantilever()
    res = solve_dr(m)
    assert res.status == STATUS_STALLED and not res.success
    assert res.iterations < DEFAULT_MAX_STEPS["stiffness"] / 20, res.iterations     # measured: 64
    for hint in ("solver.method: newton", "solver.dr.mass: lumped", "closer to the answer"):
        assert hint in res.message
    # without the detection the same run only ends at the step limit (measured: the residual
    # creeps from 0.17 to ~1e-4 in 400 steps and is still above the tolerance at 5000)
    blind = solve_dr(m, stall_resets=None, max_steps=400)
    assert blind.status == 1 and blind.history["residual_norm"][-100:].min() > 1e-6
    assert solve_newton(m, load_steps=4).success          # an equilibrium exists
    # a run that progresses is not stopped by a third of the default window (the straight start
    # under a tip load keeps the relative residual at 1 for its first resets: 3 would stop it)
    assert solve_dr(model(), stall_resets=10, residual_tol=1e-8).success
    with pytest.raises(DesignError, match="stall_resets"):
        solve_dr(m, stall_resets=0)


@pytest.mark.slow
def test_lumped_masses_solve_the_tension_stiffened_cantilever():
    """The stall message's second suggestion works here: the lumped masses include the geometric
    stiffness of the current forces (6146 steps, measured)."""
    m = tension_stiffened_cantilever()
    res = solve_dr(m, mass="lumped")
    ref = solve_newton(m, load_steps=4, tol=1e-12)
    assert res.success and np.abs(res.x - ref.x).max() < 1e-4


def test_progress_callback_sees_every_step():
    """progress(step, relative residual, kinetic energy [J]) after every step, matching the history."""
    calls = []
    res = solve_dr(model(), progress=lambda step, residual, energy: calls.append((step, residual, energy)))
    assert res.success
    steps = [c[0] for c in calls]
    assert steps == list(range(1, res.iterations + 1))
    assert np.allclose([c[1] for c in calls], res.history["residual_norm"])
    ke = res.history["kinetic_translational"] + res.history["kinetic_rotational"]
    assert np.all(np.array([c[2] for c in calls]) >= 0.0) and calls[-1][2] <= 1e-9 * ke.max()


def test_default_step_limit_depends_on_the_mass_kind(monkeypatch):
    from bendact_cli.mechanics.solvers import dynamic_relaxation as dr

    assert dr.DEFAULT_MAX_STEPS["stiffness"] < dr.DEFAULT_MAX_STEPS["lumped"]
    monkeypatch.setitem(dr.DEFAULT_MAX_STEPS, "stiffness", 7)
    monkeypatch.setitem(dr.DEFAULT_MAX_STEPS, "lumped", 9)
    m = tension_stiffened_cantilever()
    assert solve_dr(m, stall_resets=None).iterations == 7
    assert solve_dr(m, mass="lumped").iterations == 9
