"""Writing files so that readers never see half of one.

Everything a user gets (reports, clouds, cameras, plans, photos) is written to a temporary file in
the target's folder and renamed over the target only once it is complete: ``os.replace`` is atomic
within one filesystem, so an interrupted run leaves either the old file or the new one.
"""

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from workface.errors import WorkfaceError


@contextlib.contextmanager
def staged_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``path``, renamed over it when the block succeeds, removed when it fails.

    The temporary name ends with ``path``'s suffix, so writers that pick the format from the
    extension (Open3D, OpenCV, numpy) write the right one.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        descriptor, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".partial{path.suffix}", dir=path.parent)
    except OSError as error:
        raise WorkfaceError(f"cannot write {path}: {error.strerror or error}") from error
    os.close(descriptor)
    staged = Path(name)
    try:
        yield staged
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(staged, 0o666 & ~umask)
        os.replace(staged, path)
    finally:
        staged.unlink(missing_ok=True)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically; returns the path."""
    with staged_path(path) as staged:
        staged.write_text(text, encoding="utf-8", newline="")
    return Path(path)


def write_json_atomic(path: str | os.PathLike, document, indent: int = 1) -> Path:
    """Write ``document`` as JSON to ``path`` atomically; returns the path."""
    return write_text_atomic(path, json.dumps(document, indent=indent) + "\n")
