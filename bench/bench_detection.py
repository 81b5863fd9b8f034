"""Benchmark of the whole progress board: fast path vs the paper's per-step transcription, and scaling.

Workloads are masonry foundations (the paper's simulation: 447 bricks and CMUs in 57 steps)
made of box meshes from :mod:`workface.sample_models.foundation`, or the shipped
``foundation.ifc`` read through ``workface.ifc_tools``. Larger sites repeat the foundation on
a grid; every copy follows the same 57-step plan, so the board stays 57 columns wide. Cameras
are groups of 4 at 2048 x 1536, f = 1525.1 px (the paper's simulated camera) looking at the
copies from about 2.5 m. The as-built cloud is the elements built through step 23, sampled
at 10,000 points/m^2 with 3 mm noise.

Run ``python bench/bench_detection.py`` (``--help`` for options). It prints a table: for the
foundation, the median wall and CPU time of several runs and the transcription's time on the
same input, with the ratio and whether both boards agree; for the scaling runs, the time and
peak resident memory of one run in a fresh process. Other processes on the machine inflate
wall time; CPU time is the engine's own work.
"""

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from workface.core.cameras.camera import cam_from_world_look_at, camera_preset
from workface.core.detection.pipeline import DetectionParameters, detect_progress
from workface.core.detection.surface_sampling import sample_meshes
from workface.core.planned import PlannedElement
from workface.core.synthetic.shapes import box_mesh
from workface.sample_models.foundation import foundation_units

REPO = Path(__file__).resolve().parents[1]
BUILT_THROUGH = 23
#: Spacing of foundation copies on the site grid (the foundation is 1.63 m wide).
COPY_PITCH = 3.2


def masonry_site(n_elements: int) -> list[PlannedElement]:
    """``n_elements`` box-mesh units: foundation copies on a grid, each with the 57-step plan."""
    units = foundation_units()
    copies = -(-n_elements // len(units))
    columns = int(np.ceil(np.sqrt(copies)))
    elements = []
    for copy in range(copies):
        offset = np.array([(copy % columns) * COPY_PITCH, (copy // columns) * COPY_PITCH, 0.0])
        for unit in units:
            if len(elements) == n_elements:
                break
            low, high = unit.bounds + offset
            vertices, faces = box_mesh(low, high)
            elements.append(PlannedElement(id=f"{copy}-{unit.name}", name=unit.name, material=unit.unit.material,
                                           step=unit.step, vertices=vertices, faces=faces))
    return elements


def ifc_foundation() -> list[PlannedElement] | None:
    """The shipped ``foundation.ifc`` as planned elements, or None when it or ifc_tools is missing."""
    path = REPO / "sample_models" / "foundation.ifc"
    try:
        from workface.ifc_tools.elements import load_elements
        from workface.jobs.detect import planned_elements
    except ImportError:
        return None
    if not path.exists():
        return None
    return planned_elements(load_elements(path))


def site_cameras(elements: list[PlannedElement], n_images: int, preset: str = "sim-2048") -> list:
    """Groups of 4 cameras around the foundation copies, 2.5 m from each copy's centre, 1.6 m high."""
    centres = {}
    for element in elements:
        centres.setdefault(element.id.split("-")[0], []).append(element.centroid)
    copy_centres = [np.mean(points, axis=0) for points in centres.values()]
    cameras = []
    for index in range(n_images):
        centre = copy_centres[(index // 4) % len(copy_centres)]
        angle = np.pi / 4 + (index % 4) * np.pi / 2 + 0.3 * (index // (4 * len(copy_centres)))
        eye = centre + np.array([2.5 * np.cos(angle), 2.5 * np.sin(angle), 1.6 - centre[2]])
        cam_from_world = cam_from_world_look_at(eye, centre)
        cameras.append(camera_preset(preset, f"image{index:03d}.png", cam_from_world))
    return cameras


def as_built_cloud(elements: list[PlannedElement], built_through: int, seed: int = 0) -> np.ndarray:
    """(n, 3) points on the elements of steps <= ``built_through``, with 3 mm Gaussian noise."""
    built = [(element.vertices, element.faces) for element in elements if element.step <= built_through]
    points, _ = sample_meshes(built, 10000.0)
    return points + np.random.default_rng(seed).normal(0.0, 0.003, points.shape)


def run_once(elements, cameras, cloud, parameters):
    """Wall and CPU seconds for one whole board, and the board."""
    wall, cpu = time.perf_counter(), time.process_time()
    board = detect_progress(elements, cameras, cloud, parameters)
    return time.perf_counter() - wall, time.process_time() - cpu, board


def workload(name: str, n_elements: int, n_images: int):
    """Elements, cameras and as-built cloud of a named workload (``boxes`` or ``ifc``)."""
    elements = ifc_foundation() if name == "ifc" else masonry_site(n_elements)
    if elements is None:
        return None
    cameras = site_cameras(elements, n_images) if name != "ifc" else site_cameras_ifc(elements, n_images)
    return elements, cameras, as_built_cloud(elements, BUILT_THROUGH)


def measure_in_subprocess(name: str, n_elements: int, n_images: int, stride: int) -> tuple[float, float, float, int]:
    """(wall s, CPU s, peak resident GB, voxels) of one board in a fresh process, so peak memory is its own."""
    code = (f"import sys, resource; sys.path.insert(0, {str(REPO / 'bench')!r}); import bench_detection as b; "
            f"e, c, p = b.workload({name!r}, {n_elements}, {n_images}); "
            f"w, t, board = b.run_once(e, c, p, b.DetectionParameters(pixel_stride={stride})); "
            "print(w, t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, len(board.voxel_centres))")
    output = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    wall, cpu, peak_kb, voxels = output.split()[-4:]
    return float(wall), float(cpu), int(peak_kb) / 1024 ** 2, int(voxels)


HEADER = (f"{'workload':<15} {'elements':>8} {'steps':>5} {'images':>6} {'stride':>6} {'voxels':>8} "
          f"{'wall s':>7} {'cpu s':>7} {'peak GB':>7} {'transcr. s':>10} {'ratio':>6} {'same board':>10}")


def row(label, elements, steps, images, stride, voxels, wall, cpu, peak, transcription=float("nan"), same=""):
    ratio = transcription / wall if transcription == transcription else float("nan")
    return (f"{label:<15} {elements:>8} {steps:>5} {images:>6} {stride:>6} {voxels:>8} {wall:>7.2f} {cpu:>7.2f} "
            f"{peak:>7.2f} {transcription:>10.1f} {ratio:>6.0f} {same:>10}")


def paper_workloads(repeats: int, strides: list[int], transcription: bool, names: list[str]) -> None:
    """The foundation (box meshes and foundation.ifc), 4 cameras: median fast time vs the transcription.

    The transcription runs once per workload, at the first stride (its cost hardly depends on it).
    """
    sys.path.insert(0, str(REPO / "tests"))
    from paper_transcription import transcribe_board
    for name, label in (("boxes", "foundation box"), ("ifc", "foundation.ifc")):
        if name not in names:
            continue
        data = workload(name, 447, 4)
        if data is None:
            print(f"{label:<15} (not available)")
            continue
        elements, cameras, cloud = data
        for position, stride in enumerate(strides):
            parameters = DetectionParameters(pixel_stride=stride)
            runs = [run_once(elements, cameras, cloud, parameters) for _ in range(repeats)]
            wall = float(np.median([run[0] for run in runs]))
            cpu = float(np.median([run[1] for run in runs]))
            board = runs[-1][2]
            seconds, same = float("nan"), ""
            if transcription and position == 0:
                start, start_cpu = time.perf_counter(), time.process_time()
                literal = transcribe_board(elements, cameras, cloud, parameters)
                seconds, seconds_cpu = time.perf_counter() - start, time.process_time() - start_cpu
                same = "yes" if literal.equals(board) else "NO"
                print(f"{label}: transcription {seconds_cpu:.1f} CPU-s vs engine {cpu:.2f} CPU-s "
                      f"(CPU ratio {seconds_cpu / cpu:.0f})", flush=True)
            print(row(label, len(elements), len(board.steps), len(cameras), stride, len(board.voxel_centres),
                      wall, cpu, float("nan"), seconds, same), flush=True)


def scaling(sizes: list[tuple[int, int]], strides: list[int]) -> None:
    """Boards of growing sites, each in its own process (time and peak memory)."""
    for n_elements, n_images in sizes:
        for stride in strides:
            wall, cpu, peak, voxels = measure_in_subprocess("boxes", n_elements, n_images, stride)
            print(row("masonry site", n_elements, 57, n_images, stride, voxels, wall, cpu, peak), flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs per paper workload (the median is reported)")
    parser.add_argument("--strides", type=int, nargs="+", default=[1, 3], help="pixel strides to measure")
    parser.add_argument("--no-transcription", action="store_true", help="skip the slow per-step transcription")
    parser.add_argument("--no-paper", action="store_true", help="skip the foundation workloads")
    parser.add_argument("--paper-workloads", nargs="+", choices=("boxes", "ifc"), default=["boxes", "ifc"],
                        help="foundation workloads to run (box meshes, foundation.ifc)")
    parser.add_argument("--sizes", nargs="*", default=["447x4", "447x50", "10000x4", "10000x50", "50000x4", "50000x50"],
                        help="scaling runs as ELEMENTSxIMAGES")
    args = parser.parse_args(argv)
    print(HEADER, flush=True)
    if not args.no_paper:
        paper_workloads(args.repeats, args.strides, not args.no_transcription, args.paper_workloads)
    scaling([tuple(int(part) for part in size.split("x")) for size in args.sizes], args.strides)
    return 0


def site_cameras_ifc(elements: list[PlannedElement], n_images: int) -> list:
    """The 4-camera group around a single model's centre."""
    centre = np.mean([element.centroid for element in elements], axis=0)
    cameras = []
    for index in range(n_images):
        angle = np.pi / 4 + index * np.pi / 2
        eye = centre + np.array([2.5 * np.cos(angle), 2.5 * np.sin(angle), 1.6 - centre[2]])
        cam_from_world = cam_from_world_look_at(eye, centre)
        cameras.append(camera_preset("sim-2048", f"image{index:03d}.png", cam_from_world))
    return cameras


if __name__ == "__main__":
    raise SystemExit(main())
