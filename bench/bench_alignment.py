"""Benchmark: what the registration's restarts cost, on the two tripod clouds the test suite keeps.

Workload: ``tests/data``'s thinned clouds of cmu_corner built through step 10 (a 640 x 480 tripod
set and a ZED 2i one at 2208 x 1242, each 12 images registered by SfM in its own metric frame),
registered to ``sample_models/cmu_corner.ifc`` by ``align_automatically`` with 0, 1 (the winner
only) and 2 (the default) of the best levelled poses restarted from shifted
starts. For each the table gives the median wall and CPU time of ``--repeat`` runs, the ratio to
one restart, and the median distance of the registered cameras from the rendered ones.

Run ``.venv/bin/python bench/bench_alignment.py`` (``--help`` for options).
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

from workface.core.io.camera_files import read_cameras
from workface.core.io.cloud_files import read_cloud
from workface.core.registration.automatic import align_automatically
from workface.evaluation.scoring import centre_error
from workface.jobs.run import plan_surface
from workface.sample_models import SAMPLE_FILES

DATA_DIR = Path(__file__).resolve().parent.parent / "tests" / "data"
RESTART_COUNTS = (0, 1, 2)


def tripod_sets() -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """``(name, (n, 3) cloud, (12, 3) camera centres in its frame, (12, 3) true centres)`` of each kept set."""
    test = json.loads((DATA_DIR / "cmu_corner_tripod_k10_registration.json").read_text())
    zed = json.loads((DATA_DIR / "cmu_corner_zed_k10_registration.json").read_text())
    zed_cameras = read_cameras(DATA_DIR / "cmu_corner_zed_k10_cameras.json")
    return [("test 640x480", read_cloud(DATA_DIR / "cmu_corner_tripod_k10_cloud.ply").points,
             np.array(test["camera_centres"]), np.array(test["true_camera_centres"])),
            ("zed2i 2208x1242", read_cloud(DATA_DIR / "cmu_corner_zed_k10_cloud.ply").points,
             np.array([camera.centre_world for camera in zed_cameras]), np.array(zed["true_camera_centres"]))]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per setting for the median time")
    args = parser.parse_args(argv)

    vertices, faces = plan_surface(SAMPLE_FILES["cmu-corner"])
    print(f"cmu_corner.ifc, median of {args.repeat} runs")
    header = (f"{'set':<16} {'points':>7} {'restarts':>8} {'wall s':>7} {'cpu s':>6} {'ratio':>5} "
              f"{'camera error mm':>15}")
    print(header)
    print("-" * len(header))
    for name, cloud, centres, true_centres in tripod_sets():
        rows = {}
        for restarts in RESTART_COUNTS:
            wall, cpu = [], []
            for _ in range(args.repeat):
                started, started_cpu = time.perf_counter(), time.process_time()
                result = align_automatically(cloud, vertices, faces, estimate_scale=False, camera_centres=centres,
                                             restarts=restarts)
                wall.append(time.perf_counter() - started)
                cpu.append(time.process_time() - started_cpu)
            error = centre_error(result.bim_from_cloud.apply(centres), true_centres)
            rows[restarts] = (float(np.median(wall)), float(np.median(cpu)), error)
        for restarts, (wall, cpu, error) in rows.items():
            print(f"{name:<16} {len(cloud):>7} {restarts:>8} {wall:>7.1f} {cpu:>6.1f} {wall / rows[1][0]:>5.2f} "
                  f"{1000 * error:>15.1f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
