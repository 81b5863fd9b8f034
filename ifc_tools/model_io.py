"""Opening IFC files with clear errors, and saving them so that a crash never leaves a half-written file.

Reading checks the STEP envelope before handing the file to ifcopenshell, because ifcopenshell
reads a truncated file without complaint and reports a non-IFC file with a parser message
that does not say what is wrong.

Saving writes the whole model to a hidden file in the target's folder, flushes it to disk and
only then renames it over the target (``os.replace`` is atomic within one filesystem). A save
that fails removes its hidden file; one that is killed leaves the original untouched, and the
next save of the same file removes the hidden file the killed process left.
"""

import contextlib
import glob
import os
import re
import shutil
import tempfile
from pathlib import Path

import ifcopenshell

from workface.errors import WorkfaceError

SUPPORTED_SCHEMAS = ("IFC2X3", "IFC4", "IFC4X3")
_STEP_MAGIC = b"ISO-10303-21;"
_STEP_END = b"END-ISO-10303-21;"
_HEADER_BYTES = 64 * 1024
_SCHEMA_PATTERN = re.compile(rb"FILE_SCHEMA\s*\(\s*\(\s*'([^']*)'", re.IGNORECASE)
_COMMENT_PATTERN = re.compile(rb"/\*.*?\*/", re.DOTALL)
_STAGED_SUFFIX = ".workface-saving"


def open_ifc(path: str | os.PathLike) -> ifcopenshell.file:
    """Open an IFC-SPF file (IFC2X3, IFC4 or IFC4X3), or raise WorkfaceError saying what is wrong."""
    path = Path(path)
    if not path.exists():
        raise WorkfaceError(f"{path}: no such file")
    if not path.is_file():
        raise WorkfaceError(f"{path}: not a file")
    schema = read_schema_identifier(path)
    if not is_supported_schema(schema):
        raise WorkfaceError(f"{path}: unsupported IFC schema {schema} (supported: {', '.join(SUPPORTED_SCHEMAS)})")
    try:
        return ifcopenshell.open(str(path))
    except Exception as error:  # ifcopenshell raises several unrelated types for unreadable files
        message = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise WorkfaceError(f"{path}: cannot read IFC file: {message}") from error


def read_schema_identifier(path: Path) -> str:
    """The schema named in the file's header, e.g. ``"IFC4X3_ADD2"``; WorkfaceError if it is no complete IFC-SPF
    file."""
    with open(path, "rb") as stream:
        head = stream.read(_HEADER_BYTES)
        stream.seek(0, os.SEEK_END)
        size = stream.tell()
        stream.seek(max(0, size - 1024))
        tail = stream.read()
    if not head.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(_STEP_MAGIC):
        raise WorkfaceError(f"{path}: not an IFC file (no ISO-10303-21 header)")
    match = _SCHEMA_PATTERN.search(_COMMENT_PATTERN.sub(b"", head))
    if match is None:
        raise WorkfaceError(f"{path}: not an IFC file (no FILE_SCHEMA in the header)")
    if not _COMMENT_PATTERN.sub(b"", tail).rstrip().endswith(_STEP_END):
        raise WorkfaceError(f"{path}: the IFC file is truncated (it does not end with END-ISO-10303-21;)")
    return match.group(1).decode("ascii", errors="replace").strip().upper()


def is_supported_schema(schema_identifier: str) -> bool:
    """True for IFC2X3, IFC4 and every IFC4X3 release (IFC4X3, IFC4X3_ADD2, ...)."""
    if schema_identifier in ("IFC2X3", "IFC4"):
        return True
    return schema_identifier == "IFC4X3" or schema_identifier.startswith("IFC4X3_")


def save_ifc_atomic(model: ifcopenshell.file, path: str | os.PathLike, backup: bool = True) -> Path:
    """Write ``model`` to ``path`` so that ``path`` is at every moment either the old or the complete new file.

    When ``path`` exists and ``backup`` is true, the previous file is kept as ``<path>.bak``
    (replacing an older ``.bak``). Returns the path written.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise WorkfaceError(f"{path}: folder {folder} does not exist")
    previous = _existing_file_status(path)
    data = model.to_string().encode("utf-8")
    mode = previous.st_mode & 0o7777 if previous is not None else _new_file_mode()
    with _staged_file(folder, path.name, mode) as (fd, staged):
        _write_chunks(fd, data)
        os.fsync(fd)
        if previous is not None and backup:
            _keep_backup(path)
        os.replace(staged, path)
    _fsync_folder(folder)
    return path


def _existing_file_status(path: Path) -> os.stat_result | None:
    try:
        status = path.stat()
    except FileNotFoundError:
        return None
    if not path.is_file():
        raise WorkfaceError(f"{path}: exists and is not a file")
    if status.st_mode & 0o222 == 0:
        raise WorkfaceError(f"{path}: the file is read-only; write to another file with -o")
    return status


def _new_file_mode() -> int:
    """The mode ``open()`` would give a new file; mkstemp's private 0600 would surprise users."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _write_chunks(fd: int, data: bytes, chunk_bytes: int = 1 << 20) -> None:
    view = memoryview(data)
    while view:
        written = os.write(fd, view[:chunk_bytes])
        view = view[written:]


@contextlib.contextmanager
def _staged_file(folder: Path, name: str, mode: int):
    """Yield ``(fd, staged_path)`` of a new hidden file next to the target; it is removed if the block fails.

    The name carries the writer's process id so that a later save can recognise, and remove,
    what a killed writer left behind.
    """
    _remove_abandoned_staged_files(folder, name)
    fd, staged = tempfile.mkstemp(dir=folder, prefix=f".{name}.{os.getpid()}.", suffix=_STAGED_SUFFIX)
    try:
        os.fchmod(fd, mode)
        yield fd, staged
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(staged)
        raise
    finally:
        os.close(fd)


def _remove_abandoned_staged_files(folder: Path, name: str) -> None:
    for leftover in folder.glob(f".{glob.escape(name)}.*{_STAGED_SUFFIX}"):
        pid_text = leftover.name[len(name) + 2 :].split(".", 1)[0]
        if pid_text.isdigit() and not _process_is_alive(int(pid_text)):
            with contextlib.suppress(FileNotFoundError):
                leftover.unlink()


def _process_is_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _keep_backup(path: Path) -> None:
    backup = path.with_name(path.name + ".bak")
    with contextlib.suppress(FileNotFoundError):
        backup.unlink()
    try:
        os.link(path, backup)
    except OSError:
        # Filesystems without hard links: a copy costs more but keeps the same guarantee.
        shutil.copy2(path, backup)


def _fsync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
