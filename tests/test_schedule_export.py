"""The model's schedule out to MS Project XML and P6 XML through ifc4d, with the progress detection wrote."""

import datetime
import shutil
import xml.etree.ElementTree as ElementTree

import ifcopenshell
import ifcopenshell.api.sequence
import pytest

from workface.cli import main
from workface.errors import WorkfaceError
from workface.ifc_tools.model_io import open_ifc
from workface.ifc_tools.schedule_export import export_schedule
from workface.ifc_tools.schedule_graph import read_ifc_schedule
from workface.ifc_tools.schedule_import import import_schedule, read_schedule
from workface.ifc_tools.task_progress import COMPLETE, IN_PROGRESS, TaskProgress, write_task_progress

MSP = "{http://schemas.microsoft.com/project}"
CAPTURE = datetime.date(2025, 6, 11)


@pytest.fixture(scope="module")
def house(sample_dir):
    return open_ifc(sample_dir / "house.ifc")


def shape(schedule):
    """Leaf tasks with their dates, the nesting and the links, all by task name."""
    names = {task.key: task.name for task in schedule.tasks}
    parents = {task.parent for task in schedule.tasks}
    leaves = {(task.name, task.start, task.finish) for task in schedule.tasks if task.key not in parents}
    nesting = sorted((names.get(task.parent, ""), task.name) for task in schedule.tasks)
    links = sorted((names[link.predecessor], names[link.successor], link.sequence_type, link.lag)
                   for link in schedule.links)
    return leaves, nesting, links


def test_ifc_to_ms_project_and_back_keeps_tasks_links_and_dates(house, tmp_path):
    path = tmp_path / "house.xml"
    assert export_schedule(house, path, "msp") == 51
    before, after = shape(read_ifc_schedule(house, "House schedule")), shape(read_schedule(path))
    assert after == before
    # The task's Identification travels as MS Project's OutlineNumber.
    identifications = sorted(task.Identification for task in import_schedule(path).model.by_type("IfcTask"))
    assert identifications == sorted(task.Identification for task in house.by_type("IfcTask"))
    # 96 finish-to-start links and 16 start-to-start links with a lag of two working days.
    assert sum(1 for link in after[2] if link[2:] == ("START_START", datetime.timedelta(days=2))) == 16
    assert len(after[2]) == 112


def test_ifc_to_p6_and_back_keeps_the_leaf_tasks_links_and_dates(house, tmp_path):
    path = tmp_path / "house_p6.xml"
    export_schedule(house, path, "p6")
    before, after = shape(read_ifc_schedule(house, "House schedule")), shape(read_schedule(path))
    assert after[0] == before[0]
    assert after[2] == before[2]


@pytest.fixture
def captured(data_dir):
    """The buildingSMART 4D sample after a capture: the slab complete, the first wall 40 % built."""
    model = open_ifc(data_dir / "construction-scheduling-task_IFC4.ifc")
    tasks = {task.Name: task for task in model.by_type("IfcTask")}
    write_task_progress(model, [TaskProgress(tasks["Slab #1"].GlobalId, COMPLETE, 1.0),
                                TaskProgress(tasks["Wall #1"].GlobalId, IN_PROGRESS, 0.4)], CAPTURE)
    return model


def test_ms_project_gets_the_actual_dates_percent_complete_and_the_status_date(captured, tmp_path):
    path = tmp_path / "progress.xml"
    export_schedule(captured, path, "msp")
    root = ElementTree.parse(path).getroot()
    tasks = {task.findtext(f"{MSP}Name"): task for task in root.iter(f"{MSP}Task")}
    assert tasks["Slab #1"].findtext(f"{MSP}ActualFinish") == "2025-06-11T17:00:00"
    assert tasks["Slab #1"].findtext(f"{MSP}PercentComplete") == "100"
    assert tasks["Wall #1"].findtext(f"{MSP}ActualStart") == "2025-06-11T17:00:00"
    assert tasks["Wall #1"].findtext(f"{MSP}ActualFinish") is None
    assert tasks["Wall #1"].findtext(f"{MSP}PercentComplete") == "40"
    assert tasks["Wall #2"].findtext(f"{MSP}PercentComplete") == "0"
    assert root.findtext(f"{MSP}StatusDate") == "2025-06-11T17:00:00"
    assert [level.text for level in root.iter(f"{MSP}OutlineLevel")][:3] == ["1", "2", "3"]


@pytest.mark.parametrize("export_format", ["msp", "p6"])
def test_the_progress_comes_back_through_ifc4d_into_ifc_task_time(captured, tmp_path, export_format):
    path = tmp_path / f"progress_{export_format}.xml"
    export_schedule(captured, path, export_format)
    times = {task.Name: task.TaskTime for task in import_schedule(path).model.by_type("IfcTask") if task.TaskTime}
    assert (times["Slab #1"].ActualFinish, times["Slab #1"].Completion) == ("2025-06-11T17:00:00", 1.0)
    assert (times["Wall #1"].ActualStart, times["Wall #1"].Completion) == ("2025-06-11T17:00:00", 0.4)
    assert times["Wall #2"].ActualStart is None and times["Wall #2"].Completion is None


def test_p6_gets_the_status_and_the_data_date(captured, tmp_path):
    path = tmp_path / "progress_p6.xml"
    export_schedule(captured, path, "p6")
    root = ElementTree.parse(path).getroot()
    namespace = root.tag[: root.tag.index("}") + 1]
    status = {activity.findtext(f"{namespace}Name"): activity.findtext(f"{namespace}Status")
              for activity in root.iter(f"{namespace}Activity")}
    assert (status["Slab #1"], status["Wall #1"], status["Wall #2"]) == ("Completed", "In Progress", "Not Started")
    assert root.find(f"{namespace}Project").findtext(f"{namespace}DataDate") == "2025-06-11T17:00:00"


def test_a_percentage_lag_goes_out_as_one_and_the_model_keeps_its_lags(tmp_path):
    schedule = tmp_path / "lag.xml"
    schedule.write_text(
        '<Project xmlns="http://schemas.microsoft.com/project"><Name>Site</Name><Tasks>'
        "<Task><UID>1</UID><Name>Footing</Name><Start>2024-01-08T08:00:00</Start><Finish>2024-01-12T17:00:00</Finish>"
        "<Duration>PT40H0M0S</Duration></Task>"
        "<Task><UID>2</UID><Name>Walls</Name><Start>2024-01-10T08:00:00</Start><Finish>2024-01-10T17:00:00</Finish>"
        "<PredecessorLink><PredecessorUID>1</PredecessorUID><Type>1</Type><LinkLag>50</LinkLag>"
        "<LagFormat>19</LagFormat></PredecessorLink></Task></Tasks></Project>")
    model = import_schedule(schedule).model
    out = tmp_path / "out.xml"
    export_schedule(model, out, "msp")
    link = next(ElementTree.parse(out).getroot().iter(f"{MSP}PredecessorLink"))
    assert (link.findtext(f"{MSP}LinkLag"), link.findtext(f"{MSP}LagFormat")) == ("50", "19")
    assert [link.lag for link in read_schedule(out).links] == [0.5]
    assert model.by_type("IfcRelSequence")[0].TimeLag.LagValue.wrappedValue == 0.5
    # P6 has no percentage lag: half of the footing's 40 working hours.
    export_schedule(model, tmp_path / "out_p6.xml", "p6")
    root = ElementTree.parse(tmp_path / "out_p6.xml").getroot()
    assert next(root.iter(f"{root.tag[: root.tag.index('}') + 1]}Lag")).text == "20"


def test_export_schedule_command_writes_the_file_and_refuses_a_vague_choice(captured, data_dir, tmp_path, capsys):
    model = tmp_path / "captured.ifc"
    captured.write(str(model))
    out = tmp_path / "for_the_planner.xml"
    assert main(["plan", "export-schedule", str(model), "--format", "msp", "-o", str(out)]) == 0
    assert "8 tasks written" in capsys.readouterr().err and out.is_file()
    two = tmp_path / "two.ifc"
    shutil.copy(model, two)
    with_second = ifcopenshell.open(two)
    ifcopenshell.api.sequence.add_work_schedule(with_second, name="Second")
    with_second.write(str(two))
    refused = tmp_path / "refused.xml"
    assert main(["plan", "export-schedule", str(two), "--format", "p6", "-o", str(refused)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("workface: error: the model has 2 work schedules") and "--schedule" in err
    assert not refused.exists()


def test_a_model_without_a_schedule_is_a_user_error(sample_dir, tmp_path):
    model = ifcopenshell.open(sample_dir / "cmu_corner.ifc")
    for schedule in model.by_type("IfcWorkSchedule"):
        model.remove(schedule)
    with pytest.raises(WorkfaceError, match="no work schedule"):
        export_schedule(model, tmp_path / "none.xml", "msp")
    assert not (tmp_path / "none.xml").exists()
