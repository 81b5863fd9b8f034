"""Shared fixtures: where the test data is, and how to run Debian's blender binary."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest_plugins = ["render_fixtures"]

REPO_ROOT = Path(__file__).resolve().parents[1]
DATA_DIR = REPO_ROOT / "tests" / "data"
SAMPLE_DIR = REPO_ROOT / "sample_models"
BLENDER_SCRIPTS = REPO_ROOT / "tests" / "blender"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return DATA_DIR


@pytest.fixture(scope="session")
def sample_dir() -> Path:
    return SAMPLE_DIR


def run_blender(script: Path, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run ``blender -b --factory-startup --python-exit-code 1 --python SCRIPT -- ARGS``.

    The script is expected to start with ``runpy.run_path(<repo>/addon/site_bootstrap.py)``
    so that it sees this project's virtual environment.
    """
    blender = shutil.which("blender")
    if blender is None:
        pytest.fail("Debian's blender binary is not installed (make setup installs it)")
    env = dict(os.environ, WORKFACE_VENV=str(Path(sys.prefix)))
    return subprocess.run(
        [blender, "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script), "--", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


@pytest.fixture(scope="session")
def blender():
    return run_blender
