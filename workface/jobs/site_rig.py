"""The camera rig that photographs an IFC model for ``workface simulate``: a preset aimed at the work face."""

import numpy as np

from workface.core.cameras.rigs import Rig, rig_preset, workface_bbox


def preset_rig(elements, name: str, built_through: int) -> Rig:
    """The rig preset ``name`` (:func:`~workface.core.cameras.rigs.rig_preset`) computed from the model's
    bounds, aimed at the work face of the model built through step ``built_through``
    (:func:`~workface.core.cameras.rigs.workface_bbox`).

    ``elements``: the model's ``ifc_tools.elements.ElementSet``; only elements with geometry place the
    work face, untagged ones never.
    """
    shaped = [e for e in elements if e.has_geometry]
    boxes = np.array([e.bbox for e in shaped]).reshape(-1, 2, 3)
    steps = np.array([-1 if e.step is None else e.step for e in shaped])
    return rig_preset(name, elements.bbox, workface_bbox(boxes, steps, built_through))
