"""The task states of a detection in Blender: the Tasks list, selecting, colouring, writing them into the schedule.

On the cmu_corner sample (10 CMUs, one per step; its work schedule has one IfcTask per step), and
once on the house sample (three crews in parallel), seen through synthetic clouds, detected with the
real pipeline and shown with the bpy module.
"""

import datetime
import shutil
from pathlib import Path

import bpy
import numpy as np
import pytest

from workface.addon import coloring, detection_flow, model_session, schedule_progress, task_states_view
from workface.core.detection.task_states import COMPLETE, IN_PROGRESS, NOT_STARTED, NOT_VISIBLE, TASK_STATES
from workface.errors import WorkfaceError
from workface.ifc_tools import model_io, tags
from workface.ifc_tools.elements import physical_elements

DATE = datetime.date(2026, 5, 4)


def open_in_scene(path, tmp_path):
    """A fresh scene with a copy of the IFC at ``path`` opened through the Model panel's operator."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    copy = tmp_path / path.name
    shutil.copy(path, copy)
    assert bpy.ops.workface.open_ifc(filepath=str(copy)) == {"FINISHED"}
    return bpy.context.scene, copy


def detect(model_path, out_dir, task_graph="auto", built_through=None, built_ids=None, rig="group4", storey=None):
    """Detection on ``model_path`` from a synthetic cloud of the given as-built state seen by a rig preset.

    The rig is placed around the elements of ``storey`` (all elements when None).
    """
    from workface.core.cameras.rigs import rig_preset
    from workface.core.io.cloud_files import PointCloud
    from workface.core.synthetic.cloud import synthesize_cloud
    from workface.jobs.detect import load_planned_elements, run_detection

    planned = load_planned_elements(model_path)
    boxes = np.array([element.bbox for element in planned if storey in (None, element.location)])
    cameras = rig_preset(rig, np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])).cameras("test")
    cloud = synthesize_cloud(planned, cameras, built_through=built_through, built_ids=built_ids)
    return run_detection(model_path, PointCloud(cloud.points, cloud.colors, None), cameras, out_dir,
                         task_graph=task_graph)


@pytest.fixture(scope="module")
def built_through_4(tmp_path_factory, sample_dir):
    """cmu_corner built through step 4, its tasks from the work schedule."""
    return detect(sample_dir / "cmu_corner.ifc", tmp_path_factory.mktemp("schedule"), built_through=4)


@pytest.fixture(scope="module")
def two_task_model(tmp_path_factory, sample_dir):
    """cmu_corner in two tasks of five CMUs (steps 1-5, then 6-10), and the old step of each element."""
    # Imported on use, as the add-on does: ifcopenshell.api.sequence takes seconds to import.
    from workface.ifc_tools.work_schedule import write_work_schedule

    model = model_io.open_ifc(sample_dir / "cmu_corner.ifc")
    old_steps = {element.GlobalId: tags.get_step(element) for element in physical_elements(model)}
    halves = {1: [], 2: []}
    for element in physical_elements(model):
        halves[1 if old_steps[element.GlobalId] <= 5 else 2].append(element)
    for step, elements in halves.items():
        tags.set_step(model, elements, step)
    write_work_schedule(model, halves)
    path = model_io.save_ifc_atomic(model, tmp_path_factory.mktemp("two_tasks") / "two_tasks.ifc", backup=False)
    return path, old_steps


@pytest.fixture(scope="module")
def second_task_started_early(two_task_model, tmp_path_factory):
    """The two-task model with four CMUs of the first task built and one of the second (old step 6)."""
    path, old_steps = two_task_model
    built = [global_id for global_id, step in old_steps.items() if step in (1, 2, 3, 4, 6)]
    return detect(path, tmp_path_factory.mktemp("early"), built_ids=built)


@pytest.fixture()
def scene(addon, tmp_path, sample_dir, built_through_4):
    """cmu_corner open in a fresh scene, with the detection built through step 4 applied."""
    scene, _ = open_in_scene(sample_dir / "cmu_corner.ifc", tmp_path)
    detection_flow.apply(model_session.current(), scene, built_through_4)
    return scene


def objects_by_step(scene):
    return {obj.workface.step: obj for obj in model_session.current().element_objects(scene)}


def selected_steps(scene):
    return sorted(obj.workface.step for obj in scene.objects if obj.select_get())


def assert_colour(obj, expected):
    # Blender keeps an object's colour in float32.
    assert tuple(obj.color) == pytest.approx(expected, abs=1e-6)


def task_times(path):
    """IfcTask Name -> its IfcTaskTime, of the IFC at ``path``."""
    return {task.Name: task.TaskTime for task in model_io.open_ifc(path).by_type("IfcTask")}


def test_after_a_detection_the_tasks_list_holds_every_task_in_plan_order_with_its_state(scene, built_through_4):
    props = scene.workface
    assert props.task_graph_source == "schedule"
    assert [item.name for item in props.tasks] == [f"Step {step}" for step in range(1, 11)]
    assert [item.id for item in props.tasks] == [state.task.id for state in built_through_4.task_states.states]
    assert [item.state for item in props.tasks] == [COMPLETE] * 4 + [NOT_STARTED] * 6
    assert task_states_view.state_counts(item.state for item in props.tasks) == {
        COMPLETE: 4, IN_PROGRESS: 0, NOT_STARTED: 6, NOT_VISIBLE: 0}
    assert [item.built_fraction for item in props.tasks] == [1.0] * 4 + [0.0] * 6
    assert {item.element_count for item in props.tasks} == {1}
    assert {item.evidence for item in props.tasks} == {"observed"}


def test_the_tasks_keep_their_scheduled_dates_and_those_due_but_not_built_are_behind(scene):
    from workface.addon import schedule_status

    props = scene.workface
    assert [(item.start, item.finish) for item in props.tasks][:2] == [("2025-06-02", "2025-06-02"),
                                                                        ("2025-06-03", "2025-06-03")]
    # Captured on the day of step 6 (a Monday): step 5 was due on Friday and is not built, step 6 is under way.
    statuses = schedule_status.statuses(props.tasks, datetime.date(2025, 6, 9))
    assert [statuses[item.id] for item in props.tasks] == (
        [schedule_status.ON_TIME] * 4 + [schedule_status.BEHIND] + [schedule_status.ON_TIME]
        + [schedule_status.NOT_YET_DUE] * 4)


def test_the_frontier_is_marked_on_the_first_task_not_built(scene):
    assert [item.name for item in scene.workface.tasks if item.frontier] == ["Step 5"]


def test_each_element_object_knows_its_task(scene):
    by_id = {item.id: item for item in scene.workface.tasks}
    for step, obj in objects_by_step(scene).items():
        assert by_id[obj.workface.task_id].name == f"Step {step}"


def test_choosing_a_task_in_the_list_selects_its_elements(scene):
    scene.workface.active_task_index = 6
    assert selected_steps(scene) == [7]
    assert bpy.context.view_layer.objects.active == objects_by_step(scene)[7]


def test_select_task_elements_selects_the_named_task_or_else_the_chosen_one(scene):
    second = scene.workface.tasks[1]
    assert bpy.ops.workface.select_task_elements(task_id=second.id) == {"FINISHED"}
    assert selected_steps(scene) == [2]
    scene.workface.active_task_index = 4
    bpy.ops.object.select_all(action="DESELECT")
    assert bpy.ops.workface.select_task_elements() == {"FINISHED"}
    assert selected_steps(scene) == [5]


def test_colour_by_task_state_greens_the_complete_tasks_and_reds_the_ones_not_started(scene):
    assert bpy.ops.workface.color_by_task_state() == {"FINISHED"}
    for step, obj in objects_by_step(scene).items():
        assert_colour(obj, coloring.task_state_color(COMPLETE if step <= 4 else NOT_STARTED))
    green, red = coloring.task_state_color(COMPLETE), coloring.task_state_color(NOT_STARTED)
    assert green[1] > green[0] and red[0] > red[1]
    assert scene.display.shading.color_type == "OBJECT"


def test_task_states_have_four_distinct_colours_and_out_of_sequence_overrides_them():
    colours = {coloring.task_state_color(state) for state in TASK_STATES}
    assert len(colours) == 4
    assert coloring.OUT_OF_SEQUENCE not in colours
    assert coloring.task_state_color(COMPLETE, out_of_sequence=True) == coloring.OUT_OF_SEQUENCE
    amber = coloring.task_state_color(IN_PROGRESS)
    assert amber[0] > amber[1] > amber[2], "in progress is amber"


def test_colour_by_probability_is_unchanged_by_the_task_states(scene):
    assert bpy.ops.workface.color_by_probability() == {"FINISHED"}
    for obj in objects_by_step(scene).values():
        assert_colour(obj, coloring.probability_color(obj.workface.probability))


def test_the_state_filter_keeps_the_tasks_in_the_chosen_states():
    states = [COMPLETE, IN_PROGRESS, NOT_STARTED, NOT_VISIBLE, COMPLETE]
    assert task_states_view.shown_by_state(states, {COMPLETE}) == [True, False, False, False, True]
    assert task_states_view.shown_by_state(states, set(TASK_STATES)) == [True] * 5
    assert task_states_view.shown_by_state(states, set()) == [False] * 5


def test_every_state_icon_is_a_blender_icon(addon):
    icons = bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items.keys()
    assert set(task_states_view.STATE_ICONS) == set(TASK_STATES)
    for icon in [*task_states_view.STATE_ICONS.values(), task_states_view.FRONTIER_ICON]:
        assert icon in icons


def test_a_row_reads_name_built_share_and_implied_beside_its_state_icon():
    assert task_states_view.task_label("Step 5", "5") == "Step 5"
    assert task_states_view.task_label("Ground floor walls", "A1") == "A1 Ground floor walls"
    assert task_states_view.row_detail("observed", 0.4) == "40 %"
    assert task_states_view.row_detail("implied", 1.0) == "100 % implied"


def test_write_task_progress_finishes_the_complete_tasks_in_the_saved_ifc(scene, tmp_path):
    path = model_session.current().get_path(scene)
    assert bpy.ops.workface.write_task_progress(date=DATE.isoformat()) == {"FINISHED"}
    times = task_times(path)
    for step in range(1, 5):
        time = times[f"Step {step}"]
        assert time.Completion == 1.0
        assert time.ActualFinish.startswith("2026-05-04")
    for step in range(5, 11):
        time = times[f"Step {step}"]
        assert time.ActualFinish is None and time.ActualStart is None and not time.Completion
    assert {time.StatusTime[:10] for time in times.values()} == {"2026-05-04"}
    assert (tmp_path / "cmu_corner.ifc.bak").is_file(), "saved the way Save IFC saves, keeping the previous file"


def test_write_task_progress_refuses_a_malformed_date_and_leaves_the_file_alone(scene):
    path = model_session.current().get_path(scene)
    before = Path(path).read_bytes()
    with pytest.raises(RuntimeError, match="YYYY-MM-DD") as raised:
        bpy.ops.workface.write_task_progress(date="04/05/2026")
    assert "Traceback" not in str(raised.value)
    assert Path(path).read_bytes() == before


def test_the_capture_date_is_an_iso_calendar_date_or_today():
    assert schedule_progress.capture_date("2026-05-04", DATE) == DATE
    assert schedule_progress.capture_date("  ", DATE) == DATE
    for malformed in ("2026-5-4", "20260504", "2026-02-30", "tomorrow"):
        with pytest.raises(WorkfaceError, match="YYYY-MM-DD"):
            schedule_progress.capture_date(malformed, DATE)


def test_a_plan_of_steps_without_schedule_cannot_write_task_progress(addon, tmp_path, sample_dir, tmp_path_factory):
    result = detect(sample_dir / "cmu_corner.ifc", tmp_path_factory.mktemp("steps"), task_graph="steps",
                    built_through=4)
    scene, _ = open_in_scene(sample_dir / "cmu_corner.ifc", tmp_path)
    detection_flow.apply(model_session.current(), scene, result)
    assert scene.workface.task_graph_source == "steps"
    assert [item.id for item in scene.workface.tasks][:2] == ["step-1", "step-2"]
    assert not bpy.ops.workface.write_task_progress.poll()
    assert "work schedule" in schedule_progress.unavailable_reason(scene.workface)
    with pytest.raises(WorkfaceError, match="work schedule"):
        schedule_progress.write_task_progress(model_session.current(), scene, DATE)


def test_an_element_built_ahead_of_its_tasks_predecessor_is_out_of_sequence(addon, tmp_path, two_task_model,
                                                                            second_task_started_early):
    path, old_steps = two_task_model
    scene, _ = open_in_scene(path, tmp_path)
    detection_flow.apply(model_session.current(), scene, second_task_started_early)
    props = scene.workface
    assert [(item.state, item.frontier) for item in props.tasks] == [(IN_PROGRESS, True), (IN_PROGRESS, False)]
    assert props.out_of_sequence_count == 1
    assert bpy.ops.workface.select_out_of_sequence() == {"FINISHED"}
    early = [obj for obj in scene.objects if obj.select_get()]
    assert [old_steps[obj.workface.global_id] for obj in early] == [6]
    assert bpy.ops.workface.color_by_task_state() == {"FINISHED"}
    assert_colour(early[0], coloring.OUT_OF_SEQUENCE)
    others = [obj for obj in model_session.current().element_objects(scene) if obj not in early]
    for obj in others:
        assert_colour(obj, coloring.task_state_color(IN_PROGRESS))


def test_a_task_in_progress_gets_its_built_share_and_a_start_in_the_schedule(addon, tmp_path, two_task_model,
                                                                            second_task_started_early):
    path, _ = two_task_model
    scene, copy = open_in_scene(path, tmp_path)
    detection_flow.apply(model_session.current(), scene, second_task_started_early)
    assert bpy.ops.workface.write_task_progress(date=DATE.isoformat()) == {"FINISHED"}
    first, second = (task_times(copy)[name] for name in ("Step 1", "Step 2"))
    assert first.Completion == pytest.approx(0.8) and second.Completion == pytest.approx(0.2)
    assert first.ActualStart.startswith("2026-05-04") and first.ActualFinish is None


def test_task_progress_is_refused_once_the_schedule_was_rewritten_after_the_detection(scene):
    path = model_session.current().get_path(scene)
    before = Path(path).read_bytes()
    assert bpy.ops.workface.write_work_schedule() == {"FINISHED"}  # new tasks, new GlobalIds
    with pytest.raises(RuntimeError, match="not in the open IFC"):
        bpy.ops.workface.write_task_progress(date=DATE.isoformat())
    assert Path(path).read_bytes() == before


def test_the_tasks_list_survives_saving_and_reopening_the_blend(scene, tmp_path):
    before = [(item.id, item.state, item.frontier) for item in scene.workface.tasks]
    blend = tmp_path / "detected.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    props = bpy.context.scene.workface
    assert [(item.id, item.state, item.frontier) for item in props.tasks] == before
    assert props.task_graph_source == "schedule"
    assert bpy.ops.workface.write_task_progress.poll()
    assert bpy.ops.workface.select_task_elements(task_id=before[2][0]) == {"FINISHED"}
    assert selected_steps(bpy.context.scene) == [3]


@pytest.mark.slow
def test_on_the_house_the_block_and_brick_crews_next_tasks_are_on_the_frontier_together(addon, tmp_path, sample_dir,
                                                                                      tmp_path_factory):
    from workface.jobs.detect import load_planned_elements, plan_as_task_graph

    path = sample_dir / "house.ifc"
    planned = load_planned_elements(path)
    plan, _ = plan_as_task_graph(model_io.open_ifc(path), planned)
    task = {task.identification: task for task in plan.tasks}
    bottom = {element.id: element.bbox[0][2] for element in planned}
    low_first = sorted(task["1.3.1"].element_ids, key=bottom.get)
    # The slab, the block crew's first two facades up to the lintels, the brick crew half way up its first.
    built = [*task["1.1.1"].element_ids, *task["1.2.1"].element_ids, *task["1.2.2"].element_ids,
             *low_first[:len(low_first) // 2]]
    result = detect(path, tmp_path_factory.mktemp("house"), built_ids=built, rig="around8", storey="Ground floor")
    scene, copy = open_in_scene(path, tmp_path)
    detection_flow.apply(model_session.current(), scene, result)

    rows = {item.identification: item for item in scene.workface.tasks}
    assert len(rows) == len(plan.order) and scene.workface.task_graph_source == "schedule"
    assert [rows[name].state for name in ("1.1.1", "1.2.1", "1.2.2")] == [COMPLETE] * 3
    assert rows["1.3.1"].state == IN_PROGRESS and 0.3 < rows["1.3.1"].built_fraction < 0.7
    assert sorted(name for name, item in rows.items() if item.frontier) == ["1.2.3", "1.3.1"]

    assert bpy.ops.workface.write_task_progress(date=DATE.isoformat()) == {"FINISHED"}
    times = {entity.Identification: entity.TaskTime for entity in model_io.open_ifc(copy).by_type("IfcTask")}
    assert times["1.1.1"].Completion == 1.0 and times["1.1.1"].ActualFinish.startswith("2026-05-04")
    assert times["1.3.1"].Completion == pytest.approx(rows["1.3.1"].built_fraction)
    assert times["1.3.1"].ActualStart.startswith("2026-05-04")
