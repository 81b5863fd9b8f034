"""The ``workface`` command.

Each public module in this package is one subcommand. It defines
``add_parser(subparsers)``, which adds its parser and sets ``func(args) -> int`` as default.
"""

import argparse
import atexit
import contextlib
import gc
import importlib
import os
import pkgutil
import signal
import sys
import time

from workface import __version__
from workface.cli._deferred_imports import defer_open3d_plotting, defer_scipy_linalg, keep_sigterm_handler_over_colmap
from workface.cli._interrupts import forget_stop_request, stop_was_requested
from workface.errors import WorkfaceError


def _process_started() -> float:
    """``time.perf_counter()`` at the process's start, as the system recorded it (to 10 ms on Linux), so that the
    interpreter's own start counts too; where the system does not say, the moment this package loads (the
    ``workface`` script imports it first)."""
    loaded = time.perf_counter()
    try:
        with open("/proc/self/stat", "rb") as stat:
            # The command name (field 2) is in parentheses and may hold spaces: field 3 comes after the last ")".
            fields = stat.read().rsplit(b")", 1)[1].split()
        age = time.clock_gettime(time.CLOCK_BOOTTIME) - int(fields[19]) / os.sysconf("SC_CLK_TCK")
    except (OSError, AttributeError, ValueError, IndexError):
        return loaded
    # A process older than a minute did not start for this command (the tests run commands in their own process).
    return loaded - age if 0.0 <= age < 60.0 else loaded


#: ``time.perf_counter()`` when the command's process started, so that reports can count the process's start-up.
STARTED = _process_started()
#: Allocations between the garbage collector's young-generation passes while a command runs (Python's is 700).
COLLECTION_THRESHOLD = 50_000


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="workface",
        description="Stage construction materials from detected construction progress.",
    )
    parser.add_argument("--version", action="version", version=f"workface {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module_info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if module_info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{module_info.name}")
        module.add_parser(subparsers)
    return parser


class Terminated(BaseException):
    """SIGTERM arrived (a batch scheduler or ``kill`` stopping the job)."""


def _raise_terminated(signum, frame):
    raise Terminated


def os_error_message(error: OSError) -> str:
    """``PATH: reason`` for a file the system refused (permission, full disk, a folder where a file was expected)."""
    reason = error.strerror or str(error) or type(error).__name__
    # os.replace and os.link name the file being written second.
    path = error.filename2 if error.filename2 is not None else error.filename
    return f"{path}: {reason}" if path is not None else reason


def _flush_output() -> None:
    """Write what is still buffered now, so that a failure gets its one line instead of a message at exit."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as error:
        _discard_output()
        raise WorkfaceError(f"standard output: {error.strerror or error}") from error


def _flush_or_discard_output() -> None:
    """After an OSError that may have come from stdout itself (``> /dev/full``): keep it from failing again at exit."""
    try:
        sys.stdout.flush()
    except OSError:
        _discard_output()


def _reader_went_away() -> int:
    """Stop quietly when the reader of our output has exited (``workface info ... | head``), as Unix tools do."""
    _discard_output()
    return 128 + signal.SIGPIPE


def _discard_output() -> None:
    """Point stdout at /dev/null: Python flushes it again at exit, and output nobody can take must not fail twice."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def _interrupted() -> int:
    print("workface: interrupted", file=sys.stderr)
    return 128 + signal.SIGINT


def _skip_collecting_at_exit() -> None:
    """Leave the objects alive at exit to the operating system instead of a last garbage collection.

    The modules of Open3D, SciPy, numba and matplotlib leave so many objects behind that collecting
    them took 0.7 to 1.5 s after a detection's report was written. Exit handlers still run, and objects
    are still freed as the modules are cleared; only the search for reference cycles is skipped.
    """
    atexit.unregister(gc.freeze)
    atexit.register(gc.freeze)


@contextlib.contextmanager
def _collecting_less_often():
    """Look for reference cycles every :data:`COLLECTION_THRESHOLD` allocations until the block ends.

    Loading Open3D, numba, networkx and ifcopenshell allocates hundreds of thousands of objects that live as long
    as the process; at Python's threshold the collector walks them again and again, 0.3 s of a small detection's
    start-up. Garbage is still collected, in fewer passes. The thresholds before are put back at the
    end, for callers that run commands in their own process (the tests).
    """
    before = gc.get_threshold()
    gc.set_threshold(max(COLLECTION_THRESHOLD, before[0]), *before[1:])
    try:
        yield
    finally:
        gc.set_threshold(*before)


def main(argv: list[str] | None = None) -> int:
    with _collecting_less_often():
        return _run_command(argv)


def _run_command(argv: list[str] | None) -> int:
    defer_open3d_plotting()
    defer_scipy_linalg()
    _skip_collecting_at_exit()
    parser = build_parser()
    args = parser.parse_args(argv)
    # SIGTERM unwinds like Ctrl-C, so temporary folders are removed and render workers stopped.
    # pycolmap's logging library takes SIGTERM over when it loads (to print a stack trace and
    # die): the handler is put back whenever it loads.
    keep_sigterm_handler_over_colmap()
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    forget_stop_request()
    try:
        code = int(args.func(args) or 0)
        _flush_output()
        return code
    except WorkfaceError as error:
        if stop_was_requested():
            return _interrupted()
        print(f"workface: error: {error}", file=sys.stderr)
        return error.exit_code
    except BrokenPipeError:
        return _reader_went_away()
    except OSError as error:
        _flush_or_discard_output()
        if stop_was_requested():
            return _interrupted()
        print(f"workface: error: {os_error_message(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return _interrupted()
    except Terminated:
        print("workface: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM
    finally:
        signal.signal(signal.SIGTERM, previous)
