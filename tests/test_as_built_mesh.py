"""A photogrammetry mesh as the as-built: read strictly, sampled at the method's density near the model."""

import json

import numpy as np
import pytest
import trimesh
from test_cli_detect import ring_of_cameras

from workface.cli import main
from workface.core.detection.mesh_sampling import sample_mesh_evenly, sample_mesh_points
from workface.core.io.camera_files import write_cameras_json
from workface.core.io.mesh_files import is_mesh_file, read_mesh
from workface.core.registration.alignment import mesh_distances
from workface.core.synthetic.shapes import box_mesh
from workface.errors import WorkfaceError
from workface.ifc_tools.elements import load_elements


def test_a_mesh_is_sampled_evenly_on_its_surface_at_the_density():
    vertices, faces = box_mesh(np.array([0.0, 0.0, 0.0]), np.array([2.0, 1.0, 0.5]))
    points = sample_mesh_points(vertices, faces, 2000.0)
    area = 2 * (2.0 * 1.0 + 2.0 * 0.5 + 1.0 * 0.5)
    assert abs(len(points) - area * 2000.0) < 4 * np.sqrt(area * 2000.0)
    assert np.max(mesh_distances(points, vertices, faces)) < 1e-6
    np.testing.assert_array_equal(points, sample_mesh_points(vertices, faces, 2000.0))
    # Each face gets its share: the two 2 x 1 faces hold two thirds of the points of the 2 x 0.5 and 1 x 0.5 ones.
    on_top = np.isclose(points[:, 2], 0.5)
    assert abs(on_top.sum() - 2.0 * 2000.0) < 4 * np.sqrt(2.0 * 2000.0)


def test_only_the_triangles_near_the_model_are_sampled():
    near_vertices, near_faces = box_mesh(np.zeros(3), np.ones(3))
    far_vertices, far_faces = box_mesh(np.array([500.0, 0.0, 0.0]), np.array([600.0, 100.0, 1.0]))
    vertices = np.vstack([near_vertices, far_vertices])
    faces = np.vstack([near_faces, far_faces + len(near_vertices)])
    points = sample_mesh_points(vertices, faces, 1000.0, box=np.array([[-1.0, -1.0, -1.0], [2.0, 2.0, 2.0]]))
    assert len(points) > 0 and np.all(points[:, 0] <= 1.0 + 1e-9)


def test_a_mesh_too_large_to_sample_is_refused_with_the_way_out():
    vertices, faces = box_mesh(np.zeros(3), np.array([1000.0, 1000.0, 1.0]))
    with pytest.raises(WorkfaceError, match="--bounds"):
        sample_mesh_points(vertices, faces, 15500.0)


def test_a_ply_is_a_mesh_when_its_header_declares_faces(tmp_path):
    mesh = trimesh.creation.box()
    mesh.export(tmp_path / "mesh.ply")
    trimesh.PointCloud(mesh.vertices).export(tmp_path / "cloud.ply")
    assert is_mesh_file(tmp_path / "mesh.ply") and not is_mesh_file(tmp_path / "cloud.ply")
    assert is_mesh_file(tmp_path / "any.obj")


def test_damaged_meshes_are_refused(tmp_path):
    mesh = trimesh.creation.box()
    mesh.export(tmp_path / "mesh.ply")
    data = (tmp_path / "mesh.ply").read_bytes()
    (tmp_path / "truncated.ply").write_bytes(data[:-40])
    with pytest.raises(WorkfaceError, match="cannot read the mesh"):
        read_mesh(tmp_path / "truncated.ply")
    (tmp_path / "empty.obj").write_text("# nothing\n")
    with pytest.raises(WorkfaceError, match="no triangles"):
        read_mesh(tmp_path / "empty.obj")
    (tmp_path / "dangling.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    with pytest.raises(WorkfaceError):
        read_mesh(tmp_path / "dangling.obj")


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".obj", ".ply"])
def test_detect_reads_a_mesh_of_what_is_built_as_the_as_built(sample_dir, tmp_path, suffix):
    model = sample_dir / "cmu_corner.ifc"
    elements = load_elements(model)
    built = [element for element in elements if element.step <= 3]
    mesh = trimesh.util.concatenate([trimesh.Trimesh(element.vertices, element.faces, process=False)
                                     for element in built])
    mesh.export(tmp_path / f"asbuilt{suffix}")
    cameras = write_cameras_json(ring_of_cameras(elements.bbox.mean(axis=0), 2.0, 1.0), tmp_path / "cameras.json")
    assert main(["detect", str(model), "--cloud", str(tmp_path / f"asbuilt{suffix}"), "--cameras", str(cameras),
                 "-o", str(tmp_path / "report")]) == 0
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    assert (report["last_completed_step"], report["current_step"]) == (3, 4)


def test_a_whole_mesh_is_sampled_evenly_into_about_the_points_asked_for():
    vertices, faces = box_mesh(np.zeros(3), np.array([300.0, 200.0, 10.0]))
    points = sample_mesh_evenly(vertices, faces, 50_000)
    assert abs(len(points) - 50_000) < 4 * np.sqrt(50_000)
    assert np.all(points.min(axis=0) >= -1e-9) and np.all(points.max(axis=0) <= np.array([300.0, 200.0, 10.0]) + 1e-9)


def _built_mesh(model, through: int) -> trimesh.Trimesh:
    built = [element for element in load_elements(model) if element.step <= through]
    return trimesh.util.concatenate([trimesh.Trimesh(element.vertices, element.faces, process=False)
                                     for element in built])


@pytest.mark.slow
def test_align_moves_a_mesh_into_the_models_frame_and_writes_it_as_a_mesh(sample_dir, tmp_path, capsys):
    model = sample_dir / "cmu_corner.ifc"
    mesh = _built_mesh(model, 10)
    shifted = mesh.copy()
    shifted.apply_translation([5.0, -2.0, 0.0])
    shifted.export(tmp_path / "shifted.obj")
    (tmp_path / "back.json").write_text(json.dumps({"matrix": [[1, 0, 0, -5.0], [0, 1, 0, 2.0], [0, 0, 1, 0],
                                                               [0, 0, 0, 1]]}))
    assert main(["align", str(tmp_path / "shifted.obj"), str(model), "--transform", str(tmp_path / "back.json"),
                 "-o", str(tmp_path / "aligned.ply")]) == 0
    vertices, faces = read_mesh(tmp_path / "aligned.ply")
    np.testing.assert_allclose(vertices, mesh.vertices, atol=1e-9)
    assert len(faces) == len(mesh.faces)
    assert json.loads((tmp_path / "aligned.alignment.json").read_text())["fitness"] > 0.9
    capsys.readouterr()
    assert main(["align", str(tmp_path / "shifted.obj"), str(model), "--transform", str(tmp_path / "back.json"),
                 "-o", str(tmp_path / "aligned.xyz")]) == 2
    assert "aligned mesh is written as .obj or .ply" in capsys.readouterr().err
    assert not (tmp_path / "aligned.xyz").exists()


def test_a_batch_capture_of_a_mesh_is_sampled_at_the_methods_density_near_the_model(sample_dir, tmp_path):
    from workface.batch.manifest import Capture
    from workface.batch.stages import BatchSettings, Staged, align
    from workface.core.detection.pipeline import DetectionParameters

    model = sample_dir / "cmu_corner.ifc"
    mesh = _built_mesh(model, 4)
    mesh.export(tmp_path / "asbuilt.obj")
    cameras = write_cameras_json(ring_of_cameras(load_elements(model).bbox.mean(axis=0), 2.0, 1.0),
                                 tmp_path / "cameras.json")
    capture = Capture("mesh", model, None, tmp_path / "asbuilt.obj", cameras, None)
    staged = align(None, capture, tmp_path / "out", BatchSettings(DetectionParameters(density=2000.0)))
    assert isinstance(staged, Staged)
    cloud = staged.value[0]
    assert abs(len(cloud) - mesh.area * 2000.0) < 4 * np.sqrt(mesh.area * 2000.0)
    assert (tmp_path / "out" / "alignment.json").is_file()
