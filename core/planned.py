"""The as-planned elements that progress detection works on: meshes with ids, steps and materials.

A :class:`PlannedElement` is the plain-array form of one construction element of the plan
(paper §3.1): a uniquely identified triangle mesh in world coordinates, the material it is
made of, and the step of the linear plan at which it is placed. ``workface.jobs`` builds them
from the IFC model; ``workface.core`` never sees IFC.
"""

from dataclasses import dataclass

import numpy as np

from workface.errors import WorkfaceError


@dataclass(frozen=True, eq=False)
class PlannedElement:
    """One element of the linear plan.

    Attributes
    ----------
    id : str
        Unique id (the IFC GlobalId).
    name : str
        Human-readable name.
    material : str
        Material label, used to group deliveries.
    step : int
        Plan step (1-based) at which the element is placed.
    vertices : (n, 3) float64
        Mesh vertices in world coordinates (metres).
    faces : (m, 3) int64
        Triangles as indices into ``vertices``.
    location : str
        Storey or zone of the workface, ``""`` when unknown.
    """

    id: str
    name: str
    material: str
    step: int
    vertices: np.ndarray
    faces: np.ndarray
    location: str = ""

    def __post_init__(self):
        vertices = np.asarray(self.vertices, dtype=np.float64).reshape(-1, 3)
        faces = np.asarray(self.faces, dtype=np.int64).reshape(-1, 3)
        if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
            raise WorkfaceError(f"element {self.id}: face indices out of range of its {len(vertices)} vertices")
        if not np.all(np.isfinite(vertices)):
            raise WorkfaceError(f"element {self.id}: vertices contain NaN or inf")
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "step", int(self.step))

    @property
    def centroid(self) -> np.ndarray:
        """(3,) float64 centre of the vertices' bounding box; the workface point for delivery."""
        if len(self.vertices) == 0:
            return np.full(3, np.nan)
        return 0.5 * (self.vertices.min(axis=0) + self.vertices.max(axis=0))

    @property
    def bbox(self) -> np.ndarray:
        """(2, 3) float64 (min, max) corners of the vertices' bounding box."""
        if len(self.vertices) == 0:
            return np.full((2, 3), np.nan)
        return np.vstack([self.vertices.min(axis=0), self.vertices.max(axis=0)])


def plan_bbox(elements) -> np.ndarray:
    """(2, 3) float64 (min, max) corners of the bounding box of all ``PlannedElement`` meshes."""
    boxes = np.array([element.bbox for element in elements if len(element.vertices)]).reshape(-1, 2, 3)
    return np.vstack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])


def merged_surface(elements) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(v, 3) float64`` and faces ``(m, 3) int64`` of the elements' meshes as one surface."""
    meshes = [(element.vertices, element.faces) for element in elements]
    offsets = np.cumsum([0] + [len(vertices) for vertices, _ in meshes])[:-1]
    return (np.concatenate([vertices for vertices, _ in meshes]).reshape(-1, 3),
            np.concatenate([faces + offset for (_, faces), offset in zip(meshes, offsets)]).reshape(-1, 3))
