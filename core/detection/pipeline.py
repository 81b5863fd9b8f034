"""Progress detection over every step of a linear plan at once (paper §3.3-3.4).

:func:`detect_progress` turns planned elements, cameras and an as-built cloud into a
:class:`ProgressBoard`: for every element and every plan step k, the occupied and empty voxel
counts of the element in the voxel grid ``V_k``, the probability of eq. 3, whether the element
is detected, and the current step found by the backwards plan traversal.

The pipeline, one module per idea:

1. :mod:`workface.core.detection.surface_sampling` - equally spaced surface points at density rho;
2. :mod:`workface.core.detection.voxel_grid` - the voxel grid ``V``, each voxel's elements by point count,
   and the owner of each voxel at every step;
3. :mod:`workface.core.detection.visibility` - for each voxel and image, the step from which the voxel is
   blocked (its footprint covered by nearer voxels of ``V_k``), in one distance-ordered pass;
4. :mod:`workface.core.detection.voxel_labels` - the step from which a voxel is no longer occupied
   (own as-built points, or points in a face-adjacent voxel outside ``V_k``), or, with
   ``nearest_surface``, :mod:`workface.core.detection.point_attribution` - the same for points attributed
   to the nearest planned surface;
5. :mod:`workface.core.detection.plan_traversal` - eq. 3 and the traversal from step N down to 1.

Nothing is re-labelled per step: each voxel's labels are intervals of steps, and every
step's counts come from difference arrays over those intervals.
"""

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from workface.core.boxes import in_box
from workface.core.cameras.camera import Camera
from workface.core.detection.input_checks import check_detection_size
from workface.core.detection.occlusion import MIN_VIEWS, covered_pixel_ids, unplanned_occlusion_masks
from workface.core.detection.plan_traversal import (
    counted_columns,
    detected,
    element_probability,
    own_step_probability,
    plan_order_fit,
    traverse_plan,
)
from workface.core.detection.point_attribution import attributed_occupied_until
from workface.core.detection.surface_sampling import SurfaceLattice, sample_meshes
from workface.core.detection.visibility import ImageView, NearbyVoxels, visible_until
from workface.core.detection.voxel_grid import (
    Ownership,
    VoxelGrid,
    build_voxel_grid,
    count_element_cells,
    grid_origin,
    ownership,
)
from workface.core.detection.voxel_labels import CellSet, occupied_until
from workface.core.planned import PlannedElement
from workface.core.progress import ProgressCallback, report, subrange
from workface.core.stage_timer import StageTimer
from workface.core.transforms import Similarity
from workface.errors import WorkfaceError

#: ``ProgressBoard.labels_at_step`` codes.
NOT_IN_GRID, EMPTY, BLOCKED, OCCUPIED = 0, 1, 2, 3


@dataclass(frozen=True, eq=False)
class DetectionParameters:
    """The method's parameters; the defaults are the paper's (§4.1).

    Attributes
    ----------
    voxel_size : float
        Voxel width delta in metres (1 in).
    density : float
        As-planned surface sampling density rho in points per square metre.
    threshold : float
        An element is detected when its probability is greater than this.
    max_distance, min_distance : float
        Voxels farther than ``max_distance`` or nearer than ``min_distance`` (metres) from an
        image's camera centre are blocked for that image.
    bounds : (2, 3) float64 or None
        Volume of interest (lower, upper corner) in world coordinates; None keeps everything.
    pixel_stride : int
        Voxel footprints are rasterised on every ``pixel_stride``-th pixel row and column.
        1 (the default) is the paper's full-resolution reprojection; 2 or 3 is several times
        faster when voxels span many pixels (a 1 in voxel at 4 m spans 9.7 px at f = 1525 px).
    occlusion_aware : bool
        False (the default) is the paper's method, which assumes no unplanned occlusion. True
        finds unplanned occluders in the cloud (:mod:`workface.core.detection.occlusion`), treats the
        pixels they hide as covered in each image, and counts a voxel visible only when it is
        unblocked in at least ``MIN_VIEWS`` (2) images, as multi-view stereo needs.
    nearest_surface : bool
        False (the default) is the paper's method: any as-built point in a voxel (or in a face
        neighbour outside ``V_k``) makes it occupied. True counts a point only for the element
        placed by step k whose planned surface is nearest to it, within half a voxel width
        (:mod:`workface.core.detection.point_attribution`), so that a built brick's edge does not make the
        unbuilt brick above it look occupied.
    implied_unseen_steps : bool
        True (the default): steps no camera sees, followed by a seen step with detected elements,
        count as complete (:func:`~workface.core.detection.plan_traversal.implied_columns`). False
        is the paper's traversal, for which an unseen step is never complete. The two agree
        whenever the last placed step is in view, as the paper requires.
    max_distance_from_cameras : bool
        False (the default): ``max_distance`` is taken as given. True: it is the least limit, and the
        cameras' distances from the planned surfaces choose a farther one where the capture calls
        for it, a drone's or a scanner's (:func:`~workface.core.detection.visibility_limit.with_visibility_limit`).
        The CLI, the batch and the add-on set it when the user gives no distance.
    """

    voxel_size: float = 0.0254
    density: float = 15500.0
    threshold: float = 0.25
    max_distance: float = 4.0
    min_distance: float = 0.0
    bounds: np.ndarray | None = None
    pixel_stride: int = 1
    occlusion_aware: bool = False
    nearest_surface: bool = False
    implied_unseen_steps: bool = True
    max_distance_from_cameras: bool = False

    def __post_init__(self):
        for name in ("voxel_size", "density", "threshold", "max_distance", "min_distance"):
            value = float(getattr(self, name))
            if not np.isfinite(value):
                raise WorkfaceError(f"detection parameter {name} must be a finite number, got {value}")
            object.__setattr__(self, name, value)
        if self.voxel_size <= 0:
            raise WorkfaceError(f"voxel size must be positive, got {self.voxel_size}")
        if self.density <= 0:
            raise WorkfaceError(f"sampling density must be positive, got {self.density}")
        if not 0.0 <= self.threshold < 1.0:
            raise WorkfaceError(f"threshold must be in [0, 1), got {self.threshold}")
        if self.min_distance < 0 or self.max_distance <= self.min_distance:
            raise WorkfaceError(f"distance limits must satisfy 0 <= min < max, got min {self.min_distance}, "
                                f"max {self.max_distance}")
        if int(self.pixel_stride) != self.pixel_stride or self.pixel_stride < 1:
            raise WorkfaceError(f"pixel stride must be a positive integer, got {self.pixel_stride}")
        object.__setattr__(self, "pixel_stride", int(self.pixel_stride))
        object.__setattr__(self, "occlusion_aware", bool(self.occlusion_aware))
        object.__setattr__(self, "nearest_surface", bool(self.nearest_surface))
        object.__setattr__(self, "implied_unseen_steps", bool(self.implied_unseen_steps))
        object.__setattr__(self, "max_distance_from_cameras", bool(self.max_distance_from_cameras))
        if self.bounds is not None:
            bounds = np.array(self.bounds, dtype=np.float64)
            if bounds.shape != (2, 3) or not np.all(np.isfinite(bounds)) or np.any(bounds[0] >= bounds[1]):
                raise WorkfaceError("bounds must be two finite corners (lower, upper) with lower < upper on every axis")
            bounds.flags.writeable = False
            object.__setattr__(self, "bounds", bounds)

    def to_dict(self) -> dict:
        """JSON-ready parameters (bounds as nested lists or None)."""
        return {
            "voxel_size": self.voxel_size,
            "density": self.density,
            "threshold": self.threshold,
            "max_distance": self.max_distance,
            "min_distance": self.min_distance,
            "bounds": None if self.bounds is None else self.bounds.tolist(),
            "pixel_stride": self.pixel_stride,
            "occlusion_aware": self.occlusion_aware,
            "nearest_surface": self.nearest_surface,
            "implied_unseen_steps": self.implied_unseen_steps,
            "max_distance_from_cameras": self.max_distance_from_cameras,
        }


@dataclass(eq=False)
class ProgressBoard:
    """The progress board (paper Figure 3) and the voxel labels behind it.

    Rows are elements (in input order, those inside the bounds with surface points), columns
    are the plan steps; column j holds the evaluation of the voxel grid ``V_k`` at
    ``k = steps[j]``.

    Attributes
    ----------
    element_ids : list[str]
        E element ids.
    element_steps : (E,) int64
        Plan step of each element.
    steps : (K,) int64
        Sorted distinct plan steps.
    probability : (E, K) float64
        Eq. 3, O / (O + E); NaN where the element is not placed by that step or is not visible.
    occupied, empty : (E, K) int64
        Occupied and empty voxel counts of each element at each step.
    detected : (E, K) bool
        ``probability > threshold``.
    last_completed_step : int
        Last plan step found complete by the traversal, 0 if none.
    current_step : int
        The step whose materials are delivered next: the plan step after ``last_completed_step``
        (``steps[0]`` if none is complete; ``steps[-1] + 1`` means construction is complete).
        For a plan numbered 1..N this is ``last_completed_step + 1``.
    voxel_centres : (V, 3) float64
        Voxel centres in world coordinates.
    voxel_birth, voxel_visible_until : (V,) int64
        Step-index intervals of each voxel's labels: in ``V_k`` from column ``voxel_birth``;
        visible (not blocked in at least one image) in columns ``< voxel_visible_until``.
    owner_voxel, owner_element, owner_start, owner_end, owner_occupied_until : (S,) int64
        Ownership segments: voxel ``owner_voxel[s]`` belongs to element row ``owner_element[s]``
        in columns ``owner_start[s] <= j < owner_end[s]``, and is occupied in those of them
        ``< owner_occupied_until[s]`` (else empty).
    excluded_ids : list[str]
        Ids of input elements left out (outside the bounds, or too small to get a surface point).
    implied_steps : list[int]
        Plan steps no camera sees that count as complete because the next seen step is started
        (see ``DetectionParameters.implied_unseen_steps``).
    parameters : DetectionParameters
    timings : dict[str, float]
        Seconds per stage.
    """

    element_ids: list[str]
    element_steps: np.ndarray
    steps: np.ndarray
    probability: np.ndarray
    occupied: np.ndarray
    empty: np.ndarray
    detected: np.ndarray
    last_completed_step: int
    current_step: int
    voxel_centres: np.ndarray
    voxel_birth: np.ndarray
    voxel_visible_until: np.ndarray
    owner_voxel: np.ndarray
    owner_element: np.ndarray
    owner_start: np.ndarray
    owner_end: np.ndarray
    owner_occupied_until: np.ndarray
    parameters: DetectionParameters
    excluded_ids: list[str] = field(default_factory=list)
    implied_steps: list[int] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def element_columns(self) -> np.ndarray:
        """``(E,) int64`` step column of each element."""
        return np.searchsorted(self.steps, self.element_steps)

    def own_step_probability(self) -> np.ndarray:
        """``(E,) float64``: each element's P at its own step, NaN where it was not visible then."""
        return own_step_probability(self.element_columns, self.probability)

    def own_step_detected(self) -> np.ndarray:
        """``(E,) bool``: each element detected at its own step."""
        return self.detected[np.arange(len(self.element_steps)), self.element_columns]

    @property
    def n_occupied_voxels(self) -> int:
        """The occupied voxels of the elements, each at its own step: how much of the cloud lies in the
        plan's element volumes, whatever the traversal reads."""
        return int(self.occupied[np.arange(len(self.element_steps)), self.element_columns].sum())

    def plan_order_fit(self) -> float:
        """:func:`~workface.core.detection.plan_traversal.plan_order_fit` of this board."""
        return plan_order_fit(self.element_columns, self.probability, self.parameters.threshold)

    def current_step_at(self, threshold: float) -> int:
        """The current step the traversal reads from this board's P with the detection threshold at
        ``threshold`` (the board's own is ``parameters.threshold``)."""
        counted, _ = counted_columns(self.element_columns, self.probability, threshold,
                                     self.parameters.implied_unseen_steps)
        return traverse_plan(self.steps, counted)[1]

    def column_of_step(self, k: int) -> int:
        """Column of the board evaluating plan step ``k``: the last plan step ``<= k``, -1 if none."""
        return int(np.searchsorted(self.steps, k, side="right")) - 1

    def labels_at_step(self, k: int) -> np.ndarray:
        """``(V,) uint8`` voxel labels at plan step ``k``.

        0 = not in ``V_k``, 1 = empty, 2 = blocked, 3 = occupied (see :data:`EMPTY` etc.).
        """
        column = self.column_of_step(k)
        labels = np.full(len(self.voxel_birth), NOT_IN_GRID, dtype=np.uint8)
        in_grid = self.voxel_birth <= column
        labels[in_grid] = EMPTY
        active = self._active_segments(column)
        labels[self.owner_voxel[active & (column < self.owner_occupied_until)]] = OCCUPIED
        labels[in_grid & (column >= self.voxel_visible_until)] = BLOCKED
        return labels

    def owners_at_step(self, k: int) -> np.ndarray:
        """``(V,) int64`` row of the element owning each voxel at plan step ``k``, -1 outside ``V_k``."""
        owners = np.full(len(self.voxel_birth), -1, dtype=np.int64)
        active = self._active_segments(self.column_of_step(k))
        owners[self.owner_voxel[active]] = self.owner_element[active]
        return owners

    def _active_segments(self, column: int) -> np.ndarray:
        """``(S,) bool``: the ownership segments in force at step column ``column``."""
        return (self.owner_start <= column) & (column < self.owner_end)


@dataclass(eq=False)
class PreparedScene:
    """What detection needs that does not depend on the plan's order: reused when a plan is re-evaluated.

    Attributes
    ----------
    elements : list of PlannedElement
        The elements with surface points inside the bounds, in input order (the board's rows).
    excluded_ids : list[str]
        Ids of the input elements left out.
    grid : VoxelGrid
        The as-planned voxel grid ``V`` of ``elements``.
    cameras : list of Camera
    covered : list of (p,) int64 or None
        Per image, the pixels hidden by unplanned occluders (``occlusion_aware`` only).
    cells : CellSet or None
        The cloud's occupied cells (the paper's labelling).
    samples, sample_element : (s, 3) float64 and (s,) int64, or None
        Surface points and their element rows (``nearest_surface`` only).
    cloud : (n, 3) float64
        In the scene's local frame.
    parameters : DetectionParameters
    timings : dict[str, float]
        Seconds per stage of the preparation.
    origin : (3,) float64
        World position of the local frame the grid, cameras and cloud are held in (see
        :func:`local_origin`); zero for a model near its own origin.
    """

    elements: list[PlannedElement]
    excluded_ids: list[str]
    grid: VoxelGrid
    cameras: list[Camera]
    covered: list[np.ndarray] | None
    cells: CellSet | None
    samples: np.ndarray | None
    sample_element: np.ndarray | None
    cloud: np.ndarray
    parameters: DetectionParameters
    timings: dict[str, float]
    origin: np.ndarray

    @property
    def element_ids(self) -> list[str]:
        return [element.id for element in self.elements]


def detect_progress(elements: Sequence[PlannedElement], cameras: Sequence[Camera], cloud: np.ndarray,
                    parameters: DetectionParameters = DetectionParameters(),
                    progress: ProgressCallback | None = None) -> ProgressBoard:
    """Fill the whole progress board for an as-built cloud.

    Parameters
    ----------
    elements : sequence of PlannedElement
        The as-planned model with plan steps.
    cameras : sequence of Camera
        The images' cameras (COLMAP models, ``cam_from_world`` poses) in the model frame.
    cloud : (n, 3) float64
        As-built points in the model frame.
    parameters : DetectionParameters
    progress : ProgressCallback or None

    Returns
    -------
    ProgressBoard
    """
    from workface.core.detection.visibility_limit import with_visibility_limit

    parameters, _ = with_visibility_limit(parameters, cameras, elements)
    scene = prepare_scene(elements, cameras, cloud, parameters, subrange(progress, 0.0, 0.1))
    steps = np.array([element.step for element in scene.elements], dtype=np.int64)
    return board_for_steps(scene, steps, subrange(progress, 0.1, 1.0))


def prepare_scene(elements: Sequence[PlannedElement], cameras: Sequence[Camera], cloud: np.ndarray,
                  parameters: DetectionParameters = DetectionParameters(),
                  progress: ProgressCallback | None = None) -> PreparedScene:
    """Sample and voxelise the elements, and index the cloud; see :class:`PreparedScene`.

    Everything is moved into a local frame first (:func:`local_origin`), so georeferenced
    models, 1e5-1e6 m from their origin, keep the precision of a model at the origin.
    """
    timer = StageTimer()
    with timer.stage("voxelization"):
        if len(elements) == 0:
            raise WorkfaceError("the plan has no elements")
        cloud = np.asarray(cloud, dtype=np.float64).reshape(-1, 3)
        if not np.all(np.isfinite(cloud)):
            raise WorkfaceError("the as-built cloud contains NaN or infinite coordinates")
        origin = local_origin(elements)
        local_elements, cameras, cloud, local_parameters = _in_local_frame(elements, cameras, cloud, parameters,
                                                                            origin)
        check_detection_size(local_elements, parameters.voxel_size, parameters.density, local_parameters.bounds)
        report(progress, 0.0, "sampling element surfaces")
        grid, rows = voxelize_elements(local_elements, local_parameters)
        if not rows:
            raise WorkfaceError("no element has surface inside the bounds")
    covered = None
    if parameters.occlusion_aware:
        with timer.stage("occlusion"):
            report(progress, 0.5, "finding unplanned occluders")
            masks = unplanned_occlusion_masks(local_elements, cameras, cloud, parameters.voxel_size,
                                              pixel_stride=parameters.pixel_stride)
            covered = [covered_pixel_ids(mask, camera, parameters.pixel_stride)
                       for mask, camera in zip(masks, cameras)]
    cells = samples = sample_element = None
    with timer.stage("cloud_index"):
        if parameters.nearest_surface:
            samples, sample_element = sample_elements([local_elements[row] for row in rows], local_parameters)
        else:
            cells = CellSet(cloud, grid)
    kept = [elements[row] for row in rows]
    kept_ids = {element.id for element in kept}
    report(progress, 1.0, "elements voxelised")
    return PreparedScene(elements=kept, excluded_ids=[element.id for element in elements if element.id not in kept_ids],
                         grid=grid, cameras=list(cameras), covered=covered, cells=cells, samples=samples,
                         sample_element=sample_element, cloud=cloud, parameters=parameters, timings=timer.timings,
                         origin=origin)


def local_origin(elements: Sequence[PlannedElement]) -> np.ndarray:
    """``(3,) float64`` origin of detection's local frame: the elements' lowest corner, to the nearest kilometre.

    Whole kilometres leave a model near its own origin where it is (origin zero), so its
    surface samples and voxels are exactly those of the world frame.
    """
    lows = [element.vertices.min(axis=0) for element in elements if len(element.vertices)]
    if not lows:
        return np.zeros(3)
    return np.round(np.min(lows, axis=0) / _LOCAL_FRAME_UNIT) * _LOCAL_FRAME_UNIT


#: Detection's local frame is placed on a grid of this many metres.
_LOCAL_FRAME_UNIT = 1000.0


def _in_local_frame(elements: Sequence[PlannedElement], cameras: Sequence[Camera], cloud: np.ndarray,
                    parameters: DetectionParameters, origin: np.ndarray):
    """Elements, cameras, cloud and bounds moved by ``-origin``."""
    if not np.any(origin):
        return list(elements), list(cameras), cloud, parameters
    local_from_world = Similarity(1.0, np.eye(3), -origin)
    local_elements = [replace(element, vertices=element.vertices - origin) for element in elements]
    bounds = None if parameters.bounds is None else parameters.bounds - origin
    return (local_elements, [camera.in_frame(local_from_world) for camera in cameras], cloud - origin,
            replace(parameters, bounds=bounds))


def board_for_steps(scene: PreparedScene, element_steps: np.ndarray,
                    progress: ProgressCallback | None = None) -> ProgressBoard:
    """The progress board of ``scene`` when its elements are placed at ``element_steps``.

    Parameters
    ----------
    scene : PreparedScene
    element_steps : (E,) int64
        Plan step of each of ``scene.elements``; the board has one column per distinct step.
    progress : ProgressCallback or None
    """
    parameters = scene.parameters
    timer = StageTimer()
    timer.timings.update(scene.timings)
    element_steps = np.asarray(element_steps, dtype=np.int64)
    steps = np.unique(element_steps)
    element_column = np.searchsorted(steps, element_steps)
    with timer.stage("ownership"):
        owners = ownership(scene.grid, element_column, len(steps))
    with timer.stage("visibility"):
        visible = blocked_columns(scene.grid, owners.birth, scene.cameras, len(steps), parameters, progress,
                                  scene.covered)
    with timer.stage("labels_and_board"):
        report(progress, 0.9, "labelling occupied voxels")
        if parameters.nearest_surface:
            segment_until = attributed_occupied_until(scene.grid, owners.birth, owners.voxel, owners.element,
                                                      scene.cloud, scene.samples, scene.sample_element,
                                                      element_column, len(steps))
        else:
            segment_until = occupied_until(scene.grid, owners.birth, scene.cells, len(steps))[owners.voxel]
        report(progress, 0.95, "counting the board")
        occupied, empty = board_counts(owners, visible, segment_until, len(scene.elements), len(steps))
        placed = element_column[:, None] <= np.arange(len(steps))[None, :]
        probability = element_probability(occupied, empty, placed)
        counted, implied = counted_columns(element_column, probability, parameters.threshold,
                                           parameters.implied_unseen_steps)
        last, current = traverse_plan(steps, counted)
    timings = timer.timings
    timings["total"] = sum(timings.values())
    report(progress, 1.0, "progress board complete")
    return ProgressBoard(
        element_ids=scene.element_ids, element_steps=element_steps, steps=steps,
        probability=probability, occupied=occupied, empty=empty,
        detected=detected(probability, parameters.threshold), last_completed_step=last, current_step=current,
        voxel_centres=scene.grid.centres + scene.origin, voxel_birth=owners.birth, voxel_visible_until=visible,
        owner_voxel=owners.voxel, owner_element=owners.element, owner_start=owners.start, owner_end=owners.end,
        owner_occupied_until=segment_until, parameters=parameters, excluded_ids=list(scene.excluded_ids),
        implied_steps=[int(step) for step in steps[implied] if step <= last],
        timings=timings)


def voxelize_elements(elements: Sequence[PlannedElement],
                      parameters: DetectionParameters) -> tuple[VoxelGrid, list[int]]:
    """Sample the elements, keep the points inside the bounds, and build the voxel grid.

    Returns
    -------
    grid : VoxelGrid
        With ``entry_element`` as positions in ``rows``.
    rows : list[int]
        Indices into ``elements`` of the elements that have points inside the bounds, in input order.
    """
    vertices_low = np.min([element.vertices.min(axis=0) for element in elements if len(element.vertices)], axis=0)
    origin = grid_origin(vertices_low, parameters.voxel_size, parameters.bounds)

    def chunk_cells(lattice: SurfaceLattice, batch: list[int], rows: np.ndarray):
        points, mesh_index = lattice.points(rows)
        points, element_rows = _inside_bounds(points, np.asarray(batch, dtype=np.int64)[mesh_index], parameters)
        return count_element_cells(points, element_rows, origin, parameters.voxel_size) if len(points) else None

    parts = []
    with ThreadPoolExecutor(max_workers=_WORKERS) as pool:
        # Large flat elements are sampled a chunk of lattice rows at a time, to bound memory.
        for batch in _batches_by_triangles(elements, _TRIANGLES_PER_BATCH):
            lattice = SurfaceLattice([(elements[row].vertices, elements[row].faces) for row in batch],
                                     parameters.density)
            parts += [part for part in pool.map(lambda rows: chunk_cells(lattice, batch, rows),
                                                lattice.chunks(_POINTS_PER_CHUNK)) if part is not None]
    if not parts:
        return build_voxel_grid(*(np.zeros(0, dtype=np.int64),) * 3, origin, parameters.voxel_size), []
    keys, element_rows, counts = (np.concatenate(column) for column in zip(*parts))
    rows = np.unique(element_rows)
    grid = build_voxel_grid(keys, np.searchsorted(rows, element_rows), counts, origin, parameters.voxel_size)
    return grid, rows.tolist()


def sample_elements(elements: Sequence[PlannedElement],
                    parameters: DetectionParameters) -> tuple[np.ndarray, np.ndarray]:
    """The elements' surface points inside the bounds: ``(s, 3) float64`` points, ``(s,) int64`` element rows."""
    with ThreadPoolExecutor(max_workers=_WORKERS) as pool:
        parts = list(pool.map(lambda batch: _sample_batch(elements, batch, parameters),
                              _batches_by_triangles(elements, _TRIANGLES_PER_BATCH)))
    return np.concatenate([points for points, _ in parts]), np.concatenate([rows for _, rows in parts])


def _sample_batch(elements: Sequence[PlannedElement], batch: list[int],
                  parameters: DetectionParameters) -> tuple[np.ndarray, np.ndarray]:
    """Surface points inside the bounds of the elements at rows ``batch``, and their rows."""
    points, mesh_index = sample_meshes([(elements[row].vertices, elements[row].faces) for row in batch],
                                       parameters.density)
    return _inside_bounds(points, np.asarray(batch, dtype=np.int64)[mesh_index], parameters)


def _inside_bounds(points: np.ndarray, rows: np.ndarray,
                   parameters: DetectionParameters) -> tuple[np.ndarray, np.ndarray]:
    """The ``(n, 3)`` points inside the bounds and their ``(n,)`` element rows."""
    if parameters.bounds is None:
        return points, rows
    inside = in_box(points, *parameters.bounds)
    return points[inside], rows[inside]


#: Elements are sampled in batches of about this many triangles, to bound memory.
_TRIANGLES_PER_BATCH = 20_000
#: Surface points sampled and voxelised at a time.
_POINTS_PER_CHUNK = 1_000_000
#: Edge of the chunks used to find each image's voxels within the distance threshold (metres).
_CHUNK_SIZE = 0.5
#: Threads for element batches and images (numpy releases the GIL in its array loops; 2 cores).
_WORKERS = 2


def _batches_by_triangles(elements: Sequence[PlannedElement], cap: int) -> list[list[int]]:
    """Consecutive element rows grouped so that each group has about ``cap`` triangles."""
    batches, current, size = [], [], 0
    for row, element in enumerate(elements):
        current.append(row)
        size += len(element.faces)
        if size >= cap:
            batches.append(current)
            current, size = [], 0
    if current:
        batches.append(current)
    return batches


def blocked_columns(grid: VoxelGrid, birth: np.ndarray, cameras: Sequence[Camera], n_columns: int,
                    parameters: DetectionParameters, progress: ProgressCallback | None = None,
                    covered: Sequence[np.ndarray] | None = None) -> np.ndarray:
    """``(V,) int64``: each voxel is visible for columns ``birth <= j < result``.

    Visible means not blocked in at least one image (the paper), or, with ``covered`` (per
    image, the ids of pixels hidden by unplanned occluders), not blocked in ``MIN_VIEWS`` images.
    """
    box_min = grid.origin + grid.cells * grid.voxel_size
    # Centres from box_min: grid.centres would unpack the keys a second time.
    nearby = NearbyVoxels(box_min + 0.5 * grid.voxel_size, _CHUNK_SIZE)

    def image_until(index: int) -> tuple[np.ndarray, np.ndarray]:
        camera = cameras[index]
        view = ImageView.of(camera, parameters.pixel_stride)
        near = nearby.within(camera.centre_world, parameters.max_distance, view, grid.voxel_size)
        # np.take: several times faster than fancy indexing of the (V, 3) corners.
        return near, visible_until(view, grid.origin, np.take(box_min, near, axis=0),
                                   grid.voxel_size, birth[near], n_columns, parameters.max_distance,
                                   parameters.min_distance, None if covered is None else covered[index])

    until = birth.copy()
    per_image = []
    report(progress, 0.1, f"visibility in image 0/{len(cameras)}")
    with ThreadPoolExecutor(max_workers=_WORKERS) as pool:
        for index, (near, near_until) in enumerate(pool.map(image_until, range(len(cameras)))):
            if covered is None:
                until[near] = np.maximum(until[near], near_until)
            else:
                image = birth.copy()
                image[near] = near_until
                per_image.append(image)
            report(progress, 0.1 + 0.8 * (index + 1) / len(cameras), f"visibility in image {index + 1}/{len(cameras)}")
    if covered is not None and len(per_image) >= MIN_VIEWS:
        # Unblocked in MIN_VIEWS images exactly for the columns below the MIN_VIEWS-th largest bound.
        until = np.maximum(until, np.sort(np.array(per_image), axis=0)[-MIN_VIEWS])
    return until


def board_counts(owners: Ownership, visible_until_column: np.ndarray, segment_occupied_until: np.ndarray,
                 n_elements: int, n_columns: int) -> tuple[np.ndarray, np.ndarray]:
    """Occupied and empty voxel counts of every element at every step column.

    Each ownership segment contributes, to its element, the columns where its voxel is visible
    and occupied (below ``segment_occupied_until``, one bound per segment), and those where it is
    visible and empty; difference arrays turn the intervals into per-column counts.

    Returns
    -------
    occupied, empty : (E, K) int64
    """
    visible_end = np.minimum(owners.end, visible_until_column[owners.voxel])
    occupied_end = np.minimum(visible_end, segment_occupied_until)
    empty_start = np.maximum(owners.start, segment_occupied_until)
    return (_interval_counts(owners.element, owners.start, occupied_end, n_elements, n_columns),
            _interval_counts(owners.element, empty_start, visible_end, n_elements, n_columns))


def _interval_counts(row: np.ndarray, start: np.ndarray, end: np.ndarray, n_rows: int, n_columns: int) -> np.ndarray:
    """``(n_rows, n_columns) int64`` number of intervals ``[start, end)`` of each row covering each column."""
    keep = start < end
    row, start, end = row[keep], start[keep], end[keep]
    width = n_columns + 1
    difference = (np.bincount(row * width + start, minlength=n_rows * width)
                  - np.bincount(row * width + end, minlength=n_rows * width))
    return np.cumsum(difference.reshape(n_rows, width), axis=1)[:, :n_columns].astype(np.int64)
