"""The stages of one capture as functions a Dask worker runs: reconstruct (photos only), align, detect.

They are the stages of ``workface run`` (:mod:`workface.jobs.run`) and write the capture's folder
the same way. Each gets its inputs by path (a shared file system on a cluster) and hands the next
stage a :class:`Staged` value, or a :class:`StageFailure` when the capture's own input was refused
(a missing file, a cloud the input checks refuse): that is the capture's answer, and running it again
would give the same, so it is returned, not raised, and Dask retries only what crashed. The detect
stage ends every capture with its summary row (:mod:`workface.batch.summary`) and writes the
capture's record, which a rerun with unchanged inputs reuses.
"""

import dataclasses
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import workface.batch.portable_models  # noqa: F401  (sparse models travel between workers)
from workface.batch.manifest import Capture
from workface.batch.summary import deliver_text, failed_row, rounded_seconds
from workface.core.detection.pipeline import DetectionParameters
from workface.core.io.atomic_files import write_json_atomic
from workface.errors import WorkfaceError

#: The capture's record in its folder: its inputs' hash and its summary row.
RECORD_NAME = "batch-capture.json"


@dataclass(frozen=True)
class BatchSettings:
    """What every capture of a batch is run with.

    Attributes
    ----------
    parameters : DetectionParameters
    dense, quality : str
        For captures of photos, as ``workface run --dense --quality``.
    force : bool
        Report a state the evidence cannot support as ok (``workface run --force``).
    """

    parameters: DetectionParameters = field(default_factory=DetectionParameters)
    dense: str = "sgbm"
    quality: str = "low"
    force: bool = False

    def to_dict(self) -> dict:
        """JSON-ready, as the inputs' hash takes it."""
        return {**dataclasses.asdict(self), "parameters": self.parameters.to_dict()}


@dataclass
class Staged:
    """A stage's output for the next stage, with the wall and CPU seconds (of its worker process) every stage
    so far took."""

    value: object
    seconds: dict[str, float]
    cpu_seconds: dict[str, float]


@dataclass
class StageFailure:
    """A capture stopped by its own input: the stage and the message."""

    stage: str
    message: str
    seconds: dict[str, float]
    cpu_seconds: dict[str, float]


def reconstruct(capture: Capture, out_dir: Path, settings: BatchSettings) -> Staged | StageFailure:
    """The photos' ``ReconstructionResult`` (:func:`workface.jobs.run.reconstruct_stage`)."""
    from workface.jobs.reconstruct import quiet_colmap_logging
    from workface.jobs.run import reconstruct_stage

    quiet_colmap_logging()
    return _timed("reconstruct", None, lambda: reconstruct_stage(capture.model, capture.photos, out_dir,
                                                              capture.cameras, settings.dense, settings.quality))


def align(previous: Staged | StageFailure | None, capture: Capture, out_dir: Path,
          settings: BatchSettings) -> Staged | StageFailure:
    """The cloud and cameras in the plan's frame with report.json's ``registration`` (None for a cloud),
    ``(PointCloud, list[Camera], dict | None)``, and ``alignment.json`` written.

    ``previous`` is the reconstruct stage's output for photos and None for a cloud, whose cameras
    stand in the model's frame already (as ``workface detect`` takes them): the identity is verified.
    """
    if isinstance(previous, StageFailure):
        return previous
    if previous is None:
        return _timed("align", None, lambda: _align_cloud(capture, out_dir, settings))
    return _timed("align", previous, lambda: _align_reconstruction(previous.value, capture, out_dir, settings))


def _align_reconstruction(reconstruction, capture: Capture, out_dir: Path, settings: BatchSettings):
    from workface.jobs.run import align_stage, registration_summary

    aligned, alignment = align_stage(reconstruction, capture.model, out_dir, settings.parameters)
    registration = registration_summary(reconstruction, alignment, capture.photos, capture.cameras is not None)
    return aligned.cloud, aligned.cameras, registration


def _align_cloud(capture: Capture, out_dir: Path, settings: BatchSettings):
    from workface.core.io.camera_files import read_cameras
    from workface.core.io.output_folders import check_output_folder
    from workface.jobs.as_built import read_as_built
    from workface.jobs.run import align_to_model, model_box, write_alignment

    check_output_folder(out_dir, "capture folder")
    cameras = read_cameras(capture.cameras)
    # A mesh is sampled as detection samples it: the identity verified is then the detection's input.
    as_built = read_as_built(capture.cloud, settings.parameters.density, model_box(capture.model))
    cloud, alignment = align_to_model(as_built, capture.model)
    write_alignment(alignment, out_dir / "alignment.json")
    return cloud, cameras, None


def detect(previous: Staged | StageFailure, capture: Capture, out_dir: Path, settings: BatchSettings,
           inputs_hash: str | None) -> dict:
    """Detect progress into ``out_dir`` and return the capture's summary row; an ok one is also recorded
    in ``out_dir/batch-capture.json`` with ``inputs_hash``."""
    worker = _worker_address()
    if isinstance(previous, StageFailure):
        return failed_row(capture, f"{previous.stage}: {previous.message}", previous.seconds, worker)
    outcome = _timed("detect", previous, lambda: _detect(previous.value, capture, out_dir, settings))
    if isinstance(outcome, StageFailure):
        return failed_row(capture, f"detect: {outcome.message}", outcome.seconds, worker)
    row = outcome.value | {"seconds": round(sum(outcome.seconds.values()), 2), "worker": worker,
                           "stage_seconds": rounded_seconds(outcome.seconds),
                           "stage_cpu_seconds": rounded_seconds(outcome.cpu_seconds)}
    if inputs_hash is not None:
        write_json_atomic(out_dir / RECORD_NAME, {"inputs_hash": inputs_hash, "row": row})
    return row


def _detect(aligned, capture: Capture, out_dir: Path, settings: BatchSettings) -> dict:
    from workface.jobs.detect import DetectionWarning, run_detection

    cloud, cameras, registration = aligned
    with warnings.catch_warnings():
        # report.json lists them; a worker's stderr is read by nobody.
        warnings.simplefilter("ignore", DetectionWarning)
        result = run_detection(capture.model, cloud, cameras, out_dir, settings.parameters, capture_date=capture.date,
                               registration=registration)
    if not (result.evidence.sufficient or settings.force):
        raise WorkfaceError(f"evidence insufficient: {'; '.join(result.evidence.shortfalls)} (see report.json, "
                            "section confidence; --force reports the state anyway)")
    counts = result.task_states.counts()
    materials = (result.delivery.materials if result.task_plan.is_chain()
                 else [material for _, materials in result.task_delivery.tasks for material in materials])
    return {"capture": capture.capture, "model": str(capture.model),
            "date": capture.date.isoformat() if capture.date else "", "status": "ok",
            "current_step": result.board.current_step, "tasks_complete": counts["complete"],
            "tasks_in_progress": counts["in_progress"], "deliver": deliver_text(materials), "reused": False,
            "error": ""}


def _timed(stage: str, previous: Staged | None, work) -> Staged | StageFailure:
    """``work()`` as a Staged value with its seconds added to ``previous``'s, or the StageFailure of the user
    error it raised."""
    start, cpu_start = time.perf_counter(), time.process_time()
    try:
        value = work()
    except (WorkfaceError, OSError) as error:
        message = str(error) if isinstance(error, WorkfaceError) or error.filename is None else (
            f"{error.filename}: {error.strerror or error}")
        value = None
    else:
        message = None
    seconds = (previous.seconds if previous else {}) | {stage: time.perf_counter() - start}
    cpu_seconds = (previous.cpu_seconds if previous else {}) | {stage: time.process_time() - cpu_start}
    if message is not None:
        return StageFailure(stage, message, seconds, cpu_seconds)
    return Staged(value, seconds, cpu_seconds)


def _worker_address() -> str:
    """The Dask worker running this stage; the host and process when it runs outside Dask."""
    from distributed import get_worker

    try:
        return get_worker().address
    except ValueError:
        return f"{os.uname().nodename}:{os.getpid()}"
