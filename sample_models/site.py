"""The ``site`` sample: many foundations and free-standing walls, for scale benchmarks.

Structures stand on a square grid of 2.6 m slots. Each slot holds either a copy of the
``foundation`` sample (447 units, 57 steps) or a straight brick or CMU wall in running bond
with half units at its ends (one step per course), chosen and sized by a random generator
seeded with ``seed``. The last structure is cut short (a partial course is still buildable,
since it starts at the wall's end) so that the site has exactly the requested number of units.
Structures are built one after another, so the plan is linear and every unit rests on the
ground or on units of earlier steps.
"""

import math
from dataclasses import replace

import numpy as np

from workface.errors import WorkfaceError
from workface.sample_models.bond import UnitPlacement, check_bond, straight_wall
from workface.sample_models.foundation import ELEMENT_COUNT as FOUNDATION_UNITS
from workface.sample_models.foundation import foundation_units
from workface.sample_models.units import BRICK, CMU, HALF_BRICK, HALF_CMU

SLOT_PITCH = 2.6
MAX_ELEMENTS = 1_000_000
# (full, half, modules range, courses range): walls at most 2.03 m long, so they fit a slot.
WALL_KINDS = ((BRICK, HALF_BRICK, (5, 10), (8, 16)), (CMU, HALF_CMU, (3, 5), (3, 6)))
MEAN_STRUCTURE_UNITS = 250


def site_units(elements: int, seed: int = 0, bond: str = "running") -> list[UnitPlacement]:
    """``elements`` units of several structures in plan order, steps 1..K; ground at z = 0."""
    if not 1 <= elements <= MAX_ELEMENTS:
        raise WorkfaceError(f"--elements must be between 1 and {MAX_ELEMENTS}, not {elements}")
    check_bond(bond)
    rng = np.random.default_rng(seed)
    columns = max(1, math.ceil(math.sqrt(elements / MEAN_STRUCTURE_UNITS)))
    placements: list[UnitPlacement] = []
    slot = 0
    while len(placements) < elements:
        remaining = elements - len(placements)
        origin = (SLOT_PITCH * (slot % columns), SLOT_PITCH * (slot // columns))
        group = f"S{slot + 1:03d}-"
        first_step = placements[-1].step + 1 if placements else 1
        if remaining >= FOUNDATION_UNITS and rng.random() < 0.5:
            placements += foundation_units(origin, first_step, bond, group)
        else:
            placements += _wall(rng, origin, first_step, bond, group)[:remaining]
        slot += 1
    return placements


def _wall(rng: np.random.Generator, origin: tuple[float, float], first_step: int, bond: str,
          group: str) -> list[UnitPlacement]:
    """A random straight wall at ``origin``, one step per course."""
    kind = WALL_KINDS[int(rng.integers(len(WALL_KINDS)))]
    full, half, (low_modules, high_modules), (low_courses, high_courses) = kind
    modules = int(rng.integers(low_modules, high_modules + 1))
    courses = int(rng.integers(low_courses, high_courses + 1))
    axis = "x" if rng.random() < 0.5 else "y"
    wall = straight_wall(full, half, origin, axis, modules, courses, bond, face=1, group=group)
    return [replace(unit, step=first_step + course_index)
            for course_index, course in enumerate(wall) for unit in course]
