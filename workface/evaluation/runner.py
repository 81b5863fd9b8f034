"""Running the evaluation grid: render, reconstruct, detect and score each case, resumably.

Each case's record is written to ``<work>/results/<key>.json`` when the case finishes, so an
interrupted run resumes where it stopped. Cases run in parallel worker processes. The
simulator's render cache makes re-runs of the same photos free. The records of a published
run (``evaluation-cases.json``) can be put back into a fresh work folder
(:func:`reuse_records`), so that a later run re-does only the rows it must. A set without poses
may keep its reconstruction in the work folder, and a later run register, detect and score that
same cloud again (:func:`run_case`).

Only the simulator sees ``built_through``: the reconstruction and the detection get the photos
and their cameras, and the case's truth is used afterwards, to score. The tripod sets of the
physical analogue come without poses, as a ZED's photos would: their SfM model is registered to
the plan automatically, as ``workface run`` does. A case whose reconstruction fails, whose
registration the quality gate refuses, or whose cloud the detection's input checks refuse counts
as mistaken, with nothing delivered, and the grid goes on.
"""

import json
import multiprocessing
import os
import signal
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from workface.core.progress import ProgressCallback, report
from workface.core.stage_timer import StageTimer
from workface.errors import WorkfaceError
from workface.evaluation.grid import EvaluationCase, spread_steps
from workface.evaluation.table import write_json
from workface.interruptible_wait import first_completed


def result_path(work_dir: Path, case: EvaluationCase) -> Path:
    return Path(work_dir) / "results" / f"{case.key}.json"


#: What becomes of the reconstruction of a set without poses: made and dropped (``new``), made and kept
#: (``keep``), or taken from an earlier run that kept it, if there is one, instead of made again (``reuse``).
RECONSTRUCTION_MODES = ("new", "keep", "reuse")


def kept_reconstruction_path(work_dir: Path, case: EvaluationCase) -> Path:
    """The cloud of the reconstruction a case without poses keeps, in its SfM frame, with its sparse model and
    cameras beside it (:func:`~workface.jobs.reconstruct.write_reconstruction`)."""
    return Path(work_dir) / "cases" / case.key / "reconstruction" / "asbuilt.ply"


def run_case(case: EvaluationCase, model_path: Path, work_dir: Path, reconstructions: str = "new") -> dict:
    """Render, reconstruct, detect and score one case; write and return its record.

    ``reconstructions`` (:data:`RECONSTRUCTION_MODES`): with ``keep`` or ``reuse``, a set reconstructed
    without poses keeps its reconstruction before registration (:func:`kept_reconstruction_path`); with
    ``reuse``, one kept already is registered, detected and scored again instead of reconstructing, so
    that a change to the registration or the detection is measured on the same clouds, apart from
    structure from motion's variation between runs.

    Returns
    -------
    dict with ``case``, ``key``, ``score`` (see :class:`scoring.CaseScore`), ``verdict`` (the evidence check of
    the detection's report, where it ran), ``seconds`` per
    stage (the registration of a set without poses counts in ``reconstruct``), ``report_dir``,
    ``failed`` (the error message) where the reconstruction, its registration or the detection
    refused the case, and for a set registered automatically ``registration``: fitness, RMSE,
    warnings, ``symmetric_turns_deg`` (the turns of a symmetric built part that fit as well) and
    ``camera_error_m``, the median distance of the registered cameras from the rendered ones;
    ``reconstruction_reused`` where a kept reconstruction was.
    """
    from workface.addon.simulator.site import render_site
    from workface.core.cameras.sensor_rig import RIG_CONFIG_NAME, write_rig_config
    from workface.core.io.camera_files import read_cameras
    from workface.evaluation.capture import case_rig
    from workface.evaluation.scoring import camera_error, score_failed
    from workface.ifc_tools.elements import load_elements
    from workface.jobs.detect import planned_elements
    from workface.jobs.reconstruct import quiet_colmap_logging

    quiet_colmap_logging()
    case_dir = Path(work_dir) / "cases" / case.key
    elements = planned_elements(load_elements(model_path))
    timer = StageTimer()

    with timer.stage("render"):
        rig = case_rig(case, elements)
        photo_dir = render_site(model_path, case.built_through, rig.cameras(case.preset), case_dir / "photos",
                                lighting=case.lighting, occluders=case.occluders, seed=case.seed, preset=case.preset)
        # The stereo camera's factory calibration comes with its photos, as a ZED's does.
        sensor_config = rig.sensor_rig_config(case.preset)
        rig_config = None if sensor_config is None else write_rig_config(sensor_config, photo_dir / RIG_CONFIG_NAME)

    materials = {element.id: element.material for element in elements}
    record = {"case": case.to_dict(), "key": case.key, "seconds": timer.timings,
              "report_dir": str((case_dir / "report").relative_to(work_dir))}

    kept = None if reconstructions == "new" else kept_reconstruction_path(work_dir, case)
    reuse = reconstructions == "reuse" and kept.is_file()
    if reuse:
        record["reconstruction_reused"] = True
    with timer.stage("reconstruct"):
        try:
            reconstruction, alignment = _reconstruct_in_plan_frame(photo_dir, rig_config, case.known_poses,
                                                                   elements, model_path, kept, reuse)
        except WorkfaceError as error:
            reconstruction, alignment, record["failed"] = None, None, str(error)
    if alignment is not None:
        # The rendered cameras are read only now, to score the registration.
        sfm = reconstruction.sparse.stats
        record["registration"] = {"images": sfm.num_images, "registered_images": len(sfm.registered_images),
                                  "reprojection_error_px": sfm.mean_reprojection_error, "features": sfm.features,
                                  "fitness": alignment.fitness, "rmse": alignment.rmse,
                                  "warnings": list(alignment.warnings),
                                  "symmetric_turns_deg": alignment.symmetric_turns_deg(),
                                  "camera_error_m": camera_error(reconstruction.cameras,
                                                                 read_cameras(photo_dir / "cameras.json"))}

    if reconstruction is not None:
        with timer.stage("detect"):
            record.update(detection_record(case, reconstruction, model_path, case_dir / "report", materials))
    if "score" not in record:
        record["score"] = score_failed([e.id for e in elements], [e.step for e in elements], materials,
                                       case.built_through).to_dict()
    write_json(result_path(work_dir, case), record)
    return record


def detection_record(case: EvaluationCase, reconstruction, model_path: Path, report_dir: Path,
                     materials: dict[str, str]) -> dict:
    """``{"score": ..., "verdict": ...}`` of the detection on the case's reconstruction (in the plan's frame; the
    verdict is the report's evidence check, ``sufficient`` or ``insufficient``), or
    ``{"failed": message}`` where the detection's input checks refuse it (a cloud far off the model,
    cameras that see none of it).

    ``materials``: each planned element's material, by element id.
    """
    from workface.core.detection.pipeline import DetectionParameters
    from workface.evaluation.scoring import score_case
    from workface.jobs.detect import run_detection

    try:
        result = run_detection(model_path, reconstruction.cloud, reconstruction.cameras, report_dir,
                               DetectionParameters(occlusion_aware=case.occlusion_aware,
                                                   nearest_surface=case.nearest_surface))
    except WorkfaceError as error:
        return {"failed": str(error)}
    return {"score": score_case(result.board, materials, case.built_through).to_dict(),
            "verdict": "sufficient" if result.evidence.sufficient else "insufficient"}


def _reconstruct_in_plan_frame(photo_dir: Path, rig_config: Path | None, known_poses: bool, elements,
                               model_path: Path, kept: Path | None, reuse_kept: bool):
    """The case's ``ReconstructionResult`` in the plan's frame, and the ``AlignmentResult`` that put it
    there (None for known poses); raises WorkfaceError when that fails.

    A reconstruction that needs registering is written to ``kept`` first (unless None), or, with
    ``reuse_kept``, read from there instead of made.

    A set with ``known_poses`` is in the plan's frame by construction and is not put through the
    quality gate, as the paper's detection was not: the row then measures detection alone. A
    stereo camera's set (the tripod sets, with their ``rig_config``) is reconstructed without
    poses, as the ZED's photos would be; the rig makes it metric before registration. Any other set
    without poses is reconstructed as a phone's photos would be: unknown intrinsics, no scale.
    """
    from workface.core.planned import plan_bbox
    from workface.jobs.reconstruct import read_reconstruction, run_reconstruction, write_reconstruction
    from workface.jobs.run import register_to_plan

    if reuse_kept:
        return register_to_plan(read_reconstruction(kept), model_path)
    known_poses = known_poses and rig_config is None
    # The model's box bounds the stereo search, as in ``workface run``.
    reconstruction = run_reconstruction(photo_dir, cameras=photo_dir / "cameras.json" if known_poses else None,
                                        dense="sgbm", quality="low" if known_poses else "high",
                                        region=plan_bbox(elements), rig_config=rig_config)
    if reconstruction.frame == "bim":
        return reconstruction, None
    if kept is not None:
        # Before registering, which moves the sparse model in place.
        write_reconstruction(reconstruction, kept)
    return register_to_plan(reconstruction, model_path)


def read_records(path: str | os.PathLike) -> list[dict]:
    """The case records of an ``evaluation-cases.json`` (as :func:`run_case` returns them)."""
    try:
        records = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise WorkfaceError(f"cannot read the case records {path}: {error}") from error
    if not isinstance(records, list) or not all(isinstance(r, dict) and "key" in r and "score" in r for r in records):
        raise WorkfaceError(f"{path} is not an evaluation-cases.json (a list of case records with key and score)")
    return records


def reuse_records(records: Sequence[dict], cases: Sequence[EvaluationCase], work_dir: Path) -> int:
    """Write the ``records`` of ``cases`` not yet finished in ``work_dir`` as their results; return how many.

    ``records`` are earlier runs' case records (as :func:`run_case` returns them); those of other
    cases are ignored, and a result already in ``work_dir`` is kept.
    """
    by_key = {record["key"]: record for record in records}
    reused = 0
    for case in cases:
        path = result_path(work_dir, case)
        if case.key in by_key and not path.exists():
            write_json(path, by_key[case.key])
            reused += 1
    return reused


def finished_and_next(cases: Sequence[EvaluationCase], work_dir: Path, count: int) -> list[EvaluationCase]:
    """The ``cases`` finished in ``work_dir`` and ``count`` unfinished ones, in grid order.

    A grid too long for one sitting then grows by a few cases a run, and each run's report holds
    every case finished so far. The new cases fill the widest gaps between finished ones (in grid
    order), so that every run leaves the grid as evenly covered as it can; with none finished they
    are spread over the grid.
    """
    finished = {index for index, case in enumerate(cases) if result_path(work_dir, case).exists()}
    pending = [index for index in range(len(cases)) if index not in finished]
    if finished:
        chosen = _farthest_from(sorted(finished), pending, count)
    else:
        chosen = [pending[step - 1] for step in spread_steps(count, len(pending))]
    taken = finished | set(chosen)
    return [case for index, case in enumerate(cases) if index in taken]


def _farthest_from(taken: Sequence[int], candidates: Sequence[int], count: int) -> list[int]:
    """Up to ``count`` of ``candidates``, each in turn the farthest from every index taken so far (first on ties)."""
    distance = {index: min(abs(index - other) for other in taken) for index in candidates}
    chosen = []
    for _ in range(min(count, len(distance))):
        best = max(distance, key=distance.get)
        del distance[best]
        distance = {index: min(gap, abs(index - best)) for index, gap in distance.items()}
        chosen.append(best)
    return chosen


def with_included(results: list[dict], included: list[dict]) -> list[dict]:
    """``results`` followed by the ``included`` case records of cases they do not have (the first of each key)."""
    seen = {record["key"] for record in results}
    extra = []
    for record in included:
        if record["key"] not in seen:
            seen.add(record["key"])
            extra.append(record)
    return results + extra


def sample_model_paths() -> dict[str, Path]:
    """The sample models the grid's cases name, by name; WorkfaceError when one is missing."""
    from workface.sample_models import SAMPLE_DIR

    paths = {"foundation": SAMPLE_DIR / "foundation.ifc", "cmu_corner": SAMPLE_DIR / "cmu_corner.ifc"}
    missing = [str(path) for path in paths.values() if not path.exists()]
    if missing:
        raise WorkfaceError(f"sample models missing: {', '.join(missing)} (make them with `workface sample`)")
    return paths


def run_grid(cases: Sequence[EvaluationCase], model_paths: dict[str, Path], work_dir: Path,
             workers: int = 1, progress: ProgressCallback | None = None,
             reconstructions: str = "new") -> list[dict]:
    """Run every case not already finished in ``work_dir``; return all records in grid order.

    ``reconstructions`` as in :func:`run_case`; with ``reuse``, every case that keeps its reconstruction in
    ``work_dir`` runs again from it, finished or not.
    """
    if reconstructions not in RECONSTRUCTION_MODES:
        raise ValueError(f"reconstructions must be one of {RECONSTRUCTION_MODES}, not {reconstructions!r}")
    work_dir = Path(work_dir)
    pending = [case for case in cases if not result_path(work_dir, case).exists()
               or (reconstructions == "reuse" and kept_reconstruction_path(work_dir, case).is_file())]
    done = len(cases) - len(pending)
    report(progress, done / max(len(cases), 1), f"{done} of {len(cases)} cases done")
    finishing = (_run_in_turn(pending, model_paths, work_dir, reconstructions) if workers <= 1
                 else _run_in_workers(pending, model_paths, work_dir, workers, reconstructions))
    for case in finishing:
        done += 1
        report(progress, done / len(cases), case.key)
    return [json.loads(result_path(work_dir, case).read_text()) for case in cases]


def _run_in_turn(cases: Sequence[EvaluationCase], model_paths: dict[str, Path], work_dir: Path,
                 reconstructions: str) -> Iterator[EvaluationCase]:
    """Run the ``cases`` one after another in this process; yield each as it finishes."""
    for case in cases:
        run_case(case, model_paths[case.model], work_dir, reconstructions)
        yield case


#: The SIGTERM handler a case worker inherited, under which its cases run (:func:`_worker_started`).
_case_sigterm_handler = signal.SIG_DFL


def case_pool(workers: int) -> ProcessPoolExecutor:
    """``workers`` processes for :func:`_run_case_in_worker`, which SIGTERM ends at once while they wait
    between cases (:func:`_worker_started`)."""
    return ProcessPoolExecutor(max_workers=workers, initializer=_worker_started)


def _worker_started() -> None:
    """A case worker's start: SIGTERM now ends it at once while it waits between cases, where it has nothing
    to clean up and the handler it inherited (the command's, which raises) would leave a traceback of the
    stopped wait on the terminal; its cases run under that handler (:func:`_run_case_in_worker`), which
    unwinds them, so that they stop their renders and remove their temporary files."""
    global _case_sigterm_handler
    inherited = signal.getsignal(signal.SIGTERM)
    _case_sigterm_handler = signal.SIG_DFL if inherited is None else inherited
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _load_colmap_quietly()
    # pycolmap's logging library put its own SIGTERM handler in place as it loaded.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _load_colmap_quietly() -> None:
    """Import pycolmap, which every case uses, with the process's stderr on the null device meanwhile.

    Its logging library sets a failure-signal handler as it loads, before Python's can be put back: a
    SIGTERM arriving then (a stopped evaluation stops workers as they start) would print a stack trace
    over the command's last line. Loaded here, before any case, no case is stopped in that window.
    """
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
        import pycolmap  # noqa: F401
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _run_case_in_worker(case: EvaluationCase, model_path: Path, work_dir: Path,
                        reconstructions: str) -> dict:
    """:func:`run_case` in a worker of :func:`case_pool`, under the SIGTERM handler the worker inherited."""
    signal.signal(signal.SIGTERM, _case_sigterm_handler)
    try:
        return run_case(case, model_path, work_dir, reconstructions)
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _run_in_workers(cases: Sequence[EvaluationCase], model_paths: dict[str, Path], work_dir: Path,
                    workers: int, reconstructions: str) -> Iterator[EvaluationCase]:
    """Run the ``cases`` in ``workers`` processes; yield each as it finishes.

    Only as many cases are handed out as there are workers, so a worker stopped by SIGTERM has no
    queued case to take up next. When interrupted, or when a case fails, the running cases are
    stopped rather than waited for (each stops its renders as it unwinds); the finished ones are
    kept, and a rerun resumes.
    """
    # The pool's processes are the children started from here on; others are not ours to stop.
    others = set(multiprocessing.active_children())
    pool = case_pool(workers)
    queue = iter(cases)
    running = {}

    def hand_out_next() -> None:
        case = next(queue, None)
        if case is not None:
            running[pool.submit(_run_case_in_worker, case, model_paths[case.model], work_dir,
                                reconstructions)] = case

    try:
        for _ in range(workers):
            hand_out_next()
        while running:
            for future in first_completed(running):
                case = running.pop(future)
                future.result()
                yield case
                hand_out_next()
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        for process in set(multiprocessing.active_children()) - others:
            process.terminate()
        raise
    pool.shutdown()
