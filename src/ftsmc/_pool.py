"""Running independent jobs inline, on a local process pool, or on any given Executor (internal)."""

from __future__ import annotations

import itertools
import multiprocessing
import os
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from typing import Any, Callable, Iterable, Iterator

#: how long an interrupted run of jobs waits for the jobs in flight before it stops them [s]
DRAIN_GRACE = 2.0


def _exit_with_parent(parent: int) -> None:
    """Pool initializer: a worker whose parent is gone (``kill -9`` of the client) exits at once
    instead of running on, re-parented, and writing files nobody will log."""

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, name="ftsmc-parent-watch", daemon=True).start()


class Jobs:
    """``fn(*jobs[i])`` for each job, inline, on a local process pool (``workers`` > 1, more than
    one job; its workers exit when this process dies), or on ``executor``; at most ``window`` jobs
    are in flight at once, and each future is released once its result is taken.

    ``jobs`` may be any iterable (a generator is consumed only as the window frees up). Iterating
    yields ``(index, result, None)`` or ``(index, None, exception)`` in completion order, ``index``
    counting the jobs in the order they were taken.
    After an interruption, :meth:`drain` stops submitting, gives the jobs in flight :data:`DRAIN_GRACE`
    seconds and yields each as it finishes (so that the caller logs it at once, even if a second
    interruption follows); a pool made here is shut down on exit, its workers terminated at once if
    the exit is an interruption (what they were running was not finished, so nothing finished is lost).
    """

    def __init__(
        self,
        fn: Callable[..., Any],
        jobs: Iterable[tuple],
        *,
        executor: Executor | None = None,
        workers: int | None = None,
        window: int | None = None,
    ) -> None:
        self.fn = fn
        self.jobs = iter(jobs)  # consumed lazily: at most ``window`` are taken ahead of their results
        n = workers or min(2, os.cpu_count() or 1)
        self.own = None
        self.ahead: list[tuple] = []
        if executor is None and n > 1:
            self.ahead = list(itertools.islice(self.jobs, 2))  # a pool only for more than one job
            if len(self.ahead) > 1:
                self._before = set(multiprocessing.active_children())
                self.own = executor = ProcessPoolExecutor(
                    max_workers=n, initializer=_exit_with_parent, initargs=(os.getpid(),)
                )
        self.executor = executor
        self.window = max(1, window or 4 * n)
        self.pending: dict[Future, int] = {}
        self.next = 0
        self.exhausted = False

    def __enter__(self) -> "Jobs":
        return self

    def __exit__(self, exc_type: Any, *exc: Any) -> None:
        if exc_type is not None and not issubclass(exc_type, Exception) and self.own is not None:
            self.kill()  # interrupted (Ctrl-C, SIGTERM): do not wait for the chunks in flight
        self.close()

    def kill(self) -> None:
        """Stop a pool made here now: cancel what has not started, terminate its workers."""
        own, self.own = self.own, None
        if own is None:
            return
        mine = [p for p in multiprocessing.active_children() if p not in self._before]
        own.shutdown(wait=False, cancel_futures=True)
        for p in mine:
            p.terminate()
        for p in mine:
            p.join(timeout=5)

    def close(self) -> None:
        if self.own is not None:
            self.own.shutdown(wait=True, cancel_futures=True)
            self.own = None

    def _pull(self) -> tuple | None:
        if self.ahead:
            return self.ahead.pop(0)
        if self.exhausted:
            return None
        try:
            return next(self.jobs)
        except StopIteration:
            self.exhausted = True
            return None

    def _fill(self) -> None:
        while len(self.pending) < self.window:
            args = self._pull()
            if args is None:
                return
            self.pending[self.executor.submit(self.fn, *args)] = self.next  # type: ignore[union-attr]
            self.next += 1

    @staticmethod
    def _take(fut: Future, i: int) -> tuple[int, Any, BaseException | None]:
        try:
            return i, fut.result(), None
        except BaseException as exc:  # noqa: BLE001 - handed to the caller, who tells faults apart
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            return i, None, exc

    def __iter__(self) -> Iterator[tuple[int, Any, BaseException | None]]:
        if self.executor is None:
            while (args := self._pull()) is not None:
                i = self.next
                self.next += 1
                try:
                    yield i, self.fn(*args), None
                except Exception as exc:
                    yield i, None, exc
            return
        self._fill()
        client = getattr(self.executor, "_client", None)  # a Dask ClientExecutor's client
        while self.pending:
            done, _ = wait(list(self.pending), timeout=1.0, return_when=FIRST_COMPLETED)
            if not done and client is not None and getattr(client, "status", "running") in ("closed", "closing"):
                # the client gave up reconnecting to a lost scheduler: what is in flight will never come
                raise ConnectionError(f"the Dask client lost its scheduler (client {client.status})")
            for fut in done:
                i = self.pending.pop(fut)
                yield self._take(fut, i)
            self._fill()

    def drain(self, grace: float | None = None) -> Iterator[tuple[int, Any, BaseException | None]]:
        """After an interruption: cancel what has not started, give what has ``grace`` seconds
        (default :data:`DRAIN_GRACE`), yield each as it finishes (what finished before, first)."""
        self.exhausted, self.ahead = True, []  # submit nothing more
        for fut in list(self.pending):
            fut.cancel()
        deadline = time.monotonic() + (DRAIN_GRACE if grace is None else grace)
        client = getattr(self.executor, "_client", None)
        while self.pending:
            for fut in [f for f in self.pending if f.done()]:
                i = self.pending.pop(fut)
                if not fut.cancelled() and fut.exception() is None:
                    yield i, fut.result(), None
            left = deadline - time.monotonic()
            if (
                not self.pending
                or left <= 0
                or (client is not None and getattr(client, "status", "running") in ("closed", "closing"))
            ):
                break
            wait(list(self.pending), timeout=min(left, 0.5), return_when=FIRST_COMPLETED)
        self.pending.clear()


def run_jobs(
    fn: Callable[..., Any], jobs: Iterable[tuple], *, executor: Executor | None = None, workers: int | None = None
) -> Iterator[tuple[int, Any, BaseException | None]]:
    """Yield ``(index, result, None)`` or ``(index, None, exception)`` for each ``fn(*jobs[index])``,
    in completion order (see :class:`Jobs`)."""
    with Jobs(fn, jobs, executor=executor, workers=workers) as j:
        yield from j
