"""The camera rig that photographs an IFC model for ``workface simulate``: a preset aimed at the work face."""

from collections.abc import Collection

import numpy as np

from workface.core.cameras.rigs import Rig, rig_preset, workface_bbox


def preset_rig(elements, name: str, built_ids: Collection[str]) -> Rig:
    """The rig preset ``name`` (:func:`~workface.core.cameras.rigs.rig_preset`) computed from the model's
    bounds, aimed at the work face of the model whose elements ``built_ids`` are built: the elements of the
    lowest plan step not wholly built (:func:`~workface.core.cameras.rigs.workface_bbox`), or of the last
    step when everything is built.

    ``elements``: the model's ``ifc_tools.elements.ElementSet``; only elements with geometry place the
    work face, untagged ones never.
    """
    shaped = [e for e in elements if e.has_geometry]
    boxes = np.array([e.bbox for e in shaped]).reshape(-1, 2, 3)
    steps = np.array([-1 if e.step is None else e.step for e in shaped])
    built = np.array([e.global_id in built_ids for e in shaped], dtype=bool)
    return rig_preset(name, elements.bbox, workface_bbox(boxes, steps, _step_before_workface(steps, built)))


def _step_before_workface(steps: np.ndarray, built: np.ndarray) -> int:
    """The step K whose next step K + 1 is the work face: one before the lowest step with an unbuilt element.

    ``steps``: ``(m,) int``, -1 for untagged elements; ``built``: ``(m,) bool``. For a plan built through
    step K whose step K + 1 has elements, that is K itself.
    """
    unbuilt = steps[(steps >= 0) & ~built]
    return int(unbuilt.min()) - 1 if len(unbuilt) else int(steps.max(initial=-1))
