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

Under glibc each worker keeps the memory it frees for its next chunk
(:func:`keep_freed_memory`).
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import os
import signal
import sys
import threading
import time

__all__ = ["WATCH_INTERVAL", "keep_freed_memory", "process_alive", "process_pool"]

#: Seconds between two looks of a worker's watchdog at its parent.
WATCH_INTERVAL = 0.5

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
_M_TRIM_THRESHOLD, _M_MMAP_MAX = -1, -4  # mallopt parameters, <malloc.h>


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
    keep_freed_memory()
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


def keep_freed_memory() -> bool:
    """Under glibc, serve large arrays from the heap and keep freed memory for reuse.

    glibc maps each allocation above its mmap threshold (at most 32 MiB) afresh and unmaps
    it when freed. A chunk's signals are 70-90 MB each, so every chunk would fault its
    arrays in again, page by page, zeroed by the kernel. With ``M_MMAP_MAX = 0`` they come
    from the heap instead, and with ``M_TRIM_THRESHOLD`` at its largest the heap is not
    returned to the system between chunks, so the next chunk reuses the same pages.

    Measured on 2 cores, ``mlid reproduce --runs 10000``, with and without, back to back:
    page faults 310,000-321,000 -> 133,000-135,000, system CPU time 1.9-2.3 -> 1.3 s (the
    wall time's own spread on this machine, 2 s, hides the 0.3-0.5 s this saves). The
    largest process's peak memory rose from 486 to 518 MB: the heap holds what the chunk's
    peak held, plus some fragmentation. Called in every worker of
    :func:`process_pool`; elsewhere (musl, macOS, Windows) nothing changes.

    Returns
    -------
    bool
        Whether glibc took both settings.
    """
    if not hasattr(os, "confstr"):
        return False
    try:
        if not os.confstr("CS_GNU_LIBC_VERSION"):
            return False
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, ValueError, AttributeError):  # not glibc, or no such symbol
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(_M_MMAP_MAX, 0)) and bool(mallopt(_M_TRIM_THRESHOLD, 2**31 - 1))
