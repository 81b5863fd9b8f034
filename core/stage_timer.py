"""Seconds per named stage of a long job, for the timings that reports and summaries carry.

>>> timer = StageTimer()
>>> with timer.stage("voxelization"):
...     pass
>>> list(timer.timings)
['voxelization']
"""

import time
from collections.abc import Iterator
from contextlib import contextmanager


class StageTimer:
    """Wall-clock seconds of each stage run through :meth:`stage`.

    Attributes
    ----------
    timings : dict[str, float]
        Seconds per stage name, in the order the stages finished. A stage that raises records
        nothing: its job has no result to report the time with.
    """

    def __init__(self) -> None:
        self.timings: dict[str, float] = {}

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Time the block as stage ``name`` (a stage run again keeps its last time)."""
        started = time.perf_counter()
        yield
        self.timings[name] = time.perf_counter() - started
