"""The render cache: a rendered image is reused whenever everything that shaped it is unchanged.

One entry per image, keyed by the SHA-256 of: the IFC file's bytes, the built elements' GlobalIds,
the camera (intrinsics and pose), the lighting, the occluders (count, seed and the rig that places
them), the render settings, the Blender runtime, and :data:`CACHE_VERSION`. Entries live in
``$WORKFACE_RENDER_CACHE`` (default ``~/.cache/workface/renders``), ``<key[:2]>/<key>/``.
"""

import hashlib
import json
import os
import shutil
from pathlib import Path

#: Bump when scene building, materials or lighting change what a render looks like.
CACHE_VERSION = 2
OBJECTS_FILE = "objects.json"
ENTRY_FILES = ("image.png", "index.npy", OBJECTS_FILE)
DEPTH_FILE = "depth.npy"


def default_cache_dir() -> Path:
    """``$WORKFACE_RENDER_CACHE``, else ``~/.cache/workface/renders``."""
    override = os.environ.get("WORKFACE_RENDER_CACHE")
    return Path(override) if override else Path.home() / ".cache" / "workface" / "renders"


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def render_key(**parts) -> str:
    """Hex SHA-256 of the JSON of ``parts`` (all JSON-serialisable) and the cache version."""
    text = json.dumps({"cache_version": CACHE_VERSION, **parts}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


class RenderCache:
    """Rendered images on disk, by key."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)

    def entry(self, key: str) -> Path:
        """The folder of ``key``'s entry (not created)."""
        return self.root / key[:2] / key

    def has(self, key: str, depth: bool = False) -> bool:
        """Whether the entry is complete (with the depth pass if ``depth``)."""
        names = ENTRY_FILES + ((DEPTH_FILE,) if depth else ())
        return all((self.entry(key) / name).is_file() for name in names)

    def store(self, key: str, rendered: Path) -> Path:
        """Move a worker's output folder ``rendered`` into the cache as ``key``'s entry; returns it."""
        entry = self.entry(key)
        entry.parent.mkdir(parents=True, exist_ok=True)
        wanted = [path.name for path in Path(rendered).iterdir()]
        if all((entry / name).is_file() for name in wanted):
            # Another process (a parallel test session) stored the same image meanwhile.
            shutil.rmtree(rendered)
            return entry
        shutil.rmtree(entry, ignore_errors=True)
        try:
            os.replace(rendered, entry)
        except OSError:
            if not all((entry / name).is_file() for name in wanted):
                raise
            shutil.rmtree(rendered)
        return entry
