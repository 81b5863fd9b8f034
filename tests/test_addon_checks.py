"""The add-on's checks with the bpy module: the model checked against workface.ids in the Model panel, and a
detection that writes its issues as BCF, on the cmu_corner sample (10 CMUs, one per step; its work schedule
has one IfcTask per step) and on IfcOpenHouse (untagged, with elements lacking geometry or a material)."""

import io
import json
import shutil

import bcf.bcfxml
import bpy
import numpy as np
import pytest
from PIL import Image

from workface.addon import detection_flow, model_check_view, model_session
from workface.core.cameras.rigs import rig_preset
from workface.core.io.camera_files import write_cameras_json
from workface.core.io.cloud_files import PointCloud
from workface.core.synthetic.cloud import synthesize_cloud
from workface.ifc_tools import model_io
from workface.ifc_tools.model_check import check_model
from workface.jobs.detect import DetectionWarning, load_planned_elements

SPECIFICATIONS = ["Body geometry", "Material", "Plan step", "Steps are positive integers"]
PHOTO_COLOR = (40, 90, 160)


def open_in_scene(path):
    """A fresh scene with the IFC at ``path`` opened through the Model panel's operator."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.workface.open_ifc(filepath=str(path)) == {"FINISHED"}
    return bpy.context.scene


@pytest.fixture()
def scene(addon, tmp_path, sample_dir):
    """A fresh scene with cmu_corner (a copy in tmp_path) open."""
    path = tmp_path / "cmu_corner.ifc"
    shutil.copy(sample_dir / "cmu_corner.ifc", path)
    return open_in_scene(path)


@pytest.fixture()
def scene_without_schedule(addon, tmp_path, sample_dir):
    """cmu_corner without its work schedule's task outputs open: every element needs its plan step."""
    model = model_io.open_ifc(sample_dir / "cmu_corner.ifc")
    for rel in model.by_type("IfcRelAssignsToProduct"):
        model.remove(rel)
    return open_in_scene(model_io.save_ifc_atomic(model, tmp_path / "no_schedule.ifc", backup=False))


def objects_by_step(scene):
    return {obj.workface.step: obj for obj in model_session.current().element_objects(scene)}


def test_checking_needs_an_open_model(addon):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert not bpy.ops.workface.check_model.poll()


def test_cmu_corner_passes_every_specification_and_has_nothing_to_select(scene):
    assert bpy.ops.workface.check_model() == {"FINISHED"}
    checked = scene.workface.model_check
    assert [(item.name, item.applicable, item.failure_count) for item in checked] == [
        (name, 10, 0) for name in SPECIFICATIONS]
    assert model_check_view.verdict(scene) == "passes all 4 specifications"
    assert not bpy.ops.workface.select_check_failures.poll()


def test_an_element_untagged_in_the_scene_fails_the_plan_step_and_is_what_gets_selected(scene_without_schedule):
    scene = scene_without_schedule
    untagged = objects_by_step(scene)[4]
    untagged.workface.step = 0  # what undoing its tagging leaves: the object's tag is the truth
    assert bpy.ops.workface.check_model() == {"FINISHED"}
    failing = [item for item in scene.workface.model_check if item.failure_count]
    assert [(item.name, item.failure_count, item.applicable) for item in failing] == [("Plan step", 1, 10)]
    assert failing[0].global_ids == untagged.workface.global_id
    assert failing[0].instructions.startswith("Tag the element with Workface_Plan.Step")
    assert model_check_view.verdict(scene) == "fails 1 of 4 specifications"

    for obj in scene.objects:
        obj.select_set(obj is not untagged)
    assert bpy.ops.workface.select_check_failures(specification="Plan step") == {"FINISHED"}
    assert [obj for obj in scene.objects if obj.select_get()] == [untagged]
    assert bpy.context.view_layer.objects.active is untagged


def test_tagging_after_a_check_makes_it_out_of_date_until_the_next(scene_without_schedule):
    scene = scene_without_schedule
    ifc = model_session.current()
    untagged = objects_by_step(scene)[4]
    untagged.workface.step = 0
    assert bpy.ops.workface.check_model() == {"FINISHED"}
    assert not model_check_view.is_stale(ifc, scene)
    untagged.workface.step = 4
    assert model_check_view.is_stale(ifc, scene)
    assert bpy.ops.workface.check_model() == {"FINISHED"}
    assert not model_check_view.is_stale(ifc, scene)
    assert model_check_view.verdict(scene) == "passes all 4 specifications"


def test_an_untagged_element_that_a_task_builds_passes(scene):
    objects_by_step(scene)[4].workface.step = 0
    assert bpy.ops.workface.check_model() == {"FINISHED"}
    assert model_check_view.verdict(scene) == "passes all 4 specifications"
    steps = next(item for item in scene.workface.model_check if item.name == "Steps are positive integers")
    assert steps.applicable == 9, "the check saw the element untagged"


def test_ifc_open_house_fails_three_specifications_and_only_elements_with_objects_are_selected(addon, data_dir):
    scene = open_in_scene(data_dir / "IfcOpenHouse_IFC4.ifc")
    assert bpy.ops.workface.check_model() == {"FINISHED"}
    assert [(item.name, item.failure_count) for item in scene.workface.model_check] == [
        ("Body geometry", 6), ("Material", 36), ("Plan step", 40), ("Steps are positive integers", 0)]
    assert model_check_view.verdict(scene) == "fails 3 of 4 specifications"
    assert bpy.ops.workface.select_check_failures(specification="Material") == {"FINISHED"}
    by_id = model_session.current().objects_by_global_id(scene)
    no_material = set(model_check_view.failing_global_ids(scene, "Material"))
    assert {obj.workface.global_id for obj in scene.objects if obj.select_get()} == no_material & set(by_id)
    assert len(no_material - set(by_id)) == 6, "the six elements without body geometry have no object"
    assert bpy.ops.workface.select_check_failures() == {"FINISHED"}
    assert sum(obj.select_get() for obj in scene.objects) == len(by_id), "every element fails some specification"


def test_the_check_in_the_panel_agrees_with_workface_check_on_the_saved_file(scene_without_schedule, tmp_path):
    scene = scene_without_schedule
    objects = objects_by_step(scene)
    objects[2].workface.step, objects[7].workface.step = 0, 0
    assert bpy.ops.workface.check_model() == {"FINISHED"}
    saved = tmp_path / "saved.ifc"
    assert bpy.ops.workface.save_ifc(filepath=str(saved)) == {"FINISHED"}
    on_file = check_model(model_io.open_ifc(saved), saved)
    assert [(item.name, item.failure_count, item.global_ids.split()) for item in scene.workface.model_check] == [
        (result.name, len(result.failures), [failure.global_id for failure in result.failures])
        for result in on_file.specifications]


def test_opening_a_model_forgets_the_check_of_the_previous_one(scene):
    assert bpy.ops.workface.check_model() == {"FINISHED"}
    assert bpy.ops.workface.open_ifc(filepath=model_session.current().get_path(scene)) == {"FINISHED"}
    assert not scene.workface.model_checked and len(scene.workface.model_check) == 0


@pytest.fixture()
def photos(scene, tmp_path):
    """The group4 rig around cmu_corner: a photos folder with a plain photo per camera and cameras.json; the
    folder, the cameras and the planned elements."""
    planned = load_planned_elements(model_session.current().get_path(scene))
    boxes = np.array([element.bbox for element in planned])
    cameras = rig_preset("group4", np.stack([boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)])).cameras("test")
    folder = tmp_path / "photos"
    folder.mkdir()
    for camera in cameras:
        Image.new("RGB", (camera.width, camera.height), PHOTO_COLOR).save(folder / camera.image_name)
    write_cameras_json(cameras, folder / "cameras.json")
    return folder, cameras, planned


@pytest.fixture()
def capture(scene, photos):
    """cmu_corner re-tagged in the scene as two steps of five CMUs, four of the first built and one of the second
    (its old steps 1 to 4 and 6): the synthetic as-built cloud the photos would give, instead of a reconstruction.

    The one-task-per-step schedule no longer follows the tags, so detection takes the two steps as its tasks.
    Returns the photos folder, the cloud, its cameras and the GlobalId of the element built early.
    """
    folder, cameras, planned = photos
    for step, obj in objects_by_step(scene).items():
        obj.workface.step = 1 if step <= 5 else 2
    early = next(element.id for element in planned if element.step == 6)
    cloud = synthesize_cloud(planned, cameras, built_ids=[e.id for e in planned if e.step <= 4] + [early])
    return folder, PointCloud(cloud.points, cloud.colors, None), cameras, early


def test_write_bcf_is_off_by_default(scene, photos, tmp_path):
    assert not scene.workface.detection.write_bcf
    inputs = detection_flow.prepare(model_session.current(), scene, photos[0], None, tmp_path / "report")
    assert not inputs.write_bcf


def detect_and_apply(scene, capture, out_dir):
    """The Detect panel's detection on the capture's cloud, shown in the scene."""
    folder, cloud, cameras, _ = capture
    ifc = model_session.current()
    inputs = detection_flow.prepare(ifc, scene, folder, None, out_dir)
    with pytest.warns(DetectionWarning, match="the task states follow the steps"):
        result = detection_flow.detect(inputs, cloud, cameras)
    detection_flow.apply(ifc, scene, result)


@pytest.mark.slow
def test_detection_with_write_bcf_writes_the_out_of_sequence_element_as_a_topic_bcf_client_reads(scene, capture,
                                                                                                 tmp_path):
    early = capture[3]
    scene.workface.detection.write_bcf = True
    detect_and_apply(scene, capture, tmp_path / "report")

    props = scene.workface
    assert (props.current_step, props.step_count) == (1, 2)
    assert props.bcf_path == str(tmp_path / "report" / "progress.bcf")
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    assert report["bcf"] == {"file": "progress.bcf", "topics": 1, "out_of_sequence": 1, "behind_schedule": 0}
    assert props.bcf_topic_count == 1
    document = bcf.bcfxml.load(props.bcf_path)  # kept: the snapshots are read from its archive on use
    (topic,) = document.topics.values()
    assert topic.topic.topic_type == "Out of sequence"
    (view,) = topic.viewpoints.values()
    assert set(view.get_selected_guids()) == {early}
    snapshot = np.asarray(Image.open(io.BytesIO(view.snapshot)).convert("RGB"))
    assert np.all(snapshot == PHOTO_COLOR, axis=2).mean() > 0.5, "the photos folder is drawn behind the snapshot"

    scene.workface.detection.write_bcf = False
    detect_and_apply(scene, capture, tmp_path / "report")
    assert (props.bcf_path, props.bcf_topic_count) == ("", 0), "the Results panel names no BCF of an earlier run"
    assert "bcf" not in json.loads((tmp_path / "report" / "report.json").read_text())
