"""Pinhole cameras in COLMAP's conventions: intrinsics, distortion and the ``cam_from_world`` pose.

Frames: the world frame is the BIM frame (metres, Z up). The camera frame is COLMAP's: the
camera looks down +Z, with +X to the right of the image and +Y down. A pose is stored as the
:class:`~workface.core.transforms.Rigid3` ``cam_from_world``: ``x_cam = rotation @ x_world + translation``.

Intrinsic parameters follow COLMAP's camera models and parameter order:

========================  =======================================
model                     params
========================  =======================================
``SIMPLE_PINHOLE``        f, cx, cy
``PINHOLE``               fx, fy, cx, cy
``SIMPLE_RADIAL``         f, cx, cy, k
``RADIAL``                f, cx, cy, k1, k2
``OPENCV``                fx, fy, cx, cy, k1, k2, p1, p2
``FULL_OPENCV``           fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6
========================  =======================================

Distortion acts on normalised coordinates ``(x, y)`` as in COLMAP (``colmap/sensor/models.h``) and OpenCV:
``x' = x R + 2 p1 x y + p2 (r^2 + 2 x^2)``, ``y' = y R + p1 (r^2 + 2 y^2) + 2 p2 x y`` with the radial factor
``R = (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)``; the simpler models are this one with
the coefficients they lack at zero. FULL_OPENCV's k3 is the r^6 term wide-angle lenses (drones, phones) need.

Pixel coordinates are COLMAP's too: the centre of the top-left pixel is (0.5, 0.5).

A camera is checked when it is made, so that a broken file is refused with the image and the
value named instead of giving a confident board (or exhausting memory: detection keeps arrays
per pixel). The bounds are those of real cameras, with a wide margin:

- image sides of :data:`MIN_IMAGE_SIDE` to :data:`MAX_IMAGE_SIDE` px and at most
  :data:`MAX_IMAGE_PIXELS` pixels (the largest photogrammetry sensors are 150 MP, 14204 x 10652);
- a field of view between :data:`MIN_FIELD_OF_VIEW_DEG` and :data:`MAX_FIELD_OF_VIEW_DEG` degrees
  on each axis (a 2000 mm lens on full frame sees 1 degree; the widest rectilinear lenses about
  125 degrees across, a fisheye fitted with these models stays under 120 since its fitted focal is
  that of the image centre, and COLMAP's mapper keeps focal lengths of at least 0.1 times the
  longer side, 157 degrees);
- the principal point inside the image;
- distortion coefficients of at most :data:`MAX_DISTORTION` in magnitude (normalised
  coordinates), COLMAP's own bound: its mapper drops cameras with larger ones as bogus
  (``max_extra_param``), and the radial distortion one-to-one out to the image's corners (increasing, and
  for FULL_OPENCV without a pole of its denominator before them);
- a finite pose whose centre lies within :data:`MAX_CENTRE_DISTANCE` metres of the origin.
"""

from dataclasses import dataclass, replace

import numpy as np

from workface.core.transforms import Rigid3, Similarity
from workface.errors import WorkfaceError

#: Number of parameters of each supported COLMAP camera model.
MODEL_PARAM_COUNT = {
    "SIMPLE_PINHOLE": 3,
    "PINHOLE": 4,
    "SIMPLE_RADIAL": 4,
    "RADIAL": 5,
    "OPENCV": 8,
    "FULL_OPENCV": 12,
}
#: The models with separate focal lengths fx, fy (their params open with fx, fy, cx, cy; the others' with f, cx, cy).
TWO_FOCAL_MODELS = ("PINHOLE", "OPENCV", "FULL_OPENCV")
#: Names of the coefficients of :attr:`Camera.distortion`, in OpenCV's order.
DISTORTION_NAMES = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")
#: Newton iterations at most when removing distortion (COLMAP's count).
MAX_UNDISTORTION_ITERATIONS = 100

#: The paper's cameras (Table 1) and a small one for tests: (width, height, f, cx, cy).
CAMERA_PRESETS = {
    "sim-2048": (2048, 1536, 1525.1, 1024.0, 768.0),
    # sim-2048 halved: 1024 x 768, the size the end-to-end time is measured at.
    "sim-1024": (1024, 768, 1525.1 / 2, 512.0, 384.0),
    "zed2i": (2208, 1242, 1063.6, 1107.2, 632.1),
    # Same field of view as sim-2048, at 640 x 480.
    "test": (640, 480, 1525.1 * 640 / 2048, 320.0, 240.0),
}

#: Image sides accepted, in pixels.
MIN_IMAGE_SIDE = 16
MAX_IMAGE_SIDE = 20_000
#: Pixels an image may have at most: 160 MP.
MAX_IMAGE_PIXELS = 160_000_000
#: Fields of view accepted on each image axis, in degrees.
MIN_FIELD_OF_VIEW_DEG = 1.0
MAX_FIELD_OF_VIEW_DEG = 160.0
#: Largest magnitude of a distortion coefficient (COLMAP's ``max_extra_param``).
MAX_DISTORTION = 1.0
#: Metres from the origin a camera centre may lie at most, as for cloud coordinates.
MAX_CENTRE_DISTANCE = 1e8


@dataclass(frozen=True)
class Camera:
    """One image's camera: COLMAP intrinsics plus the ``cam_from_world`` pose.

    Attributes
    ----------
    image_name : str
        File name of the image, relative to its photo folder.
    model : str
        COLMAP camera model name, one of :data:`MODEL_PARAM_COUNT`.
    width, height : int
        Image size in pixels.
    params : (k,) float64
        Intrinsic parameters in COLMAP order for ``model``.
    cam_from_world : Rigid3
        The pose: world points into the camera frame.
    """

    image_name: str
    model: str
    width: int
    height: int
    params: np.ndarray
    cam_from_world: Rigid3

    def __post_init__(self):
        if self.model not in MODEL_PARAM_COUNT:
            raise WorkfaceError(f"unsupported camera model {self.model!r} for {self.image_name}; "
                                f"supported: {', '.join(MODEL_PARAM_COUNT)}")
        params = np.asarray(self.params, dtype=np.float64).reshape(-1)
        if params.size != MODEL_PARAM_COUNT[self.model]:
            raise WorkfaceError(f"camera {self.image_name}: model {self.model} takes "
                                f"{MODEL_PARAM_COUNT[self.model]} parameters, got {params.size}")
        if not np.all(np.isfinite(params)):
            raise WorkfaceError(f"camera {self.image_name}: parameters {params.tolist()} are not all finite")
        object.__setattr__(self, "params", params)
        _check_pose(self)
        _check_image_size(self)
        _check_principal_point(self)
        _check_field_of_view(self)
        _check_distortion(self)

    @property
    def focal_lengths(self) -> tuple[float, float]:
        """(fx, fy) in pixels."""
        if self.model in TWO_FOCAL_MODELS:
            return float(self.params[0]), float(self.params[1])
        return float(self.params[0]), float(self.params[0])

    @property
    def principal_point(self) -> tuple[float, float]:
        """(cx, cy) in pixels."""
        if self.model in TWO_FOCAL_MODELS:
            return float(self.params[2]), float(self.params[3])
        return float(self.params[1]), float(self.params[2])

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 calibration matrix (distortion not included)."""
        fx, fy = self.focal_lengths
        cx, cy = self.principal_point
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])

    @property
    def distortion(self) -> np.ndarray:
        """``(8,) float64`` distortion coefficients k1, k2, p1, p2, k3, k4, k5, k6, zeros where the model has none.

        This is OpenCV's 8-coefficient vector, as ``cv2.projectPoints``, ``cv2.undistortPoints`` and
        ``cv2.initUndistortRectifyMap`` take it (with :attr:`K` and the principal point shifted by half a pixel).
        """
        coefficients = np.zeros(8)
        if self.model == "SIMPLE_RADIAL":
            coefficients[0] = self.params[3]
        elif self.model == "RADIAL":
            coefficients[:2] = self.params[3:5]
        elif self.model in ("OPENCV", "FULL_OPENCV"):
            coefficients[:self.params.size - 4] = self.params[4:]
        return coefficients

    @property
    def centre_world(self) -> np.ndarray:
        """(3,) float64 projection centre in world coordinates."""
        return -self.cam_from_world.rotation.T @ self.cam_from_world.translation

    @property
    def viewing_direction_world(self) -> np.ndarray:
        """(3,) float64 unit vector of the optical axis (+Z of the camera) in world coordinates."""
        return self.cam_from_world.rotation[2].copy()

    def img_from_cam(self, points_cam: np.ndarray) -> np.ndarray:
        """Project ``(n, 3)`` camera-frame points to ``(n, 2) float64`` pixels, with distortion.

        Points at or behind the camera (z <= 0) give NaN pixels.
        """
        points_cam = np.asarray(points_cam, dtype=np.float64).reshape(-1, 3)
        z = points_cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(z > 0, points_cam[:, 0] / z, np.nan)
            v = np.where(z > 0, points_cam[:, 1] / z, np.nan)
        u, v = self._distort(u, v)
        fx, fy = self.focal_lengths
        cx, cy = self.principal_point
        return np.column_stack([fx * u + cx, fy * v + cy])

    def project(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points into the image.

        Parameters
        ----------
        points_world : (n, 3) float64

        Returns
        -------
        pixels : (n, 2) float64
            COLMAP pixel coordinates; NaN for points behind the camera.
        depth : (n,) float64
            Z in the camera frame (negative behind the camera).
        """
        points_cam = self.cam_from_world.apply(points_world)
        return self.img_from_cam(points_cam), points_cam[:, 2].copy()

    def in_image(self, pixels: np.ndarray) -> np.ndarray:
        """``(n,) bool``: which ``(n, 2)`` pixel coordinates fall inside the image."""
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            return ((pixels[:, 0] >= 0) & (pixels[:, 0] < self.width)
                    & (pixels[:, 1] >= 0) & (pixels[:, 1] < self.height))

    def rays_world(self, pixels: np.ndarray) -> np.ndarray:
        """Unit viewing rays in world coordinates, ``(n, 3) float64``, for ``(n, 2)`` pixels.

        Distortion is removed by Newton iterations, as COLMAP does (see :meth:`_undistort`).
        """
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        fx, fy = self.focal_lengths
        cx, cy = self.principal_point
        u, v = self._undistort((pixels[:, 0] - cx) / fx, (pixels[:, 1] - cy) / fy)
        directions_cam = np.column_stack([u, v, np.ones_like(u)])
        directions_cam /= np.linalg.norm(directions_cam, axis=1, keepdims=True)
        return directions_cam @ self.cam_from_world.rotation

    def with_pose(self, cam_from_world: Rigid3) -> "Camera":
        """The same intrinsics at another ``cam_from_world`` pose."""
        return replace(self, cam_from_world=cam_from_world)

    def in_frame(self, new_from_world: Similarity) -> "Camera":
        """The camera posed in the frame ``new_from_world`` takes the world to.

        The camera frame scales with the scene, which projection ignores.
        """
        rotation = self.cam_from_world.rotation @ new_from_world.rotation.T
        translation = new_from_world.scale * self.cam_from_world.translation - rotation @ new_from_world.translation
        return self.with_pose(Rigid3(rotation, translation))

    def _distort(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Apply the model's distortion to ``(n,)`` normalised image coordinates (COLMAP's formulas)."""
        coefficients = self.distortion
        if not np.any(coefficients):
            return u, v
        k1, k2, p1, p2 = coefficients[:4]
        uu, vv, uv = u * u, v * v, u * v
        r2 = uu + vv
        radial = _radial_factor(coefficients, r2)[0] - 1.0 if np.any(coefficients[4:]) else k1 * r2 + k2 * r2 * r2
        du = u * radial + 2.0 * p1 * uv + p2 * (r2 + 2.0 * uu)
        dv = v * radial + 2.0 * p2 * uv + p1 * (r2 + 2.0 * vv)
        return u + du, v + dv

    def _undistort(self, u_distorted: np.ndarray, v_distorted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The ``(n,)`` normalised coordinates that :meth:`_distort` takes to ``(n,)`` distorted ones.

        Newton iterations with the distortion's exact Jacobian and COLMAP's trust region (a step of at most
        a tenth of the radius, or 0.1), each point until its step is below 1e-13, i.e. to rounding. Inside
        the image they converge, since the camera's checks keep the radial distortion one-to-one there.
        """
        u, v = u_distorted.copy(), v_distorted.copy()
        coefficients = self.distortion
        if not np.any(coefficients):
            return u, v
        active = np.flatnonzero(np.isfinite(u) & np.isfinite(v))
        for _ in range(MAX_UNDISTORTION_ITERATIONS):
            if active.size == 0:
                break
            ua, va = u[active], v[active]
            xd, yd = self._distort(ua, va)
            j_uu, j_uv, j_vv = _distortion_jacobian(coefficients, ua, va)
            residual_u, residual_v = xd - u_distorted[active], yd - v_distorted[active]
            with np.errstate(divide="ignore", invalid="ignore"):
                determinant = j_uu * j_vv - j_uv * j_uv
                step_u = (j_vv * residual_u - j_uv * residual_v) / determinant
                step_v = (j_uu * residual_v - j_uv * residual_u) / determinant
            # A singular Jacobian (only beyond a fold, outside the image) ends that point's iterations.
            finite = np.isfinite(step_u) & np.isfinite(step_v)
            step_u, step_v = _within_trust_region(ua, va, np.where(finite, step_u, 0.0), np.where(finite, step_v, 0.0))
            u[active], v[active] = ua - step_u, va - step_v
            active = active[np.hypot(step_u, step_v) >= 1e-13]
        return u, v


def _radial_factor(coefficients: np.ndarray, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """FULL_OPENCV's radial factor ``R`` at ``(n,)`` squared radii, and its derivative ``dR / d(r^2)``.

    ``coefficients`` are :attr:`Camera.distortion`'s eight.
    """
    k1, k2, _, _, k3, k4, k5, k6 = coefficients
    numerator = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    denominator = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6))
    numerator_slope = k1 + r2 * (2.0 * k2 + r2 * 3.0 * k3)
    denominator_slope = k4 + r2 * (2.0 * k5 + r2 * 3.0 * k6)
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = numerator / denominator
        slope = (numerator_slope - factor * denominator_slope) / denominator
    return factor, slope


def _distortion_jacobian(coefficients: np.ndarray, u: np.ndarray,
                         v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Jacobian of the distortion at ``(n,)`` normalised coordinates: ``(n,)`` d x'/d x, d x'/d y (which
    equals d y'/d x) and d y'/d y."""
    p1, p2 = coefficients[2:4]
    factor, slope = _radial_factor(coefficients, u * u + v * v)
    mixed = 2.0 * u * v * slope + 2.0 * p1 * u + 2.0 * p2 * v
    return (factor + 2.0 * u * u * slope + 2.0 * p1 * v + 6.0 * p2 * u, mixed,
            factor + 2.0 * v * v * slope + 2.0 * p2 * u + 6.0 * p1 * v)


def _within_trust_region(u: np.ndarray, v: np.ndarray, step_u: np.ndarray,
                         step_v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Newton steps ``(n,)`` shortened to COLMAP's trust region: at most max(0.1 |(u, v)|, 0.1) long."""
    radius = np.maximum(0.1 * np.hypot(u, v), 0.1)
    length = np.hypot(step_u, step_v)
    with np.errstate(divide="ignore", invalid="ignore"):
        shrink = np.where(length > radius, radius / length, 1.0)
    return step_u * shrink, step_v * shrink


def _check_pose(camera: Camera) -> None:
    """Raise unless ``camera``'s pose is finite, a proper rotation, and its centre not absurdly far."""
    rotation, translation = camera.cam_from_world.rotation, camera.cam_from_world.translation
    if not (np.all(np.isfinite(rotation)) and np.all(np.isfinite(translation))):
        raise WorkfaceError(f"camera {camera.image_name}: the pose holds NaN or infinite values")
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6) or np.linalg.det(rotation) <= 0:
        raise WorkfaceError(f"camera {camera.image_name}: rotation is not a proper rotation matrix")
    distance = float(np.linalg.norm(translation))
    if distance > MAX_CENTRE_DISTANCE:
        raise WorkfaceError(f"camera {camera.image_name}: its centre lies {distance:.3g} m from the origin "
                            f"(at most {MAX_CENTRE_DISTANCE:.0e} m): a corrupt pose?")


def _check_image_size(camera: Camera) -> None:
    """Raise unless the image's sides and pixel count are those of a real camera."""
    width, height = camera.width, camera.height
    sides_ok = all(MIN_IMAGE_SIDE <= side <= MAX_IMAGE_SIDE for side in (width, height))
    if not sides_ok or width * height > MAX_IMAGE_PIXELS:
        raise WorkfaceError(f"camera {camera.image_name}: image size {width} x {height} px; images of "
                            f"{MIN_IMAGE_SIDE} to {MAX_IMAGE_SIDE} px a side and at most "
                            f"{MAX_IMAGE_PIXELS / 1e6:.0f} megapixels are taken")


def _check_field_of_view(camera: Camera) -> None:
    """Raise unless the focal lengths are positive and give a plausible field of view on both axes."""
    cx, cy = camera.principal_point
    for axis, focal, centre, side in (("horizontal", camera.focal_lengths[0], cx, camera.width),
                                      ("vertical", camera.focal_lengths[1], cy, camera.height)):
        if focal <= 0:
            raise WorkfaceError(f"camera {camera.image_name}: focal length {focal:g} px is not positive")
        degrees = float(np.degrees(np.arctan(centre / focal) + np.arctan((side - centre) / focal)))
        if not MIN_FIELD_OF_VIEW_DEG <= degrees <= MAX_FIELD_OF_VIEW_DEG:
            raise WorkfaceError(f"camera {camera.image_name}: focal length {focal:g} px gives a {axis} field of "
                                f"view of {degrees:.3g} degrees over {side} px; a real camera's lies between "
                                f"{MIN_FIELD_OF_VIEW_DEG:g} and {MAX_FIELD_OF_VIEW_DEG:g} degrees")


def _check_principal_point(camera: Camera) -> None:
    """Raise unless the principal point lies inside the image."""
    cx, cy = camera.principal_point
    if not (0.0 <= cx <= camera.width and 0.0 <= cy <= camera.height):
        raise WorkfaceError(f"camera {camera.image_name}: principal point ({cx:g}, {cy:g}) px lies outside "
                            f"the {camera.width} x {camera.height} image")


def _check_distortion(camera: Camera) -> None:
    """Raise unless the distortion coefficients are bounded and the radial distortion is one-to-one
    out to the image's corners (else pixels there have no viewing ray, or two)."""
    coefficients = camera.distortion
    for name, value in zip(DISTORTION_NAMES, coefficients):
        if abs(value) > MAX_DISTORTION:
            raise WorkfaceError(f"camera {camera.image_name}: distortion coefficient {name} = {value:g}; real "
                                f"lenses have at most {MAX_DISTORTION:g} in magnitude in normalised coordinates "
                                "(COLMAP drops larger ones as bogus)")
    radial = [0, 1, 4, 5, 6, 7]
    reach = radial_one_to_one_reach(*coefficients[radial])
    corner = _corner_radius(camera)
    if reach < corner:
        named = ", ".join(f"{DISTORTION_NAMES[index]} {coefficients[index]:g}" for index in radial
                          if coefficients[index] or index < 2)
        raise WorkfaceError(f"camera {camera.image_name}: its radial distortion ({named}) folds the "
                            f"image over at {100 * reach / corner:.0f}% of the way to its corners: not a real lens")


def radial_one_to_one_reach(k1: float, k2: float, k3: float = 0.0, k4: float = 0.0, k5: float = 0.0,
                            k6: float = 0.0) -> float:
    """The distorted radius (normalised coordinates) up to which ``r -> r R(r^2)`` increases, with FULL_OPENCV's
    radial factor ``R(s) = (1 + k1 s + k2 s^2 + k3 s^3) / (1 + k4 s + k5 s^2 + k6 s^3)``.

    Beyond it the distortion folds back: one distorted radius has two undistorted ones, or none.
    Returns inf when it increases everywhere, or until a pole of the denominator (where it has grown
    without bound, past every image corner).
    """
    polynomial = np.polynomial.polynomial
    numerator, denominator = np.array([1.0, k1, k2, k3]), np.array([1.0, k4, k5, k6])
    # d(r R)/dr = [(N + 2 s N') D - 2 s N D'] / D^2 with s = r^2: the first positive root in s of the bracket.
    numerator_rise = numerator * [1.0, 3.0, 5.0, 7.0]
    bracket = polynomial.polysub(polynomial.polymul(numerator_rise, denominator),
                                 polynomial.polymul([0.0, 2.0], polynomial.polymul(numerator,
                                                                                    polynomial.polyder(denominator))))
    turn, pole = _first_positive_root(bracket), _first_positive_root(denominator)
    if turn >= pole:
        return np.inf
    return float(np.sqrt(turn) * polynomial.polyval(turn, numerator) / polynomial.polyval(turn, denominator))


def _first_positive_root(coefficients: np.ndarray) -> float:
    """The smallest positive real root of the polynomial with ``coefficients`` (increasing powers); inf if none."""
    coefficients = np.trim_zeros(np.asarray(coefficients, dtype=np.float64), "b")
    if coefficients.size < 2:
        return np.inf
    roots = np.polynomial.polynomial.polyroots(coefficients)
    real = roots.real[(np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots.real))) & (roots.real > 0)]
    return float(real.min()) if real.size else np.inf


def _corner_radius(camera: Camera) -> float:
    """The largest distance, in normalised coordinates, of the image's corners from the principal point."""
    fx, fy = camera.focal_lengths
    cx, cy = camera.principal_point
    corners = np.array([[0.0, 0.0], [camera.width, 0.0], [0.0, camera.height], [camera.width, camera.height]])
    return float(np.max(np.hypot((corners[:, 0] - cx) / fx, (corners[:, 1] - cy) / fy)))


def cam_from_world_look_at(eye: np.ndarray, target: np.ndarray,
                           up: np.ndarray = (0.0, 0.0, 1.0)) -> Rigid3:
    """The ``cam_from_world`` pose of a camera at ``eye`` looking at ``target``.

    Parameters
    ----------
    eye, target : (3,) float64
        Camera centre and the point it looks at, in world coordinates.
    up : (3,) float64
        World direction that appears up in the image.

    Returns
    -------
    Rigid3
        ``cam_from_world``.
    """
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    norm = np.linalg.norm(forward)
    if norm == 0:
        raise WorkfaceError("camera target coincides with the camera centre")
    forward /= norm
    right = np.cross(forward, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(right) < 1e-9:
        # Looking straight along `up`: any right vector will do; pick world X.
        right = np.cross(forward, [0.0, 1.0, 0.0]) if abs(forward[0]) > 0.9 else np.cross(forward, [1.0, 0.0, 0.0])
        right = -right
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    rotation = np.vstack([right, down, forward])
    return Rigid3(rotation, -rotation @ eye)


def camera_preset(name: str, image_name: str, cam_from_world: Rigid3) -> Camera:
    """A PINHOLE camera with the intrinsics of a named preset (see :data:`CAMERA_PRESETS`)."""
    if name not in CAMERA_PRESETS:
        raise WorkfaceError(f"unknown camera preset {name!r}; choose from {', '.join(CAMERA_PRESETS)}")
    width, height, focal, cx, cy = CAMERA_PRESETS[name]
    return Camera(image_name=image_name, model="PINHOLE", width=width, height=height,
                  params=np.array([focal, focal, cx, cy]), cam_from_world=cam_from_world)


def within_reach(points: np.ndarray, camera_centres: np.ndarray, reach: float) -> np.ndarray:
    """``(n,) bool``: which of the ``(n, 3)`` points lie within ``reach`` of one of the ``(k, 3)`` centres."""
    near = np.zeros(len(points), dtype=bool)
    for centre in np.asarray(camera_centres, dtype=np.float64).reshape(-1, 3):
        offsets = points - centre
        near |= np.einsum("ij,ij->i", offsets, offsets) < reach * reach
    return near
