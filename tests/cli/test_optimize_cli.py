"""`bendact optimize` end to end on a tiny config: outputs, best_verify.yaml through `bendact verify`,
--workers (bit for bit), --resume after an interruption (also with lines appended after the last state,
as a kill -9 leaves them), nsga2 with pareto.csv, bad input (exit 2 naming the key)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from bendact_cli.cli.app import app

runner = CliRunner()
CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _tiny(tmp_path: Path, name="spec.yaml", **algorithm) -> Path:
    data = yaml.safe_load((CONFIGS / "optimize_tiny.yaml").read_text())
    data["algorithm"] = {"kind": "thesis_ga", "population": 4, "max_generations": 2, **algorithm}
    data["figures"] = {"generations": [1, 2]}
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _run(*args):
    return runner.invoke(app, ["optimize", *map(str, args)])


def _rows(path: Path):
    with path.open(newline="") as h:
        return list(csv.DictReader(h))


def test_tiny_run_writes_everything_and_best_verify_reproduces_best_json(tmp_path):
    spec = _tiny(tmp_path)
    out = tmp_path / "out"
    res = _run(spec, "--out", out)
    assert res.exit_code == 0, res.output
    names = {p.name for p in out.iterdir()}
    assert {"population.csv", "best.json", "best_verify.yaml", "result.json", "fig60_initial_population.png",
            "fig61_final_population.png", "fig62_fitness_evolution.png", "fig63_utilisations.png",
            "fig64_arch_generations.png"} <= names
    assert ".optimize_checkpoint" not in names  # removed once the outputs are committed
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "max_generations"  # not an error: exit 0
    rows = _rows(out / "population.csv")
    assert len(rows) == 2 * 4 and {r["generation"] for r in rows} == {"1", "2"}
    best = json.loads((out / "best.json").read_text())
    fit = [float(r["fitness [-]"]) for r in rows]
    assert best["record"]["fitness"] == pytest.approx(min(fit), rel=1e-9)
    # stages chain: the best design's verify spec gives the recorded utilisations and deflections
    vout = tmp_path / "verify"
    vres = runner.invoke(app, ["verify", str(out / "best_verify.yaml"), "--out", str(vout), "--no-figures", "-q"])
    assert vres.exit_code in (0, 1), vres.output
    checks = {c["name"]: c["value"] for c in json.loads((vout / "checks.json").read_text())["checks"]}
    rec = best["record"]
    assert checks["rod_uls:uls_symmetric"] == pytest.approx(rec["rod_uls"], rel=1e-9)
    assert checks["rod_activation"] == pytest.approx(rec["rod_activation"], rel=1e-9)
    assert checks["cable_activation_min"] == pytest.approx(rec["cable_activation_min"], rel=1e-9)
    assert checks["deflection:sls_symmetric:midspan"] == pytest.approx(rec["Dm_sym"], rel=1e-9)
    assert checks["deflection:sls_half_span:midspan"] == pytest.approx(rec["Dm_asym"], rel=1e-9)


def test_two_workers_and_resume_give_the_same_table_bit_for_bit(tmp_path, monkeypatch):
    spec = _tiny(tmp_path, max_generations=3)
    ref = tmp_path / "ref"
    assert _run(spec, "--out", ref, "--no-figures", "-q").exit_code == 0
    w2 = tmp_path / "w2"
    assert _run(spec, "--out", w2, "--no-figures", "-q", "--workers", "2").exit_code == 0
    assert (w2 / "population.csv").read_bytes() == (ref / "population.csv").read_bytes()

    # interrupted after the second generation's checkpoint
    from bendact_cli.cli import optimize as cli_opt

    original = cli_opt.Checkpoint.save
    calls = {"n": 0}

    def save_then_stop(self, *a, **k):
        original(self, *a, **k)
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(cli_opt.Checkpoint, "save", save_then_stop)
    part = tmp_path / "part"
    res = _run(spec, "--out", part, "--no-figures", "-q")
    assert res.exit_code == 130
    monkeypatch.setattr(cli_opt.Checkpoint, "save", original)
    ck = part / ".optimize_checkpoint"
    assert json.loads((ck / "state.json").read_text())["n_generations"] == 2
    # what a kill -9 between the appends and the state leaves: lines beyond the state's counts
    with (ck / "evaluations.jsonl").open("a") as h:
        h.write('{"genome": [0.1, 0.2, 0.3, 0.4, 0.5], "fitness": 0.0, "status": "ok", "mess')
    res = _run(spec, "--out", part, "--no-figures", "-q", "--resume")
    assert res.exit_code == 0, res.output
    assert (part / "population.csv").read_bytes() == (ref / "population.csv").read_bytes()
    summary = json.loads((part / "result.json").read_text())["summary"]
    assert summary["analysed_this_run"] < summary["genomes_analysed"]  # the resumed part was not recomputed


def test_nsga2_writes_pareto_with_hypervolume(tmp_path):
    spec = _tiny(tmp_path, kind="nsga2", population=4, max_generations=2)
    out = tmp_path / "out"
    res = _run(spec, "--out", out, "-q")
    assert res.exit_code == 0, res.output
    assert (out / "pareto_front.png").exists()
    rows = _rows(out / "pareto.csv")
    doc = json.loads((out / "result.json").read_text())
    assert doc["summary"]["pareto_size"] == len(rows)
    if rows:
        hv = {float(r["hypervolume [-]"]) for r in rows}
        assert len(hv) == 1 and hv.pop() == pytest.approx(doc["summary"]["hypervolume"]["value"], rel=1e-9)
        assert 0.0 < doc["summary"]["hypervolume"]["value"] <= 1.0
        for r in rows:  # feasible designs only
            assert float(r["rod_uls [-]"]) <= 1.0 and float(r["objective_deflection_ratio [-]"]) <= 1.0


@pytest.mark.parametrize("edit, key", [
    (lambda d: d["genes"][0].update(bounds=["L/5", "L/15"]), "genes[0].bounds"),
    (lambda d: d["genes"].append({"name": "cables.no_such_key", "bounds": [1, 2]}), "genes[5].name"),
    (lambda d: d["genes"].append({"name": "activaton.rise_to_span", "bounds": [0.05, 0.07]}), "genes[5].name"),
    (lambda d: d.update(objective={"weights": {"R_ULS": 0, "C_FF_SLS": 0, "D_SLS": 0, "W": 0}}), "objective.weights"),
    (lambda d: d["algorithm"].update(population=1), "algorithm.population"),
    (lambda d: d["algorithm"].update(kind="simulated_annealing"), "algorithm.kind"),
    (lambda d: d["genes"].pop(0), "genes"),
])
def test_bad_input_exits_2_naming_the_key(tmp_path, edit, key):
    data = yaml.safe_load(_tiny(tmp_path).read_text())
    edit(data)
    spec = tmp_path / "bad.yaml"
    spec.write_text(yaml.safe_dump(data, sort_keys=False))
    res = _run(spec, "--out", tmp_path / "out", "-q")
    assert res.exit_code == 2, res.output
    assert key in res.output and "Traceback" not in res.output
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_nsga2_resume_gives_the_same_front(tmp_path, monkeypatch):
    """The pickled pymoo algorithm continues an interrupted NSGA-II run to the same population and front."""
    from bendact_cli.cli import optimize as cli_opt

    spec = _tiny(tmp_path, kind="nsga2", population=4, max_generations=3)
    ref = tmp_path / "ref"
    assert _run(spec, "--out", ref, "--no-figures", "-q").exit_code == 0
    original = cli_opt.Checkpoint.save
    calls = {"n": 0}

    def save_then_stop(self, *a, **k):
        original(self, *a, **k)
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(cli_opt.Checkpoint, "save", save_then_stop)
    part = tmp_path / "part"
    assert _run(spec, "--out", part, "--no-figures", "-q").exit_code == 130
    monkeypatch.setattr(cli_opt.Checkpoint, "save", original)
    assert _run(spec, "--out", part, "--no-figures", "-q", "--resume").exit_code == 0
    for name in ("population.csv", "pareto.csv"):
        assert (part / name).read_bytes() == (ref / name).read_bytes()


@pytest.mark.slow
def test_resume_after_kill_9(tmp_path):
    """A real SIGKILL of a running `bendact optimize` process after its first checkpoint; --resume then gives
    the population of an uninterrupted run."""
    import os
    import signal
    import subprocess
    import sys
    import time

    spec = _tiny(tmp_path, max_generations=4)
    ref = tmp_path / "ref"
    assert _run(spec, "--out", ref, "--no-figures", "-q").exit_code == 0
    part = tmp_path / "part"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    proc = subprocess.Popen([sys.executable, "-m", "bendact_cli", "optimize", str(spec), "--out", str(part),
                             "--no-figures", "-q"], env=env)
    state = part / ".optimize_checkpoint" / "state.json"
    t0 = time.monotonic()
    while proc.poll() is None and time.monotonic() - t0 < 300:
        if state.exists() and json.loads(state.read_text() or "{}").get("n_generations", 0) >= 1:
            os.kill(proc.pid, signal.SIGKILL)
            break
        time.sleep(0.05)
    proc.wait()
    if proc.returncode == 0:
        pytest.skip("the run finished before it could be killed")
    assert proc.returncode == -signal.SIGKILL
    res = _run(spec, "--out", part, "--no-figures", "-q", "--resume")
    assert res.exit_code == 0, res.output
    assert (part / "population.csv").read_bytes() == (ref / "population.csv").read_bytes()
