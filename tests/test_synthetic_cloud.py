"""Synthetic as-built clouds: visible surfaces of the placed elements only, degraded like a reconstruction."""

import numpy as np
import pytest

from workface.core.cameras.camera import cam_from_world_look_at, camera_preset
from workface.core.planned import PlannedElement
from workface.core.synthetic.cloud import GROUND, OCCLUDER, OUTLIER, CloudOptions, hole_mask, synthesize_cloud
from workface.core.synthetic.shapes import box_mesh
from workface.errors import WorkfaceError


def box_element(element_id: str, step: int, box) -> PlannedElement:
    vertices, faces = box_mesh(*box)
    return PlannedElement(id=element_id, name=element_id, material="CMU", step=step, vertices=vertices, faces=faces)


# Two 1 m x 0.2 m x 0.5 m blocks side by side (steps 1 and 2), a third stacked on the first (step 3)
# and a fourth hidden behind the first as seen from the front camera (step 1).
FRONT = box_element("front", 1, [[0, 0, 0], [1, 0.2, 0.5]])
SIDE = box_element("side", 2, [[1.1, 0, 0], [2.1, 0.2, 0.5]])
TOP = box_element("top", 3, [[0, 0, 0.5], [1, 0.2, 1.0]])
HIDDEN = box_element("hidden", 1, [[0.3, 0.4, 0], [0.7, 0.5, 0.3]])
PLAN = [FRONT, SIDE, TOP, HIDDEN]
NO_DEGRADATION = CloudOptions(noise=0.0, ground=False)


def camera(eye, target, name="cam"):
    cam_from_world = cam_from_world_look_at(np.array(eye, float), np.array(target, float))
    return camera_preset("test", name, cam_from_world)


FRONT_CAMERA = camera([0.5, -2.0, 0.25], [0.5, 0.0, 0.25], "front.png")
RIG = [FRONT_CAMERA, camera([3.5, -2.0, 1.5], [1.0, 0.1, 0.4], "right.png"),
       camera([-2.0, -2.0, 1.5], [1.0, 0.1, 0.4], "left.png")]


def distance_to_box(points, element):
    """Distance of ``(n, 3)`` points to the surface of a box element."""
    lower, upper = element.bbox
    outside = np.maximum(np.maximum(lower - points, points - upper), 0.0)
    inside = np.minimum(points - lower, upper - points).min(axis=1)
    return np.where(np.any(outside > 0, axis=1), np.linalg.norm(outside, axis=1), inside)


def test_points_lie_on_the_placed_elements_surfaces():
    cloud = synthesize_cloud(PLAN, RIG, 2, NO_DEGRADATION)
    for index, element in enumerate(PLAN):
        on_element = cloud.points[cloud.source == index]
        if len(on_element):
            assert distance_to_box(on_element, element).max() < 1e-5
    assert set(np.unique(cloud.source)) <= {0, 1, 3}


def test_elements_of_later_steps_produce_no_points():
    cloud = synthesize_cloud(PLAN, RIG, 1, NO_DEGRADATION)
    assert not np.any(cloud.source == PLAN.index(SIDE)) and not np.any(cloud.source == PLAN.index(TOP))
    assert np.any(cloud.source == PLAN.index(FRONT))


def test_only_surfaces_a_camera_sees_produce_points():
    cloud = synthesize_cloud(PLAN, [FRONT_CAMERA], 1, NO_DEGRADATION)
    # The front camera sees the front face of FRONT (y = 0) and nothing of HIDDEN behind it.
    assert not np.any(cloud.source == PLAN.index(HIDDEN))
    front_points = cloud.points[cloud.source == PLAN.index(FRONT)]
    assert np.abs(front_points[:, 1]).max() < 1e-5


def test_a_camera_density_is_met_at_the_median_depth():
    cloud = synthesize_cloud([FRONT], [FRONT_CAMERA], 1, CloudOptions(density=2500, noise=0.0, ground=False))
    # The whole 1 m x 0.5 m front face is in view, 2 m away.
    assert 0.8 * 2500 * 0.5 < len(cloud.points) < 1.25 * 2500 * 0.5


def test_nothing_built_gives_only_the_ground():
    cloud = synthesize_cloud(PLAN, RIG, 0, CloudOptions(noise=0.0))
    assert len(cloud.points) > 0 and np.all(cloud.source == GROUND)
    assert np.allclose(cloud.points[:, 2], 0.0, atol=1e-5)


def test_noise_has_the_requested_standard_deviation():
    cloud = synthesize_cloud([FRONT], [FRONT_CAMERA], 1, CloudOptions(noise=0.004, ground=False, seed=1))
    # Every point comes from the plane y = 0, so y is pure noise.
    assert cloud.points[:, 1].std() == pytest.approx(0.004, rel=0.1)


def test_outliers_are_the_requested_fraction_of_the_cloud():
    cloud = synthesize_cloud(PLAN, RIG, 3, CloudOptions(outliers=0.1, ground=False))
    assert np.mean(cloud.source == OUTLIER) == pytest.approx(0.1, abs=0.005)


def test_holes_remove_the_requested_fraction_in_round_patches():
    rng = np.random.default_rng(0)
    grid = np.stack(np.meshgrid(np.arange(0, 2, 0.01), np.arange(0, 2, 0.01)), axis=-1).reshape(-1, 2)
    points = np.column_stack([grid, np.zeros(len(grid))])
    removed = hole_mask(points, 0.2, 0.1, rng)
    assert 0.2 <= removed.mean() < 0.3
    # Patches, not scattered points: most removed points have removed neighbours 1 cm away.
    removed_grid = removed.reshape(200, 200)
    neighbours = removed_grid[1:-1, 1:-1] & removed_grid[2:, 1:-1] & removed_grid[:-2, 1:-1]
    assert neighbours.sum() > 0.8 * removed_grid[1:-1, 1:-1].sum()


def test_occluders_stand_clear_of_the_elements_and_hide_part_of_them():
    plain = synthesize_cloud(PLAN, RIG, 3, CloudOptions(noise=0.0, ground=False, seed=4))
    occluded = synthesize_cloud(PLAN, RIG, 3, CloudOptions(noise=0.0, ground=False, occluders=4, seed=4))
    assert len(occluded.occluders) == 4
    assert np.any(occluded.source == OCCLUDER)
    assert np.sum(occluded.source >= 0) < np.sum(plain.source >= 0)
    for occluder in occluded.occluders:
        for element in PLAN:
            lower, upper = element.bbox
            overlap = np.all(occluder.box[0, :2] < upper[:2]) and np.all(occluder.box[1, :2] > lower[:2])
            assert not overlap


def test_the_same_seed_gives_the_same_cloud_and_another_seed_another():
    options = CloudOptions(outliers=0.05, holes=0.1, occluders=2, seed=7)
    first = synthesize_cloud(PLAN, RIG, 3, options)
    again = synthesize_cloud(PLAN, RIG, 3, options)
    other = synthesize_cloud(PLAN, RIG, 3, CloudOptions(outliers=0.05, holes=0.1, occluders=2, seed=8))
    np.testing.assert_array_equal(first.points, again.points)
    assert first.points.shape != other.points.shape or not np.array_equal(first.points, other.points)


def test_colours_follow_the_source():
    cloud = synthesize_cloud(PLAN, RIG, 3, CloudOptions(noise=0.0))
    assert cloud.colors.shape == cloud.points.shape
    assert np.all((cloud.colors >= 0) & (cloud.colors <= 1))
    same_material = cloud.colors[cloud.source >= 0]
    assert np.allclose(same_material, same_material[0])
    assert not np.allclose(cloud.colors[cloud.source == GROUND][0], same_material[0])


@pytest.mark.parametrize("options, match", [
    (dict(outliers=1.0), "outliers"), (dict(holes=-0.1), "holes"), (dict(noise=-1.0), "noise"),
    (dict(occluders=-1), "occluders"), (dict(density=0.0), "density")])
def test_bad_options_are_refused(options, match):
    with pytest.raises(WorkfaceError, match=match):
        CloudOptions(**options)


def test_an_empty_plan_no_cameras_or_a_negative_step_are_refused():
    with pytest.raises(WorkfaceError, match="no elements"):
        synthesize_cloud([], RIG, 1)
    with pytest.raises(WorkfaceError, match="no cameras"):
        synthesize_cloud(PLAN, [], 1)
    with pytest.raises(WorkfaceError, match="built-through"):
        synthesize_cloud(PLAN, RIG, -1)
