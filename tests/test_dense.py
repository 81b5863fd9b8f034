"""Dense CPU stereo (pose-rectified SGBM + consistency fusion) on simulator renders of cmu_corner.

Measured the way the issue's probe measured it: 1-inch voxels of the placed elements that two
cameras see (from the renders' depth and object-index passes), the fraction of them the dense
cloud occupies, the cloud's median distance to the true element meshes, and the share of
occupied voxels that hold no true surface.
"""

from pathlib import Path

import numpy as np
import pytest

from workface.core.alignment import mesh_distances
from workface.core.camera import Camera, cam_from_world_look_at
from workface.core.camera_io import read_cameras
from workface.core.dense_sgbm import disparity_to_world, select_pairs
from workface.core.depth_fusion import voxel_average
from workface.core.rectification import rectify_pair
from workface.core.voxel_grid import pack_cells

VOXEL = 0.0254
#: A voxel counts as seen by a camera when at least this many of its pixels land in it.
MIN_PIXELS_PER_VOXEL = 3


@pytest.fixture(scope="session")
def cmu_known_poses(cmu_corner_photos, tmp_path_factory):
    """The dense reconstruction of the cmu_corner renders with their known poses (shared by the tests)."""
    from workface.jobs.reconstruct import run_reconstruction

    return run_reconstruction(cmu_corner_photos, cmu_corner_photos / "cameras.json",
                              work_dir=tmp_path_factory.mktemp("cmu_known_sfm"))


def placed_meshes(photos: Path, model_path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of the elements the renders show, in the BIM frame."""
    from workface.ifc_tools.elements import load_elements

    from workface.addon.simulator.truth import read_truth

    truth = read_truth(photos)
    shown = {o["global_id"] for o in truth["objects"].values() if o["kind"] == "element"}
    elements = [e for e in load_elements(model_path) if e.global_id in shown and e.has_geometry]
    offsets = np.cumsum([0] + [len(e.vertices) for e in elements])[:-1]
    return (np.concatenate([e.vertices for e in elements]),
            np.concatenate([e.faces + o for e, o in zip(elements, offsets)]))


def true_surface_points(photos: Path, camera: Camera, elements_only: bool) -> np.ndarray:
    """World points of the render's depth pass: all pixels, or only the placed elements' pixels."""
    from workface.addon.simulator.truth import read_depth, read_mask, read_truth

    truth = read_truth(photos)
    depth = read_depth(photos, camera.image_name)
    index = read_mask(photos, camera.image_name)
    keep = np.isfinite(depth) & (depth > 0) & (depth < 1e4)
    if elements_only:
        elements = [int(k) for k, o in truth["objects"].items() if o["kind"] == "element"]
        keep &= np.isin(index, elements)
    rows, cols = np.nonzero(keep)
    rays = camera.rays_world(np.column_stack([cols + 0.5, rows + 0.5]))
    along_axis = rays @ camera.viewing_direction_world
    return camera.center_world + rays * (depth[rows, cols] / along_axis)[:, None]


def voxel_keys(points: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """``(n,) int64`` keys of the 1-inch voxels holding ``(n, 3)`` points."""
    return pack_cells(np.floor((points - origin) / VOXEL).astype(np.int64))


def dense_quality(points: np.ndarray, photos: Path, cameras: list[Camera], vertices: np.ndarray,
                  faces: np.ndarray) -> dict:
    """Coverage of the placed elements' visible voxels, median error (m) and false occupied share.

    ``coverage_seen_by_3`` is the coverage of the voxels that at least three cameras see: there
    a pair's points can be confirmed by another pair; where only two cameras see, they cannot.
    """
    box = np.stack([vertices.min(axis=0) - VOXEL, vertices.max(axis=0) + VOXEL])
    # Half a voxel off the element corners: block faces sit on whole inches, not on voxel walls.
    origin = vertices.min(axis=0) - 0.5 * VOXEL
    seen_by = []
    for camera in cameras:
        keys, pixels = np.unique(voxel_keys(true_surface_points(photos, camera, True), origin), return_counts=True)
        seen_by.append(keys[pixels >= MIN_PIXELS_PER_VOXEL])
    keys, cameras_seeing = np.unique(np.concatenate(seen_by), return_counts=True)
    visible = keys[cameras_seeing >= 2]
    seen_by_3 = keys[cameras_seeing >= 3]
    inside = np.all((points >= box[0]) & (points <= box[1]), axis=1)
    occupied = np.unique(voxel_keys(points[inside], origin))
    surface = np.unique(np.concatenate([voxel_keys(true_surface_points(photos, c, False), origin) for c in cameras]))
    return {
        "coverage": len(np.intersect1d(visible, occupied)) / len(visible),
        "coverage_seen_by_3": len(np.intersect1d(seen_by_3, occupied)) / len(seen_by_3),
        "median_error": float(np.median(mesh_distances(points[inside], vertices, faces))),
        "false_occupied": len(np.setdiff1d(occupied, surface)) / len(occupied),
        "n_visible": len(visible),
    }


@pytest.fixture(scope="session")
def cmu_dense_quality(cmu_known_poses, cmu_corner_photos, cmu_corner_ifc) -> dict:
    vertices, faces = placed_meshes(cmu_corner_photos, cmu_corner_ifc)
    quality = dense_quality(cmu_known_poses.cloud.points, cmu_corner_photos, cmu_known_poses.cameras,
                            vertices, faces)
    print("dense quality on cmu_corner (known poses):", quality, "pairs:", len(cmu_known_poses.pairs))
    return quality


def test_known_pose_dense_cloud_lies_within_5_mm_of_the_placed_elements(cmu_dense_quality):
    # Measured 2.3 mm.
    assert cmu_dense_quality["median_error"] < 0.005
    # Measured 0.19-0.21 (mostly voxels next to true ones: the blocks' 7.625-inch tops sit 3 mm from a voxel
    # wall, and SGBM's depths on the tops run 1-5 mm low, differently per pair).
    assert cmu_dense_quality["false_occupied"] < 0.25


def test_known_pose_dense_cloud_covers_most_visible_voxels(cmu_dense_quality):
    # Measured 0.86-0.87 on the 640 x 480 test renders (0.82 before border pixels were kept and the depth
    # tolerance went from 0.4 % to 2 %); the unfused pair clouds together reach 0.94.
    assert cmu_dense_quality["coverage"] >= 0.84


def test_known_pose_dense_cloud_covers_the_voxels_three_cameras_see(cmu_dense_quality):
    # Measured 0.94. Most of the misses are voxels only two cameras see (0.38 of them are covered):
    # a wall's end face, 17 pixels per voxel in one view and 5 in the other, which SGBM's
    # fronto-parallel blocks do not match, and which no second pair can confirm.
    assert cmu_dense_quality["coverage_seen_by_3"] >= 0.92


@pytest.mark.xfail(strict=True, reason="issue 7 asks >= 90 % coverage; the fusion reaches 0.87 on the 640 x 480 "
                                       "cmu_corner renders. Keeping the points only their own pair can see gives "
                                       "0.91 but lets phantom points make unbuilt units look built (see the README)")
def test_known_pose_dense_cloud_covers_90_percent_of_visible_voxels(cmu_dense_quality):
    assert cmu_dense_quality["coverage"] >= 0.90


def test_dense_cloud_beats_the_sparse_points_on_coverage(cmu_dense_quality, cmu_known_poses, cmu_corner_photos,
                                                         cmu_corner_ifc):
    vertices, faces = placed_meshes(cmu_corner_photos, cmu_corner_ifc)
    sparse = dense_quality(cmu_known_poses.sparse.points, cmu_corner_photos, cmu_known_poses.cameras, vertices, faces)
    assert cmu_dense_quality["coverage"] > sparse["coverage"] + 0.2


def test_dense_cloud_has_colours_and_normals_facing_the_cameras(cmu_known_poses):
    cloud = cmu_known_poses.cloud
    assert cloud.colors is not None and cloud.normals is not None
    assert np.allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-6)
    centre = np.mean([c.center_world for c in cmu_known_poses.cameras], axis=0)
    facing = np.einsum("ij,ij->i", cloud.normals, centre - cloud.points) > 0
    assert facing.mean() > 0.95
    assert 0.05 < cloud.colors.mean() < 0.95


def test_rectified_pair_puts_a_point_on_the_same_row_in_both_views():
    target = np.array([0.0, 0.0, 1.0])
    cameras = [Camera(f"{i}.png", "PINHOLE", 640, 480, [500, 500, 320, 240],
                      *cam_from_world_look_at(np.array([x, -4.0, 1.5]), target)) for i, x in enumerate((-0.6, 0.8))]
    scene = np.random.default_rng(1).uniform([-1, -0.5, 0], [1, 0.5, 2], size=(200, 3))
    pair = rectify_pair(cameras[0], cameras[1], scene)
    rows = []
    for side, camera in (("left", cameras[0]), ("right", cameras[1])):
        rect = (scene - camera.center_world) @ pair.rect_from_world.T
        K = pair.K_rect(side)
        rows.append(K[1, 1] * rect[:, 1] / rect[:, 2] + K[1, 2])
    np.testing.assert_allclose(rows[0], rows[1], atol=1e-9)
    assert pair.num_disparities % 16 == 0 and 0 < pair.width <= 1280 and 0 < pair.height <= 960
    depth_left = ((scene - cameras[0].center_world) @ pair.rect_from_world.T)[:, 2]
    disparity = pair.focal * pair.baseline / depth_left + pair.cx_left - pair.cx_right
    np.testing.assert_allclose(pair.depth_rect_from_disparity(disparity), depth_left, rtol=1e-12)
    assert pair.min_disparity <= disparity.min() and disparity.max() <= pair.min_disparity + pair.num_disparities


def test_a_disparity_patch_keeps_its_border_pixels():
    target = np.array([0.0, 0.0, 1.0])
    cameras = [Camera(f"{i}.png", "PINHOLE", 640, 480, [500, 500, 320, 240],
                      *cam_from_world_look_at(np.array([x, -4.0, 1.5]), target)) for i, x in enumerate((-0.3, 0.3))]
    pair = rectify_pair(cameras[0], cameras[1], np.random.default_rng(2).uniform(-1, 1, size=(100, 3)) + target)
    disparity = np.full((pair.height, pair.width), np.nan, dtype=np.float32)
    row, col = pair.height // 2, pair.width // 2
    disparity[row:row + 10, col:col + 10] = pair.min_disparity + pair.num_disparities / 2
    points, normals, pixels = disparity_to_world(pair, disparity)
    # The outermost pixels of a surface (the back edge of a block's top) are kept, with a normal.
    assert len(points) == 100
    assert np.all(np.isfinite(normals))


def test_pairs_skip_cameras_looking_apart():
    target = np.zeros(3)
    eyes = [np.array([0.0, -4.0, 1.5]), np.array([0.7, -4.0, 1.5]), np.array([4.0, 0.0, 1.5])]
    cameras = [Camera(f"{i}.png", "PINHOLE", 640, 480, [500, 500, 320, 240], *cam_from_world_look_at(e, target))
               for i, e in enumerate(eyes)]
    scene = np.random.default_rng(0).uniform(-0.5, 0.5, size=(300, 3))
    pairs = select_pairs(cameras, scene)
    assert (0, 1) in pairs
    assert (0, 2) not in pairs and (1, 2) not in pairs


def test_voxel_average_merges_points_of_one_cell():
    points = np.array([[0.001, 0.001, 0.001], [0.003, 0.003, 0.003], [0.011, 0.0, 0.0]])
    merged, colors = voxel_average(points, 0.01, np.array([[0.0, 0, 0], [1.0, 1, 1], [0.5, 0.5, 0.5]]))
    assert len(merged) == 2
    np.testing.assert_allclose(sorted(merged[:, 0]), [0.002, 0.011])
    np.testing.assert_allclose(sorted(colors[:, 0]), [0.5, 0.5])


def test_known_cameras_round_trip_through_the_written_sparse_model(cmu_known_poses, tmp_path):
    from workface.jobs.reconstruct import write_reconstruction

    paths = write_reconstruction(cmu_known_poses, tmp_path / "asbuilt.ply")
    cameras = read_cameras(paths["sparse"])
    assert [c.image_name for c in cameras] == [c.image_name for c in cmu_known_poses.cameras]
    for written, given in zip(cameras, cmu_known_poses.cameras):
        np.testing.assert_allclose(written.center_world, given.center_world, atol=1e-6)
    assert read_cameras(paths["cameras"])[0].image_name == cameras[0].image_name


def wall_depth_frames(noise_at_2m: float, count: int, seed: int = 0):
    """Depth frames of the wall plane y = 0 from ``count`` posed 160 x 120 cameras, with depth-squared noise."""
    from workface.core.rgbd import RgbdFrame

    rng = np.random.default_rng(seed)
    frames = []
    for index in range(count):
        eye = np.array([-0.6 + 1.2 * index / max(count - 1, 1), -2.0, 1.0])
        camera = Camera(f"d{index}.png", "PINHOLE", 160, 120, [120, 120, 80, 60],
                        *cam_from_world_look_at(eye, np.array([0.0, 0.0, 1.0])))
        rows, cols = np.mgrid[0:120, 0:160]
        rays = camera.rays_world(np.column_stack([cols.ravel() + 0.5, rows.ravel() + 0.5]))
        distance = -eye[1] / rays[:, 1]
        depth = distance * (rays @ camera.viewing_direction_world)
        depth = depth + rng.normal(0, noise_at_2m * (depth / 2.0) ** 2)
        frames.append(RgbdFrame(camera, depth.reshape(120, 160)))
    return frames


def phantom_share(points: np.ndarray) -> float:
    """Share of occupied 1-inch voxels off the wall's own layer (the wall y = 0 is mid-layer)."""
    near = points[np.abs(points[:, 0]) < 0.5]
    cells = np.unique(np.floor((near + [0.0, 0.5 * VOXEL, 0.0]) / VOXEL).astype(np.int64), axis=0)
    return float(np.mean(cells[:, 1] != 0))


def test_rgbd_fusion_filters_the_phantom_voxels_of_depth_noise():
    from workface.core.rgbd import fuse_rgbd_frames, frame_points

    frames = wall_depth_frames(noise_at_2m=0.012, count=5)
    raw = np.concatenate([frame_points(frame)[0] for frame in frames])
    fused, _ = fuse_rgbd_frames(frames, min_agreeing=2)
    print(f"phantom voxels: raw {phantom_share(raw):.3f}, fused {phantom_share(fused):.3f}")
    assert phantom_share(raw) > 0.15
    assert phantom_share(fused) < 0.5 * phantom_share(raw)
    assert len(fused) > 0.5 * len(raw)
