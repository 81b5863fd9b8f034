"""A terminal progress bar behind the core progress callback."""

import sys
import time

from tqdm import tqdm

#: Redirected to a log, a progress line is written at most this often, seconds.
LOG_INTERVAL_S = 60.0


class ProgressBar:
    """Context manager giving a ``progress(fraction, stage)`` callback drawn with tqdm.

    The bar writes to stderr. On a terminal it redraws in place; redirected to a log (a batch job,
    CI), where every refresh would be one more line, it writes ``description: 42% stage`` at most
    once every ``log_interval`` seconds, so a run of hours shows it is alive and where it is
    without flooding the log, and a short run writes nothing.
    """

    def __init__(self, description: str, log_interval: float = LOG_INTERVAL_S):
        self._description = description
        self._log_interval = log_interval
        self._logged_at = time.monotonic()
        self._bar = tqdm(total=1000, desc=description, unit="", leave=False, disable=not sys.stderr.isatty(),
                         bar_format="{desc}: {percentage:3.0f}%|{bar}| {postfix}")

    def __call__(self, fraction: float, stage: str) -> None:
        if self._bar.disable:
            self._log(fraction, stage)
            return
        self._bar.n = int(round(fraction * 1000))
        self._bar.set_postfix_str(stage, refresh=False)
        self._bar.refresh()

    def _log(self, fraction: float, stage: str) -> None:
        now = time.monotonic()
        if now - self._logged_at >= self._log_interval:
            print(f"{self._description}: {fraction:.0%} {stage}", file=sys.stderr, flush=True)
            self._logged_at = now

    def __enter__(self) -> "ProgressBar":
        return self

    def __exit__(self, *exc) -> None:
        self._bar.close()
