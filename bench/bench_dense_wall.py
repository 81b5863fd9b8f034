"""Benchmark of dense quality on the reference probe's scene: a rendered 42-brick wall, 4 cameras at 1024 x 768.

The wall is a running-bond brick wall of 8 modules and 5 courses (42 units with the half bricks
at its ends), written to IFC by the sample-model writer and rendered by the simulator with the
``group4`` rig facing it, at the paper camera's field of view halved to 1024 x 768, with the
depth and object-index passes. It is reconstructed with its known poses ``--repeats`` times
(pose-rectified SGBM + fusion, ``quality low``) and measured as the reference probe measures it
(``workface.evaluation.dense_quality``: 1-inch voxels of the bricks that two cameras see), over
all of them and over the front face's layer alone. The stereo canvases (their crop and disparity
range) come from the sparse points, as ``workface reconstruct`` sizes them, and from the wall's box,
as ``workface run`` does with the model at hand (the BIM's depth range).

The wall is built twice. With ``open`` joints it is laid as the sample models are, bricks 3/8 in
apart and no mortar, so the cameras see into the joints and those voxels count in the first
figure. With ``flush`` joints each unit is a brick and its share of mortar struck flush with the
face (the unit grown by one joint, laid with none), the continuous face a mortared wall shows.
The table gives the medians beside the sparse points of the same runs (the baseline) and the
probe's published figures; the seconds are the whole reconstruction and its dense stage alone.

Run ``python bench/bench_dense_wall.py [--repeats 3] [--samples 16] [--joints open flush]``.
Other processes on the machine inflate the seconds.
"""

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from workface.sample_models.units import UnitSpec

REPO = Path(__file__).resolve().parents[1]
MODULES, COURSES = 8, 5
#: The reference probe's figures: coverage of the voxels two cameras see, median error (m), false occupied, seconds.
PROBE = {"coverage": 0.99, "median_error": 0.0009, "false_occupied": 0.008, "seconds": 10.0}
MEASURES = ("coverage", "coverage_seen_by_3", "median_error", "false_occupied", "stray_occupied")


def flush_unit(unit: UnitSpec) -> UnitSpec:
    """``unit`` grown by one head and one bed joint and laid with none: brick and flush mortar as one solid."""
    length, width, height = unit.size
    return replace(unit, key=f"{unit.key}-flush", type_name=f"{unit.type_name}, with its mortar struck flush",
                   size=(length + unit.joint, width, height + unit.joint), joint=0.0)


def write_wall(path: Path, joints: str) -> Path:
    """The 42-brick wall with ``open`` or ``flush`` joints as an IFC file, one plan step per course."""
    from workface.sample_models.bond import straight_wall
    from workface.sample_models.ifc_writer import build_model
    from workface.sample_models.units import BRICK, HALF_BRICK

    full, half = (BRICK, HALF_BRICK) if joints == "open" else (flush_unit(BRICK), flush_unit(HALF_BRICK))
    courses = straight_wall(full, half, (0.0, 0.0), "x", MODULES, COURSES)
    units = [replace(unit, step=number + 1) for number, course in enumerate(courses) for unit in course]
    build_model(units, project_name="Workface bench: 42-brick wall", seed=0).write(str(path))
    return path


def render_wall(model: Path, out_dir: Path, samples: int) -> Path:
    """The wall seen by the ``group4`` rig at 1024 x 768 (cached with the test renders)."""
    from workface.addon.simulator.site import render_site
    from workface.core.cameras.camera import Camera
    from workface.core.cameras.rigs import rig_preset
    from workface.ifc_tools.elements import load_elements

    elements = load_elements(model)
    cameras = [Camera(c.image_name, "PINHOLE", c.width // 2, c.height // 2, np.asarray(c.params) / 2,
                      c.cam_from_world) for c in rig_preset("group4", elements.bbox).cameras("sim-2048")]
    cache = REPO / ".pytest_cache" / "d" / "workface-renders"
    cache.mkdir(parents=True, exist_ok=True)
    return render_site(model, COURSES, cameras, out_dir, preset="sim-2048", samples=samples, depth=True,
                       cache_dir=cache, elements=elements)


def measure(photos: Path, model: Path, repeats: int, region: np.ndarray | None) -> tuple[dict, dict]:
    """Median dense and sparse quality (and seconds) over ``repeats`` reconstructions.

    ``region``: the ``(2, 3)`` BIM-frame box that bounds the stereo canvases, or None for the sparse points.
    """
    from workface.evaluation.dense_quality import VOXEL, dense_quality, placed_meshes
    from workface.jobs.reconstruct import quiet_colmap_logging, run_reconstruction

    quiet_colmap_logging()
    vertices, faces = placed_meshes(photos, model)
    # The layer of voxels the front face (y = its minimum) runs through.
    front = np.stack([vertices.min(axis=0) - VOXEL / 2, vertices.max(axis=0) + VOXEL / 2])
    front[1, 1] = vertices[:, 1].min() + VOXEL / 2

    def quality(points: np.ndarray, cameras) -> dict:
        whole = dense_quality(points, photos, cameras, vertices, faces)
        return whole | {"front_coverage": dense_quality(points, photos, cameras, vertices, faces, front)["coverage"]}

    dense, sparse = [], []
    for _ in range(repeats):
        result = run_reconstruction(photos, photos / "cameras.json", "sgbm", "low", region=region)
        seconds = sum(result.timings.values())
        dense.append(quality(result.cloud.points, result.cameras)
                     | {"seconds": seconds, "dense_seconds": result.timings["dense"], "points": len(result.cloud)})
        sparse.append(quality(result.sparse.points, result.cameras)
                      | {"seconds": seconds - result.timings["dense"], "dense_seconds": 0.0,
                         "points": len(result.sparse.points)})
    return ({key: float(np.median([run[key] for run in dense])) for key in dense[0]},
            {key: float(np.median([run[key] for run in sparse])) for key in sparse[0]})


def print_table(joints: str, repeats: int, rows: dict[str, dict]) -> None:
    """``rows``: measures by cloud name, as :func:`measure` gives them."""
    seen = int(next(iter(rows.values()))["n_visible"])
    print(f"42-brick wall, {joints} joints, 4 images at 1024x768, known poses, median of {repeats} runs; "
          f"{seen} voxels seen by two cameras")
    print(f"{'cloud':>24} {'coverage':>9} {'front':>6} {'seen by 3':>9} {'median mm':>9} {'false occ.':>10} "
          f"{'stray':>7} {'points':>9} {'seconds':>8} {'dense s':>8}")
    for name, row in rows.items():
        print(f"{name:>24} {row['coverage']:>9.3f} {row['front_coverage']:>6.3f} {row['coverage_seen_by_3']:>9.3f} "
              f"{row['median_error'] * 1000:>9.2f} {row['false_occupied']:>10.3f} {row['stray_occupied']:>7.3f} "
              f"{int(row['points']):>9d} {row['seconds']:>8.1f} {row['dense_seconds']:>8.1f}")
    print(f"{'reference probe':>24} {PROBE['coverage']:>9.3f} {'':>6} {'':>9} {PROBE['median_error'] * 1000:>9.2f} "
          f"{PROBE['false_occupied']:>10.3f} {'':>7} {'':>9} {'':>8} {PROBE['seconds']:>8.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="reconstructions (medians reported)")
    parser.add_argument("--samples", type=int, default=16, help="Cycles samples for the renders")
    parser.add_argument("--joints", nargs="+", choices=("open", "flush"), default=["open", "flush"],
                        help="the wall variants to build")
    args = parser.parse_args()
    from workface.jobs.run import model_box

    for joints in args.joints:
        with tempfile.TemporaryDirectory(prefix="bench-dense-wall-") as temporary:
            model = write_wall(Path(temporary) / "brick_wall.ifc", joints)
            photos = render_wall(model, Path(temporary) / "photos", args.samples)
            dense, sparse = measure(photos, model, args.repeats, None)
            boxed, _ = measure(photos, model, args.repeats, model_box(model))
        print_table(joints, args.repeats, {"dense, sparse canvases": dense, "dense, model-box canvases": boxed,
                                           "sparse (SfM)": sparse})


if __name__ == "__main__":
    main()
