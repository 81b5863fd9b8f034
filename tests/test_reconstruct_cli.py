"""The reconstruct, align and run commands: outputs, messages, exit codes, nothing half-written."""

import json
import shutil

import numpy as np
import pytest
from writer_processes import ended_process_id, running_process_id, umask

from workface.cli import main
from workface.core.cameras.camera import Camera
from workface.core.io.camera_files import read_cameras, reconstruction_from_cameras, write_cameras_json
from workface.core.io.cloud_files import PointCloud, read_cloud, write_cloud
from workface.core.reconstruction.sfm import sparse_model
from workface.core.transforms import Rigid3
from workface.errors import WorkfaceError
from workface.jobs.reconstruct import ReconstructionResult, read_reconstruction, write_reconstruction


@pytest.fixture(scope="module")
def reconstructed(cmu_corner_photos, tmp_path_factory):
    """`workface reconstruct` run once on the cmu_corner renders with their known cameras."""
    out = tmp_path_factory.mktemp("reconstruct_cli") / "asbuilt.ply"
    code = main(["reconstruct", str(cmu_corner_photos), "--cameras", str(cmu_corner_photos / "cameras.json"),
                 "-o", str(out)])
    return code, out


def test_reconstruct_writes_the_cloud_and_the_sparse_model_next_to_it(reconstructed, cmu_corner_photos):
    code, out = reconstructed
    assert code == 0
    cloud = read_cloud(out)
    assert len(cloud) > 10_000 and cloud.colors is not None and cloud.normals is not None
    cameras = read_cameras(out.parent / "asbuilt_sparse")
    assert len(cameras) == 4
    summary = json.loads((out.parent / "asbuilt_reconstruction.json").read_text())
    assert summary["frame"] == "bim" and summary["sfm"]["num_registered"] == 4
    assert len(summary["dense_pairs"]) >= 4
    assert read_cameras(out.parent / "asbuilt_cameras.json")[0].image_name == cameras[0].image_name


def test_a_written_reconstruction_reads_back_with_its_cloud_cameras_and_sparse_model(reconstructed):
    _, out = reconstructed
    summary = json.loads((out.parent / "asbuilt_reconstruction.json").read_text())
    read = read_reconstruction(out)
    written_cloud, written_cameras = read_cloud(out), read_cameras(out.parent / "asbuilt_cameras.json")
    np.testing.assert_array_equal(read.cloud.points, written_cloud.points)
    np.testing.assert_array_equal(read.cloud.normals, written_cloud.normals)
    assert [camera.image_name for camera in read.cameras] == [camera.image_name for camera in written_cameras]
    np.testing.assert_array_equal([c.centre_world for c in read.cameras], [c.centre_world for c in written_cameras])
    assert read.sparse.stats.to_dict() == summary["sfm"]
    assert len(read.sparse.points) == summary["sfm"]["num_points"]
    assert (read.frame, read.metric) == (summary["frame"], summary["metric"])
    assert [list(pair) for pair in read.pairs] == summary["dense_pairs"]


def test_align_verifies_the_identity_of_a_known_pose_cloud(reconstructed, cmu_corner_ifc, capsys):
    _, out = reconstructed
    aligned = out.parent / "aligned.ply"
    assert main(["align", str(out), str(cmu_corner_ifc), "-o", str(aligned)]) == 0
    assert "fitness" in capsys.readouterr().out
    np.testing.assert_allclose(read_cloud(aligned).points, read_cloud(out).points)
    assert json.loads(aligned.with_suffix(".alignment.json").read_text())["method"] == "identity"


def test_align_with_a_cloudcompare_matrix_moves_the_cloud(tmp_path, cmu_corner_ifc):
    from workface.core.registration.alignment import surface_samples
    from workface.jobs.run import plan_surface

    vertices, faces = plan_surface(cmu_corner_ifc)
    points = surface_samples(vertices, faces, spacing=0.02)
    write_cloud(tmp_path / "shifted.ply", PointCloud(points - [1.0, 2.0, 0.0]))
    (tmp_path / "t.txt").write_text("transformation matrix:\n1 0 0 1\n0 1 0 2\n0 0 1 0\n0 0 0 1\n")
    assert main(["align", str(tmp_path / "shifted.ply"), str(cmu_corner_ifc), "--transform", str(tmp_path / "t.txt"),
                 "-o", str(tmp_path / "aligned.ply")]) == 0
    np.testing.assert_allclose(read_cloud(tmp_path / "aligned.ply").points, points, atol=1e-9)


def test_a_failed_alignment_exits_2_and_writes_nothing(tmp_path, cmu_corner_ifc, capsys):
    from workface.core.registration.alignment import surface_samples
    from workface.jobs.run import plan_surface

    vertices, faces = plan_surface(cmu_corner_ifc)
    write_cloud(tmp_path / "off.ply", PointCloud(surface_samples(vertices, faces, spacing=0.02) + [3.0, 0, 0]))
    assert main(["align", str(tmp_path / "off.ply"), str(cmu_corner_ifc), "-o", str(tmp_path / "aligned.ply")]) == 2
    assert "too poor to report progress" in capsys.readouterr().err
    assert not (tmp_path / "aligned.ply").exists()


def test_reconstruct_with_a_missing_image_exits_2_and_leaves_no_output(cmu_corner_photos, tmp_path, capsys):
    cameras = read_cameras(cmu_corner_photos / "cameras.json")
    photos = tmp_path / "photos"
    photos.mkdir()
    for camera in cameras[1:]:
        shutil.copy(cmu_corner_photos / camera.image_name, photos / camera.image_name)
    write_cameras_json(cameras, tmp_path / "cameras.json")
    out = tmp_path / "out" / "asbuilt.ply"
    assert main(["reconstruct", str(photos), "--cameras", str(tmp_path / "cameras.json"), "-o", str(out)]) == 2
    error = capsys.readouterr().err
    assert error.startswith("workface: error:") and cameras[0].image_name in error
    assert not out.exists() and not (tmp_path / "out" / "asbuilt_sparse").exists()


def test_reconstruct_with_the_model_keeps_the_dense_cloud_near_its_box(reconstructed, cmu_corner_photos, cmu_corner_ifc,
                                                                       tmp_path):
    # Without the model the canvases reach as far as the sparse points: the ground to the horizon.
    # With it they reach a little past the model's box, for the fusion to see through phantoms there.
    from workface.jobs.run import model_box

    out = tmp_path / "asbuilt.ply"
    assert main(["reconstruct", str(cmu_corner_photos), "--cameras", str(cmu_corner_photos / "cameras.json"),
                 "--model", str(cmu_corner_ifc), "-o", str(out)]) == 0
    box = model_box(cmu_corner_ifc)

    def beyond(points, margin):
        return np.count_nonzero(~np.all((points >= box[0] - margin) & (points <= box[1] + margin), axis=1))

    bounded, whole = read_cloud(out).points, read_cloud(reconstructed[1]).points
    # Measured 0.040-0.053 of the unbounded cloud's points beyond 3 m (about 1,200-1,600 of 30,000; the SfM
    # points that size the search differ from machine to machine and run to run).
    assert beyond(bounded, 3.0) < 0.1 * beyond(whole, 3.0)
    assert len(bounded) - beyond(bounded, 0.0) > 0.85 * (len(whole) - beyond(whole, 0.0))


def test_reconstruct_with_a_model_needs_cameras_in_the_bim_frame(cmu_corner_photos, cmu_corner_ifc, tmp_path, capsys):
    out = tmp_path / "asbuilt.ply"
    assert main(["reconstruct", str(cmu_corner_photos), "--model", str(cmu_corner_ifc), "-o", str(out)]) == 2
    assert "give --cameras, --camera-centres or --control-points" in capsys.readouterr().err
    assert not out.exists()


def test_patchmatch_without_cuda_is_refused_clearly(cmu_corner_photos, tmp_path, capsys):
    import pycolmap

    if pycolmap.has_cuda:
        pytest.skip("this pycolmap has CUDA; the refusal only applies without it")
    out = tmp_path / "asbuilt.ply"
    assert main(["reconstruct", str(cmu_corner_photos), "--cameras", str(cmu_corner_photos / "cameras.json"),
                 "--dense", "patchmatch", "-o", str(out)]) == 2
    assert "CUDA" in capsys.readouterr().err
    assert not out.exists()


def test_an_output_folder_that_is_a_file_is_refused_before_reconstructing(cmu_corner_photos, cmu_corner_ifc,
                                                                            tmp_path, capsys):
    (tmp_path / "report").write_text("notes")
    assert main(["run", str(cmu_corner_ifc), "--photos", str(cmu_corner_photos),
                 "--cameras", str(cmu_corner_photos / "cameras.json"), "-o", str(tmp_path / "report")]) == 2
    assert main(["reconstruct", str(cmu_corner_photos), "--cameras", str(cmu_corner_photos / "cameras.json"),
                 "-o", str(tmp_path / "report" / "asbuilt.ply")]) == 2
    captured = capsys.readouterr()
    assert captured.err.count("is a file") == 2 and "registered" not in captured.out
    assert (tmp_path / "report").read_text() == "notes"


def test_run_goes_from_photos_to_a_progress_report(cmu_corner_photos, cmu_corner_ifc, tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["run", str(cmu_corner_ifc), "--photos", str(cmu_corner_photos),
                 "--cameras", str(cmu_corner_photos / "cameras.json"), "--nearest-surface", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "alignment (identity)" in printed and "current step" in printed
    report = json.loads((out / "report.json").read_text())
    assert report["inputs"]["n_cameras"] == 4
    assert report["parameters"]["nearest_surface"] is True
    assert (report["registration"]["poses"], report["registration"]["registered"]) == ("given", 4)
    assert "registered 4 of 4 images" in printed
    assert (out / "asbuilt.ply").is_file() and (out / "alignment.json").is_file()


def small_reconstruction(n_cameras: int) -> ReconstructionResult:
    """A reconstruction of ``n_cameras`` cameras in a row and three points, as write_reconstruction gets one."""
    cameras = [Camera(f"img_{index}.png", "PINHOLE", 64, 48, [50.0, 50.0, 32.0, 24.0],
                      Rigid3(np.eye(3), np.array([-float(index), 0.0, 0.0]))) for index in range(n_cameras)]
    sparse = sparse_model(reconstruction_from_cameras(cameras), n_cameras, cameras)
    return ReconstructionResult(PointCloud(np.eye(3) + [0.0, 0.0, 5.0]), cameras, sparse, "bim")


def hidden_entries(folder) -> list[str]:
    return sorted(path.name for path in folder.iterdir() if path.name.startswith("."))


def test_a_second_reconstruction_replaces_the_sparse_model_with_the_mode_a_new_folder_gets(tmp_path):
    out = tmp_path / "out" / "asb.ply"
    with umask(0o002):
        write_reconstruction(small_reconstruction(2), out)
        write_reconstruction(small_reconstruction(3), out)
    assert len(read_cameras(tmp_path / "out" / "asb_sparse")) == 3
    assert (tmp_path / "out" / "asb_sparse").stat().st_mode & 0o777 == 0o775
    assert hidden_entries(tmp_path / "out") == []


def test_a_sparse_model_folder_holding_the_users_files_is_kept_and_nothing_is_written(tmp_path):
    out = tmp_path / "asb.ply"
    write_reconstruction(small_reconstruction(2), out)
    (tmp_path / "asb_sparse" / "notes.txt").write_text("mine")
    out.unlink()
    with pytest.raises(WorkfaceError, match="asb_sparse holds files Workface did not write \\(notes.txt\\)"):
        write_reconstruction(small_reconstruction(3), out)
    assert (tmp_path / "asb_sparse" / "notes.txt").read_text() == "mine"
    assert len(read_cameras(tmp_path / "asb_sparse")) == 2
    assert not out.exists() and hidden_entries(tmp_path) == []


def test_what_a_killed_reconstruction_left_is_removed_by_the_next_and_a_running_ones_kept(tmp_path):
    dead = ended_process_id()
    with running_process_id() as alive:
        leftovers = {dead: [f".asb.{dead}.k2m9_x1q.partial.ply", f".asb_sparse.{dead}.k2m9_x1q.partial"],
                     alive: [f".asb.{alive}.k2m9_x1q.partial.ply", f".asb_sparse.{alive}.k2m9_x1q.partial"]}
        for pid in (dead, alive):
            (tmp_path / leftovers[pid][0]).write_text("half a cloud")
            (tmp_path / leftovers[pid][1]).mkdir()
            (tmp_path / leftovers[pid][1] / "cameras.txt").write_text("half a model")
        write_reconstruction(small_reconstruction(2), tmp_path / "asb.ply")
        assert hidden_entries(tmp_path) == sorted(leftovers[alive])


def test_run_refuses_a_sparse_model_folder_holding_the_users_files_before_reconstructing(tmp_path, cmu_corner_ifc,
                                                                                          capsys):
    (tmp_path / "report" / "asbuilt_sparse").mkdir(parents=True)
    (tmp_path / "report" / "asbuilt_sparse" / "notes.txt").write_text("mine")
    # The photo folder is missing: the refusal comes before the photos are looked at.
    assert main(["run", str(cmu_corner_ifc), "--photos", str(tmp_path / "photos"), "-o", str(tmp_path / "report")]) == 2
    assert "asbuilt_sparse holds files Workface did not write (notes.txt)" in capsys.readouterr().err
    assert (tmp_path / "report" / "asbuilt_sparse" / "notes.txt").read_text() == "mine"


def test_reconstruct_keeps_a_user_file_in_the_sparse_model_folder(cmu_corner_photos, tmp_path, capsys):
    (tmp_path / "out" / "asb_sparse").mkdir(parents=True)
    (tmp_path / "out" / "asb_sparse" / "notes.txt").write_text("mine")
    assert main(["reconstruct", str(cmu_corner_photos), "--cameras", str(cmu_corner_photos / "cameras.json"),
                 "--dense", "none", "-o", str(tmp_path / "out" / "asb.ply")]) == 2
    assert "asb_sparse holds files Workface did not write (notes.txt)" in capsys.readouterr().err
    assert sorted(path.name for path in (tmp_path / "out").rglob("*")) == ["asb_sparse", "notes.txt"]
