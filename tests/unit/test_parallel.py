"""bendact_cli.parallel: the command-line options, and chunks run in process / in a pool with the
results by tag and a bounded number of chunks in flight (the Dask side: tests/cli/test_dask_cluster.py)."""

from __future__ import annotations

import pytest

from bendact_cli.errors import SpecError
from bendact_cli.parallel import IN_FLIGHT_PER_WORKER, Compute, Runner, compute_from_options


@pytest.mark.parametrize("options, key", [
    ((2, "tcp://h:8786", None), "--scheduler"),
    ((2, None, "local:2"), "--cluster"),
    ((None, "tcp://h:8786", "local:2"), "--cluster"),
    ((0, None, None), "--workers"),
    ((None, None, "local:0"), "--cluster"),
    ((None, None, "slurm:4"), "--cluster"),
    ((None, None, "local:two"), "--cluster"),
    ((None, "  ", None), "--scheduler"),
])
def test_bad_compute_options_name_the_option(options, key):
    with pytest.raises(SpecError) as err:
        compute_from_options(*options)
    assert err.value.key == key
    assert "\n" not in err.value.one_line()


def test_compute_options():
    assert compute_from_options(None, None, None) == Compute(workers=1)
    assert compute_from_options(3, None, None) == Compute(workers=3)
    assert compute_from_options(None, " tcp://10.0.0.1:8786 ", None) == Compute(scheduler="tcp://10.0.0.1:8786")
    c = compute_from_options(None, None, "local:4")
    assert c.local_cluster == 4 and c.distributed
    assert c.as_dict() == {"kind": "dask-local", "workers": 4}
    assert not Compute(workers=8).distributed


def _tasks(n, log):
    for i in range(n):
        log.append(i)  # consumed
        yield i, (i, 3)  # pow(i, 3)


@pytest.mark.parametrize("workers", [1, 2])
def test_runner_gives_every_result_by_tag_with_few_chunks_in_flight(workers):
    n = 40
    consumed, seen = [], {}
    with Runner(Compute(workers=workers)) as runner:
        for tag, value in runner.unordered(pow, _tasks(n, consumed), total=n):
            seen[tag] = value
            # chunks taken from the generator and not yet handed back
            assert len(consumed) - len(seen) <= IN_FLIGHT_PER_WORKER * workers
        assert runner.ordered(pow, [(i, 2) for i in range(7)]) == [i * i for i in range(7)]
    assert seen == {i: i ** 3 for i in range(n)}
