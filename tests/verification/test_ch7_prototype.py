"""Thesis ch. 7 (sections 7.2-7.3, Tables 32-37): the two-arch GFRP footbridge on the staged engine.

Reference: ``shared/reference/thesis_tables.yaml`` (``chapter7_prototype``). The SOFiSTiK model's
details are not all given (deviator inclination, joint eccentricities, supports during erection,
what "diagonal cables and braces" are), so the printed forces are documented row by row beside ours
(``test_tables_row_by_row`` prints them; run with ``-s``) and what must hold is asserted:

* what the text states: the widths (1 m at the quarters, 0.8 m at the ends), the 0.5 m midspan
  deviator projection, the activation level (Fig. 79: f/a = 6 % with rod slenderness 3 gives
  bending stresses of about 60 % of fud = fu/3 at midspan);
* the thesis's qualitative results: rods in compression and cables in tension with the outer cable
  the more loaded; the service load lowers My (eq. 108's remark); My and Mz about constant over the
  load cases; the symmetric case the most loading of the three sandbag tests; struts at the quarters
  in compression when inserted (Table 33 d), end struts in compression (e);
* the printed stresses against the printed forces: eqs. 106, 110, 114 follow from Tables 35-37 with
  sigma = N/A + (My + Mz) d / 2I; eq. 102 (149.6 MPa) follows from neither row of Table 32 (128 MPa
  from row e, 124 MPa from row b) and eq. 103 (97.5 MPa) is row b's 0.70 kN, not row e's;
* independent checks: global equilibrium of every stage; the symmetric case symmetric about both
  planes; one arch of the 3D model equal to the planar ``analyse_tied_arch`` arch; a stress-free
  member inserted changes nothing until load is applied — for the default layout and the
  alternatives (``layout`` options);
* the layout alternatives against the thesis (README table): what each changes, and the load tests'
  increments against a planar arch loaded in its own plane (second method): ours = sqrt(2) x planar
  (the statics of the 45 deg frames), the thesis's = 1 x planar; the printed torsional case carries
  half the stated load.
"""

from pathlib import Path

import numpy as np
import pytest
import yaml

from bendact_cli.design.prototype import (THESIS_CH7, ExtraMember, PrototypeParams, SandbagCase, build_footbridge,
                                          footbridge_report, run_footbridge)
from bendact_cli.mechanics.sections import chs

REF_PATH = Path("/work/shared/reference/thesis_tables.yaml")
if not REF_PATH.exists():
    REF_PATH = Path(__file__).resolve().parents[2].parent / "shared" / "reference" / "thesis_tables.yaml"

TOL_EQUILIBRIUM = 1e-7      # relative: states solved to a relative residual of 1e-10 of the largest
                            # element force, which is ~100 x the loads of some stages
TOL_SYMMETRY = 1e-9         # m
TOL_WIDTH = 1e-4            # m: widths reached by the targets, then relaxed by the struts' strain
TOL_PRINTED = 0.01          # the thesis's printed stresses recomputed from its printed forces (2-3 digits)
# the default layout against the printed Tables 32 e and 34 (the erected and dead-loaded state): our
# activation follows the 6 % rule, ~25 % above the rise the SOFiSTiK model's Table 32 b implies, and the
# SOFiSTiK layout details are not given; measured: 5-31 % (N, My, Mz, cables, deflection)
TOL_ERECTED = 0.35
TOL_ACTIVATION_RULE = 0.30  # Table 32 b against the 6 % rule: measured 20-27 % (the calibration below: 5 %)
TOL_CALIBRATED = 0.05       # Table 32 b with f/a fitted to it (the calibration itself)
TOL_SQRT2 = 0.05            # 3D / planar load-test increments against sqrt(2): the frames are at 45-46 deg after
                            # erection and the arches not exactly planar (measured 1.44-1.46)
TOL_PLANAR_THESIS = 0.03    # the thesis's load-test increments of N against the planar arch's (2-3 printed digits)
OLD_LAYOUT = dict(braces="quarters", diagonals="both", links_stage="c", link_length="stress_free")


def ref():
    if not REF_PATH.exists():
        pytest.skip("shared/reference/thesis_tables.yaml not available")
    return yaml.safe_load(REF_PATH.read_text())["chapter7_prototype"]


@pytest.fixture(scope="module")
def ch7():
    fb = build_footbridge(PrototypeParams())
    res = run_footbridge(fb)
    assert res.success, res.message
    return fb, res, footbridge_report(fb, res)


def test_reference_constants_match_the_shared_yaml():
    r = ref()
    for st in ("b", "e"):
        t = r["table32_activation"][st]
        ours = THESIS_CH7["table32"][st]
        assert (ours["N"], ours["My"], ours["Mz"], ours["outer_cable"], ours["inner_cable"]) == (
            t["N_kN"], t["My_kNm"], t["Mz_kNm"], t["outer_cable_kN"], t["inner_cable_kN"])
    assert THESIS_CH7["table33"]["e"] == {"midspan": r["table33_struts_kN"]["e"]["midspan"],
                                          "quarters": r["table33_struts_kN"]["e"]["quarter"],
                                          "ends": r["table33_struts_kN"]["e"]["ends"]}
    for case, key in (("pallets", "table34_pallets"), ("symmetric", "table35_symmetric"),
                      ("non_symmetric", "table36_nonsymmetric"), ("torsional", "table37_torsional")):
        t = r[key]
        ours = THESIS_CH7["cases"][case]
        assert (ours["N"], ours["My"], ours["Mz"], ours["outer_cable"], ours["inner_cable"]) == (
            t["N_kN"], t["My_kNm"], t["Mz_kNm"], t["outer_cable_kN"], t["inner_cable_kN"])
    assert THESIS_CH7["weight_kN"] == r["weight_kN"] and THESIS_CH7["load_to_weight"] == r["load_to_weight"]


def test_tables_row_by_row(ch7):
    """Ours beside the printed value (printed with -s); the signs and orderings the thesis shows hold."""
    fb, res, rep = ch7
    rows = []
    for st, ref_row in THESIS_CH7["table32"].items():
        for q, v in ref_row.items():
            rows.append((f"Table 32 {st}", q, rep["stages"][st][q] / 1e3, v))
    for st, ref_row in THESIS_CH7["table33"].items():
        for q, v in ref_row.items():
            rows.append((f"Table 33 {st}", q, rep["stages"][st]["struts"].get(q, np.nan) / 1e3, v))
    for case, ref_row in THESIS_CH7["cases"].items():
        for q in ("N", "My", "Mz", "outer_cable", "inner_cable"):
            rows.append((f"Table 3x {case}", q, rep["cases"][case][q] / 1e3, ref_row[q]))
        rows.append((f"Table 3x {case}", "deflection_max [mm]", 1e3 * rep["cases"][case]["deflection"]["max"],
                     ref_row["deflection_max"]))
    for r_ in rows:
        print(f"{r_[0]:>22} {r_[1]:>20}: ours {r_[2]:8.3f}  thesis {r_[3]:8.3f}")
    for name, row in list(rep["stages"].items())[1:] + list(rep["cases"].items()):
        assert row["N"] < 0 and row["outer_cable"] > row["inner_cable"] > 0, name
    cases = rep["cases"]
    # eq. 108's remark: the service load lowers the bending moment of the activated rod
    assert cases["symmetric"]["My"] < cases["pallets"]["My"]
    # My, Mz about constant over the dead load and the sandbag tests (thesis: 0.44-0.47, 0.23)
    for q in ("My", "Mz"):
        v = np.array([cases[c][q] for c in ("pallets", "symmetric", "non_symmetric", "torsional")])
        assert np.ptp(v) < 0.12 * v.mean(), q
    # the symmetric test loads the rod and cables most of the three (Tables 35-37)
    assert abs(cases["symmetric"]["N"]) > max(abs(cases["non_symmetric"]["N"]), abs(cases["torsional"]["N"]))
    # Table 33: quarter struts in compression when inserted (d) as printed; the end struts are NOT: the
    # thesis's -0.3 kN needs ends narrower than 0.8 m after d (pulled outwards at e); ours are wider
    # (0.83 m), pulled inwards by e_pull, so the end struts are in light tension (documented disagreement)
    assert rep["stages"]["d"]["struts"]["quarters"] < 0
    assert 0 < rep["stages"]["e"]["struts"]["ends"] < 0.3e3
    assert res.state("d").x[2, fb.rod["right"][0]] - res.state("d").x[2, fb.rod["left"][0]] > fb.params.width_ends
    # the erected and dead-loaded state (Tables 32 e, 34) within TOL_ERECTED of the printed values
    for q, v in THESIS_CH7["table32"]["e"].items():
        assert rep["stages"]["e"][q] / 1e3 == pytest.approx(v, rel=TOL_ERECTED), q
    for q in ("N", "My", "Mz", "outer_cable", "inner_cable"):
        assert rep["cases"]["pallets"][q] / 1e3 == pytest.approx(THESIS_CH7["cases"]["pallets"][q], rel=TOL_ERECTED), q
    assert 1e3 * rep["cases"]["pallets"]["deflection"]["max"] == pytest.approx(6.0, rel=TOL_ERECTED)
    for q, v in THESIS_CH7["table32"]["b"].items():
        assert rep["stages"]["b"][q] / 1e3 == pytest.approx(v, rel=TOL_ACTIVATION_RULE), q


def test_stated_geometry_and_activation_level(ch7):
    fb, res, rep = ch7
    g = rep["geometry"]
    assert g["width_quarters"] == pytest.approx(1.0, abs=TOL_WIDTH)
    assert g["width_ends"] == pytest.approx(0.8, abs=TOL_WIDTH)
    assert g["width_midspan"] == pytest.approx(1.0, abs=TOL_WIDTH)
    assert g["midspan_deviator_vertical_projection"] == pytest.approx(0.5, abs=TOL_WIDTH)
    # Fig. 79 (hq/hm = 0.75): f/a = 6 % with rod slenderness 3 -> ~60 % of fud at midspan after activation
    p = fb.params
    b = rep["stages"]["b"]
    sigma_b = np.hypot(b["My"], b["Mz"]) / fb.section_rod.W
    assert sigma_b == pytest.approx(0.6 * p.rod_fu / p.rod_gamma, rel=0.10)
    # the weight of the members + pallets against the thesis's 1.2 kN (custom steel joints not modelled)
    assert 0.75 < rep["weight"]["total_N"] / 1.2e3 < 1.0


def test_printed_stresses_against_printed_forces():
    """Eqs. 106-117 follow from Tables 35-37 with the thesis's formula; eq. 102 does not from Table 32."""
    r = ref()
    sec = chs(0.050, t=0.0035)
    A_cable = 7.18e-6

    def sigma(t):
        return (abs(t["N_kN"]) * 1e3 / sec.A + (t["My_kNm"] + t["Mz_kNm"]) * 1e3 * sec.r / sec.I) / 1e6

    for key in ("table35_symmetric", "table36_nonsymmetric", "table37_torsional"):
        t = r[key]
        assert sigma(t) == pytest.approx(t["rod_stress_MPa"], rel=TOL_PRINTED), key
        assert t["outer_cable_kN"] * 1e3 / A_cable / 1e6 == pytest.approx(t["cable_stress_MPa"], rel=TOL_PRINTED)
    b, e = r["table32_activation"]["b"], r["table32_activation"]["e"]
    printed = r["activation_stresses_MPa"]["rod"]
    assert sigma(e) == pytest.approx(128.0, abs=0.5) and sigma(b) == pytest.approx(123.6, abs=0.5)
    assert abs(sigma(e) - printed) > 0.1 * printed and abs(sigma(b) - printed) > 0.1 * printed
    # eq. 103: 97.5 MPa is row b's outer cable (0.70 kN), not row e's (1.01 kN -> 141 MPa)
    assert b["outer_cable_kN"] * 1e3 / A_cable / 1e6 == pytest.approx(r["activation_stresses_MPa"]["cable"], rel=TOL_PRINTED)


def test_resultant_moment_against_the_thesis_formula(ch7):
    """(My + Mz) d/2I >= sqrt(My^2 + Mz^2) d/2I: the thesis's formula adds the components, an upper bound
    (equal when one is zero, sqrt(2) too high when My = Mz, as at stage b)."""
    fb, res, rep = ch7
    for name, row in list(rep["stages"].items())[1:] + list(rep["cases"].items()):
        assert row["rod_stress_thesis_formula"] >= row["rod_stress_resultant"] - 1e-6
    b = rep["stages"]["b"]
    bend_th = b["rod_stress_thesis_formula"] - abs(b["N"]) / fb.section_rod.A
    bend_res = b["rod_stress_resultant"] - abs(b["N"]) / fb.section_rod.A
    assert bend_th / bend_res == pytest.approx(np.sqrt(2.0), rel=0.02)


def test_global_equilibrium_of_every_stage(ch7):
    fb, res, rep = ch7
    for st in res.states:
        assert st.equilibrium_error() < TOL_EQUILIBRIUM, st.name
        # loaded stages: the vertical reactions carry the loads
        if np.abs(st.loads).max() > 0:
            assert st.reactions[1].sum() == pytest.approx(-st.loads[1].sum(), rel=1e-9)
        # the spin gauge of the CHS rods (wx held at their midspan nodes) carries (next to) nothing
        mids = [fb.dev_rod["left"][1], fb.dev_rod["right"][1]]
        assert np.abs(st.reactions[3, mids]).max() < 1e-3, st.name


def test_symmetric_case_is_symmetric_about_both_planes(ch7):
    fb, res, rep = ch7
    x = res.state("symmetric").x
    L, R = fb.rod["left"], fb.rod["right"]
    # about the vertical longitudinal mid-plane z = 0
    assert np.abs(x[:2, L] - x[:2, R]).max() < TOL_SYMMETRY
    assert np.abs(x[2, L] + x[2, R]).max() < TOL_SYMMETRY
    # about the vertical transverse plane at midspan (one end is a roller: mirror about the current middle)
    xm = 0.5 * (x[0, L[0]] + x[0, L[-1]])
    assert np.abs((x[0, L] - xm) + (x[0, L[::-1]] - xm)).max() < TOL_SYMMETRY
    assert np.abs(x[1, L] - x[1, L[::-1]]).max() < TOL_SYMMETRY
    assert np.abs(x[2, L] - x[2, L[::-1]]).max() < TOL_SYMMETRY


def _planar_reference(p, fb):
    from bendact_cli.design.tied_arch import TiedArchParams, analyse_tied_arch

    sec, ss = fb.section_rod, fb.section_strut
    L = p.rod_length
    hm = float(np.hypot(p.hm_vertical, 0.5 * p.width_a))
    hq = p.hq_over_hm * hm
    tp = TiedArchParams(rod_length=L, EI=p.rod_E * sec.I, EA=p.rod_E * sec.A, GA=p.rod_G * sec.A_shear,
                        deviator_positions=(L / 4, L / 2, 3 * L / 4), deviator_lengths=(hq, hm, hq),
                        cable_EA=p.cable_E * p.cable_area, cable_forces=(0.0, 0.0), deviator_EA=p.strut_E * ss.A,
                        elements_per_segment=p.n_elements // 4, rise_to_span=p.rise_to_span)
    ref_arch = analyse_tied_arch(tp, [])
    am = ref_arch.arch
    x = ref_arch.activation.x[:2, np.concatenate([am.rod_nodes, am.tip_nodes])]
    return x - ref_arch.activation.x[:2, [am.mid_node]], ref_arch.family_forces


def _in_plane(fb, x, side="left"):
    """(along, up) (2, n_rod + 3) of an arch's rod and tip nodes relative to its midspan rod node, and
    the largest out-of-plane offset [m]."""
    p = fb.params
    r = fb.rod[side]
    hm = float(np.hypot(p.hm_vertical, 0.5 * p.width_a))
    d = np.array([0.0, -p.hm_vertical, -np.sign(fb.structure.positions[2, r[0]]) * 0.5 * p.width_a]) / hm
    rel = x[:, np.concatenate([r, fb.tips[side]])] - x[:, [fb.dev_rod[side][1]]]
    return np.vstack([rel[0], -(d @ rel)]), float(np.abs(np.cross(d, [1.0, 0.0, 0.0]) @ rel).max())


@pytest.mark.parametrize("rise, hq_over_hm", [(0.06, 0.75), (0.04, 0.6), (0.08, 0.9)])
def test_one_arch_held_in_its_plane_equals_the_planar_tied_arch(rise, hq_over_hm):
    """Stage b on the left arch alone, rotated into the x-y plane and held there (Structure.planar()),
    all 6 DoFs per node otherwise, held at its midspan rod node only = analyse_tied_arch's planar arch
    with the same mesh, sections, f/a target and perpendicular deviators, to 1e-6 of the span."""
    from dataclasses import replace

    from bendact_cli.mechanics import rotations as rot
    from bendact_cli.mechanics.solvers.bordered import RiseToSpan
    from bendact_cli.mechanics.stages import Target, run_stages

    p = PrototypeParams(rise_to_span=rise, hq_over_hm=hq_over_hm, cases=(), hold_cable_joint=False)
    fb = build_footbridge(p)
    s = fb.structure
    for name in ("rod_right", "deviators_right", "cables_right"):
        s = s.without_member(name)
    loose = ~s.attached_nodes()
    fixed = s.fixed.copy()
    fixed[:, loose] = True                       # (held anyway) all six, so the structure can be rotated
    Rx = rot.rotation_about_axis(np.array([1.0, 0.0, 0.0]), np.pi / 4)    # left arch plane -> x-y
    s = replace(s, fixed=fixed).rotated(Rx).planar()
    left = set(fb.rod["left"]) | set(fb.tips["left"])
    r = fb.rod["left"]
    stages = []
    for st in fb.stages:
        if st.name not in ("a", "b_activation", "b"):
            continue
        tg = tuple(Target(RiseToSpan(int(r[0]), int(r[-1]), int(fb.dev_rod["left"][1])), t.value)
                   if isinstance(t.quantity, RiseToSpan) else t
                   for t in st.targets if set(t.quantity.nodes) <= left)
        stages.append(replace(st, jack=tuple(j for j in st.jack if j.member == "cables_left"), targets=tg,
                              unknowns=tuple(u for u in st.unknowns if u.member == "cables_left")))
    res = run_stages(s, stages)
    assert res.success, res.message
    st = res.state("b")
    x = Rx.T @ st.x                                # back to the footbridge's axes
    ours, off = _in_plane(fb, x)
    theirs, fam = _planar_reference(p, fb)
    assert off < 1e-12
    assert np.abs(ours - theirs).max() < 1e-6 * p.rod_length
    f = st.members["cables_left"].axial_force
    assert f[0] == pytest.approx(fam[0], rel=1e-6) and f[1] == pytest.approx(fam[1], rel=1e-6)


def test_both_arches_activated_in_the_footbridge_equal_the_planar_arch(ch7):
    """Stage b of the ch. 7 run (both 45 deg arches, unconstrained out of their planes, the shared cable
    joint and the midspan rod nodes held as in the thesis): planar to 1e-12 m and equal to the planar
    arch to 2e-6 of the span: the hold keeps the midspan deviator at its length, 5 um (1.06e-6 L)
    longer than the free arch's shortened deviator."""
    fb, res, rep = ch7
    theirs, fam = _planar_reference(fb.params, fb)
    for side in ("left", "right"):
        ours, off = _in_plane(fb, res.state("b").x, side)
        assert off < 1e-12
        assert np.abs(ours - theirs).max() < 2e-6 * fb.params.rod_length
        assert np.abs(ours[:, :-3] - theirs[:, :-3]).max() < 1e-6 * fb.params.rod_length   # the rod


def test_stress_free_member_changes_nothing_until_loaded(ch7):
    """A strut between the rods at 1/8 span inserted stress free in the erected state moves nothing and
    carries nothing; the pallets' load case from there differs from the one without it. And an extra
    member given in the parameters (stage e) is inserted and reported."""
    from bendact_cli.mechanics.stages import AddMember, Stage, run_stages

    fb, res, rep = ch7
    n = fb.params.n_elements
    er = res.state("erected")
    nodes = np.array([[fb.rod["left"][n // 8]], [fb.rod["right"][n // 8]]])
    EA = fb.params.strut_E * fb.section_strut.A
    P = res.state("pallets").loads
    tol = {"tol": fb.params.tol}
    res2 = run_stages(er.structure, [Stage("insert", add=(AddMember("extra", "strut", nodes, EA=EA),), options=tol),
                                     Stage("pallets", loads=P, options=tol)])
    assert res2.success, res2.message
    ins = res2.state("insert")
    assert np.abs(ins.x - er.x).max() < 1e-12 and abs(ins.members["extra"].axial_force[0]) < 1e-6
    a, b = res.state("pallets"), res2.state("pallets")
    assert abs(b.members["extra"].axial_force[0]) > 0.1
    assert np.abs(a.x - b.x).max() > 1e-6
    extra = ExtraMember("extra", "strut", ((f"rod_left.{n // 8}", f"rod_right.{n // 8}"),), stage="e")
    fb3 = build_footbridge(PrototypeParams(extra_members=(extra,), cases=()))
    assert any(m.name == "extra" for st in fb3.stages if st.name == "e" for m in st.add)


@pytest.mark.parametrize("kw", [
    dict(rod_length=6.0, n_elements=32, width_a=1.2, width_quarters=1.2, width_ends=1.0),
    # (hq_over_hm 0.6 with this rise and width bifurcates in a sway mode at 97.5 % of the symmetric case:
    # test_flat_narrow_footbridge_sways_under_the_symmetric_case)
    dict(n_elements=16, hq_over_hm=0.7, rise_to_span=0.05, width_ends=0.85),
])
def test_other_footbridges(kw):
    """Other spans, widths, meshes, deviator ratios and rises: every stage converges and balances, the
    widths and the activation target are reached, the symmetric test stays symmetric."""
    p = PrototypeParams(**kw)
    fb = build_footbridge(p)
    res = run_footbridge(fb)
    assert res.success, res.message
    rep = footbridge_report(fb, res)
    assert rep["geometry"]["width_quarters"] == pytest.approx(p.width_quarters, abs=TOL_WIDTH)
    assert rep["geometry"]["width_ends"] == pytest.approx(p.width_ends, abs=TOL_WIDTH)
    b = res.state("b")
    r = fb.rod["left"]
    up = -np.array([0.0, -p.hm_vertical, 0.5 * p.width_a]) / np.hypot(p.hm_vertical, 0.5 * p.width_a)
    rise = (b.x[:, fb.dev_rod["left"][1]] - 0.5 * (b.x[:, r[0]] + b.x[:, r[-1]])) @ up / (b.x[0, r[-1]] - b.x[0, r[0]])
    assert rise == pytest.approx(p.rise_to_span, abs=1e-9)
    for st in res.states:
        assert st.equilibrium_error() < TOL_EQUILIBRIUM, st.name
    x = res.state("symmetric").x
    assert np.abs(x[:2, r] - x[:2, fb.rod["right"]]).max() < TOL_SYMMETRY
    assert rep["cases"]["symmetric"]["deflection"]["max"] > 0


def test_flat_narrow_footbridge_sways_under_the_symmetric_case():
    """The staged engine's stability watch: this variant with the previous layout (quarter braces, deck
    and arch X cables, stress-free links at c: OLD_LAYOUT) passes a bifurcation in its symmetric sandbag
    case into an antisymmetric sway mode (the arches' y motions opposite) at load factor ~0.975; the
    stage stops non-converged with the stable part kept. Independent check: the same stage unwatched
    (stability "report") ends on a state whose symmetric tangent has one negative eigenvalue (numpy
    eigvalsh), i.e. the state reported as converged before the watch was unstable. The default
    layout's deck braces stabilise the same footbridge (every case converges)."""
    from dataclasses import replace

    from bendact_cli.mechanics.solvers.newton import _Pattern, assemble_tangent
    from bendact_cli.mechanics.stages import run_stages

    kw = dict(n_elements=16, hq_over_hm=0.6, rise_to_span=0.05, width_ends=0.85)
    assert run_footbridge(build_footbridge(PrototypeParams(**kw))).success
    fb = build_footbridge(PrototypeParams(**kw, **OLD_LAYOUT))
    res = run_footbridge(fb)
    assert res.status == 3 and res.failed_stage == "symmetric" and "bifurcation at load factor" in res.message
    assert [st.name for st in res.states][-1] == "pallets"
    stage = replace(next(st for st in fb.stages if st.name == "symmetric"), start_from=None)
    watched = run_stages(res.state("pallets").structure, [stage])
    assert watched.critical is not None and 0.9 < watched.critical.load_factor < 1.0
    assert watched.partial.equilibrium_error() < TOL_EQUILIBRIUM
    plain = run_stages(res.state("pallets").structure,
                       [replace(stage, options={**stage.options, "stability": "report"})])
    assert plain.success and plain.final.negative_eigenvalues[-1] == 1
    st = plain.final.structure
    m = st.model()
    K = assemble_tangent(m, st.positions, st.frames, _Pattern(m, m.free_dofs()))
    K = K.toarray() if hasattr(K, "toarray") else K
    w = np.linalg.eigvalsh(0.5 * (K + K.T))
    assert w[0] < 0 < w[1]


def test_pallet_count_must_match_the_bays():
    from bendact_cli.errors import DesignError

    with pytest.raises(DesignError) as exc:
        build_footbridge(PrototypeParams(n_pallets=5))
    assert exc.value.key == "pallets.count"


def test_activation_calibrated_to_table32_b():
    """One parameter fitted to one row (not shipped): f/a = 0.048 in the arch plane (instead of the
    thesis's 6 % rule) reproduces Table 32 b within 5 % (the calibration, checked here: the printed
    stage b is a planar arch of that rise); then the pallets' cable forces follow within 6 % and N, My
    within 11 % (Table 34, measured), but row e's N is 24 % low (-0.83 against -1.09 kN) where the 6 %
    rule gives +6 %: no single rise reproduces both rows with this layout. With this activation the ends
    are wider than 0.8 m after d, so e_pull pulls them inwards (one virtual cable across each end)."""
    fb = build_footbridge(PrototypeParams(rise_to_span=0.048, cases=()))
    res = run_footbridge(fb)
    assert res.success, res.message
    rep = footbridge_report(fb, res)
    for q, v in THESIS_CH7["table32"]["b"].items():
        assert rep["stages"]["b"][q] / 1e3 == pytest.approx(v, rel=TOL_CALIBRATED), q
    ref_p = THESIS_CH7["cases"]["pallets"]
    for q, tol in (("outer_cable", 0.07), ("inner_cable", 0.07), ("N", 0.12), ("My", 0.12)):
        assert rep["cases"]["pallets"][q] / 1e3 == pytest.approx(ref_p[q], rel=tol), q
    assert rep["stages"]["e"]["N"] / 1e3 == pytest.approx(-0.83, abs=0.02)     # vs -1.09 printed
    e_pull = res.state("e_pull").members["virtual_ends"]
    assert np.array_equal(e_pull.nodes, np.array([[fb.rod["left"][0], fb.rod["left"][-1]],
                                                  [fb.rod["right"][0], fb.rod["right"][-1]]]))
    assert rep["geometry"]["width_ends"] == pytest.approx(0.8, abs=TOL_WIDTH)


def test_a_stage_that_leaves_a_mechanism_names_the_node_and_dof():
    """Releasing the midspan rotation holds in c, before the braces: each arch can swing about its
    midspan deviator (the two quarter links are one constraint by symmetry): bad input naming the stage,
    a node label and a DoF."""
    from dataclasses import replace

    from bendact_cli.errors import DesignError
    from bendact_cli.mechanics.stages import Support

    fb = build_footbridge(PrototypeParams(cases=()))
    mids = np.array([fb.dev_rod["left"][1], fb.dev_rod["right"][1]])
    k = next(i for i, st in enumerate(fb.stages) if st.name == "c")
    fb.stages[k] = replace(fb.stages[k], supports=fb.stages[k].supports + (Support(mids, ("wy", "wz"), release=True),))
    with pytest.raises(DesignError) as exc:
        run_footbridge(fb)
    assert exc.value.key == f"stages[{k}]"
    assert "mechanism" in exc.value.message
    assert any(f"{name} w" in exc.value.message or f"{name} u" in exc.value.message
               for name in fb.structure.node_names)


# ---------------------------------------------------------------- layout alternatives (README table)
_VARIANTS = {
    "previous": OLD_LAYOUT,
    "pinned": dict(bearings="pinned"),
    "hold_released_at_c": dict(erection_hold="released_at_c"),
    "end_faces": dict(diagonals="all", braces="quarters+deck+ends"),
}
_CACHE = {}


def _variant(name):
    """The footbridge of a layout variant with the pallets and the symmetric sandbag case (cached)."""
    if name not in _CACHE:
        p = PrototypeParams(cases=(SandbagCase("symmetric", (1, 2)),), **_VARIANTS[name])
        fb = build_footbridge(p)
        res = run_footbridge(fb)
        assert res.success, (name, res.message)
        _CACHE[name] = (fb, res, footbridge_report(fb, res))
    return _CACHE[name]


@pytest.mark.parametrize("name", list(_VARIANTS))
def test_layout_variants_hold_the_independent_checks(name):
    """Every layout option: every stage converges and balances, the widths are reached, the symmetric
    case is symmetric about both planes, and a strut inserted stress free in the erected state moves
    nothing."""
    from bendact_cli.mechanics.stages import AddMember, Stage, run_stages

    fb, res, rep = _variant(name)
    for st in res.states:
        assert st.equilibrium_error() < TOL_EQUILIBRIUM, (name, st.name)
    assert rep["geometry"]["width_quarters"] == pytest.approx(1.0, abs=TOL_WIDTH)
    assert rep["geometry"]["width_ends"] == pytest.approx(0.8, abs=TOL_WIDTH)
    x = res.state("symmetric").x
    L, R = fb.rod["left"], fb.rod["right"]
    assert np.abs(x[:2, L] - x[:2, R]).max() < TOL_SYMMETRY and np.abs(x[2, L] + x[2, R]).max() < TOL_SYMMETRY
    assert np.abs(x[1, L] - x[1, L[::-1]]).max() < TOL_SYMMETRY
    er = res.state("erected")
    n = fb.params.n_elements
    nodes = np.array([[L[n // 8]], [R[n // 8]]])
    ins = run_stages(er.structure, [Stage("insert", add=(AddMember("extra", "strut", nodes, EA=1e6),),
                                          options={"tol": fb.params.tol})]).state("insert")
    assert np.abs(ins.x - er.x).max() < 1e-12


def test_layout_alternatives_against_the_thesis(ch7):
    """What each layout option changes (README, "Results against the thesis", the variant table):
    * the default (cell-shaped quarter links, deck braces) against the previous layout (stress-free links
      at c, X cables in the deck): the quarter deviators stay at 45-46 deg instead of leaning to 55 deg,
      the outer cables keep their slope, Table 32 e's N and My and the load-test deflections drop;
    * pinned bearings (x = L held along the span): an arch on two hinges, whose cables hardly change
      under the pallets — the thesis's rise by 0.49 kN (1.01 -> 1.5), ours with the roller by 0.7;
    * releasing the cable joint's vertical hold at c: that hold and the rods' form one redundant, which
      carries 0.67-0.89 kN from the quarter pull to e; released, the erected state is the same (to 1e-4 m:
      members inserted stress free in geometries a few micrometres apart) and only Table 33's
      intermediate rows change;
    * end-bay X cables and braces (closing the torsion box's end faces): stiffer, but they share the
      outer cables' tie force — the outer cable ends up less loaded than the inner one, against every
      printed table."""
    fb, res, rep = ch7
    fo, reso, repo = _variant("previous")
    th_e = THESIS_CH7["table32"]["e"]
    for q in ("N", "My"):
        assert abs(rep["stages"]["e"][q] / 1e3 - th_e[q]) < abs(repo["stages"]["e"][q] / 1e3 - th_e[q]), q
    assert rep["cases"]["symmetric"]["deflection"]["max"] < 0.85 * repo["cases"]["symmetric"]["deflection"]["max"]

    def incl(fb_, res_, k=0):   # quarter deviator inclination from the vertical [deg], erected
        x = res_.state("erected").x
        d = x[:, fb_.tips["left"][k]] - x[:, fb_.dev_rod["left"][k]]
        return np.degrees(np.arctan2(abs(d[2]), abs(d[1])))

    assert 44.0 < incl(fb, res) < 47.0 and incl(fo, reso) > 52.0
    # pinned bearings: the cables barely take the dead load
    d_th = THESIS_CH7["cases"]["pallets"]["outer_cable"] - th_e["outer_cable"]
    fp, resp, repp = _variant("pinned")
    for r_, lo, hi in ((rep, 0.5, 2.0), (repp, -1.0, 0.25)):
        d = (r_["cases"]["pallets"]["outer_cable"] - r_["stages"]["erected"]["outer_cable"]) / 1e3
        assert lo * d_th < d < hi * d_th
    # the erection hold's redundant
    fh, resh, reph = _variant("hold_released_at_c")
    assert np.abs(resh.state("erected").x - res.state("erected").x).max() < 1e-4
    assert abs(res.state("c_pull").reactions[1, fb.mid_tip]) > 500.0
    assert abs(resh.state("c_pull").reactions[1, fh.mid_tip]) < 1e-6
    # end faces closed: the outer cable no longer the more loaded one
    fe, rese, repe = _variant("end_faces")
    assert repe["cases"]["symmetric"]["deflection"]["max"] < 0.7 * rep["cases"]["symmetric"]["deflection"]["max"]
    assert repe["cases"]["symmetric"]["outer_cable"] < repe["cases"]["symmetric"]["inner_cable"]


def test_load_test_increments_sqrt2_of_a_planar_arch_the_thesis_none(ch7):
    """Second method: the planar tied arch (analyse_tied_arch, hm = 0.707 m, f/a = 6 %) loaded in its own
    plane by the bags' joint loads. A vertical load P at a rod node of the 45 deg frames (deviator +
    horizontal strut) is carried as sqrt(2) P along the deviator, i.e. in the arch's plane: ours = sqrt(2)
    x planar for the rod's N increment (symmetric and non-symmetric tests). The thesis's printed increments
    equal the planar arch's (1 x): its loads act as if each arch were loaded in its own plane, which
    inclined deviators (0.5 m vertical projection, My ~ Mz at b) do not allow — the main reason our
    load-test forces are ~1.4 x and the deflections larger."""
    from bendact_cli.design.loads import LoadCaseDef, PointLoad
    from bendact_cli.design.tied_arch import TiedArchParams, analyse_tied_arch

    fb, res, rep = ch7
    p = fb.params
    sec, ss = fb.section_rod, fb.section_strut
    L = p.rod_length
    hm = float(np.hypot(p.hm_vertical, 0.5 * p.width_a))
    pal = 0.5 * p.pallet_load * p.pallet_length * p.pallet_width      # one pallet's share per rod and line
    bag = 10 * 20.0 * 9.81 / 4                                          # per rod per loaded pallet
    base = (pal, pal, pal)

    def case(name, extra):
        return LoadCaseDef(name, point_loads=tuple(PointLoad(base[k] + extra[k], (k + 1) * L / 4) for k in range(3)))

    tp = TiedArchParams(rod_length=L, EI=p.rod_E * sec.I, EA=p.rod_E * sec.A, GA=p.rod_G * sec.A_shear,
                        deviator_positions=(L / 4, L / 2, 3 * L / 4), deviator_lengths=(p.hq_over_hm * hm, hm, p.hq_over_hm * hm),
                        cable_EA=p.cable_E * p.cable_area, cable_forces=(0.0, 0.0), deviator_EA=p.strut_E * ss.A,
                        elements_per_segment=p.n_elements // 4, rise_to_span=p.rise_to_span)
    planar = analyse_tied_arch(tp, [case("pallets", (0, 0, 0)), case("symmetric", (bag / 2, bag, bag / 2)),
                                    case("non_symmetric", (bag, bag / 2, 0))])
    assert planar.success, planar.message
    k = len(planar.cases["pallets"].N) // 2
    th = THESIS_CH7["cases"]
    for c in ("symmetric", "non_symmetric"):
        dN_planar = (planar.cases[c].N[k] - planar.cases["pallets"].N[k]) / 1e3
        dN_ours = (rep["cases"][c]["N"] - rep["cases"]["pallets"]["N"]) / 1e3
        dN_thesis = th[c]["N"] - th["pallets"]["N"]
        print(f"{c}: dN planar {dN_planar:.3f}, ours {dN_ours:.3f} ({dN_ours / dN_planar:.3f} x), "
              f"thesis {dN_thesis:.3f} ({dN_thesis / dN_planar:.3f} x) kN")
        assert dN_ours / dN_planar == pytest.approx(np.sqrt(2.0), rel=TOL_SQRT2), c
        assert dN_thesis / dN_planar == pytest.approx(1.0, rel=TOL_PLANAR_THESIS), c


def test_printed_torsional_case_carries_half_the_stated_load():
    """Table 37 against Table 35 (the printed numbers only): the torsional test puts the same stated load
    (10 bags, 200 kg) on the same two pallets as the symmetric one, shifted towards one rod, so by
    superposition the mean of the two sides' midspan deflections equals the symmetric case's, and the
    loaded rod's N increment is at least the symmetric one's (the rod takes 3/4 of the load). Printed: mean 7.6 - 2.1 = 5.5 mm = 0.46 x 12 mm, and the N
    increment 0.70 x the symmetric one (0.75 x for half the load on a rod taking 3/4 of it): the printed
    case carries about half the stated load (5 bags)."""
    r = ref()
    sym, tor, pal = r["table35_symmetric"], r["table37_torsional"], r["table34_pallets"]
    mean = tor["max_deflection_mm"] - tor["rotation_deflection_mm"]
    assert 0.4 < mean / sym["max_deflection_mm"] < 0.55
    ratio = (tor["N_kN"] - pal["N_kN"]) / (sym["N_kN"] - pal["N_kN"])
    assert ratio < 1.0 and ratio == pytest.approx(0.75, rel=0.1)


@pytest.mark.parametrize("kw, key", [(dict(braces="deck+x"), "layout.braces"), (dict(braces="deck+deck"), "layout.braces"),
                                     (dict(bearings="fixed"), "layout.bearings"),
                                     (dict(links_stage="e"), "layout.links_stage"),
                                     (dict(width_quarters=0.7), "widths.quarters")])
def test_bad_layout_names_the_key(kw, key):
    """Bad layout input is a DesignError naming the spec key (the CLI's exit 2); a quarter width at or
    below hq/hm x the stage-a width is below the activated one (the virtual cables would push)."""
    from bendact_cli.errors import DesignError

    with pytest.raises(DesignError) as exc:
        build_footbridge(PrototypeParams(**kw))
    assert exc.value.key == key
