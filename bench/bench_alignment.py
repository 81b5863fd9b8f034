"""Benchmark: what the registration costs, on the two tripod clouds the test suite keeps, or on saved SfM answers.

Workload: ``tests/data``'s thinned clouds of cmu_corner built through step 10 (a 640 x 480 tripod
set and a ZED 2i one at 2208 x 1242, each 12 images registered by SfM in its own metric frame),
registered to ``sample_models/cmu_corner.ifc`` by ``align_automatically`` with 0, 1 (the winner
only) and 2 (the default) of the best levelled poses restarted from shifted
starts. For each the table gives the median wall and CPU time of ``--repeat`` runs, the ratio to
one restart, and the median distance of the registered cameras from the rendered ones.

With ``--plan-order CLOUD CAMERAS metric|sfm`` (repeatable; a saved SfM answer: its cloud and cameras
file, and whether it is in metres), each set is instead registered as ``workface run``'s align stage
does it (``register_by_plan_order``: the whole plan, its built prefixes, the restarts and the plan
order), and with ``--baseline FOLDER`` also by the registration modules kept there (copies of
``core/registration``'s ``automatic.py``, ``levelled_search.py`` and ``prefixes.py`` from another
version; the missing ones are taken from this tree), alternately, in the same process. The table
gives the median wall and CPU seconds of each, the ratio, and how many runs found the pose (and
symmetric poses) of the first baseline run (:data:`SAME_POSE_TOLERANCE`).

Run ``.venv/bin/python bench/bench_alignment.py`` (``--help`` for options).
"""

import argparse
import importlib.util
import json
import sys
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
#: The registration modules a ``--baseline`` folder may replace, in import order; the plan order and the
#: symmetry check are loaded again on top of them.
REGISTRATION_MODULES = ("levelled_search", "automatic", "prefixes", "symmetry", "plan_order")
#: What the registration modules keep from one call to the next (the prepared cloud and what is derived from it).
KEPT_BETWEEN_CALLS = ("_LAST_REGISTRATION_POINTS", "_LAST_LEVELLED", "_LAST_SOURCE_FEATURES", "_TARGET_TREES")


def tripod_sets() -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """``(name, (n, 3) cloud, (12, 3) camera centres in its frame, (12, 3) true centres)`` of each kept set."""
    test = json.loads((DATA_DIR / "cmu_corner_tripod_k10_registration.json").read_text())
    zed = json.loads((DATA_DIR / "cmu_corner_zed_k10_registration.json").read_text())
    zed_cameras = read_cameras(DATA_DIR / "cmu_corner_zed_k10_cameras.json")
    return [("test 640x480", read_cloud(DATA_DIR / "cmu_corner_tripod_k10_cloud.ply").points,
             np.array(test["camera_centres"]), np.array(test["true_camera_centres"])),
            ("zed2i 2208x1242", read_cloud(DATA_DIR / "cmu_corner_zed_k10_cloud.ply").points,
             np.array([camera.centre_world for camera in zed_cameras]), np.array(zed["true_camera_centres"]))]


def registration_modules(folder: Path | None) -> dict:
    """The registration modules by name: this tree's, or with those ``folder`` holds put in their place."""
    import workface.core.registration.plan_order  # noqa: F401 (imports the rest)

    package = "workface.core.registration"
    if folder is None:
        return {name: sys.modules[f"{package}.{name}"] for name in REGISTRATION_MODULES}
    tree = Path(sys.modules[package].__file__).parent
    installed = {name: sys.modules.pop(f"{package}.{name}") for name in REGISTRATION_MODULES}
    loaded = {}
    try:
        for name in REGISTRATION_MODULES:
            path = folder / f"{name}.py" if (folder / f"{name}.py").exists() else tree / f"{name}.py"
            spec = importlib.util.spec_from_file_location(f"{package}.{name}", path)
            loaded[name] = sys.modules[spec.name] = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(loaded[name])
    finally:
        sys.modules.update({f"{package}.{name}": module for name, module in installed.items()})
    return loaded


def timed_plan_order_registration(modules: dict, points: np.ndarray, cameras: list, metric: bool) -> tuple:
    """``(AlignmentResult, wall s, CPU s)`` of ``register_by_plan_order`` of ``modules`` on the saved set, as
    ``workface run`` calls it; the modules' functions imported when called resolve to ``modules`` too."""
    from workface.ifc_tools.elements import load_elements
    from workface.jobs.run import _planned_elements_quietly, plan_surface

    element_set = load_elements(SAMPLE_FILES["cmu-corner"])
    vertices, faces = plan_surface(SAMPLE_FILES["cmu-corner"], element_set)
    elements = _planned_elements_quietly(element_set)
    installed = {name: sys.modules[f"workface.core.registration.{name}"] for name in modules}
    # Every run prepares the cloud afresh, as one `workface run` does.
    for module in modules.values():
        for kept in KEPT_BETWEEN_CALLS:
            getattr(module, kept, {}).clear()
    sys.modules.update({f"workface.core.registration.{name}": module for name, module in modules.items()})
    try:
        started, started_cpu = time.perf_counter(), time.process_time()
        result = modules["plan_order"].register_by_plan_order(points, cameras, metric, elements, vertices, faces)
        return result, time.perf_counter() - started, time.process_time() - started_cpu
    finally:
        sys.modules.update({f"workface.core.registration.{name}": module for name, module in installed.items()})


#: Poses whose matrices differ by no more than this are the same: Open3D's ICP sums in threads, so two runs
#: of the same code differ in the last bits (some 1e-16).
SAME_POSE_TOLERANCE = 1e-9


def same_poses(result, reference) -> bool:
    """Whether two registrations found the same pose and symmetric poses (:data:`SAME_POSE_TOLERANCE`)."""
    def same(a, b) -> bool:
        return bool(np.abs(a.matrix - b.matrix).max() <= SAME_POSE_TOLERANCE)

    return (same(result.bim_from_cloud, reference.bim_from_cloud) and len(result.symmetric) == len(reference.symmetric)
            and all(same(a, b) for a, b in zip(result.symmetric, reference.symmetric)))


def plan_order_table(sets: list[list[str]], baseline: Path | None, repeat: int) -> None:
    """Print the ``--plan-order`` table: each saved set registered by this tree (and the ``baseline``)."""
    codes = {"now": registration_modules(None)}
    if baseline is not None:
        codes = {"baseline": registration_modules(baseline), **codes}
    print(f"register_by_plan_order on saved SfM answers, cmu_corner.ifc, median of {repeat} runs")
    header = (f"{'set':<28} {'points':>8} {'code':>8} {'wall s':>7} {'cpu s':>6} {'cpu ratio':>9} "
              f"{'fitness':>7} {'rmse mm':>7} {'same poses':>10}")
    print(header)
    print("-" * len(header))
    for cloud_path, cameras_path, frame in sets:
        points, cameras = read_cloud(cloud_path).points, read_cameras(cameras_path)
        runs = {code: [] for code in codes}
        for _ in range(repeat):
            for code, modules in codes.items():
                runs[code].append(timed_plan_order_registration(modules, points, cameras, frame == "metric"))
        reference = runs[next(iter(codes))][0][0]
        first_cpu = float(np.median([cpu for _, _, cpu in runs[next(iter(codes))]]))
        for code, timed in runs.items():
            wall, cpu = float(np.median([w for _, w, _ in timed])), float(np.median([c for _, _, c in timed]))
            result = timed[0][0]
            print(f"{Path(cloud_path).name:<28} {len(points):>8} {code:>8} {wall:>7.1f} {cpu:>6.1f} "
                  f"{cpu / first_cpu:>9.2f} {result.fitness:>7.3f} {1000 * result.rmse:>7.1f} "
                  f"{sum(same_poses(r, reference) for r, _, _ in timed):>5} of {len(timed)}", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per setting for the median time")
    parser.add_argument("--plan-order", nargs=3, action="append", metavar=("CLOUD", "CAMERAS", "FRAME"),
                        help="a saved SfM answer to register by plan order; FRAME is metric or sfm (repeatable)")
    parser.add_argument("--baseline", type=Path,
                        help="with --plan-order: a folder of registration modules to compare with")
    args = parser.parse_args(argv)
    if args.plan_order:
        if any(frame not in ("metric", "sfm") for _, _, frame in args.plan_order):
            parser.error("FRAME is metric or sfm")
        plan_order_table(args.plan_order, args.baseline, args.repeat)
        return 0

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
