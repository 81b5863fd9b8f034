"""Checks that turn likely user mistakes into one clear message before progress detection runs.

Detection on bad input does not fail: it quietly reports "nothing built" or "not visible".
So the inputs are checked first: an empty plan, an empty cloud, NaN or inf points, a cloud
that lies mostly away from the model (it was not aligned to the model's frame), cameras
that see none of the model (wrong frame, or all farther than the distance threshold), and
cameras standing inside an element (a pose from another frame, or a wrong scale).
A problem that makes detection meaningless raises :class:`WorkfaceError`; a problem with
only some cameras is returned as warning text for the caller to show.
"""

from collections.abc import Sequence

import numpy as np

from workface.core.boxes import in_box
from workface.core.cameras.camera import Camera, within_reach
from workface.core.planned import PlannedElement
from workface.errors import WorkfaceError

#: Surface samples one detection may draw (the elements' area times the sampling density).
MAX_SURFACE_SAMPLES = 500_000_000
#: Voxels one detection may put on the elements' surfaces (about their area over the voxel's face).
MAX_SURFACE_VOXELS = 50_000_000
#: A cloud with fewer than this fraction of its points near the model is taken as misaligned.
MIN_FRACTION_NEAR_MODEL = 0.1
#: Points of each triangle's barycentric grid used to test what the cameras see.
_SUBDIVISIONS = 4
#: At most about this many model points are projected per camera.
_MAX_VISIBILITY_SAMPLES = 200_000


def check_plan(elements: Sequence[PlannedElement]) -> None:
    """Raise if the plan has no elements to detect."""
    if len(elements) == 0:
        raise WorkfaceError("the plan has no elements with a step and geometry: tag elements with plan steps first")


def check_detection_size(elements: Sequence[PlannedElement], voxel_size: float, density: float,
                         bounds: np.ndarray | None = None) -> None:
    """Raise if the voxel size or the sampling density would make more voxels or samples than a detection holds.

    Both grow with the surface sampled: the area of the elements' triangles that reach into ``bounds``
    (``(2, 3)`` lower and upper corner, or the whole model), a bound checked before anything is allocated.
    """
    area = sum(_surface_area(element, bounds) for element in elements)
    samples, voxels = area * density, area / voxel_size ** 2
    where = "inside the bounds" if bounds is not None else "of the model"
    if samples > MAX_SURFACE_SAMPLES:
        raise WorkfaceError(f"a sampling density of {density:g} points per m² would draw about {samples:.2g} points on "
                            f"the {area:.3g} m² of element surface {where} (at most {MAX_SURFACE_SAMPLES:.0e}): "
                            f"lower the density, or give bounds around the part to detect")
    if voxels > MAX_SURFACE_VOXELS:
        raise WorkfaceError(f"a voxel size of {voxel_size:g} m would put about {voxels:.2g} voxels on the "
                            f"{area:.3g} m² of element surface {where} (at most {MAX_SURFACE_VOXELS:.0e}): "
                            f"use a larger voxel size, or give bounds around the part to detect")


def _surface_area(element: PlannedElement, bounds: np.ndarray | None) -> float:
    """Area in m² of the element's triangles whose boxes meet ``bounds`` (all of them without bounds)."""
    if len(element.faces) == 0:
        return 0.0
    corners = element.vertices[element.faces]
    if bounds is not None:
        corners = corners[np.all((corners.max(axis=1) >= bounds[0]) & (corners.min(axis=1) <= bounds[1]), axis=1)]
    return float(0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]),
                                      axis=1).sum())


def check_cloud_points(points: np.ndarray) -> None:
    """Raise if the ``(n, 3)`` cloud is empty or holds NaN or infinite coordinates."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        raise WorkfaceError("the as-built point cloud is empty")
    bad = ~np.all(np.isfinite(points), axis=1)
    if bad.any():
        raise WorkfaceError(f"the as-built point cloud has {int(bad.sum())} of {len(points)} points "
                            "with NaN or infinite coordinates")


def near_model_margin(bounds: np.ndarray) -> float:
    """Metres the model box is grown by before asking whether the cloud lies near it.

    Reconstructions also cover the surroundings (ground, neighbouring objects), so the margin
    is generous: a quarter of the box diagonal, at least half a metre.
    """
    bounds = np.asarray(bounds, dtype=np.float64)
    return max(0.5, 0.25 * float(np.linalg.norm(bounds[1] - bounds[0])))


def check_cloud_alignment(points: np.ndarray, bounds: np.ndarray, camera_centres: np.ndarray | None = None,
                          reach: float = np.inf) -> float:
    """Raise if the cloud lies mostly outside the model's bounds; returns the fraction near the model.

    With ``camera_centres``, only the points within ``reach`` of a camera are counted: those are
    the points detection uses. A reconstruction also holds the far surroundings the photos show
    (a street, the next building), and from a tripod close to a small model they can outnumber
    the points on it many times over without the cloud being misaligned.

    Parameters
    ----------
    points : (n, 3) float64
        World-frame cloud, non-empty.
    bounds : (2, 3) float64
        Model (or detection) bounds, minimum and maximum corners.
    camera_centres : (k, 3) float64, optional
        Centres of the cameras in the cloud's frame; none or empty counts every point.
    reach : float
        Metres from a camera within which points are counted (detection's ``max_distance``).

    Returns
    -------
    float
        Fraction of the counted points within :func:`near_model_margin` of ``bounds``.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    bounds = np.asarray(bounds, dtype=np.float64)
    counted, counted_what = points, "the cloud's points"
    if camera_centres is not None and len(camera_centres) and np.isfinite(reach):
        counted = points[within_reach(points, camera_centres, reach)]
        counted_what = f"the cloud's points within {reach:g} m of a camera"
        if len(counted) == 0:
            raise WorkfaceError(_out_of_reach_message(points, bounds, camera_centres, reach))
    margin = near_model_margin(bounds)
    near = in_box(counted, bounds[0] - margin, bounds[1] + margin)
    fraction = float(near.mean())
    if fraction < MIN_FRACTION_NEAR_MODEL:
        centre = np.median(counted, axis=0)
        raise WorkfaceError(
            f"only {100 * fraction:.1f}% of {counted_what} lie within {margin:.2f} m of the model "
            f"(model spans {_format_box(bounds)}, those points centred at {_format_point(centre)}): "
            "is the cloud aligned to the model?")
    return fraction


def _out_of_reach_message(points: np.ndarray, bounds: np.ndarray, camera_centres: np.ndarray, reach: float) -> str:
    """Why no point is within ``reach`` of a camera: cameras standing back from an aligned cloud, or a cloud
    elsewhere."""
    # SciPy's spatial package takes a quarter of a second to load: only this failure needs it.
    from scipy.spatial import cKDTree

    margin = near_model_margin(bounds)
    on_model = in_box(points, bounds[0] - margin, bounds[1] + margin).mean()
    nearest = cKDTree(np.asarray(camera_centres, dtype=np.float64).reshape(-1, 3)).query(points)[0]
    message = (f"none of the cloud's {len(points)} points lies within {reach:g} m of a camera, the visibility "
               f"limit (the nearest is {nearest.min():.1f} m away)")
    if on_model >= MIN_FRACTION_NEAR_MODEL:
        return (f"{message}; the cloud lies on the model, so either the cameras are in another frame than the cloud, "
                f"or they stand farther back than the limit (a drone, a scanner): then give --max-distance "
                f"{np.ceil(1.5 * np.median(nearest)):g}, or leave it out to have it chosen from the cameras")
    return f"{message}: is the cloud aligned to the model, in the cameras' frame?"


def check_cameras_see_model(cameras: Sequence[Camera], elements: Sequence[PlannedElement],
                            max_distance: float, min_distance: float = 0.0) -> list[str]:
    """Raise if no camera sees any part of the model within the distance limits.

    Returns one warning per camera that sees none of the model, so the caller can tell the
    user which images are wasted.
    """
    if len(cameras) == 0:
        raise WorkfaceError("no cameras with a pose: detection needs the cameras of the as-built images")
    samples = model_surface_samples(elements)
    warnings, nearest = [], np.inf
    for camera in cameras:
        pixels, depth = camera.project(samples)
        in_view = camera.in_image(pixels) & (depth > 0)
        distance = np.linalg.norm(samples - camera.centre_world, axis=1)
        in_range = in_view & (distance >= min_distance) & (distance <= max_distance)
        if in_range.any():
            continue
        if in_view.any():
            camera_nearest = float(distance[in_view].min())
            nearest = min(nearest, camera_nearest)
            warnings.append(f"camera {camera.image_name} sees the model only outside the distance limits "
                            f"[{min_distance:g}, {max_distance:g}] m (nearest {camera_nearest:.2f} m)")
        else:
            warnings.append(f"camera {camera.image_name} sees none of the model")
    if len(warnings) == len(cameras):
        hint = (f"the nearest part in view is {nearest:.2f} m away, outside the distance limits "
                f"[{min_distance:g}, {max_distance:g}] m (--max-distance)"
                if np.isfinite(nearest) else "are the cameras in the model's frame?")
        raise WorkfaceError(f"none of the {len(cameras)} cameras sees the model: {hint}")
    return warnings


def check_cameras_outside_elements(cameras: Sequence[Camera], elements: Sequence[PlannedElement]) -> list[str]:
    """Raise if every camera stands inside an element; return a warning per camera that does.

    A photo is taken from where someone can stand, so a centre inside a planned element's mesh
    means a pose in another frame or at the wrong scale, not a site photo. Only an element whose
    bounding box holds the centre is tested, by its mesh's winding number (:func:`winding_number`),
    which leaves cameras inside a room, under a roof or beside a diagonal wall alone.
    """
    warnings = []
    for camera in cameras:
        element = element_around(camera.centre_world, elements)
        if element is not None:
            warnings.append(f"camera {camera.image_name} stands inside element {element.id} ({element.name}) "
                            f"at {_format_point(camera.centre_world)}: is its pose in the model's frame?")
    if cameras and len(warnings) == len(cameras):
        raise WorkfaceError(f"all {len(cameras)} cameras stand inside elements of the model (first: "
                            f"{warnings[0]}): are the cameras in the model's frame and scale?")
    return warnings


def element_around(point: np.ndarray, elements: Sequence[PlannedElement]) -> PlannedElement | None:
    """The first of ``elements`` whose closed mesh holds the ``(3,)`` point, or None."""
    point = np.asarray(point, dtype=np.float64)
    for element in elements:
        if len(element.faces) == 0:
            continue
        low, high = element.bbox
        if np.all(point > low) and np.all(point < high) and abs(winding_number(point, element)) > 0.5:
            return element
    return None


def winding_number(point: np.ndarray, element: PlannedElement) -> float:
    """How many times the element's triangles wind around the ``(3,)`` point: about +-1 inside a closed mesh,
    0 outside (the summed solid angles of its triangles over 4 pi, Van Oosterom and Strackee's formula).

    Either orientation of the faces gives the same magnitude, and a small hole in the mesh only
    changes the value by the hole's solid angle.
    """
    a, b, c = (element.vertices[element.faces[:, corner]] - point for corner in range(3))
    length_a, length_b, length_c = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    numerator = np.einsum("ij,ij->i", a, np.cross(b, c))
    denominator = (length_a * length_b * length_c + np.einsum("ij,ij->i", a, b) * length_c
                   + np.einsum("ij,ij->i", b, c) * length_a + np.einsum("ij,ij->i", c, a) * length_b)
    return float(np.sum(2.0 * np.arctan2(numerator, denominator)) / (4.0 * np.pi))


def model_surface_samples(elements: Sequence[PlannedElement]) -> np.ndarray:
    """``(n, 3) float64`` points on the elements' triangles: a small barycentric grid on each.

    Vertices alone miss a large wall seen from close by; a few interior points per triangle do not.
    """
    steps = np.arange(_SUBDIVISIONS + 1)
    a, b = np.meshgrid(steps, steps, indexing="ij")
    keep = a + b <= _SUBDIVISIONS
    weights = np.column_stack([a[keep], b[keep], _SUBDIVISIONS - a[keep] - b[keep]]) / _SUBDIVISIONS
    triangles = [element.vertices[element.faces] for element in elements if len(element.faces)]
    if not triangles:
        raise WorkfaceError("the plan's elements have no triangles to detect")
    triangles = np.concatenate(triangles)
    most_triangles = _MAX_VISIBILITY_SAMPLES // len(weights)
    if len(triangles) > most_triangles:
        # Large models: a fixed random subset of triangles keeps memory and time bounded.
        triangles = triangles[np.random.default_rng(0).choice(len(triangles), most_triangles, replace=False)]
    return np.einsum("wc,tcd->twd", weights, triangles).reshape(-1, 3)


def _format_point(point: np.ndarray) -> str:
    return "(" + ", ".join(f"{value:.2f}" for value in point) + ")"


def _format_box(bounds: np.ndarray) -> str:
    return f"{_format_point(bounds[0])} to {_format_point(bounds[1])}"
