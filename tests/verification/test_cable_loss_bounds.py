"""Issue #15 verification of sudden loss: "a mass on a spring with a sudden step gives the factor 2 exactly; the
dynamic peak is at most the static-with-factor-2 result for a linear system" (mechanics/transient.py).

* Single DOF, exactly: Newmark's average acceleration is the trapezoidal rule, whose step response is
  u_n = u_s (1 - cos(n Ω Δt)) with the discrete frequency tan(Ω Δt / 2) = ω Δt / 2 (no amplitude error,
  only period elongation). With Δt chosen so that a half discrete period is a whole number of steps the
  sampled peak is 2 u_s to round-off, at any steps per period.
* Multi-DOF: under a step load p from rest, energy conservation (½ uᵀKu + ½ u̇ᵀMu̇ = pᵀu, damping only
  removes energy) gives ½‖u‖²_K ≤ pᵀu = (u_s, u)_K ≤ ‖u_s‖_K ‖u‖_K, hence ‖u(t)‖_K ≤ 2 ‖u_s‖_K: the dynamic
  peak in the energy norm is at most the static response x 2, for any linear structure. The trapezoidal rule
  conserves that energy exactly, so the bound holds for the discrete history to round-off. Checked on the
  linearised cable loss of a family of tied arches (4 and 6 m, 3 and 5 deviators, each cable) and of the
  ch. 7 footbridge, undamped and damped. Measured energy-norm ratios: 1.982-1.998 undamped, 1.881-1.899 with
  ζ = 3 % (Rayleigh). The largest single translation over its static value (the reported ``linear_daf``) is
  not bounded by 2 in a multi-DOF structure (modal contributions add): 2.002-2.017 undamped here, 1.91-1.92
  damped.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from bendact_cli.mechanics.modal import free_index, stiffness_matrix
from bendact_cli.mechanics.transient import cable_loss_response, newmark


@pytest.mark.parametrize("n_half", [3, 10, 57])
def test_single_dof_step_peak_is_exactly_two(n_half):
    m, dt = 3.0, 1e-3
    # the stiffness whose trapezoidal-rule half period is n_half steps: ω = (2/Δt) tan(π / (2 n_half))
    w = 2.0 / dt * np.tan(np.pi / (2 * n_half))
    k = m * w * w
    p = 7.0
    r = newmark(sp.csc_matrix([[m]]), sp.csc_matrix((1, 1)), sp.csc_matrix([[k]]), np.array([p]), dt, 4 * n_half)
    assert r.peak[0] / (p / k) == pytest.approx(2.0, abs=1e-12)
    assert r.u[0, n_half] / (p / k) == pytest.approx(2.0, abs=1e-12)      # at the half period
    n = np.arange(4 * n_half + 1)
    np.testing.assert_allclose(r.u[0], p / k * (1 - np.cos(n * np.pi / n_half)), atol=1e-12 * p / k)


def _damaged_K(model, x, frames, group, element):
    from bendact_cli.mechanics.elements.cable import Cable
    from bendact_cli.mechanics.modal import _TautOnly

    g = next(g for g in model.groups if g.name == group)
    xa, xb, _, _ = model.element_states(x, frames, g)
    keep = np.ones(g.n_elements, bool)
    keep[element] = False
    keep &= ~g.is_slack(xa, xb)
    assert isinstance(g, Cable)
    damaged = model.with_groups(tuple(_TautOnly(g, keep) if gg is g else gg for gg in model.groups))
    K, _ = stiffness_matrix(damaged, x, frames, drop_slack=True)
    return K


def _check_bound(model, x, frames, group, element, zeta, line_mass=None):
    r = cable_loss_response(model, x, frames, group, element, damping_ratio=zeta, line_mass=line_mass)
    K = _damaged_K(model, x, frames, group, element)
    f = free_index(model)
    us = r.static.T.ravel()[f]
    U = r.transient.u
    es = float(us @ (K @ us))
    ed = np.einsum("it,it->t", U, K @ U)
    ratio = float(np.sqrt(ed.max() / es))
    assert ratio <= 2.0 * (1 + 1e-9), ratio
    return ratio, r


def _arch_state(L, n_dev, case="sls_symmetric"):
    from bendact_cli.design.loads import eurocode_cases
    from bendact_cli.design.tied_arch import TiedArchParams, tied_arch_stages
    from bendact_cli.mechanics.stages import run_stages

    s = np.linspace(0, L, n_dev + 2)[1:-1]
    h = tuple(0.1 * L * (1 - 0.5 * abs(2 * si / L - 1)) for si in s)
    n_cab = n_dev + 1
    p = TiedArchParams(rod_length=L, EI=23.72e3 * (L / 4) ** 2, EA=3.06e7, GA=5.9e6, deviator_positions=tuple(s),
                       deviator_lengths=h, cable_EA=8.6e6, cable_forces=(11678.0 * (L / 4),) * ((n_dev + 2) // 2),
                       elements_per_segment=4, rod_mass_per_length=2.0, perpendicular=True)
    cases = [c for c in eurocode_cases(L, sls_patterns=("symmetric",), uls_patterns=()) if c.name == case]
    structure, stages, am = tied_arch_stages(p, cases)
    res = run_stages(structure, stages)
    assert res.success, res.message
    st = res.state(case)
    return st, n_cab


@pytest.mark.parametrize("L, n_dev", [(4.0, 3), (6.0, 5)])
@pytest.mark.parametrize("zeta", [0.0, 0.03])
def test_tied_arch_cable_loss_dynamic_peak_at_most_twice_static(L, n_dev, zeta):
    st, n_cab = _arch_state(L, n_dev)
    model = st.structure.model()
    lm = {"rod": 10.0, "cables": 0.6, "deviators": 0.0}
    ratios, dafs = [], []
    for k in range(n_cab):
        ratio, r = _check_bound(model, st.x, st.frames, "cables", k, zeta, lm)
        ratios.append(ratio)
        dafs.append(r.amplification)
    # the first mode carries most of the response: the energy-norm ratio is near the bound undamped
    assert min(ratios) > (1.8 if zeta == 0 else 1.5), ratios
    # the largest single translation over its static value is not bounded by 2 (measured up to 2.007 undamped)
    assert all(1.5 < d < 2.05 for d in dafs), dafs


@pytest.mark.parametrize("cable", [("cables_left", 1), ("diagonals", 2), ("cables_right", 0)])
def test_footbridge_cable_loss_dynamic_peak_at_most_twice_static(cable):
    from bendact_cli.design.prototype import PrototypeParams, build_footbridge, run_footbridge

    fb = build_footbridge(PrototypeParams())
    res = run_footbridge(fb)
    st = res.state("symmetric")
    p = fb.params
    lm = {m.name: ({"rod": fb.section_rod.A * p.rod_density, "strut": fb.section_strut.A * p.steel_density,
                    "cable": p.cable_area * p.cable_density}.get(m.kind, 0.0) if not m.name.startswith("virtual")
                   else 0.0) for m in st.structure.members}
    model = st.structure.model()
    for zeta in (0.0, 0.02):
        ratio, r = _check_bound(model, st.x, st.frames, *cable, zeta, lm)
        assert ratio > (1.7 if zeta == 0 else 1.0), ratio   # Rayleigh damps the higher modes strongly
