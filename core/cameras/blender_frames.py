"""Blender cameras <-> Workface cameras (COLMAP conventions), on plain arrays.

A Blender camera looks down its local -Z axis with +Y up in the image; a COLMAP camera looks down
+Z with +Y down. With ``R_world_from_blender`` the rotation of the camera object's
``matrix_world`` and ``C`` its location::

    R_cam_from_world = diag(1, -1, -1) @ R_world_from_blender.T
    t_cam_from_world = -R_cam_from_world @ C

Intrinsics: Blender's focal length ``lens`` (mm) spans ``sensor_width`` (mm) over the pixels of
the sensor-fit dimension; ``shift_x`` and ``shift_y`` move the principal point in units of that
dimension, with +shift_y moving it up. Blender renders square pixels without lens distortion, so
only cameras with ``fx == fy`` and no distortion can be rendered.

Nothing here imports bpy: the add-on reads ``obj.matrix_world`` and ``obj.data`` into
:class:`BlenderCamera` and back.
"""

from dataclasses import dataclass

import numpy as np

from workface.core.cameras.camera import Camera
from workface.core.transforms import Rigid3
from workface.errors import WorkfaceError

#: COLMAP camera frame expressed in the Blender camera frame (flip Y and Z).
BLENDER_FROM_COLMAP_CAM = np.diag([1.0, -1.0, -1.0])

#: Sensor width used when converting a Workface camera to Blender; any value works, this is Blender's default.
DEFAULT_SENSOR_WIDTH_MM = 36.0


@dataclass(frozen=True)
class BlenderCamera:
    """The settings of a Blender camera object that fix its projection.

    Attributes
    ----------
    matrix_world : (4, 4) float64
        ``world_from_blender_cam`` of the camera object (rotation and location, no scale).
    lens : float
        Focal length in mm.
    sensor_width : float
        Sensor size in mm along the fit dimension.
    sensor_fit : str
        ``"HORIZONTAL"`` or ``"VERTICAL"`` (``"AUTO"`` is resolved to the larger dimension).
    shift_x, shift_y : float
        Lens shift in units of the fit dimension.
    width, height : int
        Render resolution in pixels (at 100 %).
    """

    matrix_world: np.ndarray
    lens: float
    sensor_width: float
    sensor_fit: str
    shift_x: float
    shift_y: float
    width: int
    height: int

    def __post_init__(self):
        object.__setattr__(self, "matrix_world", np.asarray(self.matrix_world, dtype=np.float64).reshape(4, 4))
        if self.sensor_fit not in ("AUTO", "HORIZONTAL", "VERTICAL"):
            raise WorkfaceError(f"unknown Blender sensor fit {self.sensor_fit!r}")

    @property
    def fit_pixels(self) -> int:
        """Number of pixels along the sensor-fit dimension."""
        if self.sensor_fit == "HORIZONTAL" or (self.sensor_fit == "AUTO" and self.width >= self.height):
            return self.width
        return self.height


def cam_from_world_from_matrix_world(matrix_world: np.ndarray) -> Rigid3:
    """COLMAP ``cam_from_world`` from a Blender ``matrix_world`` (4, 4).

    Scale in ``matrix_world`` is removed (columns normalised) before conversion.
    """
    matrix_world = np.asarray(matrix_world, dtype=np.float64).reshape(4, 4)
    world_from_blender = matrix_world[:3, :3] / np.linalg.norm(matrix_world[:3, :3], axis=0)
    rotation = BLENDER_FROM_COLMAP_CAM @ world_from_blender.T
    return Rigid3(rotation, -rotation @ matrix_world[:3, 3])


def matrix_world_from_cam_from_world(cam_from_world: Rigid3) -> np.ndarray:
    """Blender ``matrix_world`` (4, 4) float64 of a camera whose COLMAP pose is ``cam_from_world``."""
    rotation = cam_from_world.rotation
    matrix_world = np.eye(4)
    matrix_world[:3, :3] = rotation.T @ BLENDER_FROM_COLMAP_CAM
    matrix_world[:3, 3] = -rotation.T @ cam_from_world.translation
    return matrix_world


def camera_from_blender(blender_camera: BlenderCamera, image_name: str) -> Camera:
    """The PINHOLE :class:`Camera` that renders exactly like ``blender_camera``."""
    fit = blender_camera.fit_pixels
    focal = blender_camera.lens / blender_camera.sensor_width * fit
    cx = blender_camera.width / 2.0 - blender_camera.shift_x * fit
    cy = blender_camera.height / 2.0 + blender_camera.shift_y * fit
    return Camera(image_name=image_name, model="PINHOLE", width=blender_camera.width, height=blender_camera.height,
                  params=np.array([focal, focal, cx, cy]),
                  cam_from_world=cam_from_world_from_matrix_world(blender_camera.matrix_world))


def blender_from_camera(camera: Camera, sensor_width: float = DEFAULT_SENSOR_WIDTH_MM) -> BlenderCamera:
    """The Blender camera settings that render ``camera``'s image.

    Raises
    ------
    WorkfaceError
        If the camera has lens distortion or non-square pixels, which Blender cannot render.
    """
    if np.any(camera.distortion):
        raise WorkfaceError(f"camera {camera.image_name}: Blender cannot render lens distortion "
                            f"({camera.model} with non-zero coefficients)")
    fx, fy = camera.focal_lengths
    if not np.isclose(fx, fy, rtol=1e-9):
        raise WorkfaceError(f"camera {camera.image_name}: Blender renders square pixels only (fx={fx}, fy={fy})")
    fit = "HORIZONTAL" if camera.width >= camera.height else "VERTICAL"
    fit_pixels = camera.width if fit == "HORIZONTAL" else camera.height
    cx, cy = camera.principal_point
    return BlenderCamera(
        matrix_world=matrix_world_from_cam_from_world(camera.cam_from_world),
        lens=fx * sensor_width / fit_pixels,
        sensor_width=sensor_width,
        sensor_fit=fit,
        shift_x=(camera.width / 2.0 - cx) / fit_pixels,
        shift_y=(cy - camera.height / 2.0) / fit_pixels,
        width=camera.width,
        height=camera.height,
    )
