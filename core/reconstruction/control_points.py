"""Control points: BIM coordinates of marks seen in the site photos, to put an SfM model in the BIM frame.

The file is JSON::

    {"points": [{"world": [x, y, z], "observations": {"img_0001.png": [u, v], ...}}, ...]}

with at least 3 points; pixel coordinates are COLMAP's (centre of the top-left pixel at (0.5, 0.5)).
:func:`workface.core.reconstruction.sfm.align_to_control_points` triangulates each point from the registered
images that see it and fits the similarity.
"""

import json
import os
from pathlib import Path

import numpy as np

from workface.errors import WorkfaceError


def read_control_points(path: str | os.PathLike) -> list[tuple[np.ndarray, dict[str, np.ndarray]]]:
    """Control points from JSON: ``{"points": [{"world": [x, y, z], "observations": {"img.png": [u, v]}}]}``.

    ``world`` is the point in the BIM frame (metres), ``observations`` its pixel in each photo
    that shows it, in COLMAP's convention (the centre of the top-left pixel is (0.5, 0.5)). At
    least 3 points, not collinear; each counts once 2 registered photos observe it.

    Returns
    -------
    list of (world (3,) float64, {image name: (2,) float64 pixel})
    """
    path = Path(path)
    try:
        document = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as error:
        raise WorkfaceError(f"cannot read control points file {path}: {error}") from error
    except json.JSONDecodeError as error:
        raise WorkfaceError(f"control points file {path} is not valid JSON: {error}") from error
    entries = document.get("points") if isinstance(document, dict) else None
    if not isinstance(entries, list):
        raise WorkfaceError(f'{path}: a control points file holds {{"points": [{{"world": [x, y, z], '
                            f'"observations": {{"image.png": [u, v]}}}}, ...]}}')
    points = [_control_point(entry, f"{path}: control point {number}") for number, entry in enumerate(entries, 1)]
    if len(points) < 3:
        raise WorkfaceError(f"{path}: need at least 3 control points, found {len(points)}")
    return points


def _control_point(entry, where: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    if not isinstance(entry, dict):
        raise WorkfaceError(f'{where} must be an object with "world" and "observations"')
    observations = entry.get("observations")
    if not isinstance(observations, dict):
        raise WorkfaceError(f'{where}: "observations" must map image names to [u, v] pixels')
    return (_finite_numbers(entry.get("world"), 3, f'{where}: "world"'),
            {str(name): _finite_numbers(uv, 2, f"{where}: observations in {name}")
             for name, uv in observations.items()})


def _finite_numbers(value, count: int, what: str) -> np.ndarray:
    """``(count,) float64`` from a JSON list, or WorkfaceError naming ``what``."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        array = np.empty(0)
    if array.shape != (count,):
        raise WorkfaceError(f"{what} must be {count} numbers, got {json.dumps(value)}")
    if not np.all(np.isfinite(array)):
        raise WorkfaceError(f"{what} must be finite numbers, got {json.dumps(value)}")
    return array
