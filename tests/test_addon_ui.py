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
PANELS = ("WORKFACE_PT_model", "WORKFACE_PT_plan", "WORKFACE_PT_plan_steps", "WORKFACE_PT_photos",
          "WORKFACE_PT_detect", "WORKFACE_PT_results")
#: Tall enough for the sidebar to show every panel of the Workface tab at once.
WINDOW = (1280, 1280)
#: The sidebar's pictures kept for docs/addon.md: the window's screenshots at these moments, cropped to the sidebar.
SIDEBAR_SHOTS = ("screenshot.png", "cancelling.png", "result.png", "steps.png")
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
    # Inputs linked into the run's folder and named relative to it, so the pictures show short paths.
    for name in ("cmu_corner.ifc", "foundation.ifc", "photos"):
        (root / name).symlink_to(sample_dir / name)
    env = dict(os.environ, BLENDER_USER_SCRIPTS=str(root / "scripts"), WORKFACE_VENV=sys.prefix,
               BLENDER_USER_CONFIG=str(root / "config"))
    completed = subprocess.run(
        ["xvfb-run", "-a", "-s", f"-screen 0 {WINDOW[0]}x{WINDOW[1]}x24", "blender", "--factory-startup",
         "--enable-event-simulate", "--addons", "workface_addon", "--python-exit-code", "1", "--python", str(SCRIPT),
         "--", "cmu_corner.ifc", "foundation.ifc", "photos/foundation_built_through_23", "."],
        capture_output=True, text=True, timeout=300, env=env, cwd=root,
    )
    _keep_sidebar_pictures(root)
    return completed, root


def _keep_sidebar_pictures(root: Path) -> None:
    """Crop the screenshots to the sidebar (``sidebar-NAME.png``); copy them to $WORKFACE_ADDON_PICTURES if set.

    docs/addon.md shows these: ``WORKFACE_ADDON_PICTURES=docs/addon pytest tests/test_addon_ui.py`` renews them.
    """
    facts_path = root / "ui.json"
    if not facts_path.is_file():
        return
    from PIL import Image

    x, y, width, height = json.loads(facts_path.read_text())["sidebar"]
    target = os.environ.get("WORKFACE_ADDON_PICTURES")
    for name in SIDEBAR_SHOTS:
        with Image.open(root / name) as window:
            top = window.size[1] - (y + height)
            cropped = window.crop((x, top, x + width, top + height))
        path = root / f"sidebar-{name}"
        cropped.save(path)
        if target:
            Path(target).mkdir(parents=True, exist_ok=True)
            shutil.copy(path, Path(target) / path.name)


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


def test_the_sidebar_pictures_are_kept(ui_run):
    _, root = ui_run
    from PIL import Image

    for name in SIDEBAR_SHOTS:
        with Image.open(root / f"sidebar-{name}") as picture:
            assert picture.size[0] > 150 and picture.size[1] > 600, name


def test_a_screenshot_of_the_window_is_kept(ui_run):
    _, root = ui_run
    screenshot = root / "screenshot.png"
    assert screenshot.is_file() and screenshot.stat().st_size > 10_000
    from PIL import Image

    assert Image.open(screenshot).size == WINDOW


def test_cancel_says_cancelling_at_once_disables_the_button_and_restores_the_scene(ui_run):
    _, root = ui_run
    cancel = json.loads((root / "ui.json").read_text())["cancel"]
    assert cancel["running"], "the detection ran in the background"
    assert not cancel["shown_as_a_render"], "the Simulate panel does not show the detection as its job"
    assert cancel["stage_at_once"] == "cancelling..."
    assert cancel["cancel_enabled_while_cancelling"] is False
    assert cancel["stage"].startswith("cancelled") and "error" not in cancel["stage"]
    assert cancel["after"] == cancel["before"], "the earlier result, its colours and its report files stay"
    assert cancel["before"]["has_result"] and cancel["before"]["current_step"] == 4


def test_the_step_list_reaches_the_last_of_many_steps_and_the_legend_is_drawn(ui_run):
    _, root = ui_run
    facts = json.loads((root / "ui.json").read_text())
    assert facts["steps"] == {"count": 57, "last": 57, "plan_source": "WORK_SCHEDULE"}
    assert 57 in facts["drawn_steps"], "scrolled to its end, the list draws the last step"
    assert facts["legend_rows"] == ["Step 1", "Step 15", "Step 29", "Step 43", "Step 57", "No step"]


def test_enabling_without_an_environment_keeps_blender_running_and_says_what_is_missing(tmp_path):
    scripts = tmp_path / "scripts"
    (scripts / "addons").mkdir(parents=True)
    (scripts / "addons" / "workface_addon").symlink_to(REPO_ROOT / "addon", target_is_directory=True)
    env = dict(os.environ, BLENDER_USER_SCRIPTS=str(scripts), WORKFACE_VENV=str(tmp_path / "no-venv"),
               BLENDER_USER_CONFIG=str(tmp_path / "config"))
    check = (
        "import addon_utils, bpy, sys\n"
        "assert addon_utils.enable('workface_addon', default_set=True) is not None\n"
        "print('setup panel:', hasattr(bpy.types, 'WORKFACE_PT_environment'))\n"
        "print('model panel:', hasattr(bpy.types, 'WORKFACE_PT_model'))\n"
        "print('missing:', sys.modules['workface_addon'].environment.problem())\n"
        f"bpy.context.preferences.addons['workface_addon'].preferences.venv_path = {sys.prefix!r}\n"
        "print('after the path is set:', hasattr(bpy.types, 'WORKFACE_PT_model'))\n"
    )
    completed = subprocess.run(["blender", "-b", "--factory-startup", "--python-exit-code", "1",
                                "--python-expr", check], capture_output=True, text=True, timeout=120, env=env)
    assert completed.returncode == 0, completed.stdout[-2000:] + completed.stderr[-2000:]
    assert "setup panel: True" in completed.stdout and "model panel: False" in completed.stdout
    assert f"missing: no Python 3.11 virtual environment at {tmp_path / 'no-venv'}" in completed.stdout
    assert "after the path is set: True" in completed.stdout
