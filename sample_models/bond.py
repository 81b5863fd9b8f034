"""Masonry bond layouts: where each unit of a course goes, with 3/8 in joints.

Two layouts cover the sample models:

- a straight wall with free ends: in running bond every other course starts and ends with a
  half unit, so that head joints sit over the middle of the units below;
- a closed rectangular ring of four wall faces: at each corner one face runs through and the
  other abuts it, alternating per course in running bond. The abutting face starts half a unit
  in, which staggers the joints without half units (the unit's nominal length is twice its
  nominal width, true of both the brick and the CMU).

Openings are cut out of a face's course afterwards (:func:`cut_opening`): units in the way go, and
a unit an edge crosses in the middle becomes a half unit, closing the jamb as a mason does.
``"stack"`` bond stacks every course like the first one (joints aligned vertically).
Placements carry no plan step; the models assign steps with ``dataclasses.replace``.
"""

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from workface.errors import WorkfaceError
from workface.sample_models.units import UnitSpec

BONDS = ("running", "stack")
UNIT_LABELS = {"brick": "Brick", "cmu": "CMU"}


@dataclass(frozen=True)
class UnitPlacement:
    """One unit in the world.

    Attributes
    ----------
    unit
        What is placed.
    min_corner
        (3,) float world position of the unit's minimum corner (metres).
    axis
        ``"x"`` if the unit's length runs along world x, ``"y"`` if along world y.
    face, course, index
        Wall face, course (1 = lowest) and 1-based position in that face's course.
    group
        Prefix that keeps names unique when one model holds several structures (``""`` for one).
    step
        Plan step, 0 until the model assigns one.
    """

    unit: UnitSpec
    min_corner: tuple[float, float, float]
    axis: str
    face: int
    course: int
    index: int
    group: str = ""
    step: int = 0

    @property
    def name(self) -> str:
        """Readable element name, e.g. ``Brick F2-C5-03`` (face 2, course 5, unit 3)."""
        return f"{UNIT_LABELS[self.unit.material]} {self.group}F{self.face}-C{self.course}-{self.index:02d}"

    @property
    def world_from_unit(self) -> np.ndarray:
        """(4, 4) float64 transform from the unit frame (origin at its minimum corner) to the world."""
        matrix = np.eye(4)
        x, y, z = self.min_corner
        if self.axis == "x":
            matrix[:3, 3] = (x, y, z)
        else:
            # A quarter turn about z maps the unit's width (+y) onto world -x, so shift by the width.
            matrix[:3, :3] = ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
            matrix[:3, 3] = (x + self.unit.size[1], y, z)
        return matrix

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64 world bounding box (min, max)."""
        length, width, height = self.unit.size
        extent = (length, width, height) if self.axis == "x" else (width, length, height)
        low = np.asarray(self.min_corner, dtype=np.float64)
        return np.stack([low, low + extent])


def check_bond(bond: str) -> None:
    """Raise WorkfaceError unless ``bond`` is one of ``BONDS``."""
    if bond not in BONDS:
        raise WorkfaceError(f"unknown bond {bond!r} (choose from {', '.join(BONDS)})")


def course_height(unit: UnitSpec) -> float:
    """Vertical distance between consecutive courses: the unit height plus one bed joint."""
    return unit.size[2] + unit.joint


def lay_run(
    units: Sequence[UnitSpec],
    start: tuple[float, float, float],
    axis: str,
    face: int,
    course: int,
    group: str = "",
) -> list[UnitPlacement]:
    """Units laid end to end from ``start`` (minimum corner of the first) along ``axis`` with head joints."""
    placements = []
    position = np.asarray(start, dtype=np.float64)
    direction = np.array([1.0, 0.0, 0.0]) if axis == "x" else np.array([0.0, 1.0, 0.0])
    for index, unit in enumerate(units, start=1):
        placements.append(UnitPlacement(unit, tuple(float(c) for c in position), axis, face, course, index, group))
        position = position + direction * unit.nominal_length
    return placements


def straight_course_units(full: UnitSpec, half: UnitSpec, modules: int, course_index: int, bond: str) -> list[UnitSpec]:
    """The units of one course of a free-ended wall ``modules`` full units long (course_index 0 = lowest)."""
    check_bond(bond)
    if bond == "running" and course_index % 2 == 1:
        return [half] + [full] * (modules - 1) + [half]
    return [full] * modules


def straight_wall(
    full: UnitSpec,
    half: UnitSpec,
    start: tuple[float, float],
    axis: str,
    modules: int,
    courses: int,
    bond: str = "running",
    face: int = 1,
    group: str = "",
) -> list[list[UnitPlacement]]:
    """A free-ended wall standing on z = 0; returns one list of placements per course, lowest first."""
    rise = course_height(full)
    return [
        lay_run(
            straight_course_units(full, half, modules, course_index, bond),
            (start[0], start[1], course_index * rise),
            axis,
            face,
            course_index + 1,
            group,
        )
        for course_index in range(courses)
    ]


def ring_course(
    full: UnitSpec,
    origin: tuple[float, float, float],
    modules_x: int,
    modules_y: int,
    course_index: int,
    course: int,
    bond: str = "running",
    group: str = "",
) -> dict[int, list[UnitPlacement]]:
    """One course of a closed rectangular ring of four faces; returns face -> placements.

    Parameters
    ----------
    full
        The unit; its nominal length must be twice its nominal width.
    origin
        (3,) outer minimum corner of the ring and bottom of this course.
    modules_x, modules_y
        Outer size in nominal unit lengths along x and y.
    course_index
        Position in the ring's own courses (0 = lowest), which decides which faces run through.
    course
        Course number used in the names.

    Faces are 1 south (y min), 2 east (x max), 3 north (y max), 4 west (x min); units are
    numbered in increasing x or y.
    """
    check_bond(bond)
    length = full.nominal_length
    thickness = full.size[1] + full.joint
    if not np.isclose(length, 2 * thickness):
        raise WorkfaceError(f"{full.key}: a ring bond needs units twice as long as wide (nominal)")
    x0, y0, z = origin
    far_x = x0 + modules_x * length - full.joint - full.size[1]
    far_y = y0 + modules_y * length - full.joint - full.size[1]
    x_faces_run_through = bond == "stack" or course_index % 2 == 0
    if x_faces_run_through:
        x_start, x_count = x0, modules_x
        y_start, y_count = y0 + thickness, modules_y - 1
    else:
        x_start, x_count = x0 + thickness, modules_x - 1
        y_start, y_count = y0, modules_y
    return {
        1: lay_run([full] * x_count, (x_start, y0, z), "x", 1, course, group),
        2: lay_run([full] * y_count, (far_x, y_start, z), "y", 2, course, group),
        3: lay_run([full] * x_count, (x_start, far_y, z), "x", 3, course, group),
        4: lay_run([full] * y_count, (x0, y_start, z), "y", 4, course, group),
    }


def along(placement: UnitPlacement) -> float:
    """Position of the unit's minimum corner along the direction its length runs."""
    return placement.min_corner[0 if placement.axis == "x" else 1]


def cut_opening(course: Sequence[UnitPlacement], start: float, end: float, half: UnitSpec) -> list[UnitPlacement]:
    """One face's course with the masonry between ``start`` and ``end`` (along its axis) taken out.

    ``start`` and ``end`` are module lines: a unit occupies its nominal length (the unit and the head
    joint after it) from its minimum corner. Units wholly inside are removed; a unit that an edge
    crosses in its middle is replaced by ``half`` on the side of the wall that stays, which is how a
    mason closes the jambs of a door or window in running bond. Units keep their order and are
    numbered again from 1.

    Raises
    ------
    WorkfaceError
        If an edge crosses a unit anywhere but in its middle, or one unit spans the whole cut.
    """
    tolerance = 1e-6
    kept = []
    for placement in course:
        low = along(placement)
        high = low + placement.unit.nominal_length
        if high <= start + tolerance or low >= end - tolerance:
            kept.append(placement)
            continue
        if low >= start - tolerance and high <= end + tolerance:
            continue
        crosses_start = low < start - tolerance
        edge = start if crosses_start else end
        if crosses_start and high > end + tolerance or abs(edge - (low + high) / 2) > tolerance:
            raise WorkfaceError(f"an opening from {start:.4f} to {end:.4f} m does not end at the middle of "
                                f"{placement.name}")
        shift = 0.0 if crosses_start else (high - low) / 2
        kept.append(_shifted(placement, half, shift))
    return [replace(placement, index=index) for index, placement in enumerate(kept, start=1)]


def _shifted(placement: UnitPlacement, unit: UnitSpec, shift: float) -> UnitPlacement:
    """``unit`` in place of ``placement``'s unit, its minimum corner moved ``shift`` along the axis."""
    x, y, z = placement.min_corner
    corner = (x + shift, y, z) if placement.axis == "x" else (x, y + shift, z)
    return replace(placement, unit=unit, min_corner=corner)
