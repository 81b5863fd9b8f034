"""The site simulator, with real bpy renders of the CMU corner built through step 3."""

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from terminated_runs import assert_ended_as_terminated, terminated_once_rendering

from workface.addon.simulator.lighting import LATITUDE_DEGREES, lighting_preset, solar_position
from workface.addon.simulator.scene_spec import OCCLUDER_INDEX_BASE, build_scene_spec, site_built_ids
from workface.addon.simulator.site import render_site
from workface.addon.simulator.truth import read_depth, read_mask, read_truth
from workface.core.io.camera_files import read_cameras
from workface.core.io.element_id_files import read_element_ids
from workface.ifc_tools.elements import load_elements

pytestmark = pytest.mark.slow

BUILT_THROUGH = 3


@pytest.fixture(scope="module")
def corner_elements(cmu_corner_ifc):
    return load_elements(cmu_corner_ifc)


def _truth(photos: Path) -> dict:
    return read_truth(photos)


def _mask(photos: Path, image_name: str) -> np.ndarray:
    return read_mask(photos, image_name)


def _hull_raster(camera, vertices: np.ndarray) -> np.ndarray:
    """(h, w) bool: pixels whose centre is inside the convex hull of the projected vertices."""
    pixels, depth = camera.project(vertices)
    assert np.all(depth > 0)
    hull = cv2.convexHull((pixels - 0.5).astype(np.float32))  # OpenCV puts pixel centres on integers
    raster = np.zeros((camera.height, camera.width), np.uint8)
    cv2.fillConvexPoly(raster, np.round(hull * 256).astype(np.int32), 1, lineType=cv2.LINE_8, shift=8)
    return raster.astype(bool)


def _within_one_pixel(region: np.ndarray) -> np.ndarray:
    return cv2.dilate(region.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)


def test_photos_come_with_cameras_json_and_truth(cmu_corner_photos):
    cameras = read_cameras(cmu_corner_photos / "cameras.json")
    assert [c.image_name for c in cameras] == ["cam_00.png", "cam_01.png", "cam_02.png", "cam_03.png"]
    for camera in cameras:
        image = cv2.imread(str(cmu_corner_photos / camera.image_name))
        assert image.shape == (camera.height, camera.width, 3) == (480, 640, 3)
        assert image.std() > 10  # textured, not a flat frame
    assert _truth(cmu_corner_photos)["built_through"] == BUILT_THROUGH


def test_only_elements_built_through_the_step_are_rendered(cmu_corner_photos, corner_elements):
    truth = _truth(cmu_corner_photos)
    objects = truth["objects"]
    shown = {entry["global_id"] for entry in objects.values()}
    assert shown == {e.global_id for e in corner_elements if e.step <= BUILT_THROUGH}
    assert truth["built_elements"] == [e.global_id for e in corner_elements if e.step <= BUILT_THROUGH]
    assert read_element_ids(cmu_corner_photos / truth["built_elements_file"]) == truth["built_elements"]
    for camera in read_cameras(cmu_corner_photos / "cameras.json"):
        assert set(np.unique(_mask(cmu_corner_photos, camera.image_name))) <= {0, *map(int, objects)}


def test_hidden_elements_are_absent_where_they_would_project(cmu_corner_photos, corner_elements):
    visible = [e for e in corner_elements if e.step <= BUILT_THROUGH]
    hidden = [e for e in corner_elements if e.step > BUILT_THROUGH]
    for camera in read_cameras(cmu_corner_photos / "cameras.json"):
        mask = _mask(cmu_corner_photos, camera.image_name)
        near_visible = _within_one_pixel(np.any([_hull_raster(camera, e.vertices) for e in visible], axis=0))
        hidden_only = np.any([_hull_raster(camera, e.vertices) for e in hidden], axis=0) & ~near_visible
        assert hidden_only.sum() > 500  # the hidden units would be in view
        assert np.all(mask[hidden_only] == 0)


def test_masks_lie_within_one_pixel_of_the_projected_meshes(cmu_corner_photos, corner_elements):
    """The poses in cameras.json reproject the mesh vertices to within 1 px of where Blender drew them."""
    objects = _truth(cmu_corner_photos)["objects"]
    elements = corner_elements.by_id
    for camera in read_cameras(cmu_corner_photos / "cameras.json"):
        mask = _mask(cmu_corner_photos, camera.image_name)
        union_hull = np.zeros_like(mask, dtype=bool)
        for index, entry in objects.items():
            hull = _hull_raster(camera, elements[entry["global_id"]].vertices)
            drawn = mask == int(index)
            assert np.all(_within_one_pixel(hull)[drawn]), f"{camera.image_name}: element {index} drawn off its mesh"
            assert drawn.sum() > 0.5 * hull.sum()  # and it is really there, not just inside
            union_hull |= hull
        # Conversely the outline of the built part reaches the projected extremes, on all four sides.
        drawn_rows, drawn_columns = np.nonzero(mask > 0)
        hull_rows, hull_columns = np.nonzero(union_hull)
        for drawn_side, hull_side in [(drawn_rows.min(), hull_rows.min()), (drawn_rows.max(), hull_rows.max()),
                                      (drawn_columns.min(), hull_columns.min()),
                                      (drawn_columns.max(), hull_columns.max())]:
            assert abs(int(drawn_side) - int(hull_side)) <= 1


def test_depth_pass_is_the_distance_along_the_optical_axis(cmu_corner_photos, corner_elements):
    truth = _truth(cmu_corner_photos)
    boxes = {e.global_id: e.bbox for e in corner_elements}
    camera = read_cameras(cmu_corner_photos / "cameras.json")[1]
    depth = read_depth(cmu_corner_photos, camera.image_name)
    mask = _mask(cmu_corner_photos, camera.image_name)
    for index, entry in truth["objects"].items():
        rows, columns = np.nonzero(cv2.erode((mask == int(index)).astype(np.uint8), np.ones((5, 5), np.uint8)))
        pixels = np.column_stack([columns, rows]) + 0.5
        rays = camera.rays_world(pixels)
        along_axis = rays @ camera.viewing_direction_world
        points = camera.centre_world + rays * (depth[rows, columns] / along_axis)[:, None]
        low, high = boxes[entry["global_id"]]
        assert np.all((points > low - 0.005) & (points < high + 0.005))


def test_sun_follows_the_time_of_day_at_penn_state_in_early_summer():
    noon_elevation, noon_azimuth = solar_position(12.0)
    assert noon_elevation == pytest.approx(90.0 - LATITUDE_DEGREES + 23.3, abs=0.5)
    assert noon_azimuth == pytest.approx(180.0, abs=0.5)
    morning, noon, evening = (lighting_preset(name).sun_direction for name in ("morning", "noon", "evening"))
    assert morning[0] > 0.5 and evening[0] < -0.5  # +X is east: sun rises in the east, sets in the west
    assert morning[2] < noon[2] and evening[2] < noon[2]
    assert noon[1] < 0  # south of the zenith at 40.8 N
    assert lighting_preset("overcast").sun_direction is None


def test_lighting_presets_point_the_blender_sun_as_specified(corner_elements):
    bpy = pytest.importorskip("bpy")
    from workface.addon.simulator.scene import build_scene

    for name in ("morning", "noon", "evening"):
        scene = build_scene(build_scene_spec(corner_elements, corner_elements.bbox, site_built_ids(corner_elements, 1),
                                             lighting_preset(name)))
        bpy.context.view_layer.update()
        suns = [obj for obj in scene.objects if obj.type == "LIGHT" and obj.data.type == "SUN"]
        assert len(suns) == 1
        shines_along = -np.array(suns[0].matrix_world.to_3x3().col[2])
        np.testing.assert_allclose(shines_along, -lighting_preset(name).sun_direction, atol=1e-6)
    scene = build_scene(build_scene_spec(corner_elements, corner_elements.bbox, site_built_ids(corner_elements, 1),
                                         lighting_preset("overcast")))
    assert not [obj for obj in scene.objects if obj.type == "LIGHT"]


def test_second_run_is_served_from_the_cache(cmu_corner_photos, cmu_corner_ifc, render_cache_dir, tmp_path):
    cameras = read_cameras(cmu_corner_photos / "cameras.json")
    stages = []
    out = render_site(cmu_corner_ifc, BUILT_THROUGH, cameras, tmp_path / "again", depth=True,
                      cache_dir=render_cache_dir, progress=lambda fraction, stage: stages.append(stage))
    assert "4 of 4 images cached" in stages
    assert not [stage for stage in stages if stage.startswith("rendered")]
    for camera in cameras:
        assert (out / camera.image_name).read_bytes() == (cmu_corner_photos / camera.image_name).read_bytes()


def test_an_occluder_changes_the_element_masks(cmu_corner_photos, cmu_corner_ifc, render_cache_dir, tmp_path):
    cameras = read_cameras(cmu_corner_photos / "cameras.json")[1:3]
    out = render_site(cmu_corner_ifc, BUILT_THROUGH, cameras, tmp_path / "occluded", occluders=2, seed=1,
                      cache_dir=render_cache_dir)
    objects = _truth(out)["objects"]
    assert sorted(int(i) for i, entry in objects.items() if entry["kind"] == "occluder") == [
        OCCLUDER_INDEX_BASE, OCCLUDER_INDEX_BASE + 1]
    hidden_by_occluders = 0
    for camera in cameras:
        clear, occluded = _mask(cmu_corner_photos, camera.image_name), _mask(out, camera.image_name)
        elements_clear = (clear > 0) & (clear < OCCLUDER_INDEX_BASE)
        elements_occluded = (occluded > 0) & (occluded < OCCLUDER_INDEX_BASE)
        hidden_by_occluders += int((elements_clear & (occluded >= OCCLUDER_INDEX_BASE)).sum())
        assert not np.any(elements_occluded & ~elements_clear)  # occluders only take pixels away
    assert hidden_by_occluders > 100


@pytest.mark.blender
def test_debian_blender_renders_the_same_scene(cmu_corner_photos, cmu_corner_ifc, tmp_path):
    camera = read_cameras(cmu_corner_photos / "cameras.json")[0]
    out = render_site(cmu_corner_ifc, BUILT_THROUGH, [camera], tmp_path / "debian", samples=1, use_cache=False,
                      runtime="blender")
    agreement = np.mean(_mask(out, camera.image_name) == _mask(cmu_corner_photos, camera.image_name))
    assert agreement > 0.995


def test_a_photo_folder_that_is_a_file_is_refused_before_rendering(cmu_corner_ifc, tmp_path, capsys):
    from workface.cli import main

    (tmp_path / "photos").write_text("notes")
    assert main(["simulate", str(cmu_corner_ifc), "--built-through", "3", "--rig-preset", "group4", "--no-cache",
                 "-o", str(tmp_path / "photos")]) == 2
    errors = capsys.readouterr().err
    assert "the photo folder" in errors and "is a file" in errors and "rendered" not in errors
    assert (tmp_path / "photos").read_text() == "notes"


def test_cli_reports_a_missing_model_in_one_line(tmp_path):
    completed = subprocess.run([sys.executable, "-m", "workface", "simulate", str(tmp_path / "missing.ifc"),
                                "--built-through", "3", "--rig-preset", "group4", "-o", str(tmp_path / "out")],
                               capture_output=True, text=True, timeout=120)
    assert completed.returncode == 2
    assert completed.stderr.strip().splitlines()[-1].startswith("workface: error:")
    assert "Traceback" not in completed.stderr


def _long_simulation(model, tmp_path) -> list[str]:
    """``workface simulate`` arguments for renders of minutes each: it ends soon after SIGTERM only if it stops them."""
    return ["simulate", str(model), "--built-through", "3", "--rig-preset", "group4", "--samples", "20000",
            "--workers", "2", "--no-cache", "-o", str(tmp_path / "out")]


def test_a_terminated_simulation_stops_its_renders_and_leaves_no_temporary_folder(cmu_corner_ifc, tmp_path):
    temporary = tmp_path / "tmp"
    returncode, stderr = terminated_once_rendering(_long_simulation(cmu_corner_ifc, tmp_path), temporary,
                                                   tmp_path / "cache")
    assert_ended_as_terminated(returncode, stderr, temporary)
    assert not (tmp_path / "out").exists()


def test_a_sigterm_taken_by_a_thread_other_than_the_main_one_still_stops_the_simulation(cmu_corner_ifc, tmp_path):
    temporary = tmp_path / "tmp"
    returncode, stderr = terminated_once_rendering(_long_simulation(cmu_corner_ifc, tmp_path), temporary,
                                                   tmp_path / "cache", to_main_thread=False)
    assert_ended_as_terminated(returncode, stderr, temporary)


def test_built_through_zero_shows_no_elements_and_untagged_never_show(corner_elements, data_dir):
    spec = build_scene_spec(corner_elements, corner_elements.bbox, site_built_ids(corner_elements, 0),
                            lighting_preset("noon"))
    assert not [obj for obj in spec.objects if obj.global_id is not None]
    untagged = load_elements(data_dir / "construction-scheduling-task_IFC4.ifc")
    every_id = {element.global_id for element in untagged}
    spec = build_scene_spec(untagged, untagged.bbox, every_id, lighting_preset("noon"))
    assert not [obj for obj in spec.objects if obj.global_id is not None]


def test_render_cache_key_depends_on_every_input():
    from workface.addon.simulator.cache import render_key

    base = {"model_sha256": "a", "built_elements": ["x", "y"], "lighting": "noon", "occluders": 0, "seed": 0,
            "preset": "test"}
    keys = {render_key(**base)}
    for name, other in [("model_sha256", "b"), ("built_elements", ["x"]), ("lighting", "evening"), ("occluders", 1),
                        ("seed", 1), ("preset", "zed2i")]:
        keys.add(render_key(**{**base, name: other}))
    assert len(keys) == 7
    assert render_key(**base) == render_key(**dict(reversed(base.items())))


def test_occluders_stand_apart_between_the_cameras_and_the_workface():
    from workface.addon.simulator.occluders import place_occluders

    cameras = np.array([[-0.5, -2.0, 1.2], [0.5, -2.0, 1.2]])
    target = np.array([0.0, 0.0, 0.3])
    for seed in range(10):
        occluders = place_occluders(2, seed, cameras, target, ground_z=0.0)
        assert place_occluders(2, seed, cameras, target, ground_z=0.0)[0].vertices.tolist() == \
            occluders[0].vertices.tolist()  # the seed fixes the layout
        centres = np.array([o.vertices.mean(axis=0) for o in occluders])
        assert np.all((centres[:, 1] > -2.0) & (centres[:, 1] < 0.0))
        assert all(o.vertices[:, 2].min() == pytest.approx(0.0, abs=0.01) for o in occluders)
        middles = np.array([(o.vertices.min(axis=0) + o.vertices.max(axis=0))[:2] / 2 for o in occluders])
        assert np.linalg.norm(middles[0] - middles[1]) > 0.6


def test_rendering_twice_gives_identical_pixels(cmu_corner_photos, cmu_corner_ifc, tmp_path):
    camera = read_cameras(cmu_corner_photos / "cameras.json")[2]
    first, second = (cv2.imread(str(render_site(cmu_corner_ifc, BUILT_THROUGH, [camera], tmp_path / name, samples=1,
                                                use_cache=False) / camera.image_name))
                     for name in ("first", "second"))
    assert np.array_equal(first, second)
