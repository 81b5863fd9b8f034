"""Element id files: a set of elements as their GlobalIds, one a line.

``workface synth-cloud --built-elements`` and ``workface simulate --built-elements`` read the
as-built state from such a file, and the simulator writes the state it rendered as one::

    # foundation.ifc: the elements crews A and B have built
    2O2Fr$t4X7Zf8NOew3FLOH
    1hOSvn6df7F8_7GcBWlR72   # the corner block

Blank lines are ignored and ``#`` starts a comment, on a line of its own or after an id. An id
listed twice counts once; the file's order is kept.
"""

import os
from collections.abc import Iterable
from pathlib import Path

from workface.core.io.atomic_files import write_text_atomic
from workface.errors import WorkfaceError

COMMENT = "#"


def read_element_ids(path: str | os.PathLike) -> list[str]:
    """The element ids listed in ``path``, in file order, each once.

    Raises
    ------
    WorkfaceError
        When the file is missing, unreadable or not UTF-8 text, when a line holds more than
        one word, or when it lists no id.
    """
    path = Path(path)
    ids: dict[str, None] = {}
    for number, line in enumerate(_read_text(path).splitlines(), start=1):
        words = line.split(COMMENT, 1)[0].split()
        if len(words) > 1:
            raise WorkfaceError(f"{path}, line {number}: one element id per line, got {' '.join(words)!r}")
        ids.update(dict.fromkeys(words))
    if not ids:
        raise WorkfaceError(f"{path} lists no element ids (one GlobalId a line)")
    return list(ids)


def write_element_ids(path: str | os.PathLike, ids: Iterable[str], header_comment: str | None = None) -> Path:
    """Write ``ids`` to ``path`` atomically, one a line, after ``header_comment`` as ``#`` lines.

    Returns the path. Raises WorkfaceError when there is no id, or an id that would not read back
    (empty, with whitespace or ``#``).
    """
    ids = list(dict.fromkeys(ids))
    if not ids:
        raise WorkfaceError(f"no element ids to write to {path}")
    unreadable = [element_id for element_id in ids if COMMENT in element_id or element_id.split() != [element_id]]
    if unreadable:
        raise WorkfaceError(f"element ids with whitespace or {COMMENT!r} cannot be written to {path}: "
                            f"{', '.join(map(repr, unreadable))}")
    header = [f"{COMMENT} {line}".rstrip() for line in (header_comment or "").splitlines()]
    return write_text_atomic(path, "\n".join(header + ids) + "\n")


def _read_text(path: Path) -> str:
    try:
        # utf-8-sig: a byte-order mark (Windows editors write one) is not part of the first id.
        return path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise WorkfaceError(f"element id file not found: {path}") from None
    except UnicodeDecodeError as error:
        raise WorkfaceError(f"{path} is not UTF-8 text: {error.reason} at byte {error.start}") from None
    except OSError as error:
        raise WorkfaceError(f"cannot read the element id file {path}: {error.strerror or error}") from None
