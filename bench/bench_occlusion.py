"""Benchmark: the paper's detection vs the occlusion-aware one, on occluded foundation clouds.

Workload: the shipped ``foundation.ifc`` (447 elements, 57 steps), the evaluation's 4-camera
group aimed at the work face (``workface.evaluation.capture.case_cameras``), and synthetic
as-built clouds (``workface.core.synthetic.cloud``, noise 2 mm, 1 % outliers) of three kinds:

* ``spotlight``: steps 12, 23 (the paper's failure case, bricks on face F4), 35 and 48 built,
  with a spotlight on its leg just in front of that step's course;
* ``random``: the evaluation's occluded cases (steps 12, 23, 35, 48; one random pole or box);
* ``clear``: the same steps without an occluder (the baseline the change must not break).

The synthesizer gives points for surfaces seen by a single camera, which no multi-view stereo
does; with ``--min-views 2`` (the default) only points seen by two cameras are kept, as in a
reconstruction. For each cloud the table gives the last completed step found by each method
(truth = the built step), the median wall time of ``--repeat`` runs and the aware/faithful ratios of wall and CPU time
(other processes on the machine inflate wall time).

Run ``.venv/bin/python bench/bench_occlusion.py`` (``--help`` for options).
"""

import argparse
import time

import numpy as np

from workface.core.detection.occlusion import PlannedSurface, views_seeing
from workface.core.detection.pipeline import DetectionParameters, detect_progress
from workface.core.planned import PlannedElement
from workface.core.synthetic.cloud import CloudOptions, synthesize_cloud
from workface.core.synthetic.shapes import box_mesh
from workface.evaluation.capture import case_cameras
from workface.evaluation.grid import OCCLUDED_STEPS, EvaluationCase
from workface.ifc_tools.elements import load_elements
from workface.jobs.detect import planned_elements
from workface.sample_models import SAMPLE_FILES

#: Metres within which a point counts as the first surface a camera sees.
SEEN_TOLERANCE = 0.01


def stand_part(name: str, low, high) -> PlannedElement:
    """A box 'placed' at step 0, so the synthesizer builds it although the plan does not have it."""
    vertices, faces = box_mesh(low, high)
    return PlannedElement(id=name, name=name, material="steel", step=0, vertices=vertices, faces=faces)


def spotlight(elements: list[PlannedElement], step: int) -> list[PlannedElement]:
    """A lamp (0.25 x 0.5 x 0.25 m) on its leg in front of the course of ``step``, just above it.

    The course's face is the side of its thinnest horizontal axis facing away from the plan's
    centre; the lamp's centre stands 0.27 m out from the course's centre, 7 cm above its top.
    """
    plan_centre = np.mean([element.vertices.mean(axis=0) for element in elements], axis=0)
    course = np.concatenate([element.vertices for element in elements if element.step == step])
    low, high = course.min(axis=0), course.max(axis=0)
    centre = 0.5 * (low + high)
    axis = int(np.argmin((high - low)[:2]))
    outward = np.zeros(3)
    outward[axis] = np.sign(centre[axis] - plan_centre[axis]) or 1.0
    lamp_centre = centre + 0.27 * outward
    half = np.where(outward != 0, 0.125, 0.25)
    half[2] = 0.125
    lamp_centre[2] = high[2] + 0.07 + half[2]
    leg_half = np.array([0.025, 0.025, 0.0])
    ground = min(element.vertices[:, 2].min() for element in elements)
    return [stand_part("leg", np.r_[lamp_centre[:2] - leg_half[:2], ground],
                       np.r_[lamp_centre[:2] + leg_half[:2], lamp_centre[2] - half[2]]),
            stand_part("lamp", lamp_centre - half, lamp_centre + half)]


def scenes(elements: list[PlannedElement], preset: str):
    """``(name, built_through, cameras, extra objects, CloudOptions)`` of every benchmarked cloud."""
    def cameras(step: int, seed: int):
        return case_cameras(EvaluationCase("sim. occluded", "foundation", step, occluders=1, seed=seed,
                                           preset=preset), elements)
    for step in OCCLUDED_STEPS:
        yield f"spotlight k={step}", step, cameras(step, step), spotlight(elements, step), CloudOptions(
            seed=step, outliers=0.01, density=20000)
    for step in OCCLUDED_STEPS:
        yield f"random k={step}", step, cameras(step, step), [], CloudOptions(occluders=1, seed=step, outliers=0.01)
    for step in OCCLUDED_STEPS:
        yield f"clear k={step}", step, cameras(step, step), [], CloudOptions(seed=step, outliers=0.01)


def as_built(elements, cameras, step, extra, options, min_views: int) -> np.ndarray:
    """``(n, 3) float64`` synthetic cloud, keeping element points seen by ``min_views`` cameras."""
    cloud = synthesize_cloud(list(elements) + extra, cameras, step, options)
    if min_views <= 1:
        return cloud.points
    placed = [element for element in elements if element.step <= step] + extra
    hiding = PlannedSurface(placed + [stand_part(f"occluder{index}", *occluder.box)
                                      for index, occluder in enumerate(cloud.occluders)])
    keep = (cloud.source < 0) | (views_seeing(cameras, hiding, cloud.points, SEEN_TOLERANCE) >= min_views)
    return cloud.points[keep]


def timed(elements, cameras, cloud, parameters, repeat: int):
    """The board of the last run and the median wall and CPU times of ``repeat`` runs."""
    wall, cpu = [], []
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        board = detect_progress(elements, cameras, cloud, parameters)
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return board, float(np.median(wall)), float(np.median(cpu))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="test", help="camera preset (test = 640x480, sim-2048 = the paper's)")
    parser.add_argument("--pixel-stride", type=int, default=2)
    parser.add_argument("--min-views", type=int, default=2, help="cameras that must see an element point (1 = raw)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per method for the median time")
    parser.add_argument("--only", default="", help="run only scenes whose name contains this")
    args = parser.parse_args(argv)

    elements = planned_elements(load_elements(SAMPLE_FILES["foundation"]))
    faithful = DetectionParameters(pixel_stride=args.pixel_stride)
    aware = DetectionParameters(pixel_stride=args.pixel_stride, occlusion_aware=True)
    print(f"foundation.ifc, {len(elements)} elements, preset {args.preset}, pixel stride {args.pixel_stride}, "
          f"min views {args.min_views}, median of {args.repeat} runs")
    header = (f"{'scene':<14} {'truth':>5} {'faithful':>8} {'aware':>5} {'faithful s':>10} {'aware s':>8} "
              f"{'ratio':>6} {'cpu ratio':>9}")
    print(header)
    print("-" * len(header))
    right = {"faithful": 0, "aware": 0}
    count = 0
    for name, step, cameras, extra, options in scenes(elements, args.preset):
        if args.only not in name:
            continue
        cloud = as_built(elements, cameras, step, extra, options, args.min_views)
        board_f, time_f, cpu_f = timed(elements, cameras, cloud, faithful, args.repeat)
        board_a, time_a, cpu_a = timed(elements, cameras, cloud, aware, args.repeat)
        right["faithful"] += board_f.last_completed_step == step
        right["aware"] += board_a.last_completed_step == step
        count += 1
        print(f"{name:<14} {step:>5} {board_f.last_completed_step:>8} {board_a.last_completed_step:>5} "
              f"{time_f:>10.2f} {time_a:>8.2f} {time_a / time_f:>6.2f} {cpu_a / cpu_f:>9.2f}", flush=True)
    print(f"correct last completed step: faithful {right['faithful']}/{count}, aware {right['aware']}/{count}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
