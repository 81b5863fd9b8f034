"""Scoring one reconstruction against the step it was rendered at, in the terms of Table 2.

The paper reports, per setting, the probability ``P_k`` of the elements placed during the
current state ``k`` (the last completed step), whether the detected step was mistaken, and how
many bricks and CMUs were not selected for delivery as a result.
"""

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from workface.core.detection.pipeline import ProgressBoard

#: Keywords that put a material name into one of the paper's two material columns.
MATERIAL_CLASS_KEYWORDS = {"brick": ("brick",), "cmu": ("cmu", "block", "concrete masonry")}


def material_class(material: str) -> str:
    """``brick``, ``cmu`` or ``other`` for a material name."""
    lowered = material.lower()
    for name, keywords in MATERIAL_CLASS_KEYWORDS.items():
        if any(keyword in lowered for keyword in keywords):
            return name
    return "other"


@dataclass
class CaseScore:
    """How one reconstruction compares with the truth.

    Attributes
    ----------
    expected_step : int
        The true ``current_step`` (last completed step + 1).
    detected_step : int or None
        The detected one; None when the case's reconstruction failed or the quality gate
        refused its registration, so that nothing was reported.
    current_p : list of float
        ``P_k`` of each element of the true last completed step ``k``, at step ``k``;
        an element that no camera sees counts as 0, as the paper's occluded row does.
    present_p, absent_p : list of float
        ``P`` of every visible element at its own step, for elements built and not built.
    not_selected : dict of str to int
        Per material class, how many units the detected delivery list differs by from the
        true one (missing or extra units).
    """

    expected_step: int
    detected_step: int | None
    current_p: list[float] = field(default_factory=list)
    present_p: list[float] = field(default_factory=list)
    absent_p: list[float] = field(default_factory=list)
    not_selected: dict[str, int] = field(default_factory=dict)

    @property
    def mistaken(self) -> bool:
        return self.detected_step != self.expected_step

    def to_dict(self) -> dict:
        return {"expected_step": self.expected_step, "detected_step": self.detected_step,
                "mistaken": self.mistaken, "current_p": self.current_p, "present_p": self.present_p,
                "absent_p": self.absent_p, "not_selected": self.not_selected}


def delivery_counts(element_ids: Sequence[str], element_steps: Sequence[int], materials: Mapping[str, str],
                    step: int) -> Counter:
    """Units per material class that a delivery for ``step`` lists."""
    return Counter(material_class(materials[element_id])
                   for element_id, element_step in zip(element_ids, element_steps) if element_step == step)


def score_case(board: ProgressBoard, materials: Mapping[str, str], built_through: int) -> CaseScore:
    """Score a detection run on a scene built through step ``built_through``.

    Parameters
    ----------
    board : ProgressBoard
    materials : mapping of element id to material name
    built_through : int
        The last step whose elements were placed in the rendered scene (0 for none).
    """
    diagonal = board.own_step_probability()
    built = board.element_steps <= built_through
    visible = ~np.isnan(diagonal)
    current = board.element_steps == built_through
    expected = built_through + 1
    truth = delivery_counts(board.element_ids, board.element_steps, materials, expected)
    detected = delivery_counts(board.element_ids, board.element_steps, materials, board.current_step)
    classes = sorted(set(truth) | set(detected) | {"brick", "cmu"})
    return CaseScore(
        expected_step=expected,
        detected_step=int(board.current_step),
        current_p=np.nan_to_num(diagonal[current], nan=0.0).tolist(),
        present_p=diagonal[built & visible].tolist(),
        absent_p=diagonal[~built & visible].tolist(),
        not_selected={name: abs(truth[name] - detected[name]) for name in classes},
    )


def camera_error(registered: Sequence, true: Sequence) -> float:
    """Median distance (m) between the registered cameras' centres and the true ones, matched by image name."""
    true_centres = {camera.image_name: camera.centre_world for camera in true}
    matched = [camera for camera in registered if camera.image_name in true_centres]
    return centre_error(np.array([camera.centre_world for camera in matched]),
                        np.array([true_centres[camera.image_name] for camera in matched]))


def centre_error(centres: np.ndarray, true_centres: np.ndarray) -> float:
    """Median distance (m) between ``(k, 3)`` camera centres and the true ``(k, 3)`` ones, row for row."""
    return float(np.median(np.linalg.norm(np.asarray(centres) - np.asarray(true_centres), axis=1)))


def score_failed(element_ids: Sequence[str], element_steps: Sequence[int], materials: Mapping[str, str],
                 built_through: int) -> CaseScore:
    """The score of a case whose reconstruction or registration failed: a mistaken step, nothing delivered."""
    truth = delivery_counts(element_ids, element_steps, materials, built_through + 1)
    return CaseScore(expected_step=built_through + 1, detected_step=None,
                     not_selected={name: truth[name] for name in sorted(set(truth) | {"brick", "cmu"})})
