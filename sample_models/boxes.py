"""Cast and precast elements that are plain boxes: the slabs and lintels of the house sample."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BoxElement:
    """An axis-aligned box element.

    Attributes
    ----------
    name
        Element name, unique in the model (its GlobalId is derived from it).
    ifc_class, predefined_type
        e.g. ``IfcSlab`` / ``FLOOR``, ``IfcBeam`` / ``LINTEL``.
    material
        Key of ``sample_models.ifc_writer.CAST_MATERIALS``.
    low, high
        (3,) world minimum and maximum corners (metres).
    """

    name: str
    ifc_class: str
    predefined_type: str
    material: str
    low: tuple[float, float, float]
    high: tuple[float, float, float]

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64 world bounding box (min, max)."""
        return np.array([self.low, self.high], dtype=np.float64)

    @property
    def size(self) -> tuple[float, float, float]:
        """Extent along x, y and z (metres)."""
        return tuple(float(b - a) for a, b in zip(self.low, self.high))
