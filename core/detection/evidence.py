"""Whether the as-built cloud can support the detected state.

Detection always answers. A cloud registered 0.3 m off the model still fills voxels of unbuilt
elements, and uniform noise in the model's box fills every voxel, which reads as "complete".
The board alone cannot tell; the cloud and the board together can. If the detected state is
right, the points standing in the model's box lie on the planned surfaces of the elements that
state places, to within the reconstruction's noise; the elements it calls built are found where
the cameras see them; and the site's ground meets the plan's base. The figures:

near share
    Of the judged points (within reach of a camera, inside the plan's box grown by ``NEAR_VOXELS``
    voxel widths, and higher than that above its base, so that the ground is not judged), the share
    within ``NEAR_VOXELS`` voxel widths of the planned surfaces of the placed elements: those of the
    completed steps and the detected ones of the current step. A shifted cloud leaves many judged
    points off those surfaces; noise fills the box's volume.
residual
    The median distance of those near points to the planned surfaces. A registered
    reconstruction lies within its noise; noise filling the band lies far into it.
standing share
    The judged points' share of the points within reach. Only judged when nothing is placed:
    then every judged point is unexplained, and beyond some clutter and outliers they are
    something built where the plan has nothing.
built and seen, detected
    Of the elements of the completed steps that some camera sees (at the last completed step),
    the share detected. The traversal tests each step's own elements from the top down, so a
    cloud laid onto the wrong courses completes a step while the courses below it are missing.
seen share
    Of the elements placed by the current step, the share some camera sees: the traversal skips
    what no camera sees, so a board on few seen elements answers from little.
beside share
    The points standing beside the plan's box and joined to those in it (within ``BESIDE_RING`` of it
    sideways, beyond the near distance, between the judged points' heights), as a share of the judged
    points. Not part of the verdict (people and props stand at a work face), but the registration's choice
    between poses uses it
    (:attr:`Evidence.explains_cloud`): a cloud slid along a run until most of what was built stands beside
    the box leaves the points still in the box on the plan, where the near share cannot see the slide.
threshold margin
    The current step read again with the detection threshold moved ``threshold_margin`` down and up. The
    traversal turns on each element's P against the threshold, so where an element that decides the
    step lies that close to it, the step is the threshold's, not the cloud's: a few voxels more or
    less, from the next reconstruction of the same photos, would read another step.
ground offset
    The height of the ground within ``GROUND_RING`` metres of the plan's box above its base: the
    most populated height band of the points there. Courses of equal units look alike when the
    cloud is shifted by whole courses, the ground does not move with them. (Ground above the base
    also means buried elements, which the cameras cannot see.)

The verdict is *sufficient* when every figure clears its threshold (:class:`EvidenceThresholds`);
the caller decides what an insufficient verdict does (``workface detect`` exits with code 3).

What it cannot see: a cloud slid along a straight run of units keeps its points on the run's
planned faces and looks like a run built otherwise (cmu_corner's first row slid 0.3 m along itself);
a cloud moved off the model so far that nothing is detected answers "nothing built" from an
empty box, which only the ground can contradict, and only when the shift is vertical.
"""

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from workface.core.boxes import in_box
from workface.core.cameras.camera import Camera, within_reach
from workface.core.detection.occlusion import PlannedSurface
from workface.core.detection.pipeline import ProgressBoard
from workface.core.planned import PlannedElement, plan_bbox

#: Points within this many voxel widths of a placed element's planned surface lie near it.
NEAR_VOXELS = 2.0
#: Metres around the plan's box where the ground is looked for: cameras that see the lowest
#: elements see the ground at their feet.
GROUND_RING = 0.5
#: Metres beside the plan's box (beyond the near distance) where standing points joined to those in the box
#: count against a pose (:attr:`Evidence.n_beside_points`): as far as a cloud slid along a wall by two
#: blocks leaves what was built. On 8 SfM photos around cmu_corner built through step 8 (noon), a pose slid
#: 0.8 m reading step 2 left 1,761 points within 0.25 m of the box, 14,705 joined within 1 m, and 4,981 in
#: it; the true pose leaves none. Things standing apart from the work do not count, however near: the
#: pallet 0.5 to 1 m from the lone block of step 1 in the same photos.
BESIDE_RING = 1.0
#: Metres above and below the plan's base within which the ground is looked for.
GROUND_SEARCH = 1.0
#: At most this many points are measured (a fixed random subset): the figures are shares and
#: medians, which a few hundred thousand points pin down to well under a percent.
_MAX_POINTS = 200_000


@dataclass(frozen=True)
class EvidenceThresholds:
    """The least evidence a detected state needs (see the module docstring for the figures).

    The defaults come from measurements: synthetic clouds of the
    sample models from every rig preset, clean and degraded (noise, outliers, holes, an occluder),
    and the reconstructed cmu_corner clouds of ``tests/data`` with their true registrations, pass
    with margin; the same clouds shifted 0.3 m, the recorded registrations 17-20 cm off, and
    uniform noise in the model's box fail. Near share: at least 0.865 on good clouds (0.97 on the
    reconstructions), 0.33-0.39 for noise. Residual: at most 9.1 mm on the reconstructions (SGBM
    noise; 2 mm synthetic), 15.2 mm allowed; it catches misregistrations, not noise, which lies
    11-12 mm off. Built and seen, detected: at least 0.878 on good clouds (an occluder hides
    bricks), 0.5-0.67 under the misregistrations. Standing share with nothing built: at most 0.062 on
    good clouds (2% outliers in the box). Ground offset: within 3.3 mm on every good cloud.

    Attributes
    ----------
    min_near_share : float
    max_residual_voxels : float
        In voxel widths.
    max_standing_share_unbuilt : float
        The largest standing share when nothing is placed.
    min_built_detected_share : float
    min_seen_share : float
    max_ground_offset_voxels : float
        In voxel widths, above or below the base.
    max_beside_share : float
        The most points standing beside the box, as a share of the judged points, under a state that
        accounts for the cloud (:attr:`Evidence.explains_cloud`; not part of the verdict). Within
        :data:`BESIDE_RING` of the box, the kept reconstructions of cmu_corner under their true registrations
        (tripod12, ZED 2i and SfM sets) leave 0 to 0.017 of their judged points, and a synthetic cloud with an
        occluder at the work face 0.07; 8 SfM photos around it built through step 8, slid by a block along a
        wall, 1.71, and slid by two (reading step 2 at noon), 2.95. Low enough to catch the slides with a
        margin, high enough to leave the truth a wide one where people or material stand at the work face.
    threshold_margin : float
        How far the detection threshold is moved either way to test the current step (see the module
        docstring). Two SfM reconstructions of the same 8 photos around cmu_corner, each registered
        within 3 cm, give its elements P a median 0.002 to 0.034 apart (at most 0.03 to 0.17); in one set,
        built through step 8 at evening light, the block of step 8 reads 0.241 in one and 0.250 in the other.
    min_points : int
        Below this many judged points the near share and residual are not judged (a site with
        nothing standing yet has only ground in the model's box), below this many ground points
        the ground offset is not.
    """

    min_near_share: float = 0.6
    max_residual_voxels: float = 0.6
    max_standing_share_unbuilt: float = 0.1
    min_built_detected_share: float = 0.75
    min_seen_share: float = 0.1
    max_ground_offset_voxels: float = 2.0
    max_beside_share: float = 0.5
    threshold_margin: float = 0.03
    min_points: int = 200


@dataclass(frozen=True)
class Evidence:
    """The figures behind a detected state, and what they fall short of.

    Attributes
    ----------
    n_reach_points, n_judged_points, n_ground_points : int
        Cloud points within reach of a camera, judged, and in the ground ring (before subsampling).
    near_share : float or None
        None when nothing is placed or fewer than ``min_points`` points were judged.
    residual : float or None
        Metres; None without near points.
    ground_offset : float or None
        Metres; None with fewer than ``min_points`` ground points.
    n_placed : int
        Elements placed by the detected state.
    n_built_seen, n_built_detected : int
        Elements of the completed steps seen at the last completed step, and those of them detected.
    n_answer, n_seen : int
        Elements placed by the current step, and those of them seen.
    current_step : int
        The board's current step.
    threshold : float
        The detection threshold the board was read with.
    margin_steps : tuple of int
        The current step read with the threshold ``threshold_margin`` lower, and higher.
    marginal : tuple of (str, float)
        The elements the reading turns on, with their P at their own step: those within the margin of the
        threshold, in the steps between the current steps read at the threshold and at its margin.
    voxel_size : float
    thresholds : EvidenceThresholds
    shortfalls : tuple of str
        One sentence per figure short of its threshold; empty when the evidence is sufficient.
    n_beside_points : int
        Points within reach standing beside the plan's box (see the module docstring's beside share).
    """

    n_reach_points: int
    n_judged_points: int
    n_ground_points: int
    near_share: float | None
    residual: float | None
    ground_offset: float | None
    n_placed: int
    n_built_seen: int
    n_built_detected: int
    n_answer: int
    n_seen: int
    current_step: int
    threshold: float
    margin_steps: tuple[int, int]
    marginal: tuple[tuple[str, float], ...]
    voxel_size: float
    thresholds: EvidenceThresholds
    shortfalls: tuple[str, ...]
    n_beside_points: int = 0

    @property
    def sufficient(self) -> bool:
        return not self.shortfalls

    @property
    def explains_cloud(self) -> bool:
        """Whether the detected state accounts for the points standing in and beside the model's box: they
        lie on what it places (near share and residual), with nothing placed hardly any stand there
        (:func:`cloud_shortfalls`), and few stand right beside the box (:attr:`stands_beside`)."""
        return not self.stands_beside and not cloud_shortfalls(
            self.thresholds, n_reach_points=self.n_reach_points, n_judged_points=self.n_judged_points,
            near_share=self.near_share, residual=self.residual, n_placed=self.n_placed, voxel_size=self.voxel_size)

    @property
    def stands_beside(self) -> bool:
        """Whether more of the cloud stands right beside the plan's box than the state can leave there: at
        least ``min_points`` points, more than ``max_beside_share`` of the judged ones."""
        return (self.n_beside_points >= self.thresholds.min_points
                and self.n_beside_points > self.thresholds.max_beside_share * self.n_judged_points)

    @property
    def n_near_points(self) -> int:
        """The judged points near the placed elements' planned surfaces (0 when the near share is not judged):
        what the state lays onto what it places, which the registration weighs between poses
        (:func:`~workface.core.registration.plan_order.outweighed`)."""
        return round(self.near_share * self.n_judged_points) if self.near_share is not None else 0

    @property
    def leaves_built_undetected(self) -> bool:
        """Whether the board leaves seen elements of its completed steps undetected (:func:`built_undetected`)."""
        return built_undetected(self.thresholds, n_built_seen=self.n_built_seen,
                                n_built_detected=self.n_built_detected)

    @property
    def standing_share(self) -> float | None:
        return self.n_judged_points / self.n_reach_points if self.n_reach_points else None

    @property
    def built_detected_share(self) -> float | None:
        return self.n_built_detected / self.n_built_seen if self.n_built_seen else None

    @property
    def seen_share(self) -> float | None:
        return self.n_seen / self.n_answer if self.n_answer else None

    def to_dict(self) -> dict:
        """The report's ``confidence`` section: verdict, reasons, figures and thresholds (lengths in metres)."""
        thresholds = asdict(self.thresholds)
        thresholds.update(max_residual=self.thresholds.max_residual_voxels * self.voxel_size,
                          max_ground_offset=self.thresholds.max_ground_offset_voxels * self.voxel_size,
                          near_distance=NEAR_VOXELS * self.voxel_size)
        return {"verdict": "sufficient" if self.sufficient else "insufficient", "reasons": list(self.shortfalls),
                "n_reach_points": self.n_reach_points, "n_judged_points": self.n_judged_points,
                "near_share": self.near_share, "residual": self.residual, "standing_share": self.standing_share,
                "n_placed": self.n_placed, "n_built_seen": self.n_built_seen,
                "n_built_detected": self.n_built_detected, "built_detected_share": self.built_detected_share,
                "n_answer": self.n_answer, "n_seen": self.n_seen, "seen_share": self.seen_share,
                "n_ground_points": self.n_ground_points, "ground_offset": self.ground_offset,
                "current_step": self.current_step, "threshold": self.threshold,
                "steps_at_threshold_margin": list(self.margin_steps),
                "marginal_elements": [{"id": element_id, "probability": p} for element_id, p in self.marginal],
                "n_beside_points": self.n_beside_points,
                "thresholds": thresholds}


def assess_evidence(board: ProgressBoard, elements: Sequence[PlannedElement], cloud: np.ndarray,
                    cameras: Sequence[Camera], thresholds: EvidenceThresholds = EvidenceThresholds()) -> Evidence:
    """Measure the evidence for the state ``board`` detected.

    Parameters
    ----------
    board : ProgressBoard
    elements : sequence of PlannedElement
        The board's rows, in its order.
    cloud : (n, 3) float64
        As-built points in the model's frame.
    cameras : sequence of Camera
    thresholds : EvidenceThresholds

    Returns
    -------
    Evidence
    """
    voxel_size = board.parameters.voxel_size
    near = NEAR_VOXELS * voxel_size
    box = plan_bbox(elements)
    reach = reach_points(cloud, np.array([camera.centre_world for camera in cameras]), board.parameters.max_distance)
    judged = judged_points(reach, box, near)
    placed = placed_rows(board)
    near_share = residual = None
    if placed.any() and len(judged) >= thresholds.min_points:
        near_share, residual = surface_fit(_subset(judged), [e for e, keep in zip(elements, placed) if keep], near)
    ground = ground_points(reach, box, near)
    offset = ground_level(ground, voxel_size) - box[0, 2] if len(ground) >= thresholds.min_points else None
    built_seen, built_detected = built_rows_seen(board)
    answer, seen = answer_rows_seen(board)
    margin_steps = threshold_margin_steps(board, thresholds.threshold_margin)
    figures = dict(n_reach_points=len(reach), n_judged_points=len(judged), n_ground_points=len(ground),
                   near_share=near_share, residual=residual, ground_offset=offset, n_placed=int(placed.sum()),
                   n_built_seen=int(built_seen.sum()), n_built_detected=int(built_detected.sum()),
                   n_answer=int(answer.sum()), n_seen=int(seen.sum()), current_step=board.current_step,
                   threshold=board.parameters.threshold, margin_steps=margin_steps,
                   marginal=marginal_elements(board, margin_steps, thresholds.threshold_margin),
                   voxel_size=float(voxel_size))
    return Evidence(**figures, thresholds=thresholds, shortfalls=shortfalls(thresholds, **figures),
                    n_beside_points=len(beside_points(reach, box, near)))


def placed_rows(board: ProgressBoard) -> np.ndarray:
    """``(E,) bool``: the elements the detected state places, those of the completed steps and the
    detected ones of the current step (the last step once complete)."""
    column = board.column_of_step(board.current_step)
    return (board.element_steps <= board.last_completed_step) | board.detected[:, column]


def built_rows_seen(board: ProgressBoard) -> tuple[np.ndarray, np.ndarray]:
    """``(E,) bool`` twice: the elements of the completed steps visible at the last completed step, and
    those of them detected (none when no step is complete)."""
    column = board.column_of_step(board.last_completed_step)
    if column < 0:
        none = np.zeros(len(board.element_ids), dtype=bool)
        return none, none
    seen = (board.element_steps <= board.last_completed_step) & ~np.isnan(board.probability[:, column])
    return seen, seen & board.detected[:, column]


def answer_rows_seen(board: ProgressBoard) -> tuple[np.ndarray, np.ndarray]:
    """``(E,) bool`` twice: the elements placed by the current step (the last step once complete), and
    those of them visible then."""
    column = board.column_of_step(board.current_step)
    answer = board.element_steps <= board.steps[column]
    return answer, answer & ~np.isnan(board.probability[:, column])


def threshold_margin_steps(board: ProgressBoard, margin: float) -> tuple[int, int]:
    """The current step ``board`` reads with its detection threshold ``margin`` lower, and ``margin`` higher."""
    lower, higher = moved_thresholds(board.parameters.threshold, margin)
    return board.current_step_at(lower), board.current_step_at(higher)


def moved_thresholds(threshold: float, margin: float) -> tuple[float, float]:
    """``threshold`` moved ``margin`` down (not below 0) and up."""
    return max(threshold - margin, 0.0), threshold + margin


def marginal_elements(board: ProgressBoard, margin_steps: tuple[int, int],
                      margin: float) -> tuple[tuple[str, float], ...]:
    """The ids and P (at their own step) of the elements within ``margin`` of the threshold whose steps lie
    between the current steps read at the threshold and at ``margin_steps``: those the reading turns on."""
    steps = (board.current_step, *margin_steps)
    probability = board.own_step_probability()
    rows = np.flatnonzero((board.element_steps >= min(steps) - 1) & (board.element_steps < max(steps))
                          & (np.abs(probability - board.parameters.threshold) <= margin))
    return tuple((board.element_ids[row], float(probability[row])) for row in rows)


def reach_points(cloud: np.ndarray, camera_centres: np.ndarray, reach: float) -> np.ndarray:
    """``(m, 3) float64``: the ``(n, 3)`` cloud's points within ``reach`` of one of the ``(k, 3)`` camera
    centres, the only ones detection uses."""
    cloud = np.asarray(cloud, dtype=np.float64).reshape(-1, 3)
    return cloud[within_reach(cloud, camera_centres, reach)]


def judged_points(points: np.ndarray, box: np.ndarray, margin: float) -> np.ndarray:
    """``(m, 3) float64``: the points inside the ``(2, 3)`` box grown by ``margin`` and more than ``margin``
    above its base (the site's ground, or the floor the plan stands on, is expected there)."""
    low, high = box[0] - margin, box[1] + margin
    low[2] = box[0, 2] + margin
    return points[in_box(points, low, high)]


def beside_points(points: np.ndarray, box: np.ndarray, margin: float) -> np.ndarray:
    """``(m, 3) float64``: the points within ``BESIDE_RING`` of the ``(2, 3)`` box grown by ``margin`` sideways
    but outside it, at the heights :func:`judged_points` judges (above the ground, up to the box's top), that
    join the points standing in it: linked to them through touching cells of side ``margin`` that hold standing
    points.

    A wall a pose slid partly out of the box goes on past its side; a pallet, a person or a skip standing
    apart from the work, with the ground between, does not count.
    """
    low, high = box[0, :2] - margin, box[1, :2] + margin
    standing = (points[:, 2] > box[0, 2] + margin) & (points[:, 2] <= box[1, 2] + margin)
    near = points[standing & in_box(points[:, :2], low - BESIDE_RING, high + BESIDE_RING)]
    inside = in_box(near[:, :2], low, high)
    if not inside.any():
        return near[:0]
    component = cell_components(near, margin)
    joined = np.isin(component, np.unique(component[inside]))
    return near[joined & ~inside]


def cell_components(points: np.ndarray, cell: float) -> np.ndarray:
    """``(n,) int64``: for each of the ``(n, 3)`` points, the connected component of its cell among the cells of
    side ``cell`` that hold points, cells touching at a face, an edge or a corner linked; a component is named
    by its least cell index.

    Only the occupied cells are labelled (a sorted table of their keys), so a cloud over a large site costs
    what its points do, not its box's volume. The components are found by hooking and pointer jumping in
    NumPy: SciPy's graph routines load ``scipy.linalg``, which a detection does not otherwise need.
    """
    cells = np.floor((points - points.min(axis=0)) / cell).astype(np.int64) + 1
    shape = cells.max(axis=0) + 2
    keys, point_cell = np.unique(np.ravel_multi_index(cells.T, shape), return_inverse=True)
    occupied = np.column_stack(np.unravel_index(keys, shape))
    rows, cols = [], []
    for offset in np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1])).reshape(3, -1).T:
        neighbour = np.ravel_multi_index((occupied + offset).T, shape)
        found = np.minimum(np.searchsorted(keys, neighbour), len(keys) - 1)
        linked = keys[found] == neighbour
        rows.append(np.flatnonzero(linked))
        cols.append(found[linked])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    labels = np.arange(len(keys))
    while True:
        hooked = labels.copy()
        np.minimum.at(hooked, labels[rows], labels[cols])
        while not np.array_equal(jumped := hooked[hooked], hooked):
            hooked = jumped
        if np.array_equal(hooked, labels):
            return labels[point_cell].astype(np.int64)
        labels = hooked


def ground_points(points: np.ndarray, box: np.ndarray, margin: float) -> np.ndarray:
    """``(m, 3) float64``: the points within ``GROUND_RING`` of the ``(2, 3)`` box sideways but not within
    ``margin`` of it (nothing planned stands there), and within ``GROUND_SEARCH`` of its base's height."""
    ring = _in_ring(points, box[0, :2] - margin, box[1, :2] + margin,
                    box[0, :2] - GROUND_RING, box[1, :2] + GROUND_RING)
    level = np.abs(points[:, 2] - box[0, 2]) <= GROUND_SEARCH
    return points[ring & level]


def _in_ring(points: np.ndarray, inner_low: np.ndarray, inner_high: np.ndarray, outer_low: np.ndarray,
             outer_high: np.ndarray) -> np.ndarray:
    """``(n,) bool``: which of the ``(n, 3)`` points lie, seen from above, inside the rectangle from
    ``outer_low`` to ``outer_high`` (``(2,)`` each, closed) but outside the one from ``inner_low`` to
    ``inner_high`` (closed too)."""
    xy = points[:, :2]
    return in_box(xy, outer_low, outer_high) & ~in_box(xy, inner_low, inner_high)


def ground_level(points: np.ndarray, voxel_size: float) -> float:
    """The ground's height under the ``(m, 3)`` points: the median height of the points in the most populated
    ``voxel_size`` band and its neighbours (props and people spread over many bands, the ground fills one)."""
    heights = points[:, 2]
    edges = np.arange(heights.min(), heights.max() + voxel_size, voxel_size)
    counts, edges = np.histogram(heights, bins=edges if len(edges) > 1 else 1)
    densest = edges[np.argmax(counts)] + 0.5 * voxel_size
    return float(np.median(heights[np.abs(heights - densest) <= 1.5 * voxel_size]))


def surface_fit(points: np.ndarray, placed: Sequence[PlannedElement], near: float) -> tuple[float, float | None]:
    """Share of the ``(m, 3)`` points within ``near`` metres of the ``placed`` elements' planned surfaces
    (exact point-to-triangle distances), and the median distance of those near points (None if none)."""
    distance = PlannedSurface(placed).distance(points)
    near_distance = distance[distance <= near]
    return float(len(near_distance) / len(points)), float(np.median(near_distance)) if len(near_distance) else None


def shortfalls(thresholds: EvidenceThresholds, *, n_reach_points: int, n_judged_points: int, n_ground_points: int,
               near_share: float | None, residual: float | None, ground_offset: float | None, n_placed: int,
               n_built_seen: int, n_built_detected: int, n_answer: int, n_seen: int, current_step: int,
               threshold: float, margin_steps: tuple[int, int], marginal: tuple[tuple[str, float], ...],
               voxel_size: float) -> tuple[str, ...]:
    """One sentence per figure short of its threshold (see :class:`Evidence` for the figures)."""
    found = list(cloud_shortfalls(thresholds, n_reach_points=n_reach_points, n_judged_points=n_judged_points,
                                  near_share=near_share, residual=residual, n_placed=n_placed, voxel_size=voxel_size))
    if built_undetected(thresholds, n_built_seen=n_built_seen, n_built_detected=n_built_detected):
        found.append(f"only {n_built_detected} of the {n_built_seen} seen elements of the completed steps are "
                     f"detected (need {100 * thresholds.min_built_detected_share:.0f}%): the cloud is "
                     "misregistered, or the site is not built in the plan's order")
    if n_answer and n_seen < thresholds.min_seen_share * n_answer:
        found.append(f"the cameras see only {n_seen} of the {n_answer} elements placed by the current step "
                     f"(need {100 * thresholds.min_seen_share:.0f}%)")
    if any(step != current_step for step in margin_steps):
        found.append(margin_shortfall(thresholds.threshold_margin, current_step=current_step, threshold=threshold,
                                      margin_steps=margin_steps, marginal=marginal))
    max_offset = thresholds.max_ground_offset_voxels * voxel_size
    if ground_offset is not None and abs(ground_offset) > max_offset:
        where = "above" if ground_offset > 0 else "below"
        found.append(f"the ground around the model lies {100 * abs(ground_offset):.1f} cm {where} its base (at most "
                     f"{100 * max_offset:.1f} cm, from {n_ground_points} points): the cloud is shifted"
                     + (", or elements are buried where no camera sees them" if ground_offset > 0 else ""))
    return tuple(found)


def margin_shortfall(margin: float, *, current_step: int, threshold: float, margin_steps: tuple[int, int],
                     marginal: tuple[tuple[str, float], ...]) -> str:
    """The sentence saying that the current step turns on P within ``margin`` of the threshold."""
    readings = ", ".join(f"at {moved:.2f} step {step}" for moved, step in
                         zip(moved_thresholds(threshold, margin), margin_steps) if step != current_step)
    shown = ", ".join(f"{element_id} (P {p:.3f})" for element_id, p in marginal[:3])
    more = f" and {len(marginal) - 3} more" if len(marginal) > 3 else ""
    return (f"the current step {current_step} rests on the detection threshold {threshold:.2f}: the board reads "
            f"{readings}" + (f", turning on {shown}{more}" if marginal else "")
            + "; more photos of the work face would settle it")


def built_undetected(thresholds: EvidenceThresholds, *, n_built_seen: int, n_built_detected: int) -> bool:
    """Whether fewer than ``min_built_detected_share`` of the ``n_built_seen`` seen elements of the completed
    steps are detected: the board contradicts the plan order it was read by."""
    return bool(n_built_seen) and n_built_detected < thresholds.min_built_detected_share * n_built_seen


def cloud_shortfalls(thresholds: EvidenceThresholds, *, n_reach_points: int, n_judged_points: int,
                     near_share: float | None, residual: float | None, n_placed: int,
                     voxel_size: float) -> tuple[str, ...]:
    """The shortfalls of the figures that say whether the detected state accounts for the cloud: the near
    share, the residual and, with nothing placed, the standing share (see :class:`Evidence`)."""
    found = []
    near_cm = 100 * NEAR_VOXELS * voxel_size
    if near_share is not None and near_share < thresholds.min_near_share:
        found.append(f"only {100 * near_share:.0f}% of the {n_judged_points} cloud points standing in the model's box "
                     f"lie within {near_cm:.1f} cm of the {n_placed} elements detected as built (need "
                     f"{100 * thresholds.min_near_share:.0f}%): is the cloud registered to the model, and is it a "
                     "reconstruction of the site?")
    max_residual = thresholds.max_residual_voxels * voxel_size
    if residual is not None and residual > max_residual:
        found.append(f"the points near the built elements lie a median {1000 * residual:.1f} mm off their planned "
                     f"surfaces (at most {1000 * max_residual:.1f} mm): the cloud is misregistered or too noisy")
    if n_placed == 0 and n_reach_points and n_judged_points > thresholds.max_standing_share_unbuilt * n_reach_points:
        found.append(f"nothing is detected as built, yet {100 * n_judged_points / n_reach_points:.0f}% of the cloud "
                     f"points within reach of the cameras stand in the model's box (at most "
                     f"{100 * thresholds.max_standing_share_unbuilt:.0f}%): is the cloud registered to the model?")
    return tuple(found)


def _subset(points: np.ndarray) -> np.ndarray:
    """At most ``_MAX_POINTS`` of the ``(m, 3)`` points, a fixed random subset."""
    if len(points) <= _MAX_POINTS:
        return points
    return points[np.sort(np.random.default_rng(0).choice(len(points), _MAX_POINTS, replace=False))]
