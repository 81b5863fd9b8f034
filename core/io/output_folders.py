"""The folders a command writes into, checked before its long work starts.

A run that renders or reconstructs for minutes and only then finds that its output path is a file,
or a folder it cannot make, has lost those minutes. The folder itself is made only when the first
result is written, so a run refused or stopped early leaves nothing behind.
"""

import os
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
