"""A terminal progress bar behind the core progress callback."""

import sys

from tqdm import tqdm


class ProgressBar:
    """Context manager giving a ``progress(fraction, stage)`` callback drawn with tqdm.

    The bar writes to stderr, and only when stderr is a terminal: redirected to a log file,
    every refresh would be one more line.
    """

    def __init__(self, description: str):
        self._bar = tqdm(total=1000, desc=description, unit="", bar_format="{desc}: {percentage:3.0f}%|{bar}| {postfix}", leave=False,
                         disable=not sys.stderr.isatty())

    def __call__(self, fraction: float, stage: str) -> None:
        self._bar.n = int(round(fraction * 1000))
        self._bar.set_postfix_str(stage, refresh=False)
        self._bar.refresh()

    def __enter__(self) -> "ProgressBar":
        return self

    def __exit__(self, *exc) -> None:
        self._bar.close()
