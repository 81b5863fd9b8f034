"""Synthetic as-built point clouds: what a photo reconstruction would see of a partly built model.

Detection must be testable without photos. Given the planned elements, the as-built state (the
ids of the placed elements, or the last placed step of a linear plan, see
:mod:`workface.core.as_built`) and the cameras, :func:`synthesize_cloud` casts each camera's pixel rays
(subsampled to a target surface density) against the placed elements, the ground and optional
occluders, and keeps the first hits, so only surfaces a camera actually sees produce points.
It then imitates the flaws of a multi-view-stereo cloud: missing patches (holes), Gaussian
noise and outliers. Occluders are boxes and poles (like the spotlight leg of the paper's
Figure 5b) standing on the ground between a camera and the elements; they produce points too,
as a real photo would. Everything is deterministic for a given seed.

Frames: all points are world (model) coordinates. Rays are cast in a frame shifted to the
model's centre because Open3D's ray casting works in float32.
"""

import itertools
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from workface.core.as_built import as_built_ids
from workface.core.cameras.camera import Camera
from workface.core.planned import PlannedElement
from workface.core.progress import ProgressCallback, report
from workface.core.synthetic.shapes import box_mesh
from workface.errors import WorkfaceError

#: ``SyntheticCloud.source`` value of points on the ground.
GROUND = -1
#: ``SyntheticCloud.source`` value of points on an occluder.
OCCLUDER = -2
#: ``SyntheticCloud.source`` value of outliers.
OUTLIER = -3

GROUND_COLOR = (0.45, 0.45, 0.42)
OCCLUDER_COLOR = (0.12, 0.12, 0.14)
#: Element colours, picked per material so a material reads the same in every cloud.
MATERIAL_PALETTE = np.array([
    (0.72, 0.33, 0.25), (0.70, 0.70, 0.66), (0.80, 0.62, 0.38), (0.55, 0.60, 0.68),
    (0.62, 0.52, 0.45), (0.85, 0.80, 0.70), (0.45, 0.55, 0.40), (0.60, 0.40, 0.50),
])

#: Rays per image side in the first, coarse pass that measures how far the model is.
_COARSE_RAYS_PER_SIDE = 64


@dataclass(frozen=True)
class CloudOptions:
    """How the synthetic cloud is sampled and degraded.

    Attributes
    ----------
    density : float
        Target points per m² contributed by each camera, on surfaces at the median depth of
        what the camera sees (nearer surfaces get more, farther ones fewer, as in MVS).
    noise : float
        Standard deviation in metres of the isotropic Gaussian noise added to every point.
    outliers : float
        Fraction in [0, 1) of the final cloud that is outliers, uniform in the model's
        bounding box grown by ``outlier_margin``.
    holes : float
        Fraction in [0, 1) of the surface points removed in round patches of ``hole_radius``.
    occluders : int
        Number of occluder objects (poles and boxes) placed between cameras and elements.
    ground : bool
        Whether a ground plane at the model's lowest point produces points.
    seed : int
        Seed of every random choice (occluder placement, holes, noise, outliers).
    hole_radius : float
        Radius in metres of each missing patch.
    outlier_margin : float
        Metres the model's bounding box is grown by for drawing outliers.
    ground_margin : float
        Least metres the ground plane reaches beyond the model's footprint (at least a quarter
        of the model's diagonal).
    """

    density: float = 10_000.0
    noise: float = 0.002
    outliers: float = 0.0
    holes: float = 0.0
    occluders: int = 0
    ground: bool = True
    seed: int = 0
    hole_radius: float = 0.08
    outlier_margin: float = 0.5
    ground_margin: float = 0.5

    def __post_init__(self):
        if not self.density > 0:
            raise WorkfaceError(f"the cloud density must be positive, got {self.density}")
        if not self.noise >= 0:
            raise WorkfaceError(f"the noise must be zero or positive, got {self.noise}")
        for name in ("outliers", "holes"):
            value = getattr(self, name)
            if not 0 <= value < 1:
                raise WorkfaceError(f"--{name} is a fraction in [0, 1), got {value}")
        if self.occluders < 0:
            raise WorkfaceError(f"the number of occluders cannot be negative, got {self.occluders}")


@dataclass(frozen=True)
class Occluder:
    """An obstacle standing on the ground: an axis-aligned box, a thin one is a pole.

    Attributes
    ----------
    kind : str
        ``"pole"`` or ``"box"``.
    box : (2, 3) float64
        World-frame minimum and maximum corners.
    """

    kind: str
    box: np.ndarray

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """``(8, 3) float64`` vertices and ``(12, 3) int64`` outward-facing triangles."""
        return box_mesh(self.box[0], self.box[1])


@dataclass
class SyntheticCloud:
    """A synthetic as-built cloud and where each point came from.

    Attributes
    ----------
    points : (n, 3) float64
        World coordinates.
    colors : (n, 3) float64
        RGB in [0, 1].
    source : (n,) int64
        Index into the ``elements`` given to :func:`synthesize_cloud`, or :data:`GROUND`,
        :data:`OCCLUDER`, :data:`OUTLIER`.
    occluders : list of Occluder
        The occluders that were placed.
    """

    points: np.ndarray
    colors: np.ndarray
    source: np.ndarray
    occluders: list[Occluder] = field(default_factory=list)


def synthesize_cloud(elements: Sequence[PlannedElement], cameras: Sequence[Camera], built_through: int | None = None,
                     options: CloudOptions = CloudOptions(), progress: ProgressCallback | None = None, *,
                     built_ids: Iterable[str] | None = None) -> SyntheticCloud:
    """The cloud a reconstruction from ``cameras`` would give of the as-built state.

    The state is either ``built_ids`` or ``built_through``; the same set of elements gives the
    same cloud whichever way it is given.

    Parameters
    ----------
    elements : sequence of PlannedElement
        The whole plan.
    cameras : sequence of Camera
    built_through : int, optional
        Last placed step: the elements with ``step <= built_through`` are placed; 0 means nothing
        is built (only ground and occluders are seen).
    options : CloudOptions
    progress : ProgressCallback, optional
    built_ids : iterable of str, optional
        The ids of the placed elements, any subset of the plan's (instead of ``built_through``).

    Returns
    -------
    SyntheticCloud
    """
    if not elements:
        raise WorkfaceError("the plan has no elements to build a cloud from")
    if not cameras:
        raise WorkfaceError("no cameras to cast rays from")
    placed = as_built_ids([element.id for element in elements], [element.step for element in elements],
                          built_through, built_ids)
    rng = np.random.default_rng(options.seed)
    model_box = _model_box(elements)
    built = [index for index, element in enumerate(elements) if element.id in placed]
    occluders = place_occluders(elements, built, cameras, options.occluders, model_box, rng)
    scene = _TargetScene(elements, built, occluders, model_box, options)

    spacing = 1.0 / np.sqrt(options.density)
    hits_points, hits_source = [], []
    for number, camera in enumerate(cameras):
        report(progress, number / (len(cameras) + 1), f"casting rays from {camera.image_name}")
        points, source = scene.cast(camera, spacing)
        hits_points.append(points)
        hits_source.append(source)
    points, source = np.concatenate(hits_points), np.concatenate(hits_source)

    report(progress, len(cameras) / (len(cameras) + 1), "degrading the cloud")
    keep = ~hole_mask(points, options.holes, options.hole_radius, rng)
    points, source = points[keep], source[keep]
    points = points + rng.normal(0.0, options.noise, points.shape) if options.noise > 0 else points
    colors = _colors(elements, source)

    outlier_points = _outliers(len(points), options.outliers, model_box, options.outlier_margin, rng)
    points = np.concatenate([points, outlier_points])
    source = np.concatenate([source, np.full(len(outlier_points), OUTLIER, dtype=np.int64)])
    colors = np.concatenate([colors, rng.uniform(0.0, 1.0, (len(outlier_points), 3))])
    report(progress, 1.0, "cloud ready")
    return SyntheticCloud(points=points, colors=colors, source=source, occluders=occluders)


def place_occluders(elements: Sequence[PlannedElement], built: Sequence[int], cameras: Sequence[Camera],
                    count: int, model_box: np.ndarray, rng: np.random.Generator) -> list[Occluder]:
    """Place ``count`` poles and boxes on the ground between random cameras and placed elements.

    Each occluder stands on a point of the segment from a camera centre to the centre of a
    random placed element (any element when nothing is placed), is tall enough to cut that
    line of sight, and keeps clear of every element's footprint and of every camera. Draws that
    find no free spot are retried; at most ``20 * count`` draws are made.
    """
    footprints = np.array([[element.vertices.min(axis=0)[:2], element.vertices.max(axis=0)[:2]]
                           for element in elements])
    camera_centres = np.array([camera.centre_world[:2] for camera in cameras])
    targets = list(built) or list(range(len(elements)))
    ground_z = model_box[0, 2]
    occluders: list[Occluder] = []
    for _ in range(20 * count):
        if len(occluders) == count:
            break
        eye = cameras[int(rng.integers(len(cameras)))].centre_world
        target = elements[targets[int(rng.integers(len(targets)))]].vertices.mean(axis=0)
        kind = "pole" if rng.random() < 0.5 else "box"
        half_size = rng.uniform(0.02, 0.05, 2) if kind == "pole" else rng.uniform(0.08, 0.25, 2)
        # Nearer the element than the camera, so it hides the same surface from neighbouring cameras too.
        along = rng.uniform(0.5, 0.85)
        foot = eye + along * (target - eye)
        lower = foot[:2] - half_size
        upper = foot[:2] + half_size
        # Clear of a footprint when separated from it along x or along y.
        clear_of_elements = np.any((upper < footprints[:, 0] - 0.02) | (lower > footprints[:, 1] + 0.02), axis=1)
        clear_of_cameras = np.all(np.linalg.norm(camera_centres - foot[:2], axis=1) > np.max(half_size) + 0.2)
        if not (np.all(clear_of_elements) and clear_of_cameras):
            continue
        # A pole is a stand reaching well above the line of sight; a box just cuts it.
        rise = rng.uniform(0.5, 1.5) if kind == "pole" else rng.uniform(0.1, 0.4)
        top = max(foot[2], ground_z) + rise
        box = np.array([[lower[0], lower[1], ground_z], [upper[0], upper[1], top]])
        occluders.append(Occluder(kind=kind, box=box))
    return occluders


def hole_mask(points: np.ndarray, fraction: float, radius: float, rng: np.random.Generator) -> np.ndarray:
    """``(n,) bool``: points removed by round holes of ``radius`` until ``fraction`` of them are gone.

    Hole centres are surviving points in random order, so holes fall where the surface is.
    Holes are punched in batches sized from the points the earlier holes removed, halving
    the remaining shortfall each round, so a large cloud needs only a few tree queries.
    """
    removed = np.zeros(len(points), dtype=bool)
    if fraction <= 0 or len(points) == 0:
        return removed
    tree = cKDTree(points)
    target = int(np.ceil(fraction * len(points)))
    candidates = rng.permutation(len(points))
    position, punched, holes = 0, 0, 0
    while punched < target and position < len(candidates):
        per_hole = punched / holes if holes else np.inf
        batch = max(1, int((target - punched) / per_hole / 2)) if holes else 1
        centres = candidates[position:position + batch]
        position += batch
        centres = centres[~removed[centres]]
        if len(centres) == 0:
            continue
        inside = tree.query_ball_point(points[centres], radius, return_sorted=False)
        removed[np.fromiter(itertools.chain.from_iterable(inside), dtype=np.int64)] = True
        holes += len(centres)
        punched = int(removed.sum())
    return removed


class _TargetScene:
    """The placed elements, ground and occluders in one Open3D ray-casting scene."""

    def __init__(self, elements: Sequence[PlannedElement], built: Sequence[int], occluders: Sequence[Occluder],
                 model_box: np.ndarray, options: CloudOptions):
        self.origin = model_box.mean(axis=0)
        self.scene = o3d.t.geometry.RaycastingScene()
        # Per geometry: the source value of each of its triangles.
        self.triangle_source: dict[int, np.ndarray] = {}
        if built:
            self._add([(elements[index].vertices, elements[index].faces) for index in built], built)
        if options.ground:
            margin = max(options.ground_margin, 0.25 * float(np.linalg.norm(model_box[1] - model_box[0])))
            self._add([_ground_mesh(model_box, margin)], [GROUND])
        if occluders:
            self._add([occluder.mesh() for occluder in occluders], [OCCLUDER] * len(occluders))

    def _add(self, meshes: list[tuple[np.ndarray, np.ndarray]], sources: Sequence[int]) -> None:
        vertices, faces, triangle_source, offset = [], [], [], 0
        for (mesh_vertices, mesh_faces), source in zip(meshes, sources):
            vertices.append(np.asarray(mesh_vertices, dtype=np.float64) - self.origin)
            faces.append(np.asarray(mesh_faces, dtype=np.int64) + offset)
            triangle_source.append(np.full(len(mesh_faces), source, dtype=np.int64))
            offset += len(mesh_vertices)
        geometry = self.scene.add_triangles(
            o3d.core.Tensor(np.concatenate(vertices).astype(np.float32)),
            o3d.core.Tensor(np.concatenate(faces).astype(np.uint32)))
        self.triangle_source[geometry] = np.concatenate(triangle_source)

    def cast(self, camera: Camera, spacing: float) -> tuple[np.ndarray, np.ndarray]:
        """First hits of ``camera``'s rays, subsampled for ``spacing`` metres between points.

        Returns ``(n, 3) float64`` world points and their ``(n,) int64`` sources.
        """
        coarse_step = max(1, min(camera.width, camera.height) // _COARSE_RAYS_PER_SIDE)
        _, depth, _ = self._hits(camera, coarse_step)
        if len(depth) == 0:
            return np.empty((0, 3)), np.empty(0, dtype=np.int64)
        focal = float(np.mean(camera.focal_lengths))
        pixel_step = max(1, int(round(spacing * focal / float(np.median(depth)))))
        points, _, source = self._hits(camera, pixel_step)
        return points, source

    def _hits(self, camera: Camera, pixel_step: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World points, camera depths and sources of the rays through every ``pixel_step``-th pixel."""
        columns = np.arange(pixel_step / 2.0, camera.width, pixel_step)
        rows = np.arange(pixel_step / 2.0, camera.height, pixel_step)
        pixels = np.stack(np.meshgrid(columns, rows), axis=-1).reshape(-1, 2)
        directions = camera.rays_world(pixels)
        eye = camera.centre_world - self.origin
        rays = np.hstack([np.broadcast_to(eye, directions.shape), directions]).astype(np.float32)
        answer = self.scene.cast_rays(o3d.core.Tensor(rays))
        distance = answer["t_hit"].numpy().astype(np.float64)
        hit = np.isfinite(distance)
        geometry = answer["geometry_ids"].numpy()[hit]
        triangle = answer["primitive_ids"].numpy()[hit].astype(np.int64)
        source = np.empty(len(triangle), dtype=np.int64)
        for geometry_id, triangle_source in self.triangle_source.items():
            mine = geometry == geometry_id
            source[mine] = triangle_source[triangle[mine]]
        points = camera.centre_world + directions[hit] * distance[hit, None]
        depth = camera.cam_from_world.apply(points)[:, 2]
        return points, depth, source


def _model_box(elements: Sequence[PlannedElement]) -> np.ndarray:
    """``(2, 3) float64`` bounding box of all elements."""
    vertices = np.concatenate([element.vertices for element in elements])
    return np.array([vertices.min(axis=0), vertices.max(axis=0)])


def _ground_mesh(model_box: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """A horizontal square at the model's lowest point, ``margin`` beyond its footprint, facing up."""
    (x0, y0, z), (x1, y1, _) = model_box
    x0, y0, x1, y1 = x0 - margin, y0 - margin, x1 + margin, y1 + margin
    vertices = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])
    return vertices, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)


def _outliers(n_inliers: int, fraction: float, model_box: np.ndarray, margin: float,
              rng: np.random.Generator) -> np.ndarray:
    """``(m, 3) float64`` uniform points making up ``fraction`` of ``n_inliers + m``."""
    count = int(round(fraction / (1.0 - fraction) * n_inliers))
    return rng.uniform(model_box[0] - margin, model_box[1] + margin, (count, 3))


def _colors(elements: Sequence[PlannedElement], source: np.ndarray) -> np.ndarray:
    """``(n, 3) float64`` colour of each point by its source: per material, ground or occluder."""
    material_colors = np.array([MATERIAL_PALETTE[zlib.crc32(str(element.material).encode()) % len(MATERIAL_PALETTE)]
                                for element in elements])
    colors = np.empty((len(source), 3))
    on_element = source >= 0
    colors[on_element] = material_colors[source[on_element]]
    colors[source == GROUND] = GROUND_COLOR
    colors[source == OCCLUDER] = OCCLUDER_COLOR
    return colors
