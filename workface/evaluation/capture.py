"""Where the evaluation's cameras stand for a case: the capture protocol, not ground truth.

The paper's images "feature at least one element placed during the previous step and one space
where an element will go in the following step". A site robot knows the plan and where the
crew works, so the 4-camera group is aimed at the work face: the elements of the last placed
step and of the next one. The physical sets are tripod stations about 90° apart around the
model. Either way the rig is fixed before rendering, and detection sees only the photos.
"""

from collections.abc import Sequence

import numpy as np

from workface.core.cameras import rigs
from workface.core.cameras.camera import Camera
from workface.core.planned import PlannedElement
from workface.evaluation.grid import EvaluationCase

#: Horizontal distance (m) of the group from the work face, inside the paper's 1.5-3 m.
GROUP_DISTANCE = 2.5
#: Camera height above the top of the work face (m): the group looks slightly down on it.
GROUP_RISE = 0.6
#: Tripod stations: distance (m) and azimuths (degrees) of the 4 positions around the model.
TRIPOD_DISTANCE = 2.0
TRIPOD_AZIMUTHS = (225.0, 315.0, 45.0, 135.0)


def elements_bbox(elements: Sequence[PlannedElement]) -> np.ndarray:
    """``(2, 3) float64`` (min, max) corners of the elements' vertices."""
    vertices = np.concatenate([element.vertices for element in elements])
    return np.stack([vertices.min(axis=0), vertices.max(axis=0)])


def work_face(elements: Sequence[PlannedElement], built_through: int) -> list[PlannedElement]:
    """The elements of the last placed step and of the next step (the last step once complete)."""
    last = max(element.step for element in elements)
    steps = {built_through, min(built_through + 1, last)}
    return [element for element in elements if element.step in steps]


def case_cameras(case: EvaluationCase, elements: Sequence[PlannedElement]) -> list[Camera]:
    """The cameras (intrinsics of ``case.preset``) that photograph ``case``."""
    return case_rig(case, elements).cameras(case.preset)


def case_rig(case: EvaluationCase, elements: Sequence[PlannedElement]) -> rigs.Rig:
    """The rig that photographs ``case``: a tripod station of the stereo camera, a rig preset aimed at the
    work face, or a group at the work face."""
    model_bbox = elements_bbox(elements)
    centre = model_bbox.mean(axis=0)
    if case.rig in ("group4", "around8"):
        return rigs.rig_preset(case.rig, model_bbox, elements_bbox(work_face(elements, case.built_through)))
    if case.rig == "tripod12":
        azimuth = np.radians(TRIPOD_AZIMUTHS[case.position % len(TRIPOD_AZIMUTHS)])
        direction = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
        return rigs.tripod(centre, direction, distance=TRIPOD_DISTANCE,
                           base_height=model_bbox[1, 2] + 0.3, name=f"tripod12-{case.position}")
    focus = elements_bbox(work_face(elements, case.built_through))
    target = focus.mean(axis=0)
    direction = target - centre
    direction[2] = 0.0
    if np.linalg.norm(direction) < 1e-6:
        direction = rigs.rig_preset("group4", model_bbox).viewpoints[0].eye - centre
    return rigs.group(target, direction, distance=GROUP_DISTANCE, height=focus[1, 2] + GROUP_RISE,
                      name="workface-group4")
