"""``bendact prototype SPEC``: the two-arch GFRP footbridge of thesis ch. 7 (staged erection of Fig. 81,
dead load, sandbag load tests, checks).

Reads a prototype spec (:mod:`bendact_cli.spec.prototype`), builds the footbridge and its stages
(:mod:`bendact_cli.design.prototype`), runs them on the staged engine and writes ``stages.csv``,
``table32_activation.csv``, ``table33_struts.csv``, ``table34_37_load_cases.csv``, ``checks.csv``,
``nodes_erected.csv``, ``cut_list.csv`` and ``bill_of_materials.csv`` (unstressed cut lengths, masses),
``joints.csv``, ``joint_angles.csv``, ``drawing.dxf`` (fabrication data, :mod:`bendact_cli.design.fabrication`),
``result.json`` and the figures.

Exit codes: 0 every check passes; 1 a check fails; 2 bad spec / impossible structure (nothing
written); 3 a stage did not converge (the stages done and result.json are written).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from bendact_cli.cli.common import (LazyModule, console, err_console, figures_option, out_option, quiet_option,
                                    resolve_out_dir, run_command, spec_argument)
from bendact_cli.io.writers import RunOutput, quantity, result_document

np = LazyModule("numpy")  # not imported by `bendact prototype --help` (start-up, issue #14)

KN = 1e-3
MPA = 1e-6


def _stages_table(fb, res) -> dict:
    """Member forces per stage: one row per element of every member of every stage done."""
    cols = {k: [] for k in ("stage", "member", "kind", "element", "node_a", "node_b", "axial_force [N]", "slack",
                            "T [N m]", "M2 [N m]", "M3 [N m]")}
    names = fb.structure.node_names
    for st in res.states:
        for mname, ms in st.members.items():
            k = ms.axial_force.size
            cols["stage"] += [st.name] * k
            cols["member"] += [mname] * k
            cols["kind"] += [ms.kind] * k
            cols["element"] += list(range(k))
            cols["node_a"] += [names[i] for i in ms.nodes[0]]
            cols["node_b"] += [names[i] for i in ms.nodes[1]]
            cols["axial_force [N]"] += list(ms.axial_force)
            cols["slack"] += list(ms.slack) if ms.slack is not None else [False] * k
            sf = ms.section_forces
            for c, row in (("T [N m]", 3), ("M2 [N m]", 4), ("M3 [N m]", 5)):
                cols[c] += list(sf[row]) if sf is not None else [np.nan] * k
    return cols


def _tables(rep) -> dict:
    from bendact_cli.design.prototype import TABLE_NUMBERS, THESIS_CH7

    t32 = {k: [] for k in ("stage", "quantity", "unit", "ours", "thesis")}
    for stage, ref in THESIS_CH7["table32"].items():
        row = rep["stages"].get(stage)
        if row is None:
            continue
        for q, v in ref.items():
            unit = "kN m" if q in ("My", "Mz") else "kN"
            t32["stage"].append(stage), t32["quantity"].append(q), t32["unit"].append(unit)
            t32["ours"].append(row[q] * KN), t32["thesis"].append(v)
    t33 = {k: [] for k in ("stage", "strut", "ours [kN]", "thesis [kN]")}
    for stage, ref in THESIS_CH7["table33"].items():
        row = rep["stages"].get(stage)
        if row is None:
            continue
        for strut in ("midspan", "quarters", "ends"):
            if strut in row["struts"] or strut in ref:
                t33["stage"].append(stage), t33["strut"].append(strut)
                t33["ours [kN]"].append(row["struts"].get(strut, np.nan) * KN)
                t33["thesis [kN]"].append(ref.get(strut, np.nan))
    tl = {k: [] for k in ("case", "table", "quantity", "unit", "ours", "thesis")}
    for case, row in rep["cases"].items():
        ref = THESIS_CH7["cases"].get(case, {})
        d = row.get("deflection", {})
        vals = {"N": (row["N"] * KN, "kN"), "My": (row["My"] * KN, "kN m"), "Mz": (row["Mz"] * KN, "kN m"),
                "outer_cable": (row["outer_cable"] * KN, "kN"), "inner_cable": (row["inner_cable"] * KN, "kN"),
                "deflection_max": (d.get("max", np.nan) * 1e3, "mm"),
                "deflection_midspan": (d.get("midspan", np.nan) * 1e3, "mm"),
                "deflection_quarters": (d.get("quarters", np.nan) * 1e3, "mm"),
                "rotation_midspan": (d.get("rotation_midspan", np.nan) * 1e3, "mm"),
                "rod_stress": (row["rod_stress_thesis_formula"] * MPA, "MPa (N/A + (My+Mz) d/2I)"),
                "rod_stress_resultant": (row["rod_stress_resultant"] * MPA, "MPa (N/A + |M|/W)"),
                "cable_stress": (row["cable_stress"] * MPA, "MPa")}
        for q, (v, unit) in vals.items():
            tl["case"].append(case), tl["table"].append(TABLE_NUMBERS.get(case, "")), tl["quantity"].append(q)
            tl["unit"].append(unit), tl["ours"].append(v), tl["thesis"].append(ref.get(q, np.nan))
    return {"table32_activation.csv": t32, "table33_struts.csv": t33, "table34_37_load_cases.csv": tl}


def _checks(fb, rep) -> tuple[dict, bool]:
    """checks.csv columns and whether every check passes (rod peak stress <= fud, cable stress <= fu,
    compressed struts <= N_b,Rd)."""
    cols = {k: [] for k in ("stage", "rod", "rod_stress_resultant [MPa]", "rod_stress_thesis_formula [MPa]",
                            "rod_peak_stress [MPa]", "rod_peak_at", "rod_utilisation_fu", "rod_utilisation_fud",
                            "cable_stress [MPa]", "cable_utilisation", "strut_buckling_utilisation",
                            "strut_buckling_at", "slack_cables", "equilibrium_error", "pass")}
    ok_all = True
    for group in ("stages", "cases"):
        for name, row in rep[group].items():
            ok = (row["rod_utilisation_fud"] <= 1.0 and row["cable_utilisation"] <= 1.0
                  and row["strut_buckling_utilisation"] <= 1.0)
            ok_all &= ok
            cols["stage"].append(name), cols["rod"].append(row["rod"])
            cols["rod_stress_resultant [MPa]"].append(row["rod_stress_resultant"] * MPA)
            cols["rod_stress_thesis_formula [MPa]"].append(row["rod_stress_thesis_formula"] * MPA)
            cols["rod_peak_stress [MPa]"].append(row["rod_peak_stress"] * MPA)
            cols["rod_peak_at"].append(row["rod_peak_at"] or "")
            cols["rod_utilisation_fu"].append(row["rod_utilisation_fu"])
            cols["rod_utilisation_fud"].append(row["rod_utilisation_fud"])
            cols["cable_stress [MPa]"].append(row["cable_stress"] * MPA)
            cols["cable_utilisation"].append(row["cable_utilisation"])
            cols["strut_buckling_utilisation"].append(row["strut_buckling_utilisation"])
            cols["strut_buckling_at"].append(row["strut_buckling_at"] or "")
            cols["slack_cables"].append(" ".join(row["slack_cables"]))
            cols["equilibrium_error"].append(row["equilibrium_error"])
            cols["pass"].append(ok)
    return cols, ok_all


def _summary(rep) -> dict:
    s = {}
    e = rep["stages"].get("e")
    if e is not None:
        s.update(rod_N_e=quantity(e["N"], "N"), rod_My_e=quantity(e["My"], "N m"), rod_Mz_e=quantity(e["Mz"], "N m"),
                 outer_cable_e=quantity(e["outer_cable"], "N"), inner_cable_e=quantity(e["inner_cable"], "N"))
    for case, row in rep["cases"].items():
        if "deflection" in row:
            s[f"deflection_max_{case}"] = quantity(row["deflection"]["max"], "m")
    if "weight" in rep:
        s["weight_members"] = quantity(rep["weight"]["members_N"], "N")
        s["weight_total"] = quantity(rep["weight"]["total_N"], "N")
        s["load_to_weight"] = quantity(rep["weight"]["load_to_weight"], "-")
    if "geometry" in rep:
        for k, v in rep["geometry"].items():
            s[k] = quantity(v, "m")
    return s


def _fabrication_outputs(writer, fb, state, fab_spec, drawing: bool) -> dict:
    """cut_list.csv (with the independent cut length check), bill_of_materials.csv (members and the
    custom steel joints), joints.csv, joint_angles.csv and (``drawing``) drawing.dxf of the erected
    ``state``; returns summary scalars for result.json."""
    from bendact_cli.design import fabrication as fab
    from bendact_cli.design.prototype import G_ACC, fabrication_data

    cut, bill = fabrication_data(fb, state)
    chk = fab.cut_length_check(fb, state)
    indep = {(m, e): v for m, e, v in zip(chk["member"], chk["element"], chk["independent_cut_length"])}
    cut["independent_cut_length"] = [indep.get((m, e), np.nan) for m, e in zip(cut["member"], cut["element"])]
    diff = np.array(cut["independent_cut_length"]) - np.array(cut["cut_length"])
    joints = fab.joint_schedule(fb, state, fab_spec.joint_mass.rod_level, fab_spec.joint_mass.cable_level)
    for level in ("rod", "cable"):
        n = joints["level"].count(level)
        m_each = getattr(fab_spec.joint_mass, f"{level}_level")
        bill["member"].append(f"joints_{level}_level"), bill["kind"].append("joint")
        bill["section"].append(f"custom steel joint, {m_each:g} kg each (assumed)")
        bill["pieces"].append(n), bill["total_cut_length"].append(np.nan), bill["mass"].append(n * m_each)
    units = {"cut_length": "cut_length [m]", "installed_length": "installed_length [m]", "force": "force [N]",
             "independent_cut_length": "independent_cut_length [m]",
             "total_cut_length": "total_cut_length [m]", "mass": "mass [kg]", "angle_deg": "angle [deg]"}
    writer.csv("cut_list.csv", {units.get(k, k): v for k, v in cut.items()})
    writer.csv("bill_of_materials.csv", {units.get(k, k): v for k, v in bill.items()})
    writer.csv("joints.csv", {units.get(k, k): v for k, v in joints.items()})
    writer.csv("joint_angles.csv", {units.get(k, k): v for k, v in fab.joint_angles(fb, state).items()})
    if drawing:
        from bendact_cli.io.dxf import drawing_dxf

        writer.text("drawing.dxf", drawing_dxf(fab.drawing_data(fb, state)))
    m_joints = float(sum(joints["mass"]))
    return {"weight_joints": quantity(m_joints * G_ACC, "N"),
            "weight_members_and_joints": quantity((sum(bill["mass"])) * G_ACC, "N"),
            "cut_length_check_max_difference": quantity(float(np.nanmax(np.abs(diff))) if diff.size else 0.0, "m")}


def _dynamics(spec, fb, res, writer, figures=True) -> dict:
    """Modes / comfort of the erected state and αcr of the load cases (``dynamics``, ``buckling`` spec keys):
    writes modes.csv, buckling.csv, dynamics_checks.csv and modes.png / buckling_modes.png; returns
    {"checks": [Check], "summary": {...}}."""
    from bendact_cli.design import dynamics as dy

    d = spec.dynamics
    ds = None if d is None else dy.DynamicsSpec(modes=d.modes, mass=d.mass, deck_mass=d.deck_mass,
                                                 damping_ratio=d.damping_ratio, pedestrian_class=d.pedestrian_class,
                                                 deck_width=d.deck_width)
    out = dy.prototype_dynamics(fb, res, ds, spec.buckling) if (ds is not None or spec.buckling) else \
        {"modes": None, "comfort": [], "buckling": {}}
    checks, summary = [], {}
    if out["modes"] is not None:
        md = out["modes"]
        writer.csv("modes.csv", dy.modes_table(md, out["comfort"]))
        checks += dy.comfort_checks(out["comfort"], "erected")
        summary["frequencies"] = quantity(md.frequency, "Hz")
        summary["mode_labels"] = list(md.labels)
    if out["buckling"]:
        writer.csv("buckling.csv", dy.buckling_table(out["buckling"]))
        checks += dy.buckling_checks(out["buckling"])
        summary["alpha_cr"] = {k: quantity(b.alpha_cr, "-") for k, b in out["buckling"].items()}
    if spec.cable_loss is not None:
        cl = spec.cable_loss
        states = {st.name: st for st in res.states}
        if cl.case not in states:
            from bendact_cli.errors import SpecError

            raise SpecError(f"no stage or load case named {cl.case!r} (have {', '.join(states)})", key="cable_loss.case")
        state = states[cl.case]
        refs = dy.parse_cable_refs(state.structure, cl.cables)
        p = fb.params
        lm = {m.name: {"rod": fb.section_rod.A * p.rod_density, "strut": fb.section_strut.A * p.steel_density,
                       "cable": p.cable_area * p.cable_density}.get(m.kind, 0.0) if not m.name.startswith("virtual")
              else 0.0 for m in state.structure.members}
        if not any(v > 0 for k, v in lm.items() if state.structure.member(k).kind == "rod"):
            from bendact_cli.errors import SpecError

            raise SpecError("the rods have no mass for the linear response to the loss: rod.material.density is 0",
                            key="rod.material.density")
        # accidental design situation: rods against fu (no material factor), compressed struts against their
        # EN 1993-1-1 6.3.1 buckling resistance at the lengths before the loss, cables against fu x area
        from bendact_cli.design.prototype import buckling_resistance

        caps = dy.MemberCapacities(
            rods={m.name: (fb.section_rod.A, fb.section_rod.W, p.rod_fu) for m in state.structure.members
                  if m.kind == "rod"},
            struts={m.name: buckling_resistance(p, fb.section_strut, np.linalg.norm(
                state.x[:, m.group.nodes[1]] - state.x[:, m.group.nodes[0]], axis=0))
                for m in state.structure.members if m.kind == "strut"})
        rows = dy.cable_loss_assessment(state, refs, factor=cl.factor, line_mass=lm, damping_ratio=cl.damping_ratio,
                                        duration=cl.duration, dt=cl.dt, capacities=caps)
        writer.csv("cable_loss.csv", dy.cable_loss_table(rows))
        checks += dy.cable_loss_checks(rows, cl.case)
        summary["cable_loss_survived"] = f"{sum(r.survives for r in rows)} of {len(rows)}"
        summary["cable_loss_equilibrium_kept"] = f"{sum(r.amplified_ok for r in rows)} of {len(rows)}"
    writer.csv("dynamics_checks.csv", {
        "check": [c.name for c in checks], "stage": [c.stage for c in checks], "value": [c.value for c in checks],
        "limit": [c.limit for c in checks], "sense": [c.sense for c in checks], "unit": [c.unit for c in checks],
        "margin": [c.margin for c in checks], "pass": [c.passed for c in checks],
        "description": [c.description for c in checks]})
    if figures and spec.figures:
        from bendact_cli.plots import dynamics as pdyn

        er = res.state("erected")
        if out["modes"] is not None:
            writer.figure("modes.png", pdyn.mode_shapes(er.structure.model(), er.x, out["modes"]))
        if out["buckling"]:
            states = {st.name: st for st in res.states}
            writer.figure("buckling_modes.png", pdyn.buckling_shapes(er.structure.model(), states, out["buckling"]))
    return {"checks": checks, "summary": summary}


#: the methods of a prototype run and where they come from (the run report)
METHODS = (
    "Staged engine: geometrically exact (Reissner-Simo) rods, tension-only cables, struts; erection stages "
    "a-e of Fig. 81 with inherited states (thesis ch. 7, app. A); Newton on the same discrete equations as "
    "dynamic relaxation (thesis ch. 3).",
    "Checks: rod stress N/A + |M|/W against fu and fud = fu/3, cable stress against fu, strut buckling "
    "N/N_b,Rd (EN 1993-1-1 6.3.1) per stage and load case (thesis ch. 7).",
)


def writer_report(writer, spec, spec_path, doc, checks: dict) -> None:
    """Stage report.md / report.html: the checks of checks.csv as rows (utilisation <= 1 per stage)."""
    from bendact_cli.io.report import Report, add_report, input_rows, summary_rows
    from bendact_cli.spec.loading import input_units

    groups = []
    for i, stage in enumerate(checks["stage"]):
        rows = []
        for label, key, at in (("rod stress / fud", "rod_utilisation_fud", checks["rod_peak_at"][i]),
                               ("cable stress / fu", "cable_utilisation", ""),
                               ("strut buckling", "strut_buckling_utilisation", checks["strut_buckling_at"][i])):
            u = float(checks[key][i])
            if u == u:  # NaN: no such member in this stage
                rows.append((label, str(at), f"{u:.4g}", "<= 1", f"{100 * (1 - u):+.1f} %", u <= 1.0))
        groups.append((stage, rows))
    add_report(writer, Report("prototype", getattr(spec, "name", None) or Path(spec_path).stem, doc["status"],
                              doc["message"], list(METHODS), input_rows(doc["spec"], input_units(spec)),
                              summary_rows(doc["summary"]), groups))


def prototype_command(spec_path: Path, out: Optional[Path], no_figures: bool, quiet: bool,
                      no_drawing: bool = False) -> int:
    from bendact_cli.design.prototype import build_footbridge, footbridge_report, run_footbridge
    from bendact_cli.spec.loading import load_spec
    from bendact_cli.spec.prototype import PrototypeSpec, params_from_spec

    t0 = time.perf_counter()
    spec = load_spec(spec_path, PrototypeSpec)
    fb = build_footbridge(params_from_spec(spec))
    t1 = time.perf_counter()
    res = run_footbridge(fb)
    t2 = time.perf_counter()
    rep = footbridge_report(fb, res)
    writer = RunOutput(resolve_out_dir("prototype", spec_path, out))
    writer.csv("stages.csv", _stages_table(fb, res))
    for name, cols in _tables(rep).items():
        writer.csv(name, cols)
    checks, ok = _checks(fb, rep)
    fab_summary = {}
    writer.csv("checks.csv", checks)
    wanted = spec.dynamics is not None or spec.buckling or spec.cable_loss is not None
    dyn = _dynamics(spec, fb, res, writer, not no_figures) if res.success and wanted else None
    if dyn is not None:
        ok &= all(c.passed for c in dyn["checks"])
    if res.states:
        last = next((st for st in res.states if st.name == "erected"), res.states[-1])
        x = last.x
        writer.csv("nodes_erected.csv", {"node": list(fb.structure.node_names), "x [m]": x[0], "y [m]": x[1],
                                         "z [m]": x[2]})
        if last.name == "erected":
            fab_summary = _fabrication_outputs(writer, fb, last, spec.fabrication,
                                               spec.fabrication.drawing and not no_drawing)
    if not no_figures and spec.figures and res.states:
        from bendact_cli.plots import prototype as pp

        writer.figure("fig81_erection_stages.png", pp.erection_stages(fb, res))
        writer.figure("fig96_131_rod_section_forces.png", pp.section_forces(fb, res))
        writer.figure("fig99_131_member_axial_forces.png", pp.member_axial_forces(fb, res))
        if rep["cases"]:
            writer.figure("fig114_132_deflected_shapes.png", pp.deflected_shapes(fb, res))
    t3 = time.perf_counter()
    if not res.success:
        status, code = "not_converged", 3
    else:
        status, code = ("ok", 0) if ok else ("checks_failed", 1)
    summary = {**_summary(rep), **fab_summary}
    if dyn is not None:
        summary.update(dyn["summary"])
    doc = result_document("prototype", spec.model_dump(mode="json"), status, summary,
                          {"build": t1 - t0, "analysis": t2 - t1, "output": t3 - t2,
                           **{f"stage_{st.name}": st.wall_time for st in res.states}},
                          res.message, spec_path=str(spec_path),
                          extra={"report": rep, "stages_done": [st.name for st in res.states],
                                 "failed_stage": res.failed_stage})
    writer_report(writer, spec, spec_path, doc, checks)
    writer.json("result.json", doc)
    writer.commit()
    if not quiet:
        for name, row in list(rep["stages"].items()) + list(rep["cases"].items()):
            console.print(f"{name:>14}: N = {row['N'] * KN:7.3f} kN  My = {row['My'] * KN:6.3f}  Mz = {row['Mz'] * KN:6.3f} kN m"
                          f"  cables {row['outer_cable'] * KN:6.3f} / {row['inner_cable'] * KN:6.3f} kN")
        console.print(f"{res.message}; {status}; outputs in {writer.out_dir} ({t2 - t1:.2f} s analysis)")
    if code == 3:
        err_console.print(f"[bold red]error:[/] not converged: {res.message}", soft_wrap=True)
    return code


def register(app: typer.Typer) -> None:
    @app.command("prototype")
    def prototype(
        spec: Path = spec_argument("prototype"),
        out: Optional[Path] = out_option("prototype"),
        figures: bool = figures_option(),
        quiet: bool = quiet_option(),
        no_drawing: bool = typer.Option(False, "--no-drawing", help="Skip drawing.dxf (as fabrication.drawing: false)."),
    ) -> None:
        """The ch. 7 two-arch footbridge: staged erection (Fig. 81), dead load and sandbag load tests,
        checks. Exit 0 all pass, 1 a check fails, 2 bad input, 3 no convergence."""
        run_command(lambda: prototype_command(spec, out, not figures, quiet, no_drawing))
