"""Camera rigs: where the simulator's cameras stand and what they look at.

A rig is a list of named viewpoints (eye, target, up), independent of the camera's intrinsics;
:meth:`Rig.cameras` turns it into :class:`~workface.core.cameras.camera.Camera` objects for a named
camera preset. Rig JSON::

    {
      "format": "workface-rig",
      "version": 1,
      "name": "group4",
      "stereo_baseline": 0.12,
      "cameras": [
        {"name": "cam_00", "eye": [x, y, z], "target": [x, y, z], "up": [0, 0, 1]}
      ]
    }

Generators follow the paper's captures: :func:`group` (its simulation's groups of 4 cameras),
:func:`around` (cameras on a circle) and :func:`tripod` (its physical sets of 12 images: a
stereo pair on a tripod whose column is raised 5 times by 0.06 m). :func:`rig_preset` computes
the named presets ``group4``, ``around8`` and ``tripod12`` from the model's bounds.
All coordinates are world (BIM) metres, Z up. ``stereo_baseline`` (optional) marks a rig of
stereo shots: viewpoints ``left_*`` and ``right_*`` that baseline apart, whose COLMAP rig config
:meth:`Rig.sensor_rig_config` gives.
"""

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workface.core.cameras.camera import Camera, cam_from_world_look_at, camera_preset
from workface.core.cameras.sensor_rig import LEFT_PREFIX, RIGHT_PREFIX, stereo_rig_config
from workface.core.io.atomic_files import write_json_atomic
from workface.core.io.json_documents import read_document
from workface.errors import WorkfaceError

RIG_FORMAT = "workface-rig"
RIG_VERSION = 1
RIG_PRESETS = ("group4", "around8", "tripod12")

#: The paper's visibility distance (m): voxels further from every camera count as unseen.
VISIBILITY_DISTANCE = 4.0
#: The ZED 2i's stereo baseline (m), the left/right spacing of the tripod pattern.
ZED_BASELINE = 0.12
#: Below this sine of the angle between up and the line of sight (about 0.06 degrees) the roll is ill-defined.
_MIN_UP_SINE = 1e-3


@dataclass(frozen=True)
class Viewpoint:
    """One camera of a rig: its centre ``eye`` (3,), the point ``target`` (3,) it looks at, and ``up`` (3,)."""

    name: str
    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    def __post_init__(self):
        for attribute in ("eye", "target", "up"):
            value = np.asarray(getattr(self, attribute), dtype=np.float64).reshape(3)
            if not np.all(np.isfinite(value)):
                raise WorkfaceError(f"rig camera {self.name}: {attribute} is not finite")
            object.__setattr__(self, attribute, value)
        if np.linalg.norm(self.target - self.eye) == 0:
            raise WorkfaceError(f"rig camera {self.name}: target coincides with the eye")
        # An up along the line of sight (or none) leaves the roll about that line undefined.
        forward = (self.target - self.eye) / np.linalg.norm(self.target - self.eye)
        up_norm = np.linalg.norm(self.up)
        if up_norm == 0 or np.linalg.norm(np.cross(forward, self.up / up_norm)) < _MIN_UP_SINE:
            raise WorkfaceError(f"rig camera {self.name}: up {self.up.tolist()} is zero or along the line of sight, "
                                "so the image's roll is undefined; give an up vector across the view")


@dataclass(frozen=True)
class Rig:
    """A named list of :class:`Viewpoint`; ``stereo_baseline`` (m) when they are a stereo camera's shots."""

    name: str
    viewpoints: tuple[Viewpoint, ...]
    stereo_baseline: float | None = None

    def cameras(self, preset: str = "test", extension: str = ".png") -> list[Camera]:
        """PINHOLE cameras of a :data:`~workface.core.cameras.camera.CAMERA_PRESETS` preset, one per viewpoint.

        Images are named ``<viewpoint name><extension>``.
        """
        cameras = []
        for viewpoint in self.viewpoints:
            cam_from_world = cam_from_world_look_at(viewpoint.eye, viewpoint.target, viewpoint.up)
            cameras.append(camera_preset(preset, viewpoint.name + extension, cam_from_world))
        return cameras

    def sensor_rig_config(self, preset: str = "test") -> list[dict] | None:
        """COLMAP rig config of the stereo camera (with ``preset``'s intrinsics), None for other rigs."""
        if self.stereo_baseline is None:
            return None
        return stereo_rig_config(self.stereo_baseline, self.cameras(preset)[0])

    def to_json(self) -> dict:
        """The rig JSON document."""
        document = {"format": RIG_FORMAT, "version": RIG_VERSION, "name": self.name}
        if self.stereo_baseline is not None:
            document["stereo_baseline"] = self.stereo_baseline
        document["cameras"] = [{"name": v.name, "eye": v.eye.tolist(), "target": v.target.tolist(),
                                "up": v.up.tolist()} for v in self.viewpoints]
        return document


def read_rig(path: str | os.PathLike) -> Rig:
    """Read a rig JSON file (see the module docstring)."""
    path = Path(path)
    document = read_document(path, RIG_FORMAT, RIG_VERSION, "rig JSON")
    viewpoints = []
    for index, entry in enumerate(document.get("cameras", [])):
        try:
            viewpoints.append(Viewpoint(name=str(entry["name"]), eye=entry["eye"], target=entry["target"],
                                        up=entry.get("up", (0.0, 0.0, 1.0))))
        except (KeyError, TypeError, ValueError) as error:
            raise WorkfaceError(f"{path}: rig camera {index} is malformed ({error!r})") from error
    if not viewpoints:
        raise WorkfaceError(f"{path} lists no cameras")
    names = [v.name for v in viewpoints]
    if len(set(names)) != len(names):
        raise WorkfaceError(f"{path}: rig camera names must be unique")
    baseline = document.get("stereo_baseline")
    if baseline is not None and not (isinstance(baseline, (int, float)) and baseline > 0):
        raise WorkfaceError(f"{path}: stereo_baseline must be a positive number of metres")
    return Rig(name=str(document.get("name", path.stem)), viewpoints=tuple(viewpoints),
               stereo_baseline=None if baseline is None else float(baseline))


def write_rig(rig: Rig, path: str | os.PathLike) -> Path:
    """Write ``rig`` as JSON, atomically; returns the path."""
    return write_json_atomic(path, rig.to_json())


def around(centre: np.ndarray, radius: float, height: float, count: int = 8, target: np.ndarray | None = None,
           start_degrees: float = -90.0, name: str = "around") -> Rig:
    """``count`` cameras evenly spaced on a horizontal circle, all aimed at ``target``.

    Parameters
    ----------
    centre : (3,) float64
        Centre of the circle (its z is ignored; cameras stand at ``height``).
    radius, height : float
        Circle radius and camera height (world z), metres.
    target : (3,) float64, optional
        Point every camera looks at; ``centre`` by default.
    start_degrees : float
        Azimuth of the first camera, counter-clockwise from +X (-90: on the -Y side).
    """
    centre = np.asarray(centre, dtype=np.float64)
    target = centre if target is None else np.asarray(target, dtype=np.float64)
    if count < 1 or radius <= 0:
        raise WorkfaceError("an `around` rig needs at least one camera and a positive radius")
    angles = np.radians(start_degrees) + 2.0 * np.pi * np.arange(count) / count
    viewpoints = tuple(
        Viewpoint(f"cam_{i:02d}", np.array([centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a), height]),
                  target)
        for i, a in enumerate(angles))
    return Rig(name, viewpoints)


def group(target: np.ndarray, direction: np.ndarray, distance: float = 2.5, spread_degrees: float = 17.5,
          count: int = 4, height: float | None = None, name: str = "group") -> Rig:
    """The paper's camera group: ``count`` cameras on an arc ``spread_degrees`` apart, facing ``target``.

    Parameters
    ----------
    target : (3,) float64
        Point the group looks at.
    direction : (3,) float64
        Horizontal direction from the target towards the middle of the group.
    distance : float
        Horizontal distance of every camera from the target (the paper: 1.5-3 m).
    height : float, optional
        Camera height (world z); the target's height by default.
    """
    target = np.asarray(target, dtype=np.float64)
    direction = _horizontal_unit(direction)
    if count < 1 or distance <= 0:
        raise WorkfaceError("a camera group needs at least one camera and a positive distance")
    height = target[2] if height is None else height
    middle = np.arctan2(direction[1], direction[0])
    angles = middle + np.radians(spread_degrees) * (np.arange(count) - (count - 1) / 2.0)
    viewpoints = tuple(
        Viewpoint(f"cam_{i:02d}",
                  np.array([target[0] + distance * np.cos(a), target[1] + distance * np.sin(a), height]), target)
        for i, a in enumerate(angles))
    return Rig(name, viewpoints)


def tripod(target: np.ndarray, direction: np.ndarray, distance: float = 2.0, base_height: float = 1.0,
           raise_step: float = 0.06, raises: int = 5, baseline: float = ZED_BASELINE, name: str = "tripod") -> Rig:
    """The paper's physical image set: a stereo pair on a tripod, its column raised ``raises`` times.

    With the defaults: heights ``base_height + 0, 0.06, ..., 0.30`` m, a left and a right image at
    each (``baseline`` apart, both looking parallel at ``target``'s direction), 12 images, named
    ``left_00`` ... ``right_05`` as the rig config of :mod:`workface.core.cameras.sensor_rig` expects.
    """
    target = np.asarray(target, dtype=np.float64)
    direction = _horizontal_unit(direction)
    right = np.cross(-direction, [0.0, 0.0, 1.0])
    stand = target[:2] + distance * direction[:2]
    viewpoints = []
    for level in range(raises + 1):
        z = base_height + level * raise_step
        middle = np.array([stand[0], stand[1], z])
        # Raising the column translates the camera without turning it.
        aim = target + np.array([0.0, 0.0, z - base_height])
        for prefix, sign in ((LEFT_PREFIX, -0.5), (RIGHT_PREFIX, 0.5)):
            offset = sign * baseline * right
            viewpoints.append(Viewpoint(f"{prefix}{level:02d}", middle + offset, aim + offset))
    return Rig(name, tuple(viewpoints), stereo_baseline=baseline)


def rig_preset(name: str, model_bbox: np.ndarray, focus_bbox: np.ndarray | None = None) -> Rig:
    """A named rig computed from the model's bounds.

    Parameters
    ----------
    name : str
        ``group4``: the paper's 4-camera group facing the model's largest wall face (the -Y or -X
        side of the bounding box, whichever is longer), ``around8``: 8 cameras at 45 degree intervals,
        each 2.5 m from the nearest face of the bounding box (within the 4 m visibility distance),
        ``tripod12``: the paper's 12-image tripod set in front of the largest face.
    model_bbox : (2, 3) float64
        (min, max) corners of the model.
    focus_bbox : (2, 3) float64, optional
        Part of the model to aim at, e.g. the elements of the next plan step (the workface);
        the whole model by default.
    """
    model_bbox = _checked_bbox(model_bbox, "model")
    focus_bbox = model_bbox if focus_bbox is None else _checked_bbox(focus_bbox, "focus")
    ground = model_bbox[0, 2]
    if name == "around8":
        return _around_box(model_bbox, clearance=2.5, count=8, name=name)
    direction = _largest_face_normal(model_bbox)
    target = focus_bbox.mean(axis=0)
    # Distance from the focus centre: its half-depth along the view, plus enough to see its width.
    extent = focus_bbox[1] - focus_bbox[0]
    half_depth = 0.5 * abs(extent @ direction)
    width = float(np.hypot(*np.cross(direction, [0.0, 0.0, 1.0])[:2] * extent[:2]))
    if name == "group4":
        distance = half_depth + float(np.clip(0.8 * max(width, extent[2]) + 0.5, 1.5, 3.0))
        height = max(focus_bbox[1, 2] + 0.6, ground + 1.2)
        return group(target, direction, distance=distance, spread_degrees=17.5, count=4, height=height, name=name)
    if name == "tripod12":
        distance = half_depth + float(np.clip(0.8 * max(width, extent[2]) + 0.5, 1.5, 3.0))
        return tripod(target, direction, distance=distance, base_height=max(focus_bbox[1, 2] + 0.3, ground + 0.9),
                      name=name)
    raise WorkfaceError(f"unknown rig preset {name!r}; choose from {', '.join(RIG_PRESETS)}")


def workface_bbox(element_bboxes: np.ndarray, element_steps: np.ndarray, built_through: int) -> np.ndarray | None:
    """``(2, 3)`` bounds of the workface: the elements of step ``built_through + 1``.

    Falls back to the last built step's elements when the plan is complete, and to None when
    no element has a step.

    Parameters
    ----------
    element_bboxes : (m, 2, 3) float64
    element_steps : (m,) int, -1 for untagged elements
    built_through : int
    """
    element_bboxes = np.asarray(element_bboxes, dtype=np.float64).reshape(-1, 2, 3)
    element_steps = np.asarray(element_steps).reshape(-1)
    last_built = element_steps[element_steps <= built_through].max(initial=-1)
    for chosen in (element_steps == built_through + 1, (element_steps >= 0) & (element_steps == last_built)):
        if np.any(chosen):
            boxes = element_bboxes[chosen]
            return np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])
    return None


def bbox_sample_points(bboxes: np.ndarray, per_axis: int = 3) -> np.ndarray:
    """``(m * per_axis**3, 3) float64`` grid points spanning each of the ``(m, 2, 3)`` boxes."""
    bboxes = np.asarray(bboxes, dtype=np.float64).reshape(-1, 2, 3)
    fractions = np.linspace(0.0, 1.0, per_axis)
    grid = np.stack(np.meshgrid(fractions, fractions, fractions, indexing="ij"), axis=-1).reshape(-1, 3)
    points = bboxes[:, None, 0, :] + grid[None, :, :] * (bboxes[:, None, 1, :] - bboxes[:, None, 0, :])
    return points.reshape(-1, 3)


def validate_rig(cameras: list[Camera], element_bboxes: np.ndarray,
                 max_distance: float = VISIBILITY_DISTANCE * 2.0) -> None:
    """Check that every camera sees some of the model and none stands inside an element.

    Parameters
    ----------
    cameras : list of Camera
    element_bboxes : (m, 2, 3) float64
        (min, max) boxes of the model's elements.
    max_distance : float
        A camera "sees" a point in its image closer than this (m).

    Raises
    ------
    WorkfaceError
        Naming the first camera that fails, and why.
    """
    element_bboxes = np.asarray(element_bboxes, dtype=np.float64).reshape(-1, 2, 3)
    if len(element_bboxes) == 0:
        raise WorkfaceError("the model has no elements with geometry to point cameras at")
    samples = bbox_sample_points(element_bboxes)
    for camera in cameras:
        centre = camera.centre_world
        inside = np.all((element_bboxes[:, 0] < centre) & (centre < element_bboxes[:, 1]), axis=1)
        if np.any(inside):
            raise WorkfaceError(f"rig camera {camera.image_name} at {np.round(centre, 3).tolist()} is inside "
                                f"element {int(np.argmax(inside))}'s bounding box")
        pixels, depth = camera.project(samples)
        seen = camera.in_image(pixels) & (depth > 0) & (np.linalg.norm(samples - centre, axis=1) < max_distance)
        if not np.any(seen):
            raise WorkfaceError(f"rig camera {camera.image_name} sees none of the model "
                                f"(nothing within {max_distance} m in its image)")


def _around_box(bbox: np.ndarray, clearance: float, count: int, name: str) -> Rig:
    """``count`` cameras at equal azimuth steps, each ``clearance`` beyond where its ray leaves the box."""
    centre = bbox.mean(axis=0)
    half = 0.5 * (bbox[1] - bbox[0])
    height = max(bbox[1, 2] + 0.6, bbox[0, 2] + 1.2)
    viewpoints = []
    for i in range(count):
        angle = np.radians(-90.0) + 2.0 * np.pi * i / count
        u = np.array([np.cos(angle), np.sin(angle)])
        with np.errstate(divide="ignore"):
            exit_distance = float(np.min(np.where(np.abs(u) > 1e-12, half[:2] / np.abs(u), np.inf)))
        radius = exit_distance + clearance
        eye = np.array([centre[0] + radius * u[0], centre[1] + radius * u[1], height])
        viewpoints.append(Viewpoint(f"cam_{i:02d}", eye, centre))
    return Rig(name, tuple(viewpoints))


def _largest_face_normal(bbox: np.ndarray) -> np.ndarray:
    """Outward normal (3,) of the larger vertical side of ``bbox``, on its -Y or -X side."""
    extent = bbox[1] - bbox[0]
    return np.array([0.0, -1.0, 0.0]) if extent[0] >= extent[1] else np.array([-1.0, 0.0, 0.0])


def _horizontal_unit(direction: np.ndarray) -> np.ndarray:
    direction = np.asarray(direction, dtype=np.float64).reshape(3).copy()
    direction[2] = 0.0
    norm = np.linalg.norm(direction)
    if norm == 0:
        raise WorkfaceError("the direction towards the cameras must have a horizontal component")
    return direction / norm


def _checked_bbox(bbox: np.ndarray, what: str) -> np.ndarray:
    bbox = np.asarray(bbox, dtype=np.float64).reshape(2, 3)
    if not np.all(np.isfinite(bbox)) or np.any(bbox[1] < bbox[0]):
        raise WorkfaceError(f"the {what} bounding box is empty or not finite")
    return bbox
