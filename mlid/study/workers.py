"""The study's process pool, whose workers die with the process that started them.

A :class:`concurrent.futures.ProcessPoolExecutor` shuts its workers down when its owner exits
normally, but not when the owner is killed (``kill -9``, the out-of-memory killer): the
workers are reparented to PID 1 and go on computing chunks nobody will store. Every worker
of :func:`process_pool` therefore watches its parent, in two ways:

* on Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)``: the kernel kills the worker the moment the
  thread that forked it exits (the pool forks its workers from the thread that submits the
  first task, which in :func:`mlid.study.run_study` outlives the pool);
* everywhere (POSIX), a daemon thread in the worker that every :data:`WATCH_INTERVAL` seconds
  compares ``os.getppid()`` with the parent it started under and checks that the process that
  made the pool is alive, and calls ``os._exit`` otherwise (the fallback where ``prctl`` is
  missing, and for start methods whose workers are forked by a server process).

Each worker also limits BLAS to one thread: one worker per core already uses them all, and
nested BLAS threads made small QR calls up to 100x slower on a 2-core machine.
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import os
import signal
import sys
import threading
import time

__all__ = ["WATCH_INTERVAL", "process_alive", "process_pool"]

#: Seconds between two looks of a worker's watchdog at its parent.
WATCH_INTERVAL = 0.5

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def process_pool(max_workers: int | None = None) -> cf.ProcessPoolExecutor:
    """A process pool whose workers exit when the calling process dies.

    Parameters
    ----------
    max_workers : int, optional
        Workers; one per core (``os.cpu_count()``) by default.
    """
    return cf.ProcessPoolExecutor(
        max_workers=max_workers or os.cpu_count() or 1,
        initializer=_init_worker,
        initargs=(os.getpid(),),
    )


def process_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (POSIX; ``True`` elsewhere, where it cannot be asked
    without signalling it).

    Parameters
    ----------
    pid : int
        Process id.
    """
    if os.name != "posix":
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    return True


def _init_worker(owner_pid: int) -> None:
    """Pool initializer: die with the owner (see the module's docstring), one BLAS thread."""
    _die_with_parent(owner_pid)
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def _die_with_parent(owner_pid: int) -> None:
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # no libc symbol: the watchdog alone
            pass
    parent = os.getppid()
    if parent != owner_pid and not process_alive(owner_pid):
        os._exit(1)  # the owner died before the death signal was armed
    watch = threading.Thread(
        target=_watch, args=(owner_pid, parent), name="mlid-parent-watch", daemon=True
    )
    watch.start()


def _watch(owner_pid: int, parent: int) -> None:
    while True:
        time.sleep(WATCH_INTERVAL)
        if os.getppid() != parent or not process_alive(owner_pid):
            os._exit(1)
