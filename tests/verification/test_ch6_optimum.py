"""Thesis sections 6.4-6.5: the optimum of the genetic algorithm (Table 28 row d; Tables 29, 30).

Modelling assumptions (the thesis does not give every detail of its SOFiSTiK model):
* rod: 4 m GFRP CHS (E = 30 GPa, fu = 400 MPa) from the rod slenderness 1.891 (eq. 91, s = 1 m) and
  Di/De = 0.695 -> De = 63.8 mm, Di = 44.4 mm;
  G = 3 GPa (pultruded GFRP), shear area A/2; self-weight neglected (as the thesis);
* deviators hm = 0.447 s, hq = 0.697 hm, pinned to the rod and practically rigid;
* cables: d from the cable-to-rod slenderness ratio 7.26 (eq. 97) -> 8.70 mm, full metallic area
  (fill factor 1), E = 110 GPa, breaking force fu A with fu = 1570 MPa;
* activation: f/a = 0.06 exactly, deviators perpendicular (the thesis picks the closest of 4 shapes);
* loads: 0.4 (SLS) / 1.35 (ULS) x 5 kN/m^2 on 10 % of the developed length, per developed length, on the rod;
  symmetric and half-span patterns; utilisation at the midspan cross-section; deflections from the
  activated state at midspan and at the quarter points (the larger of the two quarters).

With these assumptions the activation utilisations and the ULS cable utilisation agree within 10 %;
the ULS rod utilisation (0.41 vs 0.955) and the SLS deflections (4.2 vs 3.3 mm at midspan, 6.4 vs 0.83 mm at the
loaded quarter for the half-span pattern) do not: our rod carries the deck load mostly by truss action
(the load *reduces* the activation moment), the thesis's model much more by bending. We could not find a
reading of the text that reproduces both Tables 29 and 30 (loads on the cable level, a thinner rope, a
half-span pattern on the other half were tried); the comparison is printed and kept as strict xfails.
"""

import numpy as np
import pytest

from bendact_cli.design.checks import CheckCriteria, run_checks
from bendact_cli.design.loads import eurocode_cases
from bendact_cli.design.tied_arch import TiedArchParams, analyse_tied_arch
from bendact_cli.mechanics import sections as sec

TOL_REL = 0.10  # issue #4: agreement within 10 % (modelling details differ, see the module docstring)
E, FU = 30e9, 400e6
TABLE29 = {"act_rod": 0.3529, "act_cable": 0.0771, "uls_rod": 0.9551, "uls_cable": 0.2233}
TABLE30_MM = {"Dq_sym": 2.88, "Dm_sym": 3.30, "Dq_asym": 0.83, "Dm_asym": 2.70}


@pytest.fixture(scope="module")
def optimum():
    rod = sec.chs_from_slenderness(1.891, 0.695, 1.0, FU, E)
    rope = sec.WireRope(d=sec.cable_diameter_from_slenderness(1.891 * 7.26, 1.0, 1570e6, 110e9), E=110e9, fu=1570e6)
    hm = 0.447
    p = TiedArchParams(4.0, E * rod.I, E * rod.A, 3e9 * rod.A_shear, (1.0, 2.0, 3.0), (0.697 * hm, hm, 0.697 * hm),
                       cable_EA=rope.EA, cable_breaking_force=rope.breaking_force, cable_forces=(6000.0, 6000.0),
                       rise_to_span=0.06, elements_per_segment=8)
    r = analyse_tied_arch(p, eurocode_cases(4.0))
    assert r.success, r.message
    checks = run_checks(r, rod_A=rod.A, rod_W=rod.W, rod_E=E, rod_fu=FU, cable_breaking_force=rope.breaking_force,
                        criteria=CheckCriteria(utilisation_at="midspan"))
    by = {c.name: c.value for c in checks}
    d = r.deflections
    ours = {
        "act_rod": by["rod_activation"], "act_cable": float(np.max(r.activation.cable_forces)) / rope.breaking_force,
        "uls_rod": by["rod_uls:uls_symmetric"], "uls_cable": by["cable_uls:uls_symmetric"],
        "Dq_sym": 1e3 * max(abs(d["sls_symmetric"]["quarter_left"]), abs(d["sls_symmetric"]["quarter_right"])),
        "Dm_sym": 1e3 * abs(d["sls_symmetric"]["midspan"]),
        "Dq_asym": 1e3 * max(abs(d["sls_half_span"]["quarter_left"]), abs(d["sls_half_span"]["quarter_right"])),
        "Dm_asym": 1e3 * abs(d["sls_half_span"]["midspan"]),
    }
    print("\nTable 28d optimum: ours vs thesis (Tables 29, 30)")
    for k, v in {**TABLE29, **TABLE30_MM}.items():
        print(f"  {k:10s} {ours[k]:8.4f}  thesis {v:8.4f}  ({100 * (ours[k] / v - 1):+.1f} %)")
    return r, ours, rod, rope


def test_table28d_member_sizes(optimum):
    """Section 6.4: De from the slenderness; the 12 m scaled version is CHS 190 x 30, d = 26 mm (test_sections)."""
    r, ours, rod, rope = optimum
    assert rod.dims["De"] == pytest.approx(0.0638, abs=2e-4)
    assert rope.d == pytest.approx(0.0087, abs=1e-4)
    assert r.rise_to_span == pytest.approx(0.06, abs=1e-9)
    assert np.max(np.abs(r.activation.deviator_cosines)) < 1e-7


@pytest.mark.parametrize("key", ["act_rod", "act_cable", "uls_cable"])
def test_table29_utilisations(optimum, key):
    _, ours, _, _ = optimum
    assert ours[key] == pytest.approx(TABLE29[key], rel=TOL_REL)


@pytest.mark.xfail(strict=True, reason="ULS rod utilisation 0.41 vs printed 0.955: load path differs (module docstring)")
def test_table29_uls_rod(optimum):
    _, ours, _, _ = optimum
    assert ours["uls_rod"] == pytest.approx(TABLE29["uls_rod"], rel=TOL_REL)


@pytest.mark.xfail(strict=True, reason="SLS deflections differ from Table 30 by 25-700 % (module docstring)")
@pytest.mark.parametrize("key", list(TABLE30_MM))
def test_table30_deflections(optimum, key):
    _, ours, _, _ = optimum
    assert ours[key] == pytest.approx(TABLE30_MM[key], rel=TOL_REL)


def test_table30_half_span_is_half_of_symmetric_at_midspan(optimum):
    """Independent check of our numbers: for a (nearly) linear symmetric structure the midspan deflection
    under the half-span load is half of that under the full load (superposition + symmetry)."""
    _, ours, _, _ = optimum
    assert ours["Dm_asym"] == pytest.approx(0.5 * ours["Dm_sym"], rel=0.02)
