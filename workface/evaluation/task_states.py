"""The task-graph evaluation: random as-built states of a schedule's tasks, detected and scored.

Crews working in parallel leave states that are no prefix of the plan order. Each state here
is a random prefix of a random topological order of the task graph complete, and one or two
tasks that are ready (finish-to-start predecessors complete, start-to-start ones started) half
built from the bottom up. A synthetic cloud of the state is detected twice on one prepared
scene: with the task graph (:func:`~workface.core.detection.task_states.find_task_states`) and
with the paper's linear method on the flattened plan order (a task is complete when its step is
at most the board's last completed step). Both are scored against the state that was built.

Where the cameras stand decides what can be told apart. A cavity wall's inner leaf stands
behind its outer leaf: from outside it shows only through the openings, and once the outer leaf
is built its hidden blocks look missing. So the rig (:func:`house_rig`) has, per storey, a ring
outside at mid-storey height for the outer leaves, and cameras in the storey's inside corners,
each looking at the opposite corner, for the inner leaves.
"""

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import networkx as nx
import numpy as np

from workface.core.cameras.camera import Camera
from workface.core.cameras.rigs import Rig, Viewpoint, around
from workface.core.detection.pipeline import DetectionParameters, ProgressBoard, board_for_steps, prepare_scene
from workface.core.detection.task_states import (
    COMPLETE,
    IN_PROGRESS,
    NOT_STARTED,
    NOT_VISIBLE,
    find_task_states,
)
from workface.core.io.atomic_files import write_text_atomic
from workface.core.planned import PlannedElement
from workface.core.planning.task_plan import FINISH_START_TYPES, START_START, TaskPlan
from workface.core.progress import ProgressCallback, report, subrange
from workface.core.synthetic.cloud import CloudOptions, synthesize_cloud
from workface.evaluation.table import write_json

#: Horizontal clearance (m) of the outside rings beyond the footprint's half-diagonal: the facades
#: are then 2-2.5 m away, well inside the 4 m visibility distance, and each fills one image.
RING_CLEARANCE = 1.8
#: How far (m) the inside cameras stand from the storey's outer corners: the house's walls are
#: 0.3 m thick (two leaves and the cavity), so they stand 0.15 m clear of the inner faces.
INTERIOR_INSET = 0.45
#: Heights of the inside cameras as fractions of the storey's height, one low and one high, so
#: that the corner views cover the walls from the floor to the top course.
INTERIOR_HEIGHTS = (0.35, 0.75)
#: Distance (m) between the two cameras of a stereo twin in the photo rig (about 6-7 degrees
#: of triangulation angle at the 2-2.5 m the walls are away).
TWIN_BASELINE = 0.25


@dataclass(frozen=True)
class ParallelState:
    """A state crews working in parallel leave.

    Attributes
    ----------
    complete : tuple of str
        Ids of the tasks built completely (a prefix of a topological order).
    half_built : tuple of str
        Ids of the ready tasks built in their lower half.
    built_ids : frozenset of str
        The built elements.
    """

    complete: tuple[str, ...]
    half_built: tuple[str, ...]
    built_ids: frozenset[str]


def storey_boxes(elements: Sequence[PlannedElement]) -> list[np.ndarray]:
    """``(2, 3) float64`` (min, max) boxes of the elements of each storey, lowest first."""
    by_storey: dict[str, list[np.ndarray]] = {}
    for element in elements:
        by_storey.setdefault(element.location, []).append(element.bbox)
    boxes = [np.stack([np.array(bbox)[:, 0].min(axis=0), np.array(bbox)[:, 1].max(axis=0)])
             for bbox in by_storey.values()]
    return sorted(boxes, key=lambda box: box[0, 2])


def house_rig(elements: Sequence[PlannedElement], ring_count: int = 8,
              interior_heights: Sequence[float] = INTERIOR_HEIGHTS, name: str = "house") -> Rig:
    """Per storey, a ring outside at mid-storey height and cameras in the inside corners; a ring at each
    floor between storeys.

    A ring 2-2.5 m from the facades sees about 2.35 m of a storey's height, less than the storey, so
    the courses at a floor slab are left to grazing views; the ring at the floor faces them.

    Parameters
    ----------
    elements : sequence of PlannedElement
        Their ``location`` (storey) groups them; each storey's box places its cameras.
    ring_count : int
        Cameras on each outside ring, the first on the -Y side.
    interior_heights : sequence of float
        Heights of the inside corner cameras, fractions of the storey's height; empty for none.
    """
    viewpoints = []
    boxes = storey_boxes(elements)
    for index, box in enumerate(boxes):
        viewpoints += _ring_viewpoints(box, box.mean(axis=0)[2], ring_count, f"s{index}_out")
        viewpoints += _corner_viewpoints(box, interior_heights, f"s{index}_in")
    for index, (below, above) in enumerate(zip(boxes, boxes[1:])):
        viewpoints += _ring_viewpoints(np.stack([np.minimum(below[0], above[0]), np.maximum(below[1], above[1])]),
                                       above[0, 2], ring_count, f"f{index + 1}_out")
    return Rig(name, tuple(viewpoints))


def _ring_viewpoints(box: np.ndarray, height: float, count: int, prefix: str) -> list[Viewpoint]:
    """``count`` cameras on a ring around ``box`` (2, 3) at ``height``, aimed level at its axis."""
    middle = np.append(box.mean(axis=0)[:2], height)
    radius = 0.5 * float(np.hypot(*(box[1, :2] - box[0, :2]))) + RING_CLEARANCE
    ring = around(middle, radius, height, count=count, target=middle)
    return [Viewpoint(f"{prefix}_{i:02d}", v.eye, v.target) for i, v in enumerate(ring.viewpoints)]


def _corner_viewpoints(box: np.ndarray, heights: Sequence[float], prefix: str) -> list[Viewpoint]:
    """Cameras in the four inside corners of ``box`` (2, 3), each aimed at the opposite corner."""
    low, high = box[0, :2] + INTERIOR_INSET, box[1, :2] - INTERIOR_INSET
    corners = [np.array([x, y]) for x, y in ((low[0], low[1]), (high[0], low[1]), (high[0], high[1]),
                                             (low[0], high[1]))]
    viewpoints = []
    for level, fraction in enumerate(heights):
        z = box[0, 2] + fraction * (box[1, 2] - box[0, 2])
        for index, corner in enumerate(corners):
            opposite = corners[(index + 2) % 4]
            viewpoints.append(Viewpoint(f"{prefix}_{level}{index}", np.append(corner, z), np.append(opposite, z)))
    return viewpoints


def stereo_twins(rig: Rig, baseline: float = TWIN_BASELINE) -> Rig:
    """Every viewpoint of ``rig`` as two, ``baseline`` apart across its view and aimed at its target.

    Dense stereo matches images whose views are a few degrees apart; a rig of single cameras
    45 degrees or more apart gives it no pair.
    """
    viewpoints = []
    for viewpoint in rig.viewpoints:
        view = viewpoint.target - viewpoint.eye
        right = np.cross(view, viewpoint.up)
        right /= np.linalg.norm(right)
        viewpoints += [Viewpoint(f"{viewpoint.name}_{side}", viewpoint.eye + sign * 0.5 * baseline * right,
                                 viewpoint.target) for side, sign in (("l", -1.0), ("r", 1.0))]
    return Rig(f"{rig.name}-twins", tuple(viewpoints))


def house_workload(model: str | Path) -> tuple[list[PlannedElement], TaskPlan]:
    """The planned elements of ``model`` and its work schedule as a task graph."""
    from workface.ifc_tools.model_io import open_ifc
    from workface.jobs.detect import load_planned_elements, plan_as_task_graph

    ifc = open_ifc(model)
    elements = load_planned_elements(ifc)
    plan, _ = plan_as_task_graph(ifc, elements, "schedule")
    return elements, plan


def parallel_state(plan: TaskPlan, elements: Sequence[PlannedElement], rng: np.random.Generator) -> ParallelState:
    """A random prefix of a random topological order complete, then one or two ready tasks half built.

    The prefix holds 1 to n - 2 of the n tasks. A half-built task has at least two elements; its
    lower half by centroid height is built (a wall goes up course by course).
    """
    priority = {task_id: rng.random() for task_id in plan.order}
    order = list(nx.lexicographical_topological_sort(plan.graph, key=priority.get))
    complete = order[:int(rng.integers(1, len(order) - 1))]
    started = set(complete)
    half_built = []
    for _ in range(int(rng.integers(1, 3))):
        ready = [task_id for task_id in plan.order if task_id not in started
                 and len(plan.task(task_id).element_ids) >= 2 and _may_go_on(plan, task_id, set(complete), started)]
        if not ready:
            break
        chosen = ready[int(rng.integers(len(ready)))]
        half_built.append(chosen)
        started.add(chosen)
    height = {element.id: element.centroid[2] for element in elements}
    built = {element_id for task_id in complete for element_id in plan.task(task_id).element_ids}
    for task_id in half_built:
        ids = sorted(plan.task(task_id).element_ids, key=height.get)
        built |= set(ids[:len(ids) // 2])
    return ParallelState(tuple(complete), tuple(half_built), frozenset(built))


def _may_go_on(plan: TaskPlan, task_id: str, complete: set[str], started: set[str]) -> bool:
    """Whether ``task_id``'s finish-to-start predecessors are complete and its start-to-start ones started."""
    return (all(p in complete for p in plan.predecessors(task_id, FINISH_START_TYPES))
            and all(p in started for p in plan.predecessors(task_id, (START_START,))))


def true_states(plan: TaskPlan, built_ids: frozenset[str]) -> dict[str, str]:
    """Task id -> ``complete`` (every element built), ``in_progress`` (some) or ``not_started`` (none)."""
    states = {}
    for task in plan.tasks:
        built = sum(element_id in built_ids for element_id in task.element_ids)
        states[task.id] = COMPLETE if built == len(task.element_ids) else IN_PROGRESS if built else NOT_STARTED
    return states


def frontier_of(plan: TaskPlan, states: dict[str, str]) -> list[str]:
    """The tasks not complete whose predecessors let them go on, in plan order."""
    complete = {task_id for task_id, state in states.items() if state == COMPLETE}
    started = complete | {task_id for task_id, state in states.items() if state == IN_PROGRESS}
    return [task_id for task_id in plan.order
            if task_id not in complete and _may_go_on(plan, task_id, complete, started)]


def linear_complete(plan: TaskPlan, element_steps: dict[str, int], last_completed_step: int) -> dict[str, bool]:
    """Task id -> complete by the linear method: all its elements' steps at most ``last_completed_step``."""
    return {task.id: max(element_steps[element_id] for element_id in task.element_ids) <= last_completed_step
            for task in plan.tasks}


def score(plan: TaskPlan, truth: dict[str, str], predicted: dict[str, str], frontier: Sequence[str],
          linear: dict[str, bool], out_of_sequence: Sequence[str]) -> dict:
    """Counts of one state: the task-graph method's mistakes and unknowns, the linear method's mistakes.

    A task predicted ``not_visible`` is unknown, neither right nor mistaken; the linear method is
    judged on complete or not only.
    """
    graph_mistaken = [t for t in plan.order if predicted[t] not in (truth[t], NOT_VISIBLE)]
    linear_mistaken = [t for t in plan.order if linear[t] != (truth[t] == COMPLETE)]
    return {"graph_mistaken": graph_mistaken, "graph_unknown": [t for t in plan.order if predicted[t] == NOT_VISIBLE],
            "linear_mistaken": linear_mistaken,
            "frontier_right": sorted(frontier) == sorted(frontier_of(plan, truth)),
            "out_of_sequence": len(out_of_sequence)}


def detect_synthetic(elements: Sequence[PlannedElement], plan: TaskPlan, cameras: Sequence[Camera],
                     built_ids: frozenset[str], seed: int, parameters: DetectionParameters) -> dict:
    """Detect a synthetic cloud of ``built_ids`` with the task graph and linearly; predicted states and timings.

    Returns
    -------
    dict with ``predicted`` (task id -> state), ``frontier``, ``out_of_sequence``, ``linear``
    (task id -> complete), ``last_completed_step``, ``n_points`` and ``seconds`` per stage.
    """
    start = time.perf_counter()
    cloud = synthesize_cloud(elements, cameras, built_ids=built_ids, options=CloudOptions(seed=seed)).points
    synthesized = time.perf_counter()
    scene = prepare_scene(elements, cameras, cloud, parameters)
    board = board_for_steps(scene, np.array([element.step for element in scene.elements]))
    boarded = time.perf_counter()
    states = find_task_states(scene, plan, plan_board=board)
    searched = time.perf_counter()
    return {**_linear_verdict(plan, elements, board),
            "predicted": {state.task.id: state.state for state in states.states},
            "frontier": list(states.frontier), "out_of_sequence": list(states.out_of_sequence),
            "n_points": len(cloud), "evaluations": states.passes,
            "seconds": {"cloud": synthesized - start, "linear": boarded - synthesized, "search": searched - boarded}}


def _linear_verdict(plan: TaskPlan, elements: Sequence[PlannedElement], board: ProgressBoard) -> dict:
    steps = {element.id: element.step for element in elements}
    return {"linear": linear_complete(plan, steps, board.last_completed_step),
            "last_completed_step": int(board.last_completed_step)}


def state_record(plan: TaskPlan, index: int, state: ParallelState, detection: dict) -> dict:
    """One state's entry of the evaluation JSON: the state, truth and predictions per task, the counts."""
    truth = true_states(plan, state.built_ids)
    counts = score(plan, truth, detection["predicted"], detection["frontier"], detection["linear"],
                   detection["out_of_sequence"])
    return {"index": index, "seed": index, "complete": list(state.complete), "half_built": list(state.half_built),
            "n_built": len(state.built_ids), "truth": truth, "true_frontier": frontier_of(plan, truth), **detection,
            "counts": counts}


def evaluate_synthetic(elements: Sequence[PlannedElement], plan: TaskPlan, rig: Rig, indices: Sequence[int],
                       seed: int, preset: str = "sim-2048", parameters: DetectionParameters = DetectionParameters(),
                       progress: ProgressCallback | None = None) -> list[dict]:
    """Draw state ``i`` (rng seeded ``(seed, i)``) for each of ``indices``, detect its synthetic cloud, score it."""
    cameras = rig.cameras(preset)
    records = []
    for done, index in enumerate(indices):
        report(progress, done / len(indices), f"synthetic state {index}")
        state = parallel_state(plan, elements, state_rng(seed, index))
        detection = detect_synthetic(elements, plan, cameras, state.built_ids, index, parameters)
        records.append(state_record(plan, index, state, detection))
    report(progress, 1.0, "synthetic states done")
    return records


def state_rng(seed: int, index: int) -> np.random.Generator:
    """The generator that draws state ``index`` of a run seeded ``seed``; any state can be redrawn alone."""
    return np.random.default_rng([seed, index])


def evaluate_photos(model: Path, elements: Sequence[PlannedElement], plan: TaskPlan, rig: Rig, index: int, seed: int,
                    work_dir: Path, parameters: DetectionParameters = DetectionParameters(), preset: str = "test",
                    progress: ProgressCallback | None = None) -> dict:
    """Render state ``index``, reconstruct it with the known poses, detect, and score the report's tasks.

    The photos come from the simulator as ``workface simulate MODEL --built-elements FILE --rig
    RIG.json --preset PRESET`` makes them, and the report from ``workface run MODEL --photos
    PHOTOS --cameras PHOTOS/cameras.json``.
    """
    from workface.addon.simulator.site import render_site
    from workface.core.cameras.rigs import write_rig
    from workface.core.io.element_id_files import read_element_ids, write_element_ids
    from workface.jobs.reconstruct import quiet_colmap_logging
    from workface.jobs.run import run_pipeline

    quiet_colmap_logging()
    state = parallel_state(plan, elements, state_rng(seed, index))
    case_dir = work_dir / f"state-{index:02d}"
    ids_file = write_element_ids(case_dir / "built.txt", sorted(state.built_ids), f"state {index} of seed {seed}")
    write_rig(rig, case_dir / "rig.json")
    start = time.perf_counter()
    photos = render_site(model, None, rig.cameras(preset), case_dir / "photos", preset=preset,
                         built_ids=read_element_ids(ids_file), progress=subrange(progress, 0.0, 0.5))
    rendered = time.perf_counter()
    result = run_pipeline(model, photos, case_dir / "report", cameras=photos / "cameras.json",
                          parameters=parameters, progress=subrange(progress, 0.5, 1.0))
    finished = time.perf_counter()
    content = result.detection.report
    detection = {**_linear_verdict(plan, result.detection.elements, result.detection.board),
                 "predicted": {task["id"]: task["state"] for task in content["tasks"]},
                 "frontier": list(content["frontier"]), "out_of_sequence": list(content["out_of_sequence"]),
                 "n_points": len(result.reconstruction.cloud), "n_images": len(rig.viewpoints),
                 "seconds": {"render": rendered - start, "run": finished - rendered}}
    return state_record(plan, index, state, detection)


def evaluate(model: Path, n_states: int, seed: int, photo_states: int, work_dir: Path,
             parameters: DetectionParameters = DetectionParameters(), rig: Rig | None = None,
             indices: Sequence[int] | None = None, preset: str = "sim-2048",
             workload: tuple[list[PlannedElement], TaskPlan] | None = None,
             on_update: Callable[[dict], object] | None = None, progress: ProgressCallback | None = None) -> dict:
    """``n_states`` synthetic states (or those of ``indices``), and photos of the first ``photo_states`` of them.

    ``workload`` is :func:`house_workload`'s result when already read. ``on_update`` receives the
    document after the synthetic states and after each photo state, so that an hour of work is
    on disk before the next state can fail.

    Returns
    -------
    dict, the content of evaluation-tasks.json: the model, the rigs, the parameters, ``states``
    and ``photo_states`` (see :func:`state_record`), ``totals`` and ``seconds``.
    """
    start = time.perf_counter()
    elements, plan = workload or house_workload(model)
    rig = rig or house_rig(elements)
    indices = list(range(n_states)) if indices is None else list(indices)
    share = 0.3 if photo_states else 1.0
    states = evaluate_synthetic(elements, plan, rig, indices, seed, preset, parameters, subrange(progress, 0.0, share))
    photo_rig = stereo_twins(house_rig(elements, ring_count=4, interior_heights=(0.5,), name="house-photos"))
    document = {"model": str(model), "n_elements": len(elements), "n_tasks": len(plan.order),
                "n_links": plan.graph.number_of_edges(), "seed": seed, "preset": preset,
                "n_cameras": len(rig.viewpoints),
                "photo_rig": {"n_images": len(photo_rig.viewpoints), "preset": "test"},
                "parameters": parameters.to_dict(), "task_names": {task.id: task.describe() for task in plan.tasks},
                "states": states, "photo_states": [], "totals": {"synthetic": totals(states), "photos": totals([])},
                "seconds": {"synthetic": time.perf_counter() - start, "total": time.perf_counter() - start}}
    for done, index in enumerate(indices[:photo_states]):
        if on_update is not None:
            on_update(document)
        document["photo_states"].append(evaluate_photos(
            model, elements, plan, photo_rig, index, seed, Path(work_dir), parameters,
            progress=subrange(progress, share + (1 - share) * done / photo_states,
                              share + (1 - share) * (done + 1) / photo_states)))
        document["totals"]["photos"] = totals(document["photo_states"])
        document["seconds"]["total"] = time.perf_counter() - start
    return document


def totals(records: Sequence[dict]) -> dict:
    """Summed counts over ``records``."""
    counts = [record["counts"] for record in records]
    return {"states": len(records), "tasks": sum(len(record["truth"]) for record in records),
            "graph_mistaken": sum(len(c["graph_mistaken"]) for c in counts),
            "graph_unknown": sum(len(c["graph_unknown"]) for c in counts),
            "linear_mistaken": sum(len(c["linear_mistaken"]) for c in counts),
            "frontier_right": sum(c["frontier_right"] for c in counts),
            "out_of_sequence": sum(c["out_of_sequence"] for c in counts)}


def markdown(document: dict, command: str) -> str:
    """The evaluation's Markdown section: the tables, the totals, the command and the run time."""
    lines = ["# Task-graph evaluation", "",
             f"`{command}` on `{Path(document['model']).name}` ({document['n_elements']} elements, "
             f"{document['n_tasks']} tasks, {document['n_links']} links): "
             f"{document['seconds']['total']:.0f} s wall time "
             f"({document['seconds']['synthetic']:.0f} s for the synthetic states).", "", _CAMERAS, "", _SCORING, ""]
    for title, key, describe in (("Synthetic clouds", "states", _synthetic_setting),
                                 ("Simulated photos", "photo_states", _photo_setting)):
        if document[key]:
            lines += [f"## {title}", "", describe(document), "", *_table(document[key], document["totals"][
                "synthetic" if key == "states" else "photos"]), "", *_mistake_notes(document, document[key]), ""]
    return "\n".join(lines)


_CAMERAS = ("Cameras: the inner leaf of a cavity wall stands behind the outer leaf, so from outside it shows only "
            "through the openings, and once the outer leaf is built its blocks look missing. Per storey the rig has a "
            "ring outside at mid-storey height, 1.8 m beyond the footprint's half-diagonal (the facades 2-2.5 m away, "
            "inside the 4 m visibility distance), for the outer leaves and lintels, and cameras in the four inside "
            "corners (0.45 m in from the outer corners), each aimed at the opposite corner, for the inner leaves; "
            "one more ring stands at the floor between the storeys, for the courses at the slab. The "
            "photo rig is the same with 4 cameras a ring and one inside height, every camera doubled 0.25 m across "
            "its view so that dense stereo has pairs.")
_SCORING = ("Scoring: a task is complete when all its elements are built, in progress when some are, not started when "
            "none. *Graph mistaken*: tasks whose detected state differs from that (a task detected not visible is "
            "*unknown*, counted apart). *Linear mistaken*: tasks whose complete / not complete verdict of the paper's "
            "method on the flattened plan order (complete iff its step <= the last completed step) is wrong. "
            "*Frontier right*: the detected frontier is the true one. *Out of sequence*: elements flagged.")


def _synthetic_setting(document: dict) -> str:
    return (f"{document['n_cameras']} cameras ({document['preset']}), detection parameters "
            f"{_parameter_text(document['parameters'])}.")


def _photo_setting(document: dict) -> str:
    return (f"{document['photo_rig']['n_images']} photos per state ({document['photo_rig']['preset']} preset), "
            "reconstructed with their known poses (`workface run --cameras`).")


def _parameter_text(parameters: dict) -> str:
    return f"voxel {parameters['voxel_size']} m, threshold {parameters['threshold']}, " \
           f"pixel stride {parameters['pixel_stride']}"


_HEADER = ("| state | complete | half built | graph mistaken | graph unknown | linear mistaken | "
           "frontier right | out of sequence |")


def _table(records: Sequence[dict], total: dict) -> list[str]:
    rows = [_HEADER, "|" + "---|" * 8]
    for record in records:
        counts = record["counts"]
        rows.append(f"| {record['index']} | {len(record['complete'])} | {len(record['half_built'])} | "
                    f"{len(counts['graph_mistaken'])} | {len(counts['graph_unknown'])} | "
                    f"{len(counts['linear_mistaken'])} | {'yes' if counts['frontier_right'] else 'no'} | "
                    f"{counts['out_of_sequence']} |")
    rows.append(f"| **total** ({total['tasks']} task verdicts) | | | **{total['graph_mistaken']}** | "
                f"{total['graph_unknown']} | **{total['linear_mistaken']}** | {total['frontier_right']} of "
                f"{total['states']} | {total['out_of_sequence']} |")
    return rows


def _mistake_notes(document: dict, records: Sequence[dict]) -> list[str]:
    """A line per task the task-graph method got wrong: what it was and what was said."""
    names: dict[str, str] = document["task_names"]
    notes = [f"- state {record['index']}: {names[task_id]} is {record['truth'][task_id]}, detected "
             f"{record['predicted'][task_id]}" for record in records for task_id in record["counts"]["graph_mistaken"]]
    return notes or ["The task-graph method mistook no task."]


def write_documents(document: dict, command: str, out_dir: Path) -> tuple[Path, Path]:
    """Write ``evaluation-tasks.json`` and ``evaluation-tasks.md`` into ``out_dir``; return their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = write_json(out_dir / "evaluation-tasks.json", {**document, "command": command})
    md_path = out_dir / "evaluation-tasks.md"
    write_text_atomic(md_path, markdown(document, command) + "\n")
    return json_path, md_path
