"""``workface detect`` on the plan's task graph: task states in the report, progress written into IfcTaskTime.

A linear plan is a chain of tasks: on cmu_corner (whose schedule is one task per step) the task
states must say exactly what the board says. Bad schedules and dates are refused before anything
is written.
"""

import datetime
import hashlib
import json

import ifcopenshell
import ifcopenshell.guid
import pytest
from test_cli_detect import ring_of_cameras

from workface.cli import main
from workface.core.io.camera_files import write_cameras_json
from workface.errors import WorkfaceError
from workface.ifc_tools.elements import load_elements
from workface.ifc_tools.model_io import open_ifc, save_ifc_atomic
from workface.ifc_tools.task_progress import TaskProgress, write_task_progress


@pytest.fixture(scope="module")
def corner(sample_dir, tmp_path_factory):
    """cmu_corner, ring cameras and a cloud built through step 4."""
    model = sample_dir / "cmu_corner.ifc"
    folder = tmp_path_factory.mktemp("corner")
    cameras = write_cameras_json(ring_of_cameras(load_elements(model).bbox.mean(axis=0), 2.0, 1.0),
                                 folder / "cameras.json")
    cloud = folder / "asbuilt.ply"
    assert main(["synth-cloud", str(model), "--built-through", "4", "--cameras", str(cameras), "-o", str(cloud)]) == 0
    return model, cameras, cloud


def detect(corner, out, *options):
    model, cameras, cloud = corner
    return main(["detect", str(model), "--cloud", str(cloud), "--cameras", str(cameras), "-o", str(out), *options])


def step_tasks(model_path):
    """The IfcTasks of the model's schedule in step order."""
    model = open_ifc(model_path)
    return sorted(model.by_type("IfcTask"), key=lambda task: int(task.Identification or 0))


def test_a_linear_plan_reports_one_task_per_step(corner, tmp_path):
    assert detect(corner, tmp_path / "report") == 0
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    tasks = step_tasks(corner[0])
    assert [entry["id"] for entry in report["tasks"]] == [task.GlobalId for task in tasks]
    assert [entry["state"] for entry in report["tasks"]] == ["complete"] * 4 + ["not_started"] * 6
    assert report["current_step"] == 5
    assert report["frontier"] == [tasks[4].GlobalId]
    assert {entry["task"] for entry in report["deliver"]} == {tasks[4].GlobalId}
    assert report["out_of_sequence"] == []
    assert report["task_graph"]["source"] == "schedule" and report["task_graph"]["chain"]
    assert (tmp_path / "report" / "tasks.png").stat().st_size > 0


def test_the_steps_give_the_same_states_as_the_schedule_they_were_written_from(corner, tmp_path):
    assert detect(corner, tmp_path / "schedule") == 0
    assert detect(corner, tmp_path / "steps", "--task-graph", "steps") == 0
    by_schedule, by_steps = (json.loads((tmp_path / name / "report.json").read_text())
                             for name in ("schedule", "steps"))
    assert [entry["id"] for entry in by_steps["tasks"]] == [f"step-{step}" for step in range(1, 11)]
    assert [entry["state"] for entry in by_steps["tasks"]] == [entry["state"] for entry in by_schedule["tasks"]]
    assert by_steps["frontier"] == ["step-5"]


def test_a_capture_date_writes_the_progress_into_a_copy_of_the_schedule(corner, tmp_path):
    before = hashlib.sha256(corner[0].read_bytes()).hexdigest()
    assert detect(corner, tmp_path / "report", "--date", "2026-03-02") == 0
    assert hashlib.sha256(corner[0].read_bytes()).hexdigest() == before
    tasks = step_tasks(tmp_path / "report" / "model.ifc")
    for task in tasks[:4]:
        assert task.TaskTime.Completion == 1.0
        assert task.TaskTime.ActualFinish.startswith("2026-03-02")
    for task in tasks[4:]:
        assert task.TaskTime.ActualFinish is None and task.TaskTime.Completion is None
    assert all(task.TaskTime.StatusTime.startswith("2026-03-02") for task in tasks)
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    assert report["task_graph"]["capture_date"] == "2026-03-02"


def assert_refused(capsys, out, message):
    error = capsys.readouterr().err
    assert error.startswith("workface: error: ") and message in error and "Traceback" not in error
    assert not out.exists()


def test_a_capture_date_without_a_schedule_is_refused(corner, tmp_path, capsys):
    assert detect(corner, tmp_path / "report", "--task-graph", "steps", "--date", "2026-03-02") == 2
    assert_refused(capsys, tmp_path / "report", "has none for its planned elements")


def test_a_schedule_with_a_cycle_is_refused_naming_its_tasks(corner, tmp_path, capsys):
    model = open_ifc(corner[0])
    tasks = sorted(model.by_type("IfcTask"), key=lambda task: int(task.Identification))
    # Written directly: ifcopenshell.api.sequence refuses to cascade the dates of a cycle.
    model.createIfcRelSequence(ifcopenshell.guid.new(), RelatingProcess=tasks[-1], RelatedProcess=tasks[0],
                               SequenceType="FINISH_START")
    cyclic = save_ifc_atomic(model, tmp_path / "cyclic.ifc", backup=False)
    assert main(["detect", str(cyclic), "--cloud", str(corner[2]), "--cameras", str(corner[1]),
                 "-o", str(tmp_path / "report"), "--task-graph", "schedule"]) == 2
    assert_refused(capsys, tmp_path / "report", "cycle")


def test_a_malformed_date_is_refused(corner, tmp_path, capsys):
    with pytest.raises(SystemExit) as raised:
        detect(corner, tmp_path / "report", "--date", "2026-13-40")
    assert raised.value.code == 2
    assert "is not a date" in capsys.readouterr().err


def test_progress_for_an_unknown_task_writes_nothing(corner):
    model = open_ifc(corner[0])
    first = step_tasks(corner[0])[0].GlobalId
    with pytest.raises(WorkfaceError, match="no IfcTask 0000000000000000000000"):
        write_task_progress(model, [TaskProgress(first, "complete", 1.0),
                                    TaskProgress("0000000000000000000000", "complete", 1.0)], datetime.date(2026, 3, 2))
    assert model.by_guid(first).TaskTime.Completion is None
