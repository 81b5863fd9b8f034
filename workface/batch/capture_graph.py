"""One capture as a Dask task graph: reconstruct (photos only) -> align -> detect, each stage a task.

Stages of different captures run side by side on the cluster's workers; a stage's output moves to
the worker of the next stage by Dask. Keys name the stage, the capture and the batch run
(``detect-site-12-3f9a0c1e``), so the dashboard shows where each capture is and two batches on one
scheduler never share a task.
"""

from pathlib import Path

from workface.batch import stages
from workface.batch.manifest import Capture
from workface.batch.summary import failed_row


def submit_capture(client, capture: Capture, out_dir: Path, settings: stages.BatchSettings,
                   inputs_hash: str | None, run_id: str, retries: int):
    """Submit ``capture``'s stages to ``client``; returns the future of its summary row (the detect stage).

    ``retries``: how often a stage that crashed (raised anything but a user error) runs again.
    """
    folder = out_dir / capture.capture
    options = {"retries": retries, "pure": False}
    reconstructed = None
    if capture.photos is not None:
        reconstructed = client.submit(stages.reconstruct, capture, folder, settings,
                                      key=stage_key("reconstruct", capture, run_id), **options)
    aligned = client.submit(stages.align, reconstructed, capture, folder, settings,
                            key=stage_key("align", capture, run_id), **options)
    return client.submit(stages.detect, aligned, capture, folder, settings, inputs_hash,
                         key=stage_key("detect", capture, run_id), **options)


def stage_key(stage: str, capture: Capture, run_id: str) -> str:
    """The Dask key of ``capture``'s ``stage`` in batch run ``run_id``."""
    return f"{stage}-{capture.capture}-{run_id}"


def capture_outcome(future, capture: Capture) -> dict:
    """The summary row of a finished capture future: its own row, or a failed one naming what crashed
    (an exception its retries did not cure, a worker that died more often than the scheduler allows)."""
    error = future.exception()
    if error is None:
        return future.result()
    return failed_row(capture, f"{type(error).__name__}: {error}")
