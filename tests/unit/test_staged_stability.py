"""The staged engine watches its load-controlled stages for limit points and bifurcations.

A stage whose loads pass a critical point stops non-converged (status 3) with a message naming the
kind and the load factor (the stage's path parameter t, located to critical_rtol as solve_newton),
the stable part kept in ``partial``. References: the closed forms of tests/verification/
test_limit_points.py (von Mises truss limit load and lateral bifurcation, Euler load) and the second
path follower ``solve_newton`` on the same structure. Stages driven by prescribed motions are only
reported (tangent inertia per step), and a stable load stage gives the same states as unwatched.
"""

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

from bendact_cli.mechanics.model import BeamSection, straight_rod
from bendact_cli.mechanics.solvers.newton import solve_newton
from bendact_cli.mechanics.stages import Stage, Support, run_stages
from bendact_cli.mechanics.structure import StructureBuilder

_HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("limit_points", _HERE.parent / "verification" / "test_limit_points.py")
lp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(lp)
_spec = importlib.util.spec_from_file_location("staged_adapters", _HERE.parent / "staged_adapters.py")
adapters = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(adapters)

RTOL = 1e-3
_CRIT = re.compile(r"(limit point|bifurcation) at load factor ([0-9.eE+-]+) \(± ([0-9.eE+-]+)")


def critical(message):
    m = _CRIT.search(message)
    return None if m is None else (m.group(1), float(m.group(2)), float(m.group(3)))


def step_options(steps):
    """solve_newton's load_steps = N as the stage's step control (constant steps 1/N)."""
    return {"initial_step": 1.0 / steps, "max_step": 1.0 / steps}


def mises_structure(a, h, EA):
    """The von Mises truss of test_limit_points.mises_truss as a staged Structure (no loads yet)."""
    b = StructureBuilder()
    b.add_nodes(np.array([[-a, 0.0, a], [0.0, h, 0.0], [0.0, 0.0, 0.0]]))
    b.struts("bars", np.array([[0, 2], [1, 1]]), EA)
    b.hold([0, 2], "translations")
    b.hold(1, ["uz"])
    return b.build()


def apex_load(P):
    loads = np.zeros((6, 3))
    loads[1, 1] = -P
    return loads


@pytest.mark.parametrize("angle_deg, EA, steps", [(10, 2e5, 3), (30, 5e6, 7), (45, 1e5, 4)])
def test_staged_mises_truss_stops_at_its_limit_load(angle_deg, EA, steps):
    a = 1.3
    h = a * np.tan(np.radians(angle_deg))
    P_c, y_c = lp.mises_limit_load(a, h, EA)
    out = run_stages(mises_structure(a, h, EA), [Stage("load", loads=apex_load(1.37 * P_c), options=step_options(steps))])
    assert not out.success and out.status == 3 and out.failed_stage == "load", out.message
    kind, lam, half = critical(out.message)
    assert kind == "limit point" and out.critical.kind == kind
    assert abs(lam * 1.37 - 1.0) <= 1.5 * RTOL                      # closed form
    ref = solve_newton(lp.mises_truss(a, h, EA, 1.37 * P_c), load_steps=steps)
    k_n, lam_n, half_n = critical(ref.message)
    assert k_n == kind and abs(lam - lam_n) <= half + half_n        # second path follower
    # the stable part: apex above its limit-point height, loads at the load factor reached
    part = out.partial
    assert part is not None and part.x[1, 1] >= y_c - 1e-3 * h
    assert abs(-part.loads[1, 1] / (1.37 * P_c) - out.critical.lower) < 1e-12
    assert part.equilibrium_error() < 1e-7


@pytest.mark.parametrize("angle_deg, EA", [(15, 1e6), (30, 2e5)])
def test_second_load_stage_stops_and_earlier_stages_are_kept(angle_deg, EA):
    """Stage "pre" to 0.5 P_c (stable, kept), stage "load" from there to 1.37 P_c: its critical t is where
    0.5 + t (1.37 - 0.5) = 1 (closed form), the stable part at the load reached."""
    a = 1.3
    h = a * np.tan(np.radians(angle_deg))
    P_c, _ = lp.mises_limit_load(a, h, EA)
    out = run_stages(mises_structure(a, h, EA), [Stage("pre", loads=apex_load(0.5 * P_c)),
                                                 Stage("load", loads=apex_load(1.37 * P_c), options=step_options(3))])
    assert out.status == 3 and [st.name for st in out.states] == ["pre"] and out.failed_stage == "load"
    kind, t, half = critical(out.message)
    assert kind == "limit point"
    assert abs(0.5 + t * 0.87 - 1.0) <= 1.5 * RTOL
    assert -out.partial.loads[1, 1] / P_c < 1.0 + 1e-9


@pytest.mark.parametrize("angle_deg", [70, 80])
def test_staged_steep_mises_truss_bifurcates_sideways(angle_deg):
    a, EA = 1.0, 1e6
    h = np.tan(np.radians(angle_deg))
    P_b = lp.mises_lateral_bifurcation(a, h, EA)
    out = run_stages(mises_structure(a, h, EA), [Stage("load", loads=apex_load(1.3 * P_b), options=step_options(5))])
    kind, lam, half = critical(out.message)
    assert out.status == 3 and kind == "bifurcation"
    assert abs(lam * 1.3 - 1.0) <= 1.5 * RTOL
    ref = solve_newton(lp.mises_truss(a, h, EA, 1.3 * P_b), load_steps=5)
    assert abs(lam - critical(ref.message)[1]) <= half + critical(ref.message)[2]


def column_structure(n, ends, L=2.0):
    x, F = straight_rod((0, 0, 0), (L, 0, 0), n)
    b = StructureBuilder()
    b.add_nodes(x, F)
    b.rod("column", np.vstack([np.arange(n), np.arange(1, n + 1)]), lp.COLUMN)
    if ends == "pinned":
        b.hold(0, ["ux", "uy"])
        b.hold(n, ["uy"])
    else:   # clamped_pinned
        b.hold(0, "all")
        b.hold(n, ["uy"])
    return b.build().planar()


def staged_column_critical(n, ends, L=2.0, factor=1.5, rtol=1e-4):
    """(critical load / Euler load, half width) through run_stages, and the same through solve_newton."""
    P_E = np.pi ** 2 * lp.EI / (lp.EFFECTIVE[ends] * L) ** 2
    loads = np.zeros((6, n + 1))
    loads[0, n] = -factor * P_E
    opts = {**step_options(6), "critical_rtol": rtol}
    out = run_stages(column_structure(n, ends, L), [Stage("load", loads=loads, options=opts)])
    assert out.status == 3 and not out.success, out.message
    kind, lam, half = critical(out.message)
    assert kind == "bifurcation", out.message
    assert np.abs(out.partial.x[1]).max() < 1e-9 * L          # still straight (the primary path)
    m, _ = lp.column(n, ends, L, factor)
    ref = solve_newton(m, load_steps=6, critical_rtol=rtol)
    k_n, lam_n, half_n = critical(ref.message)
    assert k_n == kind and abs(lam - lam_n) <= half + half_n, (lam, lam_n)
    return lam * factor, half * factor


@pytest.mark.parametrize("ends", ["pinned", "clamped_pinned"])
def test_staged_euler_column_bifurcates_at_the_euler_load(ends):
    """Meshes 8 and 16: the same bifurcation loads as solve_newton; the Richardson extrapolation (O(h^2))
    is within 0.2 % of pi^2 EI / (K L)^2."""
    (r8, h8), (r16, h16) = staged_column_critical(8, ends), staged_column_critical(16, ends)
    assert abs(r16 - 1.0) < abs(r8 - 1.0)
    richardson = (4.0 * r16 - r8) / 3.0
    assert abs(richardson - 1.0) < 2e-3 + 2 * (h8 + h16), (r8, r16, richardson)


def test_prescribed_motion_stage_is_reported_not_stopped(n=12, L=2.0):
    """The pinned column shortened by a moving support to 1.5 x its Euler load: the straight state is
    unstable (one negative eigenvalue) but displacement control keeps the path unique; the stage
    converges and records the count."""
    s = column_structure(n, "pinned", L)
    P_E = np.pi ** 2 * lp.EI / L ** 2
    EA = lp.COLUMN.EA
    sup = Support(n, ("ux", "uy"), move=(-1.5 * P_E / EA * L, 0.0, 0.0))
    out = run_stages(s, [Stage("push", supports=(sup,), options=step_options(4))])
    assert out.success, out.message
    counts = out.final.negative_eigenvalues
    assert counts.size == out.final.steps and counts[0] == 0 and counts[-1] == 1
    N = out.final.members["column"].axial_force
    assert np.allclose(N, -1.5 * P_E, rtol=1e-3)


def test_stable_load_stage_is_unchanged_by_the_watch():
    """Table 24 arch through the staged adapters: every Eurocode load case from the erected state gives
    the same states with and without the watch (stage option stability="off"), status ok, and the
    watched load stages keep a positive definite tangent at every step."""
    from bendact_cli.design.loads import eurocode_cases

    _s = importlib.util.spec_from_file_location("staged_vs_ta", _HERE.parent / "verification" / "test_staged_vs_tied_arch.py")
    va = importlib.util.module_from_spec(_s)
    _s.loader.exec_module(va)
    s, stages, _ = adapters.tied_arch_stages(va.table24_params(), eurocode_cases(4.0))
    watched = run_stages(s, stages)
    off = [st if st.name in ("activation", "rise_to_span", "erected") else
           Stage(st.name, loads=st.loads, remove=st.remove, start_from=st.start_from,
                 options={**st.options, "stability": "off"}) for st in stages]
    plain = run_stages(s, off)
    assert watched.success and watched.status == 0, watched.message
    assert plain.success
    assert len(watched.states) == len(plain.states) >= 5
    for a, b in zip(watched.states, plain.states):
        assert np.abs(a.x - b.x).max() <= 1e-12 * 4.0, a.name
        assert np.abs(a.frames - b.frames).max() <= 1e-12, a.name
    for st in watched.states[3:]:
        assert st.negative_eigenvalues.size == st.steps and not np.any(st.negative_eigenvalues)
