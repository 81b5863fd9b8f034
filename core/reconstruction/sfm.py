"""Structure from motion with pycolmap on the CPU: features, matches, then a sparse model.

Two ways to a sparse model:

* known poses (the simulator, a robot that knows where it is): a ``pycolmap.Reconstruction``
  holding the given cameras is triangulated with ``pycolmap.triangulate_points``. Two-view
  tracks are kept, because with four images COLMAP's default throws most tracks away;
* unknown poses: ``pycolmap.incremental_mapping``, after which the model is in an arbitrary
  frame and scale (metric when the photos come from a calibrated rig, :mod:`workface.core.cameras.sensor_rig`).
  :func:`align_to_camera_centres` and :func:`align_to_control_points` bring it into the BIM
  frame; automatic registration of the dense cloud is in :mod:`workface.core.registration.alignment`.

The COLMAP database and models live in a work folder the caller owns.
"""

import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
import pycolmap

from workface.core.cameras.camera import Camera
from workface.core.io.camera_files import cameras_from_reconstruction
from workface.core.progress import ProgressCallback, report, subrange
from workface.core.reconstruction.affine_sift import affine_sift_matching, write_affine_sift
from workface.core.reconstruction.structure_less import map_structure_less
from workface.core.registration.alignment import similarity_umeyama
from workface.core.transforms import Similarity
from workface.errors import WorkfaceError

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
#: Above this many images, exhaustive matching gives way to sequential matching.
MAX_EXHAUSTIVE_IMAGES = 60
#: Longest image side fed to SIFT, per quality.
MAX_IMAGE_SIZE = {"low": 1600, "high": 4096}
MAX_FEATURES = {"low": 8192, "high": 16384}
#: The structure-less registration of the photos the mapping left out
#: (:mod:`~workface.core.reconstruction.structure_less`) is stopped after this many seconds plus
#: :data:`STRUCTURE_LESS_DEADLINE_FACTOR` times the mapping's own: where it ends, it takes about twice the
#: mapping's time (0.6 to 0.8 s against 0.3 s on 8 photos), plus the child's start.
STRUCTURE_LESS_DEADLINE_S = 30.0
STRUCTURE_LESS_DEADLINE_FACTOR = 4.0
#: The features the photos are matched again by, in turn, while the mapping leaves photos out
#: (:func:`map_photos_without_poses`), each with whether the photos are equalised first.
FALLBACK_FEATURES = {"affine-sift": False, "affine-sift-equalized": True}
#: How the features of ``SfmStats.features`` read in a sentence.
FEATURE_NAMES = {"sift": "SIFT", "affine-sift": "affine SIFT",
                 "affine-sift-equalized": "affine SIFT of the photos equalised"}
#: Focal lengths, in pixels per pixel of the longest image side, that a photo's EXIF is believed for: outside,
#: the field of view would be wider than about 136 degrees or narrower than about 3, so the tag is wrong.
PLAUSIBLE_FOCAL_RATIO = (0.2, 20.0)
#: Where a COLMAP camera's focal length comes from: the cameras given (or the rig config), the photos' EXIF
#: (a prior that bundle adjustment refines), or structure from motion alone.
FOCAL_SOURCES = ("given", "exif", "estimated")
#: Verified pairs whose matches lie on one plane, or that turned on the spot: no relative pose with depth.
PLANAR_CONFIGURATIONS = (pycolmap.TwoViewGeometryConfiguration.PLANAR,
                         pycolmap.TwoViewGeometryConfiguration.PANORAMIC,
                         pycolmap.TwoViewGeometryConfiguration.PLANAR_OR_PANORAMIC)
#: Pairs whose matches verified no geometry between the photos.
UNMATCHED_CONFIGURATIONS = (pycolmap.TwoViewGeometryConfiguration.UNDEFINED,
                            pycolmap.TwoViewGeometryConfiguration.DEGENERATE,
                            pycolmap.TwoViewGeometryConfiguration.WATERMARK)


@dataclass(frozen=True)
class SfmStats:
    """What the sparse model is worth.

    Attributes
    ----------
    num_images : int
        Images given.
    registered_images : list[str]
        Names of the images with a pose in the model.
    num_points : int
    mean_reprojection_error : float
        Pixels.
    mean_track_length : float
    track_length_histogram : dict[int, int]
        Number of points per track length.
    features : str
        What the images were matched by (:data:`FEATURE_NAMES`): ``sift``; ``affine-sift`` for photos too far
        apart for SIFT; ``affine-sift-equalized`` for those too of too little contrast, in a low sun
        (:func:`map_photos_without_poses`).
    structure_less_stopped_s : float or None
        Seconds after which COLMAP's structure-less registration of the photos the mapping left out
        was stopped (:func:`map_unknown_poses`), None when it ended or was not needed.
    """

    num_images: int
    registered_images: list[str]
    num_points: int
    mean_reprojection_error: float
    mean_track_length: float
    track_length_histogram: dict[int, int] = field(default_factory=dict)
    features: str = "sift"
    structure_less_stopped_s: float | None = None

    def to_dict(self) -> dict:
        return {"num_images": self.num_images, "registered_images": self.registered_images,
                "num_registered": len(self.registered_images), "num_points": self.num_points,
                "mean_reprojection_error_px": self.mean_reprojection_error,
                "mean_track_length": self.mean_track_length,
                "track_length_histogram": {str(k): v for k, v in sorted(self.track_length_histogram.items())},
                "features": self.features, "structure_less_stopped_s": self.structure_less_stopped_s}

    @classmethod
    def from_dict(cls, record: dict) -> "SfmStats":
        """The statistics :meth:`to_dict` wrote as ``record``."""
        return cls(num_images=record["num_images"], registered_images=list(record["registered_images"]),
                   num_points=record["num_points"], mean_reprojection_error=record["mean_reprojection_error_px"],
                   mean_track_length=record["mean_track_length"],
                   track_length_histogram={int(k): v for k, v in record["track_length_histogram"].items()},
                   features=record["features"], structure_less_stopped_s=record["structure_less_stopped_s"])


@dataclass(frozen=True)
class SparseModel:
    """A sparse SfM model.

    Attributes
    ----------
    reconstruction : pycolmap.Reconstruction
    cameras : list[Camera]
        The registered images, sorted by name, in the model's frame.
    points : (n, 3) float64
        3D points in the model's frame.
    colors : (n, 3) float64
        RGB in [0, 1].
    track_lengths : (n,) int64
    stats : SfmStats
    """

    reconstruction: pycolmap.Reconstruction
    cameras: list[Camera]
    points: np.ndarray
    colors: np.ndarray
    track_lengths: np.ndarray
    stats: SfmStats

    def transformed(self, transform: Similarity) -> "SparseModel":
        """The same model in another frame (the pycolmap reconstruction is transformed in place)."""
        self.reconstruction.transform(pycolmap.Sim3d(transform.scale, pycolmap.Rotation3d(transform.rotation),
                                                     transform.translation))
        return SparseModel(self.reconstruction, [c.in_frame(transform) for c in self.cameras],
                           transform.apply(self.points), self.colors, self.track_lengths, self.stats)


@dataclass(frozen=True)
class CameraGroup:
    """Images that become one COLMAP camera, and where its focal length comes from.

    Attributes
    ----------
    reader : pycolmap.ImageReaderOptions
        How COLMAP sets the camera up.
    image_names : list[str]
    focal_source : str
        One of :data:`FOCAL_SOURCES`.
    exif_focal_length : float or None
        Pixels: the EXIF focal length the images carry (the prior with ``focal_source == "exif"``,
        one found implausible and ignored with ``"estimated"``), None without one.
    """

    reader: pycolmap.ImageReaderOptions
    image_names: list[str]
    focal_source: str
    exif_focal_length: float | None = None

    @property
    def implausible_exif(self) -> bool:
        """Whether the images' EXIF focal length was ignored as implausible."""
        return self.focal_source == "estimated" and self.exif_focal_length is not None


def list_images(photo_dir: str | os.PathLike) -> list[str]:
    """Names of the image files in ``photo_dir`` (not recursive), sorted."""
    photo_dir = Path(photo_dir)
    if not photo_dir.is_dir():
        raise WorkfaceError(f"photo folder not found: {photo_dir}")
    names = sorted(p.name for p in photo_dir.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS)
    if not names:
        raise WorkfaceError(f"no images ({', '.join(IMAGE_EXTENSIONS)}) in {photo_dir}")
    return names


def read_image(path: Path) -> np.ndarray:
    """``(H, W, 3) uint8`` RGB image; WorkfaceError when missing or unreadable."""
    if not path.is_file():
        raise WorkfaceError(f"image not found: {path}")
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise WorkfaceError(f"cannot read image {path} (corrupt or not an image)")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def check_images(photo_dir: Path, image_names: list[str], cameras: list[Camera] | None) -> dict[str, tuple[int, int]]:
    """Check every image decodes and its size fits its camera; returns ``{name: (width, height)}``.

    Without cameras, images share cameras (one per EXIF focal length, :func:`camera_groups`) and so must share one size.
    """
    sizes = {}
    for name in image_names:
        height, width = read_image(photo_dir / name).shape[:2]
        sizes[name] = (width, height)
    if cameras is None:
        distinct = sorted(set(sizes.values()))
        if len(distinct) > 1:
            examples = ", ".join(f"{next(n for n, s in sizes.items() if s == size)} is {size[0]}x{size[1]}"
                                 for size in distinct[:3])
            raise WorkfaceError(f"images of different sizes under one camera ({examples}); "
                                f"give a cameras file with one camera per size")
        return sizes
    for camera in cameras:
        if sizes[camera.image_name] != (camera.width, camera.height):
            width, height = sizes[camera.image_name]
            raise WorkfaceError(f"{camera.image_name} is {width}x{height} but its camera says "
                                f"{camera.width}x{camera.height}")
    return sizes


def match_cameras_to_images(cameras: list[Camera], image_names: list[str]) -> list[Camera]:
    """The cameras, checked against the photo folder: each must name an image that is there."""
    missing = sorted({c.image_name for c in cameras} - set(image_names))
    if missing:
        shown = ", ".join(missing[:5]) + (" ..." if len(missing) > 5 else "")
        raise WorkfaceError(f"the cameras file names {len(missing)} image(s) not in the photo folder: {shown}")
    return sorted(cameras, key=lambda c: c.image_name)


def extract_and_match(photo_dir: Path, image_names: list[str], database_path: Path,
                      cameras: list[Camera] | None = None, quality: str = "low",
                      progress: ProgressCallback | None = None,
                      rig_configs: list[pycolmap.RigConfig] | None = None) -> None:
    """SIFT features and verified matches for ``image_names`` into a new COLMAP database.

    With known ``cameras`` their intrinsics are given to COLMAP (one COLMAP camera per distinct intrinsics);
    without, the images share a SIMPLE_RADIAL camera per EXIF focal length (:func:`camera_groups`). With
    ``rig_configs`` (:func:`workface.core.cameras.sensor_rig.read_rig_config`) each sensor is its own
    camera, with the config's intrinsics where it gives them, and the images are grouped into the
    rig's shots.
    """
    if quality not in MAX_IMAGE_SIZE:
        raise WorkfaceError(f"unknown quality {quality!r}; choose low or high")
    database_path.unlink(missing_ok=True)
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.max_image_size = MAX_IMAGE_SIZE[quality]
    extraction.sift.max_num_features = MAX_FEATURES[quality]
    extraction.num_threads = 2
    groups = camera_groups(photo_dir, image_names, cameras, rig_configs)
    for index, group in enumerate(groups):
        report(progress, 0.5 * index / len(groups), f"features: SIFT, camera {index + 1} of {len(groups)}")
        pycolmap.extract_features(database_path, photo_dir, image_names=group.image_names,
                                  camera_mode=pycolmap.CameraMode.SINGLE, reader_options=group.reader,
                                  extraction_options=extraction, device=pycolmap.Device.cpu)
        if group.implausible_exif:
            _drop_focal_prior(database_path, group)
    report(progress, 0.5, "features: matching")
    match_features(database_path, len(image_names), pycolmap.FeatureMatchingOptions())
    with pycolmap.Database.open(database_path) as database:
        if database.num_keypoints() == 0:
            raise WorkfaceError("no features found in the images (blank or textureless photos?)")
        if database.num_verified_image_pairs() == 0:
            raise WorkfaceError("no two images overlap: feature matching found no verified image pair")
        if rig_configs:
            pycolmap.apply_rig_config(_without_intrinsics(rig_configs), database)
    report(progress, 1.0, "features: done")


def match_features(database_path: Path, num_images: int, matching: pycolmap.FeatureMatchingOptions) -> None:
    """Match the database's features and verify the pairs: every pair of up to :data:`MAX_EXHAUSTIVE_IMAGES`
    images, neighbours in name order beyond."""
    # Geometric verification is RANSAC. COLMAP seeds each worker thread once, so which pairs a thread
    # verifies first changes the others' samples from run to run (8 photos: 1,586 to 1,627 inlier
    # matches, and 2 or 3 photos registered); a seed of the verification's own starts every pair's
    # RANSAC alike, on any number of threads.
    verification = pycolmap.TwoViewGeometryOptions()
    verification.ransac.random_seed = 0
    matching.num_threads = 2
    match = pycolmap.match_exhaustive if num_images <= MAX_EXHAUSTIVE_IMAGES else pycolmap.match_sequential
    match(database_path, matching_options=matching, verification_options=verification, device=pycolmap.Device.cpu)


def camera_groups(photo_dir: Path, image_names: list[str], cameras: list[Camera] | None = None,
                  rig_configs: list[pycolmap.RigConfig] | None = None) -> list[CameraGroup]:
    """The image groups that each become one COLMAP camera, with the reader options that set it up.

    Known ``cameras`` give their intrinsics (a group per distinct intrinsics). A rig gives a group
    per sensor, with the config's intrinsics where it has them. Otherwise the images are grouped by
    their EXIF focal length (:func:`exif_focal_lengths`), so that photos zoomed differently get
    cameras of their own: COLMAP takes a shared camera's prior from its first image. Without EXIF, or
    with an implausible one (:func:`plausible_focal_length`), SfM estimates the focal length.
    """
    if cameras is not None:
        return [CameraGroup(_reader(camera.model, camera.params), names, "given")
                for camera, names in _images_by_intrinsics(cameras, image_names)]
    if not rig_configs:
        readings = exif_focal_lengths(photo_dir, image_names)
        by_focal: dict[float | None, list[str]] = {}
        for name in image_names:
            focal = readings[name][0]
            by_focal.setdefault(None if focal is None else round(focal, 1), []).append(name)
        return [_exif_group(names, *readings[names[0]]) for names in by_focal.values()]
    from workface.core.cameras.sensor_rig import images_by_sensor

    sensors = [camera for config in rig_configs for camera in config.cameras]
    groups = []
    for index, names in enumerate(images_by_sensor(rig_configs, image_names)):
        intrinsics = sensors[index].camera if index < len(sensors) else None
        if intrinsics is None:
            groups.append(_exif_group(names, *exif_focal_lengths(photo_dir, names[:1])[names[0]]))
        else:
            groups.append(CameraGroup(_reader(intrinsics.model.name, intrinsics.params), names, "given"))
    return groups


def exif_focal_lengths(photo_dir: Path, image_names: list[str]) -> dict[str, tuple[float | None, int]]:
    """Each image's focal length in pixels from its EXIF, as COLMAP reads it (the 35 mm equivalent, or the
    focal length with the focal plane resolution or the sensor width of a known camera), None without one;
    with the image's longest side in pixels."""
    readings = {}
    for name in image_names:
        bitmap = pycolmap.Bitmap.read(str(photo_dir / name), as_rgb=False)
        readings[name] = ((None, 0) if bitmap is None
                          else (bitmap.exif_focal_length(), max(bitmap.width, bitmap.height)))
    return readings


def plausible_focal_length(focal_length: float, longest_side: int) -> bool:
    """Whether a focal length (pixels) fits a photo of ``longest_side`` pixels (:data:`PLAUSIBLE_FOCAL_RATIO`)."""
    low, high = PLAUSIBLE_FOCAL_RATIO
    return bool(low * longest_side <= focal_length <= high * longest_side)


def _exif_group(names: list[str], focal_length: float | None, longest_side: int) -> CameraGroup:
    """A camera of unknown intrinsics, its focal length from ``focal_length`` (EXIF) when plausible."""
    if focal_length is None:
        return CameraGroup(pycolmap.ImageReaderOptions(), names, "estimated")
    source = "exif" if plausible_focal_length(focal_length, longest_side) else "estimated"
    return CameraGroup(pycolmap.ImageReaderOptions(), names, source, float(focal_length))


def _drop_focal_prior(database_path: Path, group: CameraGroup) -> None:
    """Give the group's camera COLMAP's start for an unknown focal length instead of its implausible EXIF one."""
    reader = pycolmap.ImageReaderOptions()
    with pycolmap.Database.open(database_path) as database:
        camera = database.read_camera(database.read_image_with_name(group.image_names[0]).camera_id)
        params = np.array(camera.params)
        params[camera.focal_length_idxs()] = reader.default_focal_length_factor * max(camera.width, camera.height)
        camera.params = params
        camera.has_prior_focal_length = False
        database.update_camera(camera)


def _reader(model: str, params) -> pycolmap.ImageReaderOptions:
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = model
    reader.camera_params = ",".join(f"{float(p)!r}" for p in params)
    return reader


def _without_intrinsics(rig_configs: list[pycolmap.RigConfig]) -> list[pycolmap.RigConfig]:
    """The configs with their intrinsics dropped: those already set up the cameras, with the image sizes
    the config lacks, and COLMAP would replace the cameras by the config's size-less ones."""
    stripped = []
    for config in rig_configs:
        cameras = []
        for camera in config.cameras:
            copy = pycolmap.RigConfigCamera(ref_sensor=camera.ref_sensor, image_prefix=camera.image_prefix)
            copy.cam_from_rig = camera.cam_from_rig
            cameras.append(copy)
        stripped.append(pycolmap.RigConfig(cameras=cameras))
    return stripped


def _images_by_intrinsics(cameras: list[Camera], image_names: list[str]) -> list[tuple[Camera, list[str]]]:
    """Images grouped by identical intrinsics, so each group becomes one COLMAP camera."""
    by_name = {c.image_name: c for c in cameras}
    groups: dict[tuple, tuple[Camera, list[str]]] = {}
    for name in image_names:
        camera = by_name[name]
        key = (camera.model, camera.width, camera.height, tuple(camera.params))
        groups.setdefault(key, (camera, []))[1].append(name)
    return list(groups.values())


def mapping_options(num_images: int) -> pycolmap.IncrementalPipelineOptions:
    """COLMAP's incremental options, keeping two-view tracks (most tracks with a handful of images),
    without the structure-less registration, which :func:`map_unknown_poses` runs under a deadline."""
    options = pycolmap.IncrementalPipelineOptions()
    options.triangulation.ignore_two_view_tracks = False
    options.structure_less_registration_fallback = False
    options.num_threads = 2
    options.random_seed = 0
    if num_images < 10:
        options.mapper.init_min_num_inliers = 50
    return options


def triangulate_known_poses(cameras: list[Camera], photo_dir: Path, database_path: Path, model_dir: Path,
                            progress: ProgressCallback | None = None) -> SparseModel:
    """Triangulate the matches with the given, fixed poses."""
    report(progress, 0.0, "sparse: triangulating with known poses")
    with pycolmap.Database.open(database_path) as database:
        reconstruction = _posed_reconstruction(database, cameras)
    model_dir.mkdir(parents=True, exist_ok=True)
    reconstruction = pycolmap.triangulate_points(reconstruction, database_path, photo_dir, model_dir,
                                                 options=mapping_options(len(cameras)))
    report(progress, 1.0, "sparse: done")
    return sparse_model(reconstruction, len(cameras), cameras)


def _posed_reconstruction(database: pycolmap.Database, cameras: list[Camera]) -> pycolmap.Reconstruction:
    """The database's rigs, cameras, frames and images, posed with the known ``cam_from_world``.

    Built from the database, not from the cameras alone, so that the ids COLMAP assigned during
    feature extraction (cameras, rigs, frames, images) are the ones the triangulator finds.
    """
    by_name = {c.image_name: c for c in cameras}
    reconstruction = pycolmap.Reconstruction()
    for intrinsics in database.read_all_cameras():
        reconstruction.add_camera(intrinsics)
    for rig in database.read_all_rigs():
        reconstruction.add_rig(rig)
    for image in database.read_all_images():
        camera = by_name[image.name]
        frame = database.read_frame(image.frame_id)
        # Each rig is trivial (one camera, its reference sensor), so rig_from_world is cam_from_world.
        frame.rig_from_world = pycolmap.Rigid3d(camera.cam_from_world.matrix[:3])
        reconstruction.add_frame(frame)
        reconstruction.add_image(image)
    return reconstruction


def map_unknown_poses(num_images: int, photo_dir: Path, database_path: Path, model_dir: Path,
                      progress: ProgressCallback | None = None,
                      rig_configs: list[pycolmap.RigConfig] | None = None) -> SparseModel:
    """Incremental SfM; keeps the largest model and fails clearly when fewer than 2 images register.

    Where the mapping leaves images out, it is run again with COLMAP's structure-less registration
    (:func:`~workface.core.reconstruction.structure_less.map_structure_less`), stopped at a deadline
    (:data:`STRUCTURE_LESS_DEADLINE_S`), and its model is kept when it registers more.

    With the ``rig_configs`` the database was set up with, the rig's calibration is held fixed
    (and the intrinsics, where the config gives them for every sensor), so the model is metric.
    """
    options = mapping_options(num_images)
    if rig_configs:
        options.ba_refine_sensor_from_rig = False
        if all(camera.camera is not None for config in rig_configs for camera in config.cameras):
            options.ba_refine_focal_length = False
            options.ba_refine_extra_params = False
    report(progress, 0.0, "sparse: incremental mapping")
    model_dir.mkdir(parents=True, exist_ok=True)
    registered = [0]
    raised: list[BaseException] = []

    def next_image() -> None:
        # COLMAP calls this from its mapper: what the progress callback raises (a stop asked for)
        # must not unwind through COLMAP's C++, so it is raised once the mapping has returned.
        registered[0] += 1
        try:
            report(progress, min(registered[0] / max(num_images, 1), 0.95),
                   f"sparse: registered {registered[0] + 1} images")
        except BaseException as error:
            raised.append(error)

    started = time.monotonic()
    models = pycolmap.incremental_mapping(database_path, photo_dir, model_dir, options=options,
                                          next_image_callback=next_image)
    if raised:
        raise raised[0]
    reconstruction = max(models.values(), key=lambda r: r.num_reg_images(), default=None)
    stopped_after = None
    if reconstruction is None or reconstruction.num_reg_images() < num_images:
        deadline = STRUCTURE_LESS_DEADLINE_S + STRUCTURE_LESS_DEADLINE_FACTOR * (time.monotonic() - started)
        try:
            structure_less = map_structure_less(database_path, photo_dir, model_dir / "structure-less", options,
                                                deadline, subrange(progress, 0.95, 1.0))
        except TimeoutError:
            structure_less, stopped_after = None, deadline
        if structure_less is not None and (reconstruction is None
                                           or structure_less.num_reg_images() > reconstruction.num_reg_images()):
            reconstruction = structure_less
    if reconstruction is None:
        raise unmapped_error(database_path, num_images)
    if reconstruction.num_reg_images() < 2:
        raise WorkfaceError(f"structure from motion registered only {reconstruction.num_reg_images()} image(s); need 2")
    report(progress, 1.0, "sparse: done")
    model = sparse_model(reconstruction, num_images)
    return replace(model, stats=replace(model.stats, structure_less_stopped_s=stopped_after))


def map_photos_without_poses(num_images: int, photo_dir: Path, database_path: Path, model_dir: Path,
                             progress: ProgressCallback | None = None,
                             rig_configs: list[pycolmap.RigConfig] | None = None) -> SparseModel:
    """Incremental SfM (:func:`map_unknown_poses`) on the database's SIFT matches and, while photos are left
    out, again on :data:`FALLBACK_FEATURES`: the model that registers the most photos (the first such), its
    ``stats.features`` naming the features it was mapped from.

    Photos far apart around the work (45 degrees, say) share too few SIFT matches to start a model, and
    ASIFT costs about 13 SIFTs, so it is only run where SIFT fell short; ASIFT of the photos equalised
    (:func:`~workface.core.reconstruction.affine_sift.equalized`) only where ASIFT fell short too, as in a
    low sun. The database is left with the features the mapping last ran on. Raises WorkfaceError, saying
    why, when none registers 2 photos.
    """
    best, failure = None, None
    stages = ("sift", *FALLBACK_FEATURES)
    for number, features in enumerate(stages):
        share = subrange(progress, number / len(stages), (number + 1) / len(stages))
        if features in FALLBACK_FEATURES:
            report(share, 0.0, f"sparse: photos left out; matching them again with {FEATURE_NAMES[features]}")
            write_affine_sift(database_path, photo_dir, subrange(share, 0.0, 0.7), FALLBACK_FEATURES[features])
            match_features(database_path, num_images, affine_sift_matching())
            share = subrange(share, 0.7, 1.0)
        try:
            model = map_unknown_poses(num_images, photo_dir, database_path, model_dir / features, share, rig_configs)
        except WorkfaceError as error:
            failure = error
            continue
        if best is None or len(model.stats.registered_images) > len(best.stats.registered_images):
            best = replace(model, stats=replace(model.stats, features=features))
        if len(best.stats.registered_images) == num_images:
            break
    if best is None:
        raise failure
    report(progress, 1.0, "sparse: done")
    return best


def unmapped_error(database_path: Path, num_images: int) -> WorkfaceError:
    """Why incremental mapping started no model, from the verified image pairs in the database: how many
    pairs matched, the most matches a pair has, how many matched on one plane only, and what photos would do.

    A pair matched on one plane only (:data:`PLANAR_CONFIGURATIONS`) starts no model here: on 8 photos
    of cmu_corner 45 degrees apart around it at 640 x 480, 2 of the 8 neighbouring pairs match 17 and 18
    points (the ground at a grazing view changes shape with the direction, and the blocks are plain),
    photos 135 degrees apart match 45 to 66 points of the ground between them, and no third photo sees
    those points; affine SIFT (:func:`map_photos_without_poses`) matches such photos.
    """
    with pycolmap.Database.open(database_path) as database:
        _, geometries = database.read_two_view_geometries()
    matched = [geometry for geometry in geometries
               if geometry.config not in UNMATCHED_CONFIGURATIONS and len(geometry.inlier_matches)]
    planar = sum(geometry.config in PLANAR_CONFIGURATIONS for geometry in matched)
    most = max((len(geometry.inlier_matches) for geometry in matched), default=0)
    found = (f"feature matching verified {len(matched)} of the {num_images * (num_images - 1) // 2} image pairs"
             + (f" (at most {most} matches a pair, {planar} of the pairs only on one plane such as the ground)"
                if matched else ""))
    return WorkfaceError(f"structure from motion failed: fewer than 2 images could be registered: {found}; "
                         f"neighbouring photos are too far apart, or see too little texture, to share points. "
                         f"Take a photo every 10-15 degrees around the work (or every metre along it), each "
                         f"overlapping the last by most of the frame, or give the cameras (--cameras)")


def sparse_model(reconstruction: pycolmap.Reconstruction, num_images: int,
                 cameras: list[Camera] | None = None) -> SparseModel:
    """Gather the points, cameras and statistics of a reconstruction.

    ``cameras`` (the known ones) are kept as given instead of being read back from the model.
    """
    point_ids = sorted(reconstruction.points3D)
    points = np.array([reconstruction.points3D[i].xyz for i in point_ids], dtype=np.float64).reshape(-1, 3)
    colors = np.array([reconstruction.points3D[i].color for i in point_ids], dtype=np.float64).reshape(-1, 3) / 255
    track_lengths = np.array([reconstruction.points3D[i].track.length() for i in point_ids], dtype=np.int64)
    registered = sorted(reconstruction.images[i].name for i in reconstruction.reg_image_ids())
    lengths, counts = np.unique(track_lengths, return_counts=True)
    stats = SfmStats(
        num_images=num_images,
        registered_images=registered,
        num_points=len(point_ids),
        mean_reprojection_error=float(reconstruction.compute_mean_reprojection_error()) if point_ids else float("nan"),
        mean_track_length=float(track_lengths.mean()) if point_ids else 0.0,
        track_length_histogram={int(k): int(v) for k, v in zip(lengths, counts)},
    )
    return SparseModel(reconstruction, cameras or estimated_cameras(reconstruction, num_images),
                       points, colors, track_lengths, stats)


def estimated_cameras(reconstruction: pycolmap.Reconstruction, num_images: int) -> list[Camera]:
    """The cameras structure from motion estimated, refused as its own failure where they are implausible.

    The camera checks (:class:`~workface.core.cameras.camera.Camera`) speak of a camera file; here the
    intrinsics are SfM's, and what makes them implausible is too few views to calibrate the lens: 8 photos
    45 degrees apart in the evening light, 2 of them registered, gave radial distortions from k1 = -0.07,
    which folds the image over at 83 % of the way to its corners, to k1 = 13.9.
    """
    try:
        return cameras_from_reconstruction(reconstruction)
    except WorkfaceError as error:
        raise WorkfaceError(f"structure from motion estimated implausible cameras from the "
                            f"{reconstruction.num_reg_images()} of {num_images} photos it registered, too few "
                            f"overlapping views to calibrate the lens: {error}. Take more photos, each overlapping "
                            f"the last by most of the frame, or give the cameras (--cameras)") from error


def align_to_camera_centres(model: SparseModel, centres_world: dict[str, np.ndarray],
                            max_error: float = 0.05) -> Similarity:
    """Similarity from the model frame to the BIM frame from known camera centres.

    Parameters
    ----------
    centres_world : dict of image name -> (3,) float64
        Camera centres in the BIM frame, for at least 3 registered images.
    max_error : float
        RANSAC inlier threshold on the centres, metres.
    """
    names = [name for name in model.stats.registered_images if name in centres_world]
    if len(names) < 3:
        raise WorkfaceError("aligning by camera centres needs 3 registered images with known centres, "
                            f"have {len(names)}")
    ransac = pycolmap.RANSACOptions()
    ransac.max_error = max_error
    sim = pycolmap.align_reconstruction_to_locations(
        model.reconstruction, names, np.array([centres_world[n] for n in names], dtype=np.float64), 3, ransac)
    if sim is None:
        raise WorkfaceError("the camera centres do not fit the SfM model (no similarity within "
                            f"{max_error * 100:.0f} cm)")
    return Similarity(float(sim.scale), np.array(sim.rotation.matrix()), np.array(sim.translation, dtype=np.float64))


def align_to_control_points(model: SparseModel,
                            control_points: list[tuple[np.ndarray, dict[str, np.ndarray]]]) -> Similarity:
    """Similarity from the model frame to the BIM frame from control points seen in the images.

    Each control point's image observations are triangulated with the model's cameras, then the
    triangulated points are fitted to the BIM coordinates.
    """
    cameras = {c.image_name: c for c in model.cameras}
    model_points, world_points = [], []
    for world, observations in control_points:
        seen = {name: uv for name, uv in observations.items() if name in cameras}
        if len(seen) >= 2:
            model_points.append(triangulate_observations([cameras[n] for n in seen], np.array(list(seen.values()))))
            world_points.append(world)
    if len(model_points) < 3:
        raise WorkfaceError("aligning by control points needs 3 points seen in 2 registered images, "
                            f"have {len(model_points)}")
    return similarity_umeyama(np.array(model_points), np.array(world_points))


def triangulate_observations(cameras: list[Camera], pixels: np.ndarray) -> np.ndarray:
    """Linear (DLT) triangulation of one point seen at ``(k, 2)`` pixels by ``k`` cameras; returns (3,)."""
    rows = []
    for camera, (u, v) in zip(cameras, pixels):
        direction = camera.rays_world(np.array([[u, v]]))[0]
        # Two planes through the ray: the point lies where all of them meet.
        basis = np.linalg.svd(direction[None, :])[2][1:]
        for normal in basis:
            rows.append(np.append(normal, -normal @ camera.centre_world))
    _, _, vt = np.linalg.svd(np.array(rows))
    return vt[-1, :3] / vt[-1, 3]
