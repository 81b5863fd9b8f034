"""Benchmark of the task-state search against the linear board on the same input.

The workload is a model with a work schedule (by default the shipped ``house.ifc``, a two-storey
house whose schedule has three crews in parallel), read through ``workface.ifc_tools``; the
task-graph evaluation's cameras (:func:`workface.evaluation.task_states.house_rig`: per storey a
ring of 6 outside and 4 in the inside corners, and a ring of 6 at the floor between the storeys:
26 at 2048 x 1536, f = 1525.1 px, the paper's simulated camera); and a synthetic cloud of the
evaluation's state 0 of seed 0, where the crews are at different points
(:func:`workface.evaluation.task_states.parallel_state`).

For each run it times, on one prepared scene (sampling and voxelisation are shared, and timed
apart), the linear board (the paper's method on the plan order) and the state search
(:func:`workface.core.detection.task_states.find_task_states`, which reuses that board as its
first evaluation). The table gives medians of several runs, the ratio of search to board, and
the ratio of the whole task-graph detection (preparation, board and search) to the linear
detection (preparation and board), and how many evaluations the search made.

Run ``python bench/bench_task_states.py`` (``--help`` for options).
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from workface.core.detection.pipeline import DetectionParameters, board_for_steps, prepare_scene
from workface.core.detection.task_states import find_task_states
from workface.core.synthetic.cloud import CloudOptions, synthesize_cloud
from workface.evaluation.task_states import house_rig, house_workload, parallel_state, state_rng

REPO = Path(__file__).resolve().parents[1]


def workload(model: Path, ring_count: int, preset: str, seed: int):
    """Planned elements, task plan, the evaluation's house cameras and a cloud of a parallel-crew state."""
    elements, plan = house_workload(model)
    cameras = house_rig(elements, ring_count=ring_count, interior_heights=(0.5,)).cameras(preset)
    built = parallel_state(plan, elements, state_rng(seed, 0)).built_ids
    cloud = synthesize_cloud(elements, cameras, built_ids=built, options=CloudOptions(seed=seed)).points
    return elements, plan, cameras, cloud


def measure(elements, plan, cameras, cloud, parameters) -> dict:
    """Seconds of the shared preparation, the linear board and the state search, and the evaluations made."""
    start = time.perf_counter()
    scene = prepare_scene(elements, cameras, cloud, parameters)
    prepared = time.perf_counter()
    board = board_for_steps(scene, np.array([element.step for element in scene.elements]))
    boarded = time.perf_counter()
    states = find_task_states(scene, plan, plan_board=board)
    searched = time.perf_counter()
    return {"prepare": prepared - start, "board": boarded - prepared, "search": searched - boarded,
            "evaluations": states.passes, "voxels": len(scene.grid.centres), "complete": states.counts()["complete"]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, default=REPO / "sample_models" / "house.ifc")
    parser.add_argument("--ring", type=int, default=6, help="cameras on each outside ring (default 6)")
    parser.add_argument("--preset", default="sim-2048")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--pixel-stride", type=int, default=1)
    args = parser.parse_args(argv)
    elements, plan, cameras, cloud = workload(args.model, args.ring, args.preset, seed=0)
    parameters = DetectionParameters(pixel_stride=args.pixel_stride)
    runs = [measure(elements, plan, cameras, cloud, parameters) for _ in range(args.runs)]
    median = {key: statistics.median(run[key] for run in runs) for key in ("prepare", "board", "search")}
    print(f"{args.model.name}: {len(elements)} elements, {len(plan.order)} tasks, "
          f"{plan.graph.number_of_edges()} links, {len(cameras)} images ({args.preset}), "
          f"{runs[0]['voxels']} voxels, {len(cloud)} points, pixel stride {args.pixel_stride}")
    print(f"{'run':>4} {'prepare s':>10} {'board s':>8} {'search s':>9} {'search/board':>13} "
          f"{'graph/linear':>13} {'evaluations':>12} {'complete':>9}")
    for index, run in enumerate([*runs, median], start=1):
        label = "med" if index > len(runs) else str(index)
        linear = run["prepare"] + run["board"]
        extra = f"{run['evaluations']:>12} {run['complete']:>9}" if index <= len(runs) else ""
        print(f"{label:>4} {run['prepare']:>10.2f} {run['board']:>8.2f} {run['search']:>9.2f} "
              f"{run['search'] / run['board']:>13.2f} {(linear + run['search']) / linear:>13.2f} {extra}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
