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
