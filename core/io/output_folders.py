"""The folders a command writes into, checked before its long work starts.

A run that renders or reconstructs for minutes and only then finds that its output path is a file,
a folder it cannot make, or a folder it would have to replace that holds the user's files, has lost
those minutes. The folder itself is made only when the first result is written, so a run refused or
stopped early leaves nothing behind.
"""

import os
from collections.abc import Collection
from pathlib import Path

from workface.errors import WorkfaceError


def check_output_folder(path: str | os.PathLike, what: str = "output folder") -> Path:
    """``path`` as a Path; raise if it is a file, or if it is missing and cannot be made.

    ``what`` names the folder in the error ("report folder", "work folder").
    """
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise WorkfaceError(f"the {what} {path} is a file")
        if not os.access(path, os.W_OK | os.X_OK):
            raise WorkfaceError(f"cannot write into the {what} {path}")
        return path
    ancestor = next(parent for parent in path.parents if parent.exists())
    if not ancestor.is_dir():
        raise WorkfaceError(f"cannot make the {what} {path}: {ancestor} is a file")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise WorkfaceError(f"cannot make the {what} {path}: {ancestor} is not writable")
    return path


def check_replaceable_folder(path: str | os.PathLike, own_names: Collection[str], what: str = "folder") -> Path:
    """``path`` as a Path; raise unless it is missing or a folder holding only files named in ``own_names``.

    A folder that Workface writes whole (a COLMAP model beside a cloud) is replaced whole, and so
    deleted: what else is in it (the user's notes, a model of theirs) must not go with it.
    """
    path = Path(path)
    if not os.path.lexists(path):
        return path
    if path.is_symlink() or not path.is_dir():
        raise WorkfaceError(f"the {what} {path} is not a folder Workface wrote; move it away or write elsewhere")
    foreign = sorted(entry.name for entry in os.scandir(path)
                     if entry.name not in own_names or not entry.is_file(follow_symlinks=False))
    if foreign:
        raise WorkfaceError(f"the {what} {path} holds files Workface did not write ({_listed(foreign)}); Workface "
                            "replaces that folder whole, so move them away or write elsewhere")
    return path


def _listed(names: list[str], most: int = 5) -> str:
    more = f" and {len(names) - most} more" if len(names) > most else ""
    return ", ".join(names[:most]) + more
