"""`bendact sweep` and `bendact optimize` on Dask distributed (issue 16): --cluster local:N and
--scheduler ADDRESS give the same tables, bit for bit, as --workers 1; a worker killed mid-run is
replaced and the run completes with the same table; a scheduler lost mid-run exits 3 and leaves the
checkpoint, and --resume finishes it; bad options and unreachable schedulers exit 2.

Skipped when the optional 'cluster' extra (dask[distributed]) is not installed; CI installs it.
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

distributed = pytest.importorskip("distributed")

from bendact_cli.cli.app import app  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
runner = CliRunner()


@pytest.fixture(scope="module")
def cluster():
    """A scheduler in this process with 2 single-threaded worker processes (restarted by their nannies
    when killed)."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=50) as c:
        yield c


def _sweep_spec(tmp_path: Path) -> Path:
    """The Table 24 verify-kind sweep (12 points) with one point per chunk: 12 chunks to spread."""
    shutil.copy(CONFIGS / "verify_table24.yaml", tmp_path / "verify_table24.yaml")
    data = yaml.safe_load((CONFIGS / "sweep_verify_table24.yaml").read_text())
    data["chunk_size"] = 1
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _sweep(spec: Path, out: Path, *options: str):
    return runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--no-figures", *options])


@pytest.fixture(scope="module")
def reference_grid(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ref")
    res = _sweep(_sweep_spec(tmp), tmp / "out", "--workers", "1")
    assert res.exit_code == 0, res.output
    return (tmp / "out" / "grid.csv").read_bytes()


def test_sweep_on_a_scheduler_is_bit_for_bit_the_in_process_table(tmp_path, cluster, reference_grid):
    res = _sweep(_sweep_spec(tmp_path), tmp_path / "out", "--scheduler", cluster.scheduler_address)
    assert res.exit_code == 0, res.output
    assert (tmp_path / "out" / "grid.csv").read_bytes() == reference_grid
    doc = yaml.safe_load((tmp_path / "out" / "result.json").read_text())
    assert doc["compute"] == {"kind": "dask", "scheduler": cluster.scheduler_address}


def test_sweep_on_a_local_cluster_started_by_the_command(tmp_path):
    """The analytical Fig. 38 grid (600 points) in 12 chunks of 50."""
    data = yaml.safe_load((CONFIGS / "sweep_fig38.yaml").read_text())
    data["chunk_size"] = 50
    spec = tmp_path / "fig38.yaml"
    spec.write_text(yaml.safe_dump(data))
    grids = []
    for name, options in (("one", ["--workers", "1"]), ("local", ["--cluster", "local:2"])):
        res = _sweep(spec, tmp_path / name, *options)
        assert res.exit_code == 0, res.output
        grids.append((tmp_path / name / "grid.csv").read_bytes())
    assert grids[1] == grids[0]
    doc = yaml.safe_load((tmp_path / "local" / "result.json").read_text())
    assert doc["compute"] == {"kind": "dask-local", "workers": 2}


def test_a_worker_killed_mid_run_is_replaced_and_the_table_is_the_same(tmp_path, cluster, reference_grid,
                                                                       monkeypatch):
    from bendact_cli.cli import sweep as cli_sweep

    client = distributed.Client(cluster.scheduler_address, set_as_default=False)
    killed = []
    add = cli_sweep._Checkpoint.add

    def add_then_kill(self, idx, chunk):  # after the first finished chunk: SIGKILL a busy worker
        add(self, idx, chunk)
        if not killed:
            busy = [w for w, tasks in client.processing().items() if tasks] or list(client.processing())
            pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
            os.kill(pid, 9)
            killed.append(pid)

    monkeypatch.setattr(cli_sweep._Checkpoint, "add", add_then_kill)
    try:
        res = _sweep(_sweep_spec(tmp_path), tmp_path / "out", "--scheduler", cluster.scheduler_address)
        assert res.exit_code == 0, res.output
        assert killed
        assert (tmp_path / "out" / "grid.csv").read_bytes() == reference_grid
        client.wait_for_workers(2, timeout=60)  # the nanny restarts it for the next tests
    finally:
        client.close()


def test_a_lost_scheduler_exits_3_and_resume_finishes_the_same_table(tmp_path, reference_grid, monkeypatch):
    from bendact_cli.cli import sweep as cli_sweep

    spec = _sweep_spec(tmp_path)
    out = tmp_path / "out"
    doomed = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0",
                                      silence_logs=50)
    add = cli_sweep._Checkpoint.add
    calls = []

    def add_then_lose(self, idx, chunk):  # after two chunks the scheduler goes away
        add(self, idx, chunk)
        calls.append(idx)
        if len(calls) == 2:
            self.handle.flush()
            doomed.close()

    monkeypatch.setattr(cli_sweep._Checkpoint, "add", add_then_lose)
    try:
        res = _sweep(spec, out, "--scheduler", doomed.scheduler_address)
    finally:
        doomed.close()
    assert res.exit_code == 3, res.output
    assert "--resume" in res.output and "Traceback" not in res.output
    assert (out / cli_sweep.CHECKPOINT).exists() and not (out / "grid.csv").exists()
    monkeypatch.setattr(cli_sweep._Checkpoint, "add", add)
    res = _sweep(spec, out, "--resume", "--workers", "1")
    assert res.exit_code == 0, res.output
    doc = yaml.safe_load((out / "result.json").read_text())
    assert doc["summary"]["n_resumed"] >= 2
    assert (out / "grid.csv").read_bytes() == reference_grid


def test_optimize_on_a_scheduler_is_bit_for_bit_the_in_process_run(tmp_path, cluster):
    data = yaml.safe_load((CONFIGS / "optimize_tiny.yaml").read_text())
    data["algorithm"]["max_generations"] = 2
    spec = tmp_path / "tiny.yaml"
    spec.write_text(yaml.safe_dump(data))
    outs = {}
    for name, options in (("one", ["--workers", "1"]), ("dask", ["--scheduler", cluster.scheduler_address])):
        res = runner.invoke(app, ["optimize", str(spec), "--out", str(tmp_path / name), "--no-figures", "-q",
                                  *options])
        assert res.exit_code == 0, res.output
        outs[name] = [(tmp_path / name / f).read_bytes() for f in ("population.csv", "best.json")]
    assert outs["dask"] == outs["one"]


def test_unreachable_scheduler_exits_2_within_the_timeout(tmp_path, monkeypatch):
    from bendact_cli import parallel

    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT", 2.0)
    t0 = time.monotonic()
    res = _sweep(_sweep_spec(tmp_path), tmp_path / "out", "--scheduler", "tcp://127.0.0.1:9")
    assert res.exit_code == 2, res.output
    assert time.monotonic() - t0 < 30
    assert "--scheduler" in res.output and "cannot reach" in res.output
    assert not (tmp_path / "out" / "grid.csv").exists()


@pytest.mark.parametrize("command, config", [("sweep", "sweep_fig38.yaml"), ("optimize", "optimize_tiny.yaml")])
def test_scheduler_with_workers_is_refused(tmp_path, command, config):
    res = runner.invoke(app, [command, str(CONFIGS / config), "--out", str(tmp_path / "o"),
                              "--workers", "2", "--scheduler", "tcp://127.0.0.1:9"])
    assert res.exit_code == 2
    assert "exclude each other" in res.output and "--scheduler" in res.output


def test_optimize_with_a_lost_scheduler_exits_3_and_resume_finishes_the_same_run(tmp_path, monkeypatch):
    from bendact_cli.cli import optimize as cli_opt

    data = yaml.safe_load((CONFIGS / "optimize_tiny.yaml").read_text())
    data["algorithm"]["max_generations"] = 2
    spec = tmp_path / "tiny.yaml"
    spec.write_text(yaml.safe_dump(data))
    res = runner.invoke(app, ["optimize", str(spec), "--out", str(tmp_path / "ref"), "--no-figures", "-q"])
    assert res.exit_code == 0, res.output
    doomed = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0",
                                      silence_logs=50)
    save = cli_opt.Checkpoint.save

    def save_then_lose(self, *a, **k):  # the first generation is checkpointed, then the scheduler goes
        save(self, *a, **k)
        doomed.close()

    monkeypatch.setattr(cli_opt.Checkpoint, "save", save_then_lose)
    out = tmp_path / "run"
    try:
        res = runner.invoke(app, ["optimize", str(spec), "--out", str(out), "--no-figures", "-q",
                                  "--scheduler", doomed.scheduler_address])
    finally:
        doomed.close()
    assert res.exit_code == 3, res.output
    assert "--resume" in res.output and "Traceback" not in res.output
    assert not (out / "population.csv").exists()
    monkeypatch.setattr(cli_opt.Checkpoint, "save", save)
    res = runner.invoke(app, ["optimize", str(spec), "--out", str(out), "--no-figures", "-q", "--resume"])
    assert res.exit_code == 0, res.output
    assert (out / "population.csv").read_bytes() == (tmp_path / "ref" / "population.csv").read_bytes()
