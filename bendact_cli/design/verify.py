"""``verify`` procedure: analyse a tied arch (activation + load cases), run the checks, tabulate.

Pure: :func:`run_verify` takes a :class:`VerifyProblem` (plain parameters, SI units) and returns a
:class:`VerifyOutcome` with the analysis result, the checks and the output tables (dicts of
columns for the CSV writer). The CLI converts the spec into the problem and writes the files.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bendact_cli.design.checks import Check, CheckCriteria, all_passed, rod_utilisation, run_checks
from bendact_cli.design.tied_arch import NewtonOptions, TiedArchParams, TiedArchResult, analyse_tied_arch
from bendact_cli.mechanics.sections import Section, WireRope

__all__ = ["VerifyProblem", "VerifyOutcome", "run_verify"]


@dataclass(frozen=True)
class VerifyProblem:
    """Everything ``verify`` needs.

    params: the arch; load_cases: LoadCaseDef list; criteria: check limits; rod_section: Section
    (A, W); rod_E, rod_fu [Pa]; cable: WireRope; options: Newton controls; info: derived values for
    the report (slenderness, ...), {name: (value, unit)}.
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


@dataclass
class VerifyOutcome:
    """result: TiedArchResult; checks: list[Check] (empty if not converged); tables: {csv name:
    columns}; status "ok" | "checks_failed" | "not_converged" | "failed"; exit_code 0/1/3/2."""

    result: TiedArchResult
    checks: list
    tables: dict
    status: str
    exit_code: int
    message: str


def _rod_table(result: TiedArchResult, A, W, fd):
    rows = {"stage": [], "s [m]": [], "x [m]": [], "y [m]": [], "N [N]": [], "V [N]": [], "M [N m]": [],
            "utilisation [-]": []}
    states = [result.activation] + list(result.cases.values())
    for st in states:
        n = st.rod_s.size
        rows["stage"] += [st.name] * n
        rows["s [m]"].append(st.rod_s)
        rows["x [m]"].append(st.rod_xy[0])
        rows["y [m]"].append(st.rod_xy[1])
        rows["N [N]"].append(st.N)
        rows["V [N]"].append(st.V)
        rows["M [N m]"].append(st.M)
        rows["utilisation [-]"].append(rod_utilisation(st.N, st.M, A, W, fd))
    return {k: (np.array(v, dtype=object) if k == "stage" else np.concatenate(v)) for k, v in rows.items()}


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


def run_verify(problem: VerifyProblem) -> VerifyOutcome:
    """Analyse, check and tabulate (see module docstring). Never raises for an infeasible or
    non-converged arch: the status says so."""
    result = analyse_tied_arch(problem.params, problem.load_cases, options=problem.options)
    if result.status == 2:
        return VerifyOutcome(result, [], {}, "failed", 2, result.message)
    tables = {}
    sec = problem.rod_section
    fd = problem.rod_fu / problem.criteria.material_factor
    breaking = np.asarray(problem.params.cable_breaking_force, float)
    if result.activation is not None:
        tables["rod_forces.csv"] = _rod_table(result, sec.A, sec.W, fd)
        tables["cables.csv"] = _cable_table(result, breaking)
        tables["deviators.csv"] = _deviator_table(result)
        if problem.params.added_members:
            tables["added_members.csv"] = _added_member_table(result)
    if result.status == 3:
        return VerifyOutcome(result, [], tables, "not_converged", 3, result.message)
    kinds = {c.name: c.kind for c in problem.load_cases}
    checks = run_checks(result, rod_A=sec.A, rod_W=sec.W, rod_E=problem.rod_E, rod_fu=problem.rod_fu,
                        cable_breaking_force=breaking, criteria=problem.criteria, case_kinds=kinds,
                        rod_length=problem.params.rod_length)
    c = problem.criteria
    ref = problem.params.rod_length if c.deflection_reference == "rod_length" else result.span
    tables["deflections.csv"] = _deflection_table(result, ref / c.deflection_ratio)
    ok = all_passed(checks)
    n_fail = sum(not ch.passed for ch in checks)
    return VerifyOutcome(result, checks, tables, "ok" if ok else "checks_failed", 0 if ok else 1,
                         "all checks pass" if ok else f"{n_fail} of {len(checks)} checks fail")


def checks_document(checks: list[Check]) -> list[dict]:
    """checks.json content: one dict per check."""
    return [ch.as_dict() for ch in checks]
