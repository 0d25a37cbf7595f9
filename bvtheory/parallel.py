"""Independent tasks in parallel: joblib's loky processes on this machine, or a Dask cluster.

One executor for every job of the project that is a list of independent tasks: the learning
grid's trials (:func:`learn.grid.reproduce`) and the points of the proved stability map
(:func:`bvtheory.proved_stability_map`). Both call :func:`run_unordered` with a module-level
function and its argument tuples, and get the results back as they finish:

* ``n_jobs=1``, no scheduler: in this process, in order;
* ``n_jobs > 1``: joblib's loky worker processes (at most one per task and per CPU,
  :func:`worker_count`), each watching this process so that it exits within
  :data:`PARENT_POLL_SECONDS` when this process dies (even by SIGKILL), instead of running on;
* ``scheduler="tcp://host:8786"``: the tasks go to that Dask distributed scheduler
  (``client.submit`` + ``as_completed``), ``n_jobs`` is ignored; a larger job goes to a cluster
  unchanged.

The task function must be importable by the workers (defined at module level) and its arguments
and result picklable. The executor never changes a result: the callers' tasks are deterministic
functions of their arguments, so the same tasks give the same results with any number of
workers, in any order of completion (tests/test_grid.py, tests/test_stability_map.py).

Threads. Each task may itself compute in :func:`bvtheory.threads.thread_count` threads (the
roll-outs, the prover). ``worker_threads=k`` sets ``BVTHEORY_THREADS=k`` in the local worker
processes, unless the variable is set already (then the workers inherit it), so that W workers
of k threads fill the CPUs without oversubscribing them; Dask workers are configured on the
cluster and are left alone.

>>> list(run_unordered(pow, [(2, 3), (3, 2)], n_jobs=1))
[8, 9]
>>> worker_count(1000, 1), worker_count(2, 0)
(1, 1)
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from ._validate import shown
from .threads import ENV_THREADS, available_cpus

#: Seconds between a worker's checks that the process that started it is alive: a worker whose
#: parent died (``kill -9``) exits within about this time instead of running on (loky's idle
#: workers would otherwise wait 300 s, busy ones finish their task first).
PARENT_POLL_SECONDS = 0.5


def worker_count(n_jobs: int, n_tasks: int) -> int:
    """Worker processes worth starting: ``n_jobs`` capped by the tasks to run and the CPUs (more
    workers than either only cost start-up time and memory).

    >>> worker_count(1000, 1), worker_count(2, 0)
    (1, 1)
    """
    return max(1, min(n_jobs, n_tasks, available_cpus()))


def check_jobs(n_jobs: Any, name: str = "n_jobs") -> int:
    """``n_jobs`` if it is an integer >= 1, else a ValueError naming ``name``."""
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise ValueError(f"`{name}` must be an integer >= 1 (worker processes), got {shown(n_jobs)}")
    return n_jobs


def check_scheduler(scheduler: Any, name: str = "scheduler") -> str | None:
    """``scheduler`` if it is None or a non-empty address string, else a ValueError naming ``name``."""
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise ValueError(f"`{name}` must be a Dask scheduler address such as 'tcp://host:8786', or None, "
                         f"got {shown(scheduler)}")
    return scheduler


_WATCHED_PARENT: list[int] = []


def _start_worker(parent_pid: int, threads: int | None) -> None:
    """loky's initializer of every local worker: its thread count, then the parent watch."""
    if threads is not None and not os.environ.get(ENV_THREADS, "").strip():
        os.environ[ENV_THREADS] = str(threads)
    _watch_parent(parent_pid)


def _watch_parent(parent_pid: int) -> None:
    """In a worker process: exit as soon as ``parent_pid`` is no longer this process's parent (it
    died and the worker was re-parented), checked every :data:`PARENT_POLL_SECONDS` by a daemon
    thread; started once per worker, a no-op in the parent itself."""
    if os.getpid() == parent_pid or _WATCHED_PARENT:
        return
    if os.getppid() != parent_pid:
        os._exit(1)
    _WATCHED_PARENT.append(parent_pid)

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_SECONDS)
            if os.getppid() != parent_pid:
                try:
                    sys.stderr.write(f"bvtheory worker {os.getpid()}: parent {parent_pid} died; exiting\n")
                finally:
                    os._exit(1)

    threading.Thread(target=watch, name="bvtheory-parent-watch", daemon=True).start()


def run_unordered(fn: Callable[..., Any], tasks: Sequence[tuple], *, n_jobs: int = 1, scheduler: str | None = None,
                  keys: Sequence[str] | None = None, worker_threads: int | None = None) -> Iterator[Any]:
    """``fn(*task)`` for every task, yielded as each finishes (the module docstring).

    Parameters
    ----------
    fn : callable
        A module-level function (the workers import it by name).
    tasks : sequence of tuple
        Its positional arguments, one tuple per task.
    n_jobs : int
        Local worker processes (1: in this process, in order). Pass :func:`worker_count`'s number:
        this function starts as many as it is given.
    scheduler : str, optional
        A Dask distributed scheduler's address: the tasks go there, ``n_jobs`` is ignored.
    keys : sequence of str, optional
        Dask task keys, one per task (unique; name the job and the task so the scheduler's
        dashboard says what runs). Default: Dask's own.
    worker_threads : int, optional
        ``BVTHEORY_THREADS`` of the local workers when ``n_jobs > 1`` (unless it is set already).

    Yields
    ------
    Whatever ``fn`` returns, in the order the tasks finish (callers put their task's index in it).
    An exception of a task is raised here.
    """
    check_jobs(n_jobs)
    check_scheduler(scheduler)
    tasks = list(tasks)
    if keys is not None and len(keys) != len(tasks):
        raise ValueError(f"`keys` must give one key per task ({len(tasks)}), got {len(keys)}")
    if scheduler:
        yield from _dask(fn, tasks, scheduler, keys)
    elif n_jobs == 1:
        for task in tasks:
            yield fn(*task)
    else:
        yield from _loky(fn, tasks, n_jobs, worker_threads)


def _loky(fn: Callable[..., Any], tasks: list[tuple], n_jobs: int, worker_threads: int | None) -> Iterator[Any]:
    from joblib import Parallel, delayed
    from joblib._parallel_backends import LokyBackend

    # Every worker watches this process from its start (loky's initializer), so a worker killed
    # with its parent at any moment, even before its first task, does not idle on.
    backend = LokyBackend(initializer=_start_worker, initargs=(os.getpid(), worker_threads))
    par = Parallel(n_jobs=n_jobs, backend=backend, return_as="generator_unordered")
    yield from par(delayed(fn)(*task) for task in tasks)


def _dask(fn: Callable[..., Any], tasks: list[tuple], scheduler: str, keys: Sequence[str] | None) -> Iterator[Any]:
    from dask.distributed import Client, as_completed

    with Client(scheduler) as client:
        if keys is None:
            futures = [client.submit(fn, *task, pure=False) for task in tasks]
        else:
            futures = [client.submit(fn, *task, pure=False, key=key) for task, key in zip(tasks, keys)]
        for fut in as_completed(futures):
            yield fut.result()
