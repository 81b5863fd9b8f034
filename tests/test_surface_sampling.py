"""Element surfaces become equally spaced lattice points at the sampling density (paper §3.3)."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from workface.core.detection.surface_sampling import lattice_spacing, sample_meshes, sample_surface
from workface.core.synthetic.shapes import box_mesh
from workface.errors import WorkfaceError

SQUARE = np.array([[0.0, 0.0, 0.3], [1.0, 0.0, 0.3], [1.0, 1.0, 0.3], [0.0, 1.0, 0.3]])


def test_a_face_gets_equally_spaced_points_at_the_density():
    points = sample_surface(SQUARE, np.array([[0, 1, 2], [0, 2, 3]]), 15500.0)
    spacing = lattice_spacing(15500.0)
    assert abs(len(points) - 15500) < 4 * np.sqrt(15500)
    distance, _ = cKDTree(points).query(points, k=2)
    assert np.allclose(distance[:, 1], spacing)
    assert np.allclose(points[:, 2], 0.3)


def test_the_shared_edge_of_two_triangles_gives_no_duplicate_points():
    points = sample_surface(SQUARE, np.array([[0, 1, 2], [0, 2, 3]]), 400.0)
    assert len(np.unique(np.round(points, 9), axis=0)) == len(points)


def test_the_points_do_not_depend_on_how_a_face_is_triangulated():
    centre = np.vstack([SQUARE, [[0.5, 0.5, 0.3]]])
    fan = sample_surface(centre, np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]), 900.0)
    pair = sample_surface(SQUARE, np.array([[0, 1, 2], [0, 2, 3]]), 900.0)
    assert np.array_equal(np.unique(np.round(fan, 9), axis=0), np.unique(np.round(pair, 9), axis=0))


def test_every_element_gets_the_same_density_whatever_its_size_and_orientation():
    angle = 0.4
    rotation = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    small = box_mesh((0, 0, 0), (0.4, 0.3, 0.2))
    large = box_mesh((1, 0, 0), (2.2, 0.9, 0.6))
    turned = (large[0] @ rotation.T, large[1])
    points, mesh = sample_meshes([small, large, turned], 10000.0)
    area = np.array([2 * (0.4 * 0.3 + 0.4 * 0.2 + 0.3 * 0.2), 2 * (1.2 * 0.9 + 1.2 * 0.6 + 0.9 * 0.6)])
    counts = np.bincount(mesh, minlength=3)
    assert np.allclose(counts[:2] / area, 10000.0, rtol=0.1)
    assert abs(counts[2] - counts[1]) / counts[1] < 0.05


def test_points_lie_on_the_surface_of_their_mesh():
    vertices, faces = box_mesh((0.1, 0.2, 0.3), (0.5, 0.4, 0.9))
    points = sample_surface(vertices, faces, 5000.0)
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    inside = np.all((points >= low - 1e-12) & (points <= high + 1e-12), axis=1)
    on_a_face = np.any(np.isclose(points, low) | np.isclose(points, high), axis=1)
    assert inside.all() and on_a_face.all()


def test_sampling_is_deterministic():
    vertices, faces = box_mesh((0, 0, 0), (0.3, 0.2, 0.1))
    assert np.array_equal(sample_surface(vertices, faces, 15500.0), sample_surface(vertices, faces, 15500.0))


def test_degenerate_triangles_give_no_points():
    vertices = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]])
    assert len(sample_surface(vertices, np.array([[0, 1, 2]]), 15500.0)) == 0


def test_density_must_be_positive():
    with pytest.raises(WorkfaceError):
        sample_surface(SQUARE, np.array([[0, 1, 2]]), 0.0)
