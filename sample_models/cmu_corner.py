"""The ``cmu_corner`` sample: the paper's physical experiment, 10 CMUs in a corner, one per step.

Two courses of an L-shaped corner lead. In the first course face 1 (along x) runs through the
corner with three CMUs and face 2 (along y) abuts it with two; in running bond the second
course swaps the faces, so every head joint sits over the middle of a unit below and the free
ends rack back half a unit, as a mason builds a lead (stack bond repeats the first course).
Each course is laid from the corner outwards.
"""

from dataclasses import replace

from workface.sample_models.bond import UnitPlacement, check_bond, course_height, lay_run
from workface.sample_models.units import CMU, MORTAR_JOINT

ELEMENT_COUNT = 10
STEP_COUNT = 10


def cmu_corner_units(bond: str = "running") -> list[UnitPlacement]:
    """The 10 CMUs in plan order, one step each; the corner's outer edge is on the z axis."""
    check_bond(bond)
    thickness = CMU.size[1] + MORTAR_JOINT
    courses = []
    for course_index in range(2):
        z = course_index * course_height(CMU)
        face_1_through = bond == "stack" or course_index == 0
        if face_1_through:
            course = (lay_run([CMU] * 3, (0.0, 0.0, z), "x", 1, course_index + 1)
                      + lay_run([CMU] * 2, (0.0, thickness, z), "y", 2, course_index + 1))
        else:
            course = (lay_run([CMU] * 3, (0.0, 0.0, z), "y", 2, course_index + 1)
                      + lay_run([CMU] * 2, (thickness, 0.0, z), "x", 1, course_index + 1))
        courses += course
    return [replace(unit, step=step) for step, unit in enumerate(courses, start=1)]
