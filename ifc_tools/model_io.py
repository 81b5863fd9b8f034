"""Opening IFC files with clear errors, and saving them so that a crash never leaves a half-written file.

Reading checks the STEP envelope before handing the file to ifcopenshell, because ifcopenshell
reads a truncated file without complaint and reports a non-IFC file with a parser message
that does not say what is wrong. After parsing, every entity name in the file must belong to the
schema the header names: ifcopenshell drops the instances it does not know, so an IFC4 body
under an IFC2X3 header would load as elements without materials or geometry.

Saving writes the whole model to a hidden file in the target's folder, flushes it to disk and
only then renames it over the target (``os.replace`` is atomic within one filesystem). A save
that fails removes its hidden file; one that is killed leaves the original untouched, and the
next save of the same file removes the hidden file the killed process left. Saving to a
symbolic link writes the file it points to, so the link stays a link.
"""

import contextlib
import glob
import os
import re
import shutil
import tempfile
from pathlib import Path

import ifcopenshell
import ifcopenshell.ifcopenshell_wrapper

from workface.core.io.staged_names import process_is_alive
from workface.errors import WorkfaceError, first_line

SUPPORTED_SCHEMAS = ("IFC2X3", "IFC4", "IFC4X3")
_STEP_MAGIC = b"ISO-10303-21;"
_STEP_END = b"END-ISO-10303-21;"
_HEADER_BYTES = 64 * 1024
_SCHEMA_PATTERN = re.compile(rb"FILE_SCHEMA\s*\(\s*\(\s*'([^']*)'", re.IGNORECASE)
_COMMENT_PATTERN = re.compile(rb"/\*.*?\*/", re.DOTALL)
_STAGED_SUFFIX = ".workface-saving"
_INSTANCE_PATTERN = re.compile(rb"^[ \t]*#\d+[ \t]*=[ \t]*([A-Za-z][A-Za-z0-9_]*)[ \t]*\(", re.MULTILINE)
#: How many unknown entity names an error lists.
_LISTED_NAMES = 5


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
        model = ifcopenshell.open(str(path))
    except Exception as error:  # ifcopenshell raises several unrelated types for unreadable files
        message = first_line(error)
        raise WorkfaceError(f"{path}: cannot read IFC file: {message}") from error
    _check_entities_in_schema(path, model.schema_identifier)
    return model


def copy_model(model: ifcopenshell.file) -> ifcopenshell.file:
    """An independent copy of ``model``, so that a job can read it while the original is edited."""
    return ifcopenshell.file.from_string(model.to_string())


def read_schema_identifier(path: Path) -> str:
    """The schema named in the file's header, e.g. ``"IFC4X3_ADD2"``; WorkfaceError if it is no complete IFC-SPF
    file."""
    try:
        with open(path, "rb") as stream:
            head = stream.read(_HEADER_BYTES)
            stream.seek(0, os.SEEK_END)
            size = stream.tell()
            stream.seek(max(0, size - 1024))
            tail = stream.read()
    except OSError as error:
        raise WorkfaceError(f"{path}: cannot read: {error.strerror or error}") from error
    if not head.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(_STEP_MAGIC):
        raise WorkfaceError(f"{path}: not an IFC file (no ISO-10303-21 header)")
    match = _SCHEMA_PATTERN.search(_COMMENT_PATTERN.sub(b"", head))
    if match is None:
        raise WorkfaceError(f"{path}: not an IFC file (no FILE_SCHEMA in the header)")
    if not _COMMENT_PATTERN.sub(b"", tail).rstrip().endswith(_STEP_END):
        raise WorkfaceError(f"{path}: the IFC file is truncated (it does not end with END-ISO-10303-21;)")
    return match.group(1).decode("ascii", errors="replace").strip().upper()


def _check_entities_in_schema(path: Path, schema_identifier: str) -> None:
    """Raise WorkfaceError naming the entities of the file that its header's schema does not define."""
    with open(path, "rb") as stream:
        names = {name.decode("ascii").upper() for name in set(_INSTANCE_PATTERN.findall(stream.read()))}
    unknown = _undefined_entities(names, schema_identifier)
    if not unknown:
        return
    listed = ", ".join(unknown[:_LISTED_NAMES]) + (f" and {len(unknown) - _LISTED_NAMES} more"
                                                   if len(unknown) > _LISTED_NAMES else "")
    fitting = [schema for schema in ("IFC2X3", "IFC4", "IFC4X3_ADD2")
               if schema != schema_identifier and not _undefined_entities(names, schema)]
    guess = f"; they all are {fitting[0]} entities: is the FILE_SCHEMA header wrong?" if fitting else ""
    raise WorkfaceError(f"{path}: the header says {schema_identifier}, but {len(unknown)} entity types of the file "
                        f"are not in that schema: {listed}{guess}")


def _undefined_entities(names: set[str], schema_identifier: str) -> list[str]:
    schema = ifcopenshell.ifcopenshell_wrapper.schema_by_name(schema_identifier)
    unknown = []
    for name in sorted(names):
        try:
            schema.declaration_by_name(name)
        except RuntimeError:
            unknown.append(name)
    return unknown


def is_supported_schema(schema_identifier: str) -> bool:
    """True for IFC2X3, IFC4 and every IFC4X3 release (IFC4X3, IFC4X3_ADD2, ...)."""
    if schema_identifier in ("IFC2X3", "IFC4"):
        return True
    return schema_identifier == "IFC4X3" or schema_identifier.startswith("IFC4X3_")


def save_ifc_atomic(model: ifcopenshell.file, path: str | os.PathLike, backup: bool = True) -> Path:
    """Write ``model`` to ``path`` so that ``path`` is at every moment either the old or the complete new file.

    When ``path`` exists and ``backup`` is true, the previous file is kept as ``<path>.bak``
    (replacing an older ``.bak``). A symbolic link is written through: the file it points to
    is replaced (and backed up beside itself), the link is kept. Returns ``path``.

    Raises
    ------
    WorkfaceError
        If the folder is missing, ``path`` or its ``.bak`` is not a file, ``path`` is read-only,
        or the system refuses the write (permission, full disk); the old file is then untouched.
    """
    path = Path(path)
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise WorkfaceError(f"{path}: folder {folder} does not exist")
    previous = _existing_file_status(target)
    keep_backup = previous is not None and backup
    if keep_backup:
        _check_backup_slot(target)
    data = model.to_string().encode("utf-8")
    mode = previous.st_mode & 0o7777 if previous is not None else _new_file_mode()
    try:
        with _staged_file(folder, target.name, mode) as (fd, staged):
            _write_chunks(fd, data)
            os.fsync(fd)
            if keep_backup:
                _keep_backup(target)
            os.replace(staged, target)
    except OSError as error:
        raise WorkfaceError(f"{path}: cannot write the model: {error.strerror or error}") from error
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


def _check_backup_slot(path: Path) -> None:
    backup = _backup_path(path)
    if backup.exists() and not backup.is_file():
        raise WorkfaceError(f"{backup}: exists and is not a file, so the previous model cannot be kept there; "
                            "move it away or save with --no-backup")


def _backup_path(path: Path) -> Path:
    return path.with_name(path.name + ".bak")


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
        if pid_text.isdigit() and not process_is_alive(int(pid_text)):
            with contextlib.suppress(FileNotFoundError):
                leftover.unlink()


def _keep_backup(path: Path) -> None:
    backup = _backup_path(path)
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
