"""Writing files and folders so that readers never see half of one.

Everything a user gets (reports, clouds, cameras, plans, photos) is written to a temporary file in
the target's folder and renamed over the target only once it is complete: ``os.replace`` is atomic
within one filesystem, so an interrupted run leaves either the old file or the new one. A folder
(a COLMAP model) is written into a temporary sibling folder and swapped in the same way. What a
killed run staged is removed by the next write of the same target (:mod:`workface.core.io.staged_names`).
"""

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Collection, Iterator
from pathlib import Path

from workface.core.io.output_folders import check_replaceable_folder
from workface.core.io.staged_names import remove_abandoned, staged_prefix
from workface.errors import WorkfaceError

#: Suffixes of a folder staged by :func:`staged_folder`, and of the folder it replaces while it is swapped in.
_STAGED_FOLDER = ".partial"
_REPLACED_FOLDER = ".replaced"


@contextlib.contextmanager
def staged_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``path``, renamed over it when the block succeeds, removed when it fails.

    The temporary name ends with ``path``'s suffix, so writers that pick the format from the
    extension (Open3D, OpenCV, numpy) write the right one.
    """
    path = Path(path)
    kind = f".partial{path.suffix}"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        remove_abandoned(path.parent, path.stem, kind)
        descriptor, name = tempfile.mkstemp(prefix=staged_prefix(path.stem), suffix=kind, dir=path.parent)
    except OSError as error:
        raise WorkfaceError(f"cannot write {path}: {error.strerror or error}") from error
    os.close(descriptor)
    staged = Path(name)
    try:
        yield staged
        os.chmod(staged, new_file_mode())
        os.replace(staged, path)
    except OSError as error:
        # A full disk or a lost permission while writing: the old file stays, and the user learns which one.
        raise WorkfaceError(f"cannot write {path}: {error.strerror or error}") from error
    finally:
        staged.unlink(missing_ok=True)


@contextlib.contextmanager
def staged_folder(path: str | os.PathLike, own_names: Collection[str], what: str = "folder") -> Iterator[Path]:
    """A new temporary folder beside ``path``, swapped in for ``path`` when the block succeeds, removed when
    it fails.

    ``path`` may exist only as a folder of files named in ``own_names`` (what an earlier run wrote
    there): anything else in it is the user's, and the swap, which deletes the old folder, is refused
    with WorkfaceError before the block and again just before swapping.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        for kind in (_STAGED_FOLDER, _REPLACED_FOLDER):
            remove_abandoned(path.parent, path.name, kind)
        check_replaceable_folder(path, own_names, what)
        staged = Path(tempfile.mkdtemp(prefix=staged_prefix(path.name), suffix=_STAGED_FOLDER, dir=path.parent))
    except OSError as error:
        raise WorkfaceError(f"cannot write {path}: {error.strerror or error}") from error
    try:
        # mkdtemp's folders are private (0700); a folder the user gets has the mode os.mkdir gives.
        os.chmod(staged, new_folder_mode())
        yield staged
        check_replaceable_folder(path, own_names, what)
        _swap_in(staged, path)
    finally:
        shutil.rmtree(staged, ignore_errors=True)


def _swap_in(staged: Path, path: Path) -> None:
    """Rename ``staged`` to ``path``; an old ``path`` is renamed aside first and removed once ``staged`` is in."""
    if not os.path.lexists(path):
        os.replace(staged, path)
        return
    # Renaming a folder over an empty one is allowed, so mkdtemp gives the old folder a unique place.
    aside = Path(tempfile.mkdtemp(prefix=staged_prefix(path.name), suffix=_REPLACED_FOLDER, dir=path.parent))
    os.replace(path, aside)
    try:
        os.replace(staged, path)
    except BaseException:
        os.replace(aside, path)
        raise
    shutil.rmtree(aside, ignore_errors=True)


def new_file_mode() -> int:
    """The mode ``open()`` gives a new file under the current umask; mkstemp's private 0600 would surprise users."""
    return 0o666 & ~_current_umask()


def new_folder_mode() -> int:
    """The mode ``os.mkdir`` gives a new folder under the current umask."""
    return 0o777 & ~_current_umask()


def _current_umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically; returns the path."""
    with staged_path(path) as staged:
        staged.write_text(text, encoding="utf-8", newline="")
    return Path(path)


def write_json_atomic(path: str | os.PathLike, document, indent: int = 1) -> Path:
    """Write ``document`` as JSON to ``path`` atomically; returns the path."""
    return write_text_atomic(path, json.dumps(document, indent=indent) + "\n")
