"""Thesis chapter 5: the three-deviator tied arch (sections 5.3, 5.4.1; Tables 23, 24).

Rod: 4 m CHS with wall thickness 10 % of the outer radius and EI = 23.72 kN m^2 (GFRP, E = 30 GPa,
so De = 82.7 mm, A = 10.21 cm^2); shear modulus G = 3 GPa (pultruded GFRP, E/G ~ 10) and shear area A/2
(neither is given in the thesis: assumed; see test_table24_differences_come_from_shear_deformability for the
isotropic E/2.6); deviators 0.3 / 0.4 / 0.3 m at the quarter points, pinned to the rod, practically
rigid; steel cables E = 110 GPa (wire rope d = 10 mm, but during activation the cable forces are
prescribed, so the cable size does not enter -- tested below).
"""

import numpy as np
import pytest

from bendact_cli.design.tied_arch import TiedArchParams, analyse_tied_arch
from bendact_cli.mechanics import sections as sec

E_ROD = 30e9
G_ROD = 3e9  # pultruded GFRP (E/G ~ 10); the thesis does not state G
EI = 23.72e3
MESH = 8  # elements per deviator spacing: a is mesh-converged to < 0.05 % (see test_table24_mesh_refinement)

# Table 24 tolerances (issue #4): span within 0.3 %, f/a within 0.003, T1/T0 within 0.003 (absolute)
TOL_A_REL = 3e-3
TOL_FA = 3e-3
TOL_RATIO = 3e-3
# Table 23: static invariants constant along a segment to 0.5 % (thesis: "below 0.5 %")
TOL_INVARIANT = 5e-3
# Table 23 printed section forces are rounded to 0.01 kN / kN m and read from a different FE model
TOL_T23_FORCE = 0.1e3  # N
TOL_T23_MOMENT = 0.1e3  # N m

TABLE24 = [  # T0 [kN], T1/T0, a [m], f/a
    (2.475, 0.967, 3.996, 0.016), (7.211, 0.977, 3.975, 0.048), (11.678, 0.988, 3.935, 0.080),
    (15.892, 1.000, 3.875, 0.113), (19.890, 1.012, 3.798, 0.146), (23.629, 1.027, 3.703, 0.1811)]


def rod_section():
    I = EI / E_ROD  # noqa: E741
    R = (I / (np.pi / 4 * (1 - 0.9**4))) ** 0.25
    return sec.chs(2 * R, t=0.1 * R)


def params(T0, mesh=MESH, cable_d=0.010, stiff=1.0, G=G_ROD, **kw):
    s = rod_section()
    rope = sec.WireRope(d=cable_d, E=110e9, fu=1570e6)
    return TiedArchParams(rod_length=4.0, EI=E_ROD * s.I, EA=stiff * E_ROD * s.A, GA=stiff * G * s.A_shear,
                          deviator_positions=(1.0, 2.0, 3.0), deviator_lengths=(0.3, 0.4, 0.3),
                          cable_EA=rope.EA, cable_breaking_force=rope.breaking_force,
                          cable_forces=(T0, T0), elements_per_segment=mesh, **kw)


def test_section_of_table24_rod():
    s = rod_section()
    assert E_ROD * s.I == pytest.approx(EI, rel=1e-12)
    assert s.dims["De"] == pytest.approx(0.0827, abs=1e-4)


@pytest.mark.parametrize("T0_kN, ratio, a, fa", TABLE24)
def test_table24_perpendicular_deviators(T0_kN, ratio, a, fa):
    """Table 24: T1 solved for deviators perpendicular to the rod (section 5.4.1 did it by trial and error)."""
    r = analyse_tied_arch(params(T0_kN * 1e3))
    assert r.success, r.message
    print(f"T0 = {T0_kN} kN: T1/T0 {r.cable_force_ratio:.4f} (thesis {ratio}), a {r.span:.4f} m ({a}), "
          f"f/a {r.rise_to_span:.4f} ({fa}); diff a {100 * (r.span / a - 1):+.3f} %")
    assert np.max(np.abs(r.activation.deviator_cosines)) < 1e-7  # perpendicular
    assert r.span == pytest.approx(a, rel=TOL_A_REL)
    assert r.rise_to_span == pytest.approx(fa, abs=TOL_FA)
    assert r.cable_force_ratio == pytest.approx(ratio, abs=TOL_RATIO)


def test_table24_mesh_refinement_and_cable_size():
    """The differences to Table 24 do not come from the mesh (halving the elements changes a by < 0.05 %,
    converging like h^2) nor from the cable size (prescribed forces: a 4x stiffer cable changes nothing);
    see the shear-deformability test for where they do come from."""
    T0 = 23.629e3
    spans = [analyse_tied_arch(params(T0, mesh=m)).span for m in (4, 8, 16, 32)]
    d = np.abs(np.diff(spans))
    assert d[1] / spans[-1] < 5e-4 and d[2] < d[1] / 3.0  # converging like h^2
    assert abs(spans[1] - spans[-1]) / spans[-1] < 5e-4
    thick = analyse_tied_arch(params(T0, cable_d=0.020))
    thin = analyse_tied_arch(params(T0, cable_d=0.005))
    assert thick.span == pytest.approx(thin.span, rel=1e-10)
    assert thick.cable_force_ratio == pytest.approx(thin.cable_force_ratio, rel=1e-10)
    print(f"converged a = {spans[-1]:.5f} m vs printed 3.703 m ({100 * (3.703 / spans[-1] - 1):+.3f} %)")


# with a realistic GFRP shear modulus the spans agree with Table 24 to a few 0.01 % (measured <= 0.03 %)
TOL_A_REL_GFRP = 5e-4


def test_table24_differences_come_from_shear_deformability():
    """The difference to the printed spans grows with the curvature when the rod is given the isotropic
    G = E/2.6 (+0.14 % at row 6), and it vanishes with the shear modulus of pultruded GFRP (G = 3 GPa):
    the thesis's FE model is more shear-deformable than an isotropic tube (f/a then moves up by at most
    0.0013, still within 0.003). (Mesh and cable size are excluded by
    test_table24_mesh_refinement_and_cable_size.)"""
    iso, gfrp, fa_g = [], [], []
    for T0_kN, ratio, a, fa in TABLE24:
        iso.append(analyse_tied_arch(params(T0_kN * 1e3, mesh=16, G=E_ROD / 2.6)).span / a - 1)
        rg = analyse_tied_arch(params(T0_kN * 1e3, mesh=16))
        gfrp.append(rg.span / a - 1)
        fa_g.append(rg.rise_to_span - fa)
    print("span differences to Table 24 [%]: G = E/2.6:", " ".join(f"{100 * v:+.3f}" for v in iso),
          "| G = 3 GPa:", " ".join(f"{100 * v:+.3f}" for v in gfrp))
    assert iso[-1] > 1e-3 and iso[-1] > iso[0]          # grows with curvature, > 0.1 % at row 6
    assert np.max(np.abs(gfrp)) < TOL_A_REL_GFRP
    assert np.max(np.abs(fa_g)) < TOL_FA


def test_table23_static_invariants():
    """Table 23 (eq. 96): along the rod segment between the quarter and midspan deviators,
    H = M^2/(2EI) + N and P^2 = N^2 + V^2 are constant and P equals the cable force.

    The printed table is for the T0 = 7.211 kN arch of Table 24: its column "P" is P^2 in kN^2 (49.68;
    we get 49.63) and "T = 50 kN" in the text is T^2 (T1 = 7.045 kN). The printed H = -6.87 kN."""
    r = analyse_tied_arch(params(7211.0))
    a = r.activation
    seg = (a.rod_s > 1.0) & (a.rod_s < 2.0)
    N, V, M = a.N[seg], a.V[seg], a.M[seg]
    H = M**2 / (2 * EI) + N
    P = np.hypot(N, V)
    assert np.ptp(H) / abs(H.mean()) < TOL_INVARIANT
    assert np.ptp(P) / P.mean() < TOL_INVARIANT
    assert P.mean() == pytest.approx(a.cable_forces[1], rel=TOL_INVARIANT)
    assert H.mean() == pytest.approx(-6.87e3, abs=0.01e3 + 1.0)
    assert (P.mean() / 1e3) ** 2 == pytest.approx(49.68, abs=0.2)
    # printed N (-6.97 .. -7.03 kN) and |M| (2.09 .. 2.82 kN m) over A-E
    assert np.all(np.abs(N - (-7.0e3)) < 0.05e3 + TOL_T23_FORCE)
    assert np.abs(M).max() == pytest.approx(2.82e3, abs=TOL_T23_MOMENT)


def test_self_stress_has_zero_resultant():
    """After activation the structure is self-stressed: support reactions vanish."""
    r = analyse_tied_arch(params(11678.0))
    reac = r.activation.reactions
    assert np.max(np.abs(reac[:3])) < 1e-6 * 11678.0


def test_rise_to_span_target_section541_example():
    """Section 5.4.1 example: f/a = 0.15 needs T1/T0 = 1.014 and T0 = 20.35 kN (interpolated in Table 24).

    The text also quotes a = 3.770 m, which is not what Table 24 interpolates to (3.787 m between rows 5
    and 6); we compare with the interpolation."""
    p = params(20000.0, rise_to_span=0.15)
    r = analyse_tied_arch(p)
    assert r.success, r.message
    assert r.rise_to_span == pytest.approx(0.15, abs=1e-9)
    assert r.cable_force_ratio == pytest.approx(1.014, abs=TOL_RATIO)
    assert r.cable_force_outer == pytest.approx(20.35e3, rel=0.01)
    a_interp = float(np.interp(0.15, [0.146, 0.1811], [3.798, 3.703]))
    assert r.span == pytest.approx(a_interp, rel=TOL_A_REL)


# Activated rod between deviators vs the closed-form elastica (mechanics/elastica.py, eqs. 51-58)
TOL_ELASTICA = 1e-3  # positions, relative to the rod length (issue #4)
STIFF = 100.0        # EA and GA x100: practically inextensible and unshearable, like the elastica


def test_segment_between_deviators_is_an_elastica():
    """Section 5.3: with large EA and GA the rod between the quarter and midspan deviators follows the
    elastica fixed by the thrust P (the cable force), the curvature and the tangent at the segment's first
    Gauss point; the FE nodes of the segment lie on it to well below 1e-3 of the rod length."""
    from bendact_cli.mechanics import elastica as el

    r = analyse_tied_arch(params(11678.0, stiff=STIFF, mesh=16))
    assert r.success, r.message
    am = r.arch
    x, R = am.model.positions, am.model.frames
    bn = am.beam.nodes
    sr = am.beam.section_resultants(x[:, bn[0]], x[:, bn[1]], R[:, :, bn[0]], R[:, :, bn[1]])
    s_mid = 0.5 * (am.rod_s[:-1] + am.rod_s[1:])
    e0 = int(np.flatnonzero(s_mid > 1.0)[0])                      # first Gauss point after the deviator
    n_sp = np.einsum("ijn,jn->in", sr["frame"], sr["force"])[:, e0]  # spatial internal force (constant)
    P = float(np.linalg.norm(n_sp[:2]))
    assert P == pytest.approx(r.activation.cable_forces[1], rel=1e-6)  # P equals the inner cable force
    ex = -n_sp[:2] / P
    ey = np.array([-ex[1], ex[0]])
    t = sr["frame"][:2, 0, e0]
    theta_a = -np.arctan2(t @ ey, t @ ex)                         # clockwise from the line of thrust
    M_a = float(sr["moment"][2, e0])
    lc = float(el.critical_length(EI, P))
    H = M_a**2 / (2 * EI) - P * np.cos(theta_a)
    k = np.sqrt((H / P + 1.0) / 2.0)
    y_a = -M_a / P
    omega_a = np.arctan2(np.sin(theta_a / 2) / k, y_a * np.pi / (2 * k * lc))
    nodes = am.rod_nodes[(am.rod_s > s_mid[e0]) & (am.rod_s <= 2.0 + 1e-12)]
    s_nodes = am.rod_s[(am.rod_s > s_mid[e0]) & (am.rod_s <= 2.0 + 1e-12)]
    s0 = el.arc_length(omega_a, k, lc)
    om = el.omega_of_arc_length(s0 + (s_nodes - s_mid[e0]), k, lc)
    xe, ye = el.coordinates(om, k, lc)
    xa, ya = el.coordinates(omega_a, k, lc)
    X = sr["midpoint"][:2, e0][:, None] + np.outer(ex, xe - xa) + np.outer(ey, ye - ya)
    err = np.max(np.linalg.norm(X - x[:2, nodes], axis=0)) / 4.0
    print(f"max position difference FE vs elastica on segment 1-2: {err:.2e} L (k = {k:.4f})")
    assert err < TOL_ELASTICA
    assert err < 1e-4  # in fact much closer: discretisation error only


def test_activated_arch_matches_archgen_design():
    """Section 5.3 / ch. 4: the archgen closed-form design of Table 13 (n = 5, deviators perpendicular,
    EI = 1/pi^2, T0 = 1) analysed with its cable forces and large EA, GA: the rod joints and the deviator
    tips of the FE equilibrium lie within 1e-3 of the rod length of the design (in fact ~2e-5)."""
    from bendact_cli.design import archgen as ag

    d = np.radians
    pa = ag.ArchParameters(phi=d([-15, -7.5, -7.5, -15]), alpha=[-1.0471976, -1.3962634, -1.6580628, -1.8325957],
                           theta_prev=d([30, 10, -5, -15]), k0=np.sin(d(20)), EI=np.full(5, 1 / np.pi**2), T0=1.0)
    des = ag.generate_arch(pa)
    assert des.success
    sm = des.samples
    p = TiedArchParams(des.rod_length, 1 / np.pi**2, 1e5, 1e5, tuple(np.cumsum(des.section_length)[:-1]),
                       tuple(des.deviator_length), cable_EA=1e5, cable_forces=tuple(des.T), perpendicular=False,
                       elements_per_segment=16,
                       initial_shape=(sm["s"], sm["x"], sm["y"], sm["theta"], des.cable_nodes[:, 1:-1]))
    r = analyse_tied_arch(p)
    assert r.success, r.message
    am, x = r.arch, r.activation.x
    joints = np.concatenate([[am.rod_nodes[0]], am.deviator_rod_nodes, [am.rod_nodes[-1]]])
    err_rod = np.max(np.abs(x[:2, joints] - des.rod_nodes)) / des.rod_length
    err_tip = np.max(np.abs(x[:2, am.tip_nodes] - des.cable_nodes[:, 1:-1])) / des.rod_length
    print(f"archgen Table 13 design vs FE: joints {err_rod:.1e} L, tips {err_tip:.1e} L")
    assert err_rod < TOL_ELASTICA and err_tip < TOL_ELASTICA
    assert np.max(np.abs(r.activation.deviator_cosines)) < 1e-3  # perpendicular, as designed


def test_core_newton_solver_reaches_the_same_equilibria():
    """The verify engine's augmented Newton and the core's general solver (mechanics/solvers/newton.py) solve
    the same discrete equations: the activation with the T1 found here, and an SLS case on the locked arch,
    give the same positions."""
    from bendact_cli.design.loads import eurocode_cases, nodal_loads
    from bendact_cli.design.tied_arch import build_tied_arch
    from bendact_cli.mechanics.solvers.newton import solve_newton

    p = params(11678.0, mesh=4)
    r = analyse_tied_arch(p, eurocode_cases(4.0)[:1])
    assert r.success, r.message
    # activation: prescribed forces T0, T1 (the solved ratio) from the flat state
    am = build_tied_arch(p)
    groups = list(am.model.groups)
    groups[am.cable_index] = am.cables.with_forces(r.family_forces[am.cable_family])
    core = solve_newton(am.model.with_groups(groups), load_steps=4)
    assert core.success, core.message
    scale = 4.0
    assert np.max(np.abs(core.x - r.activation.x)) / scale < 1e-7
    # SLS symmetric on the locked, activated arch
    locked = r.arch
    loads = nodal_loads(eurocode_cases(4.0)[0], locked.rod_nodes, locked.rod_s, locked.model.n_nodes)
    core2 = solve_newton(locked.model.with_loads(loads), load_steps=2)
    assert core2.success, core2.message
    assert np.max(np.abs(core2.x - r.cases["sls_symmetric"].x)) / scale < 1e-7
