"""The Newton loop's lean kernels (issue 14): direct LAPACK, the in-place bordered matrix, the flat
(6, n) free-DoF indices, the fused residual measure — each checked against the plain NumPy / SciPy
form it replaces — and the step predictor (secant or last converged state, whichever has the smaller
residual) against the secant alone on the Bathe-Bolourchi bend, the elastica raised in steps and a
cantilever rolled up by an end moment."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod
from bendact_cli.mechanics.solvers import bordered
from bendact_cli.mechanics.solvers.bordered import BorderedPath, Perpendicular, _solve_bordered, solve_path
from bendact_cli.mechanics.solvers.newton import (_measure, _merit, _Pattern, _Singular, _solve, assemble_tangent,
                                                  solve_newton)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "verification"))
from test_ch3_formfinding import L_ELASTICA, bathe_model, clamped_arc_model  # noqa: E402

SEC = BeamSection(EA=1e8, GA2=4e7, GA3=4e7, GJ=2e4, EI2=1e4, EI3=1.5e4)
ROUND = BeamSection(EA=1e8, GA2=4e7, GA3=4e7, GJ=2e4, EI2=1e4, EI3=1e4)


def cantilever(n, force=(0.0, 0.0, 50.0), moment=(0.0, 0.0, 0.0), planar=False, section=SEC):
    x, F = straight_rod((0, 0, 0), (10.0, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, section, 10.0 / n))
    b.hold(0, "all")
    b.add_load(n, force=force, moment=moment)
    m = b.build()
    return m.planar() if planar else m


def bent_state(m, seed=0):
    """A state off equilibrium with large rotations (random nodal spins and displacements)."""
    rng = np.random.default_rng(seed)
    from bendact_cli.mechanics import rotations as rot
    x = m.positions + 0.3 * rng.standard_normal(m.positions.shape)
    F = np.einsum("ijn,jkn->ikn", rot.expm_so3(0.8 * rng.standard_normal((3, m.n_nodes))), m.frames)
    return m.target_positions(x), m.target_frames(F)


@pytest.mark.parametrize("model", [cantilever(7), cantilever(12, planar=True), bathe_model(8)])
def test_reduce_expand_and_dense_scatter_equal_their_plain_forms(model):
    """reduce / expand by flat (6, n) indices = the node-major transpose forms; the dense scatter with the
    cached keys = the sparse assembly of the same entries (an independent code path, COO -> CSC)."""
    free6 = ~model.held_dofs()
    pat = _Pattern(model, free6)
    v = np.random.default_rng(1).standard_normal((6, model.n_nodes))
    assert np.array_equal(pat.reduce(v), v.T.ravel()[pat.free_idx])
    full = np.zeros(6 * model.n_nodes)
    full[pat.free_idx] = pat.reduce(v)
    assert np.array_equal(pat.expand(pat.reduce(v)), full.reshape(model.n_nodes, 6).T)
    vm = np.stack([v, 2 * v], axis=2)
    assert np.array_equal(pat.reduce_columns(vm), np.stack([pat.reduce(v), pat.reduce(2 * v)], axis=1))
    x, F = bent_state(model)
    K = assemble_tangent(model, x, F, pat)
    assert K.shape == (pat.nf, pat.nf) and pat.dense
    Ks = pat.csc(np.concatenate([model.groups[0].tangent(*model.element_states(x, F, g)).ravel()[sel]
                                 for g, sel, _, _, _ in pat.groups]))
    assert np.allclose(K, Ks.toarray(), rtol=0, atol=1e-12 * np.abs(K).max())


def test_direct_lapack_solve_and_sign_equal_scipy():
    rng = np.random.default_rng(3)
    for n in (1, 5, 40):
        K = rng.standard_normal((n, n)) + n * np.eye(n)
        r = rng.standard_normal(n)
        sign = []
        x = _solve(K, r, True, det_sign=sign)
        assert np.allclose(x, sla.lu_solve(sla.lu_factor(K), r), rtol=1e-12, atol=1e-14)
        assert sign[0] == np.sign(np.linalg.det(K))
        R = rng.standard_normal((n, 2))
        assert np.allclose(_solve(K, R, True), np.linalg.solve(K, R), rtol=1e-10, atol=1e-12)
    with pytest.raises(_Singular):
        _solve(np.ones((3, 3)), np.ones(3), True)
    with pytest.raises(_Singular):
        _solve(np.array([[1.0, np.nan], [0.0, 1.0]]), np.ones(2), True)


@pytest.mark.parametrize("dense", [True, False])
def test_bordered_solve_equals_the_block_system(dense):
    """The equilibrated, in-place bordered solve = np.linalg.solve of [[K, S], [G, 0]] (badly scaled
    border: unit-force sensitivities against stiffnesses ~ 1e8), with a reused work buffer."""
    rng = np.random.default_rng(5)
    nf, m = 30, 2
    K = 1e8 * (rng.standard_normal((nf, nf)) / nf + np.eye(nf))
    work = {}
    for trial in range(3):
        S = rng.standard_normal((nf, m))
        G = 1e-2 * rng.standard_normal((m, nf))
        r, c = rng.standard_normal(nf), 1e-3 * rng.standard_normal(m)
        J = np.block([[K, S], [G, np.zeros((m, m))]])
        ref = np.linalg.solve(J, np.concatenate([r, -c]))
        sol = _solve_bordered(K if dense else sp.csc_matrix(K), S, G, r, c, dense, work)
        assert np.allclose(sol, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    if dense:
        assert work["J"].shape == (nf + m, nf + m)
    assert np.allclose(_solve_bordered(K if dense else sp.csc_matrix(K), None, None, r, np.zeros(0), dense),
                       np.linalg.solve(K, r), rtol=1e-10)


def test_measure_and_merit_equal_their_plain_forms_and_keep_nan():
    m = bathe_model(8)
    free6 = ~m.held_dofs()
    x, F = bent_state(m, 2)
    Lc = m.characteristic_length()
    loads = 2.0 * m.nodal_loads
    res, r = _measure(m, x, F, loads, 0.7, free6, Lc, 0.0)
    f_int, (sf, sm) = m.internal_forces(x, F, return_scale=True)
    r_ref = 0.7 * loads - f_int
    r_ref[~free6] = 0.0
    scale = max(0.7 * np.abs(loads[:3]).max(), sf, 0.7 * np.abs(loads[3:]).max() / Lc, sm / Lc)
    num = max(np.abs(r_ref[:3]).max(), np.abs(r_ref[3:]).max() / Lc)
    assert np.array_equal(r, r_ref) and res == num / scale
    assert math.isclose(_merit(r, Lc), np.sqrt(np.sum(r[:3] ** 2) + np.sum(r[3:] ** 2) / Lc ** 2), rel_tol=1e-13)
    x_nan = x.copy()
    x_nan[0, 3] = np.nan
    res_nan, _ = _measure(m, x_nan, F, loads, 0.7, free6, Lc, 0.0)
    assert math.isnan(res_nan)


def test_perpendicular_gradient_matches_central_differences():
    """The written-out a x e of the deviator target against central differences of its value."""
    m = bathe_model(8)
    x, F = bent_state(m, 4)
    tg = Perpendicular(rod_node=3, tip=7, director=1)
    g = tg.gradient(x, F)
    fd = bordered._gradient6(type("T", (), {"nodes": tg.nodes, "value": tg.value})(), x, F)
    assert np.allclose(g, fd, rtol=1e-6, atol=1e-8)


def secant(fn):
    """Run ``fn`` with solve_path's predictor forced to the secant (the behaviour before)."""
    orig = bordered.solve_path

    def sp_(*a, **k):
        return orig(*a, **dict(k, predictor="secant"))

    bordered.solve_path = sp_
    try:
        return fn()
    finally:
        bordered.solve_path = orig


@pytest.mark.parametrize("case, at_most", [
    ("bathe8", 30), ("bathe16", 32), ("elastica_4_steps", 14), ("rolled_cantilever", 70)])
def test_predictor_cuts_iterations_and_keeps_the_converged_state(case, at_most):
    """The best of secant and last converged state: Bathe-Bolourchi 38 -> 29 iterations (16 el.:
    114 -> 31), the elastica in 4 prescribed-motion steps 24 -> 13, an end moment rolling a cantilever to
    3/4 of a circle in 4 steps 130 -> 64; the converged states equal the secant's to the solver tolerance."""
    fn = {"bathe8": lambda: solve_newton(bathe_model(8), load_steps=(0.5, 0.75, 1.0), record_energy=False),
          "bathe16": lambda: solve_newton(bathe_model(16), load_steps=(0.5, 0.75, 1.0), record_energy=False),
          "elastica_4_steps": lambda: solve_newton(clamped_arc_model(10, L_ELASTICA), load_steps=4,
                                                   record_energy=False),
          "rolled_cantilever": lambda: solve_newton(
              cantilever(20, force=(0, 0, 0), moment=(0, 0, 0.75 * 2 * np.pi * ROUND.EI3 / 10.0), planar=True,
                         section=ROUND),
              load_steps=4, record_energy=False)}[case]
    new, old = fn(), secant(fn)
    assert new.success and old.success, (new.message, old.message)
    assert new.iterations <= at_most < old.iterations
    size = np.ptp(old.x, axis=1).max()
    assert np.abs(new.x - old.x).max() <= 1e-8 * size


def test_predictor_option_is_checked():
    m = cantilever(4)
    path = BorderedPath(model=m, loads_start=np.zeros_like(m.nodal_loads), loads_end=m.nodal_loads)
    from bendact_cli.errors import DesignError
    with pytest.raises(DesignError, match="predictor"):
        solve_path(path, m.positions, m.frames, predictor="tangent")


@pytest.mark.parametrize("model, steps", [(bathe_model(8), (0.5, 1.0)), (clamped_arc_model(10, L_ELASTICA), 1)])
def test_history_curve_length_equals_the_model_curve_length_of_each_iterate(model, steps):
    """The curve lengths of all iterates taken in one pass after the solve = model.curve_length of each
    iterate (recorded through solve_path's hook, with the strain energies, in the same order)."""
    seen = []
    orig = bordered.solve_path

    def spy(path, x0, F0, **k):
        rec = k["record"]

        def record(x, F):
            seen.append((model.curve_length(x), model.strain_energy(x, F)))
            return rec(x, F)

        return orig(path, x0, F0, **dict(k, record=record))

    bordered.solve_path = spy
    try:
        res = solve_newton(model, load_steps=steps, record_energy=True)
    finally:
        bordered.solve_path = orig
    assert res.success and len(seen) == len(res.history["curve_length"]) == len(res.history["step"])
    assert np.allclose(res.history["curve_length"], [c for c, _ in seen], rtol=1e-14, atol=0)
    assert np.array_equal(res.history["strain_energy"], [e for _, e in seen])
    assert len(set(np.round(res.history["curve_length"], 9))) > 1   # the iterates differ (no constant column)
