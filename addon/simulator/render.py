"""Render presets and Cycles settings for the simulator.

Cycles runs on the CPU with a fixed seed, so the same scene and settings render the same
image. Denoising uses OpenImageDenoise where the Blender build has it (the bpy 5.0 wheel does,
Debian's Blender 3.4 does not; there the option is ignored and the cache key records it).

Timings on a 2-core machine are in ``bench/bench_render.py``.
"""

from dataclasses import asdict, dataclass, replace

from workface.errors import WorkfaceError


@dataclass(frozen=True)
class RenderSettings:
    """How one image is rendered.

    Attributes
    ----------
    camera_preset : str
        Intrinsics preset (:data:`workface.core.cameras.camera.CAMERA_PRESETS`).
    samples : int
        Cycles samples per pixel.
    denoise : bool
        Denoise with OpenImageDenoise when available.
    max_bounces : int
        Light-path bounces (diffuse site scenes need few).
    seed : int
        Cycles' sampling seed.
    depth : bool
        Also save the depth pass (float32 NPY, metres along the optical axis).
    """

    camera_preset: str
    samples: int
    denoise: bool = True
    max_bounces: int = 4
    seed: int = 0
    depth: bool = False

    def to_json(self) -> dict:
        return asdict(self)


RENDER_PRESETS = {
    # Sunlit diffuse scenes are clean at 8 samples; OpenImageDenoise would double the time here.
    "test": RenderSettings("test", samples=8, denoise=False),
    "sim-2048": RenderSettings("sim-2048", samples=32),
    "sim-1024": RenderSettings("sim-1024", samples=16),
    "zed2i": RenderSettings("zed2i", samples=32),
}


def render_preset(name: str, samples: int | None = None, denoise: bool | None = None,
                  depth: bool = False) -> RenderSettings:
    """The named preset, with optional overrides."""
    if name not in RENDER_PRESETS:
        raise WorkfaceError(f"unknown render preset {name!r}; choose from {', '.join(RENDER_PRESETS)}")
    settings = RENDER_PRESETS[name]
    if samples is not None:
        if samples < 1:
            raise WorkfaceError("--samples must be at least 1")
        settings = replace(settings, samples=samples)
    if denoise is not None:
        settings = replace(settings, denoise=denoise)
    return replace(settings, depth=depth)


def configure_cycles(scene, settings: RenderSettings, width: int, height: int, threads: int,
                     denoiser_available: bool) -> None:
    """Set ``scene`` (a ``bpy.types.Scene``) up for a deterministic CPU Cycles render with the passes we read."""
    scene.render.engine = "CYCLES"
    cycles = scene.cycles
    cycles.device = "CPU"
    cycles.samples = settings.samples
    cycles.seed = settings.seed
    cycles.use_animated_seed = False
    cycles.use_adaptive_sampling = False
    cycles.max_bounces = settings.max_bounces
    cycles.diffuse_bounces = min(settings.max_bounces, 2)
    cycles.glossy_bounces = min(settings.max_bounces, 2)
    cycles.transparent_max_bounces = 2
    cycles.transmission_bounces = 0
    cycles.use_denoising = settings.denoise and denoiser_available
    if cycles.use_denoising:
        cycles.denoiser = "OPENIMAGEDENOISE"
        if hasattr(cycles, "denoising_use_gpu"):
            cycles.denoising_use_gpu = False
    render = scene.render
    render.resolution_x, render.resolution_y = width, height
    render.resolution_percentage = 100
    render.pixel_aspect_x = render.pixel_aspect_y = 1.0
    render.film_transparent = False
    render.threads_mode = "FIXED"
    render.threads = max(1, threads)
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    view_layer = scene.view_layers[0]
    view_layer.use_pass_object_index = True
    view_layer.use_pass_z = True
