"""``workface simulate``: render site photos of an IFC model built through a plan step, or of any built elements."""

import argparse
from pathlib import Path

RIG_PRESETS = ("group4", "around8", "tripod12")
LIGHTING = ("morning", "noon", "evening", "overcast")
RENDER_PRESETS = ("test", "sim-2048", "sim-1024", "zed2i")
BUILT_ELEMENTS_HELP = ("the built elements instead of a step: a text file of their GlobalIds, one a line; blank "
                       "lines are ignored and '#' starts a comment; every id must be a planned element (tagged "
                       "with a step, with geometry) of MODEL")


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "simulate",
        help="render photos of the model built through step K, or of given built elements (Blender Cycles)",
        description="Render photos of MODEL built through plan step K, or with the elements listed in a file "
                    "built, with Blender Cycles, with exact camera poses (cameras.json) and, for evaluation "
                    "only, object masks and the built elements (truth.json, truth/).",
    )
    parser.add_argument("model", type=Path, metavar="MODEL.ifc")
    built = parser.add_mutually_exclusive_group(required=True)
    built.add_argument("--built-through", type=int, metavar="K",
                       help="show the elements placed at steps <= K (0 shows none)")
    built.add_argument("--built-elements", type=Path, metavar="FILE", help=BUILT_ELEMENTS_HELP)
    rig = parser.add_mutually_exclusive_group(required=True)
    rig.add_argument("--rig", type=Path, metavar="RIG.json", help="camera rig JSON")
    rig.add_argument("--rig-preset", choices=RIG_PRESETS,
                     help="rig computed from the model's bounds, facing the workface (the lowest step not "
                          "wholly built: K+1 with --built-through)")
    parser.add_argument("--lighting", choices=LIGHTING, default="noon")
    parser.add_argument("--occluders", type=int, default=0, metavar="N",
                        help="objects placed in front of the workface (default 0)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed placing the occluders")
    parser.add_argument("--preset", choices=RENDER_PRESETS, default="test",
                        help="camera and render preset (default test: 640x480, 8 samples)")
    parser.add_argument("--samples", type=int, help="Cycles samples (overrides the preset)")
    parser.add_argument("--denoise", action=argparse.BooleanOptionalAction, default=None,
                        help="denoise with OpenImageDenoise when available (default: the preset's)")
    parser.add_argument("--depth", action="store_true", help="also write the depth pass (truth/*.depth.npy)")
    parser.add_argument("--workers", type=int, default=2, help="parallel render processes, at most 2 (default 2)")
    parser.add_argument("--no-cache", action="store_true", help="render even if cached, and keep nothing")
    parser.add_argument("--cache-dir", type=Path, help="render cache (default $WORKFACE_RENDER_CACHE or "
                                                        "~/.cache/workface/renders)")
    parser.add_argument("--blender", action="store_true",
                        help="render with the `blender` binary on PATH instead of the bpy module")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="PHOTO_DIR")
    parser.set_defaults(func=run)


def run(args) -> int:
    from workface.addon.simulator.scene_spec import plan_elements, site_built_ids
    from workface.addon.simulator.site import render_site
    from workface.cli._progress import ProgressBar
    from workface.core.cameras.rigs import read_rig, write_rig
    from workface.core.cameras.sensor_rig import RIG_CONFIG_NAME, write_rig_config
    from workface.core.io.element_id_files import read_element_ids
    from workface.errors import WorkfaceError
    from workface.ifc_tools.elements import load_elements
    from workface.jobs.site_rig import preset_rig

    if args.occluders < 0:
        raise WorkfaceError("--occluders must be 0 or more")
    if not 1 <= args.workers <= 2:
        raise WorkfaceError("--workers must be 1 or 2")
    listed = None if args.built_elements is None else read_element_ids(args.built_elements)
    with ProgressBar("reading model") as progress:
        elements = load_elements(args.model, progress=progress)
    last_step = max((element.step for element in plan_elements(elements)), default=0)
    if args.built_through is not None and not 0 <= args.built_through <= last_step:
        raise WorkfaceError(f"--built-through must be between 0 and the last plan step {last_step}, "
                            f"got {args.built_through}")
    built = site_built_ids(elements, args.built_through, listed)
    rig = read_rig(args.rig) if args.rig is not None else preset_rig(elements, args.rig_preset, built)
    cameras = rig.cameras(args.preset)
    with ProgressBar("simulate") as progress:
        out_dir = render_site(args.model, args.built_through, cameras, args.output, lighting=args.lighting,
                              occluders=args.occluders, seed=args.seed, preset=args.preset, samples=args.samples,
                              denoise=args.denoise, depth=args.depth, workers=args.workers,
                              cache_dir=args.cache_dir, use_cache=not args.no_cache,
                              runtime="blender" if args.blender else None, elements=elements, progress=progress,
                              built_ids=listed)
    write_rig(rig, out_dir / "rig.json")
    sensor_config = rig.sensor_rig_config(args.preset)
    if sensor_config is not None:
        write_rig_config(sensor_config, out_dir / RIG_CONFIG_NAME)
    state = (f"built through step {args.built_through}" if args.built_through is not None
             else f"with {len(built)} built elements")
    print(f"{len(cameras)} photos of {args.model.name} {state} in {out_dir}")
    return 0
