"""Long work off Blender's main thread, with status-bar progress and Cancel.

The work is a plain function ``work(progress) -> result`` that never touches ``bpy`` (it runs
``workface.jobs`` functions on inputs gathered beforehand). With a UI it runs on a thread and a
``bpy.app.timers`` callback, on the main thread, moves its progress into
``window_manager.progress_update`` and the status bar's text, and hands the result to ``on_done``.
In background mode (``blender -b``) timers never fire, so the same work runs synchronously.

Each job has a ``kind`` (``DETECT``, ``RENDER``): the panel of that kind shows its stage and
Cancel, the others only that a job runs.

Cancel sets a flag and the panel says "cancelling..." at once; the next progress call the work
makes raises ``JobCancelled``, so the work stops at its next stage boundary, nothing is applied
and ``on_cancel`` runs. The last progress call (fraction 1) does not raise: by then the work has
written what it writes, and a cancel that late would hide a result that is already there.
"""

import threading
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field

import bpy

from workface.errors import WorkfaceError

POLL_SECONDS = 0.2
DETECT = "detect"
RENDER = "render"
CANCELLING = "cancelling..."


class JobCancelled(Exception):
    """Raised inside the work when the user pressed Cancel."""


@dataclass
class JobState:
    """What the worker thread shares with the main thread (plain values, guarded by ``lock``)."""

    kind: str = ""
    fraction: float = 0.0
    stage: str = ""
    done: bool = False
    #: Set on the main thread once ``on_done``, ``on_error`` or ``on_cancel`` has run: until then the job runs.
    settled: bool = False
    cancelled: bool = False
    result: object = None
    error: str | None = None
    cancel: threading.Event = field(default_factory=threading.Event)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def progress(self, fraction: float, stage: str) -> None:
        """The ProgressCallback handed to the work."""
        if self.cancel.is_set() and fraction < 1.0:
            raise JobCancelled()
        with self.lock:
            self.fraction, self.stage = fraction, stage


_current: JobState | None = None


def is_running(kind: str | None = None) -> bool:
    """Whether a job runs (of ``kind``, when given)."""
    return _current is not None and not _current.settled and (kind is None or _current.kind == kind)


def is_cancelling() -> bool:
    """Whether the running job was asked to stop and has not stopped yet."""
    return is_running() and _current.cancel.is_set()


def current_stage() -> tuple[float, str]:
    """(fraction, stage) of the running job ("cancelling..." once cancelled), or (0, "") when none runs."""
    if _current is None:
        return 0.0, ""
    with _current.lock:
        fraction, stage = _current.fraction, _current.stage
    return fraction, CANCELLING if is_cancelling() else stage


def status_line() -> str:
    """The status bar's text for the running job: ``Workface: STAGE (NN %)``."""
    fraction, stage = current_stage()
    return f"Workface: {stage} ({100 * fraction:.0f} %)"


def cancel() -> bool:
    """Ask the running job to stop; False when no job runs."""
    if not is_running():
        return False
    _current.cancel.set()
    _redraw(bpy.context.window_manager, status_line())
    return True


def start(
    work: Callable[[Callable[[float, str], None]], object],
    on_done: Callable[[object], None],
    on_error: Callable[[str], None],
    on_cancel: Callable[[], None] | None = None,
    echo: bool = False,
    kind: str = DETECT,
) -> None:
    """Run ``work(progress)``; call ``on_done(result)``, ``on_error(message)`` or ``on_cancel()`` on the main thread.

    In background mode this returns after they ran. ``echo`` prints each new stage, so headless
    runs show where they are. WorkfaceError becomes its message; any other exception its last
    traceback line (the full traceback goes to stderr). Without ``on_cancel`` a cancel is
    ``on_error("cancelled")``.
    """
    global _current
    if is_running():
        raise WorkfaceError("a Workface job is already running: wait for it or cancel it")
    state = JobState(kind=kind)
    _current = state
    finish = _finisher(on_done, on_error, on_cancel)
    if bpy.app.background:
        _run(work, state, echo)
        finish(state)
        return
    bpy.context.window_manager.progress_begin(0.0, 1.0)
    threading.Thread(target=_run, args=(work, state, echo), daemon=True, name="workface-job").start()
    bpy.app.timers.register(lambda: _poll(state, finish), first_interval=POLL_SECONDS)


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
            state.cancelled = True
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


def _poll(state: JobState, finish):
    window_manager = bpy.context.window_manager
    with state.lock:
        done, fraction = state.done, state.fraction
    if not done:
        window_manager.progress_update(fraction)
        _redraw(window_manager, status_line())
        return POLL_SECONDS
    window_manager.progress_end()
    finish(state)
    _redraw(window_manager, None)
    return None


def _finisher(on_done, on_error, on_cancel):
    def finish(state: JobState) -> None:
        try:
            if state.cancelled:
                if on_cancel is not None:
                    on_cancel()
                else:
                    on_error("cancelled")
            elif state.error is not None:
                on_error(state.error)
            else:
                on_done(state.result)
        finally:
            state.settled = True

    return finish


def _redraw(window_manager, status: str | None) -> None:
    """Redraw the 3D views' sidebars and set the status bar's text (None gives the bar back to Blender)."""
    for window in window_manager.windows:
        # The status bar text belongs to the window's context: a timer has none of its own.
        with bpy.context.temp_override(window=window, screen=window.screen):
            window.workspace.status_text_set(status)
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()
