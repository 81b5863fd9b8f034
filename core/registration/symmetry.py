"""Turns of a symmetric built part: poses that lay the cloud on the same plan elements as the chosen one.

A straight row of equal blocks fits turned half way round as well as in place, and nothing in
its surface says which is right: on the four photos of cmu_corner built through step 3 the turned
pose scores about 0.75 of the true one, and COLMAP's run-to-run differences can make it win. The
turn puts the cameras metres from where they stood, but the cloud still lies on the same
elements, so what is detected as built holds. Such poses are told apart from misplacements (the
cloud laid onto the plan's unbuilt parts) by the elements the cloud covers
(:func:`covered_elements`), and reported.
"""

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from workface.core.boxes import in_box
from workface.core.detection.surface_sampling import sample_meshes
from workface.core.planned import PlannedElement, plan_bbox
from workface.core.registration.automatic import (
    DISTINCT_ANGLE_DEG,
    QUERY_WORKERS,
    faces_not_facing_down,
    fixed_sample,
)
from workface.core.transforms import Similarity

#: A surface sample is covered by a point this close (metres): an aligned SfM cloud of cmu_corner
#: lies within 5 mm RMS of the plan, and the 9-10 mm joints keep neighbours' faces apart.
COVER_RADIUS = 0.01
#: An element is covered when points lie on this share of its faces that do not face down.
#: A built block seen from the front only shows a quarter of them; an unbuilt block against a
#: built one gets the points of the face across the joint, an eighth of its faces.
MIN_COVERED_SHARE = 0.15
#: Two poses cover the same elements when their sets overlap this much (intersection over union):
#: elements near the threshold may fall either side, a misplaced pose covers other elements.
MIN_SAME_ELEMENTS = 0.7
#: A turn of a symmetric part keeps the scale: at most this factor apart.
MAX_SCALE_RATIO = 1.02
#: Surface samples per square metre (a 1 cm lattice) and the most points looked at.
SAMPLE_DENSITY = 10_000.0
MAX_POINTS = 100_000


class _ElementSurfaces(NamedTuple):
    """The elements' faces that do not face down, sampled once for every pose compared."""

    box: np.ndarray
    samples: np.ndarray
    element_of_sample: np.ndarray
    samples_per_element: np.ndarray

    @classmethod
    def of(cls, elements: Sequence[PlannedElement]) -> "_ElementSurfaces":
        meshes = [(element.vertices, faces_not_facing_down(element.vertices, element.faces)) for element in elements]
        samples, element_of_sample = sample_meshes(meshes, SAMPLE_DENSITY)
        return cls(plan_bbox(elements), samples, element_of_sample,
                   np.bincount(element_of_sample, minlength=len(elements)))


def covered_elements(points: np.ndarray, elements: Sequence[PlannedElement]) -> frozenset[int]:
    """Indices into ``elements`` of those whose surface the aligned cloud covers.

    Faces turned down are left out: an SfM cloud's ground lies on the bottom face of every
    element of the lowest course, built or not.

    Parameters
    ----------
    points : (n, 3) float64
        As-built cloud in the BIM frame; of those in the plan's box, a random :data:`MAX_POINTS`
        are used (a photographed site reaches far beyond the plan).
    elements : sequence of PlannedElement
    """
    return _covered(points, _ElementSurfaces.of(elements))


def _covered(points: np.ndarray, surfaces: _ElementSurfaces) -> frozenset[int]:
    """:func:`covered_elements` against surfaces sampled already."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    low, high = surfaces.box[0] - COVER_RADIUS, surfaces.box[1] + COVER_RADIUS
    points = points[in_box(points, low, high)]
    points = fixed_sample(points, MAX_POINTS)
    if len(surfaces.samples) == 0 or len(points) == 0:
        return frozenset()
    distance, _ = cKDTree(points).query(surfaces.samples, distance_upper_bound=COVER_RADIUS, workers=QUERY_WORKERS)
    covered = np.bincount(surfaces.element_of_sample[np.isfinite(distance)],
                          minlength=len(surfaces.samples_per_element))
    enough = covered >= MIN_COVERED_SHARE * np.maximum(surfaces.samples_per_element, 1)
    return frozenset(np.flatnonzero(enough).tolist())


def plan_order_disorder(points: np.ndarray, elements: Sequence[PlannedElement],
                        poses: Sequence[Similarity]) -> list[int]:
    """For each of ``poses``, how far the elements it lays the ``(n, 3)`` cloud (in its own frame) on
    are from a built prefix of the plan: over every last built step j, the fewest elements of steps
    up to j left uncovered plus elements after j covered (:func:`covered_elements`).

    A plan is built in order, so the true pose covers the first steps (0 here); a pose that lays the
    cloud onto unbuilt parts covers later steps without the earlier ones. On the four photos of
    cmu_corner built through step 3, a pose at twice the scale laid the row of steps 1-3 over both
    courses of the other arm, steps 4-7 (3 here), and outscored the true pose (0.0254 against 0.0246).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    surfaces = _ElementSurfaces.of(elements)
    steps = np.array([element.step for element in elements])
    last_steps = np.concatenate([[min(steps, default=1) - 1], np.unique(steps)])
    disorder = []
    for pose in poses:
        covered = np.zeros(len(elements), dtype=bool)
        covered[list(_covered(pose.apply(points), surfaces))] = True
        disorder.append(int(min(np.sum(~covered & (steps <= last)) + np.sum(covered & (steps > last))
                                for last in last_steps)))
    return disorder


def symmetric_poses(points: np.ndarray, elements: Sequence[PlannedElement], chosen: Similarity,
                    candidates: Sequence[Similarity]) -> tuple[Similarity, ...]:
    """The ``candidates`` that turn the cloud from ``chosen`` by more than
    :data:`~workface.core.registration.automatic.DISTINCT_ANGLE_DEG`, at its scale (:data:`MAX_SCALE_RATIO`),
    yet lay it on the same elements (:data:`MIN_SAME_ELEMENTS`).

    Parameters
    ----------
    points : (n, 3) float64
        As-built cloud in its own frame (the poses map it into the BIM frame).
    elements : sequence of PlannedElement
    chosen : Similarity
    candidates : sequence of Similarity
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    surfaces = _ElementSurfaces.of(elements)
    covered = _covered(chosen.apply(points), surfaces)
    if not covered:
        return ()
    turns = []
    for candidate in candidates:
        relative = candidate @ chosen.inverse()
        turned = relative.rotation_angle_deg() > DISTINCT_ANGLE_DEG
        if not turned or abs(np.log(relative.scale)) > np.log(MAX_SCALE_RATIO):
            continue
        other = _covered(candidate.apply(points), surfaces)
        if len(covered & other) >= MIN_SAME_ELEMENTS * len(covered | other):
            turns.append(candidate)
    return tuple(turns)

