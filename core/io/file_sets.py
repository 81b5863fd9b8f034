"""Files that change together in a folder that holds other files too: the report of a detection run.

A report is several files (report.json, board.csv, board.png, ...) that must never mix two runs,
and its folder is shared: ``workface run`` puts the cloud, its sparse model and the alignment
there, the add-on its model snapshot, users their notes. Renaming the new files in one by one is
not atomic as a set: a run stopped half-way shows a new board beside an old report.json. Swapping
the whole folder would be, but it deletes a folder the user made, with their files, its mode and
owner, a link or mount point in its place, and needs its parent to be writable.

So a set's files live in a hidden folder of their own, ``.NAME.PID.RANDOM.set``, and the folder shows
them through relative links: ``report.json -> .NAME/report.json``, with the one link
``.NAME -> .NAME.PID.RANDOM.set``. A new set is written whole into a new hidden folder, then a new
``.NAME`` link is renamed over the old one (``os.replace`` is atomic), which switches every file at
once: whatever stops the writer (an exception, a full disk, SIGTERM, SIGKILL), a reader sees the old
set or the new one. Readers open ``DIR/report.json`` as before; one that reads several files while
another run may write resolves ``DIR/.NAME`` once (``os.path.realpath``) and reads them from there.

- Names the new set has and the folder lacks get their link before the switch (it leads nowhere until
  then); the links that lead nowhere after it (a tasks.png the new set has not) are removed.
- Plain files with the set's names (a report written before this layout) are first taken into a set
  of their own by hard links, which changes nothing a reader sees, so that the switch replaces them.
- The old set's folder is removed after the switch, and what killed writers left (sets, links being
  made) by the next write (:mod:`workface.core.io.staged_names`). The folder itself and its other
  files are never touched.

The folder's filesystem must have symbolic links: on one without (FAT, exFAT) the write fails with
WorkfaceError ("Operation not permitted") and the old set stays.
"""

import contextlib
import os
import secrets
import shutil
import tempfile
from collections.abc import Collection, Iterator
from pathlib import Path

from workface.core.io.atomic_files import new_folder_mode
from workface.core.io.staged_names import is_staged_name, remove_abandoned, staged_prefix
from workface.errors import WorkfaceError

#: Suffix of a set's hidden folder, and of a link being made.
_SET = ".set"
_LINK = ".link"


@contextlib.contextmanager
def staged_file_set(folder: str | os.PathLike, name: str, owned: Collection[str],
                    what: str = "file set") -> Iterator[Path]:
    """A new hidden folder in ``folder`` to write a set's files into, switched in when the block succeeds.

    Parameters
    ----------
    folder : path-like
        Created if missing.
    name : str
        The set's name (``.NAME`` is the link to its current folder).
    owned : collection of str
        The names that belong to the set besides those written into it: plain files with these names
        are an old set's, and replaced. A name of the old set that the new one lacks disappears.
    what : str
        Names the set in errors ("report").

    An OSError (a full disk) becomes a WorkfaceError; the new folder is removed unless it became current.
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        remove_abandoned(folder, name, _SET, keep=current_set(folder, name))
        remove_abandoned(folder, name, _LINK)
        staged = _new_set_folder(folder, name)
    except OSError as error:
        raise WorkfaceError(f"cannot write the {what} in {folder}: {error.strerror or error}") from error
    try:
        yield staged
        _adopt_plain_files(folder, name, {*owned, *os.listdir(staged)})
        _install(folder, name, staged)
    except OSError as error:
        raise WorkfaceError(f"cannot write the {what} in {folder}: {error.strerror or error}") from error
    except WorkfaceError as error:
        # A file of the set that could not be written names the hidden set folder; the user knows the folder.
        if not isinstance(error.__cause__, OSError):
            raise
        cause = error.__cause__
        raise WorkfaceError(f"cannot write the {what} in {folder}: {cause.strerror or cause}") from cause
    finally:
        _remove_unless_current(folder, name, staged)


def current_set(folder: str | os.PathLike, name: str) -> str | None:
    """The name of the hidden folder that ``folder``'s set ``name`` shows, or None."""
    try:
        target = os.readlink(Path(folder) / f".{name}")
    except OSError:
        return None
    return target if is_staged_name(target, name, _SET) else None


def _new_set_folder(folder: Path, name: str) -> Path:
    staged = Path(tempfile.mkdtemp(prefix=staged_prefix(name), suffix=_SET, dir=folder))
    # mkdtemp's folders are private (0700); the set's is as readable as the folder the user gets.
    os.chmod(staged, new_folder_mode())
    return staged


def _install(folder: Path, name: str, staged: Path) -> None:
    """Show the files of ``staged`` in ``folder`` instead of the current set's."""
    for entry in sorted(os.listdir(staged)):
        _point(folder / entry, _link_target(name, entry), name)
    previous = _switch(folder, name, staged)
    # The new set is shown: what is left to tidy may fail (a file removed meanwhile) without failing the write.
    with contextlib.suppress(OSError):
        for entry in os.scandir(folder):
            if _is_link_of(entry, name) and not os.path.exists(entry.path):
                os.unlink(entry.path)
    _remove_set(folder, name, previous)


def _adopt_plain_files(folder: Path, name: str, owned: Collection[str]) -> None:
    """Turn the plain files named in ``owned`` into links to a set holding them, leaving what they read the same."""
    plain = [entry for entry in owned if (folder / entry).is_file() and not (folder / entry).is_symlink()]
    if not plain:
        return
    adopted = _new_set_folder(folder, name)
    try:
        for entry in os.scandir(folder):
            if (entry.name in plain or _is_link_of(entry, name)) and os.path.isfile(entry.path):
                _link_or_copy(Path(entry.path), adopted / entry.name)
        previous = _switch(folder, name, adopted)
        for entry in plain:
            _point(folder / entry, _link_target(name, entry), name)
        _remove_set(folder, name, previous)
    finally:
        _remove_unless_current(folder, name, adopted)


def _switch(folder: Path, name: str, set_folder: Path) -> str | None:
    """Make ``.NAME`` lead to ``set_folder``, in one rename; returns the set it led to before."""
    previous = current_set(folder, name)
    _point(folder / f".{name}", set_folder.name, name)
    return previous


def _point(path: Path, target: str, name: str) -> None:
    """Make ``path`` a link to ``target``, replacing what it was in one rename."""
    with contextlib.suppress(OSError):
        if os.readlink(path) == target:
            return
    temporary = path.parent / f"{staged_prefix(name)}{secrets.token_hex(4)}{_LINK}"
    os.symlink(target, temporary)
    try:
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def _link_target(name: str, entry: str) -> str:
    return f".{name}/{entry}"


def _is_link_of(entry: os.DirEntry, name: str) -> bool:
    """Whether ``entry`` is a set ``name``'s link to one of its files."""
    return entry.is_symlink() and os.readlink(entry.path) == _link_target(name, entry.name)


def _link_or_copy(source: Path, destination: Path) -> None:
    try:
        os.link(source, destination)
    except OSError:
        # Filesystems without hard links: a copy costs more and reads the same.
        shutil.copy2(source, destination)


def _remove_set(folder: Path, name: str, set_name: str | None) -> None:
    if set_name is not None and set_name != current_set(folder, name):
        shutil.rmtree(folder / set_name, ignore_errors=True)


def _remove_unless_current(folder: Path, name: str, set_folder: Path) -> None:
    _remove_set(folder, name, set_folder.name)
