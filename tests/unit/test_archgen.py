"""Invariants of every generated tied arch (design/archgen.py), property-based over random inputs.

Checked on every design: moment continuity at joints (eq. 66, signed), the force polygon closes
with the deviator along its alpha (eqs. 65, 70-71), the static invariants H and P of eq. 96 are
constant per section, tangents are continuous (eq. 72), the moment equals minus the cable force
times the distance to the cable line (each cable line is the line of thrust and passes through
the ideal inflexions of its elastica), the rod's internal force vector is the cable force,
and each deviator joins its rod node and cable node and carries the polygon's force.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from bendact_cli.design.archgen import (ArchParameters, ArchProblem, Scale, check_geometry,
                                        design_to_document, generate_arch, scale_design,
                                        solve_self_stress)
from bendact_cli.errors import ConvergenceError, DesignError
from bendact_cli.mechanics import elastica as el

DEG = np.pi / 180
EI0 = 1 / np.pi**2
K0 = np.sin(20 * DEG)
TOL = 1e-10          # identities in double precision, relative to the force / length scale


def table12():
    return ArchParameters(phi=np.array([-15, -7.5, -7.5, -15]) * DEG,
                          alpha=np.array([-70, -95, 275, -60]) * DEG,
                          theta_prev=np.array([30, 10, -2.5, -15]) * DEG, k0=K0, EI=np.full(5, EI0))


def check_invariants(d):
    n = d.n_sections
    F = float(np.max(d.T))
    L = d.rod_length
    sm = d.samples
    sec = sm["section"]
    # moment continuity (signed) at every joint
    assert np.allclose(d.moment_left, d.moment_right, atol=TOL * F * L)
    # ends are inflexions on the chord; cable ends are the rod ends
    first, last = sec == 0, sec == n - 1
    assert abs(sm["M"][first][0]) < TOL * F * L and abs(sm["M"][last][-1]) < TOL * F * L
    assert np.allclose(d.rod_nodes[:, [0, -1]], d.cable_nodes[:, [0, -1]], atol=TOL * L)
    assert np.allclose(d.rod_nodes[1, [0, -1]], 0, atol=TOL * L)
    assert d.rod_nodes[0, -1] == pytest.approx(d.span, rel=1e-12)
    # force polygon closes with the deviator force along alpha
    dirs = np.stack([np.cos(d.cable_angle), np.sin(d.cable_angle)])
    ang = d.cable_angle[:-1] + d.alpha
    u = np.stack([np.cos(ang), np.sin(ang)])
    D = d.T[:-1] * dirs[:, :-1] - d.T[1:] * dirs[:, 1:]
    assert np.allclose(D, d.Q * u, atol=TOL * F)
    assert np.allclose(d.alpha + d.beta + d.phi, np.pi, atol=1e-14)               # eq. 65
    assert np.allclose(d.T[:-1] * np.sin(d.alpha), d.T[1:] * np.sin(d.beta), atol=TOL * F)   # eq. 71a
    # moment equilibrium in critical lengths (eq. 69)
    lhs = (d.T[:-1] * d.critical_length[:-1]) ** 2 * (d.k[:-1] ** 2 - np.sin(d.theta_prev / 2) ** 2)
    rhs = (d.T[1:] * d.critical_length[1:]) ** 2 * (d.k[1:] ** 2 - np.sin(d.theta_next / 2) ** 2)
    assert np.allclose(lhs, rhs, atol=TOL * (F * L) ** 2)
    # tangent compatibility at joints, eq. 72 and continuity of the sampled tangent
    assert np.allclose(d.theta_next, d.theta_prev + d.phi, atol=1e-14)
    for i in range(n - 1):
        t_end = sm["theta"][sec == i][-1]
        t_start = sm["theta"][sec == i + 1][0]
        assert math.remainder(t_end - t_start, 2 * np.pi) == pytest.approx(0, abs=1e-10)
        # the node angles are the rod-cable angles of the placed geometry
        assert math.remainder(t_end - d.cable_angle[i] - d.theta_prev[i], 2 * np.pi) == pytest.approx(0, abs=1e-10)
        assert math.remainder(t_start - d.cable_angle[i + 1] - d.theta_next[i], 2 * np.pi) == pytest.approx(0, abs=1e-10)
    for i in range(n):
        m = sec == i
        x, y, N, V, M = (sm[key][m] for key in ("x", "y", "N", "V", "M"))
        # eq. 96: H = M^2/(2EI) + N and P = sqrt(N^2 + V^2) constant along each section
        H, P = el.static_invariants(N, V, M, d.EI[i])
        assert np.ptp(H) < TOL * F and np.ptp(P) < TOL * F
        assert P[0] == pytest.approx(d.T[i], rel=1e-12)
        assert H[0] == pytest.approx(d.T[i] * (2 * d.k[i] ** 2 - 1), rel=1e-10, abs=TOL * F)
        # internal force vector = compression T_i along the cable direction
        t = np.stack([np.cos(sm["theta"][m]), np.sin(sm["theta"][m])])
        nrm = np.stack([-t[1], t[0]])
        force = N * t + V * nrm
        assert np.allclose(force, -d.T[i] * dirs[:, i:i + 1], atol=TOL * F)
        # cable line i (through cable nodes i, i+1) is the line of thrust: M = -T * distance
        c0 = d.cable_nodes[:, i]
        dist = (x - c0[0]) * (-dirs[1, i]) + (y - c0[1]) * dirs[0, i]
        assert np.allclose(M, -d.T[i] * dist, atol=TOL * F * L)
        # ... and passes through the ideal inflexions of the elastica
        for om in (-np.pi / 2, np.pi / 2):
            xl, yl = el.coordinates(np.array([om, d.omega_start[i]]), d.k[i], d.critical_length[i])
            c, s_ = np.cos(d.cable_angle[i]), np.sin(d.cable_angle[i])
            rel = np.array([xl[0] - xl[1], yl[0] - yl[1]])
            p = d.rod_nodes[:, i] + np.array([c * rel[0] - s_ * rel[1], s_ * rel[0] + c * rel[1]])
            dp = (p[0] - c0[0]) * (-dirs[1, i]) + (p[1] - c0[1]) * dirs[0, i]
            assert abs(dp) < TOL * L
        # section lengths and positions
        # (chords of sampled points never exceed the arc; round-off of coordinates of size ~L allowed)
        assert np.sum(np.hypot(np.diff(x), np.diff(y))) <= d.section_length[i] * (1 + 1e-12) + 1e-12 * L
    # deviators: from rod node to cable node, along the polygon's force, carrying |Q|
    vec = d.cable_nodes[:, 1:-1] - d.rod_nodes[:, 1:-1]
    assert np.allclose(np.hypot(*vec), d.deviator_length, rtol=1e-12)
    cross = vec[0] * D[1] - vec[1] * D[0]
    assert np.allclose(cross, 0, atol=TOL * F * L)
    assert np.allclose(np.abs(d.deviator_force), np.abs(d.Q), rtol=1e-10)


def test_table12_design_invariants():
    check_invariants(generate_arch(table12()))


def test_table12_geometry_is_an_arch_over_its_cables():
    d = generate_arch(table12())
    assert d.rise > 0 and d.cable_sag > 0
    assert np.all(d.rod_nodes[1, 1:-1] > d.cable_nodes[1, 1:-1])
    assert np.all(d.deviator_force < 0)          # struts (compression)
    assert np.all(np.diff(d.cable_angle) > 0)    # phi < 0: cables turn counter-clockwise
    assert not np.any(d.wrapped)
    assert d.rise_to_span == pytest.approx(d.rise / d.span)


def test_sense_reversal_wraps_or_errors():
    """Step 4: theta at the start of a section must exceed theta at its end, else 2 pi is added.
    The wrapped closed form is self-consistent, but this one's rod dips below the chord and
    crosses its cable (issue 9, defect a): refused; ``sense_reversal: error`` refuses it earlier."""
    p = ArchParameters(phi=[-5 * DEG, -5 * DEG], alpha=[-80 * DEG, -90 * DEG],
                       theta_prev=[20 * DEG, 18 * DEG], k0=K0, EI=[EI0] * 3)   # section 1: 15 -> 18 deg
    d = generate_arch(p, check=False)
    assert d.wrapped.tolist() == [False, True, False]
    assert d.omega_end[1] - d.omega_start[1] > 2 * np.pi - 1.0
    check_invariants(d)
    with pytest.raises(DesignError) as exc:
        generate_arch(p)
    assert exc.value.key == "section[1]"
    assert "wrapped" in exc.value.message and "crosses cable segment 1" in exc.value.message
    with pytest.raises(DesignError) as exc:
        generate_arch(ArchParameters(**{**_fields(p), "sense_reversal": "error"}))
    assert "sense reversal" in exc.value.message


def _fields(p):
    return dict(phi=p.phi, alpha=p.alpha, theta_prev=p.theta_prev, k0=p.k0, EI=p.EI, T0=p.T0)


def test_scaling_by_critical_length_and_EI():
    """Section 4.4 scaling: lc0 -> 4 m and EI0 -> 23.72 kN m^2 gives T0 = pi^2 EI/lc^2 (eq. 64)."""
    d = generate_arch(table12())
    s = scale_design(d, Scale("critical_length", 4.0, "EI", 23.72e3))
    assert s.critical_length[0] == pytest.approx(4.0)
    assert s.EI[0] == pytest.approx(23.72e3)
    assert s.T0 == pytest.approx(np.pi**2 * 23.72e3 / 16.0)
    assert s.span / d.span == pytest.approx(4.0)
    assert s.T[1:] / s.T0 == pytest.approx(d.T[1:] / d.T0)
    check_invariants(s)
    s2 = scale_design(d, Scale("span", 10.0, "T0", 20e3))
    assert s2.span == pytest.approx(10.0) and s2.T0 == pytest.approx(20e3)
    assert s2.EI[0] == pytest.approx(el.stiffness_for_critical_length(20e3, s2.critical_length[0]))  # eq. 63
    check_invariants(s2)


# ---------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("change,key,text", [
    (dict(theta_prev=np.array([45, 10, -2.5, -15]) * DEG), "theta_prev[0]", "no real elastica"),
    (dict(alpha=np.array([-165, -95, 275, -60]) * DEG), "alpha[0]", "sin(beta) = 0"),
    (dict(phi=np.array([0, -7.5, -7.5, -15]) * DEG), "phi[0]", "parallel"),
    (dict(EI=np.array([EI0, -1, EI0, EI0, EI0])), "EI[1]", "> 0"),
    (dict(T0=0.0), "T0", "> 0"),
    (dict(k0=1.2), "k0", "(0, 1)"),
    (dict(alpha=np.array([10, -95, 275, -60]) * DEG), "alpha[0]", "non-positive cable force"),
    (dict(phi=[-15 * DEG], alpha=[-70 * DEG], theta_prev=[30 * DEG], EI=[EI0]), "n_sections", "at least 2"),
    (dict(theta_prev=np.array([30, 10, -2.5]) * DEG), "theta_prev", "expected 4"),
])
def test_bad_direct_input_names_the_variable(change, key, text):
    with pytest.raises(DesignError) as exc:
        generate_arch(ArchParameters(**{**_fields(table12()), **change}))
    assert exc.value.key == key
    assert text in exc.value.message


def test_under_and_over_determined_constraint_sets_are_named():
    base = dict(phi=np.array([-15, -7.5]) * DEG, alpha=[105 * DEG], theta_prev=[np.nan], k0=K0, EI=[EI0])
    with pytest.raises(DesignError) as exc:           # EI1 and theta01 unknown, one equation
        generate_arch(ArchProblem(4, "even", {**base, "EI": [EI0, np.nan]},
                                  constraints=(("equal_section_lengths", None),)))
    assert "under-determined" in exc.value.message and "EI[1]" in exc.value.message
    assert "theta_prev[0]" in exc.value.message
    with pytest.raises(DesignError) as exc:           # theta01 prescribed, still two equations
        generate_arch(ArchProblem(4, "even", {**base, "theta_prev": [30 * DEG]},
                                  constraints=(("equal_stiffness", None), ("equal_section_lengths", None))))
    assert "over-determined" in exc.value.message and "equal_section_lengths" in exc.value.message
    with pytest.raises(DesignError) as exc:
        generate_arch(ArchProblem(4, "even", base, constraints=(("equal_stiffness", None),
                                                                ("perpendicular_deviators", None))))
    assert "either alpha or theta_prev" in exc.value.message
    with pytest.raises(DesignError) as exc:
        generate_arch(ArchProblem(4, "even", base, constraints=(("nonsense", None),)))
    assert "unknown constraint" in exc.value.message
    with pytest.raises(DesignError) as exc:
        generate_arch(ArchProblem(5, "even", base))
    assert exc.value.key == "n_sections"


def test_no_root_in_bracket_and_failed_root_finding():
    base = dict(phi=np.array([-15, -7.5]) * DEG, alpha=[105 * DEG], theta_prev=[np.nan], k0=K0, EI=[EI0])
    cons = (("equal_stiffness", None), ("equal_section_lengths", None))
    with pytest.raises(DesignError) as exc:
        generate_arch(ArchProblem(4, "even", base, constraints=cons,
                                  brackets={"theta_prev[0]": (20 * DEG, 30 * DEG)}))
    assert "no root" in exc.value.message and "theta_prev[0]" in exc.value.message
    # a rise-to-span target far beyond what these angles can give: the root finder fails (exit 3)
    with pytest.raises((ConvergenceError, DesignError)) as exc:
        generate_arch(ArchProblem(4, "even", {**base}, constraints=(("equal_stiffness", None),
                                                                    ("rise_to_span", 3.0))))
    assert exc.value.exit_code in (2, 3)


def test_constrained_rise_to_span_and_span():
    """Prescribed rise-to-span (solve theta01) and prescribed span after scaling (solve EI1)."""
    base = dict(phi=np.array([-15, -7.5]) * DEG, alpha=[105 * DEG], theta_prev=[np.nan], k0=K0, EI=[EI0])
    d = generate_arch(ArchProblem(4, "even", base, constraints=(("equal_stiffness", None),
                                                                ("rise_to_span", 0.12))))
    assert d.rise_to_span == pytest.approx(0.12, rel=1e-12)
    check_invariants(d)
    d2 = generate_arch(ArchProblem(4, "even", {**base, "theta_prev": [30 * DEG], "EI": [EI0, np.nan]},
                                   constraints=(("span", 3.0),), length_factor=4.0))
    assert d2.span * 4.0 == pytest.approx(3.0, rel=1e-12)
    check_invariants(d2)


# ---------------------------------------------------------------------------------------------
# Property-based: random valid direct-method inputs
# ---------------------------------------------------------------------------------------------

@st.composite
def direct_inputs(draw, n_max=6):
    n = draw(st.integers(2, n_max))
    theta0 = draw(st.floats(15, 70)) * DEG
    k = math.sin(theta0 / 2)
    EI = np.array([draw(st.floats(0.5, 2.0)) for _ in range(n)]) * EI0
    T = 1.0
    th_start = theta0
    phi, alpha, theta_prev = [], [], []
    for i in range(1, n):
        lo = -2 * math.asin(k)
        frac = draw(st.floats(0.1, 0.9))
        tp = th_start - frac * (th_start - lo)            # inside the elastica and no sense reversal
        ph = -draw(st.floats(2, 20)) * DEG
        al = tp - np.pi / 2 + draw(st.floats(-20, 20)) * DEG
        be = np.pi - al - ph
        T_next = T * math.sin(al) / math.sin(be)
        tn = tp + ph
        assume(T_next > 0.2)                               # a cable cannot push (DesignError otherwise)
        k2 = math.sin(tn / 2) ** 2 + T * EI[i - 1] / (T_next * EI[i]) * (k * k - math.sin(tp / 2) ** 2)
        assume(k2 < 0.9)
        phi.append(ph), alpha.append(al), theta_prev.append(tp)
        k, T, th_start = math.sqrt(k2), T_next, tn
    return ArchParameters(phi=phi, alpha=alpha, theta_prev=theta_prev, k0=math.sin(theta0 / 2), EI=EI)


@given(direct_inputs())
@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_random_direct_designs_satisfy_all_invariants(params):
    # the closed form is self-consistent whether or not the drawn geometry can exist (check=False);
    # drawability is tested in test_random_designs_accepted_or_refused_agree_with_an_independent_check
    d = generate_arch(params, points_per_segment=21, check=False)
    check_invariants(d)
    ss = solve_self_stress(params)
    # eq. 68 with the computed k (independent restatement)
    lhs = d.T[:-1] * d.EI[:-1] * (d.k[:-1] ** 2 - np.sin(d.theta_prev / 2) ** 2)
    rhs = d.T[1:] * d.EI[1:] * (d.k[1:] ** 2 - np.sin(d.theta_next / 2) ** 2)
    assert np.allclose(lhs, rhs, atol=1e-14)
    assert np.allclose(ss.k, d.k)


@given(n_half=st.integers(1, 3), odd=st.booleans(), data=st.data())
@settings(max_examples=30, deadline=None)
def test_random_symmetric_designs_are_mirror_symmetric(n_half, odd, data):
    n = 2 * n_half + (1 if odd else 0)
    if n < 2 or (odd and n < 3):
        n = 3 if odd else 2
    sym = "odd" if odd else "even"
    h = (n - 1) // 2 if odd else n // 2
    n_nodes = h if odd else h - 1
    theta0 = data.draw(st.floats(25, 60)) * DEG
    # monotone decreasing node angles; the mid-node angle -phi/2 (eq. 75b) may still reverse the sense
    # of the middle sections: such designs are refused (checked against the second method below)
    fr = sorted(data.draw(st.lists(st.floats(0.15, 0.85), min_size=n_nodes, max_size=n_nodes)), reverse=True)
    theta_prev = [theta0 * (2 * f - 1) * 0.6 + theta0 * 0.2 for f in fr]
    phi = [-data.draw(st.floats(2, 12)) * DEG for _ in range(h)]
    prob = ArchProblem(n, sym, dict(phi=phi, theta_prev=theta_prev, k0=math.sin(theta0 / 2), EI=[EI0]),
                       constraints=(("perpendicular_deviators", None),))
    d = generate_arch(prob, points_per_segment=15, check=False)
    check_invariants(d)
    assert np.allclose(d.k, d.k[::-1], atol=1e-12)
    assert np.allclose(d.rod_nodes[0], d.span - d.rod_nodes[0][::-1], atol=1e-10 * d.span)
    assert np.allclose(d.rod_nodes[1], d.rod_nodes[1][::-1], atol=1e-10 * d.span)
    assert np.allclose(d.cable_nodes[1], d.cable_nodes[1][::-1], atol=1e-10 * d.span)
    _accepted_or_refused_agree(prob)


def test_smallest_structures_n2_direct_and_symmetric():
    """n = 2 (one deviator): the symmetric case needs only phi_1 (alpha_1, theta^0_1 from eqs. 74c, 75b)."""
    d = generate_arch(ArchProblem(2, "even", dict(phi=[-10 * DEG], alpha=[], theta_prev=[], k0=K0, EI=[EI0])))
    check_invariants(d)
    assert d.alpha[0] == pytest.approx((np.pi + 10 * DEG) / 2)
    assert d.theta_prev[0] == pytest.approx(5 * DEG)
    assert d.k[1] == pytest.approx(d.k[0], abs=1e-14)
    assert d.rod_nodes[0, 1] == pytest.approx(d.span / 2, rel=1e-12)
    p = ArchParameters(phi=[-12 * DEG], alpha=[-85 * DEG], theta_prev=[15 * DEG], k0=K0, EI=[EI0, 2 * EI0])
    check_invariants(generate_arch(p))


@pytest.mark.parametrize("constraint", ["equal_section_lengths", "equal_projected_spacing"])
def test_unsymmetric_constrained_problem_two_unknowns(constraint):
    """A non-symmetric n = 3 problem with two unknown node angles and two equations (hybr)."""
    prob = ArchProblem(3, "none", dict(phi=[-10 * DEG, -10 * DEG], alpha=[-80 * DEG, -100 * DEG],
                                       theta_prev=[np.nan, np.nan], k0=np.sin(25 * DEG), EI=[EI0]),
                       constraints=((constraint, None),))
    d = generate_arch(prob)
    assert d.solver["max_residual"] < 1e-12
    values = d.section_length if constraint == "equal_section_lengths" else np.diff(d.rod_nodes[0])
    assert np.ptp(values) < 1e-12 * values[0]
    check_invariants(d)


def test_parameter_count_report_balances_tables_11_14_17():
    """free parameters (4n-1, 2n, 2n+1) = prescribed + explicit + implicit constraint equations."""
    d = generate_arch(ArchProblem(4, "even", dict(phi=np.array([-15, -7.5]) * DEG, alpha=[105 * DEG],
                                                  theta_prev=[np.nan], k0=K0, EI=[EI0]),
                                  constraints=(("equal_stiffness", None), ("equal_section_lengths", None))))
    c = d.solver["count"]
    assert c["table"] == "Table 14" and c["free_parameters"] == 8 and c["balanced"]
    assert c["unknowns"] == ["theta_prev[0]"] and c["n_prescribed"] == 6
    d = generate_arch(ArchProblem(5, "odd", dict(phi=np.array([-15, -7.5]) * DEG, alpha=np.array([-60, -80]) * DEG,
                                                 k0=K0, EI=[EI0, np.nan, np.nan]),
                                  constraints=(("perpendicular_deviators", None), ("equal_projected_spacing", None))))
    c = d.solver["count"]
    assert c["table"] == "Table 17" and c["free_parameters"] == 11 and c["balanced"]
    d = generate_arch(ArchProblem(5, "none", dict(phi=table12().phi, alpha=table12().alpha,
                                                  theta_prev=table12().theta_prev, k0=K0, EI=[EI0])))
    c = d.solver["count"]
    assert c["table"] == "Table 11" and c["free_parameters"] == 4 * 5 - 1 and c["balanced"]


def test_span_constraint_with_unknown_stiffness_uses_the_current_critical_length():
    """{span: L} with scaling by lc_0: the factor follows lc_0 of each iterate (EI_0 unknown here)."""
    base = dict(phi=np.array([-15, -7.5]) * DEG, alpha=[105 * DEG], theta_prev=[30 * DEG], k0=K0,
                EI=[np.nan, EI0])
    d = generate_arch(ArchProblem(4, "even", base, constraints=(("span", 3.0),), scale_critical_length=2.0,
                                  guesses={"EI[0]": EI0}))
    s = scale_design(d, Scale("critical_length", 2.0))
    assert s.span == pytest.approx(3.0, rel=1e-12)
    check_invariants(d)


def test_rise_is_exact_not_sampled():
    """The rise is the crown of the middle section (n = 5): equal to a 20001-point sampling's maximum,
    independent of the sampling, so rise-to-span targets are met to machine precision."""
    prob = ArchProblem(5, "odd", dict(phi=np.array([-15, -7.5]) * DEG, alpha=np.array([-60, -80]) * DEG,
                                      k0=K0, EI=[EI0, 0.4, 0.5]), constraints=(("perpendicular_deviators", None),))
    coarse = generate_arch(prob, points_per_segment=2)
    fine = generate_arch(prob, points_per_segment=20001)
    assert coarse.rise == pytest.approx(fine.rise, rel=1e-14)
    assert fine.rise == pytest.approx(np.max(fine.samples["y"]), rel=1e-9)
    assert coarse.rise > np.max(coarse.rod_nodes[1]) * (1 + 1e-6)
    target = dict(prob.values, EI=[EI0, np.nan, 0.5])
    d = generate_arch(ArchProblem(5, "odd", target, constraints=(("perpendicular_deviators", None),
                                                                 ("rise_to_span", 0.075))))
    assert d.rise_to_span == pytest.approx(0.075, rel=1e-12)
    check_invariants(d)


def test_constrained_root_with_an_impossible_geometry_is_refused():
    """rise/span = 0.08 of the n = 5 arch above is reached only with EI1 ~ 0.011, where cable
    segments 1 and 3 run backwards (EI1 >= 0.05 gives f/a <= 0.0787 and a possible design): the
    root is found (residual < 1e-12) but refused with exit 2; so is the root brentq finds in a
    bracket on the wrapped branch of the Table 16 arch (f/a = 0.0201, theta^0_1 in [-30, -5] deg)."""
    vals = dict(phi=np.array([-15, -7.5]) * DEG, alpha=np.array([-60, -80]) * DEG, k0=K0, EI=[EI0, np.nan, 0.5])
    cons = (("perpendicular_deviators", None), ("rise_to_span", 0.08))
    with pytest.raises(DesignError) as exc:
        generate_arch(ArchProblem(5, "odd", vals, constraints=cons))
    assert exc.value.key == "cable[1]" and exc.value.exit_code == 2
    assert "every root found" in exc.value.message and "runs backwards" in exc.value.message
    root = float(exc.value.message.split("EI[1] = ")[1].split(")")[0])
    d = generate_arch(ArchProblem(5, "odd", dict(vals, EI=[EI0, root, 0.5]), constraints=cons[:1]),
                      points_per_segment=801, check=False)
    assert d.rise_to_span == pytest.approx(0.08, rel=1e-5)
    found = independent_defects(design_to_document(d))
    assert found["cable_sense"] == {"cable[1]", "cable[3]"}
    # the bracketed single unknown (brentq) on the wrapped branch
    base = dict(phi=np.array([-15, -7.5]) * DEG, alpha=[105 * DEG], theta_prev=[np.nan], k0=K0, EI=[EI0])
    prob = ArchProblem(4, "even", base, constraints=(("equal_stiffness", None), ("rise_to_span", 0.0201)),
                       brackets={"theta_prev[0]": (-30 * DEG, -5 * DEG)})
    with pytest.raises(DesignError) as exc:
        generate_arch(prob)
    assert exc.value.key == "section[1]" and "the root in the bracket" in exc.value.message
    assert "wrapped" in exc.value.message and "give another bracket" in exc.value.message
    root = float(exc.value.message.split("theta_prev[0] = ")[1].split(")")[0])
    d = generate_arch(ArchProblem(4, "even", dict(base, theta_prev=[root])), points_per_segment=801, check=False)
    assert d.wrapped[1] and d.rise_to_span == pytest.approx(0.0201, rel=1e-5)
    assert "section[1]" in independent_defects(design_to_document(d))["rod_cable_crossing"]
    # the possible branch of the same problem is still found
    ok = generate_arch(ArchProblem(4, "even", base,
                                   constraints=(("equal_stiffness", None), ("rise_to_span", 0.12))))
    assert ok.rise_to_span == pytest.approx(0.12, rel=1e-12) and ok.warnings == ()


# ---------------------------------------------------------------------------------------------
# The drawn geometry (issue 9): impossible designs are refused, checked by a second method
# ---------------------------------------------------------------------------------------------

def _unit(v):
    n = np.hypot(v[0], v[1])
    return v / n if n > 0 else v * 0.0


def _polyline_crossings(px, py, a, b):
    """Crossings of the polyline (px, py) with the segment a-b, by a second method: sign changes
    of the signed distance of the polyline's points to the segment's line, located by linear
    interpolation, kept where they fall on the segment.  Returns [(point index, x, y)]."""
    e = b - a
    f = e[0] * (py - a[1]) - e[1] * (px - a[0])
    side = f > 0
    idx = np.flatnonzero(side[:-1] != side[1:])
    out = []
    for i in idx:
        w = f[i] / (f[i] - f[i + 1]) if f[i] != f[i + 1] else 0.0
        x, y = px[i] + w * (px[i + 1] - px[i]), py[i] + w * (py[i + 1] - py[i])
        u = ((x - a[0]) * e[0] + (y - a[1]) * e[1]) / (e @ e)
        if 0.0 <= u <= 1.0:
            out.append((i, x, y))
    return out


def independent_defects(doc, rel=1e-6):
    """Defects of a written design (the design.json document), found without the engine's check.

    Cable sense and nodal equilibrium from the written cable ends, cable forces, deviator ends and
    deviator axial forces; crossings by sign changes along the written (dense) rod polyline and the
    straight members; the rod above its cables by interpolating the cable under every rod point;
    the rod crossing itself from near-coincident rod points far apart along the rod.
    Returns {kind: set of entity keys} with the engine's kinds and keys."""
    from collections import defaultdict

    from scipy.spatial import cKDTree

    out = defaultdict(set)
    n = doc["n_sections"]
    secs, joints = doc["sections"], doc["joints"]
    T = np.array([s["T"] for s in secs])
    T0 = doc["variables"]["T0"]["value"]
    L = doc["geometry"]["span"] + doc["geometry"]["rod_length"]
    tol = rel * L
    cs = np.array([s["cable_start"] for s in secs], dtype=float)
    ce = np.array([s["cable_end"] for s in secs], dtype=float)
    ang = np.array([s["cable_angle"] for s in secs])
    for i in range(n):
        if (ce[i] - cs[i]) @ np.array([np.cos(ang[i]), np.sin(ang[i])]) < -tol:
            out["cable_sense"].add(f"cable[{i}]")
    for jt in joints:
        i = jt["index"]
        C, R = np.array(jt["cable_node"]), np.array(jt["rod_node"])
        if np.hypot(*(R - C)) <= tol:                       # rod on the cable node: a contact
            out["deviator_length"].add(f"deviator[{i}]")
            continue
        f = T[i - 1] * _unit(cs[i - 1] - C) + T[i] * _unit(ce[i] - C) + jt["deviator_axial_force"] * _unit(R - C)
        if np.hypot(*f) > 1e-6 * T0:
            out["nodal_equilibrium"].add(f"joint[{i}]")
    rp = doc["rod_polyline"]
    px, py, psec = np.array(rp["x"]), np.array(rp["y"]), np.array(rp["section"])
    cn = np.array(doc["cable_nodes"], dtype=float)
    A, B = cn[:, 0], cn[:, -1]
    far = lambda x, y, *pts: all(np.hypot(x - p[0], y - p[1]) > tol for p in pts)  # noqa: E731
    for c in range(n):
        for i, x, y in _polyline_crossings(px, py, cn[:, c], cn[:, c + 1]):
            if far(x, y, A, B):
                out["rod_cable_crossing"].add(f"section[{psec[i]}]")
    Rn = [np.array(j["rod_node"]) for j in joints]
    Cn = [np.array(j["cable_node"]) for j in joints]
    for j in range(n - 1):
        for i, x, y in _polyline_crossings(px, py, Rn[j], Cn[j]):
            if far(x, y, Rn[j]):
                out["deviator_crossing"].add(f"deviator[{j + 1}]")
        for c in range(n):
            for i, x, y in _polyline_crossings(cn[0, c:c + 2], cn[1, c:c + 2], Rn[j], Cn[j]):
                if far(x, y, Cn[j]):
                    out["deviator_crossing"].add(f"deviator[{j + 1}]")
        for k in range(j + 1, n - 1):
            dx, dy = np.array([Rn[k][0], Cn[k][0]]), np.array([Rn[k][1], Cn[k][1]])
            if _polyline_crossings(dx, dy, Rn[j], Cn[j]):
                out["deviator_crossing"].update({f"deviator[{j + 1}]", f"deviator[{k + 1}]"})
    # the rod crossing itself: rod points closer than the sampling step but far apart along the rod
    s = np.array(rp["s"])
    step = float(np.max(np.hypot(np.diff(px), np.diff(py))))
    pairs = cKDTree(np.stack([px, py], axis=1)).query_pairs(step, output_type="ndarray")
    pairs = pairs[np.abs(s[pairs[:, 0]] - s[pairs[:, 1]]) > 5 * step]
    out["rod_self_crossing"].update(f"section[{i}]" for i in np.maximum(psec[pairs[:, 0]], psec[pairs[:, 1]]))
    if not out["rod_self_crossing"]:
        del out["rod_self_crossing"]
    # the rod above its cables: every rod point over the cable's x range lies above the cable there
    if not out and np.all(np.diff(cn[0]) > 0):
        inside = (px > tol) & (px < cn[0, -1] - tol)
        if np.any(py[inside] <= np.interp(px[inside], cn[0], cn[1])):
            out["rod_below_cables"].add("section[0]")
    return dict(out)


def _table12_with(**change):
    base = {k: np.array(v, dtype=float) for k, v in
            dict(phi=[-15, -7.5, -7.5, -15], alpha=[-70, -95, 275, -60], theta_prev=[30, 10, -2.5, -15]).items()}
    for name, (j, value) in change.items():
        base[name][j] = value
    return ArchParameters(**{k: v * DEG for k, v in base.items()}, k0=K0, EI=np.full(5, EI0))


# (a) a wrapped section under the default sense_reversal: wrap whose rod dips below the chord and
#     crosses its cable; (b) a cable angle of the wrong sign (phi_1 = +57.5 deg) reverses two cable
#     segments and the deviators cross; (c) cable segment 1 runs backwards (theta^0_1 = 27.5 deg):
#     the drawn cable leaves 1.9 T0 unbalanced at its nodes.
IMPOSSIBLE = {
    "a_wrapped_section_crosses_its_cable": (dict(theta_prev=(1, -30.0)), "rod_cable_crossing", "section[2]"),
    "b_wrong_cable_angle_reverses_two_cables": (dict(phi=(0, 57.5)), "cable_sense", "cable[1]"),
    "c_cable_segment_runs_backwards": (dict(theta_prev=(0, 27.5)), "cable_sense", "cable[1]"),
}


@pytest.mark.parametrize("case", list(IMPOSSIBLE), ids=list(IMPOSSIBLE))
def test_impossible_drawn_geometry_is_refused(case):
    change, kind, key = IMPOSSIBLE[case]
    params = _table12_with(**change)
    with pytest.raises(DesignError) as exc:
        generate_arch(params)
    assert exc.value.key == key and exc.value.exit_code == 2
    assert "impossible geometry" in exc.value.message and "\n" not in exc.value.one_line()
    # the defect is real: the closed form is consistent (check=False), its drawing is not
    d = generate_arch(params, points_per_segment=801, check=False)
    check_invariants(d)
    found = independent_defects(design_to_document(d))
    assert key in found[kind]
    if case.startswith("a"):
        assert d.wrapped[2] and np.min(d.samples["y"]) < 0 and "wrapped" in exc.value.message
        assert exc.value.message.count("crosses cable segment 2") == 1
    if case.startswith("b"):
        assert found["cable_sense"] == {"cable[1]", "cable[4]"} and found["deviator_crossing"]
    if case.startswith("c"):
        assert found["cable_sense"] == {"cable[1]"}
        assert "1.89 T0 unbalanced" in exc.value.message
        report = check_geometry(d)
        assert report.nodal_residual[:2] * d.T0 == pytest.approx([1.89] * 2, abs=0.01)
        assert report.nodal_residual[:2] * d.T0 == pytest.approx([2 * d.T[1]] * 2, rel=0.02)


def test_shipped_thesis_designs_pass_both_geometry_checks():
    """Tables 12, 13, 16 and the constrained examples (direct inputs of their roots): no defect, no
    warning, cable segments of positive length in their sense, drawn polygon in equilibrium."""
    from bendact_cli.spec.archgen import ArchgenSpec, problem_from_spec
    from bendact_cli.spec.loading import load_spec

    root = __import__("pathlib").Path(__file__).resolve().parents[2]
    for stem in (12, 13, 16, 19, 20, 21):
        spec = load_spec(root / "configs" / f"archgen_table{stem}.yaml", ArchgenSpec)
        problem, scale, _ = problem_from_spec(spec)
        d = generate_arch(problem, points_per_segment=801, scale=scale)
        report = check_geometry(d)
        assert report.ok and not d.warnings, stem
        assert np.all(report.cable_length > 0.01 * d.span) and np.all(report.nodal_residual < 1e-12)
        assert report.loop_area < 0
        assert independent_defects(design_to_document(d)) == {}, stem


@st.composite
def broad_direct_inputs(draw, n_max=6):
    """Direct-method inputs over a wide range (phi of either sign, node angles that may reverse a
    section's sense, deviators far from perpendicular): many draw impossible geometries."""
    n = draw(st.integers(2, n_max))
    theta0 = draw(st.floats(10, 120)) * DEG
    k = math.sin(theta0 / 2)
    EI = np.array([draw(st.floats(0.5, 2.0)) for _ in range(n)]) * EI0
    T = 1.0
    th_start = theta0
    phi, alpha, theta_prev = [], [], []
    for i in range(1, n):
        hi = 2 * math.asin(k)                              # |theta| below the inflexion angle
        tp = hi * draw(st.floats(-0.98, 0.98))             # above th_start: the section wraps
        ph = draw(st.sampled_from([-1.0, -1.0, 1.0])) * draw(st.floats(1, 25)) * DEG
        al = tp - np.pi / 2 + draw(st.floats(-60, 60)) * DEG
        be = np.pi - al - ph
        assume(abs(math.sin(be)) > 1e-3)
        T_next = T * math.sin(al) / math.sin(be)
        tn = tp + ph
        assume(0.1 < T_next < 10)
        k2 = math.sin(tn / 2) ** 2 + T * EI[i - 1] / (T_next * EI[i]) * (k * k - math.sin(tp / 2) ** 2)
        assume(0.001 < k2 < 0.95)
        phi.append(ph), alpha.append(al), theta_prev.append(tp)
        k, T, th_start = math.sqrt(k2), T_next, tn
    return ArchParameters(phi=phi, alpha=alpha, theta_prev=theta_prev, k0=math.sin(theta0 / 2), EI=EI)


@given(broad_direct_inputs())
@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
def test_random_designs_accepted_or_refused_agree_with_an_independent_check(params):
    _accepted_or_refused_agree(params)


@pytest.mark.slow
@given(broad_direct_inputs(n_max=8))
@settings(max_examples=600, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
def test_many_random_designs_accepted_or_refused_agree_with_an_independent_check(params):
    _accepted_or_refused_agree(params)


def _accepted_or_refused_agree(params):
    """Every accepted design passes the independent check of its written design.json; every refused
    design really has the named defect at the named entity (second method)."""
    try:
        d = generate_arch(params, points_per_segment=21, check=False)
    except DesignError:
        assume(False)                       # an input error (no elastica, ...), not a drawing
    dense = generate_arch(params, points_per_segment=601, check=False)
    found = independent_defects(design_to_document(dense))
    try:
        accepted = generate_arch(params, points_per_segment=21)
    except DesignError as exc:
        event(f"refused: {check_geometry(d).defects[0].kind}")
        assert exc.message.startswith("impossible geometry")
        first = check_geometry(d).defects[0]
        assert exc.key == first.key
        assert first.key in found.get(first.kind, set()), (first, found)
        return
    event("accepted" + (" (wrapped)" if np.any(d.wrapped) else ""))
    assert found == {}, found
    assert np.all(np.diff(d.cable_nodes[0]) > 0)          # so the rod-over-cable test above ran
    assert accepted.warnings == () or all("wrapped" in w or "dips" in w for w in accepted.warnings)


def test_warnings_only_for_drawable_designs():
    """The warning branch: a design that passes every geometry check but has a wrapped section gets a
    warning instead of a refusal (no such wrapped design turned up in the random families: every
    wrapped section generated crossed its cable, see the README).  Here the wrapped flag is set on the
    Table 12 design to exercise that branch; a defective design gets no warning, only its defects."""
    from dataclasses import replace

    d = generate_arch(table12(), points_per_segment=5)
    assert d.warnings == () and check_geometry(d).warnings == ()
    flagged = replace(d, wrapped=np.array([False, False, True, False, False]))
    report = check_geometry(flagged)
    assert report.ok and len(report.warnings) == 1 and report.warnings[0].startswith("section 2 is wrapped")
    bad = generate_arch(_table12_with(theta_prev=(1, -30.0)), points_per_segment=5, check=False)
    report = check_geometry(bad)
    assert not report.ok and report.warnings == ()


# ----------------------------------------------------------------------------------------------
# Angle ranges: phi, theta in (-180, 180) deg, alpha in (-360, 360) deg; roots reduced or set aside
# ----------------------------------------------------------------------------------------------

from bendact_cli.design.archgen import ANGLE_RANGES, _direct, angle_range_error  # noqa: E402

_T19 = dict(phi=np.array([-15, -7.5]) * DEG, alpha=[105 * DEG], theta_prev=[np.nan], k0=K0, EI=[EI0])
_RISE = (("equal_stiffness", None), ("rise_to_span", 0.12))


def _joint_kinks(d):
    """(n-1,) [rad] jump of the drawn tangent at each joint, from the written samples (independent of
    the node-angle bookkeeping): end tangent of section i-1 vs start tangent of section i."""
    th = d.samples["theta"].reshape(d.n_sections, -1)
    return np.array([math.remainder(th[i + 1, 0] - th[i, -1], 2 * np.pi) for i in range(d.n_sections - 1)])


def _in_ranges(d):
    ok = all(np.all((a > ANGLE_RANGES[nm][0]) & (a < ANGLE_RANGES[nm][1]))
             for nm, a in (("phi", d.phi), ("alpha", d.alpha), ("theta_prev", d.theta_prev),
                           ("theta_next", d.theta_next)))
    return ok and angle_range_error(d.params) is None


def test_reported_root_at_minus_1816_deg_is_set_aside_with_exit_2_naming_the_unknown():
    """The reported case: Table 19 with rise/span 0.12 from the guess theta^0_1 = -20 deg converged to
    theta^0_1 = -1816.27 deg (= 343.73 deg + 4 pi m), which passed the geometry check.  It is not the
    -20 deg region: sin(theta/2) changes sign under 2 pi, so its drawn rod kinks by 2 |phi_1| = 30 deg at
    joints 1 and 3.  Now it is set aside; no root in range from those starts -> exit 2 naming theta_prev[0]."""
    prob = ArchProblem(4, "even", _T19, constraints=_RISE, guesses={"theta_prev[0]": -20 * DEG})
    with pytest.raises(DesignError) as exc:
        generate_arch(prob)
    assert exc.value.key == "theta_prev[0]" and exc.value.exit_code == 2
    assert "outside" in exc.value.message and "343.726 deg" in exc.value.message
    # the root set aside (unchecked design): the constraint holds but the rod kinks at the joints
    bad = generate_arch(prob, check=False)
    assert bad.rise_to_span == pytest.approx(0.12, rel=1e-12)
    assert math.degrees(bad.theta_prev[0]) == pytest.approx(343.726, abs=1e-3)
    assert np.degrees(np.abs(_joint_kinks(bad))) == pytest.approx([30, 0, 30], abs=1e-9)
    kinks = [df for df in check_geometry(bad).defects if df.kind == "rod_kink"]
    assert [df.key for df in kinks] == ["joint[1]", "joint[3]"] and "kinks by 30 deg" in kinks[0].message
    # the root in range, from a guess near it: continuous tangents, angles in range
    ok = generate_arch(ArchProblem(4, "even", _T19, constraints=_RISE, guesses={"theta_prev[0]": 30 * DEG}))
    assert math.degrees(ok.theta_prev[0]) == pytest.approx(32.5449, abs=1e-4)
    assert _in_ranges(ok) and np.max(np.abs(_joint_kinks(ok))) < 1e-12


def _same_design(a, b, tol=1e-9):
    scale = a.span + a.rod_length
    for name in ("rod_nodes", "cable_nodes", "deviator_length"):
        assert np.allclose(getattr(a, name), getattr(b, name), rtol=0, atol=tol * scale), name
    for name in ("T", "Q", "k", "deviator_force", "moment_left", "moment_right", "section_length"):
        assert np.allclose(getattr(a, name), getattr(b, name), rtol=0, atol=tol), name
    for name in ("x", "y"):
        assert np.allclose(a.samples[name], b.samples[name], rtol=0, atol=tol * scale), name
    for name in ("N", "V", "M"):
        assert np.allclose(a.samples[name], b.samples[name], rtol=0, atol=tol * a.T0 * scale), name


@pytest.mark.parametrize("name,j,shift", [("theta_prev", 1, 4), ("theta_prev", 3, -8), ("phi", 0, 4),
                                          ("phi", 2, -4), ("alpha", 1, 2), ("alpha", 3, -2), ("alpha", 0, 6),
                                          ("alpha", 2, -4)])
def test_reduced_angles_give_the_identical_design(name, j, shift):
    """alpha + 2 pi m and phi, theta + 4 pi m give the same geometry and forces (Table 12): the
    reduction of the solver changes nothing but the reported angle; generate_arch refuses the unreduced."""
    p = table12()
    arr = getattr(p, name).copy()
    arr[j] += shift * np.pi
    shifted = ArchParameters(**{**_kw(p), name: arr})
    _same_design(_direct(p, 41), _direct(shifted, 41))
    lo, hi = ANGLE_RANGES[name]
    if lo < arr[j] < hi:                     # alpha one turn away (e.g. Table 12's 275 deg) is accepted
        _same_design(generate_arch(p, 41), generate_arch(shifted, 41))
        return
    with pytest.raises(DesignError) as exc:
        generate_arch(shifted)
    assert exc.value.key == f"{name}[{j}]" and "outside its physical range" in exc.value.message


@pytest.mark.parametrize("name,j", [("theta_prev", 1), ("phi", 2)])
def test_a_2pi_shift_of_theta_or_phi_is_another_design(name, j):
    """theta (or phi, which shifts theta^i_i) + 2 pi flips sin(theta/2): not the same design — the
    drawn tangent jumps at the joint — so such a root cannot be reduced to the range, only set aside."""
    p = table12()
    arr = getattr(p, name).copy()
    arr[j] += 2 * np.pi
    try:
        d = _direct(ArchParameters(**{**_kw(p), name: arr}), 41)
    except DesignError:
        return                               # no elastica at all on that branch: also not the design
    assert np.max(np.abs(_joint_kinks(d))) > 1e-3
    assert np.max(np.abs(_joint_kinks(_direct(p, 41)))) < 1e-12


def _kw(p):
    return dict(phi=p.phi, alpha=p.alpha, theta_prev=p.theta_prev, k0=p.k0, EI=p.EI, T0=p.T0)


_FAMILY = {
    # Table 19 with a rise/span target (theta^0_1 unknown)
    "theta": (dict(_T19), "theta_prev[0]", (-40, 40)),
    # Table 19 with alpha_1 unknown, theta^0_1 = 33.6 deg, equal section lengths (root ~ 107 deg)
    "alpha": (dict(_T19, alpha=[np.nan], theta_prev=[33.6 * DEG]), "alpha[0]", (-180, 180)),
    # Table 19 with phi_2 unknown
    "phi": (dict(_T19, phi=[-15 * DEG, np.nan], theta_prev=[30 * DEG]), "phi[1]", (-30, 0)),
}


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_constrained_roots_from_random_guesses_have_their_angles_in_range(data):
    """A family of constrained problems (unknown theta, alpha or phi; rise/span 0.09-0.14; n = 4 even
    symmetry) from random guesses up to two turns away: every returned root has every angle in its
    range and a continuous drawn tangent (independent check), and meets its constraint; otherwise
    the outcome is exit 2 (nothing in range found) or exit 3 (no convergence), never a traceback."""
    which = data.draw(st.sampled_from(sorted(_FAMILY)))
    vals, unk, (lo, hi) = _FAMILY[which]
    # the theta family has roots in range only near rise/span 0.12 (from guesses in (-40, 40) deg)
    f = data.draw(st.floats(0.118, 0.122) if which == "theta" else st.floats(0.09, 0.14))
    # whole turns away: 4 pi m gives the same design (reduced), an odd 2 pi another branch (set aside)
    guess = data.draw(st.floats(lo, hi)) * DEG + 2 * np.pi * data.draw(st.sampled_from([0, 0, 2, -2, -1, 1, 4]))
    target = ("equal_section_lengths", None) if which == "alpha" else ("rise_to_span", f)
    prob = ArchProblem(4, "even", vals, constraints=(("equal_stiffness", None), target), guesses={unk: guess})
    try:
        d = generate_arch(prob, points_per_segment=21)
    except (DesignError, ConvergenceError) as exc:
        event(f"{which}: {type(exc).__name__}")
        assert exc.exit_code in (2, 3)
        return
    event(f"{which}: root")
    assert _in_ranges(d), (which, f, guess, d.solver["solution"])
    assert np.max(np.abs(_joint_kinks(d))) < 1e-10
    assert d.solver["max_residual"] < 1e-9
    if which != "alpha":
        assert d.rise_to_span == pytest.approx(f, rel=1e-9)
    for zi in d.solver.get("impossible_roots", []):       # set aside: out of range or undrawable
        assert set(zi) == {unk}


def test_a_root_found_turns_away_is_reduced_to_the_identical_design_in_range():
    """Guesses 2 and 4 turns away from the in-range root (theta, alpha) converge to theta + 4 pi m or
    alpha + 2 pi m: reported reduced, and the design is the one found from the near guess."""
    near = generate_arch(ArchProblem(4, "even", _T19, constraints=_RISE, guesses={"theta_prev[0]": 30 * DEG}))
    for m in (-2, 2, 4):
        far = generate_arch(ArchProblem(4, "even", _T19, constraints=_RISE,
                                        guesses={"theta_prev[0]": 30 * DEG + 2 * m * np.pi}))
        assert far.theta_prev[0] == pytest.approx(near.theta_prev[0], abs=1e-10)
        _same_design(near, far)
    vals = dict(_T19, alpha=[np.nan], theta_prev=[33.6 * DEG])
    cons = (("equal_stiffness", None), ("equal_section_lengths", None))
    near = generate_arch(ArchProblem(4, "even", vals, constraints=cons, guesses={"alpha[0]": 105 * DEG}))
    assert math.degrees(near.alpha[0]) == pytest.approx(107.0464, abs=1e-4)
    for m in (-1, 1, 3):
        far = generate_arch(ArchProblem(4, "even", vals, constraints=cons,
                                        guesses={"alpha[0]": 105 * DEG + 2 * m * np.pi}))
        assert -np.pi < far.alpha[0] <= np.pi
        assert far.alpha[0] == pytest.approx(near.alpha[0], abs=1e-10)
        _same_design(near, far)


def test_perpendicular_alpha_given_out_of_the_half_turn_gives_theta_in_range():
    """Eq. 73 with alpha given one turn away (Table 21: -60 deg as 300 deg): theta^0_1 is reduced to
    (-180, 180] deg and the design is Table 21's (before: theta = 390 deg, a kinked rod)."""
    vals = dict(phi=np.array([-15, -7.5]) * DEG, alpha=np.array([-60, -80]) * DEG, k0=K0, EI=[EI0, 0.44365, 0.50225])
    ref = generate_arch(ArchProblem(5, "odd", vals, constraints=(("perpendicular_deviators", None),)))
    turned = generate_arch(ArchProblem(5, "odd", dict(vals, alpha=np.array([300, -80]) * DEG),
                                       constraints=(("perpendicular_deviators", None),)))
    assert math.degrees(turned.theta_prev[0]) == pytest.approx(30)
    assert _in_ranges(turned) and np.max(np.abs(_joint_kinks(turned))) < 1e-12
    _same_design(ref, turned)


def test_bracketed_root_is_reduced_or_refused_when_out_of_range():
    """brentq (library brackets; the spec refuses brackets out of range): a bracket two turns away
    gives Table 19's rise/span-0.12 root reduced (32.545 deg), one around the 343.7 deg branch exit 2."""
    cons = _RISE
    d = generate_arch(ArchProblem(4, "even", _T19, constraints=cons,
                                  brackets={"theta_prev[0]": (30 * DEG + 4 * np.pi, 35 * DEG + 4 * np.pi)}))
    assert d.solver["method"] == "brentq" and math.degrees(d.theta_prev[0]) == pytest.approx(32.5449, abs=1e-4)
    with pytest.raises(DesignError) as exc:
        generate_arch(ArchProblem(4, "even", _T19, constraints=cons,
                                  brackets={"theta_prev[0]": (330 * DEG, 350 * DEG)}))
    assert exc.value.key == "theta_prev[0]" and "the root in the bracket" in exc.value.message
    assert "343.726 deg lies outside" in exc.value.message


def test_computed_theta_next_out_of_range_is_refused():
    """theta^1_1 = theta^0_1 + phi_1 = -170 - 20 = -190 deg (theta0 = 175 deg allows |theta^0_1| = 170):
    refused naming theta_prev[0]; -170 + 15 = -155 deg is in range and passes the range check."""
    kw = dict(alpha=[-100 * DEG], theta_prev=[-170 * DEG], k0=math.sin(87.5 * DEG), EI=[EI0, EI0])
    with pytest.raises(DesignError) as exc:
        generate_arch(ArchParameters(phi=[-20 * DEG], **kw))
    assert exc.value.key == "theta_prev[0]" and "eq. 72" in exc.value.message and "-190 deg" in exc.value.message
    assert angle_range_error(ArchParameters(phi=[15 * DEG], **kw)) is None
