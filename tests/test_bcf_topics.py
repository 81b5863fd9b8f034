"""``workface detect --bcf``: the capture's issues as BCF 2.1 topics, re-read with bcf-client.

The scene is the CMU corner regrouped into three tasks of a dated chain (blocks of steps 1-3, 4-6,
7-10 on three working days from Monday 2 March 2026) and moved 412 km east and 5621 km north, as a
georeferenced model is: detection then works in a local frame, and the viewpoints must still be in
the model's own. Task 1 is built, and one block of task 3: that block is out of sequence (task 2 is
not complete), and at the capture of Thursday 5 March tasks 2 and 3 are behind schedule.
"""

import datetime
import io
import json
import os

import bcf.bcfxml
import numpy as np
import pytest
from PIL import Image

from workface.cli import main
from workface.core.cameras.camera import Camera, cam_from_world_look_at
from workface.core.cameras.rigs import around
from workface.core.io.camera_files import write_cameras_json
from workface.core.io.cloud_files import PointCloud, write_cloud
from workface.core.io.snapshot_images import BACKGROUND, MODEL_GREYS, SnapshotPainter, snapshot_view
from workface.core.synthetic.cloud import synthesize_cloud
from workface.ifc_tools import tags
from workface.ifc_tools.bcf_topics import TOPIC_COLORS
from workface.ifc_tools.elements import physical_elements
from workface.ifc_tools.model_io import open_ifc, save_ifc_atomic
from workface.ifc_tools.work_schedule import write_work_schedule
from workface.jobs.detect import load_planned_elements

SHIFT = (412_000.0, 5_621_000.0, 31.0)
START, CAPTURE = datetime.date(2026, 3, 2), datetime.date(2026, 3, 5)
PHOTO_COLOR = (40, 90, 160)
HIGHLIGHT = (230, 0, 200)


@pytest.fixture(scope="module")
def corner(sample_dir, tmp_path_factory):
    """The moved CMU corner in three dated tasks; its path and each block's old step."""
    model = open_ifc(sample_dir / "cmu_corner.ifc")
    location = model.by_type("IfcSite")[0].ObjectPlacement.RelativePlacement.Location
    location.Coordinates = tuple(float(value) for value in np.add(location.Coordinates, SHIFT))
    old_steps = {element.GlobalId: tags.get_step(element) for element in physical_elements(model)}
    tasks = {1: [], 2: [], 3: []}
    for element in physical_elements(model):
        step = old_steps[element.GlobalId]
        tasks[1 if step <= 3 else 2 if step <= 6 else 3].append(element)
    for task, elements in tasks.items():
        tags.set_step(model, elements, task)
    write_work_schedule(model, tasks, start=START)
    path = save_ifc_atomic(model, tmp_path_factory.mktemp("corner") / "corner.ifc", backup=False)
    return path, old_steps


@pytest.fixture(scope="module")
def planned(corner):
    return load_planned_elements(corner[0])


@pytest.fixture(scope="module")
def cameras(planned):
    boxes = np.array([element.bbox for element in planned])
    centre = 0.5 * (boxes[:, 0].min(axis=0) + boxes[:, 1].max(axis=0))
    return around(centre, 2.0, centre[2] + 1.0, count=8).cameras("test")


def capture(corner, planned, cameras, folder, built_ids, *options):
    """Run ``workface detect --bcf`` on a synthetic cloud of ``built_ids``; returns the report folder."""
    cameras_file = write_cameras_json(cameras, folder / "cameras.json")
    cloud = synthesize_cloud(planned, cameras, built_ids=built_ids)
    cloud_file = write_cloud(folder / "asbuilt.ply", PointCloud(cloud.points, cloud.colors, None))
    report = folder / "report"
    assert main(["detect", str(corner[0]), "--cloud", str(cloud_file), "--cameras", str(cameras_file),
                 "-o", str(report), "--bcf", *options]) == 0
    return report


@pytest.fixture(scope="module")
def out_of_sequence(corner, planned, cameras, tmp_path_factory):
    """Task 1 and the block of old step 7 built, seen on 5 March with a photo for every camera.

    Returns the report folder, the re-read BCF, its topics by title, and the block's GlobalId.
    """
    folder = tmp_path_factory.mktemp("capture")
    photos = folder / "photos"
    photos.mkdir()
    for camera in cameras:
        Image.new("RGB", (camera.width, camera.height), PHOTO_COLOR).save(photos / camera.image_name)
    early_block = next(element.id for element in planned if corner[1][element.id] == 7)
    built = [element.id for element in planned if element.step == 1] + [early_block]
    report = capture(corner, planned, cameras, folder, built, "--date", CAPTURE.isoformat(), "--photos", str(photos))
    document = bcf.bcfxml.load(report / "progress.bcf")
    topics = {topic.topic.title: topic for topic in document.topics.values()}
    return report, document, topics, early_block


def task_ids(planned, task):
    return {element.id for element in planned if element.step == task}


def selected(topic) -> set[str]:
    (view,) = topic.viewpoints.values()
    return set(view.get_selected_guids())


@pytest.mark.slow
def test_the_task_built_out_of_sequence_and_the_tasks_behind_schedule_are_topics(out_of_sequence, planned):
    _, document, topics, early_block = out_of_sequence
    assert document.version.version_id == "2.1"
    assert sorted(topics) == ["Behind schedule: Step 2 (2)", "Behind schedule: Step 3 (3)",
                              "Built out of sequence: Step 3 (3)"]
    early = topics["Built out of sequence: Step 3 (3)"].topic
    assert early.topic_type == "Out of sequence" and early.labels == ["Workface", "Out of sequence"]
    assert "'Step 2' (2) is not complete" in early.description
    assert selected(topics["Built out of sequence: Step 3 (3)"]) == {early_block}
    late = topics["Behind schedule: Step 2 (2)"].topic
    assert late.topic_type == "Behind schedule" and "due to finish on 2026-03-03" in late.description
    assert "not started" in late.description
    assert selected(topics["Behind schedule: Step 2 (2)"]) == task_ids(planned, 2)
    assert selected(topics["Behind schedule: Step 3 (3)"]) == task_ids(planned, 3)
    for topic in topics.values():
        assert topic.topic.creation_author == "Workface" and topic.topic.creation_date is not None
        assert topic.header.file[0].filename == "corner.ifc"


@pytest.mark.slow
def test_each_viewpoint_looks_at_its_elements_from_the_nearest_capture_camera_in_the_model_frame(
        out_of_sequence, planned, cameras):
    _, _, topics, _ = out_of_sequence
    centroids = {element.id: element.centroid for element in planned}
    for topic in topics.values():
        (view,) = topic.viewpoints.values()
        camera = view.visualization_info.perspective_camera
        eye = np.array([camera.camera_view_point.x, camera.camera_view_point.y, camera.camera_view_point.z])
        target = np.mean([centroids[element_id] for element_id in view.get_selected_guids()], axis=0)
        capture_camera = min(cameras, key=lambda candidate: np.linalg.norm(candidate.centre_world - eye))
        np.testing.assert_allclose(eye, capture_camera.centre_world, atol=1e-6)
        assert eye[0] > SHIFT[0] - 10 and eye[1] > SHIFT[1] - 10
        forward = np.array([camera.camera_direction.x, camera.camera_direction.y, camera.camera_direction.z])
        up = np.array([camera.camera_up_vector.x, camera.camera_up_vector.y, camera.camera_up_vector.z])
        np.testing.assert_allclose(forward, capture_camera.viewing_direction_world, atol=1e-9)
        # The rig looks down at the corner: the image's up leans towards the model's +Z.
        assert abs(forward @ up) < 1e-9 and up[2] > 0.5
        framing = [candidate for candidate in cameras if frames(candidate, target)]
        assert any(candidate is capture_camera for candidate in framing)
        assert np.linalg.norm(eye - target) <= min(np.linalg.norm(c.centre_world - target) for c in framing) + 1e-9
        width, height = Image.open(io.BytesIO(view.snapshot)).size
        assert frames(bcf_camera(camera, width, height), target)


def frames(camera: Camera, point) -> bool:
    pixels, depth = camera.project(np.asarray(point)[None, :])
    return bool(depth[0] > 0 and camera.in_image(pixels)[0])


def bcf_camera(camera, width: int, height: int) -> Camera:
    """A pinhole camera of the BCF viewpoint: its eye, direction, up and vertical field of view."""
    eye = np.array([camera.camera_view_point.x, camera.camera_view_point.y, camera.camera_view_point.z])
    forward = np.array([camera.camera_direction.x, camera.camera_direction.y, camera.camera_direction.z])
    up = np.array([camera.camera_up_vector.x, camera.camera_up_vector.y, camera.camera_up_vector.z])
    focal = 0.5 * height / np.tan(np.radians(camera.field_of_view) / 2)
    return Camera("bcf", "PINHOLE", width, height, np.array([focal, focal, width / 2, height / 2]),
                  cam_from_world_look_at(eye, eye + forward, up))


@pytest.mark.slow
def test_each_snapshot_is_the_photo_with_its_elements_highlighted(out_of_sequence, cameras):
    _, _, topics, _ = out_of_sequence
    for topic in topics.values():
        (view,) = topic.viewpoints.values()
        image = np.asarray(Image.open(io.BytesIO(view.snapshot)).convert("RGB")).astype(int)
        assert image.shape == (cameras[0].height, cameras[0].width, 3)
        assert tuple(image[0, 0]) == PHOTO_COLOR
        highlighted = np.all(image != PHOTO_COLOR, axis=2)
        assert 0.001 < highlighted.mean() < 0.5
        # Filled with the topic's colour at part opacity, outlined in it.
        assert np.any(np.all(image == TOPIC_COLORS[topic.topic.topic_type], axis=2))


@pytest.mark.slow
def test_the_report_names_the_bcf_and_it_is_a_file_of_the_report_set(out_of_sequence):
    report, _, _, _ = out_of_sequence
    content = json.loads((report / "report.json").read_text())
    assert content["bcf"] == {"file": "progress.bcf", "topics": 3, "out_of_sequence": 1, "behind_schedule": 2}
    assert os.readlink(report / "progress.bcf") == ".workface-report/progress.bcf"


@pytest.mark.slow
def test_a_capture_without_issues_gives_a_bcf_without_topics_and_asks_for_the_date(corner, planned, cameras,
                                                                                  tmp_path):
    report = capture(corner, planned, cameras, tmp_path, sorted(task_ids(planned, 1)))
    assert bcf.bcfxml.load(report / "progress.bcf").topics == {}
    content = json.loads((report / "report.json").read_text())
    assert content["bcf"]["topics"] == 0
    assert any("no behind-schedule topics" in warning and "--date" in warning for warning in content["warnings"])


@pytest.mark.parametrize("options, message", [
    (["--photos", "."], "--photos are drawn behind the BCF snapshots: give --bcf too"),
    (["--bcf", "--photos", "absent"], "photo folder not found: absent"),
])
def test_photos_without_bcf_or_a_missing_photo_folder_are_refused_before_any_work(corner, tmp_path, capsys,
                                                                                   options, message):
    assert main(["detect", str(corner[0]), "--cloud", "absent.ply", "--cameras", "absent.json",
                 "-o", str(tmp_path / "report"), *options]) == 2
    assert capsys.readouterr().err.strip() == f"workface: error: {message}"
    assert not (tmp_path / "report").exists()


def test_without_photos_the_elements_are_drawn_over_the_model_in_grey(planned, cameras):
    chosen = sorted(task_ids(planned, 3))
    view = snapshot_view(cameras, np.mean([element.centroid for element in planned if element.id in chosen], axis=0))
    assert view.from_capture
    image = png_pixels(SnapshotPainter(planned).png(view, chosen, HIGHLIGHT))
    assert tuple(image[0, 0]) == BACKGROUND
    grey = (image[..., 0] == image[..., 1]) & (image[..., 1] == image[..., 2]) & (image[..., 0] <= MODEL_GREYS[1])
    assert grey.mean() > 0.01
    assert np.all(image == HIGHLIGHT, axis=2).any()


def test_a_photo_that_cannot_be_read_is_named_and_the_model_drawn_instead(planned, cameras, tmp_path):
    painter = SnapshotPainter(planned, tmp_path)
    view = snapshot_view(cameras, planned[0].centroid)
    image = png_pixels(painter.png(view, [planned[0].id]))
    assert tuple(image[0, 0]) == BACKGROUND
    assert list(painter.unreadable_photos) == [view.camera.image_name]
    assert "image not found" in painter.unreadable_photos[view.camera.image_name]


def test_when_no_camera_frames_the_elements_the_nearest_is_turned_towards_them(planned, cameras):
    target = planned[0].centroid
    away = [camera.with_pose(cam_from_world_look_at(camera.centre_world, 2 * camera.centre_world - target))
            for camera in cameras]
    view = snapshot_view(away, target)
    nearest = min(range(len(away)), key=lambda index: np.linalg.norm(away[index].centre_world - target))
    assert not view.from_capture and view.capture_index == nearest
    np.testing.assert_allclose(view.camera.centre_world, away[nearest].centre_world, atol=1e-9)
    pixels, _ = view.camera.project(target[None, :])
    np.testing.assert_allclose(pixels[0], view.camera.principal_point, atol=1e-6)


def png_pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
