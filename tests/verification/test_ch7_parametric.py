"""Thesis section 7.2.4 (Figs. 77-80): parametric study of the prototype's planar arch.

4.90 m GFRP rod (E = 35 GPa, fu = 500 MPa, CHS Di/De = 0.86 as the prototype's 50 x 3.5 mm), three
equally spaced perpendicular deviators, hm = 0.5 m, cables (E = 105 GPa, fus = 1570 MPa) sized so
that the cable stress after activation is 10 % of fus, frequent load 0.4 x 5 kN/m^2 on 10 % of L.
The thesis prints figures only: each test asserts a statement of its text within a stated
tolerance and prints how ours compares.  The full grids of configs/sweep_fig77_78.yaml,
sweep_fig79.yaml and sweep_fig80.yaml run in the slow tests (and `make figures`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from bendact_cli.cli.app import app
from bendact_cli.design import sweep as sw

CONFIGS = Path(__file__).resolve().parents[2] / "configs"

CH7 = dict(rod_length=4.9, hm=0.5, rod_Di_over_De=0.86, rod_E=35e9, rod_fu=500e6, cable_E=105e9, cable_fu=1570e6,
           cable_activation_stress_ratio=0.1)

TOL_HQ_EQUAL = 0.05  # hq/hm of equal deviator forces vs the thesis's 0.75 (the thesis picked 0.75 from a coarse study)
TOL_INDEPENDENT = 0.01  # deviator force / T0, lambda = 1.5 vs 3 ('practically independent of the slenderness')
TOL_STRESS_LIMIT = 0.03  # stress ratio vs 0.2 = 60 % of fu/3 at the thesis's two limit configurations (read off Fig. 79)
TOL_DK = 0.025  # stiffness increase vs 'about 5 %' / 'about 15 %'


def _tied(axes, record, **fixed):
    problem = sw.SweepProblem(sw.TiedArchEvaluator(), tuple(sw.GridAxis(n, np.asarray(v, float)) for n, v in axes),
                              {**CH7, **fixed}, tuple(record))
    return sw.run_sweep(problem)


def test_fig77_78_deviator_forces_and_deflection_vs_hq_over_hm():
    """Fig. 77: 'hq/hm = 0.75 ... axial forces in deviators are practically equal after activation'; 'the results
    are practically independent from the rod slenderness'; 'as the deviator length at quarters decreases, the
    deviator at midspan is more loaded'.  Fig. 78: 'deflections are minimised when the rod slenderness is low';
    with hq/hm = 0.75 'L/v under frequent load is minimised (in absolute value)' -- read as v smallest, L/v largest."""
    hq = np.array([0.6, 0.65, 0.7, 0.75, 0.8, 0.85])
    res = _tied([("rod_slenderness", [1.5, 3.0]), ("hq_over_hm", hq)],
                ["deviator_quarter_over_T0", "deviator_midspan_over_T0", "span_over_deflection"], rise_to_span=0.06)
    assert res.success, res.message
    q = res.gridded("deviator_quarter_over_T0")
    m = res.gridded("deviator_midspan_over_T0")
    lv = res.gridded("span_over_deflection")
    equal_at = [float(np.interp(0.0, q[i] - m[i], hq)) for i in range(2)]
    best = hq[np.argmax(lv, axis=1)]
    print(f"\nFig. 77: equal deviator forces at hq/hm = {equal_at[0]:.3f} (lambda 1.5), {equal_at[1]:.3f} (lambda 3); "
          f"thesis 0.75.\nFig. 78: L/v largest at hq/hm = {best} (thesis 0.75); L/v(0.75) = {lv[:, 3].round(0)}")
    assert all(abs(e - 0.75) < TOL_HQ_EQUAL for e in equal_at)
    np.testing.assert_allclose(q[0], q[1], atol=TOL_INDEPENDENT)
    np.testing.assert_allclose(m[0], m[1], atol=TOL_INDEPENDENT)
    assert np.all(np.diff(m, axis=1) < 0)
    assert np.all(lv[0] > lv[1])
    assert np.all(np.abs(best - 0.75) <= 0.05 + 1e-9)


def test_fig79_80_limit_configurations_and_stiffness_increase():
    """Fig. 79: two limit configurations at 60 % of fud = fu/3 (stress ratio 0.2): (a) lambda = 1.5, f/a = 3 %;
    (b) lambda = 3, f/a = 6 %.  Fig. 80: (a) is 'about 5 %' stiffer than the flat configuration, (b) '15 %
    stiffer'; 'slender rods are more advantageous in terms of increased stiffness for a given f/a'."""
    res = _tied([("rod_slenderness", [1.5, 3.0]), ("rise_to_span", [0.03, 0.06])],
                ["activation_stress_ratio", "stiffness_increase"], hq_over_hm=0.75)
    assert res.success, res.message
    s = res.gridded("activation_stress_ratio")
    dk = res.gridded("stiffness_increase")
    print(f"\nFig. 79: stress ratio at (1.5, 3 %) = {s[0, 0]:.3f}, at (3, 6 %) = {s[1, 1]:.3f} (thesis 0.2 = 60 % of fu/3)"
          f"\nFig. 80: dK at (1.5, 3 %) = {dk[0, 0]:.1%} (thesis ~5 %), at (3, 6 %) = {dk[1, 1]:.1%} (thesis ~15 %); "
          f"at f/a = 3 %: {dk[0, 0]:.1%} (1.5) vs {dk[1, 0]:.1%} (3), at 6 %: {dk[0, 1]:.1%} vs {dk[1, 1]:.1%}")
    assert abs(s[0, 0] - 0.2) < TOL_STRESS_LIMIT and abs(s[1, 1] - 0.2) < TOL_STRESS_LIMIT
    assert abs(dk[0, 0] - 0.05) < TOL_DK and abs(dk[1, 1] - 0.15) < TOL_DK
    # 'slender rods more advantageous' holds at f/a = 6 %; at 3 % the two are within 0.5 % (ours: crossing near 3.5 %)
    assert dk[1, 1] > dk[0, 1]
    assert abs(dk[1, 0] - dk[0, 0]) < 0.005


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, figures",
    [
        ("fig77_78", ["fig77_deviator_forces_vs_hq_hm.png", "fig78_span_over_deflection_vs_hq_hm.png"]),
        ("fig79", ["fig79_activation_stress.png"]),
        ("fig80", ["fig80_stiffness_increase.png"]),
    ],
)
def test_ch7_configs_full_grids(tmp_path, name, figures):
    res = CliRunner().invoke(app, ["sweep", str(CONFIGS / f"sweep_{name}.yaml"), "--out", str(tmp_path), "-w", "2"])
    assert res.exit_code == 0, res.output
    for f in figures:
        assert (tmp_path / f).stat().st_size > 10_000
