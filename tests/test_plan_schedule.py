"""IFC 4D data -> ordered leaf tasks -> plan steps, and the plan written back as an IFC work schedule."""

import datetime

import ifcopenshell
import ifcopenshell.api.aggregate
import ifcopenshell.api.context
import ifcopenshell.api.project
import ifcopenshell.api.root
import ifcopenshell.api.sequence
import ifcopenshell.api.unit
import ifcopenshell.guid
import pytest

from workface.errors import WorkfaceError
from workface.ifc_tools.plan_from_schedule import derive_schedule_plan, plan_from_tasks
from workface.ifc_tools.schedule_graph import ifc_task_graph, read_ifc_schedule
from workface.ifc_tools.task_graph import order_tasks
from workface.ifc_tools.work_schedule import write_work_schedule


def new_model(schema: str = "IFC4") -> ifcopenshell.file:
    model = ifcopenshell.api.project.create_file(version=schema)
    ifcopenshell.api.root.create_entity(model, ifc_class="IfcProject", name="Test")
    ifcopenshell.api.unit.assign_unit(model)
    ifcopenshell.api.context.add_context(model, context_type="Model")
    return model


def add_walls(model: ifcopenshell.file, count: int) -> list[ifcopenshell.entity_instance]:
    return [ifcopenshell.api.root.create_entity(model, ifc_class="IfcWall", name=f"Wall {i}") for i in range(count)]


def add_task(model, schedule=None, parent=None, name="", identification=None, start=None, products=()):
    task = ifcopenshell.api.sequence.add_task(
        model, work_schedule=schedule, parent_task=parent, name=name, identification=identification
    )
    if start is not None:
        task_time = ifcopenshell.api.sequence.add_task_time(model, task=task)
        ifcopenshell.api.sequence.edit_task_time(model, task_time=task_time, attributes={"ScheduleStart": start})
    for product in products:
        ifcopenshell.api.sequence.assign_product(model, relating_product=product, related_object=task)
    return task


def link(model, predecessor, successor, sequence_type="FINISH_START"):
    return ifcopenshell.api.sequence.assign_sequence(
        model, relating_process=predecessor, related_process=successor, sequence_type=sequence_type
    )


def ordered_names(model, schedule_name=None) -> list[str]:
    return [task.name for task in order_tasks(ifc_task_graph(model, schedule_name))]


# --- the buildingSMART sample --------------------------------------------------------------


@pytest.mark.parametrize("name", ["construction-scheduling-task_IFC4.ifc", "construction-scheduling-task_IFC4X3.ifc"])
def test_sample_slab_is_step_one_and_walls_follow_in_sequence(data_dir, name):
    model = ifcopenshell.open(str(data_dir / name))
    element_ids = [element.GlobalId for element in model.by_type("IfcElement")]
    plan = plan_from_tasks(order_tasks(ifc_task_graph(model)), element_ids)

    by_name = {element.Name: plan.steps[element.GlobalId] for element in model.by_type("IfcElement")}
    assert by_name == {"Slab #1": 1, "Wall #1": 2, "Wall #2": 3, "Wall #3": 4, "Wall #4": 5}
    assert plan.unscheduled == []


def test_sample_root_tasks_are_read(data_dir):
    # ifcopenshell.util.sequence.get_work_schedule_tasks leaves out the root tasks; we must not.
    model = ifcopenshell.open(str(data_dir / "construction-scheduling-task_IFC4.ifc"))
    schedule = read_ifc_schedule(model)
    assert len(schedule.tasks) == len(model.by_type("IfcTask"))


# --- generated schedules -----------------------------------------------------------------


def test_cycle_is_an_error_naming_the_tasks():
    model = new_model()
    schedule = ifcopenshell.api.sequence.add_work_schedule(model, name="S")
    first, second, third = (add_task(model, schedule, name=name, identification=name[0])
                            for name in ("Alpha", "Beta", "Gamma"))
    link(model, first, second)
    link(model, second, third)
    link(model, third, first)
    with pytest.raises(WorkfaceError) as error:
        order_tasks(ifc_task_graph(model))
    message = str(error.value)
    assert "cycle" in message
    for name in ("Alpha", "Beta", "Gamma"):
        assert name in message


def test_sequence_on_a_summary_task_orders_all_its_leaves():
    model = new_model()
    schedule = ifcopenshell.api.sequence.add_work_schedule(model, name="S")
    # Without the link, the dates alone would put the roof leaves first.
    roof = add_task(model, schedule, name="Roof")
    add_task(model, parent=roof, name="Rafters", start="2024-01-01")
    add_task(model, parent=roof, name="Tiles", start="2024-01-02")
    walls = add_task(model, schedule, name="Walls")
    ground = add_task(model, parent=walls, name="Ground floor walls", start="2024-02-01")
    levels = add_task(model, parent=walls, name="Upper walls")
    add_task(model, parent=levels, name="First floor walls", start="2024-02-02")
    link(model, walls, roof)

    names = ordered_names(model)
    assert names == ["Ground floor walls", "First floor walls", "Rafters", "Tiles"]
    assert ground is not None


def test_start_start_link_orders_the_successor_after_its_predecessor():
    model = new_model()
    schedule = ifcopenshell.api.sequence.add_work_schedule(model, name="S")
    scaffold = add_task(model, schedule, name="Scaffold", identification="2")
    masonry = add_task(model, schedule, name="Masonry", identification="1")
    link(model, scaffold, masonry, "START_START")
    assert ordered_names(model) == ["Scaffold", "Masonry"]


def test_undated_tasks_start_when_their_links_allow():
    model = new_model()
    schedule = ifcopenshell.api.sequence.add_work_schedule(model, name="S")
    long_task = add_task(model, schedule, name="Footing", identification="A")
    after = add_task(model, schedule, name="Wall", identification="B")
    alongside = add_task(model, schedule, name="Drain", identification="C")
    free = add_task(model, schedule, name="Site office", identification="D")
    link(model, long_task, after, "FINISH_START")
    link(model, long_task, alongside, "START_START")
    # Footing and Site office both start at the origin (tie broken by Identification); Drain
    # starts with Footing, the Wall one day later.
    assert ordered_names(model) == ["Footing", "Drain", "Site office", "Wall"]
    assert free is not None


def test_equal_dates_are_ordered_by_identification_then_name():
    model = new_model()
    schedule = ifcopenshell.api.sequence.add_work_schedule(model, name="S")
    add_task(model, schedule, name="b", identification="T10", start="2024-03-04")
    add_task(model, schedule, name="c", identification="T2", start="2024-03-04")
    add_task(model, schedule, name="z", identification="T2", start="2024-03-04")
    add_task(model, schedule, name="a", identification="T2", start="2024-03-04")
    add_task(model, schedule, name="early", identification="T99", start="2024-03-01")
    assert ordered_names(model) == ["early", "a", "c", "z", "b"]


def test_product_in_two_tasks_takes_the_step_of_the_first_and_is_reported():
    model = new_model()
    first_wall, second_wall, untouched = add_walls(model, 3)
    schedule = ifcopenshell.api.sequence.add_work_schedule(model, name="S")
    add_task(model, schedule, name="Lay", start="2024-01-01", products=[first_wall, second_wall])
    add_task(model, schedule, name="Finish", start="2024-01-02", products=[second_wall])
    add_task(model, schedule, name="Paperwork", start="2024-01-03")

    ids = [wall.GlobalId for wall in (first_wall, second_wall, untouched)]
    plan = plan_from_tasks(order_tasks(ifc_task_graph(model)), ids)
    assert plan.steps == {first_wall.GlobalId: 1, second_wall.GlobalId: 1}
    assert [task.name for task in plan.shared_products[second_wall.GlobalId]] == ["Lay", "Finish"]
    assert [task.name for task in plan.tasks_without_new_elements] == ["Finish"]
    assert [task.name for task in plan.tasks_without_products] == ["Paperwork"]
    assert plan.unscheduled == [untouched.GlobalId]


def test_unscheduled_elements_go_last_when_asked():
    model = new_model()
    scheduled, loose = add_walls(model, 2)
    schedule = ifcopenshell.api.sequence.add_work_schedule(model, name="S")
    add_task(model, schedule, name="Lay", start="2024-01-01", products=[scheduled])
    plan = plan_from_tasks(order_tasks(ifc_task_graph(model)), [scheduled.GlobalId, loose.GlobalId], unscheduled="last")
    assert plan.steps == {scheduled.GlobalId: 1, loose.GlobalId: 2}


def test_products_related_through_assigns_to_process_count_as_outputs():
    model = new_model()
    (wall,) = add_walls(model, 1)
    schedule = ifcopenshell.api.sequence.add_work_schedule(model, name="S")
    task = add_task(model, schedule, name="Lay")
    ifcopenshell.api.sequence.assign_process(model, relating_process=task, related_object=wall)
    plan = plan_from_tasks(order_tasks(ifc_task_graph(model)), [wall.GlobalId])
    assert plan.steps == {wall.GlobalId: 1}


def test_schedule_is_selected_by_name():
    model = new_model()
    wall, other = add_walls(model, 2)
    wanted = ifcopenshell.api.sequence.add_work_schedule(model, name="Wanted")
    ignored = ifcopenshell.api.sequence.add_work_schedule(model, name="Ignored")
    add_task(model, wanted, name="Mine", products=[wall])
    add_task(model, ignored, name="Theirs", products=[other])
    assert ordered_names(model, "Wanted") == ["Mine"]
    with pytest.raises(WorkfaceError, match="Wanted"):
        ifc_task_graph(model, "Missing")


# --- writing the plan as a work schedule ---------------------------------------------------


def test_write_work_schedule_one_task_per_step_linked_finish_to_start():
    model = new_model()
    walls = add_walls(model, 4)
    steps = {1: walls[:2], 2: [walls[2]], 3: [walls[3]]}
    schedule = write_work_schedule(model, steps, name="Plan", start=datetime.date(2026, 12, 11))

    tasks = [obj for rel in schedule.Controls for obj in rel.RelatedObjects if obj.is_a("IfcTask")]
    assert [task.Identification for task in tasks] == ["1", "2", "3"]
    outputs = [{rel.RelatingProduct for rel in task.HasAssignments if rel.is_a("IfcRelAssignsToProduct")}
               for task in tasks]
    assert outputs == [set(walls[:2]), {walls[2]}, {walls[3]}]
    links = [(rel.RelatingProcess, rel.RelatedProcess, rel.SequenceType) for rel in model.by_type("IfcRelSequence")]
    assert sorted(links, key=lambda link: link[0].Identification) == [
        (tasks[0], tasks[1], "FINISH_START"),
        (tasks[1], tasks[2], "FINISH_START"),
    ]
    # 2026-12-11 is a Friday: the next step falls on Monday.
    days = [task.TaskTime.ScheduleStart[:10] for task in tasks]
    assert days == ["2026-12-11", "2026-12-14", "2026-12-15"]


def test_writing_a_schedule_twice_replaces_it():
    model = new_model()
    walls = add_walls(model, 2)
    write_work_schedule(model, {1: walls}, name="Plan", start=datetime.date(2026, 1, 5))
    write_work_schedule(model, {1: [walls[0]], 2: [walls[1]]}, name="Plan", start=datetime.date(2026, 1, 5))
    assert len(model.by_type("IfcWorkSchedule")) == 1
    assert len(model.by_type("IfcTask")) == 2
    assert len(model.by_type("IfcWorkCalendar")) == 1


@pytest.mark.parametrize("schema", ["IFC4", "IFC4X3"])
def test_written_schedule_derives_back_to_the_same_plan(schema):
    model = new_model(schema)
    walls = add_walls(model, 7)
    steps = {1: walls[:3], 2: [walls[3]], 3: walls[4:6], 4: [walls[6]]}
    write_work_schedule(model, steps, name="Plan", start=datetime.date(2026, 3, 6))

    reopened = ifcopenshell.file.from_string(model.to_string())
    ids = [wall.GlobalId for wall in walls]
    plan = plan_from_tasks(order_tasks(ifc_task_graph(reopened, "Plan")), ids)
    assert plan.steps == {wall.GlobalId: step for step, members in steps.items() for wall in members}


def test_writing_a_schedule_into_ifc2x3_is_a_clear_error():
    model = ifcopenshell.file(schema="IFC2X3")
    wall = model.create_entity("IfcWall", GlobalId=ifcopenshell.guid.new(), Name="Old wall")
    with pytest.raises(WorkfaceError, match="IFC4 or IFC4X3"):
        write_work_schedule(model, {1: [wall]})


def test_task_output_of_an_assembly_builds_its_parts():
    model = new_model()
    wall = ifcopenshell.api.root.create_entity(model, ifc_class="IfcWall", name="Split wall")
    parts = [ifcopenshell.api.root.create_entity(model, ifc_class="IfcBuildingElementPart", name=f"Block {i}")
             for i in range(2)]
    ifcopenshell.api.aggregate.assign_object(model, products=parts, relating_object=wall)
    schedule = ifcopenshell.api.sequence.add_work_schedule(model, name="S")
    add_task(model, schedule, name="Wall", products=[wall])
    plan, _ = derive_schedule_plan(model)
    assert plan.steps == {wall.GlobalId: 1, parts[0].GlobalId: 1, parts[1].GlobalId: 1}
