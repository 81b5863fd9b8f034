"""Open Blender's real UI with the add-on enabled and the Workface tab showing, then screenshot it.

Run by tests/test_addon_ui.py as ``xvfb-run blender --factory-startup --addons workface_addon
--python ui_check.py -- IFC OUT_DIR`` with BLENDER_USER_SCRIPTS holding ``addons/workface_addon``
(a link to the checkout's addon/ folder), so Blender starts with the add-on enabled as a user
would have it; not ``-b``, because the point is to draw the panels. The script opens the IFC, shows
the sidebar on the Workface tab, lets the window redraw, and writes OUT_DIR/screenshot.png and
OUT_DIR/ui.json (which panels drew, and how often, and how a background job ran). Panel draw
errors go to stderr, where the test looks for them.
"""

import json
import runpy
import sys
import threading
import time
import traceback
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
runpy.run_path(str(REPO_ROOT / "addon" / "site_bootstrap.py"), run_name="<run_path>")

import addon_utils  # noqa: E402
import bpy  # noqa: E402

ifc_path, out_dir = (Path(a) for a in sys.argv[sys.argv.index("--") + 1:])
out_dir.mkdir(parents=True, exist_ok=True)
ADDON_MODULE = "workface_addon"
draw_counts: dict[str, int] = {}
job: dict = {}
REDRAWS = 3


def count_draws(panel_class):
    draw = panel_class.draw

    def counted(self, context):
        draw_counts[panel_class.__name__] = draw_counts.get(panel_class.__name__, 0) + 1
        draw(self, context)

    panel_class.draw = counted


def sidebar():
    """The 3D View and its sidebar region, with the sidebar shown."""
    for area in bpy.context.screen.areas:
        if area.type == "VIEW_3D":
            area.spaces.active.show_region_ui = True
            area.tag_redraw()
            return area, next(region for region in area.regions if region.type == "UI")
    raise SystemExit("no 3D View in the startup screen")


def click_tabs(region, attempt: int) -> None:
    """Click the sidebar's tab strip (its right edge) at the ``attempt``-th height from the top.

    Blender 3.4 has no ``Region.active_panel_category``, so the tab is chosen the way a user
    does, with simulated events (``--enable-event-simulate``), until the Workface panels draw.
    """
    window = bpy.context.window_manager.windows[0]
    x = region.x + region.width - 10
    y = region.y + region.height - 20 - TAB_PITCH * attempt
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    window.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    window.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)


def start_background_job(job: dict) -> None:
    """A real job through the add-on's runner: it must run off the main thread and finish through the timer."""
    background_job = ADDON.background_job

    def work(progress):
        for index in range(4):
            progress(index / 4, f"stage {index}")
            time.sleep(0.2)
        return threading.current_thread() is threading.main_thread()

    def done(on_main_thread_in_work):
        job.update(done=True, work_on_main_thread=on_main_thread_in_work,
                   done_on_main_thread=threading.current_thread() is threading.main_thread())

    background_job.start(work, on_done=done, on_error=lambda message: job.update(done=True, error=message))
    job["running_after_start"] = background_job.is_running()


def tag_and_undo() -> dict:
    """Tag one element with step 9 through the operator, undo, and read the object and IFC steps back."""
    from workface.ifc_tools import tags

    model_session = ADDON.model_session

    scene = bpy.context.scene
    element = min(model_session.current().element_objects(scene), key=lambda o: o.workface.step)
    name, global_id, before = element.name, element.workface.global_id, element.workface.step
    for obj in scene.objects:
        obj.select_set(obj == element)
    scene.workface.use_next_step = False
    scene.workface.step_value = 9
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    with bpy.context.temp_override(window=window, screen=window.screen, area=area):
        bpy.ops.ed.undo_push(message="before tagging")
        # Called from Python, an operator pushes an undo step only when asked to (the UI always asks).
        bpy.ops.workface.set_step("EXEC_DEFAULT", True)
        model = model_session.current().get(scene)
        tagged = (bpy.data.objects[name].workface.step, tags.get_step(model.by_guid(global_id)))
        bpy.ops.ed.undo()
    model = model_session.current().get(bpy.context.scene)
    # Undo replaced the objects: look the element up again by name.
    undone = (bpy.data.objects[name].workface.step, tags.get_step(model.by_guid(global_id)))
    return {"before": before, "tagged": list(tagged), "undone": list(undone)}


def show_a_result(scene) -> None:
    """Fill the Detect panel's result fields, so that its result branch is drawn too."""
    props = scene.workface
    props.has_result, props.current_step, props.step_count = True, 4, 10
    item = props.deliveries.add()
    item.material, item.count = "CMU", 1


TAB_PITCH = 12
MAX_ATTEMPTS = 40


def step():
    """The timer: a failure quits Blender (with the traceback on stderr) instead of leaving it open."""
    try:
        return advance()
    except Exception:
        traceback.print_exc()
        bpy.ops.wm.quit_blender()
        return None


def advance(state={"ticks": 0, "attempt": 0, "drawn_at": None, "result_at": 0}):
    state["ticks"] += 1
    area, region = sidebar()
    if hasattr(region, "active_panel_category"):
        region.active_panel_category = "Workface"
    drawn = "WORKFACE_PT_model" in draw_counts
    if not drawn and state["ticks"] > 2 and state["attempt"] < MAX_ATTEMPTS:
        click_tabs(region, state["attempt"])
        state["attempt"] += 1
        return 0.3
    if drawn and state["drawn_at"] is None:
        state["drawn_at"] = state["ticks"]
        start_background_job(job)
    if drawn and not job.get("done"):
        return 0.3
    if drawn and "undo" not in job:
        job["undo"] = tag_and_undo()
        show_a_result(bpy.context.scene)
        state["result_at"] = state["ticks"]
    if state["drawn_at"] is None and state["attempt"] < MAX_ATTEMPTS or (
            state["drawn_at"] is not None and state["ticks"] < state["result_at"] + REDRAWS):
        return 0.3
    window = bpy.context.window_manager.windows[0]
    with bpy.context.temp_override(window=window, screen=window.screen):
        bpy.ops.screen.screenshot(filepath=str(out_dir / "screenshot.png"))
    (out_dir / "ui.json").write_text(json.dumps({"draw_counts": draw_counts, "blender": bpy.app.version_string,
                                                 "enabled_as": ADDON.__name__,
                                                 "listed": [m.__name__ for m in addon_utils.modules()
                                                            if m.bl_info.get("name") == "Workface"],
                                                 "job": job}))
    bpy.ops.wm.quit_blender()
    return None


assert hasattr(bpy.types, "WORKFACE_PT_model"), "the add-on is not enabled"
# The add-on Blender loaded (as ``workface_addon``), not a second copy imported as ``workface.addon``.
ADDON = sys.modules[ADDON_MODULE]
panels = ADDON.panels

for panel in panels.CLASSES:
    count_draws(panel)

# The startup cube would hide the model, which sits at the origin.
for name in ("Cube",):
    if name in bpy.data.objects:
        bpy.data.objects.remove(bpy.data.objects[name])
assert bpy.ops.workface.open_ifc(filepath=str(ifc_path)) == {"FINISHED"}
bpy.context.preferences.view.show_splash = False
bpy.app.timers.register(step, first_interval=0.5)
