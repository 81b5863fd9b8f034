"""The headless main job: model + photos -> detected step, coloured model, report.

Run with Blender's binary (``--python`` takes a file, hence a script)::

    blender -b --factory-startup --python-exit-code 1 --python addon/batch.py -- \\
        MODEL.ifc --photos DIR [--cameras CAMERAS] [--expect-step K] -o OUT

or with the bpy module: ``python -m workface.addon.batch MODEL.ifc --photos DIR ... -o OUT``.

It imports the model, imports the photos as cameras, reconstructs and detects, colours the
elements by probability, and writes ``OUT/model.ifc`` (with the ``Workface_Progress`` pset),
``OUT/model.blend``, ``OUT/coloured.png`` (a Workbench render from the first photo's camera)
and the detection report (report.json, board.csv, board.png, voxels.ply). It prints the current
step and the materials to deliver.

Exit codes: 0 detection ran (and matched ``--expect-step``), 1 the current step differs from
``--expect-step``, 2 bad input.

Run from a checkout by a Blender that does not know the project (Debian's ``blender``), it
finds the project's packages and ``.venv`` itself through ``site_bootstrap.py`` next to it;
``WORKFACE_VENV`` names another virtual environment.
"""

import argparse
import runpy
import sys
from pathlib import Path

EXIT_OK, EXIT_MISMATCH, EXIT_BAD_INPUT = 0, 1, 2


def _make_project_importable() -> None:
    """Run as a script (by a Blender binary), add the checkout's venv; as ``-m workface.addon.batch`` it is there."""
    if not __package__:
        runpy.run_path(str(Path(__file__).resolve().with_name("site_bootstrap.py")), run_name="<run_path>")


def script_arguments(argv: list[str]) -> list[str]:
    """The arguments meant for this script: those after ``--`` when Blender runs it, else all but argv[0]."""
    if "--" in argv:
        return argv[argv.index("--") + 1:]
    return argv[1:]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="workface-batch", description=__doc__.split("\n\n")[0])
    parser.add_argument("model", type=Path, help="IFC model with plan steps (Workface_Plan pset)")
    parser.add_argument("--photos", type=Path, required=True, help="folder of site photos")
    parser.add_argument("--cameras", type=Path,
                        help="COLMAP model folder or cameras JSON (default: found in the photos folder)")
    parser.add_argument("--expect-step", type=int, help="exit 1 unless the detected current step is this")
    parser.add_argument("-o", "--out", type=Path, required=True, help="output folder")
    return parser


def run(args: argparse.Namespace) -> int:
    import bpy

    import workface.addon
    from workface.addon import detection_flow, model_session, photos, results
    from workface.addon.ui_progress import WindowManagerProgress

    bpy.ops.wm.read_factory_settings(use_empty=True)
    workface.addon.register()
    try:
        context = bpy.context
        scene = context.scene
        ifc = model_session.current()
        count, _ = ifc.load(context, str(args.model))
        print(f"workface: {count} elements imported from {args.model}", flush=True)
        cameras = photos.import_photos(scene, args.photos, args.cameras)
        print(f"workface: {len(cameras)} photos imported", flush=True)
        inputs = detection_flow.prepare(ifc, scene, args.photos, args.cameras, args.out)
        with WindowManagerProgress(context.window_manager, echo=True) as progress:
            result = detection_flow.run(inputs, progress)
        deliveries = detection_flow.apply(ifc, scene, result)
        render_workbench(scene, args.out / "coloured.png")
        save_blend(args.out / "model.blend")
        props = scene.workface
        print(f"workface: {results.describe_current_step(props.current_step, props.step_count)}")
        print(f"current_step: {props.current_step}")
        for material, count in deliveries:
            print(f"deliver: {count} x {material}")
        print(f"workface: results in {args.out}", flush=True)
        if args.expect_step is not None and props.current_step != args.expect_step:
            print(f"workface: expected current step {args.expect_step}, detected {props.current_step}", file=sys.stderr)
            return EXIT_MISMATCH
        return EXIT_OK
    finally:
        workface.addon.unregister()


def render_workbench(scene, path: Path) -> Path:
    """Render ``scene`` from its camera with Workbench in object colours, atomically to ``path`` (PNG)."""
    import bpy

    scene.render.engine = "BLENDER_WORKBENCH"
    if scene.world is None:  # an empty scene renders on black, where red and dark elements vanish
        scene.world = bpy.data.worlds.new("Workface background")
        scene.world.color = (0.8, 0.8, 0.8)
    # Filmic (3.x) and AgX (4.x) desaturate: red would come out orange. Standard keeps the ramp.
    scene.view_settings.view_transform = "Standard"
    shading = scene.display.shading
    shading.light = "STUDIO"
    shading.color_type = "OBJECT"
    shading.show_shadows = False
    scene.render.image_settings.file_format = "PNG"
    scene.render.film_transparent = False
    from workface.core.io.atomic_files import staged_path

    with staged_path(path) as staged:
        scene.render.filepath = str(staged)
        _render_still()
    return path


def _render_still() -> None:
    import bpy

    bpy.ops.render.render(write_still=True)


def save_blend(path: Path) -> Path:
    """Save the open file as ``path`` atomically (a copy: the session keeps its own file name)."""
    import bpy

    from workface.core.io.atomic_files import staged_path

    with staged_path(path) as staged:
        bpy.ops.wm.save_as_mainfile(filepath=str(staged), copy=True, compress=True)
    return path


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    args = build_parser().parse_args(script_arguments(argv))
    _make_project_importable()
    from workface.errors import WorkfaceError

    try:
        if not args.photos.is_dir():
            raise WorkfaceError(f"{args.photos}: no such folder of photos")
        args.out.mkdir(parents=True, exist_ok=True)
        return run(args)
    except WorkfaceError as error:
        print(f"workface: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
