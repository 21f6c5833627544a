"""Run independent study tasks on every core, with an optional progress bar."""

from __future__ import annotations

import os
from collections.abc import Callable, Hashable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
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
    with ProcessPoolExecutor(max_workers=jobs) as ex:
        futs = {ex.submit(fn, *args): key for key, fn, args in tasks}
        for f in as_completed(futs):
            out[futs[f]] = f.result()
            if progress is not None:
                progress.update(1)
    return out
