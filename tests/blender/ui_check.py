"""Open Blender's real UI with the add-on enabled and the Workface tab showing, then screenshot it.

Run by tests/test_addon_ui.py as ``xvfb-run blender --factory-startup --addons workface_addon
--python ui_check.py -- IFC BIG_IFC PHOTOS OUT_DIR`` with BLENDER_USER_SCRIPTS holding ``addons/workface_addon``
(a link to the checkout's addon/ folder), so Blender starts with the add-on enabled as a user
would have it; not ``-b``, because the point is to draw the panels. The script opens the IFC, shows
the sidebar on the Workface tab, lets the window redraw, and writes OUT_DIR/screenshot.png and
OUT_DIR/ui.json (which panels drew, and how often, and how a background job ran). Then it shows an
earlier result (colours, report folder), starts a real detection on PHOTOS and cancels it, and
records what the panel said and what was left; opens BIG_IFC (more steps than a panel has room
for), scrolls the step list to its last step, colours by step and records the steps and legend
rows drawn. Panel draw errors go to stderr, where the test looks for them.
"""

import hashlib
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

ifc_path, big_ifc_path, photos_dir, out_dir = (Path(a) for a in sys.argv[sys.argv.index("--") + 1:])
out_dir.mkdir(parents=True, exist_ok=True)
ADDON_MODULE = "workface_addon"
draw_counts: dict[str, int] = {}
job: dict = {}
REDRAWS = 3
drawn_steps: set[int] = set()
legend_rows: list[str] = []
cancel: dict = {}
shots: list[str] = []
steps: dict = {}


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


def scroll_sidebar(region, down: bool, notches: int = 60) -> None:
    """Scroll the sidebar with the mouse wheel, as a user does to reach the panels below."""
    window = bpy.context.window_manager.windows[0]
    x, y = region.x + region.width // 2, region.y + region.height // 2
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    for _ in range(notches):
        window.event_simulate(type="WHEELDOWNMOUSE" if down else "WHEELUPMOUSE", value="PRESS", x=x, y=y)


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
    props.bcf_path, props.bcf_topic_count = str(out_dir / "report" / "progress.bcf"), 1


def count_drawn_steps(list_class):
    draw_item = list_class.draw_item

    def counted(self, context, layout, data, item, icon, active_data, active_propname, index=0, flt_flag=0):
        drawn_steps.add(item.step)
        draw_item(self, context, layout, data, item, icon, active_data, active_propname, index, flt_flag)

    list_class.draw_item = counted


def record_legend_rows():
    draw_legend = panels._draw_legend

    def recorded(layout, props):
        legend_rows[:] = [item.name for item in props.legend]
        draw_legend(layout, props)

    panels._draw_legend = recorded


def in_3d_view(call):
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    with bpy.context.temp_override(window=window, screen=window.screen, area=area):
        return call()


def scene_state(scene) -> dict:
    """What a cancelled run must leave as it was: the result, the colours, the report folder's files."""
    report_dir = Path(scene.workface.report_dir)
    return {
        "current_step": scene.workface.current_step, "has_result": scene.workface.has_result,
        "colours": {o.name: [round(c, 6) for c in o.color]
                    for o in ADDON.model_session.current().element_objects(scene)},
        "files": {name: hashlib.sha256((report_dir / name).read_bytes()).hexdigest()
                  for name in ("model.ifc", "report.json")},
    }


def show_an_earlier_result(scene) -> None:
    """An earlier run's outcome: probabilities and their colours on the elements, its report folder's files."""
    from workface.ifc_tools import model_io

    show_a_result(scene)
    for index, obj in enumerate(sorted(ADDON.model_session.current().element_objects(scene), key=lambda o: o.name)):
        obj.workface.probability = (index % 4) / 3 if index % 5 else -1.0
    assert in_3d_view(lambda: bpy.ops.workface.color_by_probability()) == {"FINISHED"}
    report_dir = out_dir / "report"
    report_dir.mkdir()
    model_io.save_ifc_atomic(ADDON.model_session.current().get(scene), report_dir / "model.ifc", backup=False)
    (report_dir / "report.json").write_text('{"current_step": 4}\n')
    scene.workface.report_dir = str(report_dir)


def start_and_cancel_detection(scene) -> None:
    """Detect on real photos, press Cancel at once and note what the panel says before the job stops."""
    scene.workface.photos_dir = str(photos_dir)
    assert in_3d_view(lambda: bpy.ops.workface.import_photos()) == {"FINISHED"}
    cancel["before"] = scene_state(scene)
    assert in_3d_view(lambda: bpy.ops.workface.run_detection()) == {"FINISHED"}
    cancel["running"] = ADDON.background_job.is_running(ADDON.background_job.DETECT)
    cancel["shown_as_a_render"] = ADDON.background_job.is_running(ADDON.background_job.RENDER)
    assert in_3d_view(lambda: bpy.ops.workface.cancel_job()) == {"FINISHED"}
    cancel["stage_at_once"] = ADDON.background_job.current_stage()[1]
    cancel["cancel_enabled_while_cancelling"] = in_3d_view(lambda: bpy.ops.workface.cancel_job.poll())


def after_cancel(scene) -> None:
    cancel["stage"] = scene.workface.stage
    cancel["after"] = scene_state(scene)


def open_many_steps(scene) -> None:
    """Open the model with more steps than the old list showed, colour by step, scroll to the last step."""
    assert in_3d_view(lambda: bpy.ops.workface.open_ifc(filepath=str(big_ifc_path))) == {"FINISHED"}
    props = scene.workface
    steps["count"] = len(props.steps)
    steps["last"] = props.steps[-1].step
    steps["plan_source"] = props.plan_source
    assert in_3d_view(lambda: bpy.ops.workface.color_by_step()) == {"FINISHED"}
    props.active_step_index = len(props.steps) - 1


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


def advance(state={"ticks": 0, "attempt": 0, "drawn_at": None, "result_at": 0, "phase": "job"}):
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
    scene = bpy.context.scene
    if drawn and "undo" not in job:
        job["undo"] = tag_and_undo()
        show_an_earlier_result(bpy.context.scene)
        # The Model panel's check then draws its verdict, not only its button.
        assert in_3d_view(lambda: bpy.ops.workface.check_model()) == {"FINISHED"}
        state["result_at"] = state["ticks"]
    if state["drawn_at"] is None and state["attempt"] < MAX_ATTEMPTS or (
            state["drawn_at"] is not None and state["ticks"] < state["result_at"] + REDRAWS):
        return 0.3
    if state["phase"] == "job":
        screenshot("screenshot.png")
        start_and_cancel_detection(scene)
        scroll_sidebar(region, down=True)
        state["phase"] = "cancelling"
        return 0.3
    if state["phase"] == "cancelling":
        if ADDON.background_job.is_running():
            if "cancelling.png" not in shots:
                # A tick after Cancel the sidebar has redrawn: it shows the detection being cancelled.
                screenshot("cancelling.png")
                shots.append("cancelling.png")
            return 0.3
        after_cancel(scene)
        state["phase"], state["result_at"] = "result", state["ticks"]
        return 0.3
    if state["phase"] == "result":
        if state["ticks"] < state["result_at"] + REDRAWS:
            return 0.3
        screenshot("result.png")
        scroll_sidebar(region, down=False)
        open_many_steps(scene)
        state["phase"], state["result_at"] = "steps", state["ticks"]
        return 0.3
    if state["ticks"] < state["result_at"] + REDRAWS:
        return 0.3
    screenshot("steps.png")
    (out_dir / "ui.json").write_text(json.dumps({"draw_counts": draw_counts, "blender": bpy.app.version_string,
                                                 "enabled_as": ADDON.__name__,
                                                 "listed": [m.__name__ for m in addon_utils.modules()
                                                            if m.bl_info.get("name") == "Workface"],
                                                 "job": job, "cancel": cancel, "steps": steps,
                                                 "drawn_steps": sorted(drawn_steps), "legend_rows": legend_rows,
                                                 "sidebar": sidebar_box()}))
    bpy.ops.wm.quit_blender()
    return None


def screenshot(name: str) -> None:
    window = bpy.context.window_manager.windows[0]
    with bpy.context.temp_override(window=window, screen=window.screen):
        bpy.ops.screen.screenshot(filepath=str(out_dir / name))


def sidebar_box() -> list[int]:
    """The sidebar's (x, y, width, height) in window pixels, from the bottom left."""
    _, region = sidebar()
    return [region.x, region.y, region.width, region.height]


assert hasattr(bpy.types, "WORKFACE_PT_model"), "the add-on is not enabled"
# The add-on Blender loaded (as ``workface_addon``), not a second copy imported as ``workface.addon``.
ADDON = sys.modules[ADDON_MODULE]
panels = ADDON.panels

for panel in panels.CLASSES:
    count_draws(panel)
count_drawn_steps(ADDON.ui_lists.WORKFACE_UL_steps)
record_legend_rows()

# The startup cube would hide the model, which sits at the origin.
for name in ("Cube",):
    if name in bpy.data.objects:
        bpy.data.objects.remove(bpy.data.objects[name])
assert bpy.ops.workface.open_ifc(filepath=str(ifc_path)) == {"FINISHED"}
bpy.context.preferences.view.show_splash = False
bpy.app.timers.register(step, first_interval=0.5)
