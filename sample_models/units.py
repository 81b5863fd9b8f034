"""Masonry units: a standard modular brick and a two-core concrete masonry unit, modelled in cadquery.

Sizes are the actual (not nominal) US dimensions. A 3/8 in mortar joint added to a unit's
length, width or height gives its nominal module (8 x 4 x 2-5/8 in brick, 16 x 8 x 8 in CMU),
which is what the bond layouts step by.

Each unit's frame has its origin at the unit's minimum corner, x along its length, y across
its width (the wall thickness) and z up. The CMU keeps its hollow cores as through-holes
between the face shells and webs: their inner faces are surfaces no camera ever sees, which
the progress detection's voxel labelling has to cope with.
"""

import functools
from dataclasses import dataclass

import numpy as np

INCH = 0.0254
MORTAR_JOINT = 3 / 8 * INCH

CMU_FACE_SHELL = 1.25 * INCH
CMU_WEB = 1.0 * INCH


@dataclass(frozen=True)
class UnitSpec:
    """One kind of masonry unit.

    Attributes
    ----------
    key
        Short identifier of the unit kind (``"brick"``, ``"cmu-half"``...).
    material
        ``"brick"`` or ``"cmu"``, the key of ``sample_models.ifc_writer.MATERIALS``.
    type_name
        The name of its IFC element type.
    size
        (3,) actual length, width, height in metres.
    cores
        Hollow cores as ``(x0, y0, x1, y1)`` rectangles in the unit frame, running the full height.
    joint
        Width in metres of the open joint left at each head and bed: the 3/8 in mortar joint the
        sample models leave empty, or 0 for units that stand for brick and struck-flush mortar
        together.
    """

    key: str
    material: str
    type_name: str
    size: tuple[float, float, float]
    cores: tuple[tuple[float, float, float, float], ...] = ()
    joint: float = MORTAR_JOINT

    @property
    def nominal_length(self) -> float:
        """Length plus one head joint: the distance between consecutive units in a course."""
        return self.size[0] + self.joint

    @property
    def analytic_volume(self) -> float:
        """Solid volume in m^3: the bounding box minus the cores."""
        length, width, height = self.size
        cores = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in self.cores)
        return (length * width - cores) * height


def _cmu_cores(length: float, width: float, count: int) -> tuple[tuple[float, float, float, float], ...]:
    """``count`` equal cores separated by webs, inside face shells on both long sides."""
    core_length = (length - (count + 1) * CMU_WEB) / count
    y0, y1 = CMU_FACE_SHELL, width - CMU_FACE_SHELL
    return tuple(
        (CMU_WEB + i * (core_length + CMU_WEB), y0, CMU_WEB + i * (core_length + CMU_WEB) + core_length, y1)
        for i in range(count)
    )


BRICK = UnitSpec("brick", "brick", "Modular brick 7-5/8 x 3-5/8 x 2-1/4 in",
                 (7.625 * INCH, 3.625 * INCH, 2.25 * INCH))
HALF_BRICK = UnitSpec("brick-half", "brick", "Half brick 3-5/8 x 3-5/8 x 2-1/4 in",
                      (3.625 * INCH, 3.625 * INCH, 2.25 * INCH))
CMU = UnitSpec("cmu", "cmu", "CMU 15-5/8 x 7-5/8 x 7-5/8 in, two cores", (15.625 * INCH, 7.625 * INCH, 7.625 * INCH),
               _cmu_cores(15.625 * INCH, 7.625 * INCH, 2))
HALF_CMU = UnitSpec("cmu-half", "cmu", "Half CMU 7-5/8 x 7-5/8 x 7-5/8 in, one core",
                    (7.625 * INCH, 7.625 * INCH, 7.625 * INCH), _cmu_cores(7.625 * INCH, 7.625 * INCH, 1))

UNITS = {unit.key: unit for unit in (BRICK, HALF_BRICK, CMU, HALF_CMU)}


def unit_solid(unit: UnitSpec):
    """The unit as a cadquery solid in its own frame (box minus through-cores)."""
    import cadquery as cq

    length, width, height = unit.size
    body = cq.Workplane("XY").box(length, width, height, centered=False)
    for x0, y0, x1, y1 in unit.cores:
        core = cq.Workplane("XY").box(x1 - x0, y1 - y0, height, centered=False).translate((x0, y0, 0.0))
        body = body.cut(core)
    return body.val()


@functools.lru_cache(maxsize=None)
def unit_mesh(unit: UnitSpec) -> tuple[np.ndarray, np.ndarray]:
    """The unit tessellated by cadquery as one closed triangle mesh in the unit frame.

    Returns
    -------
    vertices
        (n, 3) float64 metres; cadquery's per-face vertex copies are merged so that the mesh is
        watertight.
    faces
        (m, 3) int64 vertex indices, counter-clockwise seen from outside.
    """
    points, triangles = unit_solid(unit).tessellate(1e-4, 0.1)
    raw = np.array([point.toTuple() for point in points], dtype=np.float64)
    # All faces are planar rectangles, so tessellation lands exactly on the corners; rounding to
    # 0.1 micrometre only removes floating-point noise between faces that share a corner.
    rounded = np.round(raw, 7)
    vertices, inverse = np.unique(rounded, axis=0, return_inverse=True)
    faces = inverse.reshape(-1)[np.asarray(triangles, dtype=np.int64)]
    distinct = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[distinct].astype(np.int64)
    vertices.setflags(write=False)
    faces.setflags(write=False)
    return vertices, faces
