"""A second core for the loop: one thread that runs a compiled call while the caller goes on.

Lives here: ``Worker`` and ``worker()``, the process's one worker thread, and ``cores()``, how
many the loop may use. Its user is ``behaviour.paper.PredictAhead``: the closed-loop filters'
next step computed while the rest of the control period runs.

Why a thread and what it needs. The compiled kernels release the GIL (``nogil``), so a
thread running one runs on the other core while the caller's Python goes on. Handing a job
over costs two lock hand-offs: ``submit`` blocks until the worker has taken the job (then the
GIL passes to the worker, which gives it back on entering the kernel; a worker woken while
the caller keeps the GIL would wait for the interpreter's switch interval, 5 ms). ``wait``
blocks until the job is done. One job at a time; the thread is a daemon, started on first
use, and started again in a forked child (which has no threads).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import Any

__all__ = ["Job", "Worker", "cores", "worker"]

THREADS_ENV = "ACOMMS_SIM_THREADS"
"""Environment variable: how many cores one run may use (1: the loop runs on one thread)."""


def cores() -> int:
    """The cores this run may use: ``ACOMMS_SIM_THREADS`` if set (at least 1), else
    ``OMP_NUM_THREADS`` if set (a sweep's Dask workers run with 1: one run per core), else
    the cores this process may run on, at most 2."""
    given = (os.environ.get(THREADS_ENV, "").strip()
             or os.environ.get("OMP_NUM_THREADS", "").strip())
    if given:
        try:
            return max(1, int(given))
        except ValueError:
            return 1
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # (not on every platform)
        n = os.cpu_count() or 1
    return min(2, n)


class Job:
    """One submitted call: ``wait()`` blocks until it has run and re-raises what it raised."""

    def __init__(self, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
        self.fn, self.args = fn, args
        self.error: BaseException | None = None
        self._done = threading.Lock()
        self._done.acquire()

    def running(self) -> bool:
        """Not done yet."""
        return self._done.locked()

    def wait(self) -> None:
        self._done.acquire()
        self._done.release()  # (a second wait returns at once)
        if self.error is not None:
            raise self.error


class Worker:
    """A daemon thread running one ``Job`` at a time (``submit``)."""

    def __init__(self) -> None:
        self._go = threading.Lock()
        self._go.acquire()
        self._taken = threading.Lock()
        self._taken.acquire()
        self._free = threading.Lock()
        self._job: Job | None = None
        self._thread = threading.Thread(target=self._loop, name="acomms-sim-worker",
                                        daemon=True)
        self._thread.start()

    def submit(self, fn: Callable[..., Any], args: tuple[Any, ...]) -> Job:
        """Run ``fn(*args)`` on the worker; returns once the worker has taken it."""
        self._free.acquire()  # the previous job is done
        job = self._job = Job(fn, args)
        self._go.release()
        self._taken.acquire()
        return job

    def _loop(self) -> None:
        while True:
            self._go.acquire()
            job = self._job
            assert job is not None
            self._job = None
            self._taken.release()
            try:
                job.fn(*job.args)
            except BaseException as e:  # handed to the caller's wait
                job.error = e
            finally:
                self._free.release()
                job._done.release()
            del job  # (the last job's arrays are not kept alive until the next)


_WORKER: Worker | None = None


def worker() -> Worker:
    """The process's worker thread (started on first use)."""
    global _WORKER
    if _WORKER is None:
        _WORKER = Worker()
    return _WORKER


def _forget_worker() -> None:  # a forked child has no worker thread: it starts its own
    global _WORKER
    _WORKER = None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_worker)
