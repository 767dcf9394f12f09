"""Sweep worker pool: workers capped by CPUs and chunks, and workers die with their parent
(design/sweep.py effective_workers / _worker_init)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time

import pytest

from bendact_cli.design import sweep as sw


def test_workers_are_capped_by_cpus_and_chunks(monkeypatch):
    assert 1 <= sw.cpu_count() <= (os.cpu_count() or 1)
    monkeypatch.setattr(sw, "cpu_count", lambda: 4)
    assert sw.effective_workers(1000, 50) == 4
    assert sw.effective_workers(3, 50) == 3
    assert sw.effective_workers(8, 2) == 2
    assert sw.effective_workers(8, 0) == 1


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead too (reaped by init later)
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return True


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses /proc and fork")
def test_workers_exit_when_the_parent_is_killed(tmp_path):
    """A parent running a sweep pool is SIGKILLed: its workers end within a few seconds."""
    script = textwrap.dedent("""
        import os, signal, threading, time
        import numpy as np
        from bendact_cli.design import sweep as sw

        class Slow(sw.Evaluator):
            kind = "slow"
            parameters = {"x": sw.ParameterInfo("x", "dimensionless", "-", "")}
            quantities = {"y": sw.QuantityInfo("y", "dimensionless", "-", "")}

            def evaluate_point(self, point, record):
                time.sleep(60)
                return {"y": 0.0}

        def children():
            me, out = os.getpid(), []
            for entry in os.listdir("/proc"):
                if entry.isdigit():
                    try:
                        with open(f"/proc/{entry}/stat") as handle:
                            if int(handle.read().split(")")[-1].split()[1]) == me:
                                out.append(entry)
                    except OSError:
                        pass
            return out

        def killer():
            time.sleep(2.0)
            print(" ".join(children()), flush=True)
            os.kill(os.getpid(), signal.SIGKILL)

        if __name__ == "__main__":
            threading.Thread(target=killer, daemon=True).start()
            problem = sw.SweepProblem(evaluator=Slow(), axes=(sw.GridAxis("x", np.array([1.0, 2.0, 3.0])),),
                                      record=("y",), chunk_size=1)
            sw.run_sweep(problem, workers=2)
    """)
    path = tmp_path / "parent.py"
    path.write_text(script)
    env = dict(os.environ, PYTHONPATH=os.getcwd())
    log = tmp_path / "pids.txt"
    with open(log, "w") as handle:  # a file, not a pipe: surviving workers must not hold run() up
        subprocess.run([sys.executable, str(path)], stdout=handle, stderr=subprocess.STDOUT, timeout=60, env=env)
    workers = [int(p) for p in log.read_text().split() if p.isdigit()]
    assert len(workers) == 2, log.read_text()
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.1)
    alive = [p for p in workers if _alive(p)]
    for p in alive:  # do not leave them behind if the test fails
        os.kill(p, 9)
    assert not alive, f"workers {alive} outlived their killed parent"
