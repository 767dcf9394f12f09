"""``bendact formfind SPEC``: form-finding of geometrically exact rods (thesis ch. 3).

Reads a formfind spec (see ``bendact_cli/spec/formfind.py`` and the README), converts it into the
plain parameters of :mod:`bendact_cli.design.formfind`, runs the stages and writes
``nodes.csv``, ``elements.csv``, ``history.csv``, ``result.json`` and the figures.

Exit codes: 0 converged; 2 bad spec or impossible model (nothing written); 3 a stage did not
converge or DR stalled (history.csv, nodes.csv, elements.csv of the last state and result.json
with ``status: not_converged`` are written).
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path
from typing import Optional

import typer

from bendact_cli.cli.common import (LazyModule, console, figures_option, is_interactive, out_option, quiet_option,
                                    resolve_out_dir, run_command, spec_argument)
from bendact_cli.errors import ConvergenceError, DesignError, SpecError
from bendact_cli.io.writers import RunOutput, quantity, result_document

np = LazyModule("numpy")  # not imported by `bendact formfind --help` (start-up, issue #14)

_DIRECTOR_INDEX = {"tangent": 0, "a1": 0, "a2": 1, "a3": 2}


# ----------------------------------------------------------------------------------------------
# spec -> plain parameters
# ----------------------------------------------------------------------------------------------
def _nodes_from_csv(spec: "NodesCsv", rod_name: str, n: int, base_dir: Path, where: str):
    """Positions (3, n+1) and frames (3, 3, n+1) of one rod from a formfind nodes.csv."""
    import csv

    path = Path(spec.path)
    if not path.is_absolute():
        path = base_dir / path
    from bendact_cli.io.inputs import MAX_TABLE_BYTES, read_input_text

    text = read_input_text(path, limit=MAX_TABLE_BYTES, what="nodes_csv", key=f"{where}.path")  # bounded, text only
    try:
        rows = list(csv.DictReader(text.splitlines()))
    except csv.Error as exc:
        raise SpecError(f"{path} is not a CSV table ({exc})", key=f"{where}.path") from None
    need = ["rod", "x [m]", "y [m]", "z [m]"] + [f"a{j}{c} [-]" for j in (1, 2, 3) for c in "xyz"]
    if not rows or any(k not in rows[0] for k in need):
        raise SpecError(f"{path} is not a formfind nodes.csv (needs columns {', '.join(need)})", key=f"{where}.path")
    rods = list(dict.fromkeys(r["rod"] for r in rows))
    wanted = spec.rod or (rods[0] if len(rods) == 1 else rod_name)
    sel = [r for r in rows if r["rod"] == wanted]
    if not sel:
        raise SpecError(f"{path} has no rod '{wanted}' (rods: {', '.join(rods)})", key=f"{where}.rod")
    if len(sel) != n + 1:
        raise SpecError(f"rod '{wanted}' in {path} has {len(sel)} nodes; this rod has {n} elements "
                        f"({n + 1} nodes)", key=f"{where}.path")
    try:
        x = np.array([[float(r[f"{c} [m]"]) for r in sel] for c in "xyz"])
        F = np.array([[[float(r[f"a{j}{c} [-]"]) for r in sel] for j in (1, 2, 3)] for c in "xyz"])
    except (ValueError, TypeError) as exc:  # TypeError: a short row (missing fields are None)
        raise SpecError(f"{path}: {exc if isinstance(exc, ValueError) else 'a row has too few fields'}",
                        key=f"{where}.path") from None
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(F))):
        raise SpecError(f"{path}: a position or director is not a finite number", key=f"{where}.path")
    u, _, vt = np.linalg.svd(np.moveaxis(F, 2, 0))        # nearest rotations (printed to 10 digits)
    F = np.moveaxis(u @ vt, 0, 2)
    if np.any(np.linalg.det(np.moveaxis(F, 2, 0)) < 0):
        raise SpecError(f"{path}: a frame is a reflection, not a rotation", key=f"{where}.path")
    return x, F


def _geometry(g, n: int, a2, where: str, rod_name: str = "rod", base_dir: Path = Path(".")):
    from bendact_cli.design import formfind as ff

    if g.kind == "nodes_csv":
        return _nodes_from_csv(g.nodes_csv, rod_name, n, base_dir, f"{where}.nodes_csv")

    if g.kind == "straight":
        return ff.straight_geometry(g.straight.start, g.straight.end, n, a2 if a2 is not None else (0.0, 0.0, 1.0))
    if g.kind == "arc":
        a = g.arc
        return ff.arc_geometry(a.start, a.signed_sweep(), n, normal=a.normal, end=a.end, tangent=a.tangent,
                               radius=a.radius, a2_direction=a2)
    return ff.polyline_geometry(g.points, n, a2 if a2 is not None else (0.0, 0.0, 1.0))


def _frame_target(fs: FrameSpec):
    from bendact_cli.design.formfind import FrameTarget

    if fs.rotate is not None:
        return FrameTarget("rotations", rotations=_rotations(fs.rotate))
    if fs.tangent_angle is not None:
        from bendact_cli.mechanics.rotations import tangent_angle_frame
        from bendact_cli.spec.formfind import TangentAngle

        ta = fs.tangent_angle if isinstance(fs.tangent_angle, TangentAngle) else TangentAngle(angle=fs.tangent_angle)
        return FrameTarget("matrix", matrix=tangent_angle_frame(ta.angle, ta.plane_normal, ta.reference, ta.twist))
    if fs.tangent is not None:
        return FrameTarget("tangent", tangent=np.asarray(fs.tangent, float),
                           a2=None if fs.a2 is None else np.asarray(fs.a2, float))
    if fs.rotation_vector is not None:
        from bendact_cli.mechanics.rotations import expm_so3

        return FrameTarget("matrix", matrix=expm_so3(np.asarray(fs.rotation_vector, float)))
    return FrameTarget("matrix", matrix=np.asarray(fs.matrix, float))


def _rotations(rotations) -> tuple:
    from bendact_cli.spec.formfind import axis_vector

    out = []
    for r in rotations:
        kind, v = axis_vector(r.axis)
        out.append((int(v), float(r.angle)) if kind == "director" else (np.asarray(v, float), float(r.angle)))
    return tuple(out)


def _hold(value, names) -> tuple:
    if value == "fixed":
        return (True, True, True)
    if value == "free":
        return (False, False, False)
    return tuple(n in value for n in names)


def problem_from_spec(spec: FormfindSpec, base_dir: Path | str = "."):
    """Convert a validated spec into a :class:`~bendact_cli.design.formfind.FormfindProblem`;
    ``base_dir``: folder that relative file paths in the spec are read from (the spec's folder)."""
    base_dir = Path(base_dir)
    from bendact_cli.design import formfind as ff
    from bendact_cli.spec.formfind import resolve_at

    rods = []
    by_name = {r.name: r for r in spec.rods}
    for i, r in enumerate(spec.rods):
        where = f"rods[{i}]"
        sec = r.section
        G = sec.shear_modulus
        try:
            if sec.shape is None:
                props = ff.SectionProperties(sec.A, sec.AQ2, sec.AQ3, sec.J, sec.I2, sec.I3, sec.E, G,
                                             sec.density or 0.0)
            else:
                dims = {k: getattr(sec, k) for k in ("b", "h", "De", "t", "D") if getattr(sec, k) is not None}
                props = ff.section_properties(sec.shape, sec.E, G, sec.density or 0.0, **dims)
        except DesignError as exc:
            raise DesignError(exc.message, key=f"{where}.{exc.key or 'section'}") from None
        a2 = r.a2_direction
        x0, F0 = _geometry(r.geometry, r.n_elements, a2, f"{where}.geometry", r.name, base_dir)
        if isinstance(r.rest_shape, str):
            rest = r.rest_shape
        else:
            rest = _geometry(r.rest_shape, r.n_elements, a2, f"{where}.rest_shape", r.name, base_dir)
        a2_dir = np.asarray(a2 if a2 is not None else (r.geometry.arc.normal if r.geometry.kind == "arc"
                                                        else (0.0, 0.0, 1.0)), float)
        rods.append(ff.rod_input(r.name, x0, F0, props, length=r.length, rest=rest, a2_direction=a2_dir,
                                 initial_frames=r.initial_frames))

    def node(at, where):
        try:
            return resolve_at(at, by_name, where)
        except ValueError as exc:  # already validated; kept for safety
            raise SpecError(str(exc), key=where) from None

    supports = []
    for k, s in enumerate(spec.supports):
        rod, idx = node(s.at, f"supports[{k}].at")
        hold = _hold(s.translation, ("ux", "uy", "uz")) + _hold(s.rotation, ("wx", "wy", "wz"))
        supports.append(ff.SupportInput(rod, idx, hold, None if s.position is None else np.asarray(s.position),
                                        None if s.frame is None else _frame_target(s.frame),
                                        label=f"supports[{k}]"))

    def loads(lst, prefix):
        out = []
        for k, ld in enumerate(lst):
            rod, idx = node(ld.at, f"{prefix}[{k}].at")
            out.append(ff.LoadInput(rod, idx, np.asarray(ld.force, float), np.asarray(ld.moment, float)))
        return tuple(out)

    stages = []
    for j, st in enumerate(spec.stages):
        motions = []
        for k, m in enumerate(st.motions):
            rod, idx = node(m.at, f"stages[{j}].motions[{k}].at")
            frame, base = None, "current"
            if m.rotate is not None:
                frame = ff.FrameTarget("rotations", rotations=_rotations(m.rotate))
            elif m.frame is not None:
                frame, base = _frame_target(m.frame), "initial"
            motions.append(ff.MotionInput(rod, idx, frame=frame, frame_base=base,
                                          move=None if m.move is None else np.asarray(m.move, float),
                                          position=None if m.position is None else np.asarray(m.position, float),
                                          label=f"stages[{j}].motions[{k}]"))
        stages.append(ff.StageInput(st.name, tuple(motions),
                                    None if st.loads is None else loads(st.loads, f"stages[{j}].loads"),
                                    _steps(st.load_steps)))
    sv = spec.solver
    if sv.method == "dr":
        d = sv.dr
        settings = dict(dt=d.dt, beta=d.beta, mass_factor=d.mass_factor, mass=d.mass, damping=d.damping,
                        max_steps=d.max_steps, energy_tol=d.energy_tol, residual_tol=d.residual_tol,
                        snapshot_steps=tuple(d.snapshot_steps), history_every=d.history_every,
                        record_energy=d.record_energy,
                        max_step_rotation="auto" if d.max_step_rotation is None else d.max_step_rotation,
                        inertia_update_every=d.inertia_update_every,
                        stall_resets={None: "auto", "off": None}.get(d.stall_resets, d.stall_resets))
        if d.viscous_damping is not None:
            settings["viscous_damping"] = d.viscous_damping
    else:
        nw = sv.newton
        settings = dict(load_steps=_steps(nw.load_steps), tol=nw.tol, max_iterations=nw.max_iterations,
                        line_search=nw.line_search, adaptive=nw.adaptive)
    return ff.FormfindProblem(rods=tuple(rods), supports=tuple(supports), stages=tuple(stages),
                              solver=ff.SolverInput(sv.method, settings), loads=loads(spec.loads, "loads"),
                              theory=None if spec.theory is None else spec.theory.kind,
                              theory_rod=None if spec.theory is None else spec.theory.rod,
                              gravity=None if spec.gravity is None else np.asarray(spec.gravity, float),
                              joints=tuple(_joint(j, k, node) for k, j in enumerate(spec.joints)),
                              up=None if spec.up is None else np.asarray(spec.up, float))


def _joint(j, k, node):
    from bendact_cli.design.formfind import JointInput

    (ra, na), (rb, nb) = node(j.between[0], f"joints[{k}].between[0]"), node(j.between[1], f"joints[{k}].between[1]")
    return JointInput(ra, na, rb, nb, j.kind, j.stiffness_factor, label=f"joints[{k}]")


def _steps(v):
    if v is None:
        return None
    if isinstance(v, int):
        return int(v)
    return tuple(float(a) for a in v)


# ----------------------------------------------------------------------------------------------
# outputs
# ----------------------------------------------------------------------------------------------
_NODE_UNITS = {"rod": "", "node": "", "s": "m", "x": "m", "y": "m", "z": "m", "rotvec_x": "rad",
               "rotvec_y": "rad", "rotvec_z": "rad", "Rx": "N", "Ry": "N", "Rz": "N", "RMx": "N m",
               "RMy": "N m", "RMz": "N m"}
_ELEMENT_UNITS = {"rod": "", "element": "", "s": "m", "Gamma1": "-", "Gamma2": "-", "Gamma3": "-",
                  "K1": "1/m", "K2": "1/m", "K3": "1/m", "N": "N", "V2": "N", "V3": "N",
                  "T": "N m", "M2": "N m", "M3": "N m"}
_HISTORY_UNITS = {"step": "", "stage": "", "stage_step": "", "kinetic_translational": "J",
                  "kinetic_rotational": "J", "kinetic_energy": "J", "curve_length": "m", "residual_norm": "-",
                  "strain_energy": "J", "load_factor": "", "iteration": "", "time": "s"}


def _header(name: str, units: dict) -> str:
    u = units.get(name)
    if u is None and name[:2] in ("a1", "a2", "a3"):
        u = "-"
    return f"{name} [{u}]" if u else name


def _columns(table: dict, units: dict) -> dict:
    return {_header(k, units): v for k, v in table.items()}


def _reference_comparison(result, reference) -> dict:
    if reference is None:
        return {}
    p = np.asarray(reference.points, float).T
    if p.shape[1] != result.x.shape[1]:
        return {"reference_node_count_mismatch": (True, "")}
    d = np.linalg.norm(result.x - p, axis=0)
    span = float(np.max(np.ptp(p, axis=1)))
    return {"reference_max_node_distance": (float(np.max(d)), "m"),
            "reference_max_node_distance_over_span": (float(np.max(d)) / span if span > 0 else float("nan"), "")}


def _write(out: RunOutput, spec, spec_path, result, status: str, message: str, timings: dict,
           figures: bool, unit: str) -> None:
    out.csv("nodes.csv", _columns(result.nodes, _NODE_UNITS))
    out.csv("elements.csv", _columns(result.elements, _ELEMENT_UNITS))
    if result.history:
        out.csv("history.csv", _columns(result.history, _HISTORY_UNITS))
    summary = dict(result.summary)
    summary.update(_reference_comparison(result, spec.reference))
    summary.update(structural_summary(spec, result))
    doc_summary = {k: v if isinstance(v, (bool, str, np.bool_)) else quantity(v, u) for k, (v, u) in summary.items()}
    doc_summary["stages"] = [{"name": o.name, "success": o.success, "status": o.status, "message": o.message,
                              "iterations": o.iterations, "wall_time_s": o.wall_s} for o in result.stages]
    t_fig = time.perf_counter()
    if figures:
        from bendact_cli.plots.formfind import all_figures

        ref = None if spec.reference is None else {"points": spec.reference.points, "label": spec.reference.label}
        for name, fig in all_figures(result, ref, unit, title=spec.title).items():
            out.figure(name, fig)
    timings = dict(timings, figures=time.perf_counter() - t_fig)
    doc = result_document("formfind", spec.model_dump(mode="json"), status, doc_summary, timings, message,
                          spec_path=str(spec_path))
    from bendact_cli.io.report import Report, add_report, input_rows, summary_rows
    from bendact_cli.spec.loading import input_units

    notes = [f"stage {o['name']}: {o['status']}, {o['iterations']} iterations/steps"
             + (f" ({o['message']})" if o["message"] else "") for o in doc_summary["stages"]]
    add_report(out, Report("formfind", getattr(spec, "name", None) or Path(spec_path).stem, status, message,
                           list(METHODS[spec.solver.method]), input_rows(doc["spec"], input_units(spec)),
                           summary_rows(doc["summary"]), notes=notes))
    out.json("result.json", doc)


#: the methods of a formfind run by solver, and where they come from (the run report)
METHODS = {
    "dr": ("Rod: geometrically exact (Reissner-Simo) two-node elements, 6 DoF per node, strains from the relative "
           "rotation at the midpoint (thesis ch. 3, eqs. 30-38), end forces from the discretised virtual work (eq. 29).",
           "Solver: dynamic relaxation with kinetic damping, translational and rotational masses and the spatial "
           "spin update of the frames (thesis ch. 3, eqs. 39-48)."),
    "newton": ("Rod: geometrically exact (Reissner-Simo) two-node elements, 6 DoF per node, strains from the "
               "relative rotation at the midpoint (thesis ch. 3, eqs. 30-38), end forces from the discretised "
               "virtual work (eq. 29).",
               "Solver: Newton with load stepping on the same discrete equations as dynamic relaxation "
               "(the implicit reference of thesis ch. 3)."),
}


def _fibre_stress(sec, props, N, M2, M3):
    """Largest normal stress |N|/A + bending at the extreme fibre (n,) [Pa] of a named section, or None
    for a section given by its properties only (no fibre distance).  Rectangle: b along a2, h along a3
    (M2 about a2 stresses the fibres at h/2); CHS and circle: the resultant moment at the radius."""
    if sec.shape == "rectangle":
        return np.abs(N) / props.A + np.abs(M2) * (0.5 * sec.h) / props.I2 + np.abs(M3) * (0.5 * sec.b) / props.I3
    if sec.shape in ("chs", "circle"):
        R = 0.5 * (sec.De if sec.shape == "chs" else sec.D)
        return np.abs(N) / props.A + np.hypot(M2, M3) * R / props.I2
    return None


def structural_summary(spec, result) -> dict:
    """Support reactions and peak section forces / stress of the equilibrium: name -> (value, unit).

    ``supports[k]_reaction_force`` (3,) [N] and ``_moment`` (3,) [N m] at each support node (global
    axes), their sum ``reaction_force_sum``; ``peak_moment`` [N m] (resultant of M2, M3, at the Gauss
    points) with its rod and arc length ``peak_moment_rod``, ``peak_moment_s`` [m], ``peak_axial_force``
    [N] (the N of largest magnitude, tension +); for named sections
    ``peak_stress`` [Pa] = |N|/A + the bending stress at the extreme fibre, and ``peak_strain`` = that
    stress / E (to compare with the material's fu/E: the utilisation of a bending-active rod; the
    formfind spec has no strength), with ``peak_stress_rod`` and ``peak_stress_s`` [m]."""
    from bendact_cli.design import formfind as ff
    from bendact_cli.spec.formfind import resolve_at

    out: dict = {}
    by_name = {r.name: r for r in spec.rods}
    layout = {L.name: L for L in result.layouts}
    total = np.zeros(3)
    for k, sup in enumerate(spec.supports):
        rod, idx = resolve_at(sup.at, by_name, f"supports[{k}].at")
        node = int(layout[rod].nodes[idx])
        r = np.asarray(result.reactions[:, node], float)
        out[f"supports[{k}]_reaction_force"] = (r[:3], "N")
        out[f"supports[{k}]_reaction_moment"] = (r[3:], "N m")
        total += r[:3]
    if spec.supports:
        out["reaction_force_sum"] = (total, "N")
    el = result.elements
    M = np.hypot(el["M2"], el["M3"])
    if M.size:
        i = int(np.argmax(M))
        out["peak_moment"] = (float(M[i]), "N m")
        out["peak_moment_rod"] = (str(el["rod"][i]), "")
        out["peak_moment_s"] = (float(el["s"][i]), "m")
        j = int(np.argmax(np.abs(el["N"])))
        out["peak_axial_force"] = (float(el["N"][j]), "N")
    best = None
    for r in spec.rods:
        if r.section.shape is None:
            continue
        sec = r.section
        dims = {k: getattr(sec, k) for k in ("b", "h", "De", "t", "D") if getattr(sec, k) is not None}
        props = ff.section_properties(sec.shape, sec.E, sec.shear_modulus, 0.0, **dims)
        sel = np.asarray(el["rod"]) == r.name
        sigma = _fibre_stress(sec, props, el["N"][sel], el["M2"][sel], el["M3"][sel])
        if sigma is None or not sigma.size:
            continue
        i = int(np.argmax(sigma))
        if best is None or sigma[i] > best[0]:
            best = (float(sigma[i]), float(sigma[i] / sec.E), r.name, float(el["s"][sel][i]))
    if best is not None:
        out["peak_stress"] = (best[0], "Pa")
        out["peak_strain"] = (best[1], "")
        out["peak_stress_rod"] = (best[2], "")
        out["peak_stress_s"] = (best[3], "m")
    return out


def _print_summary(result, out_dir: Path, unit: str, spec=None) -> None:
    s = result.summary
    sc = {"m": 1.0, "mm": 1e3, "cm": 1e2, "in": 1 / 0.0254, "ft": 1 / 0.3048}[unit]
    keys = [k for k in ("steps", "iterations", "curve_length", "target_length", "branch", "midspan_height",
                        "up_direction",
                        "theory_midspan_height", "midspan_height_error_pct", "start_angle_to_chord",
                        "end_angle_to_chord", "end_node_position", "mid_offset_over_length",
                        "residual_norm", "wall_time_solver") if k in s]
    from rich.table import Table

    table = Table(title="bendact formfind", show_header=True, header_style="bold")
    table.add_column("quantity")
    table.add_column("value", justify="right")

    us = unit in ("in", "ft")                        # US lengths with US forces (lbf), as the figures
    lbf = 4.4482216152605

    def row(k, v, u):
        if u == "m":
            v, u = np.asarray(v) * sc, unit
        elif u == "N" and us:
            v, u = np.asarray(v) / lbf, "lbf"
        elif u == "N m" and unit != "m":
            v, u = np.asarray(v) * sc / (lbf if us else 1.0), f"{'lbf' if us else 'N'} {unit}"
        elif u == "Pa":
            v, u = (np.asarray(v) / 6894.757, "psi") if us else (np.asarray(v) / 1e6, "MPa")
        if np.ndim(v):
            text = "(" + ", ".join(f"{c:.5g}" for c in np.asarray(v, float)) + f") {u}"
        elif isinstance(v, (float, int, np.floating, np.integer)):
            text = f"{v:.6g} {u}"
        else:
            text = f"{v} {u}"
        table.add_row(k, text.strip())

    for k in keys:
        row(k, *s[k])
    if spec is not None:
        for k, (v, u) in structural_summary(spec, result).items():
            row(k, v, u)
    console.print(table)
    console.print(f"outputs written to {out_dir}")


#: environment variable: seconds between the progress lines off a terminal (default 5)
PROGRESS_INTERVAL_ENV = "BENDACT_PROGRESS_INTERVAL"


def _progress_interval() -> float:
    raw = os.environ.get(PROGRESS_INTERVAL_ENV, "")
    try:
        value = float(raw) if raw.strip() else 5.0
    except ValueError:
        raise SpecError(f"{PROGRESS_INTERVAL_ENV}={raw!r} is not a number of seconds",
                        key=PROGRESS_INTERVAL_ENV) from None
    if not value >= 0.0:
        raise SpecError(f"{PROGRESS_INTERVAL_ENV} must be >= 0 s, got {raw!r}", key=PROGRESS_INTERVAL_ENV)
    return value


def _progress_text(stage: str, step: int, residual: float, energy: float) -> str:
    return f"stage {stage}: step {step}, residual {residual:.3e}, kinetic energy {energy:.3e} J"


def _live_progress(status, what: str, every: float = 0.1):
    """Progress callback updating the rich status line (at most every ``every`` s)."""
    last = [-math.inf]

    def report(stage, step, residual, energy):
        now = time.monotonic()
        if now - last[0] >= every:
            last[0] = now
            status.update(f"{what}: {_progress_text(stage, step, residual, energy)}")

    return report


def _plain_progress(interval: float):
    """Progress callback printing one plain line on stderr every ``interval`` s (off a terminal:
    logs and CI get a sign of life from long runs)."""
    start = time.monotonic()
    last = [start]

    def report(stage, step, residual, energy):
        now = time.monotonic()
        if now - last[0] >= interval:
            last[0] = now
            sys.stderr.write(f"formfind {now - start:7.1f} s: {_progress_text(stage, step, residual, energy)}\n")
            sys.stderr.flush()

    return report


def formfind(
    spec_path: Path = spec_argument("formfind"),
    out: Optional[Path] = out_option("formfind"),
    figures: bool = figures_option(),
    quiet: bool = quiet_option(),
) -> None:
    """Form-find rods with the geometrically exact rod model by dynamic relaxation or Newton (thesis ch. 3).

    Progress (step, residual, kinetic energy) shows as a live line on a terminal and as a line on stderr every BENDACT_PROGRESS_INTERVAL seconds (default 5) otherwise. Exit codes: 0 converged, 2 bad input (nothing written), 3 not converged (the last state is written)."""

    def body() -> int:
        from bendact_cli.spec.formfind import FormfindSpec
        from bendact_cli.spec.loading import load_spec

        t0 = time.perf_counter()
        spec = load_spec(spec_path, FormfindSpec)
        problem = problem_from_spec(spec, Path(spec_path).parent)
        t1 = time.perf_counter()
        from bendact_cli.design.formfind import run_formfind

        out_dir = resolve_out_dir("formfind", spec_path, out)
        unit = spec.report_length_unit
        what = (f"form-finding with {spec.solver.method} ({sum(r.n_elements for r in spec.rods)} elements, "
                f"{max(len(spec.stages), 1)} stage(s))")
        try:
            if is_interactive() and not quiet:
                with console.status(f"{what} ...") as status:
                    result = run_formfind(problem, progress=_live_progress(status, what))
            elif not quiet:
                result = run_formfind(problem, progress=_plain_progress(_progress_interval()))
            else:
                result = run_formfind(problem)
        except ConvergenceError as exc:
            if exc.result is not None:
                run = RunOutput(out_dir)
                _write(run, spec, spec_path, exc.result, "not_converged", exc.message,
                       {"setup": t1 - t0, "solve": time.perf_counter() - t1}, False, unit)
                run.commit()
            raise
        t2 = time.perf_counter()
        run = RunOutput(out_dir)
        _write(run, spec, spec_path, result, "ok", result.message, {"setup": t1 - t0, "solve": t2 - t1},
               figures, unit)
        run.commit()
        if not quiet:
            _print_summary(result, out_dir, unit, spec)
        return 0

    run_command(body)


def register(app: typer.Typer) -> None:
    app.command("formfind")(formfind)
