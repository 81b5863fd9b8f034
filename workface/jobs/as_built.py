"""Reading the as-built: a point cloud file as it is, or a mesh (an OBJ, a PLY with faces) sampled into one.

Detection samples a mesh at the method's density near the model only; alignment, which comes
before the mesh is in the model's frame, samples the whole mesh evenly into a bounded number of
points, enough for a registration tolerance of centimetres, and moves the mesh itself, so that
the detection that follows samples it at its own density.
"""

import os

import numpy as np

from workface.core.detection.input_checks import near_model_margin
from workface.core.detection.mesh_sampling import sample_mesh_evenly, sample_mesh_points
from workface.core.io.cloud_files import PointCloud, read_cloud
from workface.core.io.mesh_files import is_mesh_file, read_mesh, write_mesh
from workface.core.transforms import Similarity

#: Points a mesh is sampled into for its alignment: a 100 m x 100 m tile at 2 points per dm².
ALIGNMENT_SAMPLES = 2_000_000


def read_as_built(path: str | os.PathLike, density: float, model_bounds: np.ndarray) -> PointCloud:
    """The as-built cloud in ``path``, in the model's frame; a mesh is sampled at ``density`` points
    per m² where it comes near the model's ``(2, 3)`` box (see :mod:`workface.core.detection.mesh_sampling`)."""
    if not is_mesh_file(path):
        return read_cloud(path)
    vertices, faces = read_mesh(path)
    margin = near_model_margin(model_bounds)
    box = np.stack([model_bounds[0] - margin, model_bounds[1] + margin])
    return PointCloud(sample_mesh_points(vertices, faces, density, box))


def read_as_built_to_align(path: str | os.PathLike) -> tuple[PointCloud, tuple[np.ndarray, np.ndarray] | None]:
    """The as-built cloud in ``path``, in its own frame, and the mesh it was sampled from (``(n, 3) float64``
    vertices, ``(m, 3) int64`` faces) or None: a mesh is sampled evenly into about :data:`ALIGNMENT_SAMPLES`
    points over its whole surface."""
    if not is_mesh_file(path):
        return read_cloud(path), None
    vertices, faces = read_mesh(path)
    return PointCloud(sample_mesh_evenly(vertices, faces, ALIGNMENT_SAMPLES)), (vertices, faces)


def write_moved_mesh(mesh: tuple[np.ndarray, np.ndarray], bim_from_mesh: Similarity,
                     output: str | os.PathLike) -> None:
    """Write the mesh (vertices, faces) moved by ``bim_from_mesh`` to ``output`` (an OBJ or a PLY)."""
    vertices, faces = mesh
    write_mesh(output, bim_from_mesh.apply(vertices), faces)
