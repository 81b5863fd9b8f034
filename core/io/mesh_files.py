"""As-built meshes: what photogrammetry tools export (a PLY with faces, an OBJ) in place of a cloud.

The mesh is read with trimesh, which refuses a binary PLY shorter than its header declares, and
is checked as a cloud is (finite coordinates, faces indexing its vertices), so a damaged mesh is
an error, not an as-built state.
"""

from pathlib import Path

import numpy as np

from workface.core.io.atomic_files import staged_path
from workface.core.io.ply_files import declared_element_counts
from workface.errors import WorkfaceError

#: Suffixes always read as meshes; a ``.ply`` is a mesh when its header declares faces.
MESH_SUFFIXES = (".obj",)
#: Suffixes a mesh is written with.
WRITTEN_MESH_SUFFIXES = (".obj", ".ply")
#: Coordinates beyond this many metres are no site on Earth: the file is corrupt.
_FARTHEST_COORDINATE = 1e8


def is_mesh_file(path: str | Path) -> bool:
    """Whether ``path`` is a triangle mesh: an OBJ, or a PLY whose header declares faces."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in MESH_SUFFIXES:
        return True
    return suffix == ".ply" and path.is_file() and declared_element_counts(path).get("face", 0) > 0


def read_mesh(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The triangles of a PLY or OBJ mesh.

    Returns
    -------
    vertices : (n, 3) float64
    faces : (m, 3) int64
        Indices into ``vertices``; polygons are split into triangles.

    Raises
    ------
    WorkfaceError
        If the file cannot be read, holds no triangles, or has non-finite or implausible
        coordinates or faces that index no vertex.
    """
    import trimesh

    path = Path(path)
    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except (ValueError, KeyError, IndexError, TypeError, AttributeError, UnicodeDecodeError) as error:
        raise WorkfaceError(f"{path}: cannot read the mesh (corrupt or truncated?): {error}") from None
    vertices = np.asarray(getattr(mesh, "vertices", np.empty((0, 3))), dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(getattr(mesh, "faces", np.empty((0, 3))), dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        raise WorkfaceError(f"{path}: the mesh has no triangles")
    if not np.all(np.isfinite(vertices)) or np.any(np.abs(vertices) > _FARTHEST_COORDINATE):
        raise WorkfaceError(f"{path}: the mesh has NaN, infinite or implausible vertex coordinates (a corrupt file?)")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise WorkfaceError(f"{path}: the mesh has faces that index no vertex (a corrupt file?)")
    return vertices, faces


def write_mesh(path: str | Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    """Write the ``(n, 3) float64`` vertices and ``(m, 3) int64`` faces as an OBJ or a binary PLY, by
    ``path``'s suffix, through a temporary file renamed over ``path``; returns ``path``."""
    import trimesh

    path = Path(path)
    if path.suffix.lower() not in WRITTEN_MESH_SUFFIXES:
        raise WorkfaceError(f"{path}: a mesh is written as {' or '.join(WRITTEN_MESH_SUFFIXES)}")
    mesh = trimesh.Trimesh(vertices=np.asarray(vertices, dtype=np.float64), faces=np.asarray(faces), process=False)
    with staged_path(path) as temporary:
        mesh.export(str(temporary), file_type=path.suffix.lower().lstrip("."))
    return path
