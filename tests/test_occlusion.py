"""Unplanned occluders are found in the as-built cloud, and detection looks past them."""

import numpy as np
import pytest

from workface.core.cameras.camera import cam_from_world_look_at, camera_preset
from workface.core.detection.occlusion import (
    PlannedSurface,
    covered_pixel_ids,
    sampled_shape,
    unplanned_occlusion_masks,
    views_seeing,
)
from workface.core.detection.pipeline import DetectionParameters, detect_progress, voxelize_elements
from workface.core.detection.visibility import ImageView, visible_until
from workface.core.planned import PlannedElement
from workface.core.synthetic.cloud import OCCLUDER, CloudOptions, synthesize_cloud
from workface.core.synthetic.shapes import box_mesh
from workface.errors import WorkfaceError
from workface.evaluation.capture import case_cameras
from workface.evaluation.grid import EvaluationCase
from workface.ifc_tools.elements import load_elements
from workface.jobs.detect import planned_elements

VOXEL = 0.0254
#: Step 23 of the foundation plan: the brick course on face F4 (x = 0 .. 0.09 m) where the paper failed.
STEP = 23


def stand_part(name, low, high):
    """A part of a spotlight stand, as an element 'placed' at step 0 so the cloud synthesizer builds it."""
    vertices, faces = box_mesh(low, high)
    return PlannedElement(id=name, name=name, material="steel", step=0, vertices=vertices, faces=faces)


#: A spotlight on its leg just in front of step 23's bricks (the paper's Figure 5b), hiding part of the course.
SPOTLIGHT = [stand_part("leg", (-0.20, 0.70, 0.0), (-0.15, 0.75, 1.0)),
             stand_part("lamp", (-0.35, 0.45, 1.0), (-0.10, 0.95, 1.25))]


@pytest.fixture(scope="module")
def plan(sample_dir):
    return planned_elements(load_elements(sample_dir / "foundation.ifc"))


@pytest.fixture(scope="module")
def cameras(plan):
    case = EvaluationCase("sim. occluded", "foundation", STEP, occluders=1, seed=STEP, preset="test")
    return case_cameras(case, plan)


def test_occluder_in_front_of_the_work_face_is_masked(plan, cameras):
    cloud = synthesize_cloud(plan, cameras, STEP, CloudOptions(occluders=1, seed=STEP, outliers=0.01))
    masks = unplanned_occlusion_masks(plan, cameras, cloud.points, VOXEL)
    assert [mask.shape for mask in masks] == [(camera.height, camera.width) for camera in cameras]
    surface = PlannedSurface(plan)
    occluder = cloud.points[cloud.source == OCCLUDER]
    corners = box_mesh(*cloud.occluders[0].box)[0]
    masked_images = 0
    for camera, mask in zip(cameras, masks):
        pixels, depth = camera.project(occluder)
        seen = (depth > 0) & camera.in_image(pixels)
        offset = occluder[seen] - camera.centre_world
        reach = np.linalg.norm(offset, axis=1)
        plan_reach = surface.first_hit(camera.centre_world, offset / reach[:, None])
        before_plan = np.isfinite(plan_reach) & (reach < plan_reach - 2 * VOXEL)
        column, row = pixels[seen][before_plan].astype(np.int64).T
        # The occluder's points in front of the plan are masked ...
        assert np.all(mask[row, column])
        # ... and the mask stays on the occluder's silhouette (its box's projection, grown by the discs
        # and the few outliers that touch the occluder).
        low, high = camera.project(corners)[0].min(axis=0) - 25, camera.project(corners)[0].max(axis=0) + 25
        rows, columns = np.nonzero(mask)
        outside = (columns < low[0]) | (columns > high[0]) | (rows < low[1]) | (rows > high[1])
        assert outside.sum() <= 0.01 * max(len(rows), 1)
        masked_images += bool(len(row))
    assert masked_images >= 2


def test_unoccluded_scene_has_an_empty_mask(plan, cameras):
    cloud = synthesize_cloud(plan, cameras, STEP, CloudOptions(noise=0.002, outliers=0.01, seed=1))
    masks = unplanned_occlusion_masks(plan, cameras, cloud.points, VOXEL)
    assert sum(int(mask.sum()) for mask in masks) == 0


def test_masks_follow_the_pixel_stride_of_the_visibility_pass(plan, cameras):
    cloud = synthesize_cloud(plan, cameras, STEP, CloudOptions(occluders=1, seed=STEP))
    full = unplanned_occlusion_masks(plan, cameras[:1], cloud.points, VOXEL)[0]
    strided = unplanned_occlusion_masks(plan, cameras[:1], cloud.points, VOXEL, pixel_stride=3)[0]
    assert strided.shape == sampled_shape(cameras[0], 3) == (160, 213)
    # Sampled pixel (r, c) is full-image pixel (3r + 1, 3c + 1): both masks agree there but for the discs' rounding.
    assert np.mean(full[1::3, 1::3] == strided) > 0.99
    ids = covered_pixel_ids(strided, cameras[0], 3)
    assert np.array_equal(np.sort(ids), np.flatnonzero(_upsampled(strided, cameras[0], 3)))


def _upsampled(mask, camera, stride):
    image = np.zeros((camera.height, camera.width), dtype=bool)
    image[stride // 2::stride, stride // 2::stride] = mask
    return image.ravel()


def test_occlusion_parameters_must_be_positive(plan, cameras):
    with pytest.raises(WorkfaceError, match="must be positive"):
        unplanned_occlusion_masks(plan, cameras, np.zeros((1, 3)), VOXEL, margin=0.0)


@pytest.fixture(scope="module")
def spotlit_cloud(plan, cameras):
    """Step 23 built, the spotlight in front, and only points two cameras see (as multi-view stereo gives)."""
    cloud = synthesize_cloud(plan + SPOTLIGHT, cameras, STEP, CloudOptions(seed=STEP, outliers=0.01, density=20000))
    hiding = PlannedSurface([element for element in plan if element.step <= STEP] + SPOTLIGHT)
    keep = (cloud.source < 0) | (views_seeing(cameras, hiding, cloud.points, 0.01) >= 2)
    return cloud.points[keep]


@pytest.mark.slow
def test_occlusion_aware_detection_finds_step_23_behind_a_spotlight_leg(plan, cameras, spotlit_cloud):
    faithful = detect_progress(plan, cameras, spotlit_cloud, DetectionParameters(pixel_stride=2))
    aware = detect_progress(plan, cameras, spotlit_cloud, DetectionParameters(pixel_stride=2, occlusion_aware=True))
    # The paper's method labels the hidden bricks empty and stops below the work face (the paper's Table 2 failure).
    assert faithful.last_completed_step < STEP
    assert aware.last_completed_step == STEP
    column = aware.column_of_step(STEP)
    course = aware.element_steps == STEP
    # The hidden bricks are not visible (no evidence), the others still detected.
    assert np.any(np.isnan(aware.probability[course, column]))
    assert np.all(aware.detected[course, column] | np.isnan(aware.probability[course, column]))
    assert aware.parameters.to_dict()["occlusion_aware"] is True


def test_covered_pixels_block_the_voxels_behind_them_in_that_image_only():
    vertices, faces = box_mesh([0.0, 0.0, 0.0], [0.2, 0.1, 0.1])
    brick = [PlannedElement(id="b", name="b", material="brick", step=1, vertices=vertices, faces=faces)]
    grid, _ = voxelize_elements(brick, DetectionParameters(voxel_size=0.05, density=2000.0))
    box_min = grid.origin + grid.cells * grid.voxel_size
    birth = np.zeros(len(box_min), dtype=np.int64)
    cam_from_world = cam_from_world_look_at(np.array([0.1, -1.0, 0.3]), np.array([0.1, 0.05, 0.05]))
    camera = camera_preset("test", "front", cam_from_world)
    view = ImageView.of(camera)
    free = visible_until(view, grid.origin, box_min, grid.voxel_size, birth, 1, 4.0, 0.0)
    assert free.max() == 1
    # The left half of the image hidden: voxels seen there are blocked, the right half is untouched.
    columns, rows = np.meshgrid(np.arange(camera.width // 2), np.arange(camera.height))
    left = (rows * camera.width + columns).ravel()
    hidden = visible_until(view, grid.origin, box_min, grid.voxel_size, birth, 1, 4.0, 0.0, covered_pixels=left)
    centre_column = camera.project(grid.centres)[0][:, 0]
    assert np.all(hidden[centre_column < camera.width / 2 - 20] == 0)
    assert np.array_equal(hidden[centre_column > camera.width / 2 + 20], free[centre_column > camera.width / 2 + 20])
