"""Benchmark of detection at the size of a real building: a two-storey house, and a drone survey tile.

Cases (``--case``):

house
    A generated two-storey house of large wall and slab elements (a 7.5 x 5.4 m footprint, 2.8 m
    storeys, exterior walls 0.3 m and interior walls 0.15 m thick in parts of 2.4-3.6 m, 0.25 m
    slabs; about 1 M voxels at the paper's 1 in voxel), seen by 82 cameras at 640 x 480 (the
    ``test`` preset): 32 outside in two rings 2.5 m from the walls, 4 in each of the 12 rooms
    and 2 on the stairs' landing. The paper's parameters (4 m visibility limit).
drone
    A 20 x 20 m road tile (a 0.3 m pavement in 4 slabs, kerbs, two 2.5 m retaining walls, a
    culvert box) seen from 25 m by 78 cameras at 1024 x 768 (the ``sim-1024`` preset) on a
    nadir grid and an oblique ring, detected with ``max_distance=40``.
foundation
    The paper's masonry foundation (447 box-mesh units in 57 steps, ``bench_detection.py``'s
    workload) seen by its 4 cameras at 1024 x 768 (the ``sim-1024`` preset), the cloud built
    through step 23 as in ``bench_detection.py``.
site
    ``bench_detection.py``'s masonry site of 50,000 units (copies of the foundation) seen by 50
    cameras at 2048 x 1536 (the ``sim-2048`` preset), the cloud built through step 23.

For the house and the drone tile, the as-built cloud is :func:`~workface.core.synthetic.cloud.synthesize_cloud`
of the elements built through the middle step, from the same cameras. Each run is a fresh process (so its peak
memory is its own): it builds the scene, then runs :func:`~workface.core.detection.pipeline.detect_progress`
with a progress callback that closes a stage whenever the pipeline reports the next one, reads
the process's peak resident memory of that stage (``VmHWM``) and resets it. The table gives
medians over ``--repeats`` runs, per stage: voxelisation (surface sampling, voxel grid, the
cloud's cell index), ownership (each voxel's elements), visibility (every image), labels (occupied
voxels) and board (counts, probabilities, traversal). The process then runs the same detection a
second time, warm (numba's compiled kernels already loaded from its cache, as in a batch job or a
Blender session), and times its visibility stage too.

The ray-cast floor is the time Open3D's ``RaycastingScene.cast_rays`` takes to cast one ray
from each image's camera centre to the centre of each voxel within the visibility limit (the
voxel-image pairs the visibility pass has to decide), against the planned meshes, on all cores;
the ratio is the visibility stage's wall time over that floor (the medians' ratio, and each run's own),
for the first detection and the warm one.

Run ``.venv/bin/python bench/bench_house_detect.py [--case house|drone|foundation|site] [--repeats 3]``.
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import bench_detection
import numpy as np

from workface.core.cameras.camera import cam_from_world_look_at, camera_preset
from workface.core.detection.pipeline import DetectionParameters, detect_progress
from workface.core.planned import PlannedElement
from workface.core.synthetic.cloud import CloudOptions, synthesize_cloud
from workface.core.synthetic.shapes import box_mesh

REPO = Path(__file__).resolve().parents[1]
#: Stages in the order the pipeline reports them, keyed by the first words of its progress text.
STAGE_OF_MESSAGE = (("sampling element surfaces", "voxelisation"), ("elements voxelised", "ownership"),
                    ("visibility in image", "visibility"), ("labelling occupied voxels", "labels"),
                    ("counting the board", "board"), ("progress board complete", None))
STAGES = ("voxelisation", "ownership", "visibility", "labels", "board")
#: House footprint (x, y), storey height and the thicknesses of its walls and slabs, metres.
HOUSE_SIZE = (7.5, 5.4)
STOREY_HEIGHT = 2.8
EXTERIOR_WALL = 0.3
INTERIOR_WALL = 0.15
SLAB = 0.25
#: Drone tile: side (m), flying height (m) and the visibility limit used with it.
TILE_SIDE = 20.0
FLYING_HEIGHT = 25.0
DRONE_MAX_DISTANCE = 40.0
#: The paper's foundation: its units and cameras.
FOUNDATION_UNITS = 447
FOUNDATION_IMAGES = 4
#: bench_detection.py's large masonry site: its units and cameras.
SITE_UNITS = 50_000
SITE_IMAGES = 50


def _element(name: str, step: int, low, high, material: str) -> PlannedElement:
    vertices, faces = box_mesh(np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64))
    return PlannedElement(id=name, name=name, material=material, step=step, vertices=vertices, faces=faces)


def house_elements() -> list[PlannedElement]:
    """The two-storey house: per storey a slab, exterior and interior walls in parts, then the roof.

    Each storey's elements are placed in order slab, exterior walls, interior walls, one step
    per element, so the plan has one step per element.
    """
    width, depth = HOUSE_SIZE
    t, s = EXTERIOR_WALL, INTERIOR_WALL
    elements: list[PlannedElement] = []

    def add(name, low, high, material):
        elements.append(_element(name, len(elements) + 1, low, high, material))

    for storey in range(2):
        base = storey * (STOREY_HEIGHT + SLAB)
        add(f"slab-{storey}", (0, 0, base), (width, depth, base + SLAB), "concrete")
        z0, z1 = base + SLAB, base + SLAB + STOREY_HEIGHT
        # Exterior walls in parts of at most 3 m, as walls between openings are modelled.
        for part in range(3):
            x0, x1 = part * width / 3, (part + 1) * width / 3
            add(f"wall-s-{storey}-{part}", (x0, 0, z0), (x1, t, z1), "masonry")
            add(f"wall-n-{storey}-{part}", (x0, depth - t, z0), (x1, depth, z1), "masonry")
        for part in range(2):
            y0, y1 = t + part * (depth - 2 * t) / 2, t + (part + 1) * (depth - 2 * t) / 2
            add(f"wall-w-{storey}-{part}", (0, y0, z0), (t, y1, z1), "masonry")
            add(f"wall-e-{storey}-{part}", (width - t, y0, z0), (width, y1, z1), "masonry")
        # Interior walls: one along x through the middle, two along y: 6 rooms per storey.
        middle_y = depth / 2
        for part in range(2):
            x0, x1 = t + part * (width - 2 * t) / 2, t + (part + 1) * (width - 2 * t) / 2
            add(f"inner-x-{storey}-{part}", (x0, middle_y - s / 2, z0), (x1, middle_y + s / 2, z1), "drywall")
        for number, x in enumerate((width / 3, 2 * width / 3)):
            for part, (y0, y1) in enumerate(((t, middle_y - s / 2), (middle_y + s / 2, depth - t))):
                add(f"inner-y-{storey}-{number}-{part}", (x - s / 2, y0, z0), (x + s / 2, y1, z1), "drywall")
    roof = 2 * (STOREY_HEIGHT + SLAB)
    add("roof", (0, 0, roof), (width, depth, roof + SLAB), "concrete")
    return elements


def house_cameras() -> list:
    """82 cameras at 640 x 480: 32 outside in two rings, 4 per room (12 rooms) and 2 on the landing."""
    width, depth = HOUSE_SIZE
    centre = np.array([width / 2, depth / 2, 0.0])
    cameras = []
    for ring, height in enumerate((1.6, STOREY_HEIGHT + SLAB + 1.9)):
        for index in range(16):
            angle = 2 * np.pi * (index + 0.5 * ring) / 16
            direction = np.array([np.cos(angle), np.sin(angle)])
            # On the rectangle 2.5 m outside the walls, looking at the wall straight ahead.
            scale = min((width / 2 + 2.5) / max(abs(direction[0]), 1e-9),
                        (depth / 2 + 2.5) / max(abs(direction[1]), 1e-9))
            eye = centre + np.array([*(scale * direction), height])
            target = centre + np.array([*(0.2 * scale * direction), height - 0.6])
            cameras.append(camera_preset("test", f"out{len(cameras):03d}.png", cam_from_world_look_at(eye, target)))
    room_width, room_depth = width / 3, depth / 2
    for storey in range(2):
        eye_z = storey * (STOREY_HEIGHT + SLAB) + SLAB + 1.5
        for column in range(3):
            for row in range(2):
                room_centre = np.array([(column + 0.5) * room_width, (row + 0.5) * room_depth, eye_z])
                for view in range(4):
                    angle = 2 * np.pi * view / 4 + 0.3
                    target = room_centre + np.array([np.cos(angle), np.sin(angle), -0.4])
                    cameras.append(camera_preset("test", f"room{len(cameras):03d}.png",
                                                 cam_from_world_look_at(room_centre, target)))
    for view in range(2):
        eye = np.array([width / 2 + 0.6 * (2 * view - 1), depth / 2 - 1.0, STOREY_HEIGHT + SLAB + 0.6])
        target = eye + np.array([0.0, 1.0, 0.8])
        cameras.append(camera_preset("test", f"stair{len(cameras):03d}.png", cam_from_world_look_at(eye, target)))
    return cameras


def drone_tile_elements() -> list[PlannedElement]:
    """The 20 x 20 m tile: 4 pavement slabs, 4 kerbs, 2 retaining walls 2.5 m high and a culvert box."""
    half = TILE_SIDE / 2
    boxes = []
    for part in range(4):
        x0, y0 = (part % 2) * half, (part // 2) * half
        boxes.append((f"pavement-{part}", (x0, y0, 0.0), (x0 + half, y0 + half, 0.3), "asphalt"))
    for part in range(4):
        y = 3.0 if part < 2 else TILE_SIDE - 3.3
        x0 = (part % 2) * half
        boxes.append((f"kerb-{part}", (x0, y, 0.3), (x0 + half, y + 0.3, 0.45), "concrete"))
    boxes.append(("retaining-wall-w", (0.0, 0.0, 0.3), (0.4, TILE_SIDE, 2.8), "concrete"))
    boxes.append(("retaining-wall-e", (TILE_SIDE - 0.4, 0.0, 0.3), (TILE_SIDE, TILE_SIDE, 2.8), "concrete"))
    boxes.append(("culvert", (8.0, 8.0, -1.5), (12.0, 12.0, 0.0), "concrete"))
    # The culvert goes in first, then pavement, kerbs and walls.
    order = [10] + list(range(10))
    return [_element(boxes[index][0], step + 1, *boxes[index][1:]) for step, index in enumerate(order)]


def drone_cameras() -> list:
    """78 cameras 25 m up at 1024 x 768: a 7 x 8 nadir grid and an oblique ring of 22."""
    centre = np.array([TILE_SIDE / 2, TILE_SIDE / 2, 0.0])
    cameras = []
    for column in range(7):
        for row in range(8):
            eye = np.array([-5.0 + column * 5.0, -7.5 + row * 5.0, FLYING_HEIGHT])
            target = np.array([eye[0], eye[1] + 0.01, 0.0])
            cameras.append(camera_preset("sim-1024", f"nadir{len(cameras):03d}.png",
                                         cam_from_world_look_at(eye, target)))
    for index in range(22):
        angle = 2 * np.pi * index / 22
        eye = centre + np.array([18.0 * np.cos(angle), 18.0 * np.sin(angle), FLYING_HEIGHT])
        cameras.append(camera_preset("sim-1024", f"oblique{len(cameras):03d}.png",
                                     cam_from_world_look_at(eye, centre)))
    return cameras


def workload(case: str):
    """Elements, cameras, as-built cloud and parameters of a case."""
    if case in ("foundation", "site"):
        units, images, preset = ((FOUNDATION_UNITS, FOUNDATION_IMAGES, "sim-1024") if case == "foundation"
                                 else (SITE_UNITS, SITE_IMAGES, "sim-2048"))
        elements = bench_detection.masonry_site(units)
        cameras = bench_detection.site_cameras(elements, images, preset)
        cloud = bench_detection.as_built_cloud(elements, bench_detection.BUILT_THROUGH)
        return elements, cameras, cloud, DetectionParameters()
    if case == "house":
        elements, cameras, parameters = house_elements(), house_cameras(), DetectionParameters()
    else:
        elements, cameras = drone_tile_elements(), drone_cameras()
        parameters = DetectionParameters(max_distance=DRONE_MAX_DISTANCE)
    built_through = max(element.step for element in elements) // 2
    cloud = synthesize_cloud(elements, cameras, built_through, CloudOptions(density=2500.0, noise=0.003)).points
    return elements, cameras, cloud, parameters


def peak_resident_gb() -> float:
    """Peak resident memory of this process since the last :func:`reset_peak`, in GB."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024 ** 2
    return float("nan")


def reset_peak() -> None:
    """Start a new peak-memory window (Linux: write 5 to ``clear_refs``)."""
    with open("/proc/self/clear_refs", "w") as clear_refs:
        clear_refs.write("5")


class StageWatch:
    """A progress callback that times the pipeline's stages and records each one's peak memory."""

    def __init__(self):
        self.stage = None
        self.started = 0.0
        self.seconds: dict[str, float] = {}
        self.peak_gb: dict[str, float] = {}

    def __call__(self, fraction: float, message: str) -> None:
        for prefix, stage in STAGE_OF_MESSAGE:
            if message.startswith(prefix) and stage != self.stage:
                self.close()
                self.stage, self.started = stage, time.perf_counter()
                reset_peak()
                if stage is not None:
                    print(f"  {stage}...", file=sys.stderr, flush=True)
                return

    def close(self) -> None:
        """End the stage in progress."""
        if self.stage is not None:
            self.seconds[self.stage] = self.seconds.get(self.stage, 0.0) + time.perf_counter() - self.started
            self.peak_gb[self.stage] = max(self.peak_gb.get(self.stage, 0.0), peak_resident_gb())


def ray_cast_floor(elements, cameras, voxel_centres: np.ndarray, max_distance: float) -> tuple[float, int]:
    """Seconds of Open3D ray casts, one per (voxel within ``max_distance``, image) pair, and the pair count."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    for element in elements:
        scene.add_triangles(o3d.core.Tensor(element.vertices.astype(np.float32)),
                            o3d.core.Tensor(element.faces.astype(np.uint32)))
    seconds, pairs = 0.0, 0
    for camera in cameras:
        offset = voxel_centres - camera.centre_world
        distance = np.linalg.norm(offset, axis=1)
        near = distance <= max_distance
        rays = np.hstack([np.broadcast_to(camera.centre_world, (int(near.sum()), 3)),
                          offset[near] / distance[near, None]]).astype(np.float32)
        tensor = o3d.core.Tensor(rays)
        started = time.perf_counter()
        scene.cast_rays(tensor)
        seconds += time.perf_counter() - started
        pairs += len(rays)
    return seconds, pairs


def run_once(case: str) -> dict:
    """One measured detection of ``case`` in this process (see the module docstring)."""
    elements, cameras, cloud, parameters = workload(case)
    watch = StageWatch()
    reset_peak()
    started = time.perf_counter()
    board = detect_progress(elements, cameras, cloud, parameters, watch)
    wall = time.perf_counter() - started
    watch.close()
    # The same detection again, its compiled kernels loaded, as in a batch job or a Blender session.
    warm = StageWatch()
    detect_progress(elements, cameras, cloud, parameters, warm)
    warm.close()
    floor, pairs = ray_cast_floor(elements, cameras, board.voxel_centres, parameters.max_distance)
    return {"wall": wall, "seconds": watch.seconds, "peak_gb": watch.peak_gb, "floor": floor, "pairs": pairs,
            "cold_visibility": watch.seconds["visibility"], "warm_visibility": warm.seconds["visibility"],
            "voxels": len(board.voxel_centres), "elements": len(elements), "images": len(cameras),
            "steps": len(board.steps), "current_step": board.current_step,
            "board_digest": float(np.nansum(board.probability)) + float(board.voxel_visible_until.sum())}


def run_in_subprocess(case: str) -> dict:
    """:func:`run_once` in a fresh interpreter, so that its peak memory is its own."""
    code = (f"import json, sys; sys.path.insert(0, {str(REPO / 'bench')!r}); import bench_house_detect as b; "
            f"print(json.dumps(b.run_once({case!r})))")
    output = subprocess.run([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, check=True).stdout
    return json.loads(output.splitlines()[-1])


def table(case: str, runs: list[dict]) -> str:
    """The stage table of ``runs`` (medians) and the visibility pass against the ray-cast floor."""
    first = runs[0]
    lines = [f"{case}: {first['elements']} elements, {first['steps']} steps, {first['voxels']:,} voxels, "
             f"{first['images']} images, {len(runs)} runs (medians); current step {first['current_step']}",
             f"{'stage':<14} {'wall s':>8} {'peak RSS GB':>12}"]
    for stage in STAGES:
        seconds = np.median([run["seconds"].get(stage, 0.0) for run in runs])
        peak = np.median([run["peak_gb"].get(stage, float("nan")) for run in runs])
        lines.append(f"{stage:<14} {seconds:>8.2f} {peak:>12.2f}")
    wall = np.median([run["wall"] for run in runs])
    peak = np.median([max(run["peak_gb"].values()) for run in runs])
    lines.append(f"{'total':<14} {wall:>8.2f} {peak:>12.2f}")
    floor = np.median([run["floor"] for run in runs])
    lines.append(f"ray-cast floor {floor:.3f} s for {first['pairs']:,} (voxel, image) pairs within the visibility "
                 f"limit")
    for name, key in (("the process's first detection", "cold_visibility"), ("its second (warm)", "warm_visibility")):
        visibility = np.median([run[key] for run in runs])
        # Each run's own ratio too: its floor is cast in the same process, under the same load.
        ratios = [run[key] / run["floor"] for run in runs]
        lines.append(f"visibility, {name}: {visibility:.3f} s, {1000 * visibility / first['images']:.0f} ms per "
                     f"image; ratio {visibility / floor:.1f} (per run {min(ratios):.1f}-{max(ratios):.1f}, "
                     f"median {np.median(ratios):.1f})")
    if len({run["board_digest"] for run in runs}) != 1:
        lines.append("WARNING: the runs' boards differ")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", choices=("house", "drone", "foundation", "site"), nargs="+", default=["house"],
                        help="workloads to run (default: the house)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per case, each in a fresh process (medians)")
    args = parser.parse_args(argv)
    for case in args.case:
        runs = []
        for repeat in range(args.repeats):
            runs.append(run_in_subprocess(case))
            print(f"{case} run {repeat + 1}/{args.repeats}: {runs[-1]['wall']:.1f} s", file=sys.stderr, flush=True)
        print(table(case, runs), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
