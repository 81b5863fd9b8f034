"""What a capture's result depends on, as one content hash: reruns reuse a capture whose hash is unchanged.

The hash covers the bytes of the model, of every file in the photos folder (with its name), of the
cloud, of the cameras (a file, or every file of a COLMAP model folder), the capture date and the
settings that shape the result (detection parameters, dense method, ...). Names of files are part of
it only inside folders, so a capture whose files moved but did not change is still reused.
"""

import hashlib
import json
import os
from pathlib import Path

from workface.batch.manifest import Capture

#: Bytes read at a time: photos and clouds are large, memory is for the workers.
_CHUNK = 1 << 20


def capture_hash(capture: Capture, settings: dict) -> str | None:
    """The SHA-256 (hex) of ``capture``'s inputs and ``settings`` (JSON-ready), or None when an input
    cannot be read: the capture then runs and fails with the reader's own message."""
    digest = hashlib.sha256()
    digest.update(json.dumps({"settings": settings, "date": capture.date.isoformat() if capture.date else None},
                             sort_keys=True).encode())
    try:
        for role in ("model", "photos", "cloud", "cameras"):
            path = getattr(capture, role)
            digest.update(f"\0{role}\0".encode())
            if path is not None:
                _update_with_path(digest, path)
    except OSError:
        return None
    return digest.hexdigest()


def _update_with_path(digest, path: Path) -> None:
    """Add a file's bytes, or a folder's files (sorted by relative name) with their names and bytes."""
    if not path.is_dir():
        _update_with_file(digest, path)
        return
    files = sorted(Path(root, name) for root, _, names in os.walk(path) for name in names)
    if not files:
        raise FileNotFoundError(path)
    for file in files:
        digest.update(f"\0{file.relative_to(path).as_posix()}\0".encode())
        _update_with_file(digest, file)


def _update_with_file(digest, path: Path) -> None:
    with open(path, "rb") as file:
        while chunk := file.read(_CHUNK):
            digest.update(chunk)
