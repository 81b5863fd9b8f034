"""Where a batch runs: a LocalCluster of worker processes on this machine, or the cluster behind a
scheduler address (SSH, Kubernetes, an HPC queue through dask-jobqueue)."""

import contextlib
import logging
import os
from collections.abc import Iterator

from workface.errors import WorkfaceError

#: How long to wait for a scheduler given by address, seconds.
CONNECT_TIMEOUT_S = 20
#: Worker settings for CPU-bound numpy stages. The nanny's default MALLOC_TRIM_THRESHOLD_ (64 kB) also turns
#: off glibc's adaptive mmap threshold, so every large array is a fresh mmap whose pages fault in again, and
#: the statistical profiler walks every thread's stack each 10 ms: together they cost a third more CPU per
#: capture (measured with bench/bench_batch.py's captures: 47 CPU s a capture with them, 32 s without).
WORKER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": str(1 << 30),
    "distributed.nanny.pre-spawn-environ.MALLOC_MMAP_THRESHOLD_": str(1 << 30),
}


@contextlib.contextmanager
def batch_client(scheduler: str | None = None, workers: int | None = None, threads_per_worker: int = 1,
                 retries: int = 1, dashboard_address: str | None = ":8787") -> Iterator[tuple[object, str]]:
    """A ``distributed.Client`` and the dashboard's address ("" when none is served); closed on exit.

    Without ``scheduler``, a LocalCluster of ``workers`` processes (default: the number of cores) with
    ``threads_per_worker`` threads each is started, and closed on exit; a worker that dies is restarted
    by its nanny and its task run again, up to ``retries`` times. With ``scheduler`` (``tcp://HOST:PORT``)
    the batch is submitted there, and worker deaths are retried as that scheduler's
    ``distributed.scheduler.allowed-failures`` says.
    """
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as error:
            raise WorkfaceError(f"cannot reach the Dask scheduler {scheduler}: {error}") from error
        with client:
            yield client, client.dashboard_link if _serves_dashboard(client.scheduler_info()) else ""
        return
    n_workers = workers or os.cpu_count() or 1
    if n_workers < 1 or threads_per_worker < 1:
        raise WorkfaceError("--workers and --threads-per-worker must be at least 1")
    # The nanny's restart of a dead worker is the batch's business, reported in the summary, not on stderr.
    with dask.config.set(WORKER_CONFIG), LocalCluster(
            n_workers=n_workers, threads_per_worker=threads_per_worker, processes=True,
            dashboard_address=dashboard_address, silence_logs=logging.CRITICAL,
            scheduler_kwargs={"allowed_failures": retries}) as cluster, Client(cluster) as client:
        yield client, cluster.dashboard_link if _serves_dashboard(cluster.scheduler_info) else ""


def _serves_dashboard(scheduler_info: dict) -> bool:
    """Whether the scheduler serves the dashboard's pages: its HTTP server does only with bokeh installed."""
    import importlib.util

    return "dashboard" in scheduler_info.get("services", {}) and importlib.util.find_spec("bokeh") is not None
