"""Unit tests of mechanics/sections.py (eqs. 90, 91, 97; Table 22; section 6.4 scaled example)."""

import numpy as np
import pytest

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import sections as sec

REL = 1e-12


def test_chs_properties_closed_form():
    s = sec.chs(0.2, Di=0.1)
    assert s.A == pytest.approx(np.pi / 4 * (0.04 - 0.01), rel=REL)
    assert s.I == pytest.approx(np.pi / 64 * (0.2**4 - 0.1**4), rel=REL)
    assert s.W == pytest.approx(s.I / 0.1, rel=REL)
    assert s.J == pytest.approx(2 * s.I, rel=REL)
    assert sec.chs(0.2, t=0.05).A == pytest.approx(s.A, rel=REL)


def test_shape_factors_table22():
    """Table 22: solid 0.25, CHS Di/De = 0.5 -> 0.31, rectangle 0.333 (any proportion)."""
    assert sec.solid_circle(0.05).psi == pytest.approx(0.25, rel=REL)
    assert sec.chs(0.1, Di=0.05).psi == pytest.approx(0.3125, rel=REL)  # printed 0.31
    assert round(sec.chs(0.1, Di=0.05).psi, 2) == 0.31
    for b, h in [(0.02, 0.005), (0.01, 0.1)]:
        assert sec.rectangle(b, h).psi == pytest.approx(1 / 3, rel=REL)
    assert sec.shape_factor_chs(0.5) == pytest.approx(sec.chs(0.3, Di=0.15).psi, rel=REL)


def test_chs_shape_factor_cannot_exceed_half():
    """Table 22 also prints 0.55 and 0.71 for tubes: the equations bound a tube's Psi by 0.5."""
    rho = np.linspace(0.0, 0.999, 50)
    psi = np.array([sec.chs(1.0, Di=r).psi for r in rho])
    assert np.all(psi < 0.5) and np.all(np.diff(psi) > 0)


def test_rod_slenderness_eq91_and_inverse():
    s = sec.chs(0.08, Di=0.056)
    lam = sec.rod_slenderness(1.0, s.A, s.I, 400e6, 30e9)
    assert lam == pytest.approx(1.0 / np.pi * np.sqrt(s.A / s.I) * np.sqrt(400 / 30000), rel=REL)
    back = sec.chs_from_slenderness(float(lam), 0.7, 1.0, 400e6, 30e9)
    assert back.dims["De"] == pytest.approx(0.08, rel=1e-12)


def test_section64_scaled_example():
    """Section 6.4: 12 m rod (s = 3 m), rod slenderness 1.891, Di/De = 0.695 -> CHS 190 x 30 mm;
    cable slenderness 13.728 -> d = 26 mm (printed values are rounded)."""
    rod = sec.chs_from_slenderness(1.891, 0.695, 3.0, 400e6, 30e9)
    De = rod.dims["De"]
    t = (De - rod.dims["Di"]) / 2
    assert De == pytest.approx(0.190, abs=0.0025)
    assert t == pytest.approx(0.030, abs=0.0015)
    d = sec.cable_diameter_from_slenderness(13.728, 3.0, 1570e6, 110e9)
    assert d == pytest.approx(0.026, abs=0.0005)
    assert sec.cable_slenderness(3.0, d, 1570e6, 110e9) == pytest.approx(13.728, rel=REL)


def test_wire_rope():
    r = sec.WireRope(d=0.02, E=110e9, fu=1570e6, fill_factor=0.5)
    assert r.area == pytest.approx(0.5 * np.pi * 1e-4, rel=REL)
    assert r.EA == pytest.approx(110e9 * r.area, rel=REL)
    assert r.breaking_force == pytest.approx(1570e6 * r.area, rel=REL)
    assert r.slenderness(2.5) == pytest.approx(2.5 / 0.02 * np.sqrt(1570 / 110000), rel=REL)


@pytest.mark.parametrize("call", [
    lambda: sec.chs(0.1, Di=0.2), lambda: sec.chs(0.1), lambda: sec.chs(0.1, Di=0.05, t=0.01),
    lambda: sec.chs(-1.0, t=0.01), lambda: sec.rectangle(0.0, 1.0), lambda: sec.WireRope(d=0.01, fill_factor=1.5),
])
def test_bad_sections_raise_design_error(call):
    with pytest.raises(DesignError):
        call()
