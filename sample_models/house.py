"""The ``house`` sample: a two-storey masonry house, laid out as the work packages of three crews.

Every facade of both storeys has a CMU inner leaf and a brick outer leaf (veneer) with a 3/8 in
collar joint between them, left empty like the other joints. Each leaf is a closed ring bonded at
the corners (:func:`bond.ring_course`): the inner leaf 6 x 5 CMU modules (2.43 x 2.02 m outside), the
outer leaf 13 x 11 brick modules around it (2.63 x 2.23 m, the footprint). Upwards:

- the ground-floor slab under the whole footprint, as thick as a CMU, so masonry starts one CMU module up;
- twelve CMU courses per storey (2.44 m); the first-floor slab rests on the inner leaf alone (the veneer
  runs past its edge), and the roof slab covers the whole footprint on top of the inner leaf;
- the brick leaf keeps its own coursing (three brick courses rise 7-7/8 in, a CMU course 8 in): 76
  courses up to just under the roof slab.

Openings (:data:`OPENINGS`): the front door in the south facade and a window in every other facade
of the ground floor and in every facade of the first floor, each head at the top of CMU course
:data:`HEAD_COURSE`. Each opening has a precast lintel in each leaf, bearing one half module (8 in)
on each side: in the CMU course above the head, and in the three brick courses above the brick
opening (the brick courses whose middle lies within the CMU opening's height). Jambs cross the
units of alternate courses in the middle, which become half units (:func:`bond.cut_opening`).

The work packages are what the schedule (``house_schedule``) makes tasks of: each leaf of each
facade of each storey in two lifts (lift 1 up to the lintels, lift 2 from them to the top of the
storey), the lintels of each facade of each storey, and each slab. Units are named like
``Brick FF-F2-C12-07`` (first floor, facade 2, course 12 counted from the storey's first, unit 7).
"""

import math
from dataclasses import dataclass, field

from workface.sample_models.bond import UnitPlacement, check_bond, course_height, cut_opening, ring_course
from workface.sample_models.boxes import BoxElement
from workface.sample_models.units import BRICK, CMU, HALF_BRICK, HALF_CMU, MORTAR_JOINT, UnitSpec

STOREYS = ("Ground floor", "First floor")
STOREY_CODES = ("GF", "FF")
FACADES = {1: "south", 2: "east", 3: "north", 4: "west"}
LIFTS = (1, 2)
CMU_MODULES = (6, 5)
COURSES_PER_STOREY = 12
HEAD_COURSE = 10
SLAB_THICKNESS = CMU.size[2]
BRICK_LINTEL_COURSES = 3


@dataclass(frozen=True)
class Opening:
    """A door or window of one facade of one storey.

    ``start`` and ``width`` count CMU half modules (8 in) along the facade from the outer corner of
    the inner leaf; the opening spans CMU courses ``first_course`` to :data:`HEAD_COURSE` of its storey.
    """

    kind: str
    storey: int
    facade: int
    start: int
    width: int
    first_course: int


OPENINGS = (
    Opening("door", 0, 1, 4, 5, 1),
    Opening("window", 0, 2, 3, 4, 4),
    Opening("window", 0, 3, 3, 6, 4),
    Opening("window", 0, 4, 3, 4, 4),
    Opening("window", 1, 1, 3, 6, 4),
    Opening("window", 1, 2, 3, 4, 4),
    Opening("window", 1, 3, 3, 6, 4),
    Opening("window", 1, 4, 3, 4, 4),
)


@dataclass(frozen=True)
class Leaf:
    """One wythe of the walls: its units and the ring they form."""

    name: str
    full: UnitSpec
    half: UnitSpec
    origin: float
    modules: tuple[int, int]


INNER = Leaf("inner", CMU, HALF_CMU, BRICK.size[1] + MORTAR_JOINT, CMU_MODULES)
OUTER = Leaf("outer", BRICK, HALF_BRICK, 0.0, (2 * CMU_MODULES[0] + 1, 2 * CMU_MODULES[1] + 1))


@dataclass
class HouseLayout:
    """The house as work packages.

    Attributes
    ----------
    units
        (storey, leaf name, facade, lift) -> the units of that lift, in laying order.
    lintels
        (storey, facade) -> the lintels over that facade's openings, inner leaf first.
    slabs
        The ground-floor, first-floor and roof slabs.
    """

    units: dict[tuple[int, str, int, int], list[UnitPlacement]] = field(default_factory=dict)
    lintels: dict[tuple[int, int], list[BoxElement]] = field(default_factory=dict)
    slabs: list[BoxElement] = field(default_factory=list)

    def storey_units(self, storey: int) -> list[UnitPlacement]:
        """The units of one storey, package by package."""
        return [unit for key, units in self.units.items() if key[0] == storey for unit in units]

    def storey_boxes(self, storey: int) -> list[BoxElement]:
        """The slabs and lintels of one storey (the roof slab belongs to the first floor)."""
        slabs = self.slabs[:1] if storey == 0 else self.slabs[1:]
        return slabs + [box for key, boxes in self.lintels.items() if key[0] == storey for box in boxes]


def storey_base(storey: int) -> float:
    """Height of the bottom of the storey's first CMU course (metres)."""
    return (1 + storey * (COURSES_PER_STOREY + 1)) * course_height(CMU)


def storey_elevation(storey: int) -> float:
    """Height of the bottom of the storey's floor slab (metres)."""
    return storey_base(storey) - course_height(CMU)


WALL_TOP = storey_base(len(STOREYS) - 1) + COURSES_PER_STOREY * course_height(CMU) - MORTAR_JOINT


def house_layout(bond: str = "running") -> HouseLayout:
    """The house's units, lintels and slabs; ground at z = 0, the footprint's minimum corner at the origin."""
    check_bond(bond)
    layout = HouseLayout()
    for leaf, courses in ((INNER, _cmu_courses()), (OUTER, _brick_courses())):
        for course_index, (storey, course, z) in enumerate(courses):
            faces = ring_course(leaf.full, (leaf.origin, leaf.origin, z), *leaf.modules, course_index, course,
                                bond, f"{STOREY_CODES[storey]}-")
            lift = 1 if z + leaf.full.size[2] / 2 < _head(storey) else 2
            for facade, placements in faces.items():
                units = _with_openings(leaf, storey, facade, z, placements, layout)
                layout.units.setdefault((storey, leaf.name, facade, lift), []).extend(units)
    layout.units = dict(sorted(layout.units.items()))
    layout.lintels = dict(sorted(layout.lintels.items()))
    layout.slabs = _slabs()
    return layout


def _cmu_courses() -> list[tuple[int, int, float]]:
    """(storey, course in the storey, bottom height) of every CMU course."""
    return [(storey, course, storey_base(storey) + (course - 1) * course_height(CMU))
            for storey in range(len(STOREYS)) for course in range(1, COURSES_PER_STOREY + 1)]


def _brick_courses() -> list[tuple[int, int, float]]:
    """(storey, course in the storey, bottom height) of every brick course, up to the top of the inner leaf."""
    count = math.floor((WALL_TOP + MORTAR_JOINT - storey_base(0)) / course_height(BRICK) + 1e-9)
    courses = []
    first_of_storey = {}
    for index in range(count):
        z = storey_base(0) + index * course_height(BRICK)
        storey = sum(z >= storey_elevation(s) - 1e-9 for s in range(1, len(STOREYS)))
        first_of_storey.setdefault(storey, index)
        courses.append((storey, index - first_of_storey[storey] + 1, z))
    return courses


def _head(storey: int) -> float:
    """Height of the storey's opening heads: the bottom of its CMU lintel course."""
    return storey_base(storey) + HEAD_COURSE * course_height(CMU)


def _with_openings(leaf: Leaf, storey: int, facade: int, z: float, placements: list[UnitPlacement],
                   layout: HouseLayout) -> list[UnitPlacement]:
    """One facade's course of one leaf with its openings cut out; records the lintels that start in it."""
    middle = z + leaf.full.size[2] / 2
    lintel_bottom, lintel_top = _lintel_span(leaf, storey)
    openings = [opening for opening in OPENINGS if (opening.storey, opening.facade) == (storey, facade)]
    for number, opening in enumerate(openings, start=1):
        bottom = storey_base(storey) + (opening.first_course - 1) * course_height(CMU)
        if bottom <= middle < _head(storey):
            start, end = _module_line(opening.start), _module_line(opening.start + opening.width)
        elif lintel_bottom <= middle < lintel_top:
            start, end = _module_line(opening.start - 1), _module_line(opening.start + opening.width + 1)
            if z <= lintel_bottom:
                layout.lintels.setdefault((storey, facade), []).append(
                    _lintel(leaf, opening, number, placements[0], (start, end - MORTAR_JOINT),
                            (lintel_bottom, lintel_top - MORTAR_JOINT)))
        else:
            continue
        placements = cut_opening(placements, start, end, leaf.half)
    return placements


def _lintel_span(leaf: Leaf, storey: int) -> tuple[float, float]:
    """Bottom and top (with its bed joint) of the lintels of one leaf and storey."""
    if leaf is INNER:
        return _head(storey), _head(storey) + course_height(CMU)
    first = math.ceil((_head(storey) - storey_base(0) - BRICK.size[2] / 2) / course_height(BRICK) - 1e-9)
    bottom = storey_base(0) + first * course_height(BRICK)
    return bottom, bottom + BRICK_LINTEL_COURSES * course_height(BRICK)


def _module_line(half_modules: int) -> float:
    """Position along a facade of a CMU half-module line, counted from the inner leaf's outer corner."""
    return INNER.origin + half_modules * CMU.nominal_length / 2


def _lintel(leaf: Leaf, opening: Opening, number: int, beside: UnitPlacement, span: tuple[float, float],
            heights: tuple[float, float]) -> BoxElement:
    """The precast lintel of one leaf over ``span`` along the facade, as deep as the unit ``beside`` it.

    Named like ``Window lintel FF-F2-1 outer`` (first floor, facade 2, its first opening, outer leaf).
    """
    across = beside.bounds[:, 1] if beside.axis == "x" else beside.bounds[:, 0]
    (x0, x1), (y0, y1) = (span, across) if beside.axis == "x" else (across, span)
    name = f"{opening.kind.capitalize()} lintel {STOREY_CODES[opening.storey]}-F{opening.facade}-{number} {leaf.name}"
    return BoxElement(name, "IfcBeam", "LINTEL", "precast", (x0, y0, heights[0]), (x1, y1, heights[1]))


def _slabs() -> list[BoxElement]:
    """Ground-floor slab and roof slab over the whole footprint, first-floor slab on the inner leaf."""
    outer = [modules * OUTER.full.nominal_length - MORTAR_JOINT for modules in OUTER.modules]
    inner = [INNER.origin + modules * INNER.full.nominal_length - MORTAR_JOINT for modules in INNER.modules]
    first, roof = storey_elevation(1), WALL_TOP + MORTAR_JOINT
    return [
        BoxElement("Ground-floor slab", "IfcSlab", "BASESLAB", "concrete", (0.0, 0.0, 0.0), (*outer, SLAB_THICKNESS)),
        BoxElement("First-floor slab", "IfcSlab", "FLOOR", "concrete", (INNER.origin, INNER.origin, first),
                   (*inner, first + SLAB_THICKNESS)),
        BoxElement("Roof slab", "IfcSlab", "ROOF", "concrete", (0.0, 0.0, roof), (*outer, roof + SLAB_THICKNESS)),
    ]
