"""design.dynamics.member_report / cable_loss_assessment (issue #15): the member checks after a sudden cable
loss. The peak rod utilisation is compared with verify's own rod check on the same state
(design.dynamics.rod_utilisation_of_state -> design.checks.rod_utilisation_at, planar N1 / M3 from the element
end forces: an independent path), on arches of two spans; the failing list follows the capacities given
(rod stress, cables that carried tension and are slack after the loss); the linear-peak report is the state
at the largest translation of the linear response."""

import numpy as np
import pytest

from bendact_cli.design import dynamics as dy
from bendact_cli.design.loads import eurocode_cases
from bendact_cli.design.tied_arch import TiedArchParams, tied_arch_stages
from bendact_cli.mechanics.stages import run_stages

A, W = 8.0e-4, 1.2e-5


def _arch(L):
    p = TiedArchParams(rod_length=L, EI=23.72e3 * (L / 4) ** 2, EA=3.06e7, GA=5.9e6,
                       deviator_positions=(L / 4, L / 2, 3 * L / 4), deviator_lengths=(0.075 * L, 0.1 * L, 0.075 * L),
                       cable_EA=8.6e6, cable_forces=(11678.0 * L / 4,) * 2, cable_breaking_force=2e5,
                       elements_per_segment=4)
    cases = [c for c in eurocode_cases(L, sls_patterns=("symmetric",), uls_patterns=())]
    structure, stages, am = tied_arch_stages(p, cases)
    res = run_stages(structure, stages)
    assert res.success
    return res.state(cases[0].name), am


@pytest.mark.parametrize("L", [4.0, 6.0])
def test_rod_utilisation_after_the_loss_matches_verify_rod_check(L):
    state, am = _arch(L)
    f = 500e6
    caps = dy.MemberCapacities(rods={"rod": (A, W, f)})
    (row,) = dy.cable_loss_assessment(state, [("cables", 1)], factor=2.0, line_mass={"rod": 5.0, "cables": 0.6,
                                                                                   "deviators": 0.0}, capacities=caps)
    amp = dy.cable_loss_static(state, "cables", 1, 2.0)
    assert amp.success
    fin = amp.final
    u_ref, _ = dy.rod_utilisation_of_state(fin.structure.model(), fin.x, fin.frames, am.rod_s, A, W, f)
    assert row.amplified.rod_utilisation == pytest.approx(u_ref, rel=1e-9)
    # deflection from the loaded state, downward positive
    assert row.amplified.max_deflection == pytest.approx(float(np.max(state.x[1] - fin.x[1])), rel=1e-12)
    # cables that were taut and are slack now are failing ("slack"), with their original element numbers
    was = [f"cables[{k}]" for k in range(4) if k != 1]
    slack_now = set(row.amplified.slack)
    assert slack_now <= set(was)
    assert {f.split()[0] for f in row.amplified.failing if f.endswith("(slack)")} == slack_now
    # a resistance below the stresses: every element above it is named, none other
    weak = dy.cable_loss_assessment(state, [("cables", 1)], factor=2.0, line_mass={"rod": 5.0, "cables": 0.6,
                                    "deviators": 0.0}, capacities=dy.MemberCapacities(rods={"rod": (A, W, 0.5 * u_ref * f)}))[0]
    stressed = [s for s in weak.amplified.failing if s.endswith("(stress)")]
    g = fin.structure.member("rod").group
    per_el = dy._rod_peak_utilisation(g, fin.x, fin.frames, A, W, 0.5 * u_ref * f)
    assert len(stressed) == int(np.count_nonzero(per_el > 1.0)) > 0
    assert weak.amplified.rod_utilisation == pytest.approx(2.0, rel=1e-9)
    assert not weak.survives and "(stress)" in weak.failing


def test_linear_peak_state_is_the_largest_translation():
    state, am = _arch(4.0)
    from bendact_cli.mechanics.transient import cable_loss_response

    model = state.structure.model()
    lin = cable_loss_response(model, state.x, state.frames, "cables", 0, line_mass={"rod": 5.0, "cables": 0.6,
                                                                                  "deviators": 0.0})
    xp, Fp = dy._linear_peak_state(model, state.x, state.frames, lin)
    d = np.abs(xp - state.x)
    assert d[lin.peak_dof, lin.peak_node] == pytest.approx(np.abs(lin.dynamic_peak[:3]).max(), rel=1e-12)
    assert np.all(d <= np.abs(lin.dynamic_peak[:3]) + 1e-15)
    np.testing.assert_allclose(np.einsum("ijn,ikn->jkn", Fp, Fp), np.broadcast_to(np.eye(3)[:, :, None], Fp.shape),
                               atol=1e-12)
