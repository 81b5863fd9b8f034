"""The real UI: Debian's blender (not -b) under Xvfb starts with the add-on enabled and the Workface tab drawn.

The add-on is installed the way a Blender 3.4 user would: the checkout's ``addon/`` folder linked
into the user scripts' ``addons`` folder as ``workface_addon`` and enabled at start-up (``--addons``). Panel draw errors
are printed by Blender to stderr and fail the test. The window's screenshot is kept as a test
artefact: ``<pytest tmp dir>/.../ui/screenshot.png``.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SCRIPT = REPO_ROOT / "tests" / "blender" / "ui_check.py"
PANELS = ("WORKFACE_PT_model", "WORKFACE_PT_plan", "WORKFACE_PT_photos", "WORKFACE_PT_detect")
DRAW_ERROR_MARKS = ("Traceback", "Python script error", "rna_uiItem", "Error: ")

pytestmark = [pytest.mark.blender, pytest.mark.slow]


@pytest.fixture(scope="module")
def ui_run(tmp_path_factory, sample_dir):
    if shutil.which("blender") is None or shutil.which("xvfb-run") is None:
        pytest.fail("Debian's blender and xvfb-run are needed (make setup installs them)")
    root = tmp_path_factory.mktemp("ui")
    addons = root / "scripts" / "addons"
    addons.mkdir(parents=True)
    (addons / "workface_addon").symlink_to(REPO_ROOT / "addon", target_is_directory=True)
    env = dict(os.environ, BLENDER_USER_SCRIPTS=str(root / "scripts"), WORKFACE_VENV=sys.prefix,
               BLENDER_USER_CONFIG=str(root / "config"))
    completed = subprocess.run(
        ["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", "blender", "--factory-startup", "--enable-event-simulate",
         "--addons", "workface_addon", "--python-exit-code", "1", "--python", str(SCRIPT), "--",
         str(sample_dir / "cmu_corner.ifc"), str(root)],
        capture_output=True, text=True, timeout=300, env=env,
    )
    return completed, root


def test_blender_opens_with_the_addon_enabled_and_the_workface_tab_drawn(ui_run):
    completed, root = ui_run
    assert completed.returncode == 0, completed.stdout[-2000:] + completed.stderr[-2000:]
    facts = json.loads((root / "ui.json").read_text())
    assert facts["enabled_as"] == "workface_addon"
    assert facts["listed"] == ["workface_addon"], "the preferences list the add-on (bl_info is readable)"
    for panel in PANELS:
        assert facts["draw_counts"].get(panel, 0) > 0, f"{panel} never drew: {facts}"


def test_background_jobs_run_off_the_main_thread_and_finish_through_the_timer(ui_run):
    _, root = ui_run
    job = json.loads((root / "ui.json").read_text())["job"]
    job.pop("undo")
    assert job == {"running_after_start": True, "done": True, "work_on_main_thread": False,
                   "done_on_main_thread": True}


def test_undo_of_tagging_restores_the_object_and_the_ifc(ui_run):
    _, root = ui_run
    undo = json.loads((root / "ui.json").read_text())["job"]["undo"]
    assert undo == {"before": 1, "tagged": [9, 9], "undone": [1, 1]}


def test_panels_draw_without_errors(ui_run):
    completed, _ = ui_run
    output = completed.stdout + completed.stderr
    errors = [line for line in output.splitlines() if any(mark in line for mark in DRAW_ERROR_MARKS)]
    assert not errors, "\n".join(errors)


def test_a_screenshot_of_the_window_is_kept(ui_run):
    _, root = ui_run
    screenshot = root / "screenshot.png"
    assert screenshot.is_file() and screenshot.stat().st_size > 10_000
    from PIL import Image

    assert Image.open(screenshot).size == (1280, 800)
