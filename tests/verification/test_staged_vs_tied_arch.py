"""The tied arch on the staged engine reproduces the former private engine of design/tied_arch.py.

``analyse_tied_arch`` now generates a 3D Structure held in its plane and a stage list
(:func:`bendact_cli.design.tied_arch.tied_arch_stages`: activation with jacks + the perpendicular-deviator
targets and the inner family forces unknown, the rise-to-span stage with T0 unknown too, "erected" with the
cables locked and the members added, every load case from the erected state, cables removed gradually)
and runs them on mechanics/stages.py. Second method: the results of the private bordered Newton that
design/tied_arch.py had until the migration (its own assembly, constraint gradients, force
sensitivities and continuation), computed at commit 9af0d87 for this family of arches and kept in
``tied_arch_reference.json`` (make_tied_arch_reference.py). Spans, family and cable forces, deflections,
member and section forces and all positions must agree to TOL_L of the span / TOL_FORCE of the largest
cable force: both solvers converge to relative residuals of 1e-8 .. 1e-10 on the same equations.
Also: the stage states themselves (targets reached, global equilibrium of every stage), and a 3D build of
the arch (all six DoFs, only the out-of-plane rigid-body modes and tip translations held) gives the
planar answer.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from bendact_cli.design.loads import LineLoad, LoadCaseDef, PointLoad, eurocode_cases
from bendact_cli.design.tied_arch import AddedMember, TiedArchParams, analyse_tied_arch, tied_arch_stages
from bendact_cli.mechanics import sections as sec
from bendact_cli.mechanics.stages import run_stages

REFERENCE = json.loads((Path(__file__).with_name("tied_arch_reference.json")).read_text())

TOL_L = 1e-6      # positions, spans and deflections, relative to the span (the brief's ~1e-6 of the span)
TOL_FORCE = 1e-6  # cable / member forces relative to the largest cable force
TOL_EQ = 1e-7     # global equilibrium of every stage: the sum of ~100 nodal residuals, each <= 1e-10 x the force scale


def rod(EI=23.72e3, E=30e9, G=3e9):
    I = EI / E  # noqa: E741
    R = (I / (np.pi / 4 * (1 - 0.9**4))) ** 0.25
    s = sec.chs(2 * R, t=0.1 * R)
    return dict(EI=E * s.I, EA=E * s.A, GA=G * s.A_shear)


ROPE = sec.WireRope(d=0.010, E=110e9, fu=1570e6)


def arch(L=4.0, n=3, h_mid=0.4, EI=23.72e3, T0=None, **kw):
    """A symmetric n-deviator arch over L with deviators at equal spacing, lengths rising parabolically
    to h_mid at midspan; T0 by the Table 24 scaling (T0 L^2 / EI ~ 7.9) unless given."""
    s = L * np.arange(1, n + 1) / (n + 1)
    h = h_mid * (0.55 + 0.45 * (1 - ((s - L / 2) / (L / 2)) ** 2))
    nf = (n + 2) // 2
    T = 7.88 * EI / L**2 if T0 is None else T0
    base = dict(rod_length=L, deviator_positions=tuple(s), deviator_lengths=tuple(h), cable_EA=ROPE.EA,
                cable_breaking_force=ROPE.breaking_force, cable_forces=(T,) * nf, elements_per_segment=4, **rod(EI))
    base.update(kw)
    return TiedArchParams(**base)


def self_weight_cases():
    return [LoadCaseDef("sw", self_weight_factor=1.0), LoadCaseDef("sw_uls", kind="uls", self_weight_factor=1.35)]


def table24_params():
    return TiedArchParams(rod_length=4.0, deviator_positions=(1.0, 2.0, 3.0), deviator_lengths=(0.3, 0.4, 0.3),
                          cable_EA=ROPE.EA, cable_breaking_force=ROPE.breaking_force, cable_forces=(11678.0, 11678.0),
                          elements_per_segment=8, **rod())


CASES = {
    # Table 24 row 3 (T0 = 11.678 kN, T1 for perpendicular deviators), SLS symmetric / half span, ULS
    "table24": (table24_params, lambda: eurocode_cases(4.0)),
    # 6 m, 5 pinned deviators, rise-to-span target (T0 and T1, T2 unknown)
    "L6_n5_rise": (lambda: arch(6.0, 5, 0.5, EI=60e3, cable_forces=(0.0, 0.0, 0.0), rise_to_span=0.10),
                   lambda: eurocode_cases(6.0)),
    # 8 m, 7 rigid deviators, T0 given, perpendicular deviators
    "L8_n7_rigid": (lambda: arch(8.0, 7, 0.6, EI=120e3, deviator_joint="rigid", elements_per_segment=3),
                    lambda: eurocode_cases(8.0, sls_patterns=("half_span",))),
    # 10 m, 3 rigid deviators, rise-to-span 0.08, self-weight load cases
    "L10_n3_rigid_rise_sw": (lambda: arch(10.0, 3, 0.8, EI=200e3, deviator_joint="rigid", cable_forces=(0.0, 0.0),
                                          rise_to_span=0.08, rod_mass_per_length=8.0),
                             self_weight_cases),
    # 5 m, 4 pinned deviators, members added after activation, a cable lost in a load case
    "L5_n4_added_removed": (lambda: arch(5.0, 4, 0.45, EI=40e3, added_members=(
        AddedMember("tip:0", "tip:3", EA=2e7, kind="strut", name="bottom_strut"),
        AddedMember(0.0, 5.0, EA=ROPE.EA, kind="cable", name="tie"),
        AddedMember(1.25, "tip:1", EA=ROPE.EA, kind="cable", name="diagonal"))),
        lambda: eurocode_cases(5.0) + [LoadCaseDef("lost_cable", line_loads=(LineLoad(800.0, 0.0, 5.0),),
                                                   removed_cables=(1,)),
                                       LoadCaseDef("point", point_loads=(PointLoad(1500.0, 1.25),))]),
    # non-symmetric deviators: one force per cable, every deviator perpendicular on its own
    "L4_asymmetric_per_cable": (lambda: TiedArchParams(
        rod_length=4.0, deviator_positions=(0.9, 2.1, 3.2), deviator_lengths=(0.28, 0.42, 0.3), cable_EA=ROPE.EA,
        cable_forces=(9000.0, 9000.0, 9000.0, 9000.0), elements_per_segment=5, **rod()),
        lambda: eurocode_cases(4.0, sls_patterns=("half_span",), uls_patterns=())),
}
SLOW = {"L8_n7_rigid", "L10_n3_rigid_rise_sw"}


def reference(key):
    """The former engine's results (tied_arch_reference.json) as arrays."""
    return REFERENCE["cases"][key] if key in REFERENCE["cases"] else REFERENCE[key]


def run_both(key):
    """(params, cases, analyse_tied_arch result, run_stages result of the same stages, arch, reference)."""
    make_p, make_cases = CASES[key]
    p, cases = make_p(), make_cases()
    r = analyse_tied_arch(p, cases)
    assert r.success, r.message
    s, stages, am = tied_arch_stages(p, cases)
    res = run_stages(s, stages)
    assert res.success, res.message
    return p, cases, r, res, am, reference(key)


def assert_matches_reference(p, cases, r, ref):
    L = p.rod_length
    Tref = np.asarray(ref["activation"]["cable_forces"])
    Tmax = float(Tref.max())
    assert abs(r.span - ref["span"]) < TOL_L * L
    assert np.abs(r.family_forces - ref["family_forces"]).max() < TOL_FORCE * Tmax
    assert np.abs(r.activation.cable_forces - Tref).max() < TOL_FORCE * Tmax
    assert np.abs(r.activation.x - np.asarray(ref["activation"]["x"])).max() < TOL_L * L
    for case in cases:
        st, rc = r.cases[case.name], ref["cases"][case.name]
        assert np.abs(st.x - np.asarray(rc["x"])).max() < TOL_L * L, case.name
        assert np.abs(st.cable_forces - rc["cable_forces"]).max() < TOL_FORCE * Tmax, case.name
        assert st.cable_slack.tolist() == rc["cable_slack"], case.name
        assert np.abs(st.deviator_forces - rc["deviator_forces"]).max() < TOL_FORCE * Tmax
        assert np.abs(st.N - rc["N"]).max() < TOL_FORCE * Tmax
        assert np.abs(st.M - rc["M"]).max() < TOL_FORCE * Tmax * L
        assert np.abs(st.added_forces - np.asarray(rc["added_forces"])).max(initial=0.0) < TOL_FORCE * Tmax
        for station, w in ref["deflections"][case.name].items():
            assert abs(r.deflections[case.name][station] - w) < TOL_L * L


@pytest.mark.parametrize("key", [pytest.param(k, marks=[pytest.mark.slow] if k in SLOW else []) for k in CASES])
def test_engine_reproduces_the_former_tied_arch_engine(key):
    p, cases, r, res, am, ref = run_both(key)
    assert_matches_reference(p, cases, r, ref)
    # the stage states that analyse_tied_arch reads: targets reached, equilibrium of every stage
    act = [st for st in res.states if st.name in ("activation", "rise_to_span")][-1]   # (one or two stages)
    assert np.abs(act.x - r.activation.x).max() == 0.0
    if p.rise_to_span is not None:
        assert act.targets[0] == pytest.approx(p.rise_to_span, abs=1e-10)
        assert r.rise_to_span == pytest.approx(p.rise_to_span, abs=1e-10)
    if p.perpendicular:
        assert np.abs(r.activation.deviator_cosines).max() < 1e-8
    erected = res.state("erected")
    for case in cases:
        st = res.state(case.name)
        assert np.abs(st.x - r.cases[case.name].x).max() == 0.0
        for station, node in am.station_nodes().items():
            assert r.deflections[case.name][station] == erected.x[1, node] - st.x[1, node]
    for stage in res.states:
        assert stage.equilibrium_error() < TOL_EQ, stage.name


def test_added_members_are_stress_free_at_insertion():
    p, cases, r, res, am, _ = run_both("L5_n4_added_removed")
    before = [st for st in res.states if st.name in ("activation", "rise_to_span")][-1]
    erected = res.state("erected")
    assert np.abs(erected.x - before.x).max() < 1e-14 * p.rod_length
    for name in ("added_struts", "added_cables"):
        assert np.abs(erected.members[name].axial_force).max() < 1e-9
    # ... and they work under load
    assert abs(r.cases["sls_symmetric"].added_forces[0]) > 1.0


def test_planar_arch_built_in_3d_with_held_out_of_plane_dofs_equals_the_planar_result():
    """The Table 24 arch with all six DoFs per node: only uz at the supports and tips and the rotation
    about the chord at the pin held (no planar constraint on the rod). In-plane loads keep it planar
    and the answer equals the planar (3-DoF) run."""
    from dataclasses import replace

    p = table24_params()
    cases = eurocode_cases(4.0)
    s, stages, am = tied_arch_stages(p, cases)
    planar = run_stages(s, stages)
    fixed = np.zeros_like(s.fixed)
    for (kind, _), node in zip(p.supports, am.support_nodes):
        fixed[[0, 1] if kind == "pin" else [1], node] = True
        fixed[2, node] = True
    fixed[3, am.support_nodes[0]] = True
    fixed[2, am.tip_nodes] = True
    s3 = replace(s, fixed=fixed)
    # the load stages are watched: the rod, held out of plane only at its supports (the tips' uz restrain
    # nothing laterally: the pinned deviators tilt), buckles out of plane on the in-plane path (mode
    # uz, wx, wy), a bifurcation at ~0.145 x the first SLS case; the path comparison runs unwatched
    watched = run_stages(s3, stages)
    assert watched.status == 3 and "bifurcation" in watched.message and watched.critical.load_factor < 0.2
    full = run_stages(s3, [replace(st, options={**st.options, "stability": "report"}) for st in stages])
    assert planar.success and full.success, full.message
    for a, b in zip(planar.states, full.states):
        assert np.abs(a.x - b.x).max() < TOL_L * p.rod_length, a.name
        assert np.abs(b.x[2]).max() < 1e-12
        assert np.abs(a.members["cables"].axial_force - b.members["cables"].axial_force).max() < \
            TOL_FORCE * 11678.0


def test_activation_from_a_designed_initial_shape():
    """``initial_shape`` (an archgen design): the activation stage starts from it at full force. From the
    Table 24 row 3 state the engine stays there in one iteration; from that state with the rise scaled by
    1.04, it lands on the other equilibrium the former engine found from there (pinned deviators admit
    several: T1 = 11.501 kN instead of 11.536 kN, positions 0.1 m away), i.e. the start selects the branch
    in the same way."""
    from dataclasses import replace

    p = table24_params()
    base = analyse_tied_arch(p)
    assert_matches_reference(p, [], base, reference("table24_base"))
    am = base.arch
    x = base.activation.x
    ang = np.array([rot_angle(base.activation.frames[:, :, k]) for k in am.rod_nodes])
    shape = (am.rod_s, x[0, am.rod_nodes], 1.04 * x[1, am.rod_nodes], ang, 1.04 * x[:2, am.tip_nodes])
    p1 = replace(p, initial_shape=(am.rod_s, x[0, am.rod_nodes], x[1, am.rod_nodes], ang, x[:2, am.tip_nodes]))
    s, stages, _ = tied_arch_stages(p1)
    same = run_stages(s, stages)
    assert same.success and same.state("activation").iterations <= 2
    assert np.abs(same.state("activation").x - base.activation.x).max() < TOL_L * p.rod_length
    cases = eurocode_cases(4.0, uls_patterns=())
    r = analyse_tied_arch(replace(p, initial_shape=shape), cases)
    assert r.success, r.message
    assert_matches_reference(p, cases, r, reference("table24_shape_1.04"))
    assert np.abs(r.activation.x - base.activation.x).max() > 1e-2   # the other branch
    assert r.family_forces[1] == pytest.approx(11501.0, abs=1.0)
    assert base.family_forces[1] == pytest.approx(11536.0, abs=1.0)


def rot_angle(R):
    return float(np.arctan2(R[1, 0], R[0, 0]))
