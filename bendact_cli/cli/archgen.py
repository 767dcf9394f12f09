"""``bendact archgen SPEC``: tied-arch shapes from closed-form elastica segments (thesis ch. 4).

Reads an archgen spec (``bendact_cli/spec/archgen.py``, README section ``bendact archgen``),
generates the design (:func:`bendact_cli.design.archgen.generate_arch`) and writes
``design.json``, ``rod.csv``, ``cables.csv``, ``deviators.csv``, ``result.json`` and the figures.

Exit codes: 0 ok (geometry warnings, if any, on stderr and in ``result.json`` / ``design.json``);
2 bad spec or impossible configuration, including a drawn geometry that cannot exist (a cable
segment running backwards, crossings, the rod below its cables; nothing written); 3 the root finder of a
constrained problem did not converge (only ``result.json`` with ``status: not_converged`` and the
solver report is written).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from bendact_cli.cli.common import (LazyModule, console, err_console, escape, figures_option, out_option, quiet_option,
                                    resolve_out_dir, run_command, spec_argument)
from bendact_cli.errors import BendactError, ConvergenceError, DesignError, SpecError
from bendact_cli.io.writers import RunOutput, quantity, result_document

np = LazyModule("numpy")  # not imported by `bendact archgen --help` (start-up, issue #14)


def _summary(design) -> dict:
    return {
        "span": quantity(design.span, "m"),
        "rise": quantity(design.rise, "m"),
        "rise_to_span": quantity(design.rise_to_span, "-"),
        "rod_length": quantity(design.rod_length, "m"),
        "cable_sag": quantity(design.cable_sag, "m"),
        "T0": quantity(design.T0, "N"),
        "T_max": quantity(float(np.max(design.T)), "N"),
        "deviator_force_max_abs": quantity(float(np.max(np.abs(design.deviator_force))), "N"),
        "moment_max_abs": quantity(float(np.max(np.abs(design.samples["M"]))), "N m"),
        "critical_length_0": quantity(float(design.critical_length[0]), "m"),
        "EI_0": quantity(float(design.EI[0]), "N m^2"),
        "k": quantity(design.k.tolist(), "-"),
        "n_sections": quantity(design.n_sections, "-"),
    }


def write_outputs(out: RunOutput, design, spec, spec_path: str, timings: dict, figures: bool = True) -> None:
    """Stage every output of a successful run in ``out`` (the figures if the spec's ``output.figures``
    and ``figures``, the --figures/--no-figures flag, both ask for them)."""
    from bendact_cli.design.archgen import design_to_document

    sm = design.samples
    out.json("design.json", design_to_document(design, spec.method))
    out.csv("rod.csv", {
        "section": sm["section"], "s [m]": sm["s"], "x [m]": sm["x"], "y [m]": sm["y"],
        "theta [rad]": sm["theta"], "kappa [1/m]": sm["kappa"], "N [N]": sm["N"], "V [N]": sm["V"],
        "M [N m]": sm["M"], "omega [-]": sm["omega"],
    })
    cn = design.cable_nodes
    n = design.n_sections
    out.csv("cables.csv", {
        "cable": np.arange(n), "x_start [m]": cn[0, :-1], "y_start [m]": cn[1, :-1],
        "x_end [m]": cn[0, 1:], "y_end [m]": cn[1, 1:],
        "length [m]": np.hypot(np.diff(cn[0]), np.diff(cn[1])), "force [N]": design.T,
        "angle [rad]": design.cable_angle,
    })
    rn = design.rod_nodes
    out.csv("deviators.csv", {
        "joint": np.arange(1, n), "x_rod [m]": rn[0, 1:-1], "y_rod [m]": rn[1, 1:-1],
        "x_cable [m]": cn[0, 1:-1], "y_cable [m]": cn[1, 1:-1], "length [m]": design.deviator_length,
        "force [N]": design.deviator_force, "Q [N]": design.Q,
        "kind": np.array(["strut" if f < 0 else "tie" for f in design.deviator_force]),
    })
    if spec.output.figures and figures:
        t0 = time.perf_counter()
        from bendact_cli.plots import archgen as figs

        label = spec.name or Path(spec_path).stem
        unit = "m" if (spec.scale is not None and (spec.scale.critical_length or spec.scale.span)) else "model units"
        out.figure(spec.output.elevation_figure, figs.elevation(design, f"{label}: elevation", unit=unit))
        force_unit = "N" if (spec.scale is not None and (spec.scale.EI or spec.scale.T0)) else "model units"
        out.figure(spec.output.force_polygon_figure, figs.force_polygon(design, f"{label}: force polygon",
                                                                        unit=force_unit))
        out.figure(spec.output.elastica_family_figure, figs.elastica_family(design))
        timings["figures"] = time.perf_counter() - t0
    from bendact_cli.io.report import REPORT_HTML, REPORT_MD, Report, add_report, input_rows, summary_rows
    from bendact_cli.spec.loading import input_units

    doc = result_document(
        "archgen", spec.model_dump(mode="json"), "ok", _summary(design), timings,
        message=design.message, spec_path=str(spec_path),
        extra={"outputs": sorted(set(out.names) | {"result.json", REPORT_MD, REPORT_HTML}), "solver": design.solver,
               "warnings": list(design.warnings)})
    results, notes = summary_rows(doc["summary"]), list(design.warnings)
    if not (spec.scale is not None and (spec.scale.critical_length or spec.scale.span)):
        results = [(k, v, None) for k, v, _ in results]  # not SI: shown as computed
        notes.append("No scale given: lengths, forces and moments are in the model units of the spec.")
    add_report(out, Report("archgen", spec.name or Path(spec_path).stem, "ok", design.message,
                           [METHODS[spec.method]], input_rows(doc["spec"], input_units(spec)), results, notes=notes))
    out.json("result.json", doc)


_ELASTICA = ("Rod: one inflexional elastica segment in closed form per cable section (Love; thesis ch. 4, "
             "eqs. 50-64), joined with continuous tangents; force polygon (eqs. 65, 70-71), tangent compatibility "
             "(eq. 72) and moment equilibrium (eq. 68) give each section's k")
#: the method of each archgen variant, with its thesis reference (the run report)
METHODS = {
    "direct": _ELASTICA + " - direct method: node angles given (thesis ch. 4).",
    "perpendicular": _ELASTICA + " - deviators perpendicular to the rod (thesis ch. 4).",
    "symmetric": _ELASTICA + " - symmetric arch, unknown angles solved for perpendicular deviators (thesis ch. 4).",
    "constrained": _ELASTICA + " - constrained variant: unknown angles solved for the given constraints "
                               "(thesis ch. 4).",
}


def _with_line(exc: DesignError, spec_path: Path, spec) -> BendactError:
    """Attach the YAML line of the spec key an engine error names (when it is in the file)."""
    import re

    from bendact_cli.spec.loading import read_yaml

    key = exc.key or ""
    key = key.removeprefix("brackets.")
    if key == "k0" and spec.theta_inflexion0 is not None:
        key = "theta_inflexion0"
    m = re.fullmatch(r"([A-Za-z_0-9]+)(?:\[(\d+)\])?", key)
    if not m:
        return exc
    loc: tuple = (m.group(1),)
    if m.group(2) is not None:
        loc += (int(m.group(2)),)
    try:
        _, lines = read_yaml(spec_path)
    except BendactError:
        return exc
    for depth in (len(loc), 1):
        if loc[:depth] in lines:
            if depth < len(loc) and isinstance(getattr(spec, loc[0], None), list):
                return exc       # an index of the full (mirrored) structure, not of the spec list
            return SpecError(exc.message, key=exc.key, line=lines[loc[:depth]])
    return exc


def register(app: typer.Typer) -> None:
    @app.command("archgen")
    def archgen(
        spec_path: Path = spec_argument("archgen"),
        out: Optional[Path] = out_option("archgen"),
        figures: bool = figures_option(),
        quiet: bool = quiet_option(),
    ) -> None:
        """Tied-arch shape and self-stress state from elastica segments (thesis ch. 4).

        Writes design.json, rod.csv, cables.csv, deviators.csv, result.json and figures.
        Exit codes: 0 ok, 2 bad input (nothing written), 3 root finding did not converge.
        """

        def body() -> int:
            from bendact_cli.design.archgen import generate_arch
            from bendact_cli.spec.archgen import ArchgenSpec, problem_from_spec
            from bendact_cli.spec.loading import load_spec

            t0 = time.perf_counter()
            spec = load_spec(spec_path, ArchgenSpec)
            problem, scale, pps = problem_from_spec(spec)
            out_dir = resolve_out_dir("archgen", spec_path, out)
            try:
                design = generate_arch(problem, points_per_segment=pps, scale=scale)
            except DesignError as exc:
                raise _with_line(exc, spec_path, spec) from None
            except ConvergenceError as exc:
                run = RunOutput(out_dir)
                run.json("result.json", result_document(
                    "archgen", spec.model_dump(mode="json"), "not_converged", {},
                    {"total": time.perf_counter() - t0}, message=exc.one_line(), spec_path=str(spec_path),
                    extra={"solver": exc.result}))
                run.commit()
                raise
            timings = {"generate": time.perf_counter() - t0}
            run = RunOutput(out_dir)
            write_outputs(run, design, spec, str(spec_path), timings, figures)
            run.commit()
            for text in design.warnings:
                err_console.print(f"[bold yellow]warning:[/] {escape(text)}", soft_wrap=True)
            unit = "m" if scale is not None and scale.length_by else "(model units)"
            if quiet:
                return 0
            console.print(f"archgen: {design.message}; span {design.span:.6g} {unit}, rise/span "
                          f"{design.rise_to_span:.4g}, k = {np.array2string(design.k, precision=4)} "
                          f"-> {out_dir}", soft_wrap=True)
            return 0

        run_command(body)
