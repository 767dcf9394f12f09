"""Linear transient response and sudden cable loss (mechanics/transient.py, issue #15) against closed forms.

* undamped single-DOF step: peak = 2 x static (the dynamic amplification factor of sudden loss), the
  Newmark (average acceleration) sampling error O((ω Δt)²);
* damped single-DOF step: first overshoot peak = 1 + exp(-ζπ/√(1-ζ²)) times static (e.g. Chopra §4.3);
* multi-DOF: a simply supported beam under a suddenly applied uniform load against modal superposition
  (exact undamped solution u(t) = Σ φ_i φ_iᵀ Δp (1 - cos ω_i t)/ω_i²), within 5e-4 at 400 steps per period;
* cable loss: a cantilever held up by a taut stay cable at its tip: losing the cable releases its pull,
  the linear static tip deflection is that of a cantilever under the pull's transverse component and
  compressed by its axial one (the prestress in the tangent), the dynamic peak about twice that (the
  first mode carries almost all of the tip response).
"""

import numpy as np
import pytest
import scipy.sparse as sp

from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.modal import mass_matrix, modal_analysis, stiffness_matrix
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod
from bendact_cli.mechanics.solvers.newton import solve_newton
from bendact_cli.mechanics.transient import cable_loss_response, newmark, rayleigh_damping


def sdof_peak(zeta, steps_per_period, periods=3.0):
    m, k = 2.0, 800.0
    w = np.sqrt(k / m)
    dt = 2 * np.pi / w / steps_per_period
    M, K = sp.csc_matrix([[m]]), sp.csc_matrix([[k]])
    C = sp.csc_matrix([[2 * zeta * m * w]])
    r = newmark(M, C, K, np.array([5.0]), dt, int(periods * steps_per_period))
    return r.peak[0] / (5.0 / k)


def test_undamped_step_doubles_the_static_response():
    errors = [abs(sdof_peak(0.0, n) - 2.0) for n in (25, 50, 100, 200)]
    assert errors[-1] < 5e-4
    assert all(e1 < e0 / 3.0 for e0, e1 in zip(errors, errors[1:])), errors       # O(Δt²)


@pytest.mark.parametrize("zeta", [0.01, 0.05, 0.2])
def test_damped_step_overshoot(zeta):
    exact = 1.0 + np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))
    assert sdof_peak(zeta, 400) == pytest.approx(exact, rel=1e-3)


def beam_model(n=24, L=4.0, EI=2e4, mu=5.0):
    x, F = straight_rod((0, 0, 0), (L, 0, 0), n)
    b = ModelBuilder()
    idx = b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.vstack([idx[:-1], idx[1:]]),
                                    BeamSection(1e9, 1e9, 1e9, EI, EI, EI, mass_per_length=mu), x, F))
    b.hold(idx[0], ["ux", "uy"])
    b.hold(idx[-1], ["uy"])
    return b.build().planar(), x, F, idx


def test_beam_step_response_against_modal_superposition():
    m, x, F, idx = beam_model()
    K, _ = stiffness_matrix(m, x, F)
    # no rotary inertia: the rotations are massless (condensed by the modes, quasi-static in Newmark), so no
    # unresolved shear-rotation modes (ω Δt >> 1) blur the O(Δt²) error of the bending modes
    M = mass_matrix(m, x, F, rotary_inertia=False)
    nf = K.shape[0]
    modes = modal_analysis(m, x, F, n_modes=int(np.count_nonzero(M.diagonal() > 0)), dense=True,
                           rotary_inertia=False)
    free = np.flatnonzero(m.free_dofs().T.ravel())
    mid = int(np.flatnonzero(free == 6 * idx[12] + 1)[0])            # uy at midspan
    ry = (free % 6 == 1).astype(float)
    p = -100.0 * (M @ ry)                                             # a suddenly applied uniform load
    w2 = modes.omega2
    T1 = 2 * np.pi / np.sqrt(w2[0])
    errs = []
    for steps in (200, 400):
        dt = T1 / steps
        r = newmark(M, sp.csc_matrix((nf, nf)), K, p, dt, steps, record=[mid])
        t = r.t
        q = (modes.phi.T @ p) / w2                                      # static modal coordinates
        exact = (modes.phi[mid] * q) @ (1 - np.cos(np.sqrt(w2)[:, None] * t[None, :]))
        errs.append(np.max(np.abs(r.u[0] - exact)) / np.max(np.abs(exact)))
    # measured 1.0e-3 (200 steps per T1), 4.6e-4 (400); the halving ratio of this multi-mode history wanders
    # between 2.2 and 3.3 (1.4e-4 at 800, 5.7e-5 at 1600 steps): asserted as a clear decrease only
    assert errs[-1] < 6e-4 and errs[1] < errs[0] / 2.0, errs


def stayed_cantilever(T=2000.0, n=20, L=3.0, EI=5e4, mu=8.0):
    """A cantilever along x with a stay cable from its tip up to an anchor at (0, 2, 0), pretensioned to T
    against a tip load that it carries; returns the model and the equilibrium state."""
    x, F = straight_rod((0, 0, 0), (L, 0, 0), n)
    anchor = np.array([[0.0], [2.0], [0.0]])
    b = ModelBuilder()
    idx = b.add_nodes(x, F)
    a = b.add_nodes(anchor, np.eye(3)[:, :, None])
    b.add_group(BeamGEM.stress_free(np.vstack([idx[:-1], idx[1:]]),
                                    BeamSection(1e10, 1e10, 1e10, EI, EI, EI, mass_per_length=mu), x, F))
    Lc = float(np.linalg.norm(anchor[:, 0] - x[:, -1]))
    EA = 2e7
    b.add_group(Cable.cut(np.array([[idx[-1]], [a[0]]]), EA, [Lc / (1 + T / EA)], name="stay"))
    e = (anchor[:, 0] - x[:, -1]) / Lc
    b.add_load(int(idx[-1]), force=(0.0, -T * e[1], 0.0))   # the vertical load the stay carries
    b.hold(idx[0], "all")
    b.hold(a, "all")
    m = b.build().planar()
    s = solve_newton(m, np.hstack([x, anchor]), np.concatenate([F, np.eye(3)[:, :, None]], axis=2))
    assert s.success
    return m, s, idx, e


@pytest.mark.parametrize("T", [1000.0, 3000.0])
def test_sudden_loss_of_a_stay_cable(T):
    L, EI = 3.0, 5e4
    m, s, idx, e = stayed_cantilever(T, L=L, EI=EI)
    N = m.groups[1].axial_force(s.x[:, [idx[-1]]], s.x[:, [-1]])[0]
    r = cable_loss_response(m, s.x, s.frames, "stay", 0, damping_ratio=0.0)
    tip = int(idx[-1])
    # the released pull: its transverse part Q = N e_y acts on a cantilever compressed by P = N |e_x| (the
    # stay's horizontal pull): tip deflection Q (tan kL - kL) / (P k), k = √(P/EI) (Timoshenko & Gere §1.11)
    Q, P = N * e[1], N * abs(e[0])
    k = np.sqrt(P / EI)
    assert r.static[1, tip] == pytest.approx(-Q * (np.tan(k * L) - k * L) / (P * k), rel=2e-3)
    assert r.peak_node == tip and r.peak_dof == 1
    assert 1.9 < r.amplification <= 2.02
    np.testing.assert_allclose(r.amplified_static, 2.0 * r.static)
    assert r.min_tension == np.inf                         # no other cable
    # damping lowers the peak
    rd = cable_loss_response(m, s.x, s.frames, "stay", 0, damping_ratio=0.05)
    assert rd.amplification < r.amplification


def test_unknown_cable_names_the_key():
    from bendact_cli.errors import DesignError

    m, s, idx, e = stayed_cantilever()
    with pytest.raises(DesignError) as exc:
        cable_loss_response(m, s.x, s.frames, "hangers", 0)
    assert exc.value.key == "cable_loss.cable"
    with pytest.raises(DesignError):
        cable_loss_response(m, s.x, s.frames, "stay", 3)
    with pytest.raises(DesignError) as exc:
        rayleigh_damping(sp.eye(2), sp.eye(2), 1.5, 1.0, 2.0)
    assert exc.value.key == "dynamics.damping_ratio"
