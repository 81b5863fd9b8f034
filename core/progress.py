"""The progress callback that long-running functions accept.

A callback is called as ``progress(fraction, stage)`` with ``fraction`` in [0, 1] and a short
stage text. The CLI turns it into a progress bar, the Blender add-on into the status-bar
progress. ``None`` means nobody is listening.
"""

from collections.abc import Callable

ProgressCallback = Callable[[float, str], None]


def report(progress: ProgressCallback | None, fraction: float, stage: str) -> None:
    """Call ``progress`` if there is one."""
    if progress is not None:
        progress(min(max(fraction, 0.0), 1.0), stage)


def subrange(progress: ProgressCallback | None, start: float, end: float) -> ProgressCallback | None:
    """A callback for one stage of a longer job: its 0..1 maps onto ``start..end`` of ``progress``."""
    if progress is None:
        return None
    return lambda fraction, stage: progress(start + (end - start) * fraction, stage)
