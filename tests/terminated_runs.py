"""Run a ``workface`` command and send it SIGTERM once it renders, as a batch scheduler would stop it."""

import ctypes
import os
import signal
import subprocess
import sys
import time
from pathlib import Path


def render_jobs_running(temporary: Path) -> set[str]:
    """The folders (``render_0000`` ...) of the render workers running on jobs under ``temporary``."""
    jobs = set()
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            arguments = cmdline.read_bytes().decode(errors="replace").split("\0")
        except OSError:
            continue
        jobs.update(Path(argument).parent.name for argument in arguments
                    if argument.startswith(f"{temporary}/workface-render-") and argument.endswith("job.json"))
    return jobs


def blender_has_begun(temporary: Path) -> bool:
    """Whether a render worker's Blender has made its temporary folder (``blender_*``) under ``temporary``."""
    try:
        return any(path.name.startswith("blender_") for path in temporary.rglob("*"))
    except OSError:
        return False


def terminate_thread(pid: int, thread_id: int) -> None:
    """Send SIGTERM to the thread ``thread_id`` of process ``pid``, as the kernel may hand a process's signal."""
    tgkill = ctypes.CDLL(None, use_errno=True).tgkill
    if tgkill(pid, thread_id, signal.SIGTERM) != 0:
        raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()))


def terminated_once_rendering(arguments: list[str], temporary: Path, render_cache: Path,
                              timeout: float = 60, to_main_thread: bool = True) -> tuple[int, str]:
    """Run ``workface *arguments`` with ``temporary`` as its TMPDIR and an empty ``render_cache`` (so
    it renders), SIGTERM it once a render worker's Blender has begun, and return its exit code and
    stderr; fail if it has not ended ``timeout`` s later.

    ``to_main_thread=False`` sends the signal to the newest of its other threads instead.
    """
    temporary.mkdir(parents=True, exist_ok=True)
    command = [sys.executable, "-m", "workface", *arguments]
    environment = {**os.environ, "TMPDIR": str(temporary), "WORKFACE_RENDER_CACHE": str(render_cache)}
    run = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=environment,
                           start_new_session=True)
    try:
        deadline = time.monotonic() + 180
        while not (render_jobs_running(temporary) and blender_has_begun(temporary)) and time.monotonic() < deadline:
            assert run.poll() is None, run.communicate()[1]
            time.sleep(0.1)
        assert render_jobs_running(temporary), "no render worker started"
        if to_main_thread:
            run.send_signal(signal.SIGTERM)
        else:
            others = [int(task.name) for task in Path(f"/proc/{run.pid}/task").iterdir() if int(task.name) != run.pid]
            terminate_thread(run.pid, max(others))
        _, stderr = run.communicate(timeout=timeout)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
    return run.returncode, stderr


def assert_ended_as_terminated(returncode: int, stderr: str, temporary: Path) -> None:
    """A terminated run exits with 128 + SIGTERM and one line, no traceback, and leaves no render
    worker running and nothing in its TMPDIR ``temporary``."""
    assert returncode == 128 + signal.SIGTERM, stderr
    assert stderr.strip().splitlines()[-1] == "workface: terminated", stderr
    assert "Traceback" not in stderr, stderr
    assert render_jobs_running(temporary) == set()
    assert list(temporary.iterdir()) == []
