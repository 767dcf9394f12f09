"""Where chunks of work run: this process, a local process pool, or a Dask cluster.

The sweep and the optimiser split their work into chunks whose boundaries depend on the chunk size
only, and put the results back by index; *where* a chunk runs never changes a number. This module is
the one place that knows the places:

* ``Compute(workers=1)`` -- in this process;
* ``Compute(workers=N)`` -- a ``ProcessPoolExecutor`` of N processes, started once per run;
* ``Compute(scheduler="tcp://host:8786")`` -- the workers of a running ``dask scheduler``
  (local, SSH, Kubernetes, HPC through dask-jobqueue);
* ``Compute(local_cluster=N)`` -- a Dask ``LocalCluster`` of N single-threaded worker processes
  started (and stopped) by the command.

``Runner(compute)`` is a context manager with two ways to run ``fn(*args)`` over chunks:
:meth:`Runner.unordered` yields ``(tag, result)`` as chunks finish and keeps at most
``in_flight`` chunks submitted at a time (so the client holds a few chunks, not the whole grid), and
:meth:`Runner.ordered` returns the results in submission order.

Dask (``pip install -e '.[cluster]'``) is imported only when a scheduler or a local cluster is asked
for. A worker lost mid-chunk is Dask's business: the scheduler reschedules its tasks on the other
workers (``allowed-failures``), and a task that raised on a worker is retried ``RETRIES`` times.
A scheduler that cannot be reached within ``CONNECT_TIMEOUT`` seconds is bad input (exit 2,
key ``--scheduler``); one lost in the middle of a run raises :class:`ClusterLost` (exit 3), after the
chunks already finished were handed to the caller (the sweep's checkpoint, so ``--resume`` finishes it).
"""

from __future__ import annotations

import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator

from bendact_cli.errors import EXIT_NOT_CONVERGED, BendactError, SpecError

CONNECT_TIMEOUT = 10.0  # s: how long to wait for a scheduler before refusing the address
RETRIES = 2  # re-runs of a chunk whose task raised on a worker (a killed worker is rescheduled anyway)
IN_FLIGHT_PER_WORKER = 4  # chunks submitted per worker ahead of the results: keeps workers busy, memory flat


class ClusterLost(BendactError):
    """The Dask scheduler (or every worker) went away in the middle of a run."""

    exit_code = EXIT_NOT_CONVERGED


@dataclass(frozen=True)
class Compute:
    """Where a run's chunks go. ``workers``: processes of a local pool (1 = this process);
    ``scheduler``: address of a running Dask scheduler; ``local_cluster``: worker processes of a Dask
    LocalCluster started for the run."""

    workers: int = 1
    scheduler: str | None = None
    local_cluster: int | None = None

    @property
    def distributed(self) -> bool:
        return self.scheduler is not None or self.local_cluster is not None

    def describe(self) -> str:
        if self.scheduler is not None:
            return f"dask scheduler {self.scheduler}"
        if self.local_cluster is not None:
            return f"dask local cluster of {self.local_cluster} workers"
        return "in process" if self.workers == 1 else f"{self.workers} worker processes"

    def as_dict(self) -> dict[str, Any]:
        """For result.json."""
        if self.scheduler is not None:
            return {"kind": "dask", "scheduler": self.scheduler}
        if self.local_cluster is not None:
            return {"kind": "dask-local", "workers": self.local_cluster}
        return {"kind": "processes", "workers": self.workers}


def compute_from_options(workers: int | None, scheduler: str | None, cluster: str | None) -> Compute:
    """The command line's ``--workers N`` / ``--scheduler ADDRESS`` / ``--cluster local:N``, checked
    (SpecError naming the option: they exclude each other; N >= 1; ``local:N`` the only cluster form)."""
    given = [name for name, v in (("--workers", workers), ("--scheduler", scheduler), ("--cluster", cluster))
             if v is not None]
    if len(given) > 1:
        raise SpecError(f"{' and '.join(given)} exclude each other: --workers N runs a local process pool, "
                        "--scheduler ADDRESS a running Dask cluster, --cluster local:N a Dask cluster started "
                        "for the run", key=given[1])
    if scheduler is not None:
        address = scheduler.strip()
        if not address:
            raise SpecError("empty scheduler address (expected e.g. tcp://host:8786)", key="--scheduler")
        return Compute(scheduler=address)
    if cluster is not None:
        kind, _, n = cluster.partition(":")
        if kind.strip() != "local" or not n.strip().isdigit() or int(n) < 1:
            raise SpecError(f"--cluster {cluster!r}: expected local:N with N >= 1 worker processes "
                            "(for other clusters start a scheduler and use --scheduler)", key="--cluster")
        return Compute(local_cluster=int(n))
    workers = 1 if workers is None else int(workers)
    if workers < 1:
        raise SpecError(f"--workers must be >= 1, got {workers}", key="--workers")
    return Compute(workers=workers)


def single_blas_thread() -> None:
    """One BLAS thread in this (worker) process: N workers on N cores without oversubscription."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")  # for libraries loaded after this point
    try:
        from bendact_cli.design.sweep import set_blas_threads

        set_blas_threads(1)  # the BLAS already loaded (numpy's, scipy's)
    except Exception:  # noqa: BLE001 - a missing BLAS control only costs speed
        pass


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise SpecError("Dask is not installed: pip install -e '.[cluster]' (or use --workers N)",
                        key="--scheduler") from None
    return distributed


def _lost(exc: BaseException, done: int, total: int | None) -> ClusterLost:
    of = f" of {total}" if total is not None else ""
    return ClusterLost(f"the Dask cluster was lost after {done}{of} chunks ({type(exc).__name__}: "
                       f"{' '.join(str(exc).split()) or 'no message'}); finished chunks are kept: rerun with "
                       "--resume", key="--scheduler")


class Runner:
    """Runs ``fn(*args)`` chunks on a :class:`Compute` target (see the module docstring).

    ``initializer``: run once in every local pool process (``initargs`` its arguments); Dask workers
    get one BLAS thread each through a worker plugin instead (they outlive the run and may be on other
    machines, so nothing specific to this process is installed there)."""

    def __init__(self, compute: Compute, initializer: Callable[..., None] | None = None, initargs: tuple = ()):
        self.compute = compute
        self.initializer, self.initargs = initializer, initargs
        self._pool: ProcessPoolExecutor | None = None
        self._client = None
        self._cluster = None

    # ------------------------------------------------------------------ life cycle
    def __enter__(self) -> "Runner":
        c = self.compute
        if c.distributed:
            self._start_dask()
        elif c.workers > 1:
            self._pool = ProcessPoolExecutor(max_workers=c.workers, initializer=self.initializer,
                                             initargs=self.initargs)
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None
        if self._client is not None:
            try:
                self._client.close(timeout=CONNECT_TIMEOUT)
            except Exception:  # noqa: BLE001 - closing a lost client must not hide the run's own error
                pass
            self._client = None
        if self._cluster is not None:
            try:
                self._cluster.close(timeout=CONNECT_TIMEOUT)
            except Exception:  # noqa: BLE001
                pass
            self._cluster = None

    def _start_dask(self) -> None:
        distributed = _import_distributed()
        c = self.compute
        if c.local_cluster is not None:
            self._cluster = distributed.LocalCluster(n_workers=c.local_cluster, threads_per_worker=1,
                                                     processes=True, dashboard_address=":0",
                                                     silence_logs=50)
            address = self._cluster.scheduler_address
        else:
            address = c.scheduler
        try:
            self._client = distributed.Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            self.close()
            raise SpecError(f"cannot reach the Dask scheduler at {address} within {CONNECT_TIMEOUT:g} s "
                            f"({type(exc).__name__}); start one with `dask scheduler` and workers with "
                            "`dask worker ADDRESS`", key="--scheduler") from None
        try:
            self._client.run(single_blas_thread)
        except Exception:  # noqa: BLE001 - only speed is at stake
            pass

    @property
    def n_workers(self) -> int:
        """Workers available now (Dask: those connected to the scheduler, at least 1)."""
        if self._client is not None:
            try:
                return max(1, len(self._client.scheduler_info().get("workers", {})))
            except Exception:  # noqa: BLE001
                return 1
        return self.compute.workers if self._pool is not None else 1

    # ------------------------------------------------------------------ running
    def unordered(self, fn: Callable, tasks: Iterable[tuple[Any, tuple]], total: int | None = None,
                  in_flight: int | None = None) -> Iterator[tuple[Any, Any]]:
        """Yield ``(tag, fn(*args))`` for ``(tag, args)`` in ``tasks`` as they finish, with at most
        ``in_flight`` (default ``IN_FLIGHT_PER_WORKER`` x workers) submitted and not yet yielded.
        ``tasks`` is consumed lazily: a generator of chunks never materialises the whole grid."""
        tasks = iter(tasks)
        if self._pool is None and self._client is None:
            for tag, args in tasks:
                yield tag, fn(*args)
            return
        limit = max(1, int(in_flight or IN_FLIGHT_PER_WORKER * self.n_workers))
        if self._pool is not None:
            yield from self._unordered_pool(fn, tasks, limit)
        else:
            yield from self._unordered_dask(fn, tasks, limit, total)

    def _unordered_pool(self, fn, tasks, limit):
        pending: dict = {}
        exhausted = False
        while True:
            while not exhausted and len(pending) < limit:
                try:
                    tag, args = next(tasks)
                except StopIteration:
                    exhausted = True
                    break
                pending[self._pool.submit(fn, *args)] = tag
            if not pending:
                return
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                tag = pending.pop(fut)
                yield tag, fut.result()

    def _unordered_dask(self, fn, tasks, limit, total):
        distributed = _import_distributed()
        client = self._client
        lost_errors = (OSError, TimeoutError, distributed.comm.core.CommClosedError)
        try:
            from distributed.client import FutureCancelledError as _Cancelled
        except ImportError:  # older distributed
            from concurrent.futures import CancelledError as _Cancelled
        tags: dict = {}
        done = 0
        queue = distributed.as_completed(loop=client.loop)
        exhausted = False

        def top_up() -> None:
            nonlocal exhausted
            while not exhausted and len(tags) < limit:
                try:
                    tag, args = next(tasks)
                except StopIteration:
                    exhausted = True
                    return
                fut = client.submit(fn, *args, pure=False, retries=RETRIES)
                tags[fut.key] = tag
                queue.add(fut)

        try:
            top_up()
            while tags:
                fut = next(queue)
                tag = tags.pop(fut.key)
                try:
                    result = fut.result(timeout=None)
                except BendactError:
                    raise
                except (_Cancelled, *lost_errors) as exc:
                    raise _lost(exc, done, total) from None
                fut.release()
                done += 1
                top_up()
                yield tag, result
        except StopIteration:  # as_completed emptied by a lost scheduler
            raise _lost(RuntimeError("no results"), done, total) from None
        except lost_errors as exc:
            raise _lost(exc, done, total) from None

    def ordered(self, fn: Callable, args_list: list[tuple]) -> list:
        """``[fn(*args) for args in args_list]``, run on the target; results in input order."""
        out: list = [None] * len(args_list)
        for i, res in self.unordered(fn, ((i, a) for i, a in enumerate(args_list)), total=len(args_list)):
            out[i] = res
        return out
