"""Registration to the plan as built through each step: hypotheses for a site where little is built yet.

Registered to the whole plan, a cloud of a few placed elements has many places to go: the
plan's other parts, which are not built, fit the few blocks as well as their own place does, and
the site's clutter (a loaded pallet is a block too) fits the unbuilt parts better. Registered to
the plan built through the right step, the placed elements have only their own place. So the
cloud is registered to the surface of each built prefix of the plan, and every pose found is a
hypothesis; which prefix is right, and which pose, the plan order decides afterwards
(:func:`workface.core.registration.plan_order.choose_by_plan_order`).
"""

from collections.abc import Sequence

import numpy as np

from workface.core.planned import PlannedElement, merged_surface
from workface.core.progress import ProgressCallback, report, subrange
from workface.core.registration.alignment import surface_samples
from workface.core.registration.automatic import align_automatically
from workface.core.transforms import Similarity
from workface.errors import WorkfaceError

#: At most this many prefixes are registered, spread over the plan's steps: each is a full
#: registration (about 9 s for a tripod set of cmu_corner here).
MAX_PREFIXES = 12


def prefix_steps(steps: Sequence[int], count: int = MAX_PREFIXES) -> list[int]:
    """The last steps of the prefixes to register: up to ``count`` of the plan's ``steps``, spread
    evenly, the first always included, the last (the whole plan) never."""
    steps = sorted(set(steps))[:-1]
    if len(steps) <= count:
        return steps
    return [steps[i] for i in np.unique(np.linspace(0, len(steps) - 1, count).round().astype(int))]


def register_to_prefixes(points: np.ndarray, elements: Sequence[PlannedElement], voxel_size: float,
                         estimate_scale: bool = True, camera_centres: np.ndarray | None = None,
                         max_distance: float = 0.05,
                         progress: ProgressCallback | None = None) -> tuple[Similarity, ...]:
    """Poses of ``points`` registered to the plan built through each of :func:`prefix_steps`.

    Each prefix's registration is :func:`~workface.core.registration.automatic.align_automatically` on the
    surface of the elements of steps up to it, with the whole plan's ``voxel_size`` so that every
    prefix is searched at one scale, and the scale of an SfM cloud guessed from the whole plan's
    spread (a lone block's is a fifteenth of the site the photos take in); its best pose and its
    alternatives are all returned, the best not restarted (the plan order chooses among them; the
    whole plan's registration restarts its own). A prefix whose registration fails (too few points
    near it) adds nothing.

    Parameters
    ----------
    points : (n, 3) float64
        As-built cloud in its own frame.
    elements : sequence of PlannedElement
    voxel_size : float
        Feature scale of the registration to the whole plan, BIM units.
    estimate_scale, camera_centres, max_distance
        As for :func:`~workface.core.registration.automatic.align_automatically`.
    """
    last_steps = prefix_steps([element.step for element in elements])
    whole_plan = surface_samples(*merged_surface([element for element in elements if len(element.faces)]))
    poses = []
    for number, last in enumerate(last_steps):
        report(progress, number / len(last_steps), f"alignment: plan built through step {last} "
                                                  f"({number + 1} of {len(last_steps)})")
        built = [element for element in elements if element.step <= last and len(element.faces)]
        if not built:
            continue
        try:
            result = align_automatically(points, *merged_surface(built), estimate_scale=estimate_scale,
                                         voxel_size=voxel_size, max_distance=max_distance,
                                         camera_centres=camera_centres, restarts=0,
                                         scale_reference=whole_plan if estimate_scale else None,
                                         progress=subrange(progress, number / len(last_steps),
                                                           (number + 1) / len(last_steps)))
        except WorkfaceError:
            continue
        poses += [result.bim_from_cloud, *result.alternatives]
    report(progress, 1.0, f"alignment: {len(poses)} poses from {len(last_steps)} built prefixes")
    return tuple(poses)
