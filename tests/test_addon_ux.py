"""What a planner meets in the panels, with the bpy module: a missing environment, polls, defaults, the step
list, cancel, the colour legend."""

import shutil

import bpy
import numpy as np
import pytest

from workface.addon import background_job, coloring, legend, model_session, site_bootstrap
from workface.core.detection.task_states import NOT_VISIBLE
from workface.core.io.task_chart import STATE_COLORS


@pytest.fixture()
def empty_scene(addon):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


@pytest.fixture()
def scene(empty_scene, tmp_path, sample_dir):
    path = tmp_path / "cmu_corner.ifc"
    shutil.copy(sample_dir / "cmu_corner.ifc", path)
    assert bpy.ops.workface.open_ifc(filepath=str(path)) == {"FINISHED"}
    return empty_scene


def elements(scene):
    return sorted(model_session.current().element_objects(scene), key=lambda o: o.workface.step)


def test_a_missing_environment_is_described_not_exited(tmp_path):
    assert site_bootstrap.missing_environment(tmp_path / "nowhere") == (
        f"no Python 3.11 virtual environment at {tmp_path / 'nowhere'}")


def test_the_preferred_environment_wins_over_the_variable(tmp_path, monkeypatch):
    monkeypatch.setenv(site_bootstrap.ENVIRONMENT_VARIABLE, str(tmp_path / "from-variable"))
    assert site_bootstrap.find_venv(tmp_path / "preferred") == tmp_path / "preferred"
    assert site_bootstrap.find_venv(None) == tmp_path / "from-variable"


def test_operators_that_need_a_model_are_disabled_without_one(empty_scene):
    for operator in (bpy.ops.workface.save_ifc, bpy.ops.workface.set_step, bpy.ops.workface.set_material,
                     bpy.ops.workface.color_by_step, bpy.ops.workface.derive_plan, bpy.ops.workface.run_detection,
                     bpy.ops.workface.color_by_probability, bpy.ops.workface.cancel_job,
                     bpy.ops.workface.select_task_elements, bpy.ops.workface.write_work_schedule):
        assert not operator.poll(), operator
    assert bpy.ops.workface.open_ifc.poll()


def test_the_material_menu_says_there_are_no_materials_yet_rather_than_being_blank(empty_scene):
    from workface.addon import properties

    assert properties._ifc_material_items(empty_scene.workface, bpy.context) == [
        (properties.NO_MATERIAL, "(none yet)", "The IFC has no materials yet: type a new name")]


def test_a_model_with_a_work_schedule_defaults_the_plan_source_to_it(scene):
    assert scene.workface.plan_source == "WORK_SCHEDULE"


def test_open_ifc_opens_the_typed_file(empty_scene, tmp_path, sample_dir):
    path = tmp_path / "typed.ifc"
    shutil.copy(sample_dir / "cmu_corner.ifc", path)
    empty_scene.workface.ifc_path = str(path)
    assert bpy.ops.workface.open_ifc() == {"FINISHED"}
    assert len(elements(empty_scene)) == 10


def test_the_step_list_has_every_step_and_follows_tagging(scene):
    props = scene.workface
    assert [item.step for item in props.steps] == list(range(1, 11))
    assert [item.count for item in props.steps] == [1] * 10
    assert props.steps[0].materials == "CMU 1"
    for obj in scene.objects:
        obj.select_set(obj in elements(scene)[:2])
    props.use_next_step = False
    props.step_value = 40
    assert bpy.ops.workface.set_step() == {"FINISHED"}
    assert [item.step for item in props.steps] == list(range(3, 11)) + [40]
    assert props.steps[-1].count == 2


def test_choosing_a_step_in_the_list_selects_its_elements(scene):
    scene.workface.active_step_index = 3
    assert [o.workface.step for o in bpy.context.selected_objects] == [4]


def test_a_cancelled_job_reports_a_cancel_not_an_error(addon):
    outcome = {}

    def work(progress):
        progress(0.1, "first stage")
        assert background_job.status_line() == "Workface: first stage (10 %)"
        background_job.cancel()
        assert background_job.current_stage()[1] == background_job.CANCELLING
        progress(0.5, "second stage")

    background_job.start(work, on_done=lambda result: outcome.setdefault("done", result),
                         on_error=lambda message: outcome.setdefault("error", message),
                         on_cancel=lambda: outcome.setdefault("cancelled", True))
    assert outcome == {"cancelled": True}
    assert not background_job.is_running()


def test_a_cancel_after_the_work_wrote_its_result_keeps_the_result(addon):
    outcome = {}

    def work(progress):
        progress(0.9, "writing")
        background_job.cancel()
        progress(1.0, "done")  # the work has written everything by its last progress call
        return "written"

    background_job.start(work, on_done=lambda result: outcome.setdefault("done", result),
                         on_error=lambda message: outcome.setdefault("error", message),
                         on_cancel=lambda: outcome.setdefault("cancelled", True))
    assert outcome == {"done": "written"}


def test_not_visible_is_white_on_the_model_as_on_board_and_tasks_png():
    white = (1.0, 1.0, 1.0, 1.0)
    assert coloring.probability_color(None) == white
    assert STATE_COLORS[NOT_VISIBLE] == (1.0, 1.0, 1.0)
    assert coloring.task_state_color(NOT_VISIBLE) == white


def test_each_colouring_shows_the_legend_of_its_colours(scene):
    assert bpy.ops.workface.color_by_step() == {"FINISHED"}
    props = scene.workface
    assert props.color_mode == legend.BY_STEP
    rows = [(item.name, tuple(item.color)) for item in props.legend]
    assert [name for name, _ in rows] == ["Step 1", "Step 3", "Step 6", "Step 8", "Step 10", "No step"]
    by_step = {o.workface.step: tuple(o.color) for o in elements(scene)}
    for name, colour in rows[:-1]:
        assert colour == pytest.approx(by_step[int(name.split()[1])], abs=1e-6)
    props.has_result = True
    assert bpy.ops.workface.color_by_probability() == {"FINISHED"}
    assert [item.name for item in props.legend][-1] == "Not visible"
    assert tuple(props.legend[-1].color) == pytest.approx(coloring.NOT_VISIBLE)


def test_colmap_log_lines_go_to_the_report_folder_not_the_terminal(tmp_path, capfd):
    import pycolmap

    from workface.addon import colmap_log

    colmap_log.route_to(tmp_path)
    pycolmap.logging.info("a COLMAP progress line")
    pycolmap.logging.warning("a COLMAP warning")
    assert "COLMAP" not in capfd.readouterr().err
    (log,) = colmap_log.log_files(tmp_path)
    # glog holds later lines in a buffer for a while; the first reaches the file at once.
    assert "a COLMAP progress line" in log.read_text()


def test_the_model_can_show_as_wireframe_or_see_through_and_the_photo_in_front(scene, tmp_path):
    from PIL import Image

    from workface.addon import photo_overlay, photos
    from workface.core.cameras.camera import cam_from_world_look_at, camera_preset
    from workface.core.io.camera_files import write_cameras_json

    camera = camera_preset("test", "photo.png", cam_from_world_look_at(np.array([3.0, -3.0, 2.0]), np.zeros(3)))
    Image.new("RGB", (640, 480), (200, 100, 50)).save(tmp_path / "photo.png")
    write_cameras_json([camera], tmp_path / "cameras.json")
    photos.import_photos(scene, tmp_path)
    props = scene.workface
    props.model_view = photo_overlay.SEE_THROUGH
    spaces = list(photo_overlay.view_3d_spaces())
    assert spaces and all(s.shading.show_xray and s.shading.type == "SOLID" for s in spaces)
    props.model_view = photo_overlay.WIREFRAME
    assert all(s.shading.type == "WIREFRAME" and not s.shading.show_xray for s in spaces)
    props.photo_in_front = True
    (obj,) = photos.photo_objects(scene)
    assert [b.display_depth for b in obj.data.background_images] == ["FRONT"]


def test_a_delivery_line_selects_the_elements_to_deliver(scene):
    props = scene.workface
    props.has_result = True
    targets = elements(scene)[4:6]
    item = props.deliveries.add()
    item.material, item.count, item.global_ids = "CMU", 2, " ".join(o.workface.global_id for o in targets)
    assert bpy.ops.workface.select_delivery(material="CMU") == {"FINISHED"}
    assert set(bpy.context.selected_objects) == set(targets)


@pytest.mark.parametrize(("state", "start", "finish", "expected"), [
    ("in_progress", "2026-03-01", "2026-03-05", "behind"),
    ("not_started", "2026-03-01", "2026-03-05", "behind"),
    ("complete", "2026-03-01", "2026-03-05", "on_time"),
    ("in_progress", "2026-03-08", "2026-03-12", "on_time"),
    ("not_started", "2026-03-12", "2026-03-15", "not_yet_due"),
    ("complete", "2026-03-12", "2026-03-15", "ahead"),
    ("not_visible", "2026-03-01", "2026-03-05", "unknown"),
    ("not_started", "", "", "unknown"),
])
def test_a_task_is_behind_on_time_or_ahead_of_its_dates_on_the_capture_date(state, start, finish, expected):
    import datetime

    from workface.addon import schedule_status

    captured = datetime.date(2026, 3, 10)
    assert schedule_status.status(state, schedule_status.parse_date(start), schedule_status.parse_date(finish),
                                  captured) == expected


def test_colour_by_schedule_marks_the_tasks_due_but_not_detected(scene):
    from workface.addon import schedule_status

    props = scene.workface
    objects = elements(scene)
    for index, (state, finish) in enumerate((("complete", "2026-03-02"), ("in_progress", "2026-03-04"))):
        task = props.tasks.add()
        task.id, task.state, task.start, task.finish = f"step-{index + 1}", state, "2026-03-01", finish
        objects[index].workface.task_id = task.id
    props.capture_date = "2026-03-10"
    assert bpy.ops.workface.color_by_schedule() == {"FINISHED"}
    assert tuple(objects[0].color) == pytest.approx(coloring.schedule_color(schedule_status.ON_TIME))
    assert tuple(objects[1].color) == pytest.approx(coloring.schedule_color(schedule_status.BEHIND))
    assert tuple(objects[2].color) == pytest.approx(coloring.NO_TASK)
    assert props.legend[0].name == "Due, not detected"


def test_the_step_list_names_each_steps_task_and_dates_from_the_schedule(scene):
    first = scene.workface.steps[0]
    assert (first.task_name, first.start, first.finish) == ("Step 1", "2025-06-02", "2025-06-02")
