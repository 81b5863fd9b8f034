"""Render the site: photos of an IFC model in an as-built state, from given cameras, into a folder.

The as-built state is a plan step (the elements placed up to it) or any set of built elements'
GlobalIds (:func:`workface.addon.simulator.scene_spec.site_built_ids`).

:func:`render_site` is the simulator's entry point (the ``workface simulate`` command, the Photos
panel, the evaluation and the tests use it). It does not import bpy itself: images are rendered
by worker processes (see :mod:`workface.addon.simulator.workers`), so it runs from plain Python,
from the bpy module and inside Blender alike. Renders are cached by scene and camera
(:mod:`workface.addon.simulator.cache`), so only the missing images are rendered.

Output folder::

    PHOTO_DIR/
      cam_00.png ...          the photos
      cameras.json            exact poses and intrinsics (Workface cameras JSON)
      truth.json              ground truth for evaluation only (see workface.addon.simulator.truth)
      truth/built_elements.txt  the built elements' GlobalIds, one a line
      truth/cam_00.index.png  16-bit object-index mask (0: ground, props, sky)
      truth/cam_00.depth.npy  (h, w) float32 depth along the optical axis (with depth=True)

Nothing in the photo pipeline may read ``truth*``.
"""

import json
import os
import shutil
import tempfile
from collections.abc import Collection, Iterable, Sequence
from pathlib import Path

import numpy as np

from workface.addon.simulator.cache import (
    DEPTH_FILE,
    OBJECTS_FILE,
    RenderCache,
    default_cache_dir,
    file_sha256,
    render_key,
)
from workface.addon.simulator.lighting import Lighting, lighting_preset
from workface.addon.simulator.occluders import place_occluders
from workface.addon.simulator.render import RenderSettings, render_preset
from workface.addon.simulator.scene_spec import build_scene_spec, save_scene_spec, site_built_ids, visible_elements
from workface.addon.simulator.truth import depth_path, write_mask, write_truth
from workface.addon.simulator.workers import MAX_WORKERS, default_runtime, run_jobs, runtime_name, threads_per_worker
from workface.core.cameras.blender_frames import blender_from_camera
from workface.core.cameras.camera import Camera
from workface.core.cameras.rigs import validate_rig
from workface.core.io.atomic_files import staged_path
from workface.core.io.camera_files import cameras_to_json, write_cameras_json
from workface.core.io.output_folders import check_output_folder
from workface.core.progress import ProgressCallback, report
from workface.errors import WorkfaceError


def render_site(model_path: str | os.PathLike, built_through: int | None, cameras: Sequence[Camera],
                out_dir: str | os.PathLike, lighting: str = "noon", occluders: int = 0, seed: int = 0,
                preset: str = "test", samples: int | None = None, denoise: bool | None = None,
                depth: bool = False, workers: int = MAX_WORKERS, cache_dir: str | os.PathLike | None = None,
                use_cache: bool = True, runtime: str | None = None, elements=None,
                progress: ProgressCallback | None = None, built_ids: Iterable[str] | None = None) -> Path:
    """Render the model in an as-built state from every camera into ``out_dir``.

    Parameters
    ----------
    model_path : path of the IFC model (its elements carry plan steps).
    built_through : int or None
        Elements placed at steps ``<= built_through`` are shown (0: none), the rest are not built;
        None when ``built_ids`` gives the state.
    cameras : sequence of Camera
        Distortion-free, square-pixel cameras (e.g. ``Rig.cameras(preset)``); their image names
        (``.png``) name the photos. Their intrinsics are used as given.
    lighting : ``morning``, ``noon``, ``evening`` or ``overcast``.
    occluders, seed : int
        Number of occluders placed in front of the workface, and the seed placing them.
    preset : render preset (``test``, ``sim-2048``, ``zed2i``): samples and denoising.
    samples, denoise : overrides of the preset.
    depth : bool
        Also write the depth pass.
    workers : int
        Concurrent render processes (at most 2).
    cache_dir, use_cache : where renders are cached (default :func:`default_cache_dir`), or not at all.
    runtime : ``"bpy"`` (this Python's bpy module) or ``"blender"`` (a Blender binary); by default
        the one this code runs in.
    elements : ElementSet, optional
        The model's elements if already loaded (saves reading the IFC again).
    built_ids : iterable of str, optional
        Instead of ``built_through``: the GlobalIds of the built elements, any set of the plan's
        elements (tagged with a step, with geometry); other ids are refused before anything is rendered.

    Returns
    -------
    Path of ``out_dir``.
    """
    model_path = Path(model_path)
    if not model_path.is_file():
        raise WorkfaceError(f"model not found: {model_path}")
    cameras = list(cameras)
    _check_cameras(cameras)
    settings = render_preset(preset, samples=samples, denoise=denoise, depth=depth)
    light = lighting_preset(lighting)
    elements = _load(model_path, elements, progress)
    built = site_built_ids(elements, built_through, built_ids)
    out_dir = check_output_folder(out_dir, "photo folder")
    runtime = runtime or default_runtime()
    keys = render_keys(file_sha256(model_path), built, cameras, light, settings, runtime, occluders, seed)
    with tempfile.TemporaryDirectory(prefix="workface-render-") as work:
        work = Path(work)
        cache = RenderCache(work / "cache" if not use_cache else cache_dir if cache_dir is not None
                            else default_cache_dir())
        missing = [i for i, key in enumerate(keys) if not cache.has(key, depth)]
        report(progress, 0.05, f"{len(cameras) - len(missing)} of {len(cameras)} images cached")
        if missing:
            spec = _scene_spec(elements, cameras, built, light, occluders, seed)
            _render_missing(work, spec, [cameras[i] for i in missing], [keys[i] for i in missing], cache,
                            settings, runtime, workers, len(cameras), progress)
        _publish(out_dir, cameras, keys, cache, depth)
        index_table = json.loads((cache.entry(keys[0]) / OBJECTS_FILE).read_text())
    write_truth(out_dir, [camera.image_name for camera in cameras], index_table, depth, model=model_path.name,
                built_through=built_through,
                built_elements=[element.global_id for element in visible_elements(elements, built)],
                lighting=lighting, occluders=occluders, seed=seed, preset=preset)
    report(progress, 1.0, f"{len(cameras)} images in {out_dir}")
    return out_dir


def render_keys(model_sha256: str, built: Collection[str], cameras: Sequence[Camera], light: Lighting,
                settings: RenderSettings, runtime: str, occluders: int, seed: int) -> list[str]:
    """The render cache key of each camera's image (:func:`~workface.addon.simulator.cache.render_key`).

    The as-built state enters as the sorted set of built GlobalIds, so a step and the ids of its
    elements share the cached images, and two different sets never do.
    """
    scene_key = {
        "model_sha256": model_sha256, "built_elements": sorted(built), "lighting": light.to_json(),
        "occluders": occluders, "seed": seed, "settings": settings.to_json(), "runtime": runtime_name(runtime),
        # The rig places the occluders, so with occluders every camera shapes every image.
        "rig": [_pose_and_intrinsics(camera) for camera in cameras] if occluders else None,
    }
    return [render_key(scene=scene_key, camera=_pose_and_intrinsics(camera)) for camera in cameras]


def _pose_and_intrinsics(camera: Camera) -> dict:
    """The camera's JSON without its image name: renaming a photo does not change its pixels."""
    entry = cameras_to_json([camera])["cameras"][0]
    del entry["image"]
    return entry


def _check_cameras(cameras: list[Camera]) -> None:
    if not cameras:
        raise WorkfaceError("no cameras to render")
    names = [camera.image_name for camera in cameras]
    if len(set(names)) != len(names):
        raise WorkfaceError("camera image names must be unique")
    for camera in cameras:
        if Path(camera.image_name).suffix.lower() != ".png" or Path(camera.image_name).name != camera.image_name:
            raise WorkfaceError(f"camera image {camera.image_name!r}: the simulator writes plain file names "
                                "ending in .png")
        blender_from_camera(camera)


def _load(model_path: Path, elements, progress):
    if elements is not None:
        return elements
    from workface.ifc_tools.elements import load_elements

    report(progress, 0.0, "reading the model")
    return load_elements(model_path)


def _scene_spec(elements, cameras, built: Collection[str], light, occluders, seed):
    boxes = np.array([element.bbox for element in elements if element.has_geometry]).reshape(-1, 2, 3)
    validate_rig(cameras, boxes)
    model_bbox = elements.bbox
    placed = place_occluders(occluders, seed, np.array([c.centre_world for c in cameras]),
                             _looked_at_point(cameras, model_bbox), ground_z=model_bbox[0, 2]) if occluders else []
    return build_scene_spec(elements, model_bbox, built, light, placed)


def _looked_at_point(cameras: list[Camera], model_bbox: np.ndarray) -> np.ndarray:
    """``(3,)`` point closest to all optical axes, pulled weakly towards the model's centre.

    The pull keeps the solution defined when the axes are parallel (a tripod set).
    """
    centre = np.asarray(model_bbox, float).mean(axis=0)
    normal_matrix = 1e-3 * np.eye(3)
    right_side = 1e-3 * centre
    for camera in cameras:
        axis = camera.viewing_direction_world
        projector = np.eye(3) - np.outer(axis, axis)
        normal_matrix += projector
        right_side += projector @ camera.centre_world
    return np.linalg.solve(normal_matrix, right_side)


def _render_missing(work: Path, spec, cameras, keys, cache: RenderCache, settings, runtime: str, workers: int,
                    total: int, progress) -> None:
    scene_path = save_scene_spec(spec, work / "scene.npz")
    workers = max(1, min(workers, MAX_WORKERS, len(cameras)))
    job_paths = []
    for index, (camera, key) in enumerate(zip(cameras, keys)):
        folder = work / f"render_{index:04d}"
        folder.mkdir()
        (folder / OBJECTS_FILE).write_text(json.dumps({str(i): entry for i, entry in spec.index_table().items()}))
        blender_camera = blender_from_camera(camera)
        job = {
            "image_name": camera.image_name,
            "scene": str(scene_path),
            "camera": {**blender_camera.__dict__, "matrix_world": blender_camera.matrix_world.tolist()},
            "settings": settings.to_json(),
            "threads": threads_per_worker(workers),
            "outputs": {"image": str(folder / "image.png"), "index": str(folder / "index.npy"),
                        "depth": str(folder / DEPTH_FILE) if settings.depth else None},
            "key": key,
        }
        job_path = folder / "job.json"
        job_path.write_text(json.dumps(job))
        job_paths.append(job_path)
    done = total - len(cameras)

    def stored(job_path: Path) -> None:
        nonlocal done
        job = json.loads(job_path.read_text())
        job_path.unlink()
        cache.store(job["key"], job_path.parent)
        done += 1
        report(progress, 0.1 + 0.85 * done / total, f"rendered {job['image_name']} ({done}/{total})")

    report(progress, 0.1, f"rendering {len(cameras)} images with {workers} worker(s)")
    run_jobs(job_paths, runtime, workers, on_done=stored)


def _publish(out_dir: Path, cameras, keys, cache: RenderCache, depth: bool) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    for camera, key in zip(cameras, keys):
        entry = cache.entry(key)
        _copy_atomic(entry / "image.png", out_dir / camera.image_name)
        write_mask(out_dir, camera.image_name, np.load(entry / "index.npy"))
        if depth:
            destination = depth_path(out_dir, camera.image_name)
            _copy_atomic(entry / DEPTH_FILE, destination)
    write_cameras_json(cameras, out_dir / "cameras.json")


def _copy_atomic(source: Path, destination: Path) -> None:
    with staged_path(destination) as staged:
        shutil.copyfile(source, staged)

