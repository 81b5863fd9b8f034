"""COLMAP's structure-less registration runs in a child process that is stopped at its deadline, and
gives back the model it mapped."""

import pickle
from pathlib import Path

import pytest
from render_fixtures import photos_without_cameras

from workface.core.reconstruction import sfm
from workface.core.reconstruction.affine_sift import affine_sift_matching, write_affine_sift
from workface.core.reconstruction.structure_less import OPTIONS_FILE, map_structure_less


@pytest.fixture(scope="module")
def around8_database(cmu_corner_around8_photos, tmp_path_factory) -> tuple[Path, Path]:
    """The photo folder of the around8 set without its cameras, and a COLMAP database of its affine SIFT matches."""
    work = tmp_path_factory.mktemp("around8_structure_less")
    photos = work / "photos"
    photos.mkdir()
    photos_without_cameras(cmu_corner_around8_photos, photos)
    names = sfm.list_images(photos)
    database = work / "database.db"
    sfm.extract_and_match(photos, names, database, quality="high")
    write_affine_sift(database, photos)
    sfm.match_features(database, len(names), affine_sift_matching())
    return photos, database


def _processes_naming(folder: Path) -> list[int]:
    """Ids of the processes whose command line names ``folder``."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and str(folder) in (entry / "cmdline").read_bytes().decode(errors="replace"):
                found.append(int(entry.name))
        except OSError:
            continue
    return found


def test_a_mapping_past_its_deadline_is_stopped_and_its_process_ends(around8_database, tmp_path):
    photos, database = around8_database
    model_dir = tmp_path / "structure-less"
    with pytest.raises(TimeoutError):
        map_structure_less(database, photos, model_dir, sfm.mapping_options(8), deadline_s=0.0)
    assert _processes_naming(model_dir) == []
    assert not [path for path in model_dir.iterdir() if path.is_dir()]


def test_the_mapping_gives_back_its_largest_model(around8_database, tmp_path):
    photos, database = around8_database
    model = map_structure_less(database, photos, tmp_path / "structure-less", sfm.mapping_options(8),
                               deadline_s=300.0)
    assert model is not None
    assert sorted(image.name for image in model.images.values() if image.has_pose) == sfm.list_images(photos)
    assert model.compute_mean_reprojection_error() < 1.5


def test_the_mapping_reports_its_progress(around8_database, tmp_path):
    photos, database = around8_database
    stages = []
    map_structure_less(database, photos, tmp_path / "structure-less", sfm.mapping_options(8), deadline_s=300.0,
                       progress=lambda fraction, stage: stages.append((fraction, stage)))
    assert stages and all(0.0 <= fraction <= 1.0 for fraction, _ in stages)
    assert "from their matches alone" in stages[0][1]


def test_the_child_maps_with_the_structure_less_registration_on_and_leaves_the_callers_options_alone(
        around8_database, tmp_path):
    photos, database = around8_database
    options = sfm.mapping_options(8)
    map_structure_less(database, photos, tmp_path / "structure-less", options, deadline_s=300.0)
    assert options.structure_less_registration_fallback is False
    written = pickle.loads((tmp_path / "structure-less" / OPTIONS_FILE).read_bytes())
    assert written.structure_less_registration_fallback is True
