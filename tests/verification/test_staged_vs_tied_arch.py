"""The staged engine reproduces ``analyse_tied_arch`` (design/tied_arch.py, its own bordered Newton).

Second method: the same discrete tied arch (the design module's mesh and node numbering) built as a
3D Structure held in its plane and run as stages on mechanics/stages.py — activation (jacks + the
perpendicular-deviator targets with the inner family forces unknown), the rise-to-span stage (T0
unknown too), locking + members added after activation, then every load case from the erected state
(cables removed gradually where a case removes them). Spans, family and cable forces, deflections,
member forces and all positions must agree to TOL_L of the span: both solvers converge to relative
residuals of 1e-8 .. 1e-10 on the same equations, so the states agree to ~1e-9 of the span.
Also: a 3D build of the arch (all six DoFs, only the out-of-plane rigid-body modes and tip
translations held) gives the planar answer.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from bendact_cli.design.loads import LineLoad, LoadCaseDef, PointLoad, eurocode_cases
from bendact_cli.design.tied_arch import AddedMember, TiedArchParams, analyse_tied_arch
from bendact_cli.mechanics import sections as sec
from bendact_cli.mechanics.stages import run_stages

_spec = importlib.util.spec_from_file_location("staged_adapters", Path(__file__).parent.parent / "staged_adapters.py")
adapters = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(adapters)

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


def run_both(key):
    make_p, make_cases = CASES[key]
    p, cases = make_p(), make_cases()
    ref = analyse_tied_arch(p, cases)
    assert ref.success, ref.message
    s, stages, am = adapters.tied_arch_stages(p, cases)
    res = run_stages(s, stages)
    assert res.success, res.message
    return p, cases, ref, res, am


@pytest.mark.parametrize("key", [pytest.param(k, marks=[pytest.mark.slow] if k in SLOW else []) for k in CASES])
def test_engine_reproduces_analyse_tied_arch(key):
    p, cases, ref, res, am = run_both(key)
    L = p.rod_length
    act_name = "rise_to_span" if p.rise_to_span is not None else "activation"
    act, erected = res.state(act_name), res.state("erected")
    x = act.x
    span = x[0, am.rod_nodes[-1]] - x[0, am.rod_nodes[0]]
    assert abs(span - ref.span) < TOL_L * L
    T = act.members["cables"].axial_force
    Tref = ref.activation.cable_forces
    Tmax = float(Tref.max())
    assert np.abs(T - Tref).max() < TOL_FORCE * Tmax
    assert np.abs(T[am.cable_family == 0] - ref.family_forces[0]).max() < TOL_FORCE * Tmax
    assert np.abs(act.x - ref.activation.x).max() < TOL_L * L
    if p.rise_to_span is not None:
        assert act.targets[0] == pytest.approx(p.rise_to_span, abs=1e-10)
    if p.perpendicular:
        assert np.abs(ref.activation.deviator_cosines).max() < 1e-8
    stations = am.station_nodes()
    for case in cases:
        st, rc = res.state(case.name), ref.cases[case.name]
        assert np.abs(st.x - rc.x).max() < TOL_L * L, case.name
        cf = st.members["cables"].axial_force
        if getattr(case, "removed_cables", ()):
            keep = np.setdiff1d(np.arange(rc.cable_forces.size), case.removed_cables)
            assert np.abs(cf - rc.cable_forces[keep]).max() < TOL_FORCE * Tmax
            assert np.all(rc.cable_slack[list(case.removed_cables)])
        else:
            assert np.abs(cf - rc.cable_forces).max() < TOL_FORCE * Tmax, case.name
            assert np.array_equal(st.members["cables"].slack, rc.cable_slack)
        for station, node in stations.items():
            w = erected.x[1, node] - st.x[1, node]
            assert abs(w - ref.deflections[case.name][station]) < TOL_L * L
        assert np.abs(st.members["deviators"].axial_force - rc.deviator_forces).max() < TOL_FORCE * Tmax
        sf = st.members["rod"].section_forces
        assert np.abs(sf[0] - rc.N).max() < TOL_FORCE * Tmax
        assert np.abs(sf[5] - rc.M).max() < TOL_FORCE * Tmax * L
        for i, m in enumerate(p.added_members):
            assert abs(st.members[m.name].axial_force[0] - rc.added_forces[i]) < TOL_FORCE * Tmax
    for stage in res.states:
        assert stage.equilibrium_error() < TOL_EQ, stage.name


def test_added_members_are_stress_free_at_insertion():
    p, cases, ref, res, am = run_both("L5_n4_added_removed")
    before = res.state("rise_to_span" if p.rise_to_span is not None else "activation")
    erected = res.state("erected")
    assert np.abs(erected.x - before.x).max() < 1e-14 * p.rod_length
    for m in p.added_members:
        assert abs(erected.members[m.name].axial_force[0]) < 1e-9
    # ... and they work under load
    assert abs(res.state("sls_symmetric").members["bottom_strut"].axial_force[0]) > 1.0


def test_planar_arch_built_in_3d_with_held_out_of_plane_dofs_equals_the_planar_result():
    """The Table 24 arch with all six DoFs per node: only uz at the supports and tips and the rotation
    about the chord at the pin held (no planar constraint on the rod). In-plane loads keep it planar
    and the answer equals the planar (3-DoF) run."""
    from dataclasses import replace

    p = table24_params()
    cases = eurocode_cases(4.0)
    s, stages, am = adapters.tied_arch_stages(p, cases)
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
    """``initial_shape`` (an archgen design): tied_arch solves the activation at full force from it; the
    engine's activation stage starts from the same ``initial_state``. From the Table 24 row 3 state the
    engine stays there in one iteration; from that state with the rise scaled by 1.04, both land on
    the same other equilibrium (pinned deviators admit several: T1 = 11.501 kN instead of 11.536 kN,
    positions 0.1 m away), i.e. the start selects the branch in the same way."""
    from dataclasses import replace

    p = table24_params()
    base = analyse_tied_arch(p)
    am = base.arch
    x = base.activation.x
    ang = np.array([rot_angle(base.activation.frames[:, :, k]) for k in am.rod_nodes])
    shape = (am.rod_s, x[0, am.rod_nodes], 1.04 * x[1, am.rod_nodes], ang, 1.04 * x[:2, am.tip_nodes])
    p1 = replace(p, initial_shape=(am.rod_s, x[0, am.rod_nodes], x[1, am.rod_nodes], ang, x[:2, am.tip_nodes]))
    s, stages, _ = adapters.tied_arch_stages(p1)
    same = run_stages(s, stages)
    assert same.success and same.state("activation").iterations <= 2
    assert np.abs(same.state("activation").x - base.activation.x).max() < TOL_L * p.rod_length
    p2 = replace(p, initial_shape=shape)
    cases = eurocode_cases(4.0, uls_patterns=())
    ref = analyse_tied_arch(p2, cases)
    s, stages, am2 = adapters.tied_arch_stages(p2, cases)
    assert stages[0].initial_state is not None
    res = run_stages(s, stages)
    assert ref.success and res.success, res.message
    assert np.abs(res.state("activation").x - ref.activation.x).max() < TOL_L * p.rod_length
    assert np.abs(res.state("activation").x - base.activation.x).max() > 1e-2   # the other branch
    assert res.state("activation").unknowns[0] == pytest.approx(ref.family_forces[1], rel=TOL_FORCE)
    assert np.abs(res.state("sls_half_span").x - ref.cases["sls_half_span"].x).max() < TOL_L * p.rod_length


def rot_angle(R):
    return float(np.arctan2(R[1, 0], R[0, 0]))
