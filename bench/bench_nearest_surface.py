"""Benchmark: the paper's detection vs the nearest-surface attribution, on foundation clouds.

Workload: the shipped ``foundation.ifc`` (447 elements, 57 steps), the evaluation's 4-camera
group aimed at the work face, and the synthetic as-built clouds of ``bench_occlusion.py``
(noise 2 mm, 1 % outliers, element points seen by two cameras) built through steps 12, 23, 35
and 48: clear, and with the spotlight in front of the work face.

For each cloud and method the table gives the last completed step found (truth = the built
step), the highest P of a not-yet-built element at its own step and how many reach the 0.25
threshold, the median wall time of ``--repeat`` runs and the nearest/paper ratios of wall and
CPU time. The evaluation (``docs/evaluation.md``) measures the same on rendered and
reconstructed scenes, whose stereo edges strew points over the joints as these clouds do not.

Run ``.venv/bin/python bench/bench_nearest_surface.py`` (``--help`` for options).
"""

import argparse

import numpy as np
from bench_occlusion import as_built, scenes, timed

from workface.core.detection.pipeline import DetectionParameters
from workface.ifc_tools.elements import load_elements
from workface.jobs.detect import planned_elements
from workface.sample_models import SAMPLE_FILES


def absent_at_own_step(board, built_through: int) -> np.ndarray:
    """``(m,) float64`` P of the elements placed after ``built_through``, at their own step, where visible."""
    own = board.own_step_probability()
    return own[(board.element_steps > built_through) & np.isfinite(own)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="test", help="camera preset (test = 640x480, sim-2048 = the paper's)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per method for the median time")
    parser.add_argument("--only", default="", help="run only scenes whose name contains this")
    args = parser.parse_args(argv)

    elements = planned_elements(load_elements(SAMPLE_FILES["foundation"]))
    paper = DetectionParameters()
    nearest = DetectionParameters(nearest_surface=True)
    print(f"foundation.ifc, {len(elements)} elements, preset {args.preset}, median of {args.repeat} runs")
    header = (f"{'scene':<14} {'truth':>5} {'paper':>5} {'nearest':>7} {'absent max P':>14} {'absent >= .25':>13} "
              f"{'paper s':>7} {'nearest s':>9} {'ratio':>5} {'cpu ratio':>9}")
    print(header)
    print("-" * len(header))
    for name, step, cameras, extra, options in scenes(elements, args.preset):
        if args.only not in name or name.startswith("random"):
            continue
        cloud = as_built(elements, cameras, step, extra, options, min_views=2)
        board_p, time_p, cpu_p = timed(elements, cameras, cloud, paper, args.repeat)
        board_n, time_n, cpu_n = timed(elements, cameras, cloud, nearest, args.repeat)
        absent_p, absent_n = absent_at_own_step(board_p, step), absent_at_own_step(board_n, step)
        print(f"{name:<14} {step:>5} {board_p.last_completed_step:>5} {board_n.last_completed_step:>7} "
              f"{absent_p.max(initial=0):>6.3f} {absent_n.max(initial=0):>7.3f} "
              f"{int((absent_p >= 0.25).sum()):>6} {int((absent_n >= 0.25).sum()):>6} "
              f"{time_p:>7.2f} {time_n:>9.2f} {time_n / time_p:>5.2f} {cpu_n / cpu_p:>9.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
