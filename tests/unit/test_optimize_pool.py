"""The optimiser's evaluation pool (design/optimize.py ``_EvaluationPool``, ``PopulationEvaluator``):
records equal to the in-process ones for any chunking, the worker processes started once per run and
ended by close, the genomes claimed one at a time (a slow genome does not hold back the others), a
worker's exception raised in the parent, a killed worker reported (exit 3)."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from bendact_cli.design import optimize as op
from bendact_cli.parallel import Compute

LOWER, UPPER = np.zeros(4), np.ones(4)


class _Problem:
    """Picklable stand-in: a record of numbers of the genome, the pid that made it; a genome whose first
    gene is exactly 0.5 raises, exactly 0.25 kills its worker process."""

    lower, upper = LOWER, UPPER

    def evaluate(self, g):
        g = np.asarray(g, float)
        if g[0] == 0.5:
            raise ValueError("genome 0.5 is refused")
        if g[0] == 0.25 and os.getpid() != MAIN_PID:
            os._exit(1)
        return {"fitness": float(np.sum(np.sin(7.0 * g)) ** 2 % 1.0), "status": "ok",
                "message": f"{g[1]:.17g}", "pid": os.getpid()}


MAIN_PID = os.getpid()


def _genomes(n, seed=3):
    return np.random.default_rng(seed).uniform(0.3, 0.9, (n, 4))


@pytest.mark.parametrize("chunk_size", [1, 2, 5])
def test_pool_records_equal_the_in_process_ones_and_the_workers_start_once(chunk_size):
    genomes = _genomes(23)
    with op.PopulationEvaluator(_Problem(), workers=1, chunk_size=chunk_size) as ev1:
        ref, _ = ev1.evaluate(genomes)
    with op.PopulationEvaluator(_Problem(), workers=2, chunk_size=chunk_size) as ev2:
        recs, new = ev2.evaluate(genomes)
        pool = ev2._runner
        more, _ = ev2.evaluate(np.vstack([genomes[:3], _genomes(9, seed=4)]))   # 3 from the cache
        assert ev2._runner is pool and ev2.n_analysed == 23 + 9
        procs = list(pool._procs)
    assert [r["fitness"] for r in recs] == [r["fitness"] for r in ref]
    assert [r["message"] for r in recs] == [r["message"] for r in ref]
    assert [r["genome"] for r in recs] == [r["genome"] for r in ref] == [list(g) for g in genomes]
    assert len(new) == 23 and more[:3] == recs[:3]
    pids = {r["pid"] for r in recs + more}
    assert MAIN_PID not in pids and pids <= {p.pid for p in procs}
    assert not any(p.is_alive() for p in procs)   # ended by close (the with block)


class _SlowProblem(_Problem):
    """A genome whose first gene is exactly 0.75 takes 1 s, the others 10 ms."""

    def evaluate(self, g):
        time.sleep(1.0 if g[0] == 0.75 else 0.01)
        return super().evaluate(g)


@pytest.mark.parametrize("slow", [0, 4])
def test_the_workers_claim_genomes_one_at_a_time(slow):
    """While one worker analyses a slow genome, the other takes every later genome of the batch (a
    generation waits for one genome of its slowest worker, not for a chunk handed out in advance)."""
    genomes = _genomes(12)
    genomes[slow, 0] = 0.75
    with op.PopulationEvaluator(_SlowProblem(), workers=2, chunk_size=4) as ev:
        ev.start()
        ev.evaluate(_genomes(4, seed=5))   # both workers have answered a batch: started and waiting
        recs, _ = ev.evaluate(genomes)
    pids = [r["pid"] for r in recs]
    assert all(p != pids[slow] for p in pids[slow + 1:]) and len(set(pids)) == 2
    if slow == 0:
        assert pids.count(pids[0]) == 1
    with op.PopulationEvaluator(_SlowProblem(), workers=1) as ref:
        assert [r["fitness"] for r in recs] == [r["fitness"] for r in ref.evaluate(genomes)[0]]


def test_chunks_cover_the_batch():
    for workers, k, n in [(2, 2, 25), (2, 4, 21), (3, 2, 10), (2, 1, 7), (2, 3, 1), (1, 2, 25)]:
        ev = op.PopulationEvaluator(_Problem(), compute=Compute(workers=workers), chunk_size=k)
        b = ev._bounds(n)
        assert b[0][0] == 0 and b[-1][1] == n and all(b0[1] == b1[0] for b0, b1 in zip(b, b[1:]))
        sizes = [j - i for i, j in b]
        assert sizes[:-1] == [k] * (len(sizes) - 1) and 1 <= sizes[-1] <= k


def test_a_worker_exception_is_raised_in_the_parent():
    genomes = _genomes(6)
    genomes[4, 0] = 0.5
    ev = op.PopulationEvaluator(_Problem(), workers=2, chunk_size=1)
    try:
        with pytest.raises(ValueError, match="genome 0.5 is refused"):
            ev.evaluate(genomes)
    finally:
        procs = list(ev._runner._procs)
        ev.close()
    assert not any(p.is_alive() for p in procs)


def test_a_killed_worker_is_reported_as_lost():
    genomes = _genomes(6)
    genomes[2, 0] = 0.25
    ev = op.PopulationEvaluator(_Problem(), workers=2, chunk_size=1)
    try:
        with pytest.raises(op.WorkerLost) as err:
            ev.evaluate(genomes)
    finally:
        ev.close()
    assert err.value.exit_code == 3 and err.value.key == "--workers"
    assert "--resume" in err.value.one_line() and "\n" not in err.value.one_line()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_gene_is_refused_with_its_key(bad):
    """NaN equals no cache key (it raised KeyError after the analysis); any non-finite gene is refused
    before an analysis, naming the genome and the gene."""
    from bendact_cli.errors import DesignError

    genomes = _genomes(5)
    genomes[3, 2] = bad
    with op.PopulationEvaluator(_Problem(), workers=1) as ev:
        with pytest.raises(DesignError, match="genome 3 has a non-finite gene 2") as exc:
            ev.evaluate(genomes)
        assert exc.value.key == "genome" and ev.n_analysed == 0 and not ev.cache
        recs, _ = ev.evaluate(genomes[[0, 1, 2, 4]])   # the finite rows still evaluate
        assert len(recs) == 4
