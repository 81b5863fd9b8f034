"""Shared fixtures: where the test data is, and how to run Debian's blender binary."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from render_fixtures import SLOW_FIXTURES as RENDER_FIXTURES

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


#: The fixtures here that run Debian's blender binary: their tests are marked ``blender`` (and so ``slow``).
BLENDER_FIXTURES = frozenset({"blender"})
#: A test not marked ``slow`` that takes longer than this (setup, call and teardown) is listed at the end of
#: the run: it belongs in the slow tier, which keeps ``make test-fast`` (``-m "not slow"``) under 2 minutes.
FAST_TEST_BUDGET_S = 2.0


@pytest.hookimpl(tryfirst=True)  # before ``-m`` deselects by marker
def pytest_collection_modifyitems(items):
    """Mark ``slow`` every test that renders, reconstructs or runs blender, from the fixtures it requests.

    ``fixturenames`` is the closure, so a test reaches these fixtures through any fixture of its own too.
    """
    for item in items:
        fixtures = set(item.fixturenames) if hasattr(item, "fixturenames") else set()
        if fixtures & BLENDER_FIXTURES:
            item.add_marker(pytest.mark.blender)
        if item.get_closest_marker("blender") or item.get_closest_marker("extended") or fixtures & RENDER_FIXTURES:
            item.add_marker(pytest.mark.slow)


class FastTestBudget:
    """Lists the tests outside the slow tier that took longer than ``FAST_TEST_BUDGET_S``."""

    def __init__(self):
        self.fast: set[str] = set()
        self.durations: dict[str, float] = {}

    def pytest_collection_finish(self, session):
        self.fast = {item.nodeid for item in session.items if item.get_closest_marker("slow") is None}

    def pytest_runtest_logreport(self, report):
        if report.nodeid in self.fast:
            self.durations[report.nodeid] = self.durations.get(report.nodeid, 0.0) + report.duration

    def pytest_terminal_summary(self, terminalreporter):
        over = sorted(((duration, nodeid) for nodeid, duration in self.durations.items()
                       if duration > FAST_TEST_BUDGET_S), reverse=True)
        if over:
            terminalreporter.write_sep("=", f"{len(over)} tests not marked slow took over {FAST_TEST_BUDGET_S:g} s: "
                                            "mark them slow", yellow=True)
            for duration, nodeid in over:
                terminalreporter.write_line(f"{duration:6.2f}s {nodeid}")


def pytest_configure(config):
    config.pluginmanager.register(FastTestBudget(), "workface-fast-test-budget")


@pytest.fixture(scope="module")
def addon():
    """The add-on registered in the bpy module, in factory settings, for one test module."""
    import bpy

    import workface.addon

    bpy.ops.wm.read_factory_settings(use_empty=True)
    workface.addon.register()
    yield
    workface.addon.unregister()
    bpy.ops.wm.read_factory_settings(use_empty=True)
