"""The add-on's plain functions, called without operators or panels, with the bpy module on cmu_corner.

They take the session's model (``model_session.current()``, the add-on's own model here: Bonsai is
not installed) as the ``IfcModel`` interface, as the operators do.
"""

import shutil
from pathlib import Path

import bpy
import pytest

from workface.addon import (
    detection_flow,
    model_session,
    photos,
    plan_derivation,
    simulated_photos,
    step_view,
    tagging,
)
from workface.addon.own_model import OwnModel
from workface.errors import WorkfaceError
from workface.ifc_tools import model_io, tags
from workface.ifc_tools.elements import physical_elements


@pytest.fixture()
def ifc(addon):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return model_session.current()


@pytest.fixture()
def model_path(tmp_path, sample_dir) -> Path:
    return shutil.copy(sample_dir / "cmu_corner.ifc", tmp_path / "cmu_corner.ifc")


@pytest.fixture()
def scene(ifc, model_path):
    """A fresh scene with cmu_corner loaded through the interface (10 objects, steps 1..10)."""
    assert ifc.load(bpy.context, str(model_path)) == (10, 0)
    # As after any operator: the new objects get their view layer entries (selection lives there).
    bpy.context.view_layer.update()
    return bpy.context.scene


def by_step(ifc, scene) -> list:
    return sorted(ifc.element_objects(scene), key=lambda o: o.workface.step)


def camera_object(scene, name="viewer"):
    obj = bpy.data.objects.new(name, bpy.data.cameras.new(name))
    scene.collection.objects.link(obj)
    return obj


def test_without_bonsai_the_session_works_on_its_own_model(ifc):
    assert isinstance(ifc, OwnModel) and ifc.owns_objects
    assert model_session.current() is ifc


def test_before_opening_there_is_no_model_and_the_error_says_where_to_open_one(ifc):
    scene = bpy.context.scene
    assert ifc.get(scene) is None and ifc.get_path(scene) is None
    assert ifc.element_objects(scene) == []
    with pytest.raises(WorkfaceError, match="open one in the Workface > Model panel"):
        ifc.require(scene)


def test_loaded_objects_map_to_the_model_entities(ifc, scene, model_path):
    model = ifc.get(scene)
    assert ifc.get_path(scene) == str(model_path)
    assert set(ifc.objects_by_global_id(scene)) == {element.GlobalId for element in physical_elements(model)}
    for obj in ifc.element_objects(scene):
        assert ifc.get_entity(obj).GlobalId == obj.workface.global_id
    assert ifc.get_entity(camera_object(scene)) is None


def test_save_as_moves_the_session_to_the_new_file_and_keeps_a_backup_when_overwriting(ifc, scene, tmp_path):
    model = ifc.get(scene)
    saved = tmp_path / "saved.ifc"
    assert ifc.save(scene, str(saved)) == saved
    assert ifc.get_path(scene) == str(saved) and ifc.get(scene) is model
    ifc.save(scene, str(saved))
    assert saved.with_suffix(".ifc.bak").is_file()


def test_reopened_from_the_scene_path_the_model_follows_the_object_tags(ifc, scene):
    first = by_step(ifc, scene)[0]
    first.workface.step = 7
    ifc.forget()  # what loading a .blend does: the file is read again on first use
    model = ifc.get(scene)
    assert tags.get_step(model.by_guid(first.workface.global_id)) == 7


def test_tagging_the_selection_skips_other_objects_and_takes_the_next_step(ifc, scene):
    chosen = by_step(ifc, scene)[:2]
    count, step = tagging.tag_selected_with_step(ifc, scene, [*chosen, camera_object(scene)])
    assert (count, step) == (2, 11)
    model = ifc.get(scene)
    assert [tags.get_step(model.by_guid(obj.workface.global_id)) for obj in chosen] == [11, 11]
    with pytest.raises(WorkfaceError, match="select the elements to tag first"):
        tagging.tag_selected_with_step(ifc, scene, [camera_object(scene, "other")], 3)


def test_new_material_appears_among_the_ifc_materials(ifc, scene):
    assert tagging.material_names(ifc, scene) == ["CMU"]
    assert tagging.tag_selected_with_material(ifc, scene, [by_step(ifc, scene)[0], camera_object(scene)], "Brick") == 1
    assert tagging.material_names(ifc, scene) == ["Brick", "CMU"]
    summary = tagging.summarize(ifc.element_objects(scene))
    assert summary.materials_line(1) == "Brick 1" and summary.materials_line(2) == "CMU 1"


def test_select_step_and_built_through(ifc, scene):
    view_layer = bpy.context.view_layer
    assert step_view.select_step(ifc, scene, view_layer, 4) == 1
    assert [o.workface.step for o in scene.objects if o.select_get()] == [4]
    assert view_layer.objects.active.workface.step == 4
    assert step_view.show_built_through(ifc, scene, 3) == (3, 7)
    assert step_view.show_built_through(ifc, scene, None) == (10, 0)


def test_derive_plan_from_geometry_tags_every_element(ifc, scene):
    tagged, step_count = plan_derivation.derive_plan(ifc, scene, "GEOMETRY")
    assert tagged == 10 and step_count >= 2
    model = ifc.get(scene)
    assert all(tags.get_step(model.by_guid(o.workface.global_id)) == o.workface.step
               for o in ifc.element_objects(scene))


def test_the_report_folder_defaults_to_one_next_to_the_ifc(ifc, scene, model_path):
    assert detection_flow.default_report_dir(ifc, scene) == str(model_path.parent / "cmu_corner_workface")


def test_missing_panel_inputs_are_user_errors(ifc, scene):
    with pytest.raises(WorkfaceError, match="import photos first"):
        detection_flow.start(ifc, scene)
    with pytest.raises(WorkfaceError, match="choose the photos folder first"):
        photos.import_chosen_photos(scene)
    with pytest.raises(WorkfaceError, match="choose an output folder"):
        simulated_photos.start(ifc, scene, [])
    with pytest.raises(WorkfaceError, match="select one or more camera objects"):
        simulated_photos.simulation_cameras(ifc, scene, by_step(ifc, scene), True, "group4", "test")


def test_simulation_cameras_from_a_rig_around_the_model(ifc, scene):
    cameras = simulated_photos.simulation_cameras(ifc, scene, [], False, "group4", "test")
    assert len(cameras) == 4 and all(camera.width == 640 for camera in cameras)


def test_the_simulator_reads_a_snapshot_with_the_object_tags(ifc, scene, tmp_path):
    last = by_step(ifc, scene)[-1]
    last.workface.step = 0
    snapshot = simulated_photos.snapshot_model(ifc, scene, tmp_path / "rendered")
    assert snapshot == tmp_path / "rendered" / ".workface-model.ifc"
    assert tags.get_step(model_io.open_ifc(snapshot).by_guid(last.workface.global_id)) is None
