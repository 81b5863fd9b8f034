"""The ``foundation`` sample: the small foundation of the paper's simulation, 447 units in 57 steps.

A square ring of CMU courses, 4 x 4 CMU modules (1.63 m outside), carries a single-wythe brick
ring flush with its outer face. The plan follows the wall faces and courses:

- steps 1-3: one CMU course each (14 CMUs: 4 + 3 + 4 + 3);
- steps 4-55: thirteen brick courses, one step per wall face (8 bricks on the faces that run
  through the corners in that course, 7 on those that abut them);
- steps 56-57: the first two faces of a fourteenth brick course.

So the brick steps deliver 7 or 8 bricks, and steps 19 and 23 (the same face, one course
apart, the pair the paper's occluded simulation confused) differ by one brick.
"""

from dataclasses import replace

from workface.sample_models.bond import UnitPlacement, course_height, ring_course
from workface.sample_models.units import BRICK, CMU

RING_MODULES = 4
CMU_COURSES = 3
FULL_BRICK_COURSES = 13
LAST_COURSE_FACES = (1, 2)
ELEMENT_COUNT = 447
STEP_COUNT = 57


def foundation_units(
    origin: tuple[float, float] = (0.0, 0.0), first_step: int = 1, bond: str = "running", group: str = ""
) -> list[UnitPlacement]:
    """The foundation's units in plan order, with steps from ``first_step``; ground at z = 0."""
    x0, y0 = origin
    placements: list[UnitPlacement] = []
    step = first_step
    for course_index in range(CMU_COURSES):
        faces = ring_course(CMU, (x0, y0, course_index * course_height(CMU)), RING_MODULES, RING_MODULES,
                            course_index, course_index + 1, bond, group)
        placements += [replace(unit, step=step) for face in sorted(faces) for unit in faces[face]]
        step += 1
    brick_base = CMU_COURSES * course_height(CMU)
    brick_modules = RING_MODULES * round(CMU.nominal_length / BRICK.nominal_length)
    for course_index in range(FULL_BRICK_COURSES + 1):
        faces = ring_course(
            BRICK,
            (x0, y0, brick_base + course_index * course_height(BRICK)),
            brick_modules,
            brick_modules,
            course_index,
            CMU_COURSES + course_index + 1,
            bond,
            group,
        )
        face_numbers = sorted(faces) if course_index < FULL_BRICK_COURSES else LAST_COURSE_FACES
        for face in face_numbers:
            placements += [replace(unit, step=step) for unit in faces[face]]
            step += 1
    return placements
