"""Dense CPU stereo (pose-rectified SGBM + consistency fusion) on simulator renders of cmu_corner.

Measured as the reference probe of a brick wall measures it (``workface.evaluation.dense_quality``): 1-inch
voxels of the placed elements that two cameras see, the fraction of them the dense cloud
occupies, the cloud's median distance to the true element meshes, and the share of occupied
voxels that hold no true surface (or none within a voxel).
"""

import cv2
import numpy as np
import pytest

from workface.core.cameras.camera import Camera, cam_from_world_look_at
from workface.core.io.camera_files import read_cameras
from workface.core.reconstruction.fusion import (
    MIN_EPIPOLAR_TEXTURE,
    MIN_KEPT_TEXTURE,
    fuse_pair_clouds,
    isolated_points,
    voxel_average,
)
from workface.core.reconstruction.rectification import rectify_pair
from workface.core.reconstruction.sgbm import (
    PairCloud,
    disparity_to_world,
    merge_sgbm_modes,
    select_pairs,
    two_pass_sgbm,
)
from workface.evaluation.dense_quality import dense_quality, placed_meshes


@pytest.fixture(scope="session")
def cmu_known_poses(cmu_corner_photos, tmp_path_factory):
    """The dense reconstruction of the cmu_corner renders with their known poses (shared by the tests)."""
    from workface.jobs.reconstruct import run_reconstruction

    return run_reconstruction(cmu_corner_photos, cmu_corner_photos / "cameras.json",
                              work_dir=tmp_path_factory.mktemp("cmu_known_sfm"))


@pytest.fixture(scope="session")
def cmu_dense_quality(cmu_known_poses, cmu_corner_photos, cmu_corner_ifc) -> dict:
    vertices, faces = placed_meshes(cmu_corner_photos, cmu_corner_ifc)
    quality = dense_quality(cmu_known_poses.cloud.points, cmu_corner_photos, cmu_known_poses.cameras,
                            vertices, faces)
    print("dense quality on cmu_corner (known poses):", quality, "pairs:", len(cmu_known_poses.pairs))
    return quality


def test_known_pose_dense_cloud_lies_within_5_mm_of_the_placed_elements(cmu_dense_quality):
    # Measured 1.9 mm.
    assert cmu_dense_quality["median_error"] < 0.005
    # Measured 0.25-0.26: mostly voxels next to true ones, since the blocks' 7.625-inch tops sit 3 mm from a voxel
    # wall and SGBM's depths on the tops run 1-5 mm low, differently per pair.
    assert cmu_dense_quality["false_occupied"] < 0.27
    # Measured 0.000-0.006: occupied voxels with no true surface in them or in any of their 26 neighbours.
    assert cmu_dense_quality["stray_occupied"] < 0.015


def test_known_pose_dense_cloud_covers_most_visible_voxels(cmu_dense_quality):
    # The target is 90 %. Measured 0.913-0.920 on the 640 x 480 test renders; COLMAP's run-to-run differences move
    # it by about a voxel in a hundred.
    assert cmu_dense_quality["coverage"] >= 0.90


def test_known_pose_dense_cloud_covers_the_voxels_three_cameras_see(cmu_dense_quality):
    # Measured 0.958-0.965. Most of the misses are voxels only two cameras see: a wall's end face, 17 pixels per
    # voxel in one view and 5 in the other, which SGBM's fronto-parallel blocks match only in part.
    assert cmu_dense_quality["coverage_seen_by_3"] >= 0.95


def test_dense_cloud_beats_the_sparse_points_on_coverage(cmu_dense_quality, cmu_known_poses, cmu_corner_photos,
                                                         cmu_corner_ifc):
    vertices, faces = placed_meshes(cmu_corner_photos, cmu_corner_ifc)
    sparse = dense_quality(cmu_known_poses.sparse.points, cmu_corner_photos, cmu_known_poses.cameras, vertices, faces)
    assert cmu_dense_quality["coverage"] > sparse["coverage"] + 0.2


def test_dense_cloud_has_colours_and_normals_facing_the_cameras(cmu_known_poses):
    cloud = cmu_known_poses.cloud
    assert cloud.colors is not None and cloud.normals is not None
    assert np.allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-6)
    centre = np.mean([c.centre_world for c in cmu_known_poses.cameras], axis=0)
    facing = np.einsum("ij,ij->i", cloud.normals, centre - cloud.points) > 0
    assert facing.mean() > 0.95
    assert 0.05 < cloud.colors.mean() < 0.95


def test_rectified_pair_puts_a_point_on_the_same_row_in_both_views():
    target = np.array([0.0, 0.0, 1.0])
    cameras = [Camera(f"{i}.png", "PINHOLE", 640, 480, [500, 500, 320, 240],
                      cam_from_world_look_at(np.array([x, -4.0, 1.5]), target)) for i, x in enumerate((-0.6, 0.8))]
    scene = np.random.default_rng(1).uniform([-1, -0.5, 0], [1, 0.5, 2], size=(200, 3))
    pair = rectify_pair(cameras[0], cameras[1], scene)
    rows = []
    for side, camera in (("left", cameras[0]), ("right", cameras[1])):
        rect = (scene - camera.centre_world) @ pair.rect_from_world.T
        K = pair.K_rect(side)
        rows.append(K[1, 1] * rect[:, 1] / rect[:, 2] + K[1, 2])
    np.testing.assert_allclose(rows[0], rows[1], atol=1e-9)
    assert pair.num_disparities % 16 == 0 and 0 < pair.width <= 1280 and 0 < pair.height <= 960
    depth_left = ((scene - cameras[0].centre_world) @ pair.rect_from_world.T)[:, 2]
    disparity = pair.focal * pair.baseline / depth_left + pair.cx_left - pair.cx_right
    np.testing.assert_allclose(pair.depth_rect_from_disparity(disparity), depth_left, rtol=1e-12)
    assert pair.min_disparity <= disparity.min() and disparity.max() <= pair.min_disparity + pair.num_disparities


def test_upsampled_rows_keep_the_disparity_range_and_the_surface_in_place():
    target = np.array([0.0, 0.0, 1.0])
    cameras = [Camera(f"{i}.png", "PINHOLE", 640, 480, [500, 500, 320, 240],
                      cam_from_world_look_at(np.array([x, -4.0, 1.5]), target)) for i, x in enumerate((-0.3, 0.3))]
    scene = np.random.default_rng(1).uniform([-1, -0.5, 0], [1, 0.5, 2], size=(200, 3))
    plain = rectify_pair(cameras[0], cameras[1], scene)
    upsampled = rectify_pair(cameras[0], cameras[1], scene, row_scale=1.5)
    assert (upsampled.width, upsampled.num_disparities) == (plain.width, plain.num_disparities)
    assert abs(upsampled.height - 1.5 * plain.height) <= 1
    # A point lands on one row of both views, and one disparity map gives the same plane either way.
    rows = []
    for side, camera in (("left", cameras[0]), ("right", cameras[1])):
        rect = (scene - camera.centre_world) @ upsampled.rect_from_world.T
        rows.append(upsampled.K_rect(side)[1] @ (rect / rect[:, 2:3]).T)
    np.testing.assert_allclose(rows[0], rows[1], atol=1e-9)
    extents = []
    for pair in (plain, upsampled):
        disparity = np.full((pair.height, pair.width), pair.num_disparities / 2, dtype=np.float32)
        points, _, _ = disparity_to_world(pair, disparity)
        rect = (points - cameras[0].centre_world) @ pair.rect_from_world.T
        extents.append([rect[:, 1].min(), rect[:, 1].max(), len(points)])
    (top, bottom, count), (top_up, bottom_up, count_up) = extents
    pixel = 4.0 / 500  # a pixel's footprint 4 m away
    assert abs(top_up - top) < pixel and abs(bottom_up - bottom) < pixel
    assert 1.4 < count_up / count < 1.6


def test_the_scene_seen_past_a_region_of_interest_widens_its_disparity_search():
    # The ground behind a wall, outside the wall's depth range, must be matched at its own depth,
    # not forced into the wall's; what lies off the canvas must not widen the search.
    target = np.array([0.0, 0.0, 1.0])
    cameras = [Camera(f"{i}.png", "PINHOLE", 640, 480, [500, 500, 320, 240],
                      cam_from_world_look_at(np.array([x, -4.0, 1.5]), target)) for i, x in enumerate((-0.3, 0.3))]
    wall = np.random.default_rng(4).uniform([-1.2, -0.05, 0.2], [1.2, 0.05, 1.8], size=(100, 3))
    behind = np.array([[0.0, 6.0, 1.0]])
    off_canvas = np.array([[0.0, -3.0, 1.0]])

    def disparity(pair, point):
        return pair.focal * pair.baseline / ((point - cameras[0].centre_world) @ pair.rect_from_world[2]) \
            + pair.cx_left - pair.cx_right

    alone = rectify_pair(cameras[0], cameras[1], wall)
    assert disparity(alone, behind[0]) < alone.min_disparity
    with_scene = rectify_pair(cameras[0], cameras[1], wall, scene_points=np.vstack([wall, np.repeat(behind, 20, 0),
                                                                                      np.repeat(off_canvas, 20, 0)]))
    assert with_scene.min_disparity <= disparity(with_scene, behind[0])
    assert disparity(with_scene, off_canvas[0]) > with_scene.min_disparity + with_scene.num_disparities
    # And the canvas reaches past the region, for the fusion to see through what is carried beyond it.
    assert with_scene.height > alone.height


def test_a_disparity_patch_keeps_its_border_pixels():
    target = np.array([0.0, 0.0, 1.0])
    cameras = [Camera(f"{i}.png", "PINHOLE", 640, 480, [500, 500, 320, 240],
                      cam_from_world_look_at(np.array([x, -4.0, 1.5]), target)) for i, x in enumerate((-0.3, 0.3))]
    pair = rectify_pair(cameras[0], cameras[1], np.random.default_rng(2).uniform(-1, 1, size=(100, 3)) + target)
    disparity = np.full((pair.height, pair.width), np.nan, dtype=np.float32)
    row, col = pair.height // 2, pair.width // 2
    disparity[row:row + 10, col:col + 10] = pair.min_disparity + pair.num_disparities / 2
    points, normals, pixels = disparity_to_world(pair, disparity)
    # The outermost pixels of a surface (the back edge of a block's top) are kept, with a normal.
    assert len(points) == 100
    assert np.all(np.isfinite(normals))


def test_a_canvas_matched_in_strips_gets_the_disparities_of_one_pass():
    target = np.array([0.0, 0.0, 1.0])
    cameras = [Camera(f"{i}.png", "PINHOLE", 640, 480, [500, 500, 320, 240],
                      cam_from_world_look_at(np.array([x, -4.0, 1.5]), target)) for i, x in enumerate((-0.3, 0.3))]
    pair = rectify_pair(cameras[0], cameras[1], np.random.default_rng(2).uniform(-1, 1, size=(100, 3)) + target)
    # Bands of rows at three depths, so that a strip put back at the wrong rows shows.
    shifts = pair.num_disparities // 4 + 8 * ((np.arange(pair.height) // 24) % 3)
    texture = cv2.GaussianBlur(np.random.default_rng(3).uniform(0, 255, (pair.height, pair.width + shifts.max())),
                               (0, 0), 1.0)
    left = texture[:, :pair.width].astype(np.uint8)
    # The right view sees the left one's texture ``shift`` pixels further left.
    right = np.stack([row[shift:shift + pair.width] for row, shift in zip(texture, shifts)]).astype(np.uint8)
    whole = two_pass_sgbm(pair, left, right)
    cells = pair.width * pair.num_disparities * (pair.height // 4)
    strips = two_pass_sgbm(pair, left, right, strip_max_cells=cells)
    valid = whole >= 16 * pair.min_disparity
    assert valid.mean() > 0.5
    assert np.mean(np.abs(strips[valid].astype(int) - whole[valid]) < 4) > 0.99


def test_the_two_pass_disparity_replaces_a_lagging_one_but_not_one_carried_nearer():
    # 3-way disparities of 10 px (the last pixel unmatched) against two-pass ones 0.5 px nearer, 1.875 px
    # farther (the 3-way mode's lag on a face seen from above), 1.25 px nearer and 3.75 px farther.
    one_way = np.array([[160, 160, 160, 160, -16]], dtype=np.int16)
    refined = np.array([[168, 130, 180, 100, 160]], dtype=np.int16)
    merged = merge_sgbm_modes(one_way, refined, min_disparity=0)
    np.testing.assert_array_equal(merged[0, :4], [10.5, 8.125, 10.0, 10.0])
    assert np.isnan(merged[0, 4])
    np.testing.assert_array_equal(merge_sgbm_modes(one_way, None, 0)[0, :4], 10.0)


def test_pairs_skip_cameras_looking_apart():
    target = np.zeros(3)
    eyes = [np.array([0.0, -4.0, 1.5]), np.array([0.7, -4.0, 1.5]), np.array([4.0, 0.0, 1.5])]
    cameras = [Camera(f"{i}.png", "PINHOLE", 640, 480, [500, 500, 320, 240], cam_from_world_look_at(e, target))
               for i, e in enumerate(eyes)]
    scene = np.random.default_rng(0).uniform(-0.5, 0.5, size=(300, 3))
    pairs = select_pairs(cameras, scene)
    assert (0, 1) in pairs
    assert (0, 2) not in pairs and (1, 2) not in pairs


def wall_camera(name: str, eye_x: float, eye_y: float) -> Camera:
    """A 640 x 480 camera at (eye_x, eye_y, 1) looking at the wall's centre (0, 0, 1)."""
    return Camera(name, "PINHOLE", 640, 480, [500, 500, 320, 240],
                  cam_from_world_look_at(np.array([eye_x, eye_y, 1.0]), np.array([0.0, 0.0, 1.0])))


def plane_pair_cloud(left_index: int, right_index: int, y: float, x_range: tuple[float, float], normal_y: float,
                     z_range: tuple[float, float] = (0.8, 1.2), spacing: float = 0.01,
                     texture: float = 10.0) -> PairCloud:
    """A pair's points on a grid of the plane at ``y`` (x in ``x_range``, z in ``z_range``)."""
    xs, zs = np.meshgrid(np.arange(*x_range, spacing), np.arange(*z_range, spacing))
    points = np.column_stack([xs.ravel(), np.full(xs.size, y), zs.ravel()])
    normals = np.tile([0.0, normal_y, 0.0], (len(points), 1))
    return PairCloud(left_index, right_index, points, np.full_like(points, 0.5), normals, np.full(len(points), texture))


def test_a_point_no_other_pair_confirms_is_kept_only_where_its_match_was_well_posed():
    cameras = [wall_camera(f"{i}.png", x, -3.0) for i, x in enumerate((-0.3, 0.3, -0.9, 0.9))]
    alone = plane_pair_cloud(0, 1, 0.0, (-0.5, 0.5), -1.0)
    alone = PairCloud(alone.left_index, alone.right_index, alone.points, alone.colors, alone.normals,
                      np.where(alone.points[:, 0] < 0, MIN_EPIPOLAR_TEXTURE + 1.0, MIN_EPIPOLAR_TEXTURE - 1.0))
    # The other pair reconstructed a patch 10 m to the side: it neither confirms nor contradicts.
    elsewhere = plane_pair_cloud(2, 3, 0.0, (10.0, 10.5), -1.0)
    points, _, _ = fuse_pair_clouds([alone, elsewhere], cameras, merge_voxel=1e-4)
    kept = points[points[:, 0] < 5.0]
    assert len(kept) == np.count_nonzero(alone.points[:, 0] < 0)
    assert np.all(kept[:, 0] < 0)


def test_points_where_the_image_is_flat_are_not_kept_even_where_pairs_confirm_them():
    # Over a clear sky SGBM fills in the disparities of the sky's edges, alike in every pair.
    cameras = [wall_camera(f"{i}.png", x, -3.0) for i, x in enumerate((-0.3, 0.3, -0.9, 0.9))]
    clouds = []
    for left, right in ((0, 1), (2, 3)):
        cloud = plane_pair_cloud(left, right, 0.0, (-0.5, 0.5), -1.0)
        clouds.append(PairCloud(left, right, cloud.points, cloud.colors, cloud.normals,
                                np.where(cloud.points[:, 0] < 0, 10.0, 0.5 * MIN_KEPT_TEXTURE)))
    points, _, _ = fuse_pair_clouds(clouds, cameras, merge_voxel=1e-4)
    assert len(points) > 0.9 * np.count_nonzero(clouds[0].points[:, 0] < 0)
    assert np.all(points[:, 0] < 0)


def test_only_cameras_facing_a_surface_can_see_through_it():
    front = [wall_camera(f"{i}.png", x, -3.0) for i, x in enumerate((-0.3, 0.3, -0.9, 0.9))]
    behind = [wall_camera(f"{i}.png", x, 3.0) for i, x in enumerate((-0.9, 0.9), start=2)]
    wall = plane_pair_cloud(0, 1, 0.0, (-0.5, 0.5), -1.0)
    # From behind the wall, its cameras see a surface 1 m in front of it: they look at the wall's back.
    seen_from_behind = plane_pair_cloud(2, 3, -1.0, (-1.5, 1.5), 1.0, (0.5, 1.5), 0.004)
    points, _, _ = fuse_pair_clouds([wall, seen_from_behind], front[:2] + behind, max_violations=0, merge_voxel=1e-4)
    assert np.count_nonzero(np.abs(points[:, 1]) < 1e-9) == len(wall.points)
    # Cameras in front of the wall that look past it at a surface 1 m behind it: the wall was not there.
    seen_past = plane_pair_cloud(2, 3, 1.0, (-1.5, 1.5), -1.0, (0.5, 1.5), 0.004)
    points, _, _ = fuse_pair_clouds([wall, seen_past], front, max_violations=0, merge_voxel=1e-4)
    assert np.count_nonzero(np.abs(points[:, 1]) < 1e-9) == 0


def test_a_point_more_pairs_confirm_than_see_through_it_is_kept_with_known_poses():
    cameras = [wall_camera(f"{i}.png", x, -3.0) for i, x in enumerate((-0.3, 0.3, -0.6, 0.6, -0.9, 0.9,
                                                                         -0.15, 0.15, -0.45, 0.45))]
    walls = [plane_pair_cloud(left, left + 1, 0.0, (-0.2, 0.2), -1.0) for left in (0, 2, 4)]
    # Two pairs look past the wall at a surface 1 m behind it; two others confirm each wall point.
    past = [plane_pair_cloud(left, left + 1, 1.0, (-1.0, 1.0), -1.0, (0.5, 1.5), 0.004) for left in (6, 8)]

    def wall_points(outvoting: bool) -> int:
        points, _, _ = fuse_pair_clouds(walls + past, cameras, outvoting=outvoting, merge_voxel=1e-4)
        # The three pairs' copies of a grid point merge into one, or, where rounding puts a copy across a
        # merge voxel's wall (the grid lies on those walls), into neighbours: count the grid points kept.
        on_wall = points[np.abs(points[:, 1]) < 1e-9]
        return len(np.unique(np.round(on_wall[:, [0, 2]] / 0.01).astype(np.int64), axis=0))

    assert wall_points(outvoting=True) == len(walls[0].points)
    assert wall_points(outvoting=False) == 0


def test_a_progress_callback_that_raises_stops_the_fusion_with_its_error():
    cameras = [wall_camera(f"{i}.png", x, -3.0) for i, x in enumerate((-0.3, 0.3, -0.6, 0.6, -0.9, 0.9))]
    walls = [plane_pair_cloud(left, left + 1, 0.0, (-0.2, 0.2), -1.0) for left in (0, 2, 4)]
    messages = []

    class Cancelled(Exception):
        pass

    def cancel(fraction: float, message: str) -> None:
        messages.append(message)
        if message.startswith("fusion: checked pair"):
            raise Cancelled

    with pytest.raises(Cancelled):
        fuse_pair_clouds(walls, cameras, merge_voxel=1e-4, progress=cancel)
    assert messages[-1] == "fusion: checked pair 1 of 3"


def test_voxel_average_merges_points_of_one_cell():
    points = np.array([[0.001, 0.001, 0.001], [0.003, 0.003, 0.003], [0.011, 0.0, 0.0]])
    merged, colors = voxel_average(points, 0.01, np.array([[0.0, 0, 0], [1.0, 1, 1], [0.5, 0.5, 0.5]]))
    assert len(merged) == 2
    np.testing.assert_allclose(sorted(merged[:, 0]), [0.002, 0.011])
    np.testing.assert_allclose(sorted(colors[:, 0]), [0.5, 0.5])


def test_a_stray_point_is_isolated_but_a_surface_is_not_even_at_its_corners():
    camera = Camera("0.png", "PINHOLE", 640, 480, [500, 500, 320, 240],
                    cam_from_world_look_at(np.array([0.0, -3.0, 0.5]), np.array([0.0, 0.0, 0.5])))
    # A face 3 m away sampled every 3 mm, half a pixel there; a point 5 cm in front of it; a
    # few points 2 cm apart, as a pair's mismatches leave them.
    u, v = np.meshgrid(np.arange(-0.3, 0.3, 0.003), np.arange(0.2, 0.8, 0.003))
    face = np.column_stack([u.ravel(), np.zeros(u.size), v.ravel()])
    stray = np.array([[0.0, -0.05, 0.5]])
    scattered = np.array([[0.6 + 0.02 * i, 0.0, 0.5] for i in range(6)])
    isolated = isolated_points(np.vstack([face, stray, scattered]), [camera])
    assert not isolated[:len(face)].any()
    assert isolated[len(face):].all()
    # The radius is in pixels: through a lens ten times longer the face's samples are 5 pixels apart.
    sharp = Camera("1.png", "PINHOLE", 640, 480, [5000, 5000, 320, 240], camera.cam_from_world)
    assert isolated_points(face, [sharp]).all()


def test_known_cameras_round_trip_through_the_written_sparse_model(cmu_known_poses, tmp_path):
    from workface.jobs.reconstruct import write_reconstruction

    paths = write_reconstruction(cmu_known_poses, tmp_path / "asbuilt.ply")
    cameras = read_cameras(paths["sparse"])
    assert [c.image_name for c in cameras] == [c.image_name for c in cmu_known_poses.cameras]
    for written, given in zip(cameras, cmu_known_poses.cameras):
        np.testing.assert_allclose(written.centre_world, given.centre_world, atol=1e-6)
    assert read_cameras(paths["cameras"])[0].image_name == cameras[0].image_name
