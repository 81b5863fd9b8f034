"""Registration to the plan as built through each step: which prefixes are tried, and what they find."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from workface.core.boxes import in_box
from workface.core.planned import merged_surface
from workface.core.registration.alignment import surface_samples
from workface.core.registration.automatic import feature_voxel_size
from workface.core.registration.prefixes import prefix_steps, register_to_prefixes
from workface.core.transforms import Similarity
from workface.ifc_tools.elements import load_elements
from workface.jobs.detect import planned_elements


def test_every_step_but_the_last_is_a_prefix_of_a_short_plan():
    # The whole plan (step 10) is registered before the prefixes, so it is not one of them.
    assert prefix_steps(range(1, 11)) == list(range(1, 10))


def test_a_long_plan_gets_prefixes_spread_from_its_first_step():
    steps = prefix_steps(range(1, 58), count=12)
    assert len(steps) == 12
    assert steps[0] == 1 and steps[-1] == 56
    assert steps == sorted(set(steps))


def test_repeated_and_unordered_steps_count_once():
    assert prefix_steps([3, 1, 1, 2, 3]) == [1, 2]


@pytest.fixture(scope="module")
def cmu_corner_elements(cmu_corner_ifc):
    return planned_elements(load_elements(cmu_corner_ifc))


def lone_block_site(block) -> np.ndarray:
    """``(n, 3)`` points as photos of a lone placed block see it: its top and sides (no underside) and a
    4 x 4 m patch of the ground around it, most of the cloud as on a site."""
    vertices, faces = block.vertices, block.faces
    not_under = faces[np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]],
                               vertices[faces[:, 2]] - vertices[faces[:, 0]])[:, 2] >= 0]
    seen = surface_samples(vertices, not_under, spacing=0.005)
    centre = vertices.mean(axis=0)
    x, y = np.meshgrid(np.arange(-2.0, 2.0, 0.02), np.arange(-2.0, 2.0, 0.02))
    ground = np.column_stack([x.ravel() + centre[0], y.ravel() + centre[1], np.zeros(x.size)])
    ground = ground[~in_box(ground, vertices.min(axis=0) - 0.005, vertices.max(axis=0) + 0.005)]
    return np.concatenate([seen, ground])


@pytest.mark.slow
def test_an_sfm_cloud_of_the_first_block_alone_is_registered_onto_it_at_its_scale(cmu_corner_elements):
    # The lone block's spread is a fourteenth of the ground's around it: a guess of the scale from the block
    # alone misses the cloud's by more than the levelled search's range; the plan's (a row of three) does not.
    row = [element for element in cmu_corner_elements if element.step <= 3]
    cloud = lone_block_site(next(element for element in row if element.step == 1))
    sfm_from_bim = Similarity(7.0, Rotation.from_euler("zx", [130, 20], degrees=True).as_matrix(),
                              np.array([3.0, -1.5, 0.7]))
    poses = register_to_prefixes(sfm_from_bim.apply(cloud), row, feature_voxel_size(*merged_surface(row)))
    block = cloud[cloud[:, 2] > 0.01]
    offsets = [np.linalg.norm((pose @ sfm_from_bim).apply(block) - block, axis=1).max() for pose in poses]
    assert min(offsets) < 0.02
