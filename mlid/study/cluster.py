"""A study's chunks as Dask tasks (``dask.distributed``), on a local or a running cluster.

:func:`dask_executor` opens a :class:`distributed.Client` -- to the scheduler at ``address``
(``tcp://HOST:PORT``), or to a :class:`distributed.LocalCluster` of one single-threaded
worker process per core when no address is given -- and yields a
:class:`concurrent.futures.Executor` for :func:`mlid.study.run_study`: every chunk is one
Dask task (:func:`mlid.study.chunk.process_chunk`), its result sent back to the process
that runs the study, which alone writes the chunk files. So

* the chunks' numbers are the process pool's, bit for bit: a chunk is a deterministic
  function of the settings and its index (remnants from ``default_rng([seed, i])``), and
  every task runs with one BLAS thread, as the pool's workers do. (On workers of another CPU
  kind the compiled kernels and BLAS may round differently: bit for bit holds for workers
  of the same CPU and library builds, to rounding otherwise);
* a worker lost mid-study (killed, out of memory, its machine gone) costs only its chunks in
  flight: the scheduler runs them again on another worker (up to Dask's
  ``distributed.scheduler.allowed-failures`` times, 3 by default), and since only the
  study's process writes, a chunk is stored once, when its one result arrives;
* resume is the study's own (:mod:`mlid.study.runner`): a study stopped with its cluster is
  started again with the same ``--out`` and computes only the chunks not on disk.

Dask is an optional dependency: ``pip install 'mlid[dask]'``. The workers of a remote
cluster must have ``mlid`` installed (the same version: the task is a reference to
:func:`~mlid.study.chunk.process_chunk`, not its code).
"""

from __future__ import annotations

import concurrent.futures as cf
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from mlid.study.settings import StudyError

__all__ = ["DaskChunkExecutor", "dask_executor"]

#: Seconds to wait for a remote scheduler to answer before giving up.
CONNECT_TIMEOUT = 20.0


def _one_blas_thread(fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)`` with BLAS limited to one thread (as the process pool's workers are)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return fn(*args)


class DaskChunkExecutor(cf.Executor):
    """A :class:`concurrent.futures.Executor` whose tasks are Dask tasks of ``client``.

    Each ``submit`` is one ``client.submit`` (``pure=False``: a chunk submitted again, as on
    resume, runs again) run with one BLAS thread; the returned futures are
    :class:`concurrent.futures.Future` objects, so :func:`concurrent.futures.as_completed`
    works on them.

    Parameters
    ----------
    client : distributed.Client
        A connected client.
    """

    def __init__(self, client: Any) -> None:
        self.client = client
        self._executor = client.get_executor(pure=False)

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        if kwargs:
            raise TypeError("DaskChunkExecutor.submit takes positional arguments only")
        return self._executor.submit(_one_blas_thread, fn, *args)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._executor.shutdown(wait=wait and not cancel_futures)


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise StudyError(
            "the Dask executor needs dask.distributed, which is not installed: "
            "pip install 'mlid[dask]'"
        ) from None
    return distributed


@contextmanager
def dask_executor(
    address: str | None = None, *, workers: int | None = None
) -> Iterator[DaskChunkExecutor]:
    """A Dask executor for :func:`mlid.study.run_study`; the client (and a local cluster)
    closed on exit.

    Parameters
    ----------
    address : str, optional
        The scheduler, ``tcp://HOST:PORT``; ``None`` starts a :class:`distributed.LocalCluster`.
    workers : int, optional
        Worker processes of the local cluster (one per core by default; one thread each).

    Raises
    ------
    StudyError
        Dask is not installed, ``address`` is malformed, or no scheduler answers there within
        :data:`CONNECT_TIMEOUT` seconds.
    """
    distributed = _distributed()
    cluster = None
    if address is None:
        cluster = distributed.LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        )
        client = distributed.Client(cluster)
    else:
        if "://" not in address or not address.split("://", 1)[1]:
            raise StudyError(f"--scheduler expects an address tcp://HOST:PORT; got {address!r}")
        try:
            client = distributed.Client(address, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            raise StudyError(f"no Dask scheduler answers at {address}: {exc}") from None
    try:
        yield DaskChunkExecutor(client)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
