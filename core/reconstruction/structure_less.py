"""COLMAP's structure-less registration, run in a child process under a deadline.

COLMAP registers an image that sees too few of the model's points from its matches with the
registered images alone: a generalised relative pose, estimated by LO-RANSAC. On 8 photos 45 degrees
apart around cmu_corner in the morning light, that registers the eighth photo, 6 cm from where it
was rendered. On the same rig in the evening light, with 1,000 to 2,800 affine SIFT features a photo,
the RANSAC runs up to 100,000 trials of a 6-point solver for each photo it tries: one mapping of the 8
photos took 5.5 minutes, another had not ended after 15, where the mapping without it takes half a
second. COLMAP checks its own runtime limit only between registrations, so this mapping runs in a
child process, which is killed at the deadline; a subprocess, not ``multiprocessing``, because a Dask
worker is a daemon process and may not have children of its own.
"""

import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import pycolmap

from workface.core.progress import ProgressCallback, report

#: The child's options, written by the parent into the child's model folder.
OPTIONS_FILE = "options.pickle"
#: How often the parent looks at the child and reports progress, seconds.
POLL_S = 0.5


def map_structure_less(database_path: Path, photo_dir: Path, model_dir: Path,
                       options: pycolmap.IncrementalPipelineOptions, deadline_s: float,
                       progress: ProgressCallback | None = None) -> pycolmap.Reconstruction | None:
    """Incremental mapping with COLMAP's structure-less registration: the model that registers the most
    images, None when the mapping started no model.

    ``options`` are the mapping's (their ``structure_less_registration_fallback`` is turned on here);
    the child writes its models under ``model_dir``. Raises TimeoutError when the mapping is stopped
    at ``deadline_s`` seconds.
    """
    model_dir.mkdir(parents=True, exist_ok=True)
    options = pickle.loads(pickle.dumps(options))
    options.structure_less_registration_fallback = True
    (model_dir / OPTIONS_FILE).write_bytes(pickle.dumps(options))
    environment = dict(os.environ, PYTHONPATH=os.pathsep.join(path for path in sys.path if path))
    command = [sys.executable, "-m", __name__, str(database_path), str(photo_dir), str(model_dir),
               str(int(deadline_s) + 1)]
    started = time.monotonic()
    child = subprocess.Popen(command, env=environment, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    try:
        while child.poll() is None:
            elapsed = time.monotonic() - started
            if elapsed > deadline_s:
                raise TimeoutError(f"structure-less registration stopped after {deadline_s:.0f} s")
            report(progress, min(elapsed / deadline_s, 1.0),
                   f"sparse: registering the photos left out from their matches alone "
                   f"({elapsed:.0f} s of at most {deadline_s:.0f} s)")
            time.sleep(POLL_S)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    if child.returncode != 0:
        return None
    models = [pycolmap.Reconstruction(path) for path in sorted(model_dir.iterdir()) if path.is_dir()]
    return max(models, key=lambda model: model.num_reg_images(), default=None)


def _run_child(database_path: str, photo_dir: str, model_dir: str, lifetime_s: str) -> None:
    """The child's mapping; SIGALRM's default action ends the child at ``lifetime_s`` should its parent
    die before killing it (where there is SIGALRM: not on Windows)."""
    if hasattr(signal, "alarm"):
        signal.alarm(int(lifetime_s))
    options = pickle.loads((Path(model_dir) / OPTIONS_FILE).read_bytes())
    pycolmap.incremental_mapping(database_path, photo_dir, model_dir, options=options)


if __name__ == "__main__":
    _run_child(*sys.argv[1:])
