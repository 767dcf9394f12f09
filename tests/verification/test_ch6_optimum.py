"""Thesis sections 6.4-6.5: the optimum of the genetic algorithm (Table 28 row d; Tables 29, 30).

Modelling assumptions (the thesis does not give every detail of its SOFiSTiK model):
* rod: 4 m GFRP CHS (E = 30 GPa, fu = 400 MPa) from the rod slenderness 1.891 (eq. 91 with l = s = 1 m,
  the segment; the 12 m scaled example of section 6.4, CHS 190 x 30, confirms l = s) and Di/De = 0.695
  -> De = 63.8 mm, Di = 44.4 mm; G = 3 GPa (pultruded GFRP), shear area A/2; self-weight neglected;
* deviators hm = 0.447 s = 0.447 m (inside the Table 26 bounds L/15..L/5), hq = 0.697 hm, pinned to the rod,
  practically rigid struts;
* cables: the Table 28 column "lambda_c" is the ratio lambda_c / lambda = 7.26 (cable slenderness 13.728, as
  the 12 m example says: d = 26 mm there) -> d = 8.70 mm (eq. 97), full circular area, E = 110 GPa,
  breaking force fu A with fu = 1570 MPa;
* activation: f/a = 0.06 exactly, deviators perpendicular; supports pin + roller;
* loads: 0.4 (SLS) / 1.35 (ULS) x 5 kN/m^2 on a width of 10 % of the developed length (0.4 m), per
  developed length, on the rod, non-linear from the activated state; symmetric and half-span (s in
  [0, L/2]) patterns; utilisation N/Nu + M/Mu at the midspan section; deflections = vertical displacement of
  the rod at midspan and at the quarter points (s = L/4, 3L/4, the lateral deviators) from the activated
  state; Dq,sym the larger quarter, Dq,asym the loaded quarter.

Result: activation rod 0.375 / cable 0.070 and ULS cable 0.206 agree within 10 % (Table 29: 0.3529 / 0.0771
/ 0.2233); the ULS rod utilisation (0.419 vs 0.9551) and Table 30 (3.94 / 4.13 / 6.48 / 2.08 mm vs
2.88 / 3.30 / 0.83 / 2.70 mm) do not, and no reading we tried matches them (table below).

Why no reading can match (independent of our FE model):
* Table 29 is not statically consistent. Cut the arch at midspan: the rod moment there is the moment of the
  support reaction and the deck load minus the moment of the inner cable force about the rod axis (lever
  ~ hm). Taking the cable force from the printed ratio 0.2233 / 0.0771 times the activation force, statics
  gives a ULS rod utilisation of 0.40 (``test_table29_uls_rod_from_statics`` checks our 0.419 against it);
  0.9551 would need a midspan cable force 4.45 x the activation force (cable utilisation 0.31), or a deck
  load ~2.9 x the stated one.
* Table 30 violates superposition. The SLS response is practically linear (load x 1e-3 gives the same
  deflections to 0.5 %, no cable goes slack), so for any left-right symmetric structure the half-span load
  gives exactly half the midspan deflection of the full load (ratio 0.50; printed 2.70 / 3.30 = 0.82) and
  the two quarter deflections sum to Dq,sym, so one of them is >= Dq,sym / 2 = 1.44 mm (printed 0.83 mm).
  Both printed midspan values within 10 % would need a ratio in [0.67, 1.0]. Only the reading "Dq,asym at
  the unloaded quarter, Dm,asym = the maximum deflection" is self-consistent; with rigid deviator joints
  it reproduces the shape of the response but the symmetric stiffness needs a ~25 % stiffer cable than
  E = 110 GPa on d = 8.7 mm (the SLS deflections are cable-stretch dominated, ~ 1 / cable EA).

Hypotheses tried (exploration scripts, not in the repo; rod utilisations read at the midspan Gauss points,
before the checks took the nodal peak, which adds ~0.004 at activation and ~0.011 at ULS); numbers are
act rod, act cable, ULS rod, ULS cable | Dq,sym, Dm,sym, Dq,asym, Dm,asym [mm]; printed 0.353 0.077 0.955
0.223 | 2.88 3.30 0.83 2.70:
  baseline (this module, Gauss points)            0.371 0.070 0.408 0.206 | 3.94 4.13 6.48  2.08
  baseline with the nodal peak (the checks now)   0.375 0.070 0.419 0.206 |
  Dq,asym = unloaded quarter (other half)                                 |           -2.52 (upward)
  linear analysis (loads x 1e-3, scaled back)                             | 3.93 4.13 6.44  2.06
  rigid deviator joints                           0.371 0.070 0.406 0.208 | 3.91 4.22 2.87  2.11 (unloaded q. 1.03)
  deck load at cable level (deviator tips)        0.371 0.070 0.383 0.198 | 3.71 4.15 5.61  2.08
  loads at the tips + rigid deviators             0.371 0.070 0.384 0.198 | 3.73 4.09 2.73  2.05 (unloaded q. 1.00)
  pin-pin supports during activation              infeasible: T0 = 522 kN, act rod 1.30, cable 5.6
  pin-roller activation, pin-pin under loads      0.371 0.070 0.427 0.094 | 1.68 1.12 5.70  0.72
  ... and rigid deviators                         0.371 0.070 0.415 0.099 | 1.49 1.41 1.67  0.71
  T0 = pi^2 EI / lc^2, lc = 4 m (f/a = 0.112)     0.678 0.125 0.708 0.251 | 3.53 3.55 6.06  1.79
  T0 = pi^2 EI / (5 m)^2 (f/a = 0.069)            0.423 0.079 0.460 0.214 | 3.88 4.03 6.42  2.03
  T0 = EI / lc^2, lc = 2 m (f/a = 0.043)          0.264 0.050 0.304 0.189 | 4.06 4.33 6.57  2.18
  (f/a = 6 % needs T0 = 6.5 kN, i.e. lc = 5.3 m with pi^2 EI / lc^2: none of lc = 1..4 m is close)
  cable slenderness 7.26 itself (d = 16.4 mm)     0.371 0.020 0.424 0.058 | 1.81 1.09 5.41  0.56
  l = L = 4 m in eq. 91 (De = 255 mm)             1.49  16.7  1.49  16.7  | 0.37 0.52 0.21  0.26
  hm = 0.447 L = 1.79 m ("44 % of the developed length", outside Table 26): no activated state;
  hm = L/5 = 0.8 m                                0.372 0.043 0.427 0.127 | 1.90 1.06 5.37  0.53
  rope fill factor 0.91 (fits both cable numbers) 0.371 0.077 0.406 0.226 | 4.23 4.54 6.62  2.28
  load per projected length / width 10 % of span  0.371 0.070 0.407 0.202 | 3.85 4.03 6.32  2.03
  G = 30 GPa (shear-stiff rod)                    0.372 0.070 0.410 0.206 | 3.93 4.16 6.40  2.09
  deviator EA = rod EA (softer struts)            0.371 0.070 0.408 0.206 | 3.95 4.13 6.48  2.08
  ULS utilisation max along the rod (not midspan) ULS rod 0.408; half-span ULS pattern 0.406
  total displacement |u| instead of vertical                               | 3.99 4.17 6.57  2.23
  vertical displacement at the cable level (tips)                         | 4.02 4.13 6.70  2.08
  fitted, not in the text: cable EA x 1.3 (breaking force kept), loads at the tips, rigid deviators
                                                  0.371 0.070 0.387 0.199 | 3.05 3.25 2.36  1.63 (unloaded q. 0.69)
  (the symmetric deflections need a ~30 % stiffer cable than E = 110 GPa on the full 8.7 mm circle)
  Table 30 read as Dq,asym = quarter of the unloaded half, Dm,asym = maximum deflection under the half-span
  load (the caption says 'maximum deflections'; this reading escapes the superposition paradox):
    pinned deviators                                                      | 3.94 4.13 -2.52 6.49
    rigid deviator joints                                                 | 3.91 4.22 1.03  3.00
    rigid joints + loads at the tips                                      | 3.73 4.09 1.00  2.82
    rigid joints + fitted cable EA x 1.25       0.371 0.070 0.408 0.210 | 3.28 3.46 0.76  2.63
  i.e. with rigid joints the shape of the half-span response matches (unloaded quarter / Dq,sym 0.26 vs
  0.29 printed) and only a ~25 % stiffer cable than the text gives would bring Table 30 to 5-14 %.
The comparison is printed (``pytest -s``) and the unmatched numbers are strict xfails.
"""

import numpy as np
import pytest

from bendact_cli.design.checks import CheckCriteria, run_checks
from bendact_cli.design.loads import eurocode_cases, nodal_loads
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
        "Dq_asym": 1e3 * abs(d["sls_half_span"]["quarter_left"]),  # the loaded quarter (load on s in [0, L/2])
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


@pytest.mark.xfail(strict=True, reason="ULS rod 0.419 vs printed 0.9551: the printed value contradicts statics "
                                       "with the printed cable utilisations (statics gives 0.40, see docstring)")
def test_table29_uls_rod(optimum):
    _, ours, _, _ = optimum
    assert ours["uls_rod"] == pytest.approx(TABLE29["uls_rod"], rel=TOL_REL)


_T30_REASONS = {
    "Dq_sym": "3.94 vs 2.88 mm: our cable-stretch dominated truss is 25-37 % softer; no reading closes it",
    "Dm_sym": "4.13 vs 3.30 mm: our cable-stretch dominated truss is 25-37 % softer; no reading closes it",
    "Dq_asym": "6.48 vs 0.83 mm: rod bending carries the antisymmetric half; printed < the bound Dq,sym / 2 = 1.44",
    "Dm_asym": "2.08 vs 2.70 mm: superposition gives Dm,sym / 2 for any symmetric linear model (printed 0.82 Dm,sym)",
}


@pytest.mark.parametrize("key", [pytest.param(k, marks=pytest.mark.xfail(strict=True, reason=why))
                                 for k, why in _T30_REASONS.items()])
def test_table30_deflections(optimum, key):
    _, ours, _, _ = optimum
    assert ours[key] == pytest.approx(TABLE30_MM[key], rel=TOL_REL)


def test_table30_superposition(optimum):
    """Independent check of our numbers: for a (nearly) linear symmetric structure the midspan deflection
    under the half-span load is half of that under the full load, and the two quarter deflections under the
    half-span load sum to the quarter deflection under the full load (superposition + symmetry)."""
    r, ours, _, _ = optimum
    d = r.deflections
    assert ours["Dm_asym"] == pytest.approx(0.5 * ours["Dm_sym"], rel=0.02)
    q_sum = d["sls_half_span"]["quarter_left"] + d["sls_half_span"]["quarter_right"]
    assert q_sum == pytest.approx(d["sls_symmetric"]["quarter_left"], rel=0.02)


def _midspan_free_body(r, case_name):
    """Left half of the arch cut just left of the midspan node (the second end of the rod element k ending
    there) and through the inner cable (tip 0 -> tip 1): returns (k, m_ext, lever) with the rod moment at
    the cut M_ends[1, k] = -(m_ext + lever * T_cut) [N m], m_ext the moment of the loads and reactions on
    the left half about the cut point [N m], lever the signed lever arm of a unit force in the cut cable [m]."""
    am, st = r.arch, r.cases[case_name]
    case = next(c for c in eurocode_cases(4.0) if c.name == case_name)
    F = nodal_loads(case, am.rod_nodes, am.rod_s, am.model.n_nodes) + st.reactions
    k = int(np.flatnonzero(st.rod_s < 0.5 * am.rod_s[-1])[-1])
    P = st.node_xy[:, k + 1]  # the midspan node
    left = am.rod_nodes[am.rod_s < 0.5 * am.rod_s[-1] - 1e-9]
    rel = st.x[:2, left] - P[:, None]
    m_ext = float(np.sum(rel[0] * F[1, left] - rel[1] * F[0, left]))
    t0, t1 = am.tip_nodes[0], am.tip_nodes[1]
    e = (st.x[:2, t1] - st.x[:2, t0]) / np.linalg.norm(st.x[:2, t1] - st.x[:2, t0])
    r0 = st.x[:2, t0] - P
    return k, m_ext, float(r0[0] * e[1] - r0[1] * e[0])


def test_table29_uls_rod_from_statics(optimum):
    """Table 29 ULS rod utilisation from statics and the *printed* cable utilisations: the midspan cable force
    at ULS is the activation force times 0.2233 / 0.0771 (printed ratio, independent of the rope's breaking
    force); the free body of the left half then fixes the rod midspan moment. Our FE value must agree with
    that statics value (it does, 0.419 vs 0.404, both at the midspan node), which is far from the printed 0.9551."""
    r, ours, rod, _ = optimum
    st = r.cases["uls_symmetric"]
    k, m_ext, lever = _midspan_free_body(r, "uls_symmetric")
    assert st.M_ends[1, k] == pytest.approx(-(m_ext + lever * st.cable_forces[1]), rel=1e-9)  # the free body
    T_cut = r.activation.cable_forces[1] * TABLE29["uls_cable"] / TABLE29["act_cable"]
    M_statics = -(m_ext + lever * T_cut)
    util_statics = abs(st.N_ends[1, k]) / (FU * rod.A) + abs(M_statics) / (FU * rod.W)
    print(f"\nTable 29 ULS rod from statics with the printed cable ratio: {util_statics:.3f} "
          f"(ours {ours['uls_rod']:.3f}, printed {TABLE29['uls_rod']})")
    assert ours["uls_rod"] == pytest.approx(util_statics, rel=TOL_REL)
