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
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from bendact_cli.design.archgen import (ArchParameters, ArchProblem, Scale, generate_arch,
                                        scale_design, solve_self_stress)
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
    """Step 4: theta at the start of a section must exceed theta at its end, else 2 pi is added."""
    p = ArchParameters(phi=[-5 * DEG, -5 * DEG], alpha=[-80 * DEG, -90 * DEG],
                       theta_prev=[20 * DEG, 18 * DEG], k0=K0, EI=[EI0] * 3)   # section 1: 15 -> 18 deg
    d = generate_arch(p)
    assert d.wrapped.tolist() == [False, True, False]
    assert d.omega_end[1] - d.omega_start[1] > 2 * np.pi - 1.0
    check_invariants(d)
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
    d = generate_arch(params, points_per_segment=21)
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
    # monotone decreasing node angles keep every section free of sense reversal
    fr = sorted(data.draw(st.lists(st.floats(0.15, 0.85), min_size=n_nodes, max_size=n_nodes)), reverse=True)
    theta_prev = [theta0 * (2 * f - 1) * 0.6 + theta0 * 0.2 for f in fr]
    phi = [-data.draw(st.floats(2, 12)) * DEG for _ in range(h)]
    prob = ArchProblem(n, sym, dict(phi=phi, theta_prev=theta_prev, k0=math.sin(theta0 / 2), EI=[EI0]),
                       constraints=(("perpendicular_deviators", None),))
    d = generate_arch(prob, points_per_segment=15)
    check_invariants(d)
    assert np.allclose(d.k, d.k[::-1], atol=1e-12)
    assert np.allclose(d.rod_nodes[0], d.span - d.rod_nodes[0][::-1], atol=1e-10 * d.span)
    assert np.allclose(d.rod_nodes[1], d.rod_nodes[1][::-1], atol=1e-10 * d.span)
    assert np.allclose(d.cable_nodes[1], d.cable_nodes[1][::-1], atol=1e-10 * d.span)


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
                                                                 ("rise_to_span", 0.08))))
    assert d.rise_to_span == pytest.approx(0.08, rel=1e-12)
    check_invariants(d)
