"""From a folder of site photos to a dense as-built cloud: SfM, dense stereo, fusion.

With known cameras (poses in the BIM frame) the cloud comes out in the BIM frame. Without,
the poses come from incremental SfM and the cloud is in the SfM model's frame, unless camera
centres or control points in the BIM frame are given; otherwise align it afterwards
(:mod:`workface.core.registration.alignment`, ``workface align --auto``).

:func:`write_reconstruction` writes the cloud and, next to it, the sparse model and the cameras,
so that ``workface detect`` can use them.
"""

import json
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from workface.core.cameras.camera import Camera
from workface.core.io.atomic_files import staged_folder, staged_path
from workface.core.io.cloud_files import PointCloud, read_cloud, write_cloud
from workface.core.io.output_folders import check_output_folder, check_replaceable_folder
from workface.core.progress import ProgressCallback, report, subrange
from workface.core.stage_timer import StageTimer
from workface.core.transforms import Similarity
from workface.errors import WorkfaceError

DENSE_METHODS = ("sgbm", "patchmatch", "none")
QUALITIES = ("low", "high")
#: Longest image side SGBM works at, per quality (None: full resolution).
SGBM_MAX_SIDE = {"low": 1024, "high": None}
#: The files pycolmap writes into a model folder (text or binary): a sparse model folder that holds
#: anything else holds the user's files.
COLMAP_MODEL_FILES = frozenset(f"{part}{extension}" for part in ("cameras", "images", "points3D", "rigs", "frames")
                               for extension in (".txt", ".bin"))
#: How errors name the sparse model folder beside the cloud.
SPARSE_FOLDER = "sparse model folder"


@dataclass
class ReconstructionResult:
    """Everything a reconstruction produced.

    Attributes
    ----------
    cloud : PointCloud
        Dense (or sparse, with ``dense="none"``) cloud with colours and normals.
    cameras : list[Camera]
        Registered cameras, in the cloud's frame.
    sparse : workface.core.reconstruction.sfm.SparseModel
        The sparse model, in the cloud's frame.
    frame : str
        ``"bim"`` when the cloud is in the BIM frame, ``"sfm"`` when it still needs aligning.
    metric : bool
        Whether the cloud is in metres: in the BIM frame, or from a calibrated rig (only a rigid
        motion then separates it from the plan).
    pairs : list[tuple[str, str]]
        Image pairs matched densely.
    timings : dict[str, float]
        Seconds per stage.
    """

    cloud: PointCloud
    cameras: list[Camera]
    sparse: object
    frame: str
    metric: bool = True
    pairs: list[tuple[str, str]] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    def summary(self) -> dict:
        return {"frame": self.frame, "metric": self.metric, "n_points": len(self.cloud),
                "sfm": self.sparse.stats.to_dict(), "dense_pairs": [list(p) for p in self.pairs],
                "timings": self.timings}


def quiet_colmap_logging() -> None:
    """Keep COLMAP's log lines off the terminal: progress bars say what happens, and Workface says why a step
    failed. Its ERROR lines too: the one a run meets, "Failed to create any sparse model", comes before the
    photos are mapped again on affine SIFT (and registered, often) or Workface's own error says why not."""
    import pycolmap

    pycolmap.logging.minloglevel = 3


def reconstruct(photo_dir: str | os.PathLike, cameras: str | os.PathLike | Sequence[Camera] | None = None,
                dense: str = "sgbm", quality: str = "low", progress: ProgressCallback | None = None,
                **options) -> tuple[PointCloud, list[Camera]]:
    """Dense as-built cloud and cameras from site photos; see :func:`run_reconstruction` for ``options``."""
    result = run_reconstruction(photo_dir, cameras, dense, quality, progress, **options)
    return result.cloud, result.cameras


def run_reconstruction(photo_dir: str | os.PathLike,
                       cameras: str | os.PathLike | Sequence[Camera] | None = None,
                       dense: str = "sgbm", quality: str = "low", progress: ProgressCallback | None = None,
                       *, region: np.ndarray | None = None,
                       camera_centres: Mapping[str, np.ndarray] | None = None,
                       control_points: str | os.PathLike | None = None,
                       rig_config: str | os.PathLike | None = None,
                       work_dir: str | os.PathLike | None = None) -> ReconstructionResult:
    """Reconstruct the photos in ``photo_dir``.

    Parameters
    ----------
    photo_dir : path-like
        Folder of images (PNG, JPEG, TIFF).
    cameras : path-like or sequence of Camera, optional
        Known cameras with poses in the BIM frame (cameras JSON or COLMAP model). Every camera
        must name an image in ``photo_dir``; images without a camera are ignored.
    dense : {"sgbm", "patchmatch", "none"}
        Dense method: OpenCV SGBM on the CPU, COLMAP patch-match (CUDA only), or the sparse points.
    quality : {"low", "high"}
        ``low`` caps SIFT at 1600 px and SGBM at 1024 px on the long side; ``high`` uses full resolution.
    region : (2, 3) float64, optional
        BIM-frame box (min, max) of the scene, e.g. the model's bounding box; with known poses it
        bounds the stereo search together with the sparse points.
    camera_centres : mapping of image name to (3,) float64, optional
        Unknown poses only: BIM-frame camera centres to bring the model into the BIM frame.
    control_points : path-like, optional
        Unknown poses only: control points JSON (see
        :func:`workface.core.reconstruction.control_points.read_control_points`); the file is checked before
        any work.
    rig_config : path-like, optional
        Unknown poses only: COLMAP rig config of the camera rig that took the photos (a stereo
        camera's baseline, :mod:`workface.core.cameras.sensor_rig`); the model then comes out in metres.
    work_dir : path-like, optional
        Folder for COLMAP's database and models; a temporary folder by default.
    """
    if dense not in DENSE_METHODS:
        raise WorkfaceError(f"unknown dense method {dense!r}; choose from {', '.join(DENSE_METHODS)}")
    if quality not in QUALITIES:
        raise WorkfaceError(f"unknown quality {quality!r}; choose from {', '.join(QUALITIES)}")
    if dense == "patchmatch":
        from workface.core.reconstruction.patchmatch import patchmatch_available

        if not patchmatch_available():
            raise WorkfaceError("--dense patchmatch needs a pycolmap built with CUDA, and this one has none; "
                                "use --dense sgbm")
    if work_dir is None:
        with tempfile.TemporaryDirectory(prefix="workface-sfm-") as temporary:
            return _reconstruct(Path(photo_dir), cameras, dense, quality, progress, region, camera_centres,
                                control_points, rig_config, Path(temporary))
    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    return _reconstruct(Path(photo_dir), cameras, dense, quality, progress, region, camera_centres,
                        control_points, rig_config, work)


def _reconstruct(photo_dir, cameras, dense, quality, progress, region, camera_centres, control_points,
                 rig_config, work: Path) -> ReconstructionResult:
    from workface.core.io.camera_files import read_cameras
    from workface.core.reconstruction import sfm

    timer = StageTimer()
    with timer.stage("check_images"):
        image_names = sfm.list_images(photo_dir)
        known = None
        if cameras is not None:
            known = read_cameras(cameras) if isinstance(cameras, (str, os.PathLike)) else list(cameras)
            known = sfm.match_cameras_to_images(known, image_names)
            image_names = [c.image_name for c in known]
        if len(image_names) < 2:
            raise WorkfaceError(f"need at least 2 images to reconstruct, {photo_dir} has {len(image_names)}")
        control_points = _check_frame_options(known, camera_centres, control_points, image_names)
        rig_configs = _read_rig_config(known, rig_config, image_names)
        report(progress, 0.0, f"checking {len(image_names)} images")
        sfm.check_images(photo_dir, image_names, known)

    with timer.stage("features_and_matching"):
        database = work / "database.db"
        sfm.extract_and_match(photo_dir, image_names, database, known, quality, subrange(progress, 0.02, 0.3),
                              rig_configs)

    with timer.stage("sparse"):
        sparse_progress = subrange(progress, 0.3, 0.4)
        if known is not None:
            model = sfm.triangulate_known_poses(known, photo_dir, database, work / "sparse", sparse_progress)
            frame = "bim"
        else:
            model = sfm.map_photos_without_poses(len(image_names), photo_dir, database, work / "sparse",
                                                 sparse_progress, rig_configs)
            model, frame = _to_bim_frame(model, camera_centres, control_points)
    if model.stats.num_points == 0:
        raise WorkfaceError("no 3D points could be triangulated: the photos do not overlap enough, or they were "
                            "taken from too close together (a few degrees apart) to give depth")

    with timer.stage("dense"):
        dense_progress = subrange(progress, 0.4, 1.0)
        pairs: list[tuple[str, str]] = []
        if dense == "sgbm":
            bounded = region is not None and frame == "bim"
            points_of_interest = _points_of_interest(model, region if bounded else None)
            points, colors, normals, pairs = _sgbm(photo_dir, model.cameras, points_of_interest,
                                                   model.points if bounded else None, quality, known is not None,
                                                   dense_progress)
        elif dense == "patchmatch":
            from workface.core.reconstruction.patchmatch import patchmatch_dense

            sparse_dir = work / "sparse_for_dense"
            sparse_dir.mkdir(exist_ok=True)
            model.reconstruction.write_binary(str(sparse_dir))
            points, colors, normals = patchmatch_dense(sparse_dir, photo_dir, work / "dense", quality,
                                                       dense_progress)
        else:
            from workface.core.reconstruction.fusion import oriented_normals_from_cameras

            points, colors = model.points, model.colors
            normals = oriented_normals_from_cameras(points, model.cameras)
    if len(points) == 0:
        raise WorkfaceError("dense stereo produced no points (no image pair matched)")
    report(progress, 1.0, f"{len(points)} points")
    metric = frame == "bim" or rig_configs is not None
    return ReconstructionResult(PointCloud(points, colors, normals), model.cameras, model, frame, metric, pairs,
                                timer.timings)


def _check_frame_options(known, camera_centres, control_points, image_names: list[str]):
    """Read the control points (if any) before the long work, so a bad file fails at once; returns them."""
    from workface.core.reconstruction.control_points import read_control_points

    if known is not None and (camera_centres is not None or control_points is not None):
        raise WorkfaceError("camera centres and control points are for unknown poses; the cameras given have poses")
    if camera_centres is not None and control_points is not None:
        raise WorkfaceError("give camera centres or control points to set the BIM frame, not both")
    if control_points is None:
        return None
    points = read_control_points(control_points)
    absent = sorted({name for _, observations in points for name in observations} - set(image_names))
    if absent:
        raise WorkfaceError(f"{control_points}: control points observed in images not in the photo folder: "
                            f"{', '.join(absent)}")
    return points


def _read_rig_config(known, rig_config, image_names: list[str]):
    """The rig configs, read and matched to the images before the long work; None without a rig."""
    from workface.core.cameras.sensor_rig import images_by_sensor, read_rig_config

    if rig_config is None:
        return None
    if known is not None:
        raise WorkfaceError("a rig config is for photos without poses; the cameras given have poses")
    configs = read_rig_config(rig_config)
    images_by_sensor(configs, image_names)
    return configs


def _to_bim_frame(model, camera_centres, control_points):
    from workface.core.reconstruction import sfm

    if camera_centres is not None:
        return model.transformed(sfm.align_to_camera_centres(model, dict(camera_centres))), "bim"
    if control_points is not None:
        return model.transformed(sfm.align_to_control_points(model, control_points)), "bim"
    return model, "sfm"


def _points_of_interest(model, region: np.ndarray | None) -> np.ndarray:
    """Sparse points (inside ``region`` when given) plus the region's corners: they bound the stereo search."""
    points = model.points
    if region is None:
        return points
    region = np.asarray(region, dtype=np.float64).reshape(2, 3)
    inside = np.all((points >= region[0]) & (points <= region[1]), axis=1)
    corners = np.array([[region[i >> k & 1, k] for k in range(3)] for i in range(8)])
    return np.vstack([points[inside], corners])


def _sgbm(photo_dir: Path, cameras: list[Camera], points_of_interest: np.ndarray, scene_points: np.ndarray | None,
          quality: str, known_poses: bool, progress: ProgressCallback | None):
    """Pose-rectified SGBM on the selected pairs, fused.

    ``points_of_interest`` crop the canvases; ``scene_points`` (all sparse points, when the points
    of interest are the model's part of them) widen the disparity search to what else is seen there.

    Points no other pair confirms are kept on their own match, and confirmed points may be seen
    through by as many pairs as confirm them, only with known poses: SfM's poses err per image,
    and a second pair is what catches a pair's pose error; with estimated poses the extra points
    move the unknown-scale registration of tests/test_sfm_alignment.py by centimetres.
    The two-pass refinement of the disparities (:func:`~workface.core.reconstruction.sgbm.sgbm_disparity`)
    is for known poses too: with estimated ones it moves that registration by centimetres as well.
    So are the canvases' upsampled rows (:data:`~workface.core.reconstruction.sgbm.ROW_UPSAMPLING`) and the
    drop of isolated points (:func:`~workface.core.reconstruction.fusion.isolated_points`): their gains
    are measured with known poses only, and the physical analogue's tripod sets are evaluated without them.
    """
    from workface.core.reconstruction import fusion, sgbm
    from workface.core.reconstruction.sfm import read_image

    pairs = sgbm.select_pairs(cameras, points_of_interest)
    if not pairs:
        raise WorkfaceError("no image pair suits dense stereo (too little overlap, or baselines too short or too wide)")
    row_scale = sgbm.ROW_UPSAMPLING if known_poses else 1.0
    images: dict[int, np.ndarray] = {}
    clouds = []
    for number, (i, j) in enumerate(pairs):
        report(progress, 0.75 * number / len(pairs),
               f"dense: pair {number + 1} of {len(pairs)} ({cameras[i].image_name} + {cameras[j].image_name})")
        for index in (i, j):
            if index not in images:
                images[index] = read_image(photo_dir / cameras[index].image_name)
        rectified = sgbm.rectify_for_stereo(cameras[i], cameras[j], points_of_interest, SGBM_MAX_SIDE[quality],
                                                  scene_points, row_scale=row_scale)
        clouds.append(sgbm.match_pair(rectified, images[i], images[j], i, j, two_pass=known_poses))
    min_texture = fusion.MIN_EPIPOLAR_TEXTURE if known_poses else np.inf
    points, colors, normals = fusion.fuse_pair_clouds(clouds, cameras, min_texture=min_texture,
                                                            outvoting=known_poses, drop_isolated=known_poses,
                                                            progress=subrange(progress, 0.75, 1.0))
    return points, colors, normals, [(cameras[i].image_name, cameras[j].image_name) for i, j in pairs]


def check_reconstruction_output(output: str | os.PathLike) -> dict[str, Path]:
    """The paths :func:`write_reconstruction` writes for ``output``; WorkfaceError, before the long work, if
    it could not: ``output`` is no PLY, its folder cannot be written, or the sparse model folder beside it
    holds files that Workface did not write (it replaces that folder whole)."""
    output = Path(output)
    if output.suffix.lower() != ".ply":
        raise WorkfaceError(f"the as-built cloud is written as PLY; {output} does not end in .ply")
    check_output_folder(output.parent)
    paths = reconstruction_paths(output)
    check_replaceable_folder(paths["sparse"], COLMAP_MODEL_FILES, SPARSE_FOLDER)
    return paths


def reconstruction_paths(cloud_path: str | os.PathLike) -> dict[str, Path]:
    """The files of the reconstruction whose cloud is ``cloud_path``: ``cloud``, ``sparse`` (the model folder),
    ``cameras`` and ``summary``."""
    cloud_path = Path(cloud_path)
    stem = cloud_path.parent / cloud_path.stem
    return {"sparse": Path(f"{stem}_sparse"), "cameras": Path(f"{stem}_cameras.json"),
            "summary": Path(f"{stem}_reconstruction.json"), "cloud": cloud_path}


def write_reconstruction(result: ReconstructionResult, output: str | os.PathLike) -> dict[str, Path]:
    """Write the cloud to ``output`` (PLY) and, next to it, the sparse model, cameras and a summary.

    Next to ``ASBUILT.ply`` go ``ASBUILT_sparse/`` (COLMAP text model), ``ASBUILT_cameras.json``
    and ``ASBUILT_reconstruction.json``. The sparse model is written into a new folder swapped in for
    the old one, which is refused when the old one holds files Workface did not write
    (:func:`check_reconstruction_output`). The cloud is written last, each file atomically, so an
    interrupted run leaves no cloud that looks complete.
    """
    from workface.core.io.camera_files import write_cameras_json

    paths = check_reconstruction_output(output)
    with staged_folder(paths["sparse"], COLMAP_MODEL_FILES, SPARSE_FOLDER) as staged:
        result.sparse.reconstruction.write_text(str(staged))
    write_cameras_json(result.cameras, paths["cameras"])
    with staged_path(paths["summary"]) as temporary:
        temporary.write_text(json.dumps(result.summary(), indent=1))
    write_cloud(paths["cloud"], result.cloud)
    return paths


def read_reconstruction(cloud_path: str | os.PathLike) -> ReconstructionResult:
    """The reconstruction :func:`write_reconstruction` wrote for ``cloud_path``, read back in its frame."""
    import pycolmap

    from workface.core.io.camera_files import read_cameras
    from workface.core.reconstruction.sfm import SfmStats, sparse_model

    paths = reconstruction_paths(cloud_path)
    summary = json.loads(paths["summary"].read_text())
    stats = SfmStats.from_dict(summary["sfm"])
    cameras = read_cameras(paths["cameras"])
    sparse = replace(sparse_model(pycolmap.Reconstruction(str(paths["sparse"])), stats.num_images, cameras),
                     stats=stats)
    return ReconstructionResult(read_cloud(paths["cloud"]), cameras, sparse, summary["frame"], summary["metric"],
                                [tuple(pair) for pair in summary["dense_pairs"]], summary["timings"])


def apply_similarity(result: ReconstructionResult, bim_from_cloud: Similarity) -> ReconstructionResult:
    """The reconstruction moved into the BIM frame by ``bim_from_cloud``."""
    cloud = result.cloud.transformed(bim_from_cloud.matrix)
    return ReconstructionResult(cloud, [c.in_frame(bim_from_cloud) for c in result.cameras],
                                result.sparse.transformed(bim_from_cloud), "bim", True, result.pairs, result.timings)
