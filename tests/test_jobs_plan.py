"""``workface.jobs.plan``: the plan derivation the command and the add-on share, and the command's plan jobs."""

import shutil

import pytest

from workface.errors import WorkfaceError
from workface.ifc_tools import model_io, tags
from workface.ifc_tools.elements import physical_elements
from workface.jobs import plan


@pytest.fixture
def cmu_corner(tmp_path, sample_dir):
    """cmu_corner (10 CMUs, one task and one step each, two courses of five) copied to tmp_path."""
    return shutil.copy(sample_dir / "cmu_corner.ifc", tmp_path / "cmu_corner.ifc")


def model_with_an_empty_schedule():
    import ifcopenshell.api.project
    import ifcopenshell.api.root
    import ifcopenshell.api.sequence

    model = ifcopenshell.api.project.create_file(version="IFC4")
    ifcopenshell.api.root.create_entity(model, ifc_class="IfcProject", name="Site")
    ifcopenshell.api.root.create_entity(model, ifc_class="IfcWall", name="Wall")
    schedule = ifcopenshell.api.sequence.add_work_schedule(model, name="Empty")
    ifcopenshell.api.sequence.add_task(model, work_schedule=schedule, name="Builds nothing")
    return model


def test_schedule_steps_give_each_task_one_step(cmu_corner):
    model = model_io.open_ifc(cmu_corner)
    steps, lines = plan.derive_steps(model, "schedule")
    assert steps == {element.GlobalId: tags.get_step(element) for element in physical_elements(model)}
    assert lines == ["10 elements in 10 steps from 10 tasks"]


def test_a_schedule_that_outputs_no_element_is_refused_rather_than_untagging_everything():
    with pytest.raises(WorkfaceError, match="no task of the schedule outputs an element"):
        plan.derive_steps(model_with_an_empty_schedule(), "schedule")


def test_schedule_name_and_ms_project_exclude_each_other(cmu_corner, data_dir):
    msp = data_dir / "schedules" / "schependomlaan-msproject.xml"
    with pytest.raises(WorkfaceError, match="does not apply to --msp"):
        plan.schedule_steps(model_io.open_ifc(cmu_corner), "Some schedule", msp, msp)
    with pytest.raises(WorkfaceError, match="does not apply to --msp"):
        plan.ordered_task_rows(None, "Some schedule", msp)


def test_geometry_steps_by_course_report_progress_up_to_the_end(cmu_corner):
    seen = []
    steps, lines = plan.derive_steps(model_io.open_ifc(cmu_corner), "geometry", step_size="course",
                                     progress=lambda fraction, stage: seen.append(fraction))
    assert sorted(steps.values()) == [1] * 5 + [2] * 5
    assert lines[0].startswith("10 elements in 2 steps, 2 courses")
    assert seen == sorted(seen) and seen[0] == 0.0 and seen[-1] == pytest.approx(1.0)


def test_geometry_step_size_is_checked(cmu_corner):
    with pytest.raises(WorkfaceError, match="step size"):
        plan.geometry_steps(model_io.open_ifc(cmu_corner), step_size="zero")


def test_unknown_source_is_a_user_error(cmu_corner):
    with pytest.raises(WorkfaceError, match="unknown plan source 'photos'"):
        plan.derive_steps(model_io.open_ifc(cmu_corner), "photos")


def test_ordered_tasks_as_csv(data_dir):
    model = model_io.open_ifc(data_dir / "construction-scheduling-task_IFC4.ifc")
    rows = plan.ordered_task_rows(model)
    assert [(step, name) for step, _, name in rows] == [(1, "Slab #1"), (2, "Wall #1"), (3, "Wall #2"),
                                                        (4, "Wall #3"), (5, "Wall #4")]
    text = plan.task_csv_text(rows)
    assert text.splitlines()[0] == "Step,TaskID,Name"
    assert text.splitlines()[1] == f"1,{rows[0][1]},Slab #1"


def test_write_plan_in_place_keeps_a_backup_and_untags_the_rest(cmu_corner):
    model = model_io.open_ifc(cmu_corner)
    first, second, *rest = physical_elements(model)
    target, untagged = plan.write_plan(model, {first.GlobalId: 1, second.GlobalId: 2}, cmu_corner)
    assert target == cmu_corner and cmu_corner.with_suffix(".ifc.bak").is_file()
    assert {element.GlobalId for element in untagged} == {element.GlobalId for element in rest}
    rows, left_out = plan.tagged_plan(model_io.open_ifc(cmu_corner), cmu_corner)
    assert [(row.global_id, row.step) for row in rows] == [(first.GlobalId, 1), (second.GlobalId, 2)]
    assert len(left_out) == len(rest)


def test_save_model_as_a_copy_leaves_the_source_and_keeps_no_backup(cmu_corner, tmp_path):
    original = cmu_corner.read_bytes()
    copy = plan.save_model(model_io.open_ifc(cmu_corner), cmu_corner, tmp_path / "copy.ifc")
    assert copy.is_file() and cmu_corner.read_bytes() == original
    assert not (tmp_path / "copy.ifc.bak").exists() and not cmu_corner.with_suffix(".ifc.bak").exists()


def test_checked_plan_closes_gaps_only_when_asked(cmu_corner):
    model = model_io.open_ifc(cmu_corner)
    first, second = (element.GlobalId for element in physical_elements(model)[:2])
    with pytest.raises(WorkfaceError, match="--renumber"):
        plan.checked_plan(model, {first: 10, second: 30})
    assert plan.checked_plan(model, {first: 10, second: 30}, renumber=True) == {first: 1, second: 2}


def test_an_untagged_model_has_no_plan_to_read(cmu_corner):
    model = model_io.open_ifc(cmu_corner)
    tags.clear_step(model, physical_elements(model))
    with pytest.raises(WorkfaceError, match="cmu_corner.ifc: no element has a plan step"):
        plan.tagged_plan(model, cmu_corner)


def test_written_schedule_derives_back_to_the_tagged_plan(cmu_corner):
    model = model_io.open_ifc(cmu_corner)
    rows, _ = plan.tagged_plan(model, cmu_corner)
    assert plan.write_schedule(model, rows, "Workface plan") == 10
    steps, _ = plan.schedule_steps(model, "Workface plan")
    assert steps == {row.global_id: row.step for row in rows}
