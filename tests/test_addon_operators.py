"""The add-on's operators with the bpy module, on the cmu_corner sample (10 CMUs, one per step)."""

import json
import shutil

import bpy
import numpy as np
import pytest

import workface.addon
from workface.addon import coloring, model_session, photos, tag_sync, tagging
from workface.core.cameras import blender_frames
from workface.core.cameras.camera import cam_from_world_look_at, camera_preset
from workface.core.io.camera_files import write_cameras_json
from workface.ifc_tools import model_io, tags
from workface.ifc_tools.materials import material_name


@pytest.fixture()
def scene(addon, tmp_path, sample_dir):
    """A fresh scene with cmu_corner (a copy in tmp_path) opened through the Model panel's operator."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    path = tmp_path / "cmu_corner.ifc"
    shutil.copy(sample_dir / "cmu_corner.ifc", path)
    assert bpy.ops.workface.open_ifc(filepath=str(path)) == {"FINISHED"}
    return bpy.context.scene


def elements(scene):
    return sorted(model_session.current().element_objects(scene), key=lambda o: o.workface.step)


def select(scene, objects):
    for obj in scene.objects:
        obj.select_set(obj in objects)


def assert_colour(obj, expected):
    # Blender keeps an object's colour in float32: near zero a relative tolerance is finer than that.
    assert tuple(obj.color) == pytest.approx(expected, abs=1e-6)


def test_register_adds_the_workface_tab_and_unregister_removes_it(addon):
    assert hasattr(bpy.types, "WORKFACE_PT_model") and hasattr(bpy.types, "WORKFACE_PT_detect_parameters")
    assert hasattr(bpy.ops.workface, "run_detection")
    workface.addon.unregister()
    try:
        assert not hasattr(bpy.types, "WORKFACE_PT_model")
        assert not hasattr(bpy.types.Scene, "workface")
    finally:
        workface.addon.register()


def test_opening_an_ifc_makes_one_tagged_object_per_element_in_storey_collections(scene):
    objects = elements(scene)
    assert [o.workface.step for o in objects] == list(range(1, 11))
    assert {o.workface.material for o in objects} == {"CMU"}
    assert all(o.data.materials[0].name == "CMU" for o in objects)
    assert all(o.users_collection[0].name != "Workface" for o in objects)
    assert all(o["workface_global_id"] == o.workface.global_id for o in objects)


def test_set_step_tags_all_selected_objects_and_the_ifc(scene):
    chosen = elements(scene)[:3]
    select(scene, chosen)
    scene.workface.use_next_step = False
    scene.workface.step_value = 7
    assert bpy.ops.workface.set_step() == {"FINISHED"}
    model = model_session.current().get(scene)
    for obj in chosen:
        assert obj.workface.step == 7
        assert tags.get_step(model.by_guid(obj.workface.global_id)) == 7


def test_next_step_is_one_past_the_highest_step_in_use(scene):
    select(scene, elements(scene)[:1])
    scene.workface.use_next_step = True
    bpy.ops.workface.set_step()
    assert elements(scene)[-1].workface.step == 11


def test_set_material_with_a_new_name_adds_an_ifc_material(scene):
    chosen = elements(scene)[:2]
    select(scene, chosen)
    scene.workface.new_material = "Brick"
    assert bpy.ops.workface.set_material() == {"FINISHED"}
    model = model_session.current().get(scene)
    assert [material_name(model.by_guid(o.workface.global_id)) for o in chosen] == ["Brick", "Brick"]
    assert "Brick" in tagging.material_names(model_session.current(), scene)
    assert chosen[0].data.materials[0].name == "Brick"


def test_tagging_nothing_is_refused_with_the_reason_not_a_traceback(scene):
    select(scene, [])
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.workface.set_step()
    assert "select the elements to tag first" in str(raised.value)
    assert "Traceback" not in str(raised.value)


def test_select_step_selects_exactly_its_elements(scene):
    assert bpy.ops.workface.select_step(step=4) == {"FINISHED"}
    assert [o.workface.step for o in bpy.context.selected_objects] == [4]


def test_step_slider_hides_elements_placed_later(scene):
    scene.workface.use_built_through = True
    scene.workface.built_through = 3
    visible = [o.workface.step for o in elements(scene) if not o.hide_viewport and not o.hide_render]
    assert visible == [1, 2, 3]
    scene.workface.use_built_through = False
    assert not any(o.hide_viewport for o in elements(scene))


def test_colour_by_step_runs_blue_to_red_and_marks_untagged_magenta(scene):
    first, *_, last = elements(scene)
    last.workface.step = 0
    assert bpy.ops.workface.color_by_step() == {"FINISHED"}
    assert_colour(last, coloring.UNTAGGED)
    assert first.color[2] > first.color[0]
    assert elements(scene)[-1].color[0] > elements(scene)[-1].color[2]
    assert scene.display.shading.color_type == "OBJECT"


def test_undo_restores_the_ifc_from_the_object_tags(scene):
    obj = elements(scene)[0]
    model = model_session.current().get(scene)
    tags.set_step(model, [model.by_guid(obj.workface.global_id)], 9)
    # What the undo_post handler does after Blender restored the object properties.
    tag_sync.sync_model_from_objects(model_session.current(), scene)
    assert tags.get_step(model.by_guid(obj.workface.global_id)) == 1


def test_plan_written_as_work_schedule_derives_back_to_the_same_steps(scene):
    before = {o.workface.global_id: o.workface.step for o in elements(scene)}
    assert bpy.ops.workface.write_work_schedule() == {"FINISHED"}
    for obj in elements(scene):
        obj.workface.step = 0
    assert bpy.ops.workface.derive_plan(source="WORK_SCHEDULE") == {"FINISHED"}
    assert {o.workface.global_id: o.workface.step for o in elements(scene)} == before


def test_derive_plan_from_geometry_puts_the_first_course_first(scene):
    assert bpy.ops.workface.derive_plan(source="GEOMETRY") == {"FINISHED"}
    by_height = sorted(elements(scene), key=lambda o: min(v.co.z for v in o.data.vertices))
    assert max(o.workface.step for o in by_height[:5]) < min(o.workface.step for o in by_height[5:])


def test_saving_and_reopening_keeps_the_tags(scene, tmp_path):
    chosen = elements(scene)[:2]
    select(scene, chosen)
    scene.workface.use_next_step = False
    scene.workface.step_value = 5
    bpy.ops.workface.set_step()
    path = tmp_path / "saved.ifc"
    assert bpy.ops.workface.save_ifc(filepath=str(path)) == {"FINISHED"}
    reloaded = model_io.open_ifc(path)
    assert [tags.get_step(reloaded.by_guid(o.workface.global_id)) for o in chosen] == [5, 5]


def test_imported_photos_are_cameras_at_their_poses_with_the_photo_behind(scene, tmp_path):
    from PIL import Image

    cameras = []
    for index, eye in enumerate(([3.0, -2.0, 1.5], [-2.0, 3.0, 1.2])):
        cam_from_world = cam_from_world_look_at(np.array(eye), np.array([0.5, 0.5, 0.2]))
        cameras.append(camera_preset("test", f"photo_{index}.png", cam_from_world))
        Image.new("RGB", (640, 480), (200, 100, 50)).save(tmp_path / f"photo_{index}.png")
    write_cameras_json(cameras, tmp_path / "cameras.json")
    scene.workface.photos_dir = str(tmp_path)
    assert bpy.ops.workface.import_photos() == {"FINISHED"}

    objects = photos.photo_objects(scene)
    assert [o["workface_photo"] for o in objects] == ["photo_0.png", "photo_1.png"]
    assert scene.camera == objects[0]
    for obj, camera in zip(objects, cameras):
        from workface.addon.simulated_photos import blender_camera_of

        photos.use_camera(scene, obj)
        back = blender_frames.camera_from_blender(blender_camera_of(obj, scene), camera.image_name)
        np.testing.assert_allclose(back.cam_from_world.rotation, camera.cam_from_world.rotation, atol=1e-6)
        np.testing.assert_allclose(back.cam_from_world.translation, camera.cam_from_world.translation, atol=1e-5)
        np.testing.assert_allclose(back.params, camera.params, rtol=1e-5)
        background = obj.data.background_images[0]
        assert background.image.filepath.endswith(camera.image_name)


def test_importing_photos_without_cameras_reports_what_is_missing(scene, tmp_path):
    scene.workface.photos_dir = str(tmp_path)
    with pytest.raises(RuntimeError, match="no cameras.json or COLMAP model"):
        bpy.ops.workface.import_photos()


@pytest.fixture(scope="module")
def detection_built_through_4(tmp_path_factory, sample_dir):
    """Detection on cmu_corner from a synthetic cloud of steps 1..4 seen by the group4 rig (no rendering)."""
    from workface.core.cameras.rigs import rig_preset
    from workface.core.io.cloud_files import PointCloud
    from workface.core.synthetic.cloud import synthesize_cloud
    from workface.jobs.detect import load_planned_elements, run_detection

    model_path = sample_dir / "cmu_corner.ifc"
    planned = load_planned_elements(model_path)
    boxes = np.array([element.bbox for element in planned])
    cameras = rig_preset("group4", np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])).cameras("test")
    cloud = synthesize_cloud(planned, cameras, built_through=4)
    out = tmp_path_factory.mktemp("detection")
    return run_detection(model_path, PointCloud(cloud.points, cloud.colors, None), cameras, out)


def test_the_detect_panels_switches_beyond_the_paper_reach_the_method_parameters(scene):
    from workface.addon.detection_flow import parameters_from

    props = scene.workface.detection
    default = parameters_from(props)
    assert (default.occlusion_aware, default.nearest_surface) == (False, False)
    props.occlusion_aware, props.nearest_surface = True, True
    chosen = parameters_from(props)
    assert (chosen.occlusion_aware, chosen.nearest_surface) == (True, True)


def test_the_detect_panels_distance_is_the_least_limit_unless_the_planner_turns_that_off(scene):
    from workface.addon.detection_flow import parameters_from

    props = scene.workface.detection
    assert parameters_from(props).max_distance_from_cameras
    props.distance_from_cameras = False
    assert not parameters_from(props).max_distance_from_cameras
    props.distance_from_cameras = True


def test_detection_colours_each_element_by_its_report_probability(scene, detection_built_through_4):
    from workface.addon import detection_flow

    result = detection_built_through_4
    deliveries = detection_flow.apply(model_session.current(), scene, result)
    assert scene.workface.current_step == 5
    assert deliveries == [("CMU", 1)]
    assert [(item.material, item.count) for item in scene.workface.deliveries] == [("CMU", 1)]
    objects = model_session.current().objects_by_global_id(scene)
    (delivered,) = scene.workface.deliveries[0].global_ids.split()
    assert objects[delivered].workface.step == 5, "the element to deliver is the current step's"
    from workface.ifc_tools.progress_pset import read_progress

    saved = model_io.open_ifc(result.out_dir / "model.ifc")
    assert read_progress(saved.by_guid(delivered)).evaluated_step == 5, "the report's model.ifc has the progress"
    report_rows = result.report["elements"]
    assert len(report_rows) == 5
    for row in report_rows:
        probability = float("nan") if row["probability"] is None else row["probability"]
        assert_colour(objects[row["id"]], coloring.probability_color(probability))
    unbuilt = [o for o in objects.values() if o.workface.step > 5]
    assert all(o.color[0] > o.color[1] for o in unbuilt if o.workface.probability >= 0), "unbuilt elements are red"
    assert bpy.data.images[scene.workface.board_image].size[0] > 0


def test_saved_ifc_carries_the_progress_pset(scene, detection_built_through_4, tmp_path):
    from workface.addon import detection_flow
    from workface.ifc_tools.progress_pset import read_progress

    result = detection_built_through_4
    detection_flow.apply(model_session.current(), scene, result)
    path = tmp_path / "with_progress.ifc"
    assert bpy.ops.workface.save_ifc(filepath=str(path)) == {"FINISHED"}
    reloaded = model_io.open_ifc(path)
    by_id = {row["id"]: row for row in result.report["elements"]}
    for global_id, row in by_id.items():
        progress = read_progress(reloaded.by_guid(global_id))
        assert progress.evaluated_step == 5
        assert progress.detected == row["detected"]
        if row["probability"] is not None:
            assert progress.probability == pytest.approx(row["probability"])
    assert tags.get_step(reloaded.by_guid(next(iter(by_id)))) is not None


def test_cancel_stops_a_job_at_its_next_progress_call(addon):
    from workface.addon import background_job

    outcome = {}

    def work(progress):
        progress(0.1, "first stage")
        background_job.cancel()  # what the Cancel button does while the job runs
        progress(0.5, "second stage")
        outcome["finished"] = True

    background_job.start(work, on_done=lambda result: outcome.setdefault("done", result),
                         on_error=lambda message: outcome.setdefault("error", message))
    assert outcome == {"error": "cancelled"}
    assert not background_job.is_running()


@pytest.mark.slow
def test_detect_operator_on_rendered_photos_finds_the_built_step(scene, cmu_corner_photos, tmp_path):
    truth = json.loads((cmu_corner_photos / "truth.json").read_text())
    scene.workface.photos_dir = str(cmu_corner_photos)
    assert bpy.ops.workface.import_photos() == {"FINISHED"}
    assert len(photos.photo_objects(scene)) == 4
    scene.workface.report_dir = str(tmp_path / "report")
    assert bpy.ops.workface.run_detection() == {"FINISHED"}, scene.workface.stage
    assert scene.workface.current_step == truth["built_through"] + 1
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    assert report["current_step"] == scene.workface.current_step
    objects = model_session.current().objects_by_global_id(scene)
    for row in report["elements"]:
        probability = float("nan") if row["probability"] is None else row["probability"]
        assert_colour(objects[row["id"]], coloring.probability_color(probability))


@pytest.mark.slow
def test_render_photos_from_a_selected_camera_renders_and_imports_it(scene, tmp_path):
    from mathutils import Matrix

    from workface.core.io.camera_files import read_cameras

    cam_from_world = cam_from_world_look_at(np.array([2.5, -2.0, 1.6]), np.array([0.6, 0.6, 0.2]))
    planned = camera_preset("test", "viewer.png", cam_from_world)
    settings = blender_frames.blender_from_camera(planned)
    data = bpy.data.cameras.new("viewer")
    data.lens, data.sensor_width, data.sensor_fit = settings.lens, settings.sensor_width, settings.sensor_fit
    viewer = bpy.data.objects.new("viewer", data)
    viewer.matrix_world = Matrix(settings.matrix_world.tolist())
    scene.collection.objects.link(viewer)
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 640, 480, 100
    select(scene, [viewer])
    props = scene.workface
    props.use_selected_cameras = True
    props.simulate_step = 3
    props.simulate_dir = str(tmp_path / "rendered")
    assert bpy.ops.workface.render_photos() == {"FINISHED"}, props.stage

    rendered = read_cameras(tmp_path / "rendered" / "cameras.json")
    assert [c.image_name for c in rendered] == ["viewer.png"]
    np.testing.assert_allclose(rendered[0].cam_from_world.rotation, planned.cam_from_world.rotation, atol=1e-6)
    np.testing.assert_allclose(rendered[0].params, planned.params, rtol=1e-5)
    assert (tmp_path / "rendered" / "viewer.png").is_file()
    assert [o["workface_photo"] for o in photos.photo_objects(scene)] == ["viewer.png"]
    assert json.loads((tmp_path / "rendered" / "truth.json").read_text())["built_through"] == 3


def test_derive_plan_from_ms_project_tags_each_task_as_a_step(scene, tmp_path):
    namespace = "http://schemas.microsoft.com/project"
    tasks = "".join(
        f"<Task><UID>{uid}</UID><ID>{uid}</ID><Name>{name}</Name><OutlineLevel>1</OutlineLevel>"
        f"<Start>2026-03-0{uid}T08:00:00</Start><Finish>2026-03-0{uid}T17:00:00</Finish></Task>"
        for uid, name in ((1, "First course"), (2, "Second course"))
    )
    xml = tmp_path / "plan.xml"
    xml.write_text(f'<?xml version="1.0"?><Project xmlns="{namespace}"><Name>p</Name><Tasks>{tasks}</Tasks></Project>')
    objects = elements(scene)
    mapping = tmp_path / "mapping.csv"
    mapping.write_text("GlobalId,TaskID\n" + "".join(
        f"{o.workface.global_id},{1 if o.workface.step <= 5 else 2}\n" for o in objects))
    scene.workface.msproject_path = str(xml)
    scene.workface.msproject_map_path = str(mapping)
    assert bpy.ops.workface.derive_plan(source="MS_PROJECT") == {"FINISHED"}
    assert [o.workface.step for o in elements(scene)] == [1] * 5 + [2] * 5
    model = model_session.current().get(scene)
    assert {tags.get_step(model.by_guid(o.workface.global_id)) for o in objects[:5]} == {1}


def test_derive_plan_from_ms_project_without_files_says_what_to_choose(scene):
    with pytest.raises(RuntimeError, match="choose the MS Project XML file and the CSV"):
        bpy.ops.workface.derive_plan(source="MS_PROJECT")
