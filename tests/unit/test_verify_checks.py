"""Unit tests of design/checks.py: check senses, margins and the rod utilisation (eqs. 87, 98)."""

import pytest

from bendact_cli.design.checks import CheckCriteria, _check, rod_utilisation, run_checks
from bendact_cli.design.loads import eurocode_cases
from bendact_cli.design.tied_arch import TiedArchParams, analyse_tied_arch
from bendact_cli.mechanics import sections as sec


def test_check_senses_and_margins():
    c = _check("x", "", 0.25, 0.3, "max")
    assert c.passed and c.margin == pytest.approx(1 / 6)
    c = _check("x", "", 0.05, 0.10, "min")
    assert not c.passed and c.margin == pytest.approx(-0.5)
    assert not _check("x", "", 1.0, 1.0, "lt").passed
    assert _check("x", "", 0.06 * (1 + 1e-12), 0.06, "max").passed  # a target met exactly passes
    assert not _check("x", "", float("nan"), 1.0, "max").passed


def test_rod_utilisation_eq87():
    s = sec.chs(0.1, Di=0.08)
    u = rod_utilisation(-1e4, 2e3, s.A, s.W, 400e6)
    assert u == pytest.approx(1e4 / (400e6 * s.A) + 2e3 / (400e6 * s.W), rel=1e-12)


def test_run_checks_on_an_arch():
    rod = sec.chs(0.08, t=0.004)
    rope = sec.WireRope(d=0.010)
    p = TiedArchParams(4.0, 30e9 * rod.I, 30e9 * rod.A, 30e9 / 2.6 * rod.A_shear, (1.0, 2.0, 3.0), (0.3, 0.4, 0.3),
                       cable_EA=rope.EA, cable_breaking_force=rope.breaking_force, cable_forces=(8e3, 8e3),
                       elements_per_segment=4)
    r = analyse_tied_arch(p, eurocode_cases(4.0))
    checks = run_checks(r, rod_A=rod.A, rod_W=rod.W, rod_E=30e9, rod_fu=500e6, cable_breaking_force=rope.breaking_force)
    names = [c.name for c in checks]
    assert names[:4] == ["material_suitability", "deck_gradient", "rod_activation", "cable_activation_min"]
    assert sum(n.startswith("deflection:") for n in names) == 6
    assert "rod_uls:uls_symmetric" in names and "cable_uls:uls_symmetric" in names
    by = {c.name: c for c in checks}
    assert by["material_suitability"].value == pytest.approx(500 / 30)
    assert by["deck_gradient"].value == pytest.approx(r.rise_to_span)
    w = r.deflections["sls_symmetric"]["midspan"]
    assert by["deflection:sls_symmetric:midspan"].value == pytest.approx(abs(w))
    assert by["deflection:sls_symmetric:midspan"].limit == pytest.approx(4.0 / 1200)
    strict = run_checks(r, rod_A=rod.A, rod_W=rod.W, rod_E=30e9, rod_fu=500e6,
                        cable_breaking_force=rope.breaking_force, criteria=CheckCriteria(material_factor=3.0))
    u1 = {c.name: c.value for c in checks}["rod_activation"]
    u3 = {c.name: c.value for c in strict}["rod_activation"]
    assert u3 == pytest.approx(3 * u1, rel=1e-12)  # design strength fu / gamma_m


@pytest.mark.parametrize("n_el", [3, 4])   # midspan between two nodes (3 el / segment: a node at L/2 anyway) / on one
@pytest.mark.parametrize("span", [4.0, 6.0])
def test_midspan_utilisation_of_every_state_and_breaking_force_forms(n_el, span):
    """utilisation_at="midspan": for the activation and the ULS case (the midspan cross-section found once
    per arch), the worse side of the midspan node from the element end forces, computed here by hand;
    a scalar breaking force and the same value per cable give the same checks, bit for bit."""
    import numpy as np

    rod = sec.chs(0.08, t=0.004)
    rope = sec.WireRope(d=0.010)
    s = span / 4
    p = TiedArchParams(span, 30e9 * rod.I, 30e9 * rod.A, 30e9 / 2.6 * rod.A_shear, (s, 2 * s, 3 * s),
                       (0.3, 0.45, 0.3), cable_EA=rope.EA, cable_breaking_force=rope.breaking_force,
                       cable_forces=(8e3, 8e3), elements_per_segment=n_el)
    r = analyse_tied_arch(p, eurocode_cases(span))
    crit = CheckCriteria(utilisation_at="midspan")
    kw = dict(rod_A=rod.A, rod_W=rod.W, rod_E=30e9, rod_fu=500e6, criteria=crit)
    checks = run_checks(r, cable_breaking_force=rope.breaking_force, **kw)
    per_cable = run_checks(r, cable_breaking_force=np.full(r.activation.cable_forces.size, rope.breaking_force), **kw)
    assert [c.as_dict() for c in checks] == [c.as_dict() for c in per_cable]
    by = {c.name: c for c in checks}

    def by_hand(st):
        sn = np.asarray(st.node_s)
        worst = 0.0
        for e in range(sn.size - 1):   # element ends at (or around) s = L/2, both sides
            a, b = sn[e], sn[e + 1]
            mid = 0.5 * (sn[0] + sn[-1])
            if a <= mid * (1 + 1e-9) and b >= mid * (1 - 1e-9):
                t = min(max((mid - a) / (b - a), 0.0), 1.0)
                N = (1 - t) * st.N_ends[0, e] + t * st.N_ends[1, e]
                M = (1 - t) * st.M_ends[0, e] + t * st.M_ends[1, e]
                worst = max(worst, abs(N) / (500e6 * rod.A) + abs(M) / (500e6 * rod.W))
        return worst

    assert by["rod_activation"].value == pytest.approx(by_hand(r.activation), rel=1e-12)
    assert by["rod_uls:uls_symmetric"].value == pytest.approx(by_hand(r.cases["uls_symmetric"]), rel=1e-12)
    assert by["rod_activation"].location == f"s = {span / 2:.3f} m"
    # the peak along the rod is not below the midspan value
    peak = run_checks(r, cable_breaking_force=rope.breaking_force, **{**kw, "criteria": CheckCriteria()})
    assert {c.name: c for c in peak}["rod_activation"].value >= by["rod_activation"].value
