"""formfind on the staged engine (``run_formfind`` = ``build_structure`` + ``formfind_stages`` +
``run_stages``), checked against independent methods on the section 3.6 configs and the cross-arch
example:

* Newton configs against the core's ``solve_newton`` on the same discrete model (its own load
  stepping: the Bathe-Bolourchi load factors 300/450/600 lb are converged states of both) and
  against dynamic relaxation (a second method);
* DR configs against the engine's Newton (4 path steps per stage);
* the joints: the engine's RigidLink at coincident nodes against the closed-form penalty joint
  (n = k_t (x_b - x_a), m = k_r log(Λb Qᵀ Λaᵀ)) and its stiffness against the rule computed here;
* the stage machinery formfind relies on: DR progress per stage, DR options passed through, the
  history of a stage that does not converge.
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from bendact_cli.cli.formfind import problem_from_spec
from bendact_cli.design import formfind as ff
from bendact_cli.design.formfind import run_formfind
from bendact_cli.errors import ConvergenceError, DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.solvers.newton import solve_newton
from bendact_cli.mechanics.structure import RigidLink
from bendact_cli.spec.formfind import FormfindSpec
from bendact_cli.spec.loading import load_spec

ROOT = Path(__file__).resolve().parents[2]

TOL_NEWTON = 1e-10   # both Newton runs converge to 1e-10 relative residual on the same equations
TOL_DR = 1e-7        # DR stops at residual_tol 1e-8 (1e-6 for some configs): states within ~1e-8 of the size


def problem(stem):
    spec = load_spec(ROOT / "configs" / f"{stem}.yaml", FormfindSpec)
    return problem_from_spec(spec, ROOT / "configs")


def with_solver(prob, method, settings):
    return replace(prob, solver=ff.SolverInput(method, dict(settings)))


def size(x):
    return float(np.max(np.ptp(x, axis=1)))


def test_bathe_bolourchi_load_factors_are_solve_newtons_states():
    """Table 3 loads 300/450/600 lb as load factors (0.5, 0.75, 1): one engine stage per factor. Every
    factor is a converged state equal to the core solve_newton's with the same load_steps (snapshots),
    the history's load factors are formfind's, and the reactions balance the 600 lb."""
    prob = problem("formfind_bathe_bolourchi")
    assert prob.solver.settings["load_steps"] == (0.5, 0.75, 1.0)
    res = run_formfind(prob)
    model, layouts, _, gidx = ff.build_model(prob)
    P = ff._nodal_loads(prob.loads, model.n_nodes, gidx)
    ref = solve_newton(model.with_loads(P), load_steps=(0.5, 0.75, 1.0), tol=prob.solver.settings["tol"])
    assert res.success and ref.success
    L = size(ref.x)
    assert np.abs(res.x - ref.x).max() < TOL_NEWTON * L
    shapes = [xs for _, xs in res.snapshots[1:]]
    assert len(shapes) == 3 and len(ref.snapshots) == 3
    for xs, (_, xr) in zip(shapes, ref.snapshots):
        assert np.abs(xs - xr).max() < TOL_NEWTON * L
    lam = res.history["load_factor"]       # formfind's load factor (halved steps in between)
    assert {0.5, 0.75, 1.0} <= set(np.unique(lam)) and lam[-1] == 1.0 and lam.min() > 0 and lam.max() == 1.0
    assert [o.name for o in res.stages] == ["main"]
    assert res.stages[0].iterations == res.summary["iterations"][0]
    assert np.abs(res.reactions[:3].sum(axis=1) + P[:3].sum(axis=1)).max() < 1e-9 * np.abs(P).max()


def bathe_variant(n_elements, load_steps):
    """The Bathe-Bolourchi config with another mesh / load stepping, and the core's solve_newton on the
    same discrete model with the same load steps and tolerance (an independent route: its own
    solve_path call, no stages)."""
    import yaml

    from bendact_cli.spec.loading import validate_data

    data = yaml.safe_load((ROOT / "configs" / "formfind_bathe_bolourchi.yaml").read_text())
    data["rods"][0]["n_elements"] = n_elements
    data["solver"]["newton"]["load_steps"] = load_steps
    prob = problem_from_spec(validate_data(data, FormfindSpec))
    model, _, _, gidx = ff.build_model(prob)
    P = ff._nodal_loads(prob.loads, model.n_nodes, gidx)
    steps = tuple(load_steps) if isinstance(load_steps, list) else load_steps
    ref = solve_newton(model.with_loads(P), load_steps=steps, tol=prob.solver.settings["tol"])
    return prob, ref


@pytest.mark.parametrize("n_elements", [8, 16])
def test_bathe_bolourchi_load_factors_cost_no_more_than_solve_newton(n_elements):
    """Issue 14: formfind's Newton (one engine stage per unequal load factor 0.5 / 0.75 / 1) takes no
    more iterations than solve_newton's path through the same factors, and lands on its state. (With
    the engine's default translation cap, 5 mean element lengths per iteration, which solve_newton
    does not have, the first 300 lb step crept to the tip's ~50 in: 114 iterations against 38 at 8
    elements, 112 against 85 at 16; now 29 and 31.)"""
    prob, ref = bathe_variant(n_elements, [0.5, 0.75, 1.0])
    res = run_formfind(prob)
    assert res.success and ref.success
    assert res.stages[0].iterations <= ref.iterations, (res.stages[0].iterations, ref.iterations)
    assert np.abs(res.x - ref.x).max() < TOL_NEWTON * size(ref.x)


@pytest.mark.parametrize("n_elements, load_steps", [(8, 3), (16, 1)])
def test_equal_load_steps_follow_solve_newtons_path(n_elements, load_steps):
    """N equal load steps: formfind's Newton stage is solve_newton's path (the settings mapped one to
    one, solve_newton's step control and caps): the same iterations, the same state. (Before the
    translation cap was lifted: 171 against 152 iterations for 3 steps at 8 elements, 270 against 112
    for one step at 16.)"""
    prob, ref = bathe_variant(n_elements, load_steps)
    res = run_formfind(prob)
    assert res.success and ref.success
    assert res.stages[0].iterations == ref.iterations
    assert np.abs(res.x - ref.x).max() < TOL_NEWTON * size(ref.x)


@pytest.mark.parametrize("stem", ["formfind_elastica_newton", "formfind_bending_torsion_newton",
                                  "formfind_example_cross_arch"])
def test_newton_configs_agree_with_dynamic_relaxation(stem):
    """A second method: the same problems by DR (coupled mass, residual 1e-10) land on the Newton state.
    (Not the Bathe-Bolourchi bend under its 600 lb from the unloaded arc: DR stalls there, which is why
    its DR twin, formfind_bathe_bolourchi_ff, prescribes the end frames instead.)"""
    prob = problem(stem)
    assert prob.solver.method == "newton"
    nw = run_formfind(prob)
    dr = run_formfind(with_solver(prob, "dr", {"residual_tol": 1e-10}))
    assert nw.success and dr.success
    assert [o.name for o in nw.stages] == [o.name for o in dr.stages]
    assert np.abs(dr.x - nw.x).max() < TOL_DR * size(nw.x)


def test_staged_bending_then_twist_by_dr_and_by_newton():
    """Thesis 3.6.3 (Table 5): stage 'bend' then 'twist' by DR; the engine's Newton (4 path steps per
    stage) finds the same states, the bent one too."""
    prob = problem("formfind_bending_torsion")
    assert prob.solver.method == "dr" and len(prob.stages) == 2
    dr = run_formfind(prob)
    L = size(dr.x)
    nw = run_formfind(with_solver(prob, "newton", {"load_steps": 4, "tol": 1e-10}))
    assert nw.success and np.abs(nw.x - dr.x).max() < TOL_DR * L
    bent_dr = run_formfind(replace(prob, stages=prob.stages[:1]))
    bent_nw = run_formfind(replace(with_solver(prob, "newton", {"load_steps": 4, "tol": 1e-10}),
                                   stages=prob.stages[:1]))
    assert np.abs(bent_nw.x - bent_dr.x).max() < TOL_DR * L
    assert np.abs(bent_nw.x - dr.x).max() > 1e-3 * L     # the twist moved it
    # histories: the stage index and the stage-local step count restart per stage, the global one does not
    h = nw.history
    assert set(np.unique(h["stage"])) == {0, 1}
    assert np.all(np.diff(h["step"]) >= 0) and h["stage_step"][h["stage"] == 1][0] == 0


@pytest.mark.parametrize("stem", ["formfind_elastica_free_rotation"])
def test_dr_configs_agree_with_newton(stem):
    """(The circle and shear configs start from the straight rod, where Newton stays on the straight,
    compressed equilibrium: DR's far start is what they need.)"""
    prob = problem(stem)
    assert prob.solver.method == "dr"
    dr = run_formfind(prob)
    nw = run_formfind(with_solver(prob, "newton", {"load_steps": 4, "tol": 1e-10}))
    assert dr.success and nw.success
    assert np.abs(nw.x - dr.x).max() < TOL_DR * size(dr.x)


def test_rigid_link_without_offset_is_the_closed_form_penalty_joint():
    """formfind's joints are RigidLinks at coincident nodes: forces n = k_t (x_b - x_a) on b (-n on a),
    moments m = k_r θ, θ = log(Λb Qᵀ Λaᵀ), Q = Λaᵀ Λb of the placed state, written out here."""
    rng = np.random.default_rng(3)
    k = 5
    nodes = np.vstack([np.arange(k), np.arange(k) + k])
    x = rng.normal(size=(3, 2 * k))
    x[:, k:] = x[:, :k]
    F = rot.expm_so3(rng.normal(size=(3, 2 * k)))
    kt, kr = rng.uniform(1e3, 1e4, k), rng.uniform(10, 100, k)
    link = RigidLink.from_state(nodes, x, F, kt, kr)
    assert np.abs(link.offset).max() < 1e-14
    x2 = x + 1e-2 * rng.normal(size=x.shape)
    F2 = np.einsum("ijn,jkn->ikn", rot.expm_so3(0.1 * rng.normal(size=(3, 2 * k))), F)
    Ra, Rb = F2[:, :, nodes[0]], F2[:, :, nodes[1]]
    got = link.end_forces(x2[:, nodes[0]], x2[:, nodes[1]], Ra, Rb)
    Q = np.einsum("kin,kjn->ijn", F[:, :, nodes[0]], F[:, :, nodes[1]])
    E = np.einsum("ikn,jkn->ijn", np.einsum("ikn,jkn->ijn", Rb, Q), Ra)
    n = kt * (x2[:, nodes[1]] - x2[:, nodes[0]])
    m = kr * rot.logm_so3(E)
    assert np.allclose(got, np.concatenate([-n, -m, n, m]), rtol=1e-12, atol=1e-9)


def test_cross_arch_joints():
    """The cross-arch example's rigid crown joint: stiffness = stiffness_factor x the stiffest rod
    element end stiffness at either node (computed here from the rods); the joint holds the crown
    nodes together. Made pinned, the crown joint leaves a mechanism: named (a crown node, a
    rotation) with formfind's key."""
    prob = problem("formfind_example_cross_arch")
    res = run_formfind(prob)
    links = [g for g in res.model.groups if isinstance(g, RigidLink)]
    assert len(links) == 1 and len(prob.joints) == 1
    link = links[0]
    node_kt = np.zeros(res.model.n_nodes)
    node_kr = np.zeros(res.model.n_nodes)
    for g in res.model.groups:
        if g is link:
            continue
        kn = np.asarray(g.nodal_stiffness())
        for end in (0, 1):
            for i, node in enumerate(np.asarray(g.nodes)[end]):
                node_kt[node] = max(node_kt[node], kn[6 * end:6 * end + 3, i].max())
                node_kr[node] = max(node_kr[node], kn[6 * end + 3:6 * end + 6, i].max())
    a, b = link.nodes[:, 0]
    f = prob.joints[0].stiffness_factor
    assert link.k_t[0] == pytest.approx(f * max(node_kt[a], node_kt[b]), rel=1e-14)
    assert link.k_r[0] == pytest.approx(f * max(node_kr[a], node_kr[b]), rel=1e-14)
    assert np.linalg.norm(res.x[:, b] - res.x[:, a]) < 1e-6 * size(res.x)

    pinned = replace(prob, joints=tuple(replace(j, kind="pinned") for j in prob.joints))
    with pytest.raises(DesignError, match="mechanism") as exc:
        run_formfind(pinned)
    assert exc.value.key == "supports"
    import re
    # the free spin of the pinned crown: either crown node may carry the largest part of the mode
    assert re.search(r"node [ab]\.8 w[xyz]", str(exc.value)), str(exc.value)


def test_dr_progress_and_options_pass_through_the_engine():
    """DR stages on the engine get formfind's progress callback (stage names, stage-local steps) and
    the DR settings; a stage stopped by max_steps raises ConvergenceError with the history so far."""
    prob = problem("formfind_bending_torsion")
    calls = []
    res = run_formfind(prob, progress=lambda stage, step, r, e: calls.append((stage, step, r, e)))
    names = [c[0] for c in calls]
    assert names[0] == "bend" and names[-1] == "twist" and set(names) == {"bend", "twist"}
    for o in res.stages:
        steps = [c[1] for c in calls if c[0] == o.name]
        assert steps == list(range(1, len(steps) + 1)) and len(steps) == o.iterations
    # the summary's step count is the DR steps of both stages; the history has the default snapshots
    assert res.summary["steps"][0] == sum(o.iterations for o in res.stages)
    assert res.snapshots[0][0] == 0 and len(res.snapshots) > 2
    limited = with_solver(prob, "dr", {**prob.solver.settings, "max_steps": 7})
    with pytest.raises(ConvergenceError) as info:
        run_formfind(limited)
    partial = info.value.result
    assert not partial.success and partial.stages[-1].name == "bend" and partial.stages[-1].iterations == 7
    assert partial.history["step"][-1] == 7 and "kinetic_translational" in partial.history
    assert "did not converge after 7 steps" in partial.message


def _clamped_arch(n=16, angle_deg=10.0, span=2.0, crown=None, P=0.0):
    """A stress-free shallow circular arch (EA 1e6 N, EI 100 N m^2) clamped at both ends, held in its
    plane; ``crown``: the crown's uy held (moved by the stages), else a crown load P [N] downwards."""
    from bendact_cli.mechanics.model import planar_arc_through

    x, F = planar_arc_through((0, 0, 0), (span, 0, 0), np.radians(angle_deg), n)
    sec = ff.SectionProperties(A=1e-3, AQ2=1e-3, AQ3=1e-3, J=2e-7, I2=1e-7, I3=1.5e-7, E=1e9, G=4e8)
    rod = ff.rod_input("arch", x, F, sec, rest="initial", a2_direction=(0, 0, 1))
    c = n // 2
    planar = (False, False, True, True, True, False)
    sups = [ff.SupportInput("arch", 0, (True,) * 6), ff.SupportInput("arch", n, (True,) * 6)]
    sups += [ff.SupportInput("arch", k, planar) for k in range(1, n) if k != c]
    sups.append(ff.SupportInput("arch", c, (False, crown is not None, True, True, True, False)))
    loads = () if crown is not None else (ff.LoadInput("arch", c, np.array([0.0, -P, 0.0]), np.zeros(3)),)
    stages = () if crown is None else tuple(
        ff.StageInput(f"drop{k}", (ff.MotionInput("arch", c, move=np.array([0.0, -d, 0.0])),)) for k, d in enumerate(crown))
    prob = ff.FormfindProblem(rods=(rod,), supports=tuple(sups), stages=stages, loads=loads,
                              solver=ff.SolverInput("newton", {"tol": 1e-10, "load_steps": 1 if crown else 8}))
    return prob, c, float(x[1, c])


def test_formfind_load_stage_stops_at_the_arch_limit_point():
    """A load-controlled formfind stage is watched by the engine: the clamped 10 deg arch under 1.5x its
    snap-through load stops (ConvergenceError, status 2) at 'limit point at load factor λ' with 1.5 λ =
    the maximum crown reaction of formfind's own displacement control (12 stages dropping the crown,
    parabola through the largest three) within 0.3 %; the partial result is the last stable state."""
    _, c, rise = _clamped_arch(crown=())
    drops = np.full(12, 1.2 * rise / 12)
    prob, c, rise = _clamped_arch(crown=tuple(drops))
    # the crown reaction after each stage: formfind's structure and stages run on the engine, whose
    # stage states keep the reactions
    from bendact_cli.mechanics.stages import run_stages

    s, layouts, targets, gidx = ff.build_structure(prob)
    stages, _ = ff.formfind_stages(prob, s, layouts, targets, gidx)
    run = run_stages(s, stages)
    assert run.success, run.message
    loads = np.array([-st.reactions[1, c] for st in run.states])
    i = int(np.argmax(loads))
    assert 0 < i < drops.size - 1
    d = np.cumsum(drops)
    p = np.polyfit(d[i - 1:i + 2], loads[i - 1:i + 2], 2)
    P_max = float(np.polyval(p, -p[1] / (2 * p[0])))
    load_prob, c, rise = _clamped_arch(P=1.5 * P_max)
    with pytest.raises(ConvergenceError) as info:
        run_formfind(load_prob)
    partial = info.value.result
    import re
    m = re.search(r"limit point at load factor ([0-9.]+)", partial.message)
    assert m, partial.message
    assert partial.status == 2 and abs(1.5 * float(m.group(1)) - 1.0) < 3e-3
    assert partial.x[1, c] > 0.0 and not partial.stages[-1].success     # not snapped below the chord
