"""Limit points and bifurcations on load-controlled paths (issue 9): the load stepping must stop at
the first critical point, name its kind and load factor, and never report a state beyond it.

References, independent of the monitor:
* von Mises two-bar truss: closed-form limit load (engineering strain, N = EA (L - L0)/L0):
  P(y) = 2 EA y (1/L - 1/L0), dP/dy = 0 at L* = (a² L0)^(1/3); steep trusses buckle sideways first,
  at the root of the lateral stiffness K_xx(y) = 2 [EA/L0 (a/L)² + N/L (y/L)²] (closed form + root).
* Euler column: π² EI / (K L)² for pinned, clamped, clamped-pinned ends and the cantilever, the
  mesh sequence converging as O(h²) (Richardson extrapolation of two meshes).
* Shallow circular arches under a crown load: the maximum of the load along a displacement-
  controlled path of the crown (the crown reaction; the monitor only reports there) is the limit load.
* Tied arches: fine unwatched load stepping with numpy's eigvalsh of the symmetric tangent brackets
  the loss of positive definiteness; the same arch's critical *total* load is the same whatever the
  load factor or q_k it is reached with.
"""

import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.optimize import brentq

from bendact_cli.design import tied_arch as ta
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.elements.truss import Truss
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, planar_arc_through, straight_rod
from bendact_cli.mechanics.solvers.newton import solve_newton

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
#: the bracket of a located critical load factor (critical_rtol of the solvers)
RTOL = 1e-3
_CRIT = re.compile(r"(limit point|bifurcation) at load factor ([0-9.eE+-]+) \(± ([0-9.eE+-]+)")


def critical(message):
    """(kind, load factor, half width) parsed from a solver message, or None."""
    m = _CRIT.search(message)
    return None if m is None else (m.group(1), float(m.group(2)), float(m.group(3)))


# ---------------------------------------------------------------- von Mises two-bar truss
def mises_truss(a, h, EA, P):
    """Apex at (0, h) on bars to (-a, 0) and (a, 0), vertical load P downward; planar."""
    x = np.array([[-a, 0.0, a], [0.0, h, 0.0], [0.0, 0.0, 0.0]])
    b = ModelBuilder()
    b.add_nodes(x)
    b.add_group(Truss.from_positions(np.array([[0, 2], [1, 1]]), x, EA))
    b.hold([0, 2], "translations")
    b.hold(1, ["uz"])
    b.add_load(1, force=(0.0, -P, 0.0))
    return b.build()


def mises_limit_load(a, h, EA):
    L0 = np.hypot(a, h)
    L = (a * a * L0) ** (1.0 / 3.0)
    y = np.sqrt(L * L - a * a)
    return 2.0 * EA * y * (1.0 / L - 1.0 / L0), y


def mises_lateral_bifurcation(a, h, EA):
    """Load at which the sideways stiffness of the apex vanishes on the symmetric path (None if the
    limit point comes first)."""
    L0 = np.hypot(a, h)

    def kxx(y):
        L = np.hypot(a, y)
        return EA / L0 * (a / L) ** 2 + EA * (L - L0) / L0 / L * (y / L) ** 2

    _, y_lim = mises_limit_load(a, h, EA)
    ys = np.linspace(h, y_lim, 4001)
    k = kxx(ys)
    neg = np.flatnonzero(k < 0)
    if neg.size == 0:
        return None
    y = brentq(kxx, ys[neg[0] - 1], ys[neg[0]])
    L = np.hypot(a, y)
    return 2.0 * EA * y * (1.0 / L - 1.0 / L0)


@pytest.mark.parametrize("angle_deg, EA, steps", [pytest.param(5, 1e6, 7, marks=pytest.mark.slow), (10, 2e5, 3),
                                                  pytest.param(20, 1e6, 20, marks=pytest.mark.slow), (30, 5e6, 7),
                                                  (45, 1e5, 4)])
def test_mises_truss_stops_at_its_closed_form_limit_load(angle_deg, EA, steps):
    """Loaded to 1.37 x the limit load in a few steps: stop (status 2) at the limit point, located within
    RTOL of the closed form, with the apex still above its limit-point height (never the snapped-through
    truss). Before the fix the steps landed on the inverted branch and reported convergence."""
    a = 1.3
    h = a * np.tan(np.radians(angle_deg))
    P_c, y_c = mises_limit_load(a, h, EA)
    res = solve_newton(mises_truss(a, h, EA, 1.37 * P_c), load_steps=steps)
    assert not res.success and res.status == 2, res.message
    kind, lam, half = critical(res.message)
    assert kind == "limit point"
    assert abs(lam * 1.37 - 1.0) <= 1.5 * RTOL
    assert res.load_factor * 1.37 <= 1.0 + 1e-6            # the stable state returned (to the Newton tolerance)
    assert res.x[1, 1] >= y_c - 1e-3 * h


@pytest.mark.parametrize("angle_deg", [70, 80])
def test_steep_mises_truss_buckles_sideways_first(angle_deg):
    """Steep trusses: the apex's lateral stiffness vanishes before the vertical one (a bifurcation on the
    symmetric path, the load orthogonal to the mode): named a bifurcation at the closed-form load."""
    a, EA = 1.0, 1e6
    h = np.tan(np.radians(angle_deg))
    P_b = mises_lateral_bifurcation(a, h, EA)
    P_c, _ = mises_limit_load(a, h, EA)
    assert P_b is not None and P_b < P_c
    res = solve_newton(mises_truss(a, h, EA, 1.3 * P_b), load_steps=5)
    kind, lam, half = critical(res.message)
    assert res.status == 2 and kind == "bifurcation"
    assert abs(lam * 1.3 - 1.0) <= 1.5 * RTOL


# ---------------------------------------------------------------- Euler column
EI = 100.0
COLUMN = BeamSection(EA=1e7, GA2=1e7, GA3=1e7, GJ=80.0, EI2=EI, EI3=150.0)
EFFECTIVE = {"pinned": 1.0, "clamped": 0.5, "clamped_pinned": 0.69915, "cantilever": 2.0}


def column(n, ends, L=2.0, factor=1.5):
    """Straight rod along x, axial dead load factor x the Euler load at the end node; planar."""
    P_E = np.pi ** 2 * EI / (EFFECTIVE[ends] * L) ** 2
    x, F = straight_rod((0, 0, 0), (L, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, COLUMN, L / n))
    if ends == "pinned":
        b.hold(0, ["ux", "uy"])
        b.hold(n, ["uy"])
    elif ends == "clamped":
        b.hold(0, "all")
        b.hold(n, ["uy", "wz"])
    elif ends == "clamped_pinned":
        b.hold(0, "all")
        b.hold(n, ["uy"])
    else:
        b.hold(0, "all")
    b.add_load(n, force=(-factor * P_E, 0.0, 0.0))
    return b.build().planar(), factor


def column_critical(n, ends, rtol=1e-4):
    m, factor = column(n, ends)
    res = solve_newton(m, load_steps=6, critical_rtol=rtol)
    assert res.status == 2, res.message
    kind, lam, half = critical(res.message)
    assert kind == "bifurcation"
    return lam * factor, half * factor     # critical load / Euler load


@pytest.mark.parametrize("ends", ["pinned", pytest.param("clamped", marks=pytest.mark.slow)])
def test_euler_column_bifurcation_converges_to_the_euler_load(ends):
    """Meshes 8 / 16 / 32: the located bifurcation load over pi^2 EI/(K L)^2 converges as O(h^2) (error
    ratio ~4 per halving) and the Richardson extrapolation of 16 and 32 elements is within 0.1 % of the
    Euler load. (The straight path goes on beyond it with one negative eigenvalue: before the fix the
    column was reported converged at 1.5 x its Euler load.)"""
    r = {n: column_critical(n, ends) for n in (8, 16, 32)}
    err = {n: r[n][0] - 1.0 for n in r}
    assert err[8] > err[16] > err[32] > 0.0
    assert 3.0 < err[8] / err[16] < 5.0 and 3.0 < err[16] / err[32] < 5.0
    richardson = (4.0 * r[32][0] - r[16][0]) / 3.0
    assert abs(richardson - 1.0) < 1e-3


@pytest.mark.parametrize("ends", ["clamped_pinned", "cantilever"])
def test_euler_column_other_supports(ends):
    """K = 0.699 (clamped-pinned) and 2 (cantilever under a dead axial load), 32 elements: the error is
    the O(h^2) term of this element, (pi / m)^2 / 6 with m = K n elements per effective length (which
    the pinned and clamped meshes above obey), within 35 % and the bracket."""
    n = 32
    lam, half = column_critical(n, ends)
    predicted = (np.pi / (EFFECTIVE[ends] * n)) ** 2 / 6.0
    assert abs((lam - 1.0) - predicted) <= 0.35 * predicted + 2.0 * half + 2e-4, (lam, predicted)


# ---------------------------------------------------------------- shallow arches
ARCH = BeamSection(EA=1e6, GA2=1e6, GA3=1e6, GJ=80.0, EI2=EI, EI3=150.0)


def shallow_arch(n, angle_deg, ends, P=0.0, crown_drop=None, span=2.0):
    x, F = planar_arc_through((0, 0, 0), (span, 0, 0), np.radians(angle_deg), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.array([np.arange(n), np.arange(1, n + 1)]), ARCH, x, F))
    if ends == "pinned":
        b.hold(0, ["ux", "uy"])
        b.hold(n, ["ux", "uy"])
    else:
        b.hold(0, "all")
        b.hold(n, "all")
    c = n // 2
    if crown_drop is not None:
        b.hold(c, ["uy"], position=x[:, c] + np.array([0.0, -crown_drop, 0.0]))
    else:
        b.add_load(c, force=(0.0, -P, 0.0))
    return b.build().planar(), c, float(x[1, c])


def crown_load_maximum(n, angle_deg, ends, steps=20, reach=1.2):
    """Displacement control of the crown (prescribed motion: the monitor only reports), the crown load
    = minus the crown reaction; the maximum by a parabola through the three largest samples."""
    _, c, rise = shallow_arch(n, angle_deg, ends, crown_drop=0.0)
    x = F = None
    drops, loads = [], []
    for k in range(1, steps + 1):
        m, _, _ = shallow_arch(n, angle_deg, ends, crown_drop=reach * rise * k / steps)
        res = solve_newton(m, x, F, load_steps=1)
        assert res.success, res.message
        x, F = res.x, res.frames
        drops.append(reach * rise * k / steps)
        loads.append(-res.reactions[1, c])
    loads = np.array(loads)
    i = int(np.argmax(loads))
    assert 0 < i < steps - 1, "no load maximum inside the displacement range"
    p = np.polyfit(drops[i - 1:i + 2], loads[i - 1:i + 2], 2)
    return float(np.polyval(p, -p[1] / (2 * p[0])))


@pytest.mark.parametrize("angle_deg", [10, pytest.param(15, marks=pytest.mark.slow), pytest.param(20, marks=pytest.mark.slow)])
def test_clamped_shallow_arch_limit_load_matches_displacement_control(angle_deg):
    """Clamped shallow arches snap symmetrically: the limit load found under load control equals the
    maximum crown load of the displacement-controlled path within 0.3 % (parabolic interpolation of a
    20-step path) and is named a limit point."""
    n = 16
    P_max = crown_load_maximum(n, angle_deg, "clamped")
    m, c, rise = shallow_arch(n, angle_deg, "clamped", P=1.5 * P_max)
    res = solve_newton(m, load_steps=8)
    kind, lam, half = critical(res.message)
    assert res.status == 2 and kind == "limit point"
    assert abs(1.5 * lam / 1.0 - 1.0) < 3e-3
    assert res.x[1, c] > 0.0                     # the crown has not snapped below the chord


def test_heavily_overloaded_arch_does_not_leap_onto_its_inverted_branch():
    """25 x the limit load in 8 steps: the first step alone is 3 x the limit load, and plain Newton
    leaps onto the inverted (stable) branch through positive definite tangents only. The watch's trust
    region on the first correction halves such steps until the limit point is approached and located
    (same load as the displacement-controlled maximum within 0.3 %)."""
    n = 16
    P_max = crown_load_maximum(n, 10, "clamped")
    m, c, rise = shallow_arch(n, 10, "clamped", P=25.0 * P_max)
    res = solve_newton(m, load_steps=8)
    kind, lam, half = critical(res.message)
    assert res.status == 2 and kind == "limit point", res.message
    assert abs(25.0 * lam - 1.0) < 3e-3
    assert res.x[1, c] > 0.0
    plain = solve_newton(m, load_steps=8, stability="off")
    assert plain.success and plain.x[1, c] < -rise      # what the watch refuses: the inverted arch


def test_pinned_shallow_arch_bifurcates_before_its_symmetric_limit():
    """Pinned arches of 10 deg buckle antisymmetrically before the symmetric snap: a bifurcation, below the
    displacement-controlled (symmetric) load maximum."""
    n = 16
    P_max = crown_load_maximum(n, 10, "pinned")
    m, _, _ = shallow_arch(n, 10, "pinned", P=1.5 * P_max)
    res = solve_newton(m, load_steps=8)
    kind, lam, half = critical(res.message)
    assert res.status == 2 and kind == "bifurcation"
    assert 0.7 < 1.5 * lam < 0.98


def test_displacement_control_is_reported_not_stopped():
    """Under a prescribed motion the tangent may be indefinite on purpose (formfind drives rods through
    bifurcations): the end of a straight pinned rod pushed in by 5 % of its length stays on the straight,
    unstable equilibrium (compression ~ 200 x its Euler load); the solve converges, the history records
    the negative eigenvalues and the message says the state is unstable, held by the motion. The crown
    of a snapping arch under displacement control, on the other hand, is stable throughout (its snap
    mode is held): no negative eigenvalue, as the monitor records."""
    n, L = 12, 2.0
    x, F = straight_rod((0, 0, 0), (L, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, COLUMN, L / n))
    b.hold(0, ["ux", "uy"])
    b.hold(n, ["ux", "uy"], position=(0.95 * L, 0.0, 0.0))
    res = solve_newton(b.build().planar(), load_steps=4)
    assert res.success and "unstable equilibrium held by the prescribed motion" in res.message
    assert np.nanmax(res.history["negative_eigenvalues"]) >= 1
    m, c, rise = shallow_arch(16, 10, "clamped", crown_drop=1.2 * shallow_arch(16, 10, "clamped", crown_drop=0.0)[2])
    res = solve_newton(m, load_steps=20)
    assert res.success and np.nanmax(res.history["negative_eigenvalues"]) == 0


# ---------------------------------------------------------------- tied arches
def _verify_problem(tmp_path, **changes):
    """The Table 24 verify problem with spec changes ({"loads.q_k": "100 kN/m^2", ...})."""
    from bendact_cli.cli.verify import problem_from_spec
    from bendact_cli.spec.loading import load_spec
    from bendact_cli.spec.verify import VerifySpec

    doc = yaml.safe_load((CONFIGS / "verify_table24.yaml").read_text())
    for key, value in changes.items():
        d = doc
        *path, last = key.split(".")
        for k in path:
            d = d[k]
        d[last] = value
    p = tmp_path / f"spec_{len(list(tmp_path.iterdir()))}.yaml"
    p.write_text(yaml.safe_dump(doc))
    return problem_from_spec(load_spec(p, VerifySpec), p)


def _unwatched_counts(problem, case_name, t_values):
    """n- of numpy's eigvalsh of the symmetric tangent at converged states of the unwatched load path
    (the staged engine with stability "off": one stage per load factor t, each from the erected state)."""
    from dataclasses import replace

    from bendact_cli.design.loads import nodal_loads
    from bendact_cli.mechanics.solvers.newton import assemble_tangent
    from bendact_cli.mechanics.stages import run_stages

    opts = replace(problem.options, stability=False)
    am = ta.build_tied_arch(problem.params)
    case = next(c for c in problem.load_cases if c.name == case_name)
    loads = nodal_loads(case, am.rod_nodes, am.rod_s, am.structure.n_nodes, problem.params.rod_mass_per_length)
    stages = ta.activation_stages(am, opts) + [ta.erection_stage(am, opts)]
    stages += [ta.load_case_stage(am, f"t={t}", t * loads, opts, start_from=None) for t in t_values]
    res = run_stages(am.structure, stages)
    assert res.success, res.message
    counts = []
    for t in t_values:
        st = res.state(f"t={t}")
        K = assemble_tangent(st.structure.model(), st.x, st.frames)
        K = K.toarray() if hasattr(K, "toarray") else K
        counts.append(int(np.sum(np.linalg.eigvalsh(0.5 * (K + K.T)) < 0)))
    return counts


def test_table24_arch_under_100_and_200_kn_stops_at_one_critical_load(tmp_path):
    """q_k = 100 and 200 kN/m^2 on the Table 24 arch: both not converged (status 3) at a bifurcation of the
    ULS case named in the message, at the same total load (q_k x load factor within the two brackets),
    and the eigenvalues of the unwatched path change sign inside the bracket. Before the fix 200 kN/m^2
    returned the inverted arch as an ordinary state (checks exit 1)."""
    from bendact_cli.design.verify import run_verify

    found = {}
    for q in (100, 200):
        pr = _verify_problem(tmp_path, **{"loads.q_k": f"{q} kN/m^2", "loads.sls_patterns": []})
        out = run_verify(pr)
        assert out.exit_code == 3 and out.result.failed_case == "uls_symmetric", out.message
        kind, lam, half = critical(out.message)
        assert kind == "bifurcation" and half <= RTOL * lam
        assert abs(out.result.load_factor_reached - lam) <= half * 1.01 + 1e-5   # (5 digits printed)
        found[q] = (lam, half, pr)
    (l1, h1, pr), (l2, h2, _) = found[100], found[200]
    assert abs(100 * l1 - 200 * l2) <= 100 * h1 + 200 * h2 + 1e-9
    # independent: eigvalsh along the unwatched path, just below and just above the bracket
    counts = _unwatched_counts(pr, "uls_symmetric", [0.5, l1 - 3 * h1, l1 + 3 * h1])
    assert counts == [0, 0, 1]


@pytest.mark.slow
def test_core_newton_on_the_locked_arch_finds_the_same_critical_load(tmp_path):
    """Second path follower: the core solve_newton (its own stepping, tangent assembly and convergence
    test) on the locked Table 24 arch under the ULS load of q_k = 100 kN/m^2 stops at the same bifurcation
    as the tied-arch engine, within both brackets."""
    from bendact_cli.design.loads import nodal_loads
    from bendact_cli.design.verify import run_verify

    pr = _verify_problem(tmp_path, **{"loads.q_k": "100 kN/m^2", "loads.sls_patterns": []})
    kind_e, lam_e, half_e = critical(run_verify(pr).message)
    am = ta.build_tied_arch(pr.params)
    _, locked, _, _, _ = ta.activate(am, pr.options)
    locked = ta.insert_members(locked)
    case = next(c for c in pr.load_cases if c.name == "uls_symmetric")
    loads = nodal_loads(case, locked.rod_nodes, locked.rod_s, locked.model.n_nodes, pr.params.rod_mass_per_length)
    res = solve_newton(locked.model.with_loads(loads), load_steps=4)
    kind_c, lam_c, half_c = critical(res.message)
    assert res.status == 2 and kind_c == kind_e == "bifurcation"
    assert abs(lam_c - lam_e) <= half_c + half_e + 2e-4


SLENDER = {"rod.section.EI": "2 kN m^2", "activation.T0": "0.98466 kN", "loads.q_k": "1 kN/m^2",
           "loads.sls_patterns": []}


@pytest.mark.parametrize("factors", [pytest.param((8.5, 9.5, 10.0), id="default"),
                                     pytest.param((6.0, 7.0, 8.0, 9.0, 9.2, 11.0, 12.0, 13.0),
                                                  marks=pytest.mark.slow, id="wide")])
def test_slender_tied_arch_outcomes_are_monotone_in_the_load_factor(tmp_path, factors):
    """The slender tied arch (EI = 2 kN m^2, Table 24 layout, T0 scaled with EI, q_k = 1 kN/m^2) under a
    growing ULS factor: the exit codes never come back from 3 once a critical point is passed, and every
    stopped run names the same critical total load (ULS factor x load factor, within the brackets).
    Before the fix factors 9.5 and 10 returned exit 1 with the symmetric state beyond the bifurcation
    (9.10 kN/m^2) as an ordinary result."""
    from bendact_cli.design.verify import run_verify

    codes, totals = [], []
    for f in factors:
        out = run_verify(_verify_problem(tmp_path, **SLENDER, **{"loads.uls_factor": f}))
        codes.append(out.exit_code)
        if out.exit_code == 3:
            kind, lam, half = critical(out.message)
            assert kind is not None, out.message
            totals.append((f * lam, f * half))
    first3 = codes.index(3)
    assert all(c == 3 for c in codes[first3:]) and all(c in (0, 1) for c in codes[:first3]), codes
    ref, half = totals[0]
    assert all(abs(t - ref) <= h + half + 1e-9 for t, h in totals), totals
    assert factors[first3 - 1] < ref <= factors[first3] if first3 > 0 else ref <= factors[0]
