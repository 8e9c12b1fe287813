"""Running independent jobs inline, on a local process pool, or on any given Executor (internal)."""

from __future__ import annotations

import os
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from typing import Any, Callable, Iterator, Sequence


def run_jobs(fn: Callable[..., Any], jobs: Sequence[tuple], *, executor: Executor | None = None,
             workers: int | None = None) -> Iterator[tuple[int, Any, BaseException | None]]:
    """Yield ``(index, result, None)`` or ``(index, None, exception)`` for each ``fn(*jobs[index])``,
    in completion order.

    With no ``executor``: a process pool of ``workers`` processes (default: up to 2) when there is
    more than one job and more than one worker, else inline. A pool made here is shut down (pending
    jobs cancelled) when the iteration ends, also early or by an exception.
    """
    n = workers or min(2, os.cpu_count() or 1)
    own = None
    try:
        if executor is None and n > 1 and len(jobs) > 1:
            own = executor = ProcessPoolExecutor(max_workers=n)
        if executor is None:
            for i, args in enumerate(jobs):
                try:
                    yield i, fn(*args), None
                except Exception as exc:
                    yield i, None, exc
            return
        futs = {executor.submit(fn, *args): i for i, args in enumerate(jobs)}
        for f in as_completed(futs):
            try:
                yield futs[f], f.result(), None
            except Exception as exc:
                yield futs[f], None, exc
    finally:
        if own is not None:
            own.shutdown(wait=True, cancel_futures=True)
