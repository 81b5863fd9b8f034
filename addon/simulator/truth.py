"""The simulator's ground truth next to the photos: ``truth.json`` and ``truth/``.

Only evaluation may read these; the photo pipeline works from the images and ``cameras.json``.

``truth.json``::

    {"built_through": K or null, "built_elements": ["2O2Fr$t4X7Zf8NOew3FLOH", ...],
     "built_elements_file": "truth/built_elements.txt",
     "model": "name.ifc", "lighting": "noon", "occluders": 0, "seed": 0, "preset": "test",
     "objects": {"1": {"kind": "element", "name": ..., "global_id": ...}, "30000": {"kind": "occluder", ...}},
     "masks": {"cam_00.png": "truth/cam_00.index.png"},
     "depth": {"cam_00.png": "truth/cam_00.depth.npy"} or null}

``built_elements`` are the GlobalIds of the built elements in model order, the as-built state
however it was given; ``built_through`` is the plan step when it was given as one. The same ids
are in ``truth/built_elements.txt`` (:mod:`workface.core.io.element_id_files`), which
``--built-elements`` reads back; with nothing built there is no such file (an id file lists at
least one id) and ``built_elements_file`` is null.

Masks are 16-bit PNGs of object indices (0: ground, props and sky); depth maps are ``(h, w)
float32`` NPY, metres along the optical axis, ``inf`` where the ray hit nothing.
"""

import json
import os
from pathlib import Path

import cv2
import numpy as np

from workface.core.io.atomic_files import staged_path, write_json_atomic
from workface.core.io.element_id_files import write_element_ids

TRUTH_FILE = "truth.json"
TRUTH_FOLDER = "truth"
BUILT_ELEMENTS_FILE = "built_elements.txt"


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


def write_built_elements(photo_dir: Path, built_elements: list[str], model: str,
                         built_through: int | None) -> Path | None:
    """Write ``truth/built_elements.txt``, the built elements' ids; None when nothing is built.

    An id file must list some id, so with nothing built there is none (and an older one is removed).
    """
    path = Path(photo_dir) / TRUTH_FOLDER / BUILT_ELEMENTS_FILE
    if not built_elements:
        path.unlink(missing_ok=True)
        return None
    state = f"built through step {built_through}" if built_through is not None else "the given built elements"
    return write_element_ids(path, built_elements,
                             header_comment=f"Elements built in the simulated photos of {model}: {state}")


def write_truth(photo_dir: Path, image_names: list[str], objects: dict, depth: bool, *, model: str,
                built_through: int | None, built_elements: list[str], **facts) -> Path:
    """Write ``truth.json`` and ``truth/built_elements.txt``.

    ``objects`` is the object table; ``built_elements`` the built elements' GlobalIds in model order,
    ``built_through`` the plan step when the state was given as one; ``facts``: lighting, occluders, ...
    """
    photo_dir = Path(photo_dir)
    id_file = write_built_elements(photo_dir, built_elements, model, built_through)
    document = {
        "built_through": built_through,
        "built_elements": built_elements,
        "built_elements_file": None if id_file is None else id_file.relative_to(photo_dir).as_posix(),
        "model": model,
        **facts,
        "objects": objects,
        "masks": {name: mask_path(Path(""), name).as_posix() for name in image_names},
        "depth": {name: depth_path(Path(""), name).as_posix() for name in image_names} if depth else None,
    }
    return write_json_atomic(photo_dir / TRUTH_FILE, document)
