"""Run independent study tasks on every core, with an optional progress bar."""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Hashable, Iterable
from typing import Any

Task = tuple[Hashable, Callable[..., Any], tuple[Any, ...]]


def run_tasks(tasks: Iterable[Task], *, jobs: int | None = None, progress: Any = None
              ) -> dict[Hashable, Any]:
    """Run ``fn(*args)`` for each ``(key, fn, args)``; returns {key: result}.

    Functions and arguments must be picklable (module-level). ``progress`` is a tqdm-like
    bar whose total grows by the number of tasks. One process per core by default; with
    ``jobs=1`` everything runs in this process (easier to debug and profile).
    """
    tasks = list(tasks)
    if progress is not None:
        progress.total = (progress.total or 0) + len(tasks)
        progress.refresh()
    jobs = jobs or min(len(tasks), os.cpu_count() or 1) or 1
    out: dict[Hashable, Any] = {}
    if jobs <= 1:
        for key, fn, args in tasks:
            out[key] = fn(*args)
            if progress is not None:
                progress.update(1)
        return out
    pool = multiprocessing.Pool(processes=jobs, initializer=_quiet_worker)
    try:
        for key, value in pool.imap_unordered(_call, tasks):
            out[key] = value
            if progress is not None:
                progress.update(1)
    except BaseException:
        pool.terminate()  # Ctrl-C, SIGTERM or a failed task: stop the workers now
        raise
    finally:
        pool.close()
        pool.join()
    return out


def _quiet_worker() -> None:
    """Workers leave Ctrl-C to the parent (which stops them) and die quietly on SIGTERM."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _call(task: Task) -> tuple[Hashable, Any]:
    key, fn, args = task
    return key, fn(*args)
