"""``bendact optimize SPEC.yaml``: genetic-algorithm design of tied arches (thesis ch. 6) or an NSGA-II front.

Parse -> resolve genes / base verify spec (SI) -> run the thesis GA or pymoo's NSGA-II through the
engine (``--workers N``, cache) -> write ``population.csv``, ``best.json``, ``best_verify.yaml`` (a
verify spec of the best design that ``bendact verify`` runs unchanged), ``pareto.csv`` (nsga2),
``result.json`` and the figures.

Checkpoint (``DIR/.optimize_checkpoint/``), written after every generation (by a writer thread, while
the next generation is analysed; an error or Ctrl-C waits for the queued generations): ``evaluations.jsonl``
(every analysed genome and its record, appended), ``generations.jsonl`` (the genomes of each
generation, appended), ``algorithm.pkl`` (nsga2: the pymoo algorithm) and ``state.json`` (written
atomically last: how many lines of each are valid). ``--resume`` reads them, ignores lines beyond
the counts of ``state.json`` (an interruption, kill -9 included, between the appends and the state)
and continues to the same final result as an uninterrupted run with the same seed.
"""

from __future__ import annotations

import json
import os
import pickle
import time
from functools import partial
from pathlib import Path
from typing import Optional

import typer

from bendact_cli.cli.common import (LazyModule, console, figures_option, is_interactive, out_option, quiet_option,
                                    resolve_out_dir, resume_option, run_command, scheduler_option, cluster_option,
                                    spec_argument, workers_option)
from bendact_cli.errors import EXIT_NOT_CONVERGED, DesignError

np = LazyModule("numpy")  # not imported by `bendact optimize --help` (start-up, issue #14)

CHECKPOINT_DIR = ".optimize_checkpoint"


def _spec_hash(raw, base_data, seed) -> str:
    import hashlib  # here: OpenSSL's start-up is not for --help (issue #14)

    payload = json.dumps({"spec": raw, "base": base_data, "seed": seed}, sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


class Checkpoint:
    """The checkpoint folder of a run (see the module docstring).

    :meth:`save` only queues a generation (its state serialised at once: the GA state and a pymoo
    algorithm change afterwards); one writer thread writes the queued generations in order, each the
    same way (appends with fsync, then algorithm.pkl and state.json by atomic rename), so the workers'
    next generation does not wait for the disk (3-17 ms a generation, mostly fsync). A crash, kill -9
    included, leaves the state of the last generation written whole (a later one only as lines beyond
    its counts); a write error stops the writing of every later generation (a state must never count
    lines that are not there) and is raised by the next :meth:`save` or by :meth:`close`, which waits
    for the queue."""

    def __init__(self, out_dir: Path, spec_hash: str):
        self.dir = out_dir / CHECKPOINT_DIR
        self.spec_hash = spec_hash
        self.n_evaluations = 0
        self.n_generations = 0
        self._queue = None
        self._writer = None
        self._error: BaseException | None = None   # a write error not raised yet
        self._failed = False                         # a write failed: nothing more is written
        self.write_time = 0.0   # wall time [s] of the writer thread's writes (benchmarks/bench_optimize_run.py)

    def clear(self):
        self.close(raise_error=False)
        if self.dir.exists():
            for p in self.dir.iterdir():
                p.unlink()
            self.dir.rmdir()

    def _append(self, name: str, lines: list[str]):
        self.dir.mkdir(parents=True, exist_ok=True)
        with (self.dir / name).open("a") as h:
            h.writelines(line + "\n" for line in lines)
            h.flush()
            os.fsync(h.fileno())

    def _truncate(self, name: str, n_lines: int):
        """Keep the first n_lines lines of a file (drop lines appended after the last state), rewritten by
        atomic rename if it has more: a crash while resuming leaves the old file or the new one."""
        from bendact_cli.io.writers import atomic_write_text

        path = self.dir / name
        if not path.exists():
            return []
        text = path.read_text()
        lines = text.splitlines()
        if len(lines) > n_lines or not text.endswith("\n") and text:
            lines = lines[:n_lines]
            atomic_write_text(path, "".join(line + "\n" for line in lines))
        return lines

    def save(self, new_records, generation_genomes, extra: dict, algorithm=None):
        """Queue the checkpoint of one generation: its new records (dicts not changed afterwards), its
        genomes (pop, n_genes), the GA state ``extra`` and the pymoo ``algorithm`` (nsga2)."""
        import threading
        from queue import SimpleQueue

        self._raise_error()
        self.n_evaluations += len(new_records)
        self.n_generations += 1
        state = json.dumps({"spec_hash": self.spec_hash, "n_evaluations": self.n_evaluations,
                            "n_generations": self.n_generations, **extra})
        item = (list(new_records), [[float(v) for v in g] for g in generation_genomes],
                None if algorithm is None else pickle.dumps(algorithm), state)
        if self._writer is None:
            self._queue = SimpleQueue()
            self._writer = threading.Thread(target=self._write_loop, name="bendact-checkpoint", daemon=True)
            self._writer.start()
        self._queue.put(item)

    def _write_loop(self):
        from bendact_cli.io.writers import atomic_write_bytes, atomic_write_text

        while True:
            item = self._queue.get()
            if item is None:
                return
            if not self._failed:   # after a failed write nothing more: the state would count missing lines
                t0 = time.perf_counter()
                records, genomes, blob, state = item
                try:
                    self._append("evaluations.jsonl", [json.dumps(r) for r in records])
                    self._append("generations.jsonl", [json.dumps(genomes)])
                    if blob is not None:
                        atomic_write_bytes(self.dir / "algorithm.pkl", blob)
                    atomic_write_text(self.dir / "state.json", state)
                except BaseException as exc:  # noqa: BLE001 - raised in the main thread
                    self._failed, self._error = True, exc
                self.write_time += time.perf_counter() - t0

    def _raise_error(self):
        if self._error is not None:
            exc, self._error = self._error, None
            raise exc

    def close(self, raise_error: bool = True):
        """Wait until every queued generation is written and stop the writer thread; raise a write
        error (unless ``raise_error`` is false: an exception of the run is on its way already)."""
        if self._writer is not None:
            self._queue.put(None)
            self._writer.join()
            self._writer = None
        if raise_error:
            self._raise_error()

    def load(self):
        """(cache {genome_key: record}, generations [genomes (pop, n)], state dict, algorithm or None);
        None if there is no checkpoint. Raises DesignError if it belongs to another spec."""
        from bendact_cli.design.optimize import genome_key

        path = self.dir / "state.json"
        if not path.exists():
            return None
        state = json.loads(path.read_text())
        if state.get("spec_hash") != self.spec_hash:
            raise DesignError(f"the checkpoint in {self.dir} belongs to another spec or seed; rerun without --resume",
                              key="--resume")
        evals = [json.loads(line) for line in self._truncate("evaluations.jsonl", state["n_evaluations"])]
        gens = [np.array(json.loads(line), float) for line in
                self._truncate("generations.jsonl", state["n_generations"])]
        if len(evals) != state["n_evaluations"] or len(gens) != state["n_generations"]:
            raise DesignError(f"the checkpoint in {self.dir} is incomplete; rerun without --resume", key="--resume")
        algorithm = None
        if (self.dir / "algorithm.pkl").exists():
            algorithm = pickle.loads((self.dir / "algorithm.pkl").read_bytes())
        self.n_evaluations, self.n_generations = len(evals), len(gens)
        return {genome_key(r["genome"]): r for r in evals}, gens, state, algorithm


# ----------------------------------------------------------------------------------------------
def _population_columns(problem, populations, records):
    from bendact_cli.design.optimize import RECORD_FIELDS, RECORD_UNITS

    cols: dict = {"generation": [], "individual": []}
    gene_cols = [f"gene:{g.name} [{_gene_unit(g.name)}]" for g in problem.genes]
    for h in gene_cols:
        cols[h] = []
    rec_cols = [f"{k} [{RECORD_UNITS.get(k, '-')}]" for k in RECORD_FIELDS]
    for h in rec_cols:
        cols[h] = []
    cols["status"], cols["message"] = [], []
    for gi, (genomes, recs) in enumerate(zip(populations, records)):
        for i, (g, r) in enumerate(zip(genomes, recs)):
            cols["generation"].append(gi + 1)
            cols["individual"].append(i)
            for h, v in zip(gene_cols, g):
                cols[h].append(float(v))
            for h, k in zip(rec_cols, RECORD_FIELDS):
                cols[h].append(float(r.get(k, np.nan)))
            cols["status"].append(r["status"])
            cols["message"].append(r["message"])
    def kind(k):
        return object if k in ("status", "message") else int if k in ("generation", "individual") else float

    return {k: np.array(v, dtype=kind(k)) for k, v in cols.items()}


def _gene_unit(name: str) -> str:
    from bendact_cli.design.optimize import DERIVED_GENES

    return "m" if DERIVED_GENES.get(name) == "length" else "-"


def _yaml_text(data: dict, header: str) -> str:
    import yaml

    return header + yaml.safe_dump(json.loads(json.dumps(data, default=float)), sort_keys=False)


def optimize_command(spec_path: Path, out: Optional[Path], workers: Optional[int], resume: bool,
                     seed: Optional[int], figures: bool, quiet: bool, scheduler: Optional[str] = None,
                     cluster: Optional[str] = None) -> int:
    from bendact_cli.cli.sweep import build_verify_problem
    from bendact_cli.design import optimize as op
    from bendact_cli.io.writers import RunOutput, quantity, result_document
    from bendact_cli.parallel import compute_from_options
    from bendact_cli.spec.optimize import load_optimize_spec, resolve_optimize

    t0 = time.perf_counter()
    compute = compute_from_options(workers, scheduler, cluster)
    workers = compute.workers
    spec, lines, raw, base_data, base_path = load_optimize_spec(spec_path)
    build = partial(build_verify_problem, spec_path=str(base_path) if base_path else str(spec_path))
    problem, algorithm, termination = resolve_optimize(spec, lines, base_data, base_path, build)
    seed = spec.seed if seed is None else int(seed)
    out_dir = resolve_out_dir("optimize", spec_path, out)
    ckpt = Checkpoint(out_dir, _spec_hash(raw, base_data, seed))
    loaded = None
    if resume:
        loaded = ckpt.load()
    else:
        ckpt.clear()
    cache = loaded[0] if loaded else {}
    evaluator = op.PopulationEvaluator(problem, workers, spec.algorithm.chunk_size, cache, compute=compute)
    t_setup = time.perf_counter() - t0
    kind = spec.algorithm.kind
    n_max = termination.max_generations
    progress = _Progress(spec_path.stem, n_max) if (is_interactive() and not quiet) else None
    t_run = time.perf_counter()
    populations, records = [], []
    algo_obj = None
    try:
        evaluator.start(warm_up=(np.asarray(problem.lower, float) + np.asarray(problem.upper, float)) / 2)
        if kind == "thesis_ga":
            state = op.GAState()
            if loaded:
                gens, st = loaded[1], loaded[2]
                state.populations = list(gens)
                state.records = [[cache[op.genome_key(g)] for g in pop] for pop in gens]
                state.best_history, state.stall, state.status = st["best_history"], st["stall"], st["status"]

            def on_gen(s, new):
                ckpt.save(new, s.populations[-1], {"best_history": s.best_history, "stall": s.stall,
                                                   "status": s.status})
                if progress:
                    progress.update(s.n_generations, s.best_history[-1], evaluator)

            state = op.run_thesis_ga(problem, algorithm, termination, seed, evaluator, state, on_gen)
            populations, records, status = state.populations, state.records, state.status
        else:
            prior = []
            if loaded:
                algo_obj = loaded[3]
                prior = [(g, [cache[op.genome_key(x)] for x in g]) for g in loaded[1]]

            def on_gen_n(algo, X, recs):
                ckpt.save(on_gen_n.pending, X, {"status": None}, algorithm=algo)
                if progress:
                    best = min(r["fitness"] for r in recs)
                    progress.update(algo.n_gen - 1 if algo.n_gen else 0, best, evaluator)

            on_gen_n.pending = []
            orig_eval = evaluator.evaluate

            def tracking_eval(genomes):
                recs, new = orig_eval(genomes)
                on_gen_n.pending = new
                return recs, new

            evaluator.evaluate = tracking_eval
            algo_obj, hist = op.run_nsga2(problem, evaluator, spec.algorithm.population, n_max, seed, algo_obj,
                                          {"rise_to_span_tol": spec.algorithm.rise_to_span_tol}, on_gen_n)
            populations = [g for g, _ in prior] + [g for g, _ in hist]
            records = [r for _, r in prior] + [r for _, r in hist]
            status = "max_generations"
    except BaseException:
        ckpt.close(raise_error=False)   # the queued generations written (Ctrl-C, WorkerLost: --resume from there)
        raise
    finally:
        evaluator.close()
        if progress:
            progress.stop()
    ckpt.close()
    t_run = time.perf_counter() - t_run

    n_ok = sum(r["status"] == op.STATUS_OK for recs in records for r in recs)
    best_g, best_i, best = _best(records)
    best_genome = populations[best_g][best_i]
    output = RunOutput(out_dir)
    output.csv("population.csv", _population_columns(problem, populations, records))
    best_doc = {"generation": best_g + 1, "individual": best_i,
                "genes": {g.name: float(v) for g, v in zip(problem.genes, best_genome)},
                "record": {k: v for k, v in best.items() if k != "genome"}}
    output.json("best.json", best_doc)
    t_fig = time.perf_counter()
    summary = {"generations": len(populations), "individuals": sum(len(r) for r in records),
               "genomes_analysed": len(evaluator.cache), "analysed_this_run": evaluator.n_analysed,
               "individuals_ok": n_ok, "best_fitness": quantity(best["fitness"], "-"),
               "best_generation": best_g + 1,
               "evaluations_per_second": quantity(evaluator.n_analysed / t_run if t_run > 0 else float("nan"), "1/s")}
    statuses = [r["status"] for recs in records for r in recs]
    summary["status_counts"] = {s: statuses.count(s) for s in sorted(set(statuses))}
    extra = {"seed": seed, "workers": workers, "compute": compute.as_dict(), "algorithm": kind}
    if best["status"] == op.STATUS_OK:
        act = problem.chosen_activation(best_genome)
        data = problem.spec_data(best_genome, act)
        data["name"] = f"{spec.name or spec_path.stem}_best"
        output.text("best_verify.yaml", _yaml_text(
            data, f"# best design of bendact optimize {spec_path.name} (generation {best_g + 1}, fitness "
                  f"{best['fitness']:.6g}, seed {seed}); run: bendact verify best_verify.yaml\n"))
    pareto = None
    if kind == "nsga2":
        final = np.asarray(algo_obj.pop.get("X"), float)  # the survivors of the last generation
        pareto = _pareto(problem, final, [evaluator.cache[op.genome_key(x)] for x in final])
        output.csv("pareto.csv", pareto["columns"])
        summary["hypervolume"] = quantity(pareto["hypervolume"], "-")
        summary["pareto_size"] = int(pareto["idx"].size)
        extra["hypervolume_reference_point"] = [1.0, 1.0, 1.0]
    if figures:
        _figures(output, problem, populations, records, spec, pareto, best_g, best_i)
    t_fig = time.perf_counter() - t_fig
    if n_ok == 0:
        status_doc, message = "not_converged", "no individual was analysed successfully"
    else:
        status_doc, message = status, ("best unimproved for "
                                       f"{termination.stall_generations} generations" if status == "converged"
                                       else f"stopped at max_generations = {n_max}")
    timings = {"setup": t_setup, "run": t_run, "analysis_cpu_sum": evaluator.analysis_time, "figures": t_fig,
               "total": time.perf_counter() - t0}
    doc = result_document("optimize", raw, status_doc, summary, timings, message, spec_path=str(spec_path),
                          extra={**extra, "genes": {g.name: [g.lower, g.upper] for g in problem.genes},
                                 "weight_range_kg": [problem.fitness.weight_min, problem.fitness.weight_max]})
    from bendact_cli.io.report import Report, add_report, input_rows, summary_rows

    add_report(output, Report("optimize", spec.name or spec_path.stem, status_doc, message, [METHODS[kind]],
                              input_rows(raw),
                              summary_rows(summary) + [(f"best gene {k}", v, _gene_unit(k) if _gene_unit(k) != "-"
                                                        else None) for k, v in best_doc["genes"].items()]))
    output.json("result.json", doc)
    output.commit()
    ckpt.clear()
    if not quiet:
        console.print(f"optimize {spec_path.stem} ({kind}): {len(populations)} generations, "
                      f"{len(evaluator.cache)} genomes analysed ({evaluator.n_analysed} this run) in {t_run:.1f} s; "
                      f"best fitness {best['fitness']:.5g} (generation {best_g + 1}); status {status_doc} -> {out_dir}",
                      soft_wrap=True)
    return EXIT_NOT_CONVERGED if n_ok == 0 else 0


#: the algorithms, with their references (the run report)
METHODS = {
    "thesis_ga": "Genetic algorithm of thesis ch. 6: weighted fitness of rod ULS utilisation, SLS cable force, SLS "
                 "deflection and weight (eq. 100), each individual analysed by bendact verify (activation + load cases + checks).",
    "nsga2": "NSGA-II (Deb et al. 2002, pymoo) on the objectives of thesis ch. 6 (weight, deflection, rod "
             "activation ratios), each individual analysed by bendact verify; Pareto front and hypervolume.",
}


def _best(records):
    best = None
    for gi, recs in enumerate(records):
        for i, r in enumerate(recs):
            if best is None or r["fitness"] < best[2]["fitness"]:
                best = (gi, i, r)
    return best


def _pareto(problem, genomes, recs):
    from bendact_cli.design import optimize as op

    F = np.array([problem.objectives(r) for r in recs])
    G = np.array([problem.constraints(r, {}) for r in recs])
    feasible = np.flatnonzero(np.all(G <= 0, axis=1))
    idx = feasible[op.non_dominated(F[feasible])] if feasible.size else np.zeros(0, int)
    idx = np.unique(idx)
    hv = op.hypervolume(F[idx]) if idx.size else 0.0
    cols = {"individual": idx,
            **{f"gene:{g.name} [{_gene_unit(g.name)}]": genomes[idx, j] for j, g in enumerate(problem.genes)},
            "weight [kg]": np.array([recs[i]["weight"] for i in idx], float),
            "objective_weight_ratio [-]": F[idx, 0], "objective_deflection_ratio [-]": F[idx, 1],
            "objective_rod_activation [-]": F[idx, 2],
            "rod_uls [-]": np.array([recs[i]["rod_uls"] for i in idx], float),
            "fitness [-]": np.array([recs[i]["fitness"] for i in idx], float),
            "hypervolume [-]": np.full(idx.size, hv)}
    weighted = int(np.argmin([r["fitness"] for r in recs]))  # the thesis's weighted optimum (eq. 100)
    return {"columns": cols, "idx": idx, "hypervolume": hv, "F": F, "feasible": feasible, "weighted": weighted}


def _figures(output, problem, populations, records, spec, pareto, best_g, best_i):
    from bendact_cli.design.verify import run_verify
    from bendact_cli.plots import optimize as po

    names = problem.gene_names
    output.figure("fig60_initial_population.png",
                  po.population_panels(names, populations[0], None, "initial population (Fig. 60)"))
    last = records[-1]
    fit = np.array([r["fitness"] for r in last])
    output.figure("fig61_final_population.png",
                  po.population_panels(names, populations[-1], int(np.argmin(fit)),
                                       f"population at generation {len(populations)} and best (Fig. 61)"))
    output.figure("fig62_fitness_evolution.png", po.fitness_evolution(records))
    output.figure("fig63_utilisations.png", po.utilisation_evolution(records))
    gens = sorted({g for g in spec.figures.generations if 1 <= g <= len(populations)} | {len(populations)})
    shapes = []
    for g in gens:
        recs = records[g - 1]
        i = int(np.argmin([r["fitness"] for r in recs]))
        genome = populations[g - 1][i]
        if recs[i]["status"] != "ok":
            continue
        pr = problem.build_problem(problem.spec_data(genome, problem.chosen_activation(genome)))
        res = run_verify(pr).result
        if res.activation is not None:
            shapes.append((g, recs[i]["fitness"], res))
    if shapes:
        output.figure("fig64_arch_generations.png", po.arch_generations(shapes))
    if pareto is not None:
        output.figure("pareto_front.png", po.pareto_panels(pareto["F"], pareto["feasible"], pareto["idx"],
                                                           pareto["weighted"]))


class _Progress:
    """Rich progress per generation: best fitness, evaluations/s, ETA (terminal only)."""

    def __init__(self, name, total):
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.t0 = time.perf_counter()
        self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("{task.fields[info]}"), TimeRemainingColumn(), console=console,
                            transient=True)
        self.task = self.bar.add_task(f"optimize {name}", total=total, info="")
        self.bar.start()

    def update(self, generation, best, evaluator):
        rate = evaluator.n_analysed / max(time.perf_counter() - self.t0, 1e-9)
        self.bar.update(self.task, completed=generation, info=f"best {best:.5g}  {rate:.1f} eval/s")

    def stop(self):
        self.bar.stop()


def register(app: typer.Typer) -> None:
    @app.command("optimize")
    def optimize(
        spec: Path = spec_argument("optimize"),
        out: Optional[Path] = out_option("optimize"),
        figures: bool = figures_option(),
        quiet: bool = quiet_option(),
        workers: Optional[int] = workers_option(),
        scheduler: Optional[str] = scheduler_option(),
        cluster: Optional[str] = cluster_option(),
        resume: bool = resume_option("start from the checkpoint of the last generation"),
        seed: Optional[int] = typer.Option(None, "--seed", show_default=False,
                                           help="Random seed (overrides the spec's seed)."),
    ) -> None:
        """Genetic-algorithm design of bending-active tied arches (thesis ch. 6) or an NSGA-II Pareto front."""
        run_command(lambda: optimize_command(spec, out, workers, resume, seed, figures, quiet, scheduler, cluster))
