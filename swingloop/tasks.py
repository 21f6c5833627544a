"""Run independent study tasks on every core, or on a Dask cluster, with a progress bar.

Local: a ``multiprocessing`` pool, one process per core (Ctrl-C or SIGTERM terminates it at
once). Cluster: ``dask.distributed`` when a scheduler address is given (``--scheduler
tcp://HOST:PORT`` or the environment variable ``DASK_SCHEDULER_ADDRESS``); the workers need
swingloop installed. Tasks are deterministic functions of their arguments, so a study gives
the same results wherever its tasks run; Dask is imported only when a scheduler is named.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Hashable, Iterable, Iterator
from typing import Any

from swingloop.bus.cli import check_interrupted, deferred_interrupts
from swingloop.bus.errors import SwingloopError

Task = tuple[Hashable, Callable[..., Any], tuple[Any, ...]]
SCHEDULER_ENV = "DASK_SCHEDULER_ADDRESS"
CONNECT_TIMEOUT_S = 30


class ClusterError(SwingloopError):
    """The Dask scheduler cannot be reached, or Dask is not installed."""


def scheduler_address(explicit: str | None = None) -> str | None:
    """The scheduler to use: ``explicit``, else $DASK_SCHEDULER_ADDRESS, else None (local)."""
    return explicit or os.environ.get(SCHEDULER_ENV) or None


def run_tasks(tasks: Iterable[Task], *, jobs: int | None = None, progress: Any = None,
              scheduler: str | None = None) -> dict[Hashable, Any]:
    """Run ``fn(*args)`` for each ``(key, fn, args)``; returns {key: result}.

    Functions and arguments must be picklable (module-level). ``progress`` is a tqdm-like
    bar whose total grows by the number of tasks. One process per core by default; with
    ``jobs=1`` everything runs in this process (easier to debug and profile).
    """
    return dict(iter_tasks(tasks, jobs=jobs, progress=progress, scheduler=scheduler))


def iter_tasks(tasks: Iterable[Task], *, jobs: int | None = None, progress: Any = None,
               scheduler: str | None = None) -> Iterator[tuple[Hashable, Any]]:
    """(key, result) pairs as the tasks finish (in any order)."""
    tasks = list(tasks)
    if progress is not None:
        progress.total = (progress.total or 0) + len(tasks)
        progress.refresh()
    address = scheduler_address(scheduler)
    jobs = jobs or min(len(tasks), os.cpu_count() or 1) or 1
    if (address or jobs > 1) and len(tasks) > 1:
        # the first task here, before fanning out: it compiles (or loads) the kernels the
        # others need, so workers never race on the compile cache (forked pool workers
        # inherit them; Dask workers load the cache this process wrote)
        source = itertools.chain([_call(tasks[0])], _on_dask(tasks[1:], address) if address
                                 else _on_pool(tasks[1:], jobs))
    else:
        source = (_call(t) for t in tasks)
    check_interrupted()
    for key, value in source:
        check_interrupted()  # a safe point: a signal lost where it arrived is raised here
        if progress is not None:
            progress.update(1)
        yield key, value


HELD = {signal.SIGINT, signal.SIGTERM}


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM held back (blocked) inside the block and delivered at its end: a
    signal that arrives while the pool forks would otherwise raise inside an at-fork
    handler, where Python ignores the exception, and be lost."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, HELD)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _on_pool(tasks: list[Task], jobs: int) -> Iterator[tuple[Hashable, Any]]:
    pool = None
    try:
        # an interrupt during the pool's creation is raised once ``pool`` holds it, so the
        # pool is terminated below (seen: one raised inside the constructor left the pool
        # running; at exit its worker-handler thread re-forked the workers multiprocessing
        # had terminated, and they stayed, orphaned, blocked on their queue for good)
        with deferred_interrupts(), signals_held():
            pool = multiprocessing.Pool(processes=jobs, initializer=_quiet_worker)
        yield from pool.imap_unordered(_call, tasks)
    except BaseException:
        if pool is not None:
            with deferred_interrupts(raise_after=False):  # a second Ctrl-C cannot cut it
                pool.terminate()  # Ctrl-C, SIGTERM or a failed task: stop the workers now
        raise
    finally:
        if pool is not None:  # a Ctrl-C while it closes is raised after, unless one is
            with deferred_interrupts(raise_after=sys.exc_info()[0] is None):  # on its way
                pool.close()
                pool.join()


def _on_dask(tasks: list[Task], address: str) -> Iterator[tuple[Hashable, Any]]:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise ClusterError(f"--scheduler {address}: Dask is not installed (pip install "
                           "'swingloop[cluster]')") from None
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except OSError as e:
        raise ClusterError(f"--scheduler {address}: cannot reach the scheduler ({e})") from None
    with client:
        futures = client.map(_call, tasks, pure=False)
        try:
            for fut in as_completed(futures, loop=client.loop):
                yield fut.result()
        except BaseException:
            client.cancel(futures)
            raise


def _quiet_worker() -> None:
    """Workers leave Ctrl-C to the parent (which stops them) and die quietly on SIGTERM."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, HELD)  # forked while the parent held them


def _call(task: Task) -> tuple[Hashable, Any]:
    key, fn, args = task
    return key, fn(*args)
