"""The Workface_Progress property set: detected progress written into the IFC (no Blender needed)."""

import datetime
import math
import shutil

import pytest

from workface.errors import WorkfaceError
from workface.ifc_tools import model_io
from workface.ifc_tools.elements import physical_elements
from workface.ifc_tools.progress_pset import (
    PROGRESS_PSET,
    ElementProgress,
    read_progress,
    read_progress_date,
    write_progress,
)


@pytest.fixture()
def model(tmp_path, sample_dir):
    path = tmp_path / "cmu_corner.ifc"
    shutil.copy(sample_dir / "cmu_corner.ifc", path)
    return model_io.open_ifc(path)


def test_progress_survives_a_save_and_reload(model, tmp_path):
    first, second = physical_elements(model)[:2]
    written = write_progress(model, [ElementProgress(first.GlobalId, 0.8, True, 3),
                                     ElementProgress(second.GlobalId, 0.1, False, 3)], date=datetime.date(2026, 5, 4))
    assert written == 2
    path = model_io.save_ifc_atomic(model, tmp_path / "out.ifc")
    reloaded = model_io.open_ifc(path)
    progress = read_progress(reloaded.by_guid(first.GlobalId))
    assert progress == ElementProgress(first.GlobalId, 0.8, True, 3)
    assert read_progress(reloaded.by_guid(second.GlobalId)).detected is False
    assert read_progress_date(reloaded.by_guid(first.GlobalId)) == datetime.date(2026, 5, 4)


def test_rewriting_keeps_one_pset_per_element(model):
    element = physical_elements(model)[0]
    write_progress(model, [ElementProgress(element.GlobalId, 0.5, True, 2)])
    write_progress(model, [ElementProgress(element.GlobalId, 0.9, True, 4)])
    psets = [r.RelatingPropertyDefinition for r in element.IsDefinedBy
             if r.is_a("IfcRelDefinesByProperties") and r.RelatingPropertyDefinition.Name == PROGRESS_PSET]
    assert len(psets) == 1
    assert read_progress(element).evaluated_step == 4


def test_not_visible_elements_have_no_probability_value(model):
    element = physical_elements(model)[0]
    write_progress(model, [ElementProgress(element.GlobalId, 0.7, True, 2)])
    write_progress(model, [ElementProgress(element.GlobalId, math.nan, False, 3)])
    progress = read_progress(element)
    assert math.isnan(progress.probability)
    assert progress.detected is False


def test_unknown_element_is_a_user_error(model):
    with pytest.raises(WorkfaceError, match="not in the IFC"):
        write_progress(model, [ElementProgress("0000000000000000000000", 0.5, True, 1)])


def test_elements_without_progress_read_as_none(model):
    assert read_progress(physical_elements(model)[0]) is None
