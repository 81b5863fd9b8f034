"""The names of the files and folders Workface stages beside a target, and the removal of abandoned ones.

Whatever is staged for a target ``NAME`` in its folder is called ``.NAME.PID.RANDOM<kind>``: hidden,
the writer's process id, a random part without dots (``tempfile``'s), and a suffix saying what it
is (``.partial.ply``, ``.partial``, ...). A writer that fails removes what it staged; one that is
killed (SIGKILL, a power cut) cannot, so the next writer of the same target removes what a dead
process left: the pattern and a process id that no longer runs prove it is Workface's and
abandoned. A writer still running (or a new process that got its id) keeps its own.
"""

import contextlib
import os
import re
import shutil


def staged_prefix(name: str) -> str:
    """The start of the names this process stages for ``name``: ``.NAME.PID.``."""
    return f".{name}.{os.getpid()}."


def remove_abandoned(folder: str | os.PathLike, name: str, kind: str, keep: str | None = None) -> None:
    """Remove the entries of ``folder`` staged for ``name`` with suffix ``kind`` by processes that have ended.

    ``keep`` names an entry that stays even so (one that has become the current version of a file set).
    Folders are removed with what is in them: Workface made them and wrote all they hold.
    """
    pattern = _pattern(name, kind)
    try:
        entries = list(os.scandir(folder))
    except FileNotFoundError:
        return
    for entry in entries:
        match = pattern.fullmatch(entry.name)
        if match and entry.name != keep and not process_is_alive(int(match[1])):
            _remove(entry)


def process_is_alive(pid: int) -> bool:
    """Whether a process with id ``pid`` runs; another user's counts (it may be a writer of the same folder)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove(entry: os.DirEntry) -> None:
    with contextlib.suppress(FileNotFoundError):
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(entry.path)
        else:
            os.unlink(entry.path)


def is_staged_name(entry_name: str, name: str, kind: str) -> bool:
    """Whether ``entry_name`` is one staged for ``name`` with suffix ``kind`` (by any process)."""
    return _pattern(name, kind).fullmatch(entry_name) is not None


def _pattern(name: str, kind: str) -> re.Pattern:
    """``.NAME.PID.RANDOM<kind>``, the process id as group 1. The random part has no dot, so that the
    entries staged for ``a`` are never taken for those of ``a.5``."""
    return re.compile(rf"\.{re.escape(name)}\.(\d+)\.[^./]+{re.escape(kind)}")
