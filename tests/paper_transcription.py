"""A direct, per-step transcription of the paper's §3.3-3.4, to check the fast engine against.

Slow and literal on purpose: for every step k it builds ``V_k`` voxel by voxel, traverses it
for every image by increasing distance with an image-sized mask of taken pixels (the voxel is
blocked when all its footprint pixels are already taken, or by distance), labels occupancy by
looking up the as-built cells and the face-adjacent cells outside ``V_k``, counts per element,
applies eq. 3 and walks the plan backwards. It shares only the definitions with the engine:
the surface lattice (``sample_surface``) and a single voxel's footprint (``ImageView.footprints``),
both tested on their own.

With ``parameters.nearest_surface`` it applies Workface's attribution instead of the paper's
any-point rule, as literally: at each step, every point goes to the placed element with the
nearest surface point (the earlier step on a tie), if that is within the tolerance.
"""

from dataclasses import dataclass

import numpy as np

from workface.core.detection.point_attribution import SURFACE_TOLERANCE
from workface.core.detection.surface_sampling import sample_surface
from workface.core.detection.visibility import ImageView

FACES = ((-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1))


@dataclass
class LiteralBoard:
    """The transcription's board; ``columns`` lists the step columns it evaluated."""

    element_ids: list
    steps: np.ndarray
    columns: list
    occupied: np.ndarray
    empty: np.ndarray
    probability: np.ndarray
    detected: np.ndarray
    labels: dict
    voxel_centres: np.ndarray
    last_completed_step: int | None
    current_step: int | None

    def differences(self, board) -> list[str]:
        """What differs from an engine ``ProgressBoard`` on the evaluated columns (empty list if nothing)."""
        problems = []
        if list(board.element_ids) != self.element_ids:
            problems.append("element ids")
        if not np.array_equal(board.steps, self.steps):
            problems.append("steps")
        if not np.array_equal(board.voxel_centres, self.voxel_centres):
            return problems + ["voxel centres"]
        for name in ("occupied", "empty", "detected"):
            if not np.array_equal(getattr(board, name)[:, self.columns], getattr(self, name)[:, self.columns]):
                problems.append(name)
        if not np.array_equal(board.probability[:, self.columns], self.probability[:, self.columns], equal_nan=True):
            problems.append("probability")
        for column in self.columns:
            if not np.array_equal(board.labels_at_step(int(self.steps[column])), self.labels[column]):
                problems.append(f"voxel labels at step {self.steps[column]}")
        if self.last_completed_step is not None and (board.last_completed_step, board.current_step) != (
                self.last_completed_step, self.current_step):
            problems.append("current step")
        return problems

    def equals(self, board) -> bool:
        return not self.differences(board)


def transcribe_board(elements, cameras, cloud, parameters, columns=None) -> LiteralBoard:
    """Evaluate the paper's method literally at every step column (or only at ``columns``)."""
    size = parameters.voxel_size
    bounds = parameters.bounds
    if bounds is not None:
        origin = np.array(bounds[0], dtype=np.float64)
    else:
        origin = np.min([element.vertices.min(axis=0) for element in elements], axis=0) - 0.5 * size

    # §3.3: P_e for every element, inside the bounds; the voxels with their elements' point counts.
    voxel_points = {}
    kept, kept_points = [], []
    for element in elements:
        points = sample_surface(element.vertices, element.faces, parameters.density)
        if bounds is not None:
            points = points[np.all((points >= bounds[0]) & (points <= bounds[1]), axis=1)]
        if len(points) == 0:
            continue
        row = len(kept)
        kept.append(element)
        kept_points.append(points)
        for cell in map(tuple, np.floor((points - origin) / size).astype(np.int64)):
            counts = voxel_points.setdefault(cell, {})
            counts[row] = counts.get(row, 0) + 1
    cells = sorted(voxel_points)
    index_of = {cell: index for index, cell in enumerate(cells)}
    box_min = origin + np.array(cells, dtype=np.float64).reshape(-1, 3) * size
    centres = box_min + 0.5 * size
    # Figure 2: each voxel's elements, most points first (ties: input order).
    ordered = [sorted(voxel_points[cell], key=lambda row, cell=cell: (-voxel_points[cell][row], row)) for cell in cells]
    steps = np.unique([element.step for element in kept])
    cloud = np.asarray(cloud, dtype=np.float64).reshape(-1, 3)
    cloud_cells = [tuple(cell) for cell in np.floor((cloud - origin) / size).astype(np.int64)]
    as_built = set(cloud_cells)
    if parameters.nearest_surface:
        # Distance of every as-built point to every element's nearest surface point.
        to_element = np.array([[np.min(np.linalg.norm(points - point, axis=1)) for points in kept_points]
                               for point in cloud]).reshape(len(cloud), len(kept))

    views = [ImageView.of(camera, parameters.pixel_stride) for camera in cameras]
    footprint_cache = [{} for _ in views]
    n_elements, n_columns = len(kept), len(steps)
    occupied = np.zeros((n_elements, n_columns), dtype=np.int64)
    empty = np.zeros((n_elements, n_columns), dtype=np.int64)
    labels = {}
    columns = list(range(n_columns)) if columns is None else list(columns)
    for column in columns:
        k = steps[column]
        # Figure 2: V_k and the owner of each of its voxels.
        owner = {}
        for index, rows in enumerate(ordered):
            for row in rows:
                if kept[row].step <= k:
                    owner[index] = row
                    break
        # §3.4.1: blocked per image, traversing V_k by increasing distance (eq. 2).
        visible = set()
        for view, cache in zip(views, footprint_cache):
            distance = {index: float(np.linalg.norm(centres[index] - view.centre)) for index in owner}
            taken = np.zeros(view.camera.width * view.camera.height, dtype=bool)
            for index in sorted(owner, key=lambda index: (distance[index], index)):
                if index not in cache:
                    cache[index] = view.footprints(box_min[index:index + 1], size)[0]
                pixels = cache[index]
                covered = len(pixels) == 0 or bool(taken[pixels].all())
                too_far = distance[index] > parameters.max_distance
                too_near = distance[index] < parameters.min_distance
                if not (covered or too_far or too_near):
                    visible.add(index)
                taken[pixels] = True
        # §3.4.2: occupied or empty for the voxels not blocked.
        supports = None
        if parameters.nearest_surface:
            # Workface: the cells holding points that each placed element explains at step k.
            supports = {row: set() for row in range(n_elements)}
            placed = [row for row, element in enumerate(kept) if element.step <= k]
            for point, cell in enumerate(cloud_cells):
                nearest = min(placed, key=lambda row, point=point: (to_element[point, row], kept[row].step, row))
                if to_element[point, nearest] <= SURFACE_TOLERANCE * size:
                    supports[nearest].add(cell)
        label = np.zeros(len(cells), dtype=np.uint8)
        for index in owner:
            label[index] = 2
        for index in visible:
            cell = cells[index]
            evidence = as_built if supports is None else supports[owner[index]]
            hit = cell in evidence
            for offset in FACES:
                neighbour = (cell[0] + offset[0], cell[1] + offset[1], cell[2] + offset[2])
                outside_v_k = index_of.get(neighbour) not in owner
                if outside_v_k and neighbour in evidence:
                    hit = True
            label[index] = 3 if hit else 1
            if hit:
                occupied[owner[index], column] += 1
            else:
                empty[owner[index], column] += 1
        labels[column] = label

    # Eq. 3 and the threshold.
    probability = np.full((n_elements, n_columns), np.nan)
    for row, element in enumerate(kept):
        for column in columns:
            total = occupied[row, column] + empty[row, column]
            if steps[column] >= element.step and total > 0:
                probability[row, column] = occupied[row, column] / total
    detected = np.zeros((n_elements, n_columns), dtype=bool)
    for row in range(n_elements):
        for column in columns:
            detected[row, column] = bool(probability[row, column] > parameters.threshold)

    # §3.4.3: from step N down; a step is complete when its visible elements are all detected
    # (and at least one is visible).
    last_completed, current = None, None
    if columns == list(range(n_columns)):
        last_completed, current = 0, int(steps[0])
        for column in reversed(range(n_columns)):
            rows = [row for row, element in enumerate(kept) if element.step == steps[column]]
            seen = [row for row in rows if not np.isnan(probability[row, column])]
            if seen and all(detected[row, column] for row in seen):
                last_completed = int(steps[column])
                current = int(steps[column + 1]) if column + 1 < n_columns else last_completed + 1
                break
    return LiteralBoard(element_ids=[element.id for element in kept], steps=steps, columns=columns,
                        occupied=occupied, empty=empty, probability=probability, detected=detected, labels=labels,
                        voxel_centres=origin + (np.array(cells, dtype=np.float64).reshape(-1, 3) + 0.5) * size,
                        last_completed_step=last_completed, current_step=current)
