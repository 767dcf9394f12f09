"""``verify`` procedure: analyse a tied arch (activation + load cases), run the checks, tabulate.

Pure: :func:`run_verify` takes a :class:`VerifyProblem` (plain parameters, SI units) and returns a
:class:`VerifyOutcome` with the analysis result, the checks and the output tables (dicts of
columns for the CSV writer). The CLI converts the spec into the problem and writes the files.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bendact_cli.design.checks import Check, CheckCriteria, all_passed, rod_section_utilisation, run_checks
from bendact_cli.design.tied_arch import NewtonOptions, TiedArchParams, TiedArchResult, analyse_tied_arch
from bendact_cli.mechanics.sections import Section, WireRope

__all__ = ["VerifyProblem", "VerifyOutcome", "run_verify", "design_shape_departure"]


@dataclass(frozen=True)
class VerifyProblem:
    """Everything ``verify`` needs.

    params: the arch; load_cases: LoadCaseDef list; criteria: check limits; rod_section: Section
    (A, W); rod_E, rod_fu [Pa]; cable: WireRope; options: Newton controls; info: derived values for
    the report (slenderness, ...), {name: (value, unit)}.

    design_shape: optional ``(joints (2, n + 2), tips (2, n))`` [m], the rod joints (ends and deviator
    nodes, in rod order) and deviator tips of a design (archgen) that the activation with the design's
    forces must reproduce; ``design_shape_tolerance``: the largest admissible distance of the activated
    joints / tips from them, over the rod length (beyond it the problem is refused, exit 2: the design is
    not an equilibrium of this rod, typically another EI); design_EI [N m^2] for the message.
    """

    params: TiedArchParams
    load_cases: tuple
    criteria: CheckCriteria
    rod_section: Section
    rod_E: float
    rod_fu: float
    cable: WireRope
    options: NewtonOptions = NewtonOptions()
    info: dict = field(default_factory=dict)
    design_shape: tuple | None = None
    design_shape_tolerance: float = 0.01
    design_EI: float | None = None
    dynamics: object = None      # design.dynamics.DynamicsSpec: modes + comfort of the activated state
    buckling: bool = False       # linear buckling multiplier αcr of every load case
    stability: object = None     # design.dynamics.StabilityOptions: arc-length paths of the (imperfect) cases
    cable_loss: dict | None = None   # {case, cables (ints) | None = each, factor, damping_ratio, duration, dt, line_mass}


@dataclass
class VerifyOutcome:
    """result: TiedArchResult; checks: list[Check] (empty if not converged); tables: {csv name:
    columns}; status "ok" | "checks_failed" | "not_converged" | "failed"; exit_code 0/1/3/2;
    design_departure: distance of the activated shape from ``problem.design_shape`` over the rod length
    (None without a design); warnings: one-line notes for the user (e.g. EI differs from the design's)."""

    result: TiedArchResult
    checks: list
    tables: dict
    status: str
    exit_code: int
    message: str
    design_departure: float | None = None
    warnings: list = field(default_factory=list)
    dynamics: dict | None = None   # {"modes": ModalResult, "comfort": [ComfortRow], "buckling": {case: BucklingResult}}


def _rod_table(result: TiedArchResult, A, W, fd):
    """Section forces along the rod, per stage: for every element three rows, ``point`` = "start" (its
    first node), "gauss" (its midpoint, where the element computes its strains) and "end" (its second
    node); the node values come from the element end forces, so each node appears twice (once per side:
    N, V jump at a loaded node, M at a rigid deviator joint) and the peaks at the deviators are there."""
    rows = {"stage": [], "element": [], "point": [], "s [m]": [], "x [m]": [], "y [m]": [], "N [N]": [],
            "V [N]": [], "M [N m]": [], "utilisation [-]": []}
    states = [result.activation] + list(result.cases.values())
    for st in states:
        n = st.rod_s.size
        xy_nodes = st.node_xy
        rows["stage"] += [st.name] * (3 * n)
        rows["element"].append(np.repeat(np.arange(n), 3))
        rows["point"] += ["start", "gauss", "end"] * n
        s_pts, util = rod_section_utilisation(st, A, W, fd)
        rows["s [m]"].append(s_pts)

        def along(first, gauss, second):
            return np.vstack([first, gauss, second]).T.ravel()

        rows["x [m]"].append(along(xy_nodes[0, :-1], st.rod_xy[0], xy_nodes[0, 1:]))
        rows["y [m]"].append(along(xy_nodes[1, :-1], st.rod_xy[1], xy_nodes[1, 1:]))
        rows["N [N]"].append(along(st.N_ends[0], st.N, st.N_ends[1]))
        rows["V [N]"].append(along(st.V_ends[0], st.V, st.V_ends[1]))
        rows["M [N m]"].append(along(st.M_ends[0], st.M, st.M_ends[1]))
        rows["utilisation [-]"].append(util)
    return {k: (np.array(v, dtype=object) if k in ("stage", "point") else np.concatenate(v)) for k, v in rows.items()}


def _cable_table(result: TiedArchResult, breaking):
    am = result.arch
    out = {"stage": [], "cable": [], "family": [], "force [N]": [], "utilisation [-]": [], "slack": [],
           "length [m]": []}
    nodes = am.cables.nodes
    for st in [result.activation] + list(result.cases.values()):
        x = st.x if st.x.shape[1] == am.model.n_nodes else None
        n = st.cable_forces.size
        out["stage"] += [st.name] * n
        out["cable"].append(np.arange(n))
        out["family"].append(am.cable_family)
        out["force [N]"].append(st.cable_forces)
        out["utilisation [-]"].append(st.cable_forces / breaking)
        out["slack"].append(st.cable_slack)
        out["length [m]"].append(np.linalg.norm(x[:, nodes[1]] - x[:, nodes[0]], axis=0) if x is not None
                                 else np.full(n, np.nan))
    return {k: (np.array(v, dtype=object) if k == "stage" else np.concatenate(v)) for k, v in out.items()}


def _deviator_table(result: TiedArchResult):
    p = result.arch.params
    out = {"stage": [], "deviator": [], "s [m]": [], "length [m]": [], "force [N]": [],
           "angle_to_rod [deg]": []}
    for st in [result.activation] + list(result.cases.values()):
        n = st.deviator_forces.size
        out["stage"] += [st.name] * n
        out["deviator"].append(np.arange(n))
        out["s [m]"].append(np.asarray(p.deviator_positions, float))
        out["length [m]"].append(np.asarray(p.deviator_lengths, float))
        out["force [N]"].append(st.deviator_forces)
        out["angle_to_rod [deg]"].append(np.degrees(np.arccos(np.clip(st.deviator_cosines, -1, 1))))
    return {k: (np.array(v, dtype=object) if k == "stage" else np.concatenate(v)) for k, v in out.items()}


def _added_member_table(result: TiedArchResult):
    """Forces of the members added after activation, per load case (they are absent at activation)."""
    members = result.arch.params.added_members
    m = len(members)
    out = {"stage": [], "member": [], "name": [], "kind": [], "force [N]": [], "slack": []}
    for st in result.cases.values():
        out["stage"] += [st.name] * m
        out["member"].append(np.arange(m))
        out["name"] += [mb.name for mb in members]
        out["kind"] += [mb.kind for mb in members]
        out["force [N]"].append(st.added_forces)
        out["slack"].append(st.added_slack)
    return {k: (np.array(v, dtype=object) if k in ("stage", "name", "kind") else
                (np.concatenate(v) if v else np.zeros(0))) for k, v in out.items()}


def _deflection_table(result: TiedArchResult, limit):
    am = result.arch
    s_of = {k: float(am.rod_s[np.flatnonzero(am.rod_nodes == v)[0]]) for k, v in am.station_nodes().items()}
    out = {"case": [], "station": [], "s [m]": [], "deflection [m]": [], "limit [m]": []}
    for case, d in result.deflections.items():
        for station, w in d.items():
            out["case"].append(case)
            out["station"].append(station)
            out["s [m]"].append(s_of[station])
            out["deflection [m]"].append(w)
            out["limit [m]"].append(limit)
    return {k: np.array(v, dtype=object) if k in ("case", "station") else np.array(v, float) for k, v in out.items()}


def run_verify(problem: VerifyProblem, *, tables: bool = True) -> VerifyOutcome:
    """Analyse, check and tabulate (see module docstring). Never raises for an infeasible or
    non-converged arch: the status says so.

    ``tables=False``: the output tables of the arch (rod forces, cables, deviators, added members,
    deflections) are not made — ``outcome.tables`` holds only those of the assessments that make their
    checks with them (dynamics, stability, cable loss) — for callers that read the result, the checks
    and the status only (the optimiser, the sweeps: ~0.4 ms of an evaluation); everything else of the
    outcome is the same."""
    result = analyse_tied_arch(problem.params, problem.load_cases, options=problem.options)
    if result.status == 2:
        return VerifyOutcome(result, [], {}, "failed", 2, result.message)
    departure, warnings = None, []
    if problem.design_shape is not None and result.activation is not None:
        departure, where = design_shape_departure(result, problem.design_shape)
        EI, EI_d = float(problem.params.EI), problem.design_EI
        other_EI = EI_d is not None and abs(EI / EI_d - 1.0) > 1e-6
        why = (f"the rod's EI = {EI / 1e3:.4g} kN m^2 (rod.section) is not the design's {EI_d / 1e3:.4g} kN m^2: "
               "give the section as {shape: chs, t_over_R: ...} (or shape: stiffness without EI) to take EI from "
               "the design, or re-run archgen with this EI" if other_EI else
               "the design is not an equilibrium of this rod (axial / shear stiffness, deviator joints)")
        text = (f"the activated shape departs from the design_json shape by {100 * departure:.3g} % of the rod "
                f"length at {where}")
        tol = problem.design_shape_tolerance
        if not departure <= tol:  # (NaN: refused too)
            return VerifyOutcome(result, [], {}, "failed", 2,
                                 f"design_json: {text} (design_shape_tolerance {100 * tol:g} %): {why}", departure)
        if other_EI:
            warnings.append(f"{text} (within design_shape_tolerance {100 * tol:g} %), but {why}")
    tables_wanted, tables = tables, {}
    sec = problem.rod_section
    fd = problem.rod_fu / problem.criteria.material_factor
    breaking = np.asarray(problem.params.cable_breaking_force, float)
    if result.activation is not None and tables_wanted:
        tables["rod_forces.csv"] = _rod_table(result, sec.A, sec.W, fd)
        tables["cables.csv"] = _cable_table(result, breaking)
        tables["deviators.csv"] = _deviator_table(result)
        if problem.params.added_members:
            tables["added_members.csv"] = _added_member_table(result)
    if result.status == 3:
        return VerifyOutcome(result, [], tables, "not_converged", 3, result.message, departure, warnings)
    kinds = {c.name: c.kind for c in problem.load_cases}
    checks = run_checks(result, rod_A=sec.A, rod_W=sec.W, rod_E=problem.rod_E, rod_fu=problem.rod_fu,
                        cable_breaking_force=breaking, criteria=problem.criteria, case_kinds=kinds,
                        rod_length=problem.params.rod_length)
    c = problem.criteria
    ref = problem.params.rod_length if c.deflection_reference == "rod_length" else result.span
    if tables_wanted:
        tables["deflections.csv"] = _deflection_table(result, ref / c.deflection_ratio)
    dyn = None
    if problem.dynamics is not None or problem.buckling:
        dyn, dyn_checks, dyn_tables = dynamics_checks(result, problem)
        checks = checks + dyn_checks
        tables.update(dyn_tables)
    if problem.stability is not None:
        paths, st_checks, st_tables = stability_assessment(result, problem)
        checks = checks + st_checks
        tables.update(st_tables)
        dyn = dict(dyn or {}, stability=paths)
    if problem.cable_loss is not None:
        rows, cl_checks, cl_tables = cable_loss_assessment(result, problem)
        checks = checks + cl_checks
        tables.update(cl_tables)
        dyn = dict(dyn or {}, cable_loss=rows)
    ok = all_passed(checks)
    n_fail = sum(not ch.passed for ch in checks)
    return VerifyOutcome(result, checks, tables, "ok" if ok else "checks_failed", 0 if ok else 1,
                         "all checks pass" if ok else f"{n_fail} of {len(checks)} checks fail", departure, warnings,
                         dyn)


def dynamics_checks(result: TiedArchResult, problem: VerifyProblem):
    """Modes and pedestrian comfort of the activated state, linear buckling of every load case
    (:mod:`bendact_cli.design.dynamics`). The modes use the locked arch (cables in length mode, added
    members stress free) at the activated state; the deck (crowd, deck mass) is the rod, per developed
    length, of width ``dynamics.deck_width``. αcr multiplies each case's load increment from the
    activated state (cases that remove cables are skipped: their reference state is another structure).
    Returns ({"modes", "comfort", "buckling", "skipped"}, checks, {"modes.csv": ..., "buckling.csv": ...})."""
    from bendact_cli.design import dynamics as dy

    am, act = result.arch, result.activation
    model = am.model
    out, checks, tables = {"modes": None, "comfort": [], "buckling": {}, "skipped": []}, [], {}
    spec = problem.dynamics
    if spec is not None:
        md = dy.footbridge_modes(model, act.x, act.frames, spec, deck_group="rod", axes=(0, 1))
        s = np.asarray(am.rod_s, float)
        trib = np.zeros(s.size)
        trib[:-1] += 0.5 * np.diff(s)
        trib[1:] += 0.5 * np.diff(s)
        width = spec.deck_width if spec.deck_width is not None else 0.1 * float(problem.params.rod_length)
        rows = dy.comfort_assessment(md, am.rod_nodes, trib * width, (0, 1), spec)
        out["modes"], out["comfort"] = md, rows
        checks += dy.comfort_checks(rows, "activation")
        tables["modes.csv"] = dy.modes_table(md, rows)
    if problem.buckling:
        removing = {c.name for c in problem.load_cases if getattr(c, "removed_cables", ())}
        for name, st in result.cases.items():
            if name in removing or st.frames is None:
                out["skipped"].append(name)
                continue
            out["buckling"][name], _ = dy.buckling_multiplier(model, (act.x, act.frames), (st.x, st.frames))
        checks += dy.buckling_checks(out["buckling"])
        tables["buckling.csv"] = dy.buckling_table(out["buckling"], out["skipped"])
    return out, checks, tables


def stability_assessment(result: TiedArchResult, problem: VerifyProblem):
    """Arc-length paths of the load cases (``problem.stability``: the ULS cases or all; cases removing
    cables are skipped) on the structure built imperfect in the shape of each case's buckling mode
    (:func:`bendact_cli.design.dynamics.stability_path`), from the erected state, with the limit load factor
    as a check and, when the path reaches λ = 1 stably, the rod utilisation of the imperfect structure there
    (``rod_uls_imperfect:<case>`` for ULS cases, ``<= rod_max_uls``: the second-order internal forces with
    the imperfection, EN 1993-1-1 5.3.2). Returns ({case: StabilityPath}, checks, tables)."""
    from bendact_cli.design import dynamics as dy
    from bendact_cli.design.checks import _check
    from bendact_cli.design.loads import nodal_loads

    opts = problem.stability
    am, act = result.arch, result.activation
    model = am.model
    kinds = {c.name: c.kind for c in problem.load_cases}
    paths, checks, tables = {}, [], {}
    stations = am.station_nodes()
    sec = problem.rod_section
    fd = problem.rod_fu / problem.criteria.material_factor
    for case in problem.load_cases:
        st = result.cases.get(case.name)
        if st is None or st.frames is None or getattr(case, "removed_cables", ()):
            continue
        if opts.cases == "uls" and case.kind != "uls":
            continue
        loads = nodal_loads(case, am.rod_nodes, am.rod_s, model.n_nodes, problem.params.rod_mass_per_length)
        sp = dy.stability_path(model, (act.x, act.frames), (st.x, st.frames), loads, opts, case.name)
        paths[case.name] = sp
        tables[f"path_{case.name}.csv"] = dy.path_table(sp, stations)
        if sp.at_one is not None and kinds.get(case.name) == "uls":
            x, F, m = sp.at_one
            u, s_at = dy.rod_utilisation_of_state(m, x, F, am.rod_s, sec.A, sec.W, fd, problem.criteria.utilisation_at)
            checks.append(_check(f"rod_uls_imperfect:{case.name}",
                                 "rod N/Nu + M/Mu at the case's load on the imperfect structure (EN 1993-1-1 5.3.2)",
                                 u, problem.criteria.rod_max_uls, "max", "-", case.name, f"s = {s_at:.3f} m"))
    checks = dy.stability_checks(paths) + checks
    if paths:
        tables["stability.csv"] = dy.stability_table(paths)
    return paths, checks, tables


def cable_loss_assessment(result: TiedArchResult, problem: VerifyProblem):
    """Sudden loss of cables from a load case (``problem.cable_loss``; design.dynamics.cable_loss_assessment).
    The tied arch's stages up to the case are re-run by the staged engine to have its StageState (the verify
    analysis keeps only the arch states); each lost cable is then a nonlinear stage removing it from the
    loaded, activated structure — its activation is undone with it: its pull is released as loads ramped to
    zero (and (factor - 1) x the pull added, the pseudo-static amplification) —, not a linear model; the linear
    Newmark response of the damaged arch gives the dynamic amplification itself. Returns (rows, checks,
    {"cable_loss.csv": ...})."""
    from bendact_cli.design import dynamics as dy
    from bendact_cli.design.tied_arch import tied_arch_stages
    from bendact_cli.errors import DesignError
    from bendact_cli.mechanics.stages import run_stages

    cl = problem.cable_loss
    case = next((c for c in problem.load_cases if c.name == cl["case"]), None)
    if case is None:
        raise DesignError(f"no load case named {cl['case']!r} (have {', '.join(c.name for c in problem.load_cases)})",
                          key="cable_loss.case")
    if getattr(case, "removed_cables", ()):
        raise DesignError(f"load case {case.name!r} already removes cables", key="cable_loss.case")
    if not cl["line_mass"].get("rod", 0.0) > 0:
        raise DesignError("the rod has no mass for the linear response to the loss: rod.material.density and "
                          "dynamics.deck_mass are both 0", key="rod.material.density")
    structure, stages, am = tied_arch_stages(problem.params, [case], problem.options)
    n_cables = am.cable_family.size
    ks = list(range(n_cables)) if cl.get("cables") is None else [int(k) for k in cl["cables"]]
    bad = [k for k in ks if not 0 <= k < n_cables]
    if bad:
        raise DesignError(f"cable {bad[0]} does not exist (cables 0..{n_cables - 1})", key="cable_loss.cables")
    res = run_stages(structure, stages)
    if not res.success:
        raise DesignError(f"load case {case.name!r} did not converge for the cable-loss analysis: {res.message}",
                          key="cable_loss.case")
    state = res.state(case.name)
    # the member checks of the other limit states: rod N/Nu + M/Mu with fd = fu / material_factor, added
    # struts against their compression_resistance, cables against their breaking force
    sec = problem.rod_section
    fd = problem.rod_fu / problem.criteria.material_factor
    struts = [m for m in problem.params.added_members if m.kind == "strut"]
    caps = dy.MemberCapacities(rods={"rod": (sec.A, sec.W, fd)},
                               struts={"added_struts": np.array([m.compression_resistance for m in struts])}
                               if struts else {})
    rows = dy.cable_loss_assessment(state, [("cables", k) for k in ks], factor=cl["factor"],
                                    line_mass=cl["line_mass"], damping_ratio=cl["damping_ratio"],
                                    duration=cl.get("duration"), dt=cl.get("dt"), capacities=caps)
    return rows, dy.cable_loss_checks(rows, case.name), {"cable_loss.csv": dy.cable_loss_table(rows)}


def design_shape_departure(result: TiedArchResult, design_shape) -> tuple[float, str]:
    """Largest distance of the activated rod joints (ends, deviator nodes) and deviator tips from a
    design's ``(joints (2, n + 2), tips (2, n))`` [m], over the rod length, and where it is
    ("joint k" / "tip k"). Both shapes are in the same frame (first rod end at the origin, the
    supports on the x axis), as archgen writes them and the engine builds the arch."""
    am, x = result.arch, result.activation.x
    joints_d, tips_d = (np.asarray(v, float) for v in design_shape)
    joints = np.concatenate([[am.rod_nodes[0]], am.deviator_rod_nodes, [am.rod_nodes[-1]]])
    if joints_d.shape != (2, joints.size) or tips_d.shape != (2, am.tip_nodes.size):
        return float("inf"), "a design with another number of deviators"
    d_joint = np.linalg.norm(x[:2, joints] - joints_d, axis=0)
    d_tip = np.linalg.norm(x[:2, am.tip_nodes] - tips_d, axis=0)
    L = float(am.params.rod_length)
    kj, kt = int(np.argmax(d_joint)), int(np.argmax(d_tip))
    if d_joint[kj] >= d_tip[kt]:
        return float(d_joint[kj]) / L, f"rod joint {kj}"
    return float(d_tip[kt]) / L, f"deviator tip {kt}"


def checks_document(checks: list[Check]) -> list[dict]:
    """checks.json content: one dict per check."""
    return [ch.as_dict() for ch in checks]
