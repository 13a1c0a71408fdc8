"""The one worker pool: jobs in worker processes (or this one), errors as clear as in this one.

Each worker builds its state once (``init(*initargs)``: an env, a policy) and
runs many jobs. The state is built lazily, inside the first job a worker runs,
and every job's exception comes back as a value: so a bad setting ends as the
same exception, with the same message, as with one worker (not as
``BrokenProcessPool``), and the message says which job raised it
(``describe(job)``: the episode, the seed). Worker tracebacks are kept as the
exception's cause.
"""

from __future__ import annotations

import ctypes
import os
import pickle
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from typing import Any, TypeVar

J = TypeVar("J")
R = TypeVar("R")

_STATE: dict[str, Any] = {}  # per process: the init function, its args, and whether it ran


class WorkerTraceback(Exception):
    """The traceback of an exception raised in a worker process (shown as its cause)."""


PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _die_with_owner(owner: int) -> None:
    """Linux: have the kernel SIGTERM this worker when its parent dies, even by SIGKILL (or out of memory),
    which runs no shutdown: such workers used to go on, orphaned, eating the cores. The parent is the
    process that made the pool (spawn) or its forkserver, which ends with it; the thread that made the
    pool must outlive it (the kernel watches that thread)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):  # no libc to ask: the SIGTERM path still ends the workers
        return
    try:
        os.kill(owner, 0)
    except ProcessLookupError:  # the owner died before prctl ran: nothing will signal us, so end now
        os._exit(1)


def _remember(owner: int, init: Callable[..., Any] | None, initargs: tuple) -> None:
    _die_with_owner(owner)
    _STATE.clear()
    _STATE.update(init=init, initargs=initargs, ready=init is None)


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling (it crosses back to the parent), else a RuntimeError with its text."""
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:  # noqa: BLE001 - e.g. an exception class whose __init__ takes other arguments
        return RuntimeError(f"{type(exc).__name__}: {exc}")


def _call(fn: Callable[[Any], Any], job: Any) -> tuple[bool, Any, str]:
    """Run one job in a worker: (True, result, "") or (False, exception, its traceback)."""
    try:
        if not _STATE.get("ready"):
            _STATE["init"](*_STATE["initargs"])
            _STATE["ready"] = True
        return True, fn(job), ""
    except Exception as e:  # noqa: BLE001 - every job error goes back to the parent as a value
        return False, _portable(e), traceback.format_exc()


def _exit_on_sigterm() -> bool:
    """Make SIGTERM (``kill``, a session's stop) end this process as SystemExit(143), not at once: the
    pool's shutdown then runs and its workers end too. Killed outright, the parent left the workers
    collecting episodes into the folder the user was deleting. Only the main thread may set handlers,
    and a handler the program set itself is kept. True if it set one (the pool restores the default)."""
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
        signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
        return True
    return False


def _with_job(exc: BaseException, where: str) -> BaseException:
    """``exc`` with a note naming the job it came from (printed under its message)."""
    if hasattr(exc, "add_note"):
        exc.add_note(where)
    return exc


class WorkerPool:
    """``workers`` processes (``workers <= 1``: this process), each with state from ``init(*initargs)``.

    ``context``: the multiprocessing start method ("spawn" is safe with torch threads; "forkserver" starts
    faster). ``close`` tears the state down in this process (workers' states end with their processes).
    """

    def __init__(self, workers: int, init: Callable[..., Any] | None = None, initargs: tuple = (),
                 close: Callable[[], Any] | None = None, context: str = "spawn") -> None:
        self.workers, self.init, self.initargs, self.close_state = max(1, int(workers)), init, initargs, close
        self.context = context
        self._pool: ProcessPoolExecutor | None = None
        self._local_ready = False
        self._sigterm_set = False  # SIGTERM -> SystemExit while the workers live (restored by close)

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._sigterm_set:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            self._sigterm_set = False
        if self._local_ready and self.close_state is not None:
            self.close_state()
        self._local_ready = False

    def run(self, fn: Callable[[J], R], jobs: Iterable[J], describe: Callable[[J], str] = str,
            ordered: bool = False) -> Iterator[tuple[J, R]]:
        """(job, result) pairs: in job order when ``ordered``, else as they finish.

        The first job that raises stops the run: the exception is raised here with a note naming the job;
        pending jobs are cancelled. ``fn`` must be picklable (a module-level function) when workers > 1.
        """
        jobs = list(jobs)
        if self.workers == 1:
            yield from self._run_here(fn, jobs, describe)
        else:
            yield from self._run_in_workers(fn, jobs, describe, ordered)

    def _run_here(self, fn: Callable[[J], R], jobs: list[J], describe: Callable[[J], str]) -> Iterator[tuple[J, R]]:
        for job in jobs:
            try:
                if not self._local_ready:
                    if self.init is not None:
                        self.init(*self.initargs)
                    self._local_ready = True
                result = fn(job)
            except Exception as e:
                _with_job(e, f"(while running {describe(job)})")
                raise
            yield job, result

    def _run_in_workers(self, fn: Callable[[J], R], jobs: list[J], describe: Callable[[J], str],
                        ordered: bool) -> Iterator[tuple[J, R]]:
        if self._pool is None:
            self._sigterm_set = self._sigterm_set or _exit_on_sigterm()
            self._pool = ProcessPoolExecutor(min(self.workers, max(1, len(jobs))), mp_context=get_context(self.context),
                                             initializer=_remember, initargs=(os.getpid(), self.init, self.initargs))
        futures: dict[Future, int] = {self._pool.submit(_call, fn, job): i for i, job in enumerate(jobs)}
        done: dict[int, Any] = {}
        next_out = 0
        pending = set(futures)
        try:
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in sorted(finished, key=futures.get):
                    i = futures[f]
                    try:
                        ok, value, tb = f.result()
                    except BrokenProcessPool:
                        raise RuntimeError(f"a worker process died (killed, e.g. out of memory, or crashed) while "
                                           f"running {describe(jobs[i])}; with one worker the error, if any, is "
                                           f"raised in this process") from None
                    if not ok:
                        raise _with_job(value, f"(in a worker process, while running {describe(jobs[i])})") \
                            from WorkerTraceback(tb.rstrip())
                    if not ordered:
                        yield jobs[i], value
                    else:
                        done[i] = value
                while ordered and next_out in done:
                    yield jobs[next_out], done.pop(next_out)
                    next_out += 1
        except BaseException:
            for f in pending:
                f.cancel()
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
            raise
