"""Where each task stands against its scheduled dates on the capture date: behind, on time or ahead.

A task that should be finished by the capture date and is not detected complete is behind (due
but not detected); one built or started before its scheduled start is ahead; the rest, including
the tasks not yet due and not started, are on time. Without dates, or when no camera saw the
task, there is nothing to compare.
"""

import datetime
from collections import Counter
from collections.abc import Iterable

from workface.core.detection.task_states import COMPLETE, IN_PROGRESS, NOT_STARTED, NOT_VISIBLE

BEHIND, ON_TIME, AHEAD, NOT_YET_DUE, UNKNOWN = "behind", "on_time", "ahead", "not_yet_due", "unknown"
STATUSES = (BEHIND, ON_TIME, NOT_YET_DUE, AHEAD, UNKNOWN)
LABELS = {BEHIND: "Due, not detected", ON_TIME: "On time", NOT_YET_DUE: "Not yet due", AHEAD: "Ahead",
          UNKNOWN: "No dates or not seen"}
#: Display (sRGB) colours, as the task states' are given.
COLORS = {BEHIND: (0.80, 0.0, 0.0), ON_TIME: (0.0, 0.60, 0.0), NOT_YET_DUE: (0.75, 0.75, 0.75),
          AHEAD: (0.10, 0.35, 0.95), UNKNOWN: (0.25, 0.25, 0.25)}


def status(state: str, start: datetime.date | None, finish: datetime.date | None,
           capture_date: datetime.date) -> str:
    """The schedule status of a task in detected ``state`` with scheduled ``start`` and ``finish``."""
    if state == NOT_VISIBLE or (start is None and finish is None):
        return UNKNOWN
    if state != COMPLETE and finish is not None and finish < capture_date:
        return BEHIND
    if state in (COMPLETE, IN_PROGRESS) and start is not None and start > capture_date:
        return AHEAD
    if state == NOT_STARTED and start is not None and start > capture_date:
        return NOT_YET_DUE
    return ON_TIME


def parse_date(text: str) -> datetime.date | None:
    """An ISO date (or date-time) as kept on a task; None for an empty string."""
    return datetime.date.fromisoformat(text[:10]) if text else None


def statuses(tasks, capture_date: datetime.date) -> dict[str, str]:
    """Task id -> status, for the tasks kept in the scene (``WorkfaceTaskProperties``)."""
    return {task.id: status(task.state, parse_date(task.start), parse_date(task.finish), capture_date)
            for task in tasks}


def counts(values: Iterable[str]) -> dict[str, int]:
    """How many tasks have each status, in ``STATUSES`` order."""
    counter = Counter(values)
    return {key: counter[key] for key in STATUSES}
