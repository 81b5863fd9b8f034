"""How well photos without poses registered, in report.json's ``registration``; EXIF focal lengths as COLMAP priors."""

import cv2
import numpy as np
import pycolmap
import pytest
from PIL import Image

from workface.cli.run import registration_line
from workface.core.cameras.camera import Camera
from workface.core.io.camera_files import reconstruction_from_cameras
from workface.core.io.cloud_files import PointCloud
from workface.core.reconstruction import sfm
from workface.core.registration.alignment import AlignmentResult
from workface.core.transforms import Rigid3, Similarity
from workface.jobs.reconstruct import ReconstructionResult
from workface.jobs.run import registration_summary

WIDTH, HEIGHT = 320, 240
#: EXIF 35 mm equivalent focal lengths of the test photos: two zoom settings and a broken tag (1 mm).
WIDE, ZOOMED, BROKEN = 26, 52, 1
#: The photos: name -> FocalLengthIn35mmFilm (None: a PNG without EXIF).
PHOTOS = {"a_wide.jpg": WIDE, "b_wide.jpg": WIDE, "c_zoomed.jpg": ZOOMED, "d_zoomed.jpg": ZOOMED,
          "e_broken.jpg": BROKEN, "f_plain.png": None}


def pixels_from_35mm(focal_35mm: float) -> float:
    """The focal length in pixels a 35 mm equivalent one means for a WIDTH x HEIGHT photo (the CIPA rule)."""
    return focal_35mm / 43.27 * np.hypot(WIDTH, HEIGHT)


def write_photos(folder, photos: dict) -> None:
    """Overlapping crops of one textured scene, JPEGs carrying EXIF FocalLength and FocalLengthIn35mmFilm."""
    rng = np.random.default_rng(7)
    scene = cv2.GaussianBlur(rng.uniform(0, 255, (HEIGHT + 60, WIDTH + 120, 3)).astype(np.uint8), (0, 0), 1.5)
    for index, (name, focal_35mm) in enumerate(photos.items()):
        crop = Image.fromarray(scene[10 * (index % 3):10 * (index % 3) + HEIGHT, 20 * index:20 * index + WIDTH])
        if focal_35mm is None:
            crop.save(folder / name)
            continue
        exif = Image.Exif()
        camera_settings = exif.get_ifd(0x8769)
        camera_settings[0x920A] = 4.2  # FocalLength, mm
        camera_settings[0xA405] = focal_35mm  # FocalLengthIn35mmFilm
        crop.save(folder / name, exif=exif, quality=95)


@pytest.fixture(scope="module")
def photo_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("exif_photos")
    write_photos(folder, PHOTOS)
    return folder


@pytest.fixture(scope="module")
def extracted(photo_dir, tmp_path_factory):
    """The photos' COLMAP database after Workface's feature extraction and matching: ``{image name: camera}``."""
    database_path = tmp_path_factory.mktemp("exif_database") / "database.db"
    sfm.extract_and_match(photo_dir, sfm.list_images(photo_dir), database_path)
    with pycolmap.Database.open(database_path) as database:
        return {image.name: database.read_camera(image.camera_id) for image in database.read_all_images()}


def test_colmap_reads_the_35mm_equivalent_focal_length_of_the_photos_exif(photo_dir):
    readings = sfm.exif_focal_lengths(photo_dir, ["a_wide.jpg", "c_zoomed.jpg", "f_plain.png"])
    assert readings["a_wide.jpg"] == (pytest.approx(pixels_from_35mm(WIDE)), WIDTH)
    assert readings["c_zoomed.jpg"] == (pytest.approx(pixels_from_35mm(ZOOMED)), WIDTH)
    assert readings["f_plain.png"] == (None, WIDTH)


@pytest.mark.slow
def test_an_exif_focal_length_is_the_prior_of_the_camera_its_photos_share(extracted):
    wide = extracted["a_wide.jpg"]
    assert extracted["b_wide.jpg"].camera_id == wide.camera_id
    assert wide.has_prior_focal_length
    assert wide.mean_focal_length() == pytest.approx(pixels_from_35mm(WIDE))


@pytest.mark.slow
def test_photos_zoomed_differently_get_a_camera_each_with_its_own_prior(extracted):
    zoomed = extracted["c_zoomed.jpg"]
    assert zoomed.camera_id != extracted["a_wide.jpg"].camera_id
    assert extracted["d_zoomed.jpg"].camera_id == zoomed.camera_id
    assert zoomed.has_prior_focal_length
    assert zoomed.mean_focal_length() == pytest.approx(pixels_from_35mm(ZOOMED))


@pytest.mark.slow
def test_an_implausible_exif_focal_length_is_no_prior(extracted):
    broken = extracted["e_broken.jpg"]
    assert not broken.has_prior_focal_length
    # COLMAP's start for an unknown focal length, not the 9 px of the tag.
    assert broken.mean_focal_length() == pytest.approx(1.2 * WIDTH)


@pytest.mark.slow
def test_a_photo_without_exif_gets_a_camera_whose_focal_length_is_estimated(extracted):
    plain = extracted["f_plain.png"]
    assert plain.camera_id not in {extracted[name].camera_id for name in PHOTOS if name != "f_plain.png"}
    assert not plain.has_prior_focal_length


def test_each_camera_group_says_where_its_focal_length_comes_from(photo_dir):
    groups = sfm.camera_groups(photo_dir, sfm.list_images(photo_dir))
    sources = {tuple(group.image_names): (group.focal_source, group.exif_focal_length) for group in groups}
    assert sources == {("a_wide.jpg", "b_wide.jpg"): ("exif", pytest.approx(pixels_from_35mm(WIDE))),
                       ("c_zoomed.jpg", "d_zoomed.jpg"): ("exif", pytest.approx(pixels_from_35mm(ZOOMED))),
                       ("e_broken.jpg",): ("estimated", pytest.approx(pixels_from_35mm(BROKEN))),
                       ("f_plain.png",): ("estimated", None)}


def test_a_focal_length_is_plausible_between_a_fifth_and_twenty_times_the_longest_side():
    assert sfm.plausible_focal_length(480.0, 640)
    assert not sfm.plausible_focal_length(0.0, 640)
    assert not sfm.plausible_focal_length(100.0, 640)
    assert not sfm.plausible_focal_length(20_000.0, 640)


def reconstruction_of(registered: dict[str, float]) -> ReconstructionResult:
    """An SfM reconstruction in which the photos ``registered`` ({name: refined focal length, px}) have poses."""
    cameras = [Camera(name, "SIMPLE_RADIAL", WIDTH, HEIGHT, [focal, WIDTH / 2, HEIGHT / 2, 0.0],
                      Rigid3(np.eye(3), np.array([-0.1 * index, 0.0, 0.0])))
               for index, (name, focal) in enumerate(registered.items())]
    sparse = sfm.sparse_model(reconstruction_from_cameras(cameras), len(PHOTOS))
    return ReconstructionResult(PointCloud(np.eye(3) + [0.0, 0.0, 5.0]), cameras, sparse, "sfm", metric=False)


PLAN_ORDER_NOTE = "chose an alternative pose: its detections follow the plan order (fit 0.90, against 0.40)"


def an_alignment() -> AlignmentResult:
    return AlignmentResult(Similarity(2.5, np.eye(3), np.zeros(3)), 0.93, 0.0102, "automatic", 0.05,
                           warnings=(PLAN_ORDER_NOTE,), plan_order_fit=0.9)


@pytest.fixture(scope="module")
def summary(photo_dir):
    """The registration section of four of the six photos: the zoomed ones did not register."""
    registered = {"a_wide.jpg": 400.0, "b_wide.jpg": 400.0, "e_broken.jpg": 390.0, "f_plain.png": 385.0}
    return registration_summary(reconstruction_of(registered), an_alignment(), photo_dir, known_poses=False)


def test_the_registration_section_counts_the_photos_and_names_those_that_did_not_register(summary):
    assert (summary["poses"], summary["images"], summary["registered"]) == ("sfm", 6, 4)
    assert summary["not_registered"] == ["c_zoomed.jpg", "d_zoomed.jpg"]
    assert summary["warnings"][0] == "2 of 6 photos did not register: c_zoomed.jpg, d_zoomed.jpg"
    assert summary["metric"] is False


def test_the_registration_section_says_per_camera_where_the_focal_length_came_from(summary):
    by_source = {entry["focal_length_from"]: entry for entry in summary["cameras"]}
    assert len(summary["cameras"]) == 3
    assert by_source["exif"]["images"] == 2
    assert by_source["exif"]["focal_length_px"] == pytest.approx(400.0)
    assert by_source["exif"]["exif_focal_length_px"] == pytest.approx(pixels_from_35mm(WIDE))
    estimated = [entry for entry in summary["cameras"] if entry["focal_length_from"] == "estimated"]
    assert sorted(entry["exif_focal_length_px"] is None for entry in estimated) == [False, True]


def test_an_implausible_exif_focal_length_is_a_registration_warning(summary):
    assert any(warning.startswith("the EXIF focal length of e_broken.jpg, 9.2 px for a longest side of 320 px, "
                                  "is implausible") for warning in summary["warnings"])


def test_the_registration_section_carries_the_alignment_and_its_warnings(summary):
    assert summary["alignment"] == {"method": "automatic", "fitness": 0.93, "rmse_m": 0.0102, "scale": 2.5,
                                    "plan_order_fit": 0.9, "symmetric_turns_deg": []}
    assert summary["warnings"][-1] == PLAN_ORDER_NOTE


def test_known_cameras_give_every_focal_length_and_every_photo_registers(photo_dir):
    registered = {name: 400.0 for name in PHOTOS}
    summary = registration_summary(reconstruction_of(registered), an_alignment(), photo_dir, known_poses=True)
    assert summary["poses"] == "given" and summary["not_registered"] == []
    assert [entry["focal_length_from"] for entry in summary["cameras"]] == ["given"]


def test_the_terminal_line_gives_the_registered_share_the_reprojection_error_and_the_residual(summary):
    line = registration_line(summary | {"reprojection_error_px": 0.614})
    assert line == "registered 4 of 6 images, reprojection 0.61 px; alignment (automatic): fitness 0.930, RMSE 10.2 mm"


def test_the_terminal_line_says_when_the_photos_registered_on_affine_sift(summary):
    assert summary["features"] == "sift"
    line = registration_line(summary | {"features": "affine-sift"})
    assert line.startswith("registered 4 of 6 images on affine SIFT, reprojection")
