"""The manifest of ``workface batch``: a CSV with one row a capture.

Columns ``capture,model,photos,cloud,cameras,date``: ``capture`` names the capture's result folder
``OUT/<capture>/``; ``model`` is its IFC plan; ``photos`` a folder of photos (``cameras``, when given,
are their known poses) or ``cloud`` an as-built cloud with its ``cameras``; ``date`` (``YYYY-MM-DD``,
may be empty) is the capture date passed to the detection. Relative paths are relative to the
manifest's folder. Whether the files exist is not the manifest's concern: a capture whose files are
missing fails on its own and the batch goes on.
"""

import csv
import datetime
import os
from dataclasses import dataclass
from pathlib import Path

from workface.errors import WorkfaceError, listing

#: The manifest's columns, in the order the summary repeats them.
COLUMNS = ("capture", "model", "photos", "cloud", "cameras", "date")
#: Characters a capture id may not hold: it is the name of a folder.
_FORBIDDEN_IN_ID = set('/\\:*?"<>|') | {chr(code) for code in range(32)}


@dataclass(frozen=True)
class Capture:
    """One row of the manifest, its paths made absolute.

    Attributes
    ----------
    capture : str
        The id; the capture's results go to ``OUT/<capture>/``.
    model : Path
    photos, cloud, cameras : Path or None
        ``photos`` (with optional ``cameras``), or ``cloud`` with ``cameras``.
    date : datetime.date or None
    """

    capture: str
    model: Path
    photos: Path | None
    cloud: Path | None
    cameras: Path | None
    date: datetime.date | None


def read_manifest(path: str | os.PathLike) -> list[Capture]:
    """The captures of the manifest at ``path``; WorkfaceError naming the file and row for anything wrong."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as file:
            rows = list(csv.reader(file))
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise WorkfaceError(f"cannot read the manifest {path}: {getattr(error, 'strerror', None) or error}") from error
    if not rows:
        raise WorkfaceError(f"the manifest {path} is empty; its first row names the columns {', '.join(COLUMNS)}")
    header = [name.strip() for name in rows[0]]
    missing = [name for name in COLUMNS if name not in header]
    if missing:
        raise WorkfaceError(f"the manifest {path} lacks the columns {', '.join(missing)}")
    column = {name: header.index(name) for name in COLUMNS}
    captures = [_capture(path, number, row, column) for number, row in enumerate(rows[1:], start=2)
                if any(cell.strip() for cell in row)]
    if not captures:
        raise WorkfaceError(f"the manifest {path} lists no capture")
    _check_unique(path, captures)
    return captures


def _capture(path: Path, number: int, row: list[str], column: dict[str, int]) -> Capture:
    cells = {name: row[index].strip() if index < len(row) else "" for name, index in column.items()}
    where = f"the manifest {path}, row {number}"
    capture = cells["capture"]
    if not capture or capture in (".", "..") or capture.startswith(".") or _FORBIDDEN_IN_ID & set(capture):
        raise WorkfaceError(f"{where}: the capture id {capture!r} cannot name a folder (give letters, digits, "
                            "'-' or '_', not starting with '.')")
    if not cells["model"]:
        raise WorkfaceError(f"{where}: capture {capture} has no model")
    if bool(cells["photos"]) == bool(cells["cloud"]):
        raise WorkfaceError(f"{where}: capture {capture} needs either photos or a cloud, and not both")
    if cells["cloud"] and not cells["cameras"]:
        raise WorkfaceError(f"{where}: capture {capture} has a cloud but no cameras")
    folder = path.parent
    return Capture(capture=capture, model=_resolved(folder, cells["model"]),
                   photos=_resolved(folder, cells["photos"]), cloud=_resolved(folder, cells["cloud"]),
                   cameras=_resolved(folder, cells["cameras"]), date=_date(where, capture, cells["date"]))


def _resolved(folder: Path, cell: str) -> Path | None:
    return (folder / cell).absolute() if cell else None


def _date(where: str, capture: str, cell: str) -> datetime.date | None:
    if not cell:
        return None
    try:
        return datetime.date.fromisoformat(cell)
    except ValueError as error:
        raise WorkfaceError(f"{where}: capture {capture} has the date {cell!r}, not YYYY-MM-DD") from error


def _check_unique(path: Path, captures: list[Capture]) -> None:
    seen, repeated = set(), []
    for capture in captures:
        # Folders differ only in case on some file systems, so such ids would share one.
        key = capture.capture.casefold()
        if key in seen and capture.capture not in repeated:
            repeated.append(capture.capture)
        seen.add(key)
    if repeated:
        raise WorkfaceError(f"the manifest {path} lists these capture ids more than once: {listing(repeated)}")
