"""Render one simulator image in its own process: ``python -m workface.addon.simulator.worker JOB.json``.

Under Debian's Blender the same file runs as
``blender -b --factory-startup --python worker.py -- JOB.json``; it then first adds the
project's virtual environment (``addon/site_bootstrap.py``).

The job (written by :mod:`workface.addon.simulator.workers`) names the scene spec, the camera in
Blender terms, the render settings and the output paths. Outputs: the photo (8-bit sRGB PNG),
the object-index mask (``(h, w) uint16`` NPY) and, if asked for, the depth pass (``(h, w)
float32`` NPY, metres along the optical axis, ``inf`` where nothing was hit). Each is written to a
temporary name and renamed, so a killed worker leaves no partial output.
"""

import json
import runpy
import sys
from pathlib import Path


def _ensure_project_importable() -> None:
    try:
        import workface  # noqa: F401  (only probing whether the venv is on sys.path)
    except ImportError:
        runpy.run_path(str(Path(__file__).resolve().parents[1] / "site_bootstrap.py"), run_name="<run_path>")


def render_job(job: dict) -> None:
    """Build the scene, render, and write the outputs named in ``job``."""
    import bpy
    import numpy as np

    from workface.addon.simulator.exr import find_channel, read_exr_channels
    from workface.addon.simulator.render import RenderSettings, configure_cycles
    from workface.addon.simulator.scene import add_camera, build_scene
    from workface.addon.simulator.scene_spec import load_scene_spec
    from workface.core.cameras.blender_frames import BlenderCamera

    spec = load_scene_spec(Path(job["scene"]))
    camera = BlenderCamera(**job["camera"])
    settings = RenderSettings(**job["settings"])
    scene = build_scene(spec)
    add_camera(scene, camera)
    configure_cycles(scene, settings, camera.width, camera.height, job["threads"], _denoiser_available())
    bpy.ops.render.render()
    result = bpy.data.images["Render Result"]
    outputs = {key: Path(value) for key, value in job["outputs"].items() if value}
    image_settings = scene.render.image_settings
    image_settings.file_format = "PNG"
    image_settings.color_mode = "RGB"
    image_settings.color_depth = "8"
    image_settings.compression = 15
    _save_render(result, scene, outputs["image"])
    exr = outputs["image"].with_name(outputs["image"].name + ".passes.exr")
    if hasattr(image_settings, "media_type"):  # Blender >= 5.0 chooses multilayer through the media type
        image_settings.media_type = "MULTI_LAYER_IMAGE"
    image_settings.file_format = "OPEN_EXR_MULTILAYER"
    image_settings.exr_codec = "NONE"
    image_settings.color_depth = "32"
    result.save_render(str(exr), scene=scene)
    try:
        channels = read_exr_channels(exr)
        index = _index_channel(channels, find_channel)
        _save_npy(np.rint(index).astype(np.uint16), outputs["index"])
        if "depth" in outputs:
            depth = find_channel(channels, "Depth.Z").astype(np.float32)
            depth[depth >= 1e9] = np.inf
            _save_npy(depth, outputs["depth"])
    finally:
        exr.unlink(missing_ok=True)


def _index_channel(channels, find_channel):
    # Blender 3.4 names the pass IndexOB, 5.0 "Object Index".
    for suffix in ("IndexOB.X", "Object Index.X"):
        try:
            return find_channel(channels, suffix)
        except KeyError:
            continue
    raise KeyError(f"no object-index pass among {sorted(channels)}")


def _denoiser_available() -> bool:
    import _cycles

    return bool(getattr(_cycles, "with_openimagedenoise", False))


def _save_render(result, scene, path: Path) -> None:
    from workface.core.io.atomic_files import staged_path

    with staged_path(path) as staged:
        result.save_render(str(staged), scene=scene)


def _save_npy(array, path: Path) -> None:
    import numpy as np

    from workface.core.io.atomic_files import staged_path

    with staged_path(path) as staged:
        np.save(staged, array)


def main(argv: list[str]) -> int:
    _ensure_project_importable()
    job = json.loads(Path(argv[0]).read_text())
    render_job(job)
    return 0


if __name__ == "__main__":
    # Under `blender --python worker.py -- JOB`, the script's arguments follow "--".
    arguments = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    sys.exit(main(arguments))
