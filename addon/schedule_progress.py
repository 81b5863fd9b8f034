"""The detected task states written into the session's IFC work schedule, and the IFC saved.

Each task of the last detection (kept in the scene, ``workface.tasks``) gets its state in its
IfcTaskTime (:func:`workface.ifc_tools.task_progress.write_task_progress`). That needs the tasks
to be the IFC's IfcTasks, which holds only when the detection's task graph came from the work
schedule; a plan of steps has none. The model is then saved in place as the Save IFC operator
saves it (atomically, the previous file kept as .bak).
"""

import datetime
import re
from pathlib import Path

from workface.errors import WorkfaceError

from .task_states_view import SCHEDULE

_ISO_DATE = re.compile(r"\d{4}-\d{2}-\d{2}")


def capture_date(text: str, today: datetime.date) -> datetime.date:
    """The date typed as YYYY-MM-DD, or ``today`` when nothing is typed."""
    text = text.strip()
    if not text:
        return today
    # fromisoformat alone takes other ISO forms too (20260504, 2026-W19-1): one spelling is less surprising.
    if _ISO_DATE.fullmatch(text):
        try:
            return datetime.date.fromisoformat(text)
        except ValueError:
            pass
    raise WorkfaceError(f"the date must be a calendar date written YYYY-MM-DD (e.g. {today.isoformat()}), "
                        f"not {text!r}")


def unavailable_reason(props) -> str | None:
    """Why the task states cannot go into the IFC schedule now, or None when they can."""
    if not props.has_result or not props.tasks:
        return "detect progress first"
    if props.task_graph_source != SCHEDULE:
        return ("the tasks are plan steps, not IfcTasks: write a work schedule (Plan panel), save the IFC "
                "and detect again")
    return None


def write_task_progress(ifc, scene, date: datetime.date) -> tuple[int, Path]:
    """Write the scene's task states, as of ``date``, into the IFC's tasks and save the IFC in place.

    Returns (tasks written, the saved file). Nothing is written unless every task is in the model.
    """
    # Imported on use: ifcopenshell.api.sequence takes seconds to import.
    from workface.ifc_tools.task_progress import TaskProgress
    from workface.ifc_tools.task_progress import write_task_progress as write_into_model

    props = scene.workface
    reason = unavailable_reason(props)
    if reason is not None:
        raise WorkfaceError(reason)
    model = ifc.require(scene)
    path = ifc.get_path(scene)
    if not path:
        raise WorkfaceError("the IFC has no file yet: save it first (Model panel)")
    missing = [item.id for item in props.tasks if not _is_task(model, item.id)]
    if missing:
        raise WorkfaceError(f"{len(missing)} of the detection's {len(props.tasks)} tasks are not in the open IFC "
                            f"(e.g. {missing[0]}): detect again on this model")
    written = write_into_model(model, [TaskProgress(item.id, item.state, item.built_fraction)
                                       for item in props.tasks], date)
    return written, ifc.save(scene, path)


def _is_task(model, global_id: str) -> bool:
    try:
        entity = model.by_guid(global_id)
    except RuntimeError:
        return False
    return entity is not None and entity.is_a("IfcTask")
