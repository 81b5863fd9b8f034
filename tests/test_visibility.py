"""Footprints, covering and blocked voxels per image (paper §3.4.1)."""

import numpy as np
import pytest
import trimesh
from matplotlib.path import Path
from scipy.spatial import ConvexHull

import workface.core.detection.visibility as visibility
from workface.core.cameras.camera import Camera, cam_from_world_look_at
from workface.core.detection.footprint_raster import (
    EDGE_END,
    EDGE_START,
    SILHOUETTE_EDGES,
    SILHOUETTE_SIZES,
    silhouette_case,
)
from workface.core.detection.visibility import ImageView, NearbyVoxels, shielded_from, visible_until

SIZE = 0.05


def camera(model="PINHOLE", params=(90.0, 90.0, 60.0, 45.0), eye=(0.3, -1.2, 0.6), target=(0.1, 0.1, 0.1)):
    cam_from_world = cam_from_world_look_at(np.array(eye), np.array(target))
    return Camera("i", model, 120, 90, np.array(params), cam_from_world)


def random_boxes(seed, count=40):
    return np.random.default_rng(seed).uniform([-0.3, -0.2, -0.2], [0.4, 0.4, 0.4], (count, 3))


def footprint_sets(pixel, cube, count):
    return [set(pixel[cube == index].tolist()) for index in range(count)]


def projected_corners(view, box):
    """(8, 2) pixels of the corners of the cube of edge SIZE at ``box``, corner = 4x + 2y + z."""
    corners = box + SIZE * np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)])
    return view.camera.project(corners)[0]


def hull_fill(view, box):
    """Row-major ids of the pixels whose centres lie in the convex hull of the cube's projected corners."""
    projected = projected_corners(view, box)
    hull = projected[ConvexHull(projected).vertices]
    centres = np.stack(np.meshgrid(np.arange(view.camera.width) + 0.5, np.arange(view.camera.height) + 0.5),
                       axis=-1).reshape(-1, 2)
    # The sign of matplotlib's radius depends on the outline's orientation: try both ways round.
    inside = (Path(hull).contains_points(centres, radius=1e-9) | Path(hull[::-1]).contains_points(centres, radius=1e-9))
    return set(np.flatnonzero(inside).tolist())


@pytest.mark.parametrize("seed", range(3))
def test_footprint_without_distortion_is_the_convex_hull_fill_of_the_projected_corners(seed):
    view = ImageView.of(camera())
    boxes = random_boxes(seed)
    pixel, cube = view.footprints(boxes, SIZE)
    for index, footprint in enumerate(footprint_sets(pixel, cube, len(boxes))):
        assert footprint == hull_fill(view, boxes[index])


@pytest.mark.parametrize("case", [case for case in range(27) if case != 13])
def test_the_silhouette_for_each_place_of_the_camera_is_the_hull_of_the_projected_corners(case):
    # Per axis the camera is below the cube's slab, within it (off its middle) or above it; case 13 is inside.
    places = np.array([case // 9, case // 3 % 3, case % 3])
    eye = np.where(places == 0, -0.3, np.where(places == 2, 0.35, 0.019))
    box = np.zeros((1, 3))
    view = ImageView.of(Camera("i", "PINHOLE", 120, 90, np.array([90.0, 90.0, 60.0, 45.0]),
                               cam_from_world_look_at(eye, np.full(3, 0.5 * SIZE))))
    assert silhouette_case(eye, box, 0, SIZE) == case
    edges = SILHOUETTE_EDGES[case, :SILHOUETTE_SIZES[case]]
    silhouette = set(EDGE_START[edges].tolist()) | set(EDGE_END[edges].tolist())
    assert silhouette == set(ConvexHull(projected_corners(view, box[0])).vertices.tolist())
    pixel, _ = view.footprints(box, SIZE)
    assert len(pixel) > 0 and set(pixel.tolist()) == hull_fill(view, box[0])


@pytest.mark.parametrize("eye", [(0.0, -0.3, -0.3), (SIZE, 0.35, -0.3), (0.0, SIZE, 0.35), (0.0, 0.0, -0.3)])
def test_a_camera_in_the_plane_of_a_face_sees_the_hull_fill_of_the_projected_corners(eye):
    box = np.zeros((1, 3))
    view = ImageView.of(Camera("i", "PINHOLE", 120, 90, np.array([90.0, 90.0, 60.0, 45.0]),
                               cam_from_world_look_at(np.array(eye), np.full(3, 0.5 * SIZE))))
    pixel, _ = view.footprints(box, SIZE)
    assert len(pixel) > 0 and set(pixel.tolist()) == hull_fill(view, box[0])


@pytest.mark.parametrize("model, params", [("PINHOLE", (90.0, 90.0, 60.0, 45.0)),
                                           ("OPENCV", (90.0, 88.0, 59.5, 45.5, -0.12, 0.03, 0.002, -0.001))])
def test_footprint_is_the_set_of_pixels_whose_ray_meets_the_voxel(model, params):
    view = ImageView.of(camera(model, params))
    boxes = random_boxes(5, count=12)
    pixel, cube = view.footprints(boxes, SIZE)
    centres = np.stack(np.meshgrid(np.arange(120) + 0.5, np.arange(90) + 0.5), axis=-1).reshape(-1, 2)
    rays = view.camera.rays_world(centres)
    for index, footprint in enumerate(footprint_sets(pixel, cube, len(boxes))):
        mesh = trimesh.creation.box(bounds=[boxes[index], boxes[index] + SIZE])
        hits = mesh.ray.intersects_any(np.repeat(view.centre[None], len(rays), axis=0), rays)
        assert footprint == set(np.flatnonzero(hits).tolist())


def test_a_voxel_behind_the_camera_has_no_footprint():
    view = ImageView.of(camera(eye=(0.0, -1.0, 0.0), target=(0.0, 0.0, 0.0)))
    behind = np.array([[0.0, -1.5, 0.0], [-0.025, -1.01, -0.025]])
    assert len(view.footprints(behind, SIZE)[0]) == 0


def test_a_stride_samples_every_other_pixel_of_the_full_footprint():
    boxes = random_boxes(1)
    full, _ = ImageView.of(camera()).footprints(boxes, SIZE)
    strided, _ = ImageView.of(camera(), stride=2).footprints(boxes, SIZE)
    on_lattice = (full % 120 % 2 == 1) & (full // 120 % 2 == 1)
    assert np.array_equal(np.sort(strided), np.sort(full[on_lattice]))


def wall_and_target(wall_birth, target_birth):
    """A 5x5 wall of voxels in front of one voxel, as seen by the camera."""
    wall = np.array([[x, 0.0, z] for x in np.arange(-2, 3) * SIZE for z in np.arange(-2, 3) * SIZE])
    box_min = np.vstack([wall, [[0.0, 0.3, 0.0]]])
    birth = np.array([wall_birth] * len(wall) + [target_birth])
    return box_min, birth


@pytest.mark.parametrize("wall_birth, target_birth, expected", [(0, 0, 0), (0, 1, 1), (2, 0, 2), (1, 1, 1)])
def test_a_voxel_behind_a_wall_is_blocked_from_the_step_the_wall_is_placed(wall_birth, target_birth, expected):
    view = ImageView.of(camera(eye=(0.025, -1.0, 0.025), target=(0.025, 0.3, 0.025)))
    box_min, birth = wall_and_target(wall_birth, target_birth)
    until = visible_until(view, np.zeros(3), box_min, SIZE, birth, 3, 4.0, 0.0)
    assert until[-1] == expected
    assert np.all(until[:-1] == 3)


def test_voxels_beyond_the_distance_threshold_or_too_near_are_blocked_but_still_hide_others():
    view = ImageView.of(camera(eye=(0.025, -1.0, 0.025), target=(0.025, 0.3, 0.025)))
    box_min, birth = wall_and_target(0, 0)
    assert np.all(visible_until(view, np.zeros(3), box_min, SIZE, birth, 3, 1.2, 0.0)[-1:] == 0)
    too_near = visible_until(view, np.zeros(3), box_min, SIZE, birth, 3, 4.0, 1.1)
    assert np.all(too_near == 0)


def traversed_footprints(view, box_min, birth, n_columns):
    """visible_until by its definition: each voxel against the footprints of the nearer ones, one by one."""
    pixel, cube = view.footprints(box_min, SIZE)
    nearest_birth = np.full(view.camera.width * view.camera.height, n_columns)
    until = birth.copy()
    for voxel in np.argsort(np.linalg.norm(box_min + 0.5 * SIZE - view.centre, axis=1), kind="stable"):
        footprint = pixel[cube == voxel]
        if len(footprint):
            until[voxel] = max(birth[voxel], nearest_birth[footprint].max())
            nearest_birth[footprint] = np.minimum(nearest_birth[footprint], birth[voxel])
    return until


@pytest.mark.parametrize("corner", [(0.0, 0.0), (120.0, 0.0), (0.0, 90.0), (120.0, 90.0)])
def test_voxels_across_a_corner_of_the_image_hide_only_the_pixels_of_their_footprints(corner):
    # Grid cubes round an image corner, tilted: some have pixels in their bounding boxes but none in their hulls.
    view = ImageView.of(camera(eye=(0.3, -1.2, 0.6), target=(0.1, 0.1, 0.1)))
    rng = np.random.default_rng(11)
    pixels = np.array(corner) + rng.uniform(-10.0, 10.0, (150, 2))
    points = view.centre + rng.uniform(0.6, 1.6, (150, 1)) * view.camera.rays_world(pixels)
    box_min = np.unique(np.floor(points / SIZE), axis=0) * SIZE
    birth = rng.integers(0, 4, len(box_min))
    until = visible_until(view, np.zeros(3), box_min, SIZE, birth, 4, 4.0, 0.0)
    assert np.array_equal(until, traversed_footprints(view, box_min, birth, 4))
    assert np.sum(until > birth) > 5


def test_culling_voxels_shielded_from_birth_changes_no_label():
    """The shortcut is exact: with it switched off the visible intervals are identical."""
    rng = np.random.default_rng(3)
    cells = np.argwhere(rng.random((10, 10, 10)) < 0.85)
    box_min = cells * SIZE
    birth = rng.integers(0, 6, len(cells))
    view = ImageView.of(camera(eye=(0.9, -0.8, 0.7), target=(0.25, 0.25, 0.25)))
    until = visible_until(view, np.zeros(3), box_min, SIZE, birth, 6, 4.0, 0.0)
    shield = shielded_from(cells, SIZE, np.zeros(3), view.centre, birth, np.ones(len(cells), bool), 6)
    assert np.sum(shield <= birth) > 100  # the shortcut does cull here
    original = visibility.shielded_from
    try:
        visibility.shielded_from = lambda cells, *args: np.full(len(cells), 6)
        unculled = visible_until(view, np.zeros(3), box_min, SIZE, birth, 6, 4.0, 0.0)
    finally:
        visibility.shielded_from = original
    assert np.array_equal(until, unculled)


def test_nearby_voxels_hold_every_voxel_within_the_distance_and_leave_far_chunks_out():
    centres = np.random.default_rng(4).uniform(-10.0, 10.0, (20_000, 3))
    camera_centre = np.array([1.0, -2.0, 0.5])
    near = NearbyVoxels(centres, 0.5).within(camera_centre, 4.0)
    within = np.flatnonzero(np.linalg.norm(centres - camera_centre, axis=1) <= 4.0)
    assert np.all(np.diff(near) > 0)
    assert np.isin(within, near).all()
    assert len(near) < 0.05 * len(centres)
