"""Waiting for futures in short slices, so that the main thread takes a signal while it waits.

Python runs a signal's handler in the main thread only, between two of its bytecodes. The kernel
hands a process's signal to a thread that does not block it: the main thread as a rule, but another
one (a pool's thread) while the main thread blocks signals for a moment, as glibc does while it starts
a thread. The C handler that runs there only marks the signal as pending. A main thread asleep on a
future until it is done would then run the command's SIGTERM or Ctrl-C handler when the future ends:
minutes later, for a render. Waking every :data:`SIGNAL_CHECK_S` seconds, it runs the handler within
that time.
"""

from collections.abc import Collection
from concurrent.futures import FIRST_COMPLETED, Future, wait
from typing import Any

#: The longest the main thread sleeps before it runs the handler of a signal another thread took, seconds.
SIGNAL_CHECK_S = 0.2


def first_completed(futures: Collection[Future]) -> set[Future]:
    """Wait until one of ``futures`` at least is done; return those that are."""
    while True:
        done, _ = wait(futures, timeout=SIGNAL_CHECK_S, return_when=FIRST_COMPLETED)
        if done:
            return done


def result_of(future: Future) -> Any:
    """``future.result()``, waited for as :func:`first_completed` waits."""
    first_completed((future,))
    return future.result()
