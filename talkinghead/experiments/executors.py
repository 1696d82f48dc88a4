"""The executors a sweep runs its jobs on: any :class:`concurrent.futures.Executor`.

The sweep itself schedules nothing: it submits one call per (topology, nodes, seed) job and
collects the futures as they finish.  Two ready-made engines are offered here:

==========================  =====================================================================
:func:`local_executor`      a :class:`~concurrent.futures.ProcessPoolExecutor` (``spawn`` start
                            method) whose workers each limit BLAS to one thread, so N workers use
                            N cores and do not oversubscribe them
:func:`dask_executor`       a ``dask.distributed`` :class:`~distributed.Client` behind its
                            ``concurrent.futures`` face (``client.get_executor()``): a
                            ``LocalCluster`` of N single-threaded worker processes, or an existing
                            cluster given by its scheduler address (``tcp://host:8786``).
                            Optional extra ``talkinghead[distributed]``.
==========================  =====================================================================

:func:`ship` hands the sweep's data to the executor once: Dask scatters it to every worker (one
transfer per worker, the jobs then name it by its key); any other executor gets the object itself
with each call (a process pool pickles it per job, which is cheap beside a job's training).
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
from concurrent.futures import Executor
from typing import Iterator

from talkinghead.errors import MissingDependencyError
from talkinghead.workers import process_pool

log = logging.getLogger(__name__)

__all__ = ["DASK_INSTALL", "dask_executor", "local_executor", "one_blas_thread", "ship"]

#: How to get the optional engine.
DASK_INSTALL = 'pip install "talkinghead[distributed]"   (dask.distributed)'


def one_blas_thread() -> None:
    """Process initialiser: BLAS (and OpenCV) to one thread for the life of the worker process
    (:func:`talkinghead.threads.set_blas_threads`; the jobs also limit BLAS around their own work)."""
    import cv2

    from talkinghead.threads import set_blas_threads

    set_blas_threads(1)
    cv2.setNumThreads(1)


@contextlib.contextmanager
def local_executor(workers: int = 1) -> Iterator[Executor]:
    """A process pool of ``workers`` processes pinned to one BLAS thread each.

    ``spawn`` (not ``fork``) starts the workers, so no thread or lock of the calling process
    (tqdm's monitor, an OpenBLAS pool) is copied into them half-held.  The workers are those
    of :func:`talkinghead.workers.process_pool`: they die with the sweep (a SIGKILLed sweep
    leaves no job training on), and Ctrl-C kills them at once instead of waiting for the
    running jobs, whose results the client has not written and a rerun redoes."""
    if int(workers) < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    with process_pool(int(workers), one_blas_thread, mp_context=multiprocessing.get_context("spawn")) as pool:
        yield pool


def _distributed():
    try:
        import distributed
    except ImportError as exc:
        raise MissingDependencyError("dask.distributed", "the dask executor of talkinghead sweep",
                                     DASK_INSTALL) from exc
    return distributed


@contextlib.contextmanager
def dask_executor(workers: int = 1, scheduler: str | None = None) -> Iterator[Executor]:
    """A ``dask.distributed`` client's :class:`concurrent.futures.Executor`.

    Without ``scheduler``: a ``LocalCluster`` of ``workers`` worker processes with one thread each
    (Dask's nanny also sets ``OMP/MKL/OPENBLAS_NUM_THREADS=1`` in them) and no dashboard.  With
    ``scheduler`` (``"tcp://host:8786"``): joins that cluster; its workers need talkinghead
    installed but not the corpus, which the sweep ships to them.
    """
    distributed = _distributed()
    cluster = None
    if scheduler:
        client = distributed.Client(scheduler)
    else:
        if int(workers) < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        cluster = distributed.LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                                           dashboard_address=None)
        client = distributed.Client(cluster)
    log.info("dask client: %s", client)
    try:
        yield client.get_executor()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _dask_client(executor):
    """The ``distributed.Client`` behind a Dask ``ClientExecutor``, or None for other executors."""
    if not type(executor).__module__.startswith("distributed"):
        return None
    return getattr(executor, "_client", None)


def ship(executor: Executor, data):
    """What to pass to each job for ``data``: a Dask future of ``data`` scattered once to every
    worker (``broadcast=True``) for a Dask executor, ``data`` itself for any other executor."""
    client = _dask_client(executor)
    if client is None:
        return data
    log.info("scattering the sweep data to the dask workers")
    return client.scatter(data, broadcast=True, hash=False)
