"""Ctrl-C stops a command between two steps of its work, never inside a library's compiled code.

Python raises ``KeyboardInterrupt`` wherever the main thread is when the signal arrives. When that
is just after a call into a compiled library whose threads are still working (SciPy's KD-tree
queries on every core, a thread pool of NumPy loops, COLMAP calling back into Python from its
mapper), unwinding frees arrays those threads still read, and the process can die of a
segmentation fault instead of cleaning up and exiting with 130. So while a command works inside
:func:`stopping_between_steps`, the first Ctrl-C only asks for a stop, and the next progress report
made in the main thread raises ``KeyboardInterrupt``: progress is reported between steps, where no
library call is running. A second Ctrl-C stops at once, for a step that takes too long.
"""

import contextlib
import io
import os
import signal
import sys
import threading
from collections.abc import Iterator

_stop_requested = threading.Event()

_STOP_NOTICE = "\nworkface: stopping after the current step (Ctrl-C again to stop now)\n"


def _request_stop(signum, frame) -> None:
    if _stop_requested.is_set():
        raise KeyboardInterrupt
    _stop_requested.set()
    _notify(_STOP_NOTICE)


def _notify(message: str) -> None:
    """Write ``message`` to stderr from a signal handler.

    The handler runs between two bytecodes of the main thread, which may be inside a write to
    ``sys.stderr``, a buffered writer that raises RuntimeError on a reentrant call: the progress log
    writes there all the time. So the message goes to the file descriptor itself, past the buffer (at
    worst it lands inside the progress line being written, which it starts on a line of its own); a
    stderr with no descriptor (one a test captures) takes it as usual.
    """
    try:
        descriptor = sys.stderr.fileno()
    except (AttributeError, OSError, io.UnsupportedOperation):
        print(message, end="", file=sys.stderr, flush=True)
        return
    os.write(descriptor, message.encode())


@contextlib.contextmanager
def stopping_between_steps() -> Iterator[None]:
    """In the block, Ctrl-C asks for a stop that :func:`stop_if_requested` carries out.

    Outside the main thread (where Python delivers no signal), or where SIGINT is ignored (a job
    started with ``nohup`` or in the background of a script), signals are left as they are.
    """
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        yield
        return
    previous = signal.signal(signal.SIGINT, _request_stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def stop_if_requested() -> None:
    """Raise ``KeyboardInterrupt`` if a stop was asked for and this is the main thread."""
    if _stop_requested.is_set() and threading.current_thread() is threading.main_thread():
        raise KeyboardInterrupt


def stop_was_requested() -> bool:
    """Whether Ctrl-C asked for a stop: a failure that follows it (a render worker that got the same
    Ctrl-C from the terminal) is the interruption, not an error of its own."""
    return _stop_requested.is_set()


def forget_stop_request() -> None:
    """Start a command with no stop asked for (``main`` may run several commands in one process)."""
    _stop_requested.clear()
