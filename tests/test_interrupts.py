"""Ctrl-C stops a command between two steps of its work: exit 130, no traceback, no half-written report.

The first Ctrl-C asks for a stop, which the next progress report carries out in the main thread,
where no compiled library call runs; a second Ctrl-C stops at once.
"""

import io
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from test_cli_detect import ring_of_cameras

from workface.cli import main
from workface.cli._interrupts import forget_stop_request, stop_was_requested
from workface.cli._progress import ProgressBar
from workface.core.io.camera_files import write_cameras_json
from workface.errors import WorkfaceError
from workface.ifc_tools.elements import load_elements

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def no_stop_asked():
    """No stop asked for, and Ctrl-C raising as in a terminal, even where the suite runs with SIGINT ignored
    (started in the background of a script)."""
    forget_stop_request()
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)
    forget_stop_request()


def with_ctrl_c() -> None:
    """For a child process: Ctrl-C as in a terminal, whatever this process inherited."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def ctrl_c() -> None:
    os.kill(os.getpid(), signal.SIGINT)


def test_a_first_ctrl_c_asks_for_a_stop_that_the_next_progress_report_carries_out():
    reached = []
    with pytest.raises(KeyboardInterrupt), ProgressBar("detect") as progress:
        ctrl_c()
        reached.append("the step under way ends")
        assert stop_was_requested()
        progress(0.5, "visibility")
        reached.append("the next step")
    assert reached == ["the step under way ends"]


def test_a_second_ctrl_c_stops_at_once():
    with pytest.raises(KeyboardInterrupt), ProgressBar("detect"):
        ctrl_c()
        ctrl_c()
        pytest.fail("the second Ctrl-C did not stop the step under way")


def test_a_stop_asked_for_in_the_last_step_stops_before_the_results_are_written():
    with pytest.raises(KeyboardInterrupt), ProgressBar("detect") as progress:
        progress(1.0, "done")
        ctrl_c()


class CtrlCMidWrite(io.FileIO):
    """A file whose first write is interrupted by Ctrl-C, as a progress line on its way to stderr can be."""

    def write(self, data):
        if not stop_was_requested():
            ctrl_c()
        return super().write(data)


def test_a_ctrl_c_arriving_while_stderr_is_written_asks_for_a_stop_and_says_so(monkeypatch):
    read_end, write_end = os.pipe()
    stderr = io.TextIOWrapper(io.BufferedWriter(CtrlCMidWrite(write_end, "w")))
    monkeypatch.setattr(sys, "stderr", stderr)
    with pytest.raises(KeyboardInterrupt), ProgressBar("detect"):
        print("detect: 50% visibility", file=stderr, flush=True)
        assert stop_was_requested()
    stderr.close()
    with os.fdopen(read_end) as written:
        text = written.read()
    assert "stopping after the current step" in text and "detect: 50% visibility" in text


def test_outside_the_work_ctrl_c_stops_at_once():
    with ProgressBar("detect"):
        pass
    with pytest.raises(KeyboardInterrupt):
        ctrl_c()
        pytest.fail("Ctrl-C after the work did not stop the command")


def test_a_batch_stops_at_once_since_its_main_thread_only_waits():
    with pytest.raises(KeyboardInterrupt), ProgressBar("batch", stop_between_steps=False):
        ctrl_c()
        pytest.fail("the batch went on after Ctrl-C")


def test_an_ignored_ctrl_c_stays_ignored():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with ProgressBar("detect") as progress:
            ctrl_c()
            progress(0.5, "visibility")
        assert not stop_was_requested()
    finally:
        signal.signal(signal.SIGINT, previous)


def test_a_bad_progress_interval_is_a_workface_error(monkeypatch):
    monkeypatch.setenv("WORKFACE_PROGRESS_INTERVAL", "soon")
    with pytest.raises(WorkfaceError, match="WORKFACE_PROGRESS_INTERVAL"):
        ProgressBar("detect")


@pytest.mark.slow
def test_ctrl_c_during_detection_exits_130_and_writes_no_report(sample_dir, tmp_path):
    model = sample_dir / "foundation.ifc"
    cameras = write_cameras_json(ring_of_cameras(load_elements(model).bbox.mean(axis=0), 4.0, 1.5),
                                 tmp_path / "cameras.json")
    cloud = tmp_path / "asbuilt.ply"
    assert main(["synth-cloud", str(model), "--built-through", "20", "--cameras", str(cameras), "-o", str(cloud)]) == 0
    report = tmp_path / "report"
    environment = {**os.environ, "WORKFACE_PROGRESS_INTERVAL": "0"}
    process = subprocess.Popen([sys.executable, "-m", "workface", "detect", str(model), "--cloud", str(cloud),
                                "--cameras", str(cameras), "-o", str(report)], cwd=REPO, env=environment,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=with_ctrl_c)
    try:
        lines = []
        for line in process.stderr:
            lines.append(line)
            if line.startswith("detect: ") and "visib" in line:
                process.send_signal(signal.SIGINT)
                break
        lines.extend(process.stderr)
        process.wait(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    stderr = "".join(lines)
    assert process.returncode == 130, stderr
    assert stderr.strip().splitlines()[-1] == "workface: interrupted"
    assert "stopping after the current step" in stderr and "Traceback" not in stderr
    assert not report.exists()
    assert sorted(path.name for path in tmp_path.iterdir()) == ["asbuilt.ply", "cameras.json"]
