"""``bendact sweep SPEC.yaml``: design diagrams over a parameter grid.

Parse -> resolve the grid (SI) -> run the sweep engine (``--workers N``) -> write ``grid.csv``
(long format), ``result.json`` and the figures named in the spec.  A checkpoint
(``.sweep_checkpoint.jsonl`` in the output folder) is appended as chunks finish, so an interrupted
run can be continued with ``--resume``; it is removed once the outputs are committed.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Optional

import typer

from bendact_cli.cli.common import (LazyModule, console, figures_option, is_interactive, out_option, quiet_option,
                                    resolve_out_dir, resume_option, run_command, scheduler_option, cluster_option,
                                    spec_argument, workers_option)
from bendact_cli.errors import EXIT_NOT_CONVERGED, SpecError

np = LazyModule("numpy")  # not imported by `bendact sweep --help` (start-up, issue #14)

CHECKPOINT = ".sweep_checkpoint.jsonl"


def build_verify_problem(data: dict, spec_path: str | None = None):
    """Base-case builder of the ``verify`` sweep kind: validate a verify spec dict and convert it
    (module-level so that worker processes can unpickle it).

    The optimiser and the sweeps call it once per genome / point with specs that differ only in a few
    numbers, mostly the members (rod section, deviator lengths, cable size). A spec whose every other
    key is that of a spec built before (:func:`_member_key`) takes :func:`_member_problem`: only
    ``rod.section``, ``deviators``, ``cables`` and ``activation`` are validated (the same pydantic models
    as in the full validation) and only what depends on them is converted; anything else takes the full
    path, and so does any spec that fails there, so an error is reported with the same key and message."""
    key = _member_key(data, spec_path)
    if key is not None:
        template = _TEMPLATES.get(key)
        if template is not None:
            problem = _member_problem(template, data)
            if problem is not None:
                return problem
    from bendact_cli.cli.verify import problem_from_spec
    from bendact_cli.spec.loading import validate_data
    from bendact_cli.spec.verify import VerifySpec

    spec = validate_data(data, VerifySpec, source="base verify spec")
    problem = problem_from_spec(spec, Path(spec_path) if spec_path else None)
    if key is not None and spec.design_json is None and spec.deviators is not None \
            and spec.activation is not None and not spec.added_members:
        if len(_TEMPLATES) >= _MAX_TEMPLATES:   # (a few bases at once: the trial and final specs of an activation rule)
            _TEMPLATES.pop(next(iter(_TEMPLATES)))
        _TEMPLATES[key] = _Template(spec, problem)
    return problem


#: full validations kept as templates of :func:`build_verify_problem`'s member path, by :func:`_member_key`
_TEMPLATES: dict = {}
_MAX_TEMPLATES = 8
_MEMBER_KEYS = {"rod": ("section",), "deviators": ("lengths",), "cables": ("diameter", "slenderness_ratio")}


def _member_key(data, spec_path):
    """What a verify spec dict is besides its members: the dict without ``rod.section``,
    ``deviators.lengths``, ``cables.diameter`` / ``slenderness_ratio`` and ``activation`` (the optimiser's
    critical-length trials change T0), pickled with ``spec_path`` (the bytes tell 1 from 1.0 and True,
    which == does not); None if the dict is not of that shape (or holds something that does not pickle)."""
    import pickle  # (here: not for `bendact sweep --help`)

    if type(data) is not dict:
        return None
    rest = dict(data)
    for block, keys in _MEMBER_KEYS.items():
        sub = data.get(block)
        if type(sub) is not dict:
            return None
        rest[block] = {k: v for k, v in sub.items() if k not in keys}
    rest.pop("activation", None)
    try:
        return pickle.dumps((spec_path, rest), protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:   # (any object a YAML loader or a caller may have put there: the full path)
        return None


class _Template:
    """A fully validated and converted verify spec, with what :func:`_member_problem` reads of it."""

    def __init__(self, spec, problem):
        from pydantic import ValidationError

        from bendact_cli.cli.verify import _cable_loss_options, _dynamics_spec, _member_info, _members
        from bendact_cli.design.tied_arch import TiedArchParams
        from bendact_cli.errors import BendactError
        from bendact_cli.spec.verify import ActivationSpec, CableSpec, DeviatorSpec, RodSection

        self.spec, self.problem = spec, problem
        # (imported once here, not per genome: ~1 us per from-import)
        self.modules = (ValidationError, _cable_loss_options, _dynamics_spec, _member_info, _members,
                        TiedArchParams, BendactError, ActivationSpec, CableSpec, DeviatorSpec, RodSection)


def _member_problem(template: _Template, data):
    """The VerifyProblem of ``data`` from the template of a spec equal to ``data`` but for the members:
    ``problem_from_spec``'s member-dependent steps (cli/verify.py ``_members``, ``_member_info``; the rest
    of the problem is the template's: its load cases, criteria, options, stability are immutable and do not
    depend on the members). None (the caller takes the full path, which reports any error) for what it does
    not handle: a section other than a CHS by De, a member block that does not validate, a conversion that
    raises."""
    (ValidationError, _cable_loss_options, _dynamics_spec, _member_info, _members, TiedArchParams, BendactError,
     ActivationSpec, CableSpec, DeviatorSpec, RodSection) = template.modules
    spec, base = template.spec, template.problem
    try:
        rs = RodSection.model_validate(data["rod"]["section"])
        dev = DeviatorSpec.model_validate(data["deviators"])
        cs = CableSpec.model_validate(data["cables"])
        act = ActivationSpec.model_validate(data["activation"])   # (absent or None: the full path)
    except (ValidationError, KeyError, TypeError):
        return None
    if rs.shape != "chs" or rs.De is None or dev.positions != spec.deviators.positions:
        return None
    p0 = base.params
    try:
        L = spec.rod.length
        h_dev = list(dev.lengths)
        seg = base.info["segment_length"][0]
        section, EI, EA, GA, lam_rod, d, rope, perpendicular, target, cable_forces = _members(
            spec, rs, cs, act, L, p0.deviator_positions, h_dev, seg, None, {})
        params = TiedArchParams(
            rod_length=L, EI=EI, EA=EA, GA=GA, deviator_positions=p0.deviator_positions,
            deviator_lengths=tuple(h_dev), cable_EA=rope.EA, cable_forces=cable_forces,
            cable_breaking_force=rope.breaking_force, deviator_EA=p0.deviator_EA, deviator_joint=p0.deviator_joint,
            deviator_EI=p0.deviator_EI, elements_per_segment=p0.elements_per_segment, perpendicular=perpendicular,
            rise_to_span=target, rod_mass_per_length=spec.rod.material.density * section.A
            if spec.rod.self_weight else 0.0, initial_shape=None, supports=p0.supports, added_members=())
        return replace(base, params=params, rod_section=section, cable=rope,
                       info=_member_info(section, EI, seg, lam_rod, d, rope),
                       dynamics=_dynamics_spec(spec, section, rope, L),
                       cable_loss=_cable_loss_options(spec, section, rope))
    except (BendactError, ArithmeticError, ValueError):
        return None


def _verify_evaluator(base_data=None, base_path=None):
    from functools import partial

    from bendact_cli.design.sweep import VerifySpecEvaluator

    if not isinstance(base_data, dict):
        raise SpecError("the base verify spec must be a mapping", key="base.spec")
    return VerifySpecEvaluator(base_data, partial(build_verify_problem, spec_path=base_path))


def build_archgen_problem(data: dict):
    """Base-case builder of the ``archgen`` sweep kind: (ArchProblem, Scale | None, points per segment)."""
    from bendact_cli.spec.archgen import ArchgenSpec, problem_from_spec
    from bendact_cli.spec.loading import validate_data

    return problem_from_spec(validate_data(data, ArchgenSpec, source="base archgen spec"))


def _archgen_evaluator(base_data=None, base_path=None):
    from bendact_cli.design.sweep import ArchgenSpecEvaluator

    if not isinstance(base_data, dict):
        raise SpecError("the base archgen spec must be a mapping", key="base.spec")
    return ArchgenSpecEvaluator(base_data, build_archgen_problem)


def register_evaluators() -> None:
    """Offer the ``verify`` and ``archgen`` base kinds to the sweep engine (idempotent). Called by
    the command, not at import: the engine imports SciPy, which ``bendact sweep --help`` must not."""
    from bendact_cli.design.sweep import register_evaluator

    register_evaluator("verify", _verify_evaluator)
    register_evaluator("archgen", _archgen_evaluator)


def _spec_hash(spec, base_data) -> str:
    """Identity of what a grid point means (base case and evaluator inputs, not the grid itself)."""
    payload = json.dumps({"base": spec.base.model_dump(mode="json"), "base_data": base_data}, sort_keys=True,
                         default=str)
    import hashlib  # here: OpenSSL's start-up is not for --help (issue #14)

    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def _corrupt(path: Path, what: str) -> SpecError:
    return SpecError(f"{path} is corrupted ({what}); rerun without --resume", key="--resume")


def _read_known(out_dir: Path, problem, spec_hash: str) -> dict:
    """Points already computed for this base case: from a previous run's grid.csv (its result.json
    must carry the same ``spec_hash``) and from the checkpoint of an interrupted run (its first line
    carries the hash).  A mismatch or a damaged file is refused (exit 2, key ``--resume``): points of
    another base case are never reused."""
    from bendact_cli.design.sweep import known_from_columns, point_key
    from bendact_cli.io.inputs import MAX_CHECKPOINT_BYTES, MAX_JSON_BYTES, read_input_text

    known: dict = {}
    grid = out_dir / "grid.csv"
    result = out_dir / "result.json"
    if grid.exists():
        if not result.exists():
            raise SpecError(f"{grid} has no result.json beside it telling which base case it was computed "
                            "for; rerun without --resume", key="--resume")
        try:
            old = json.loads(read_input_text(result, limit=MAX_JSON_BYTES, what="result.json", key="--resume"))
        except json.JSONDecodeError as exc:
            raise _corrupt(result, f"not JSON: {exc.msg} at line {exc.lineno}") from None
        old_hash = old.get("spec_hash") if isinstance(old, dict) else None
        if old_hash != spec_hash:
            raise SpecError(f"the base case changed since {grid} was written (hash {old_hash} != {spec_hash}); "
                            "rerun without --resume", key="--resume")
        text = read_input_text(grid, limit=MAX_CHECKPOINT_BYTES, what="grid.csv", key="--resume")
        rows = list(csv.reader(text.splitlines()))
        if rows:
            header, body = rows[0], rows[1:]
            columns = {h: [r[j] if j < len(r) else "" for r in body] for j, h in enumerate(header)}
            try:
                known.update(known_from_columns(problem, columns))
            except (ValueError, TypeError) as exc:
                raise _corrupt(grid, str(exc)) from None
    ckpt = out_dir / CHECKPOINT
    if ckpt.exists():
        lines = read_input_text(ckpt, limit=MAX_CHECKPOINT_BYTES, what="sweep checkpoint",
                                key="--resume").splitlines()
        if not lines:
            return known
        try:
            head = json.loads(lines[0])
        except json.JSONDecodeError:
            raise _corrupt(ckpt, "its first line is not the base-case header") from None
        ckpt_hash = head.get("spec_hash") if isinstance(head, dict) else None
        if ckpt_hash != spec_hash:
            raise SpecError(f"the checkpoint {ckpt} was written for another base case (hash {ckpt_hash} != "
                            f"{spec_hash}); rerun without --resume", key="--resume")
        n_names = len(problem.names)
        for number, line in enumerate(lines[1:], start=2):
            try:
                rec = json.loads(line)
                params = [float(v) for v in rec["params"]]
                values = {str(q): (np.nan if v is None else float(v)) for q, v in rec["values"].items()}
                status, message = str(rec["status"]), str(rec["message"])
                if len(params) != n_names:
                    raise ValueError(f"{len(params)} parameters, the grid has {n_names}")
            except (json.JSONDecodeError, KeyError, TypeError, ValueError, AttributeError) as exc:
                if number == len(lines):
                    continue  # the last line, cut by the interruption
                raise _corrupt(ckpt, f"line {number}: {exc}") from None
            known[point_key(params)] = (values, status, message)
    return known


class _Checkpoint:
    """Appends finished points to the checkpoint file (flushed at most every 2 s)."""

    def __init__(self, path: Path, spec_hash: str, problem):
        self.path, self.problem, self.spec_hash = path, problem, spec_hash
        self.handle = None  # opened on the first point: a run that computes nothing writes nothing
        self.last = time.monotonic()

    def add(self, idx, chunk):
        if self.handle is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.handle = self.path.open("a")
            if self.path.stat().st_size == 0:
                self.handle.write(json.dumps({"spec_hash": self.spec_hash}) + "\n")
        params = self.problem.point_values(idx)
        names = self.problem.names
        for j in range(idx.size):
            values = {q: (None if not np.isfinite(v[j]) else float(v[j])) for q, v in chunk.values.items()}
            self.handle.write(json.dumps({"params": [float(params[n][j]) for n in names], "values": values,
                                          "status": str(chunk.status[j]), "message": str(chunk.message[j])}) + "\n")
        if time.monotonic() - self.last > 2.0:
            self.handle.flush()
            self.last = time.monotonic()

    def close(self):
        if self.handle is not None:
            self.handle.close()


#: what a grid point computes, by base kind, with its thesis reference (the run report)
METHODS = {
    "analytical": "closed-form design relations of the elastica tied arch (thesis ch. 5: rod slenderness eq. 91, "
                  "utilisations eqs. 93-95, cable slenderness eq. 97).",
    "tied_arch": "a tied-arch analysis per point, activation by cable prestress and load cases on geometrically "
                 "exact rods (design diagrams of thesis ch. 5 and 7).",
    "verify": "bendact verify of the base spec per point: activation, Eurocode load cases and limit-state checks "
              "(thesis ch. 5-6).",
    "archgen": "bendact archgen of the base spec per point: closed-form elastica segments (thesis ch. 4).",
}


def sweep_command(spec_path: Path, out: Optional[Path], workers: Optional[int], resume: bool, yes: bool,
                  figures: bool, quiet: bool = False, scheduler: Optional[str] = None,
                  cluster: Optional[str] = None) -> int:
    from bendact_cli.design.sweep import STATUS_OK, run_sweep
    from bendact_cli.io.writers import RunOutput, quantity, result_document
    from bendact_cli.parallel import compute_from_options
    from bendact_cli.spec.sweep import load_sweep_spec, resolve_select, resolve_sweep

    t0 = time.perf_counter()
    compute = compute_from_options(workers, scheduler, cluster)
    register_evaluators()
    spec, lines, raw = load_sweep_spec(spec_path)
    workers = compute.workers
    from bendact_cli.design.sweep import MAX_POINTS_WITHOUT_CONFIRMATION
    from bendact_cli.spec.sweep import grid_points, read_base_spec

    n_points = grid_points(spec)  # from the spec: before any axis is allocated
    if n_points > MAX_POINTS_WITHOUT_CONFIRMATION and not yes:
        raise SpecError(f"the grid has {n_points:,} points (> {MAX_POINTS_WITHOUT_CONFIRMATION:,}); "
                        "pass --yes to run it", key="parameters")
    base_data = None
    if spec.base.spec is not None:
        p = Path(spec.base.spec)
        base_data = read_base_spec(p if p.is_absolute() else spec_path.parent / p, lines)
    problem = resolve_sweep(spec, lines, spec_path)
    problem.evaluator.validate(set(problem.names) | set(problem.fixed), problem.record)
    if spec.figures:  # checked with or without --no-figures: a spec is valid or not whatever the flag
        from bendact_cli.plots.sweep import check_figure

        for i, fig in enumerate(spec.figures):
            check_figure(fig, problem, resolve_select(fig, problem), key=f"figures[{i}]")
    out_dir = resolve_out_dir("sweep", spec_path, out,
                              inputs=(() if base_data is None else (Path(spec.base.spec) if Path(spec.base.spec).is_absolute()
                                                                   else spec_path.parent / spec.base.spec,)))
    from bendact_cli.design.sweep import effective_workers

    n_chunks = -(-problem.n_points // problem.resolved_chunk_size())
    used_workers = effective_workers(workers, n_chunks)
    if not compute.distributed and used_workers < workers:
        from bendact_cli.cli.common import err_console
        from bendact_cli.design.sweep import cpu_count

        err_console.print(f"note: --workers {workers} capped to {used_workers} ({cpu_count()} CPUs, "
                          f"{n_chunks} chunk{'s' if n_chunks != 1 else ''} of work)", soft_wrap=True)
    spec_hash = _spec_hash(spec, base_data)
    known = _read_known(out_dir, problem, spec_hash) if resume else {}
    ckpt_path = out_dir / CHECKPOINT
    if not resume and ckpt_path.exists():
        ckpt_path.unlink()
    checkpoint = _Checkpoint(ckpt_path, spec_hash, problem)
    t_setup = time.perf_counter() - t0

    progress_bar = None
    if is_interactive() and not quiet:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn, TimeRemainingColumn

        progress_bar = Progress("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
                                TimeElapsedColumn(), TimeRemainingColumn(), console=console, transient=True)
        task = progress_bar.add_task(f"sweep {spec_path.stem}", total=None)
        progress_bar.start()

    def progress(done, total, idx, chunk):
        if problem.evaluator.checkpoint:
            checkpoint.add(idx, chunk)
        if progress_bar is not None:
            progress_bar.update(task, completed=done, total=total)

    try:
        result = run_sweep(problem, workers=used_workers, known=known, progress=progress, allow_large=yes,
                           compute=compute if compute.distributed else None)
    finally:
        checkpoint.close()
        if progress_bar is not None:
            progress_bar.stop()

    t_fig = time.perf_counter()
    output = RunOutput(out_dir)
    output.csv("grid.csv", result.columns())
    if figures:
        from bendact_cli.plots.sweep import draw_figure

        for i, fig in enumerate(spec.figures):
            select = resolve_select(fig, problem)
            output.figure(fig.file, draw_figure(fig, result, select, key=f"figures[{i}]", name=spec.name))
    t_fig = time.perf_counter() - t_fig

    statuses, counts = np.unique(result.status.astype(str), return_counts=True)
    n = result.status.size
    summary = {
        "n_points": n,
        "n_ok": result.n_ok,
        "n_failed": result.n_failed,
        "n_resumed": int(np.sum(~result.evaluated)),
        "status_counts": {str(s): int(c) for s, c in zip(statuses, counts)},
    }
    if problem.limits:
        feasible = result.feasible
        summary["n_feasible"] = int(np.sum(feasible))
        if feasible.any():
            # for each grid axis, the feasible point with its largest value (e.g. the most slender rod
            # of a design diagram, with the member sizes recorded there)
            for a in problem.axes:
                idx = np.flatnonzero(feasible)
                i = int(idx[np.argmax(result.parameters[a.name][idx])])
                point = {n: quantity(result.parameters[n][i], problem.axis(n).unit) for n in problem.names}
                point.update({q: quantity(result.values[q][i], problem.evaluator.quantities[q].unit)
                              for q in problem.record})
                summary[f"feasible_max_{a.name}"] = {"point": i, **point}
    q_info = problem.evaluator.quantities
    for q in problem.record:
        v = result.values[q][result.status == STATUS_OK]
        if v.size and np.any(np.isfinite(v)):
            summary[f"{q}_min"] = quantity(np.nanmin(v), q_info[q].unit)
            summary[f"{q}_max"] = quantity(np.nanmax(v), q_info[q].unit)
    all_failed = result.n_ok == 0 and np.any(result.evaluated)
    status = "ok" if result.n_failed == 0 else ("not_converged" if all_failed else "ok")
    message = "" if result.n_failed == 0 else f"{result.n_failed} of {n} points failed (see grid.csv status/message)"
    timings = {"setup": t_setup, "sweep": result.timings["total"],
               "evaluation_cpu_sum": result.timings["evaluation_cpu_sum"], "figures": t_fig,
               "total": time.perf_counter() - t0}
    doc = result_document("sweep", raw, status, summary, timings, message, spec_path=str(spec_path),
                          extra={"spec_hash": spec_hash, "workers": used_workers,
                                 "compute": (compute.as_dict() if compute.distributed
                                             else {"kind": "processes", "workers": used_workers}),
                                 "grid": {a.name: {"unit": a.unit, "values": a.values} for a in problem.axes},
                                 "fixed": dict(problem.fixed),
                                 "limits": {k: {"min": v.min, "max": v.max} for k, v in problem.limits.items()}})
    from bendact_cli.io.report import Report, add_report, input_rows, summary_rows

    add_report(output, Report("sweep", spec.name or spec_path.stem, status, message,
                              [f"Grid of {n} independent evaluations, {used_workers} worker(s): "
                               + METHODS[spec.base.kind]],
                              input_rows(raw), summary_rows(summary)))
    output.json("result.json", doc)
    output.commit()
    if ckpt_path.exists():
        ckpt_path.unlink()
    if not quiet:
        console.print(f"sweep {spec_path.stem}: {n} points ({result.n_ok} ok, {result.n_failed} failed, "
                      f"{summary['n_resumed']} resumed) in {timings['total']:.2f} s -> {out_dir}", soft_wrap=True)
    return EXIT_NOT_CONVERGED if all_failed else 0


def register(app: typer.Typer) -> None:
    @app.command("sweep")
    def sweep(
        spec: Path = spec_argument("sweep"),
        out: Optional[Path] = out_option("sweep"),
        figures: bool = figures_option(),
        quiet: bool = quiet_option(),
        workers: Optional[int] = workers_option(),
        scheduler: Optional[str] = scheduler_option(),
        cluster: Optional[str] = cluster_option(),
        resume: bool = resume_option("skip the points already in grid.csv or the checkpoint"),
        yes: bool = typer.Option(False, "--yes", "-y", help="Allow grids with more than 1e6 points."),
    ) -> None:
        """Non-dimensional design diagrams over a parameter grid (thesis sections 5.2, 5.4, 7.2.4)."""
        run_command(lambda: sweep_command(spec, out, workers, resume, yes, figures, quiet, scheduler, cluster))
