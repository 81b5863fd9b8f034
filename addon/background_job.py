"""Long work off Blender's main thread, with status-bar progress and Cancel.

The work is a plain function ``work(progress) -> result`` that never touches ``bpy`` (it runs
``workface.jobs`` functions on inputs gathered beforehand). With a UI it runs on a thread and a
``bpy.app.timers`` callback, on the main thread, moves its progress into
``window_manager.progress_update`` and hands the result to ``on_done``. In background mode
(``blender -b``) timers never fire, so the same work runs synchronously.

Cancel sets a flag; the next progress call the work makes raises ``JobCancelled``, so the work
stops at its next stage boundary and nothing is applied.
"""

import threading
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field

import bpy

from workface.errors import WorkfaceError

POLL_SECONDS = 0.2


class JobCancelled(Exception):
    """Raised inside the work when the user pressed Cancel."""


@dataclass
class JobState:
    """What the worker thread shares with the main thread (plain values, guarded by ``lock``)."""

    fraction: float = 0.0
    stage: str = ""
    done: bool = False
    result: object = None
    error: str | None = None
    cancel: threading.Event = field(default_factory=threading.Event)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def progress(self, fraction: float, stage: str) -> None:
        """The ProgressCallback handed to the work."""
        if self.cancel.is_set():
            raise JobCancelled()
        with self.lock:
            self.fraction, self.stage = fraction, stage


_current: JobState | None = None


def is_running() -> bool:
    return _current is not None and not _current.done


def current_stage() -> tuple[float, str]:
    """(fraction, stage) of the running job, or (0, "") when none runs."""
    if _current is None:
        return 0.0, ""
    with _current.lock:
        return _current.fraction, _current.stage


def cancel() -> bool:
    """Ask the running job to stop; False when no job runs."""
    if not is_running():
        return False
    _current.cancel.set()
    return True


def start(
    work: Callable[[Callable[[float, str], None]], object],
    on_done: Callable[[object], None],
    on_error: Callable[[str], None],
    echo: bool = False,
) -> None:
    """Run ``work(progress)``; call ``on_done(result)`` or ``on_error(message)`` on the main thread.

    In background mode this returns after ``on_done``/``on_error`` ran. ``echo`` prints each new
    stage, so headless runs show where they are. WorkfaceError becomes its message; any other
    exception its last traceback line (the full traceback goes to stderr).
    """
    global _current
    if is_running():
        raise WorkfaceError("a Workface job is already running: wait for it or cancel it")
    state = JobState()
    _current = state
    if bpy.app.background:
        _run(work, state, echo)
        _finish(state, on_done, on_error)
        return
    bpy.context.window_manager.progress_begin(0.0, 1.0)
    threading.Thread(target=_run, args=(work, state, echo), daemon=True, name="workface-job").start()
    bpy.app.timers.register(lambda: _poll(state, on_done, on_error), first_interval=POLL_SECONDS)


def _run(work, state: JobState, echo: bool) -> None:
    last_stage = None

    def progress(fraction: float, stage: str) -> None:
        nonlocal last_stage
        state.progress(fraction, stage)
        if echo and stage != last_stage:
            print(f"workface: {stage}", flush=True)
            last_stage = stage

    try:
        result = work(progress)
        with state.lock:
            state.result = result
    except JobCancelled:
        with state.lock:
            state.error = "cancelled"
    except WorkfaceError as error:
        with state.lock:
            state.error = str(error)
    except Exception as error:  # a bug in the work: keep Blender alive, show one line, log the rest
        traceback.print_exc()
        with state.lock:
            state.error = f"{type(error).__name__}: {error}"
    finally:
        with state.lock:
            state.done = True


def _poll(state: JobState, on_done, on_error):
    window_manager = bpy.context.window_manager
    with state.lock:
        done, fraction = state.done, state.fraction
    if not done:
        window_manager.progress_update(fraction)
        _redraw_workface_panels()
        return POLL_SECONDS
    window_manager.progress_end()
    _finish(state, on_done, on_error)
    _redraw_workface_panels()
    return None


def _finish(state: JobState, on_done, on_error) -> None:
    if state.error is not None:
        on_error(state.error)
    else:
        on_done(state.result)


def _redraw_workface_panels() -> None:
    window_manager = bpy.context.window_manager
    for window in window_manager.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()
