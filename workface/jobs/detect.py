"""Progress detection from files: the IFC plan, an as-built cloud and its cameras, to a report folder.

This is the ifc_tools -> core path: the model is read with ``workface.ifc_tools``, turned
into :class:`~workface.core.planned.PlannedElement` arrays, checked, and handed to
:func:`workface.core.detection.pipeline.detect_progress`; the board becomes the report folder
(:mod:`workface.core.io.report`). The CLI, the add-on and the evaluation all call
:func:`run_detection`.

The plan is also a task graph (:mod:`workface.core.planning.task_plan`): the model's work
schedule when its tasks build the planned elements, else the chain of plan steps. Its as-built
state (:mod:`workface.core.detection.task_states`) goes into the report beside the board, and,
given a capture date, into a copy of the model's IfcTaskTime records (``model.ifc``).

Problems that do not stop detection (untagged elements, cameras that see nothing or stand
inside an element) are issued as :class:`DetectionWarning` through :mod:`warnings` and listed
in report.json. Whether the cloud can support the detected state at all
(:mod:`workface.core.detection.evidence`) is measured after detection and goes into
report.json's ``confidence`` section and :attr:`DetectionResult.evidence`; what an insufficient
verdict does is the caller's choice (``workface detect`` exits with code 3).
"""

import datetime
import os
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workface.core.cameras.camera import Camera
from workface.core.detection.delivery import Delivery, TaskDelivery, plan_delivery, plan_task_delivery
from workface.core.detection.evidence import Evidence, assess_evidence
from workface.core.detection.input_checks import (
    check_cameras_outside_elements,
    check_cameras_see_model,
    check_cloud_alignment,
    check_cloud_points,
    check_plan,
)
from workface.core.detection.pipeline import DetectionParameters, ProgressBoard, board_for_steps, prepare_scene
from workface.core.detection.task_states import TaskStates, find_task_states
from workface.core.detection.visibility_limit import with_visibility_limit
from workface.core.io.camera_files import read_cameras
from workface.core.io.cloud_files import PointCloud
from workface.core.io.output_folders import check_output_folder
from workface.core.io.report import n_steps, write_report
from workface.core.planned import PlannedElement
from workface.core.planning.task_plan import TaskPlan, chain_of_steps
from workface.core.progress import ProgressCallback, report, subrange
from workface.core.stage_timer import StageTimer
from workface.errors import WorkfaceError, listing
from workface.jobs.as_built import read_as_built

#: Material of elements whose model gives none; they are still delivered, under this name.
UNKNOWN_MATERIAL = "unknown material"
#: Where the task graph comes from: the work schedule when the model has one for the planned elements.
TASK_GRAPH_CHOICES = ("auto", "schedule", "steps")
#: The copy of the model with the capture's progress in its schedule, in the report folder.
MODEL_COPY_NAME = "model.ifc"
#: The capture's issues as BCF topics, in the report folder.
BCF_NAME = "progress.bcf"


class DetectionWarning(UserWarning):
    """Input that detection works around, e.g. elements without a plan step."""


@dataclass
class DetectionResult:
    """What :func:`run_detection` produced.

    Attributes
    ----------
    board : ProgressBoard
    report : dict
        The content of report.json.
    out_dir : Path
    delivery : Delivery
    elements : list of PlannedElement
        The elements detection ran on.
    task_plan : TaskPlan
        The plan as a task graph (a chain of steps for a linear plan).
    task_states : TaskStates
    task_delivery : TaskDelivery
        What the frontier tasks need.
    task_graph_source : str
        ``schedule`` or ``steps``.
    evidence : Evidence
        Whether the cloud can support the detected state (report.json's ``confidence``).
    """

    board: ProgressBoard
    report: dict
    out_dir: Path
    delivery: Delivery
    elements: list[PlannedElement]
    task_plan: TaskPlan
    task_states: TaskStates
    task_delivery: TaskDelivery
    task_graph_source: str
    evidence: Evidence


def planned_elements(element_set) -> list[PlannedElement]:
    """The tagged elements of an ``ifc_tools.elements.ElementSet`` as PlannedElements.

    Elements without a plan step, and tagged elements without geometry, are left out with a
    :class:`DetectionWarning`; assemblies whose parts carry the geometry are skipped silently.
    """
    skipped_assemblies = {element.global_id for element in element_set
                          if not element.has_geometry} - {element.global_id for element in element_set.without_geometry}
    untagged = [element for element in element_set
                if element.step is None and element.global_id not in skipped_assemblies]
    no_geometry = [element for element in element_set
                   if element.step is not None and not element.has_geometry
                   and element.global_id not in skipped_assemblies]
    if untagged:
        _warn(f"{len(untagged)} of {len(element_set)} elements have no plan step and are ignored",
              _element_names(untagged))
    if no_geometry:
        _warn(f"{len(no_geometry)} elements with a plan step have no geometry and are ignored",
              _element_names(no_geometry))
    return [PlannedElement(id=element.global_id, name=element.name, material=element.material or UNKNOWN_MATERIAL,
                           step=element.step, vertices=element.vertices, faces=element.faces,
                           location=element.storey or "")
            for element in element_set if element.step is not None and element.has_geometry]


def plan_as_task_graph(model, elements: Sequence[PlannedElement], task_graph: str = "auto",
                       schedule_name: str | None = None) -> tuple[TaskPlan, str]:
    """The plan of ``elements`` as a task graph, and where it came from (``schedule`` or ``steps``).

    ``task_graph`` is ``auto``, ``schedule`` or ``steps``. ``auto`` takes the work schedule when its
    tasks build planned elements in the order of the plan steps (as ``plan derive --from schedule``
    tags them), and the steps otherwise: a schedule the tags no longer follow is likely stale, so
    it is named in a :class:`DetectionWarning` and not used unless asked for.
    """
    from workface.ifc_tools.schedule_plan import has_task_outputs, schedule_task_plan

    if task_graph not in TASK_GRAPH_CHOICES:
        raise WorkfaceError(f"the task graph comes from one of {', '.join(TASK_GRAPH_CHOICES)}, not {task_graph!r}")
    ids = [element.id for element in elements]
    wanted = task_graph == "schedule" or schedule_name is not None
    if task_graph == "steps" or not (wanted or has_task_outputs(model, ids)):
        return chain_of_steps(elements), "steps"
    try:
        plan = schedule_task_plan(model, ids, schedule_name)
    except WorkfaceError as error:
        if wanted:
            raise
        warnings.warn(f"the task states follow the plan steps, not the work schedule: {error}", DetectionWarning,
                      stacklevel=2)
        return chain_of_steps(elements), "steps"
    if not _orders_like_steps(plan, elements):
        if not wanted:
            warnings.warn("the work schedule orders the elements differently from their plan steps; the task states "
                          "follow the steps (give --task-graph schedule to follow the schedule)", DetectionWarning,
                          stacklevel=2)
            return chain_of_steps(elements), "steps"
        warnings.warn("the work schedule orders the elements differently from their plan steps; the task states "
                      "follow the schedule, the board the steps", DetectionWarning, stacklevel=2)
    outside = [element for element in elements if element.id not in plan.task_of_element()]
    if outside:
        _warn(f"{len(outside)} planned elements are in no task of the schedule and are left out of the task states",
              [f"{element.id} ({element.name})" for element in outside])
    return plan, "schedule"


def _orders_like_steps(plan: TaskPlan, elements: Sequence[PlannedElement]) -> bool:
    """Whether the plan order groups and orders ``elements`` as their steps do."""
    position = {task_id: index for index, task_id in enumerate(plan.order)}
    task_of = plan.task_of_element()
    if any(element.id not in task_of for element in elements):
        return False
    step_rank = np.unique([element.step for element in elements], return_inverse=True)[1]
    task_rank = np.unique([position[task_of[element.id]] for element in elements], return_inverse=True)[1]
    return bool(np.array_equal(step_rank, task_rank))


def load_planned_elements(model, progress: ProgressCallback | None = None) -> list[PlannedElement]:
    """Read an IFC model (path or ``ifcopenshell.file``) and return its planned elements; raise if there are none."""
    from workface.ifc_tools.elements import load_elements
    from workface.ifc_tools.plan_steps import describe_empty_steps

    elements = planned_elements(load_elements(model, progress=progress))
    check_plan(elements)
    empty = describe_empty_steps(element.step for element in elements)
    if empty:
        warnings.warn(f"the plan has no elements at steps {empty}: its step count is its highest step; "
                      "renumber it (workface plan export, then import --renumber)", DetectionWarning, stacklevel=2)
    return elements


def _step_ranges(steps: list[int]) -> str:
    """``[6, 7, 8, 12]`` as ``"6-8, 12"``."""
    runs: list[list[int]] = []
    for step in steps:
        if runs and step == runs[-1][-1] + 1:
            runs[-1].append(step)
        else:
            runs.append([step])
    return ", ".join(str(run[0]) if len(run) == 1 else f"{run[0]}-{run[-1]}" for run in runs)


def run_detection(model, cloud: str | os.PathLike | PointCloud, cameras: str | os.PathLike | Sequence[Camera],
                  out_dir: str | os.PathLike, parameters: DetectionParameters = DetectionParameters(),
                  progress: ProgressCallback | None = None, task_graph: str = "auto",
                  schedule_name: str | None = None, capture_date: datetime.date | None = None, bcf: bool = False,
                  photo_dir: str | os.PathLike | None = None, started: float | None = None,
                  earlier_timings: Mapping[str, float] | None = None,
                  registration: Mapping | None = None) -> DetectionResult:
    """Detect the current step of ``model`` from an as-built cloud and write the report folder.

    Parameters
    ----------
    model : path-like or ifcopenshell.file
        The plan, with elements tagged with steps.
    cloud : path-like or PointCloud
        As-built cloud in the model's frame.
    cameras : path-like or sequence of Camera
        COLMAP model folder or Workface cameras JSON, or the cameras themselves.
    out_dir : path-like
        Report folder (report.json, board.csv, board.png, voxels.ply).
    parameters : DetectionParameters
        With ``max_distance_from_cameras`` the cameras' distances choose the visibility limit
        (:mod:`workface.core.detection.visibility_limit`); report.json's ``visibility_limit`` says how.
    progress : ProgressCallback, optional
    task_graph : str
        Where the task graph comes from, one of :data:`TASK_GRAPH_CHOICES`.
    schedule_name : str, optional
        The work schedule to use (Name or GlobalId); all of them when None.
    capture_date : datetime.date, optional
        When given, ``out_dir/model.ifc`` is written: the model with the detected progress in its
        tasks' IfcTaskTime (needs a task graph from the schedule).
    bcf : bool
        Also write ``out_dir/progress.bcf``: the out-of-sequence elements and, with ``capture_date``, the
        tasks behind schedule as BCF topics (:mod:`workface.ifc_tools.bcf_topics`).
    photo_dir : path-like, optional
        The photos the cameras' image names refer to, drawn behind the BCF snapshots.
    started : float, optional
        ``time.perf_counter()`` when the run began (the command gives its process's start): report.json's
        ``timings`` then hold ``start_up``, the seconds before the first stage that ``earlier_timings`` do not
        account for (the imports, parsing the command, what the caller read first), and ``run`` counts from it.
        Without it ``run`` counts from this call.
    earlier_timings : mapping of str to float, optional
        Seconds of the stages run before detection (a reconstruction), put first in report.json's ``timings``.
    registration : mapping, optional
        How the photos registered and the cloud fitted the plan (:func:`workface.jobs.run.registration_summary`):
        report.json's ``registration``.

    Returns
    -------
    DetectionResult
    """
    from workface.ifc_tools.model_io import open_ifc

    begun = time.perf_counter()
    check_output_folder(out_dir, "report folder")
    if photo_dir is not None and not Path(photo_dir).is_dir():
        raise WorkfaceError(f"photo folder not found: {photo_dir}")
    timer = StageTimer()
    timer.timings.update(earlier_timings or {})
    if started is not None:
        timer.timings["start_up"] = max(begun - started - sum(timer.timings.values()), 0.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DetectionWarning)
        with timer.stage("load_model"):
            ifc = open_ifc(model) if isinstance(model, (str, os.PathLike)) else model
            elements = load_planned_elements(ifc, progress=subrange(progress, 0.0, 0.15))
            plan, source = plan_as_task_graph(ifc, elements, task_graph, schedule_name)
            if capture_date is not None and source != "schedule":
                raise WorkfaceError("a capture date writes the progress into the model's work schedule, and this "
                                    "model has none for its planned elements; write one with "
                                    "'workface plan to-schedule' first")

        with timer.stage("load_cloud_and_cameras"):
            report(progress, 0.15, "reading the cloud and cameras")
            cloud_path = None if isinstance(cloud, PointCloud) else str(cloud)
            model_bounds = _elements_bounds(elements)
            cloud = cloud if isinstance(cloud, PointCloud) else read_as_built(cloud, parameters.density, model_bounds)
            cameras = read_cameras(cameras) if isinstance(cameras, (str, os.PathLike)) else list(cameras)

        with timer.stage("input_checks"):
            parameters, limit = with_visibility_limit(parameters, cameras, elements)
            if limit.explanation():
                warnings.warn(limit.explanation(), DetectionWarning, stacklevel=2)
            check_cloud_points(cloud.points)
            # The whole model's box, not --bounds: a site cloud is expected to reach beyond a focus region.
            near_fraction = check_cloud_alignment(cloud.points, model_bounds,
                                                  np.array([camera.centre_world for camera in cameras]),
                                                  parameters.max_distance)
            for message in check_cameras_see_model(cameras, elements, parameters.max_distance,
                                                   parameters.min_distance):
                warnings.warn(message, DetectionWarning, stacklevel=2)
            for message in check_cameras_outside_elements(cameras, elements):
                warnings.warn(message, DetectionWarning, stacklevel=2)

        scene = prepare_scene(elements, cameras, cloud.points, parameters, progress=subrange(progress, 0.2, 0.3))
        board = board_for_steps(scene, np.array([element.step for element in scene.elements]),
                                progress=subrange(progress, 0.3, 0.8))
        if board.implied_steps:
            warnings.warn(f"no camera sees the elements of steps {_step_ranges(board.implied_steps)}; they count as "
                          "complete because a later step is seen begun (a step begins once the one before it is "
                          "done)", DetectionWarning, stacklevel=2)
        with timer.stage("task_states"):
            states = find_task_states(scene, plan, plan_board=board, progress=subrange(progress, 0.8, 0.92))
        with timer.stage("evidence"):
            evidence = assess_evidence(board, scene.elements, cloud.points, cameras)
        topics = None
        if bcf:
            with timer.stage("bcf"):
                topics = _progress_bcf(ifc, model, elements, plan, states, cameras, capture_date, photo_dir,
                                       subrange(progress, 0.92, 0.95))
    delivery = plan_delivery(elements, board.current_step, n_steps(board))
    task_delivery = plan_task_delivery(elements, [plan.task(task_id) for task_id in states.frontier])
    more_files = {}
    if capture_date is not None:
        # A file of the report, so that it changes together with the others.
        more_files[MODEL_COPY_NAME] = lambda path: _write_model_copy(ifc, states, capture_date, path)
    if topics is not None:
        more_files[BCF_NAME] = topics.write
    report(progress, 0.95, "writing the report")
    content = write_report(out_dir, board, elements, delivery, task_states=states, task_delivery=task_delivery,
                           capture_date=capture_date, more_files=more_files,
                           started=begun if started is None else started, extra={
        "inputs": {"model": str(model) if isinstance(model, (str, os.PathLike)) else None, "cloud": cloud_path,
                   "n_points": len(cloud), "fraction_near_model": near_fraction,
                   "n_cameras": len(cameras), "n_elements": len(elements)},
        "task_graph": {"source": source, "n_tasks": len(plan.order), "n_links": plan.graph.number_of_edges(),
                       "chain": plan.is_chain(), "evaluations": states.passes, "counts": states.counts(),
                       "capture_date": capture_date.isoformat() if capture_date else None},
        **({"registration": dict(registration)} if registration is not None else {}),
        "confidence": evidence.to_dict(),
        "visibility_limit": limit.to_dict(),
        **({"bcf": {"file": BCF_NAME, **topics.summary()}} if topics is not None else {}),
        "warnings": [str(warning.message) for warning in caught if issubclass(warning.category, DetectionWarning)],
        "timings": timer.timings,
    })
    # Hand the recorded warnings on to whoever called us (the CLI prints them).
    for warning in caught:
        warnings.warn_explicit(warning.message, warning.category, warning.filename, warning.lineno)
    report(progress, 1.0, f"current step {board.current_step}")
    return DetectionResult(board=board, report=content, out_dir=Path(out_dir), delivery=delivery, elements=elements,
                           task_plan=plan, task_states=states, task_delivery=task_delivery, task_graph_source=source,
                           evidence=evidence)


def _progress_bcf(ifc, model, elements, plan, states, cameras, capture_date, photo_dir, progress):
    """The capture's BCF topics (:func:`workface.ifc_tools.bcf_topics.progress_bcf`); its notes become warnings."""
    from workface.ifc_tools.bcf_topics import progress_bcf

    model_file = Path(model).name if isinstance(model, (str, os.PathLike)) else None
    topics = progress_bcf(ifc, elements, plan, states, cameras, capture_date, photo_dir, model_file, progress)
    for note in topics.notes:
        warnings.warn(note, DetectionWarning, stacklevel=3)
    return topics


def _write_model_copy(ifc, states: TaskStates, capture_date: datetime.date, path: Path) -> None:
    """Save the model with ``states`` written into its tasks' IfcTaskTime; the user's file is not touched."""
    import ifcopenshell

    from workface.ifc_tools.model_io import save_ifc_atomic
    from workface.ifc_tools.task_progress import TaskProgress, write_task_progress

    copy = ifcopenshell.file.from_string(ifc.to_string())
    write_task_progress(copy, [TaskProgress(state.task.id, state.state, state.built_fraction)
                               for state in states.states], capture_date)
    save_ifc_atomic(copy, path, backup=False)


def _element_names(elements) -> list[str]:
    """``GlobalId (name)`` of ``ifc_tools.elements.Element`` s, as warnings list them."""
    return [f"{element.global_id} ({element.name or element.ifc_class})" for element in elements]


def _warn(message: str, names: Sequence[str]) -> None:
    warnings.warn(f"{message}: {listing(names)}", DetectionWarning, stacklevel=3)


def _elements_bounds(elements: Sequence[PlannedElement]) -> np.ndarray:
    boxes = np.array([element.bbox for element in elements])
    return np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])
