"""When the system refuses a file (permissions, a full disk, a closed pipe) the command says so in one line.

Every case runs ``workface`` as a user would, in a child process (``user_processes``): exit code 2,
one ``workface: error:`` line naming the file and the reason, no traceback, and the user's files
as they were.
"""

import shutil
import subprocess
import sys

import pytest
from user_processes import assert_one_error_line, run_as_user

MODEL = "construction-scheduling-task_IFC4.ifc"
SLAB_ID = "20WrgxqpbDtferON_k1P2X"
MS_PROJECT = "schependomlaan-msproject.xml"


@pytest.fixture
def model_path(data_dir, tmp_path):
    folder = tmp_path / "site"
    folder.mkdir()
    return shutil.copy(data_dir / MODEL, folder / MODEL)


def test_an_unreadable_model_is_one_error_line(model_path):
    model_path.chmod(0)
    result = run_as_user("info", str(model_path))
    assert_one_error_line(result, str(model_path), "Permission denied")


def test_an_unreadable_plan_csv_is_one_error_line_and_the_model_is_kept(model_path, tmp_path):
    plan = tmp_path / "plan.csv"
    plan.write_text(f"ID,Step\n{SLAB_ID},1\n")
    plan.chmod(0)
    original = model_path.read_bytes()
    assert_one_error_line(run_as_user("plan", "import", str(model_path), str(plan)), str(plan), "Permission denied")
    assert model_path.read_bytes() == original


def test_an_unreadable_ms_project_file_is_one_error_line(data_dir, tmp_path):
    schedule = shutil.copy(data_dir / "schedules" / MS_PROJECT, tmp_path / MS_PROJECT)
    schedule.chmod(0)
    assert_one_error_line(run_as_user("plan", "tasks", "--msp", str(schedule)), str(schedule), "Permission denied")


def test_tagging_in_a_read_only_folder_is_one_error_line_and_changes_nothing(model_path):
    original = model_path.read_bytes()
    model_path.parent.chmod(0o555)
    try:
        result = run_as_user("tag", str(model_path), "--step", "1", "--ids", SLAB_ID)
    finally:
        model_path.parent.chmod(0o755)
    assert_one_error_line(result, str(model_path), "Permission denied")
    assert model_path.read_bytes() == original
    assert [path.name for path in model_path.parent.iterdir()] == [MODEL]


def test_a_full_disk_while_tagging_is_one_error_line_and_keeps_the_model(model_path):
    original = model_path.read_bytes()
    result = run_as_user("tag", str(model_path), "--step", "1", "--ids", SLAB_ID, file_size_limit=4096)
    assert_one_error_line(result, str(model_path), "cannot write the model", "File too large")
    assert model_path.read_bytes() == original
    assert [path.name for path in model_path.parent.iterdir()] == [MODEL]


def test_a_full_disk_behind_stdout_is_one_error_line(data_dir):
    # /dev/full accepts the open and refuses every write with ENOSPC, as a full disk does.
    with open("/dev/full", "w") as full:
        result = run_as_user("plan", "tasks", "--msp", str(data_dir / "schedules" / MS_PROJECT), stdout=full)
    assert_one_error_line(result, "No space left on device")


def test_a_reader_that_stops_early_ends_the_command_quietly(data_dir):
    # As `workface plan tasks --msp FILE | head -1` once head has exited: the pipe's reading end is closed.
    command = [sys.executable, "-m", "workface", "plan", "tasks", "--msp", str(data_dir / "schedules" / MS_PROJECT)]
    run = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run.stdout.close()
    stderr = run.stderr.read()
    assert run.wait(timeout=120) == 141  # 128 + SIGPIPE, what the shell reports for a tool the pipe stopped
    assert stderr == ""
