"""Render worker processes: one image per process, at most a few at a time.

A worker is either this venv's Python with the ``bpy`` module (``runtime="bpy"``) or a Blender
binary in background mode (``runtime="blender"``, e.g. Debian's ``blender`` 3.4); both run
:mod:`workface.addon.simulator.worker`. Separate processes keep each render's scene apart and
leave the caller's own Blender session (the add-on) untouched.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from workface.errors import WorkfaceError
from workface.interruptible_wait import first_completed

MAX_WORKERS = 2
WORKER_SCRIPT = Path(__file__).resolve().with_name("worker.py")


def default_runtime() -> str:
    """``"blender"`` when called inside a Blender binary, else ``"bpy"``."""
    bpy = sys.modules.get("bpy")
    if bpy is not None and getattr(bpy.app, "binary_path", ""):
        return "blender"
    return "bpy"


def runtime_name(runtime: str) -> str:
    """A label of the runtime for cache keys: which Blender renders changes the pixels."""
    if runtime == "bpy":
        return "bpy-module"
    version = subprocess.run([_blender_binary(), "-b", "--factory-startup", "--version"], capture_output=True,
                             text=True, timeout=120).stdout.splitlines()
    return f"blender-binary {version[0] if version else 'unknown'}"


def worker_command(job_path: Path, runtime: str) -> list[str]:
    """The command line that renders the job in ``job_path``."""
    if runtime == "bpy":
        return [sys.executable, "-m", "workface.addon.simulator.worker", str(job_path)]
    if runtime == "blender":
        return [_blender_binary(), "-b", "--factory-startup", "--python-exit-code", "1",
                "--python", str(WORKER_SCRIPT), "--", str(job_path)]
    raise WorkfaceError(f"unknown render runtime {runtime!r}; choose bpy or blender")


def run_jobs(job_paths: Sequence[Path], runtime: str, workers: int = MAX_WORKERS,
             on_done: Callable[[Path], None] | None = None) -> None:
    """Run every job, ``workers`` at a time; ``on_done(job_path)`` after each success.

    When the caller is interrupted (Ctrl-C, SIGTERM) or a render fails, the renders still running
    are stopped and no more start: the caller's temporary folder can then go, and no orphaned
    render keeps the cores busy.

    Raises
    ------
    RuntimeError
        With the worker's stderr, if a render fails.
    """
    workers = max(1, min(workers, MAX_WORKERS, len(job_paths)))
    processes = _WorkerProcesses()
    # Blender keeps its temporary files in a folder of TMPDIR that only a worker ending normally removes.
    with tempfile.TemporaryDirectory(prefix="workface-render-workers-") as temporary:
        environment = _worker_environment(runtime) | {"TMPDIR": temporary}

        def run(job_path: Path) -> Path:
            returncode, output = processes.run(worker_command(job_path, runtime), environment)
            if returncode != 0:
                tail = "\n".join(output.splitlines()[-25:])
                raise RuntimeError(
                    f"render worker failed for {json.loads(job_path.read_text())['image_name']}:\n{tail}")
            return job_path

        pool = ThreadPoolExecutor(max_workers=workers)
        try:
            pending = {pool.submit(run, job_path) for job_path in job_paths}
            while pending:
                done = first_completed(pending)
                pending -= done
                for future in done:
                    if on_done is not None:
                        on_done(future.result())
        except BaseException:
            processes.stop()
            pool.shutdown(cancel_futures=True)
            raise
        pool.shutdown()


class _WorkerProcesses:
    """The render processes running now; once stopped, it stops them and starts no more."""

    def __init__(self):
        self._lock = threading.Lock()
        self._running: set[subprocess.Popen] = set()
        self._stopped = False

    def run(self, command: list[str], environment: dict) -> tuple[int, str]:
        """Run ``command`` to its end; return its exit code and its stdout followed by its stderr."""
        with self._lock:
            if self._stopped:
                raise RuntimeError("render workers were stopped")
            process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                       env=environment)
            self._running.add(process)
        try:
            stdout, stderr = process.communicate()
        finally:
            with self._lock:
                self._running.discard(process)
        return process.returncode, stdout + stderr

    def stop(self) -> None:
        with self._lock:
            self._stopped = True
            for process in self._running:
                process.terminate()


def threads_per_worker(workers: int) -> int:
    """CPU threads each of ``workers`` concurrent renders may use."""
    return max(1, (os.cpu_count() or 1) // max(1, workers))


def _worker_environment(runtime: str) -> dict:
    environment = dict(os.environ)
    if runtime == "blender" and sys.prefix != sys.base_prefix:
        # Called from the venv: tell the Blender binary's bootstrap where it is.
        environment.setdefault("WORKFACE_VENV", sys.prefix)
    return environment


def _blender_binary() -> str:
    bpy = sys.modules.get("bpy")
    path = getattr(bpy.app, "binary_path", "") if bpy is not None else ""
    path = path or shutil.which("blender")
    if not path:
        raise WorkfaceError("no blender binary found on PATH (install Debian's blender, or use the bpy runtime)")
    return path
