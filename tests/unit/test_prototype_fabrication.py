"""Fabrication data of the ch. 7 footbridge (design/fabrication.py), its DXF drawing (io/dxf.py) and
the app. A member-force figure (plots/prototype.py): joint angles against closed forms of the
unstressed geometry for a family of deviator layouts, invariance and symmetry on the erected state,
cut lengths recomputed independently of the engine's rest lengths (also from a loaded state), and
the drawing read back with ezdxf."""

import io
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from bendact_cli.design import fabrication as fab
from bendact_cli.design.prototype import PrototypeParams, build_footbridge, fabrication_data, run_footbridge

ANGLE_TOL = 1e-9        # deg: closed forms of the unstressed geometry (round-off only)
LENGTH_TOL = 1e-12      # m: cut lengths recomputed from the same state (round-off only)
COORD_TOL = 1e-9        # m: the drawing's vertices against the erected nodes


@pytest.fixture(scope="module")
def run():
    fb = build_footbridge()
    res = run_footbridge(fb)
    assert res.success, res.message
    return fb, res


def _stage_a(p):
    """The unstressed structure of stage a as a state (positions of the builder)."""
    fb = build_footbridge(p)
    return fb, SimpleNamespace(structure=fb.structure, x=fb.structure.positions)


def _angle(cols, node, a, b):
    """The angle at ``node`` between members (name, towards) a and b, in either order."""
    rows = [i for i, n in enumerate(cols["node"]) if n == node]
    for i in rows:
        pa = (cols["member_a"][i], cols["towards_a"][i])
        pb = (cols["member_b"][i], cols["towards_b"][i])
        if {pa, pb} == {a, b}:
            return cols["angle_deg"][i]
    raise KeyError((node, a, b))


@pytest.mark.parametrize("hm_vertical, hq_over_hm, width_a", [(0.5, 0.75, 1.0), (0.4, 0.6, 1.0), (0.6, 0.9, 0.9)])
def test_joint_angles_of_the_unstressed_arches_equal_the_closed_forms(hm_vertical, hq_over_hm, width_a):
    p = replace(PrototypeParams(), hm_vertical=hm_vertical, hq_over_hm=hq_over_hm, width_a=width_a)
    fb, st = _stage_a(p)
    cols = fab.joint_angles(fb, st)
    n, L = p.n_elements, p.rod_length
    hm = np.hypot(hm_vertical, width_a / 2)
    hq = hq_over_hm * hm
    q, m = n // 4, n // 2
    # deviators perpendicular to the straight rod
    for k in (q, m, 3 * q):
        tip = {q: "tip_left.q1", m: "cable_joint.mid", 3 * q: "tip_left.q3"}[k]
        a = _angle(cols, f"rod_left.{k}", ("deviators_left", tip), ("rod_left", f"rod_left.{k + 1} (tangent)"))
        assert abs(a - 90.0) < ANGLE_TOL
    # the end cable against the rod: atan(hq / (L/4))
    a = _angle(cols, "rod_left.0", ("cables_left", "tip_left.q1"), ("rod_left", "rod_left.1 (tangent)"))
    assert abs(a - np.degrees(np.arctan2(hq, L / 4))) < ANGLE_TOL
    # at the quarter tip: the cable towards midspan against the deviator: 90 + atan((hm - hq) / (L/4))
    a = _angle(cols, "tip_left.q1", ("cables_left", "cable_joint.mid"), ("deviators_left", f"rod_left.{q}"))
    assert abs(a - (90.0 + np.degrees(np.arctan2(hm - hq, L / 4)))) < ANGLE_TOL
    # the two midspan deviators meeting at the shared cable joint: 2 atan(w/2 / hm_vertical)
    a = _angle(cols, "cable_joint.mid", ("deviators_left", f"rod_left.{m}"), ("deviators_right", f"rod_right.{m}"))
    assert abs(a - 2 * np.degrees(np.arctan2(width_a / 2, hm_vertical))) < ANGLE_TOL
    # every angle in [0, 180], one row per pair of directions at a joint
    ang = np.array(cols["angle_deg"])
    assert np.all((ang >= 0) & (ang <= 180))
    sched = fab.joint_schedule(fb, st, 1.0, 1.0)
    assert set(sched["joint"]) == set(cols["node"])
    # each unstressed arch is planar: the quarter tips' deviator and cables fit one flat gusset plate
    for nd, o in zip(sched["joint"], sched["out_of_plane_deg"]):
        if nd.startswith("tip_"):
            assert o < ANGLE_TOL, nd
    for nd, k in zip(sched["joint"], sched["n_members"]):
        assert cols["node"].count(nd) == k * (k - 1) // 2


def test_joint_angles_are_invariant_under_a_rigid_rotation_and_mirror_symmetric(run):
    fb, res = run
    er = res.state("erected")
    cols = fab.joint_angles(fb, er)
    rng = np.random.default_rng(3)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    moved = SimpleNamespace(structure=er.structure, x=Q @ er.x + np.array([[1.0], [-2.0], [0.5]]))
    rot = fab.joint_angles(fb, moved)
    assert rot["node"] == cols["node"] and rot["member_b"] == cols["member_b"]
    assert np.max(np.abs(np.array(rot["angle_deg"]) - cols["angle_deg"])) < 1e-9
    # the erected state is mirror symmetric about z = 0: the left and right joints have the same angles
    def key(i, swap):
        f = (lambda s: s.replace("left", "#").replace("right", "left").replace("#", "right")) if swap else (lambda s: s)
        return (f(cols["node"][i]), frozenset({(f(cols["member_a"][i]), f(cols["towards_a"][i])),
                                               (f(cols["member_b"][i]), f(cols["towards_b"][i]))}))
    table = {key(i, False): cols["angle_deg"][i] for i in range(len(cols["node"]))}
    left = [i for i, nd in enumerate(cols["node"]) if nd.startswith(("rod_left", "tip_left"))]
    right = [i for i, nd in enumerate(cols["node"]) if nd.startswith(("rod_right", "tip_right"))]
    assert len(left) == len(right) > 100
    for i in left:
        assert abs(table[key(i, True)] - cols["angle_deg"][i]) < 1e-6, key(i, False)
    # the midspan strut is perpendicular to both rods (symmetry about x = L/2 and z = 0)
    m = fb.params.n_elements // 2
    a = _angle(cols, f"rod_left.{m}", ("strut_mid", f"rod_right.{m}"), ("rod_left", f"rod_left.{m + 1} (tangent)"))
    assert abs(a - 90.0) < 1e-6


def test_joint_schedule_counts_the_custom_joints_and_their_mass(run):
    fb, res = run
    er = res.state("erected")
    js = fab.joint_schedule(fb, er, 1.1, 0.55)
    # on each rod: the three deviator nodes and the two ends; at cable level: four quarter tips and the
    # shared midspan joint
    assert js["level"].count("rod") == 10 and js["level"].count("cable") == 5
    assert abs(sum(js["mass"]) - (10 * 1.1 + 5 * 0.55)) < 1e-12
    # every strut / cable element has two joints, every rod one direction at each of its joints
    n_el = sum(m.n_elements for m in fab.real_members(er) if m.kind != "rod")
    assert sum(js["n_members"]) == 2 * n_el + js["level"].count("rod")
    # after erection the arches are no longer planar (the lateral pulls): the tips need bent plates,
    # the same on both sides
    oop = dict(zip(js["joint"], js["out_of_plane_deg"]))
    assert oop["tip_left.q1"] > 5.0 and abs(oop["tip_left.q1"] - oop["tip_right.q3"]) < 1e-6


def test_an_extra_member_at_a_plain_rod_node_makes_two_more_joints():
    from bendact_cli.design.prototype import ExtraMember

    p = replace(PrototypeParams(), extra_members=(ExtraMember("tie_3", "strut", (("rod_left.3", "rod_right.3"),), "e"),))
    fb = build_footbridge(p)
    res = run_footbridge(fb)
    assert res.success, res.message
    er = res.state("erected")
    js = fab.joint_schedule(fb, er, 1.1, 0.55)
    assert js["level"].count("rod") == 12 and js["level"].count("cable") == 5
    row = js["joint"].index("rod_left.3")
    assert js["members"][row] == "tie_3[0] rod_left" and js["out_of_plane_deg"][row] == 0.0
    cols = fab.joint_angles(fb, er)
    a = _angle(cols, "rod_left.3", ("tie_3", "rod_right.3"), ("rod_left", "rod_left.4 (tangent)"))
    # independent: the angle of the chord rod_left.3 -> rod_right.3 with the central-difference tangent
    x = er.x
    i, j, lo, hi = (er.structure.node_names.index(n) for n in ("rod_left.3", "rod_right.3", "rod_left.2", "rod_left.4"))
    t = (x[:, i] - x[:, lo]) / np.linalg.norm(x[:, i] - x[:, lo]) + (x[:, hi] - x[:, i]) / np.linalg.norm(x[:, hi] - x[:, i])
    d = x[:, j] - x[:, i]
    assert abs(a - np.degrees(np.arccos(t @ d / np.linalg.norm(t) / np.linalg.norm(d)))) < 1e-6
    cut, _ = fabrication_data(fb, er)
    chk = fab.cut_length_check(fb, er)
    k = chk["member"].index("tie_3")
    assert abs(chk["independent_cut_length"][k] - cut["cut_length"][cut["member"].index("tie_3")]) < LENGTH_TOL


@pytest.mark.parametrize("state_name", ["erected", "symmetric", "torsional"])
def test_cut_lengths_recomputed_from_the_installed_geometry_and_forces(run, state_name):
    # the rest lengths are fixed after erection: recomputing them from a loaded state (other lengths,
    # other forces) must give the erected state's cut list again
    fb, res = run
    cut, _ = fabrication_data(fb, res.state("erected"))
    chk = fab.cut_length_check(fb, res.state(state_name))
    assert chk["member"] == cut["member"] and chk["element"] == cut["element"]
    L0 = np.array(cut["cut_length"])
    ind = np.array(chk["independent_cut_length"])
    slack = np.array(chk["slack"])
    assert np.all(np.isfinite(ind[~slack]))
    assert np.max(np.abs(ind[~slack] - L0[~slack])) < LENGTH_TOL
    # a slack cable is only bounded by the state: cut at least as long as installed
    inst = np.array(chk["installed_length"])
    assert np.all(L0[slack] >= inst[slack] - LENGTH_TOL)
    rods = [i for i, k in enumerate(cut["kind"]) if k == "rod"]
    assert all(abs(ind[i] - fb.params.rod_length) < LENGTH_TOL for i in rods)
    # the tensioned main cables are cut shorter than installed, the compressed rods longer
    for i, (m, f) in enumerate(zip(chk["member"], chk["force"])):
        if m.startswith("cables_"):
            assert f > 0 and L0[i] < inst[i]
    assert all(ind[i] > inst[i] for i in rods)


def test_cut_length_check_detects_a_wrong_rest_length(run):
    # the check is not the stored value read back: a rest length off by 1 mm shows up
    fb, res = run
    er = res.state("erected")
    chk = fab.cut_length_check(fb, er)
    cut, _ = fabrication_data(fb, er)
    i = cut["member"].index("struts_quarters")
    ms = er.members["struts_quarters"]
    assert abs(chk["independent_cut_length"][i] - cut["cut_length"][i]) < LENGTH_TOL
    # forces of a member 1 mm shorter: N' = EA (L - (L0 - 1e-3)) / (L0 - 1e-3)
    from bendact_cli.mechanics.sections import chs

    p = fb.params
    EA = p.strut_E * chs(p.strut_D, t=p.strut_t).A
    L = np.array(chk["installed_length"][i:i + 2])
    L0 = np.array(cut["cut_length"][i:i + 2]) - 1e-3
    members = dict(er.members)
    members["struts_quarters"] = replace(ms, axial_force=EA * (L - L0) / L0)
    bad = fab.cut_length_check(fb, SimpleNamespace(structure=er.structure, x=er.x, members=members))
    assert abs(bad["independent_cut_length"][i] - (cut["cut_length"][i] - 1e-3)) < 1e-12


# ---------------------------------------------------------------------------- the DXF drawing
@pytest.fixture(scope="module")
def drawing(run):
    import ezdxf
    from bendact_cli.io.dxf import drawing_dxf

    fb, res = run
    er = res.state("erected")
    data = fab.drawing_data(fb, er)
    return fb, er, data, ezdxf.read(io.StringIO(drawing_dxf(data)))


def _xy(e):
    return np.array([e.dxf.start[0], e.dxf.start[1]]), np.array([e.dxf.end[0], e.dxf.end[1]])


def test_dxf_views_have_one_entity_per_member_element_on_its_layer(drawing):
    fb, er, data, doc = drawing
    expected = {}
    for m in fab.real_members(er):
        role = fab.member_role(m.name, m.kind).upper()
        expected[role] = expected.get(role, 0) + (1 if m.kind == "rod" else m.n_elements)
    # the shipped layout: quarter-frame and deck-bay X braces (4 + 8), X cables in the arch planes only
    assert expected == {"ROD": 2, "DEVIATOR": 6, "CABLE": 8, "STRUT": 7, "BRACE": 12, "DIAGONAL": 8}
    assert set(doc.layers.entries.keys()) >= {k.lower() for k in expected} | {"label", "dimension", "node"}
    for view in ("PLAN", "ELEVATION"):
        blk = doc.blocks[view]
        counts = {}
        for e in blk.query("LINE LWPOLYLINE"):
            counts[e.dxf.layer] = counts.get(e.dxf.layer, 0) + 1
        assert counts == expected, view
        assert len(blk.query("LWPOLYLINE")) == 2
    # the sections: the members of each transverse cell (deviators, strut, and at the quarters the
    # cable-level link and the two braces)
    for name, layers in (("SECTION_Q1", {"DEVIATOR": 2, "STRUT": 2, "BRACE": 2}),
                         ("SECTION_MID", {"DEVIATOR": 2, "STRUT": 1}),
                         ("SECTION_Q3", {"DEVIATOR": 2, "STRUT": 2, "BRACE": 2})):
        counts = {}
        for e in doc.blocks[name].query("LINE"):
            counts[e.dxf.layer] = counts.get(e.dxf.layer, 0) + 1
        assert counts == layers, name
    # a valid DXF (ezdxf's auditor finds nothing to fix), units metres
    audit = doc.audit()
    assert not audit.has_errors and not audit.fixes and doc.header["$INSUNITS"] == 6
    # each view inserted once in model space
    refs = [e.dxf.name for e in doc.modelspace().query("INSERT")]
    assert sorted(refs) == sorted(["PLAN", "ELEVATION", "SECTION_Q1", "SECTION_MID", "SECTION_Q3"])


def test_dxf_of_a_stage_with_fewer_members(run):
    # stage d: no end struts, braces or diagonals yet; the midspan strut, quarter links and struts are in
    import ezdxf
    from bendact_cli.io.dxf import drawing_dxf

    fb, res = run
    d = res.state("d")
    doc = ezdxf.read(io.StringIO(drawing_dxf(fab.drawing_data(fb, d))))
    counts = {}
    for e in doc.blocks["PLAN"].query("LINE LWPOLYLINE"):
        counts[e.dxf.layer] = counts.get(e.dxf.layer, 0) + 1
    assert counts == {"ROD": 2, "DEVIATOR": 6, "CABLE": 8, "STRUT": 5}
    texts = {e.dxf.text for e in doc.blocks["PLAN"].query("TEXT")}
    assert "braces[0]" not in texts and "links[1]" in texts
    pl = doc.blocks["PLAN"].query("LWPOLYLINE")[0]
    pts = np.array([(q[0], q[1]) for q in pl.get_points("xy")])
    r = fb.rod["left"] if pts[0, 1] > 0 else fb.rod["right"]
    assert np.abs(pts - np.c_[d.x[0, r], -d.x[2, r]]).max() < COORD_TOL


def test_dxf_coordinates_are_the_erected_nodes(drawing):
    fb, er, data, doc = drawing
    names = list(er.structure.node_names)
    x = er.x
    proj = {"PLAN": lambda i: (x[0, i], -x[2, i]), "ELEVATION": lambda i: (x[0, i], x[1, i]),
            "SECTION_Q1": lambda i: (x[2, i], x[1, i]), "SECTION_MID": lambda i: (x[2, i], x[1, i]),
            "SECTION_Q3": lambda i: (x[2, i], x[1, i])}
    for view, f in proj.items():
        blk = doc.blocks[view]
        lines = [_xy(e) for e in blk.query("LINE")]
        ends = np.array([np.r_[a, b] for a, b in lines])
        for m in data["members"]:
            if "nodes" not in m:
                continue
            a, b = (names.index(n) for n in m["nodes"])
            want = np.r_[f(a), f(b)]
            d = np.abs(ends - want).max(axis=1) if len(ends) else np.array([np.inf])
            if view.startswith("SECTION") and d.min() > 1e-3:
                continue                           # not a member of this cell
            assert d.min() < COORD_TOL, (view, m["label"])
        for pl in blk.query("LWPOLYLINE"):
            pts = np.array([(p[0], p[1]) for p in pl.get_points("xy")])
            side = "left" if abs(pts[0, 1] - f(fb.rod["left"][0])[1]) < 1e-6 else "right"
            want = np.array([f(i) for i in fb.rod[side]])
            assert np.abs(pts - want).max() < COORD_TOL


def test_dxf_labels_and_dimensions(drawing, run):
    fb, er, data, doc = drawing
    cut, _ = fabrication_data(fb, er)
    labels = {m if k == "rod" else f"{m}[{e}]" for m, k, e in zip(cut["member"], cut["kind"], cut["element"])}
    texts = {e.dxf.text for e in doc.blocks["PLAN"].query("TEXT") if e.dxf.layer == "LABEL"}
    assert labels <= texts and len(labels) == 43
    nodes = {e.dxf.text for e in doc.blocks["PLAN"].query("TEXT") if e.dxf.layer == "NODE"}
    assert {"cable_joint.mid", "tip_left.q1", "rod_right.24"} <= nodes
    from bendact_cli.design.prototype import footbridge_report

    geo = footbridge_report(fb, SimpleNamespace(states=[er]))["geometry"]
    plan = sorted(d.get_measurement() for d in doc.blocks["PLAN"].query("DIMENSION"))
    want = sorted([geo["span"], geo["width_ends"], geo["width_ends"], geo["width_quarters"], geo["width_quarters"],
                   geo["width_midspan"]])
    assert np.allclose(plan, want, atol=1e-12, rtol=0)
    elev = sorted(d.get_measurement() for d in doc.blocks["ELEVATION"].query("DIMENSION"))
    assert np.allclose(elev, sorted([geo["span"], geo["midspan_deviator_vertical_projection"]]), atol=1e-12, rtol=0)
    assert abs(geo["midspan_deviator_vertical_projection"] - 0.5) < 1e-3
    mid = sorted(d.get_measurement() for d in doc.blocks["SECTION_MID"].query("DIMENSION"))
    assert np.allclose(mid, sorted([geo["width_midspan"], geo["midspan_deviator_vertical_projection"]]), atol=1e-12)
    assert all(d.dxf.layer == "DIMENSION" for d in doc.blocks["PLAN"].query("DIMENSION"))


# ---------------------------------------------------------------------------- app. A figure
def test_member_axial_force_figure_shows_every_stage_and_member(run):
    from bendact_cli.plots import prototype as pp

    fb, res = run
    fig = pp.member_axial_forces(fb, res)
    try:
        axes = fig.axes
        assert [ax.get_title() for ax in axes] == [t for _, t in pp.AXIAL_PANELS]
        legend = [t.get_text() for t in axes[0].get_legend().get_texts()]
        assert legend == ["b", "c", "d", "e", "self_weight", "pallets", "symmetric", "non_symmetric", "torsional"]
        ticks = [t.get_text() for t in axes[1].get_xticklabels()]
        assert ticks == [f"cables_{s}[{k}]" for s in ("left", "right") for k in range(4)]
        # bar heights = the states' axial forces [kN], series in legend order
        for ax in axes:
            ticks = [t.get_text() for t in ax.get_xticklabels()]
            bars = {c.get_label(): c for c in ax.containers}
            for name in legend:
                st = res.state(name)
                built = [t for t in ticks if t.split("[")[0] in st.members]
                heights = [b.get_height() for b in bars[name]]
                want = [st.members[t.split("[")[0]].axial_force[int(t.split("[")[1][:-1])] / 1e3 for t in built]
                assert np.allclose(heights, want, rtol=0, atol=1e-12), (ax.get_title(), name)
        # a member not built yet has no bar: no struts at stage b, no braces before e
        strut_ax = axes[2]
        assert len({c.get_label(): c for c in strut_ax.containers}["b"]) == 0
        assert len({c.get_label(): c for c in strut_ax.containers}["d"]) == 5   # strut_mid, 2 links, 2 quarters
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
