"""The simulator's ground truth next to the photos: ``truth.json`` and ``truth/``.

Only evaluation may read these; the photo pipeline works from the images and ``cameras.json``.

``truth.json``::

    {"built_through": K, "model": "name.ifc", "lighting": "noon", "occluders": 0, "seed": 0,
     "preset": "test",
     "objects": {"1": {"kind": "element", "name": ..., "global_id": ...}, "30000": {"kind": "occluder", ...}},
     "masks": {"cam_00.png": "truth/cam_00.index.png"},
     "depth": {"cam_00.png": "truth/cam_00.depth.npy"} or null}

Masks are 16-bit PNGs of object indices (0: ground, props and sky); depth maps are ``(h, w)
float32`` NPY, metres along the optical axis, ``inf`` where the ray hit nothing.
"""

import json
import os
from pathlib import Path

import cv2
import numpy as np

from workface.core.io.atomic_files import staged_path, write_json_atomic

TRUTH_FILE = "truth.json"
TRUTH_FOLDER = "truth"


def mask_path(photo_dir: Path, image_name: str) -> Path:
    return Path(photo_dir) / TRUTH_FOLDER / f"{Path(image_name).stem}.index.png"


def depth_path(photo_dir: Path, image_name: str) -> Path:
    return Path(photo_dir) / TRUTH_FOLDER / f"{Path(image_name).stem}.depth.npy"


def read_truth(photo_dir: str | os.PathLike) -> dict:
    """The ``truth.json`` document of a simulator photo folder."""
    return json.loads((Path(photo_dir) / TRUTH_FILE).read_text())


def read_mask(photo_dir: str | os.PathLike, image_name: str) -> np.ndarray:
    """``(h, w) uint16`` object-index mask of one photo."""
    mask = cv2.imread(str(mask_path(Path(photo_dir), image_name)), cv2.IMREAD_UNCHANGED)
    if mask is None:
        raise FileNotFoundError(f"no mask for {image_name} in {photo_dir}")
    return mask


def read_depth(photo_dir: str | os.PathLike, image_name: str) -> np.ndarray:
    """``(h, w) float32`` depth map of one photo (rendered with ``depth=True``)."""
    return np.load(depth_path(Path(photo_dir), image_name))


def write_mask(photo_dir: Path, image_name: str, mask: np.ndarray) -> Path:
    """Write an ``(h, w) uint16`` mask as a 16-bit PNG, atomically."""
    path = mask_path(photo_dir, image_name)
    path.parent.mkdir(parents=True, exist_ok=True)
    with staged_path(path) as staged:
        if not cv2.imwrite(str(staged), np.asarray(mask, np.uint16)):
            raise OSError(f"cannot write {path}")
    return path


def write_truth(photo_dir: Path, image_names: list[str], objects: dict, depth: bool, **facts) -> Path:
    """Write ``truth.json``: ``facts`` (built_through, model, lighting, ...), the object table and file paths."""
    photo_dir = Path(photo_dir)
    document = {
        **facts,
        "objects": objects,
        "masks": {name: mask_path(Path(""), name).as_posix() for name in image_names},
        "depth": {name: depth_path(Path(""), name).as_posix() for name in image_names} if depth else None,
    }
    return write_json_atomic(photo_dir / TRUTH_FILE, document)
