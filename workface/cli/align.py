"""``workface align``: bring an as-built cloud into the IFC model's frame, with fitness and RMSE."""

from pathlib import Path


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "align", help="align an as-built cloud to the IFC model",
        description="Without options the cloud is taken to be in the model's frame and the identity is verified. "
                    "--transform applies a 4 x 4 similarity (CloudCompare 'transformation matrix:' text or JSON "
                    "{\"matrix\": [[...]]}); --auto registers automatically (a levelled search that puts the cloud's "
                    "ground on the plan's bottom and finds scale, yaw and position, and FPFH features; then ICP on the "
                    "plan's neighbourhood). Fitness and RMSE are always reported; a poor fit is refused.")
    parser.add_argument("cloud", type=Path, metavar="ASBUILT",
                        help="as-built cloud (PLY, PCD, XYZ, LAS, LAZ or E57) or mesh (OBJ, PLY with faces)")
    parser.add_argument("model", type=Path, metavar="MODEL.ifc", help="the plan")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--transform", type=Path, metavar="FILE", help="4 x 4 similarity, CloudCompare text or JSON")
    group.add_argument("--auto", action="store_true", help="register automatically")
    parser.add_argument("--metric", action="store_true",
                        help="with --auto: the cloud is metric (e.g. a laser scan), estimate no scale")
    parser.add_argument("--cameras", type=Path, metavar="CAMERAS",
                        help="with --auto --metric: the cameras that took the cloud, in its frame (e.g. the "
                             "ASBUILT_cameras.json of `workface reconstruct --rig-config`); points beyond the 4 m "
                             "visibility distance from every camera are left out of the registration")
    parser.add_argument("--max-distance", type=float, default=0.05, metavar="METRES",
                        help="inlier distance for fitness and RMSE (default 0.05)")
    parser.add_argument("--min-fitness", type=float, metavar="F", help="quality gate: least fitness (default 0.5)")
    parser.add_argument("--max-rmse", type=float, metavar="METRES", help="quality gate: largest RMSE (default 0.02)")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="ALIGNED.ply",
                        help="aligned cloud; for a mesh, the aligned mesh (OBJ or PLY)")
    parser.set_defaults(func=run)


def run(args) -> int:
    import sys

    import numpy as np

    from workface.cli._progress import ProgressBar
    from workface.core.io.camera_files import read_cameras
    from workface.core.io.mesh_files import WRITTEN_MESH_SUFFIXES, is_mesh_file
    from workface.errors import WorkfaceError
    from workface.jobs.as_built import read_as_built_to_align, write_moved_mesh
    from workface.jobs.run import align_to_model, write_aligned, write_alignment

    centres = None
    if args.cameras is not None:
        if not (args.auto and args.metric):
            raise WorkfaceError("--cameras bounds an automatic registration of a metric cloud: add --auto --metric")
        centres = np.array([camera.centre_world for camera in read_cameras(args.cameras)])
    mesh = is_mesh_file(args.cloud)
    if mesh and args.output.suffix.lower() not in WRITTEN_MESH_SUFFIXES:
        raise WorkfaceError(f"{args.cloud} is a mesh, and the aligned mesh is written as "
                            f"{' or '.join(WRITTEN_MESH_SUFFIXES)}: name the output so")
    cloud, mesh_read = read_as_built_to_align(args.cloud)
    with ProgressBar("align") as progress:
        aligned, result = align_to_model(cloud, args.model, args.transform, args.auto, not args.metric,
                                         args.max_distance, args.min_fitness, args.max_rmse,
                                         camera_centres=centres, progress=progress)
    if mesh:
        write_moved_mesh(mesh_read, result.bim_from_cloud, args.output)
        write_alignment(result, args.output.with_suffix(".alignment.json"))
    else:
        write_aligned(aligned, result, args.output)
    for warning in result.warnings:
        print(f"workface: warning: {warning}", file=sys.stderr)
    print(f"alignment ({result.method}): fitness {result.fitness:.3f}, RMSE {result.rmse * 1000:.1f} mm, "
          f"scale {result.bim_from_cloud.scale:.4f} -> {args.output}")
    return 0
