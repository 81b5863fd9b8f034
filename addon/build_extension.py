"""Build the Blender 4.2+ extension zip with Blender's own extension CLI, and validate it.

    python addon/build_extension.py [--build-dir build/extension] [-o workface-0.1.0.zip] [--workface-only]

Steps: stage ``blender_manifest.toml`` and a two-line ``__init__.py`` (the add-on itself is
``workface.addon``, shipped in the workface wheel) in ``BUILD_DIR/source``; build the workface
wheel (``pip wheel --no-deps``); download the dependency wheels for linux x86_64 / CPython 3.11,
pinned by ``constraints.txt`` (``pip download --no-deps --only-binary``); point the manifest's
``wheels`` at the staged files; run ``blender_ext.py build`` and ``blender_ext.py validate``.

``blender_ext.py`` comes with the bpy wheel (``bpy/<version>/scripts/addons_core/bl_pkg/cli/``)
and runs on plain Python 3.11, so no Blender 4.2 binary is needed.

``--workface-only`` stages only the workface wheel: a zip that validates and installs but
expects its dependencies to be present already; the test suite uses it to avoid downloading
several hundred MB of wheels.
"""

import argparse
import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ADDON_DIR = Path(__file__).resolve().parent
REPO_ROOT = ADDON_DIR.parent
MANIFEST = ADDON_DIR / "blender_manifest.toml"

#: What Workface imports that Blender does not ship (Blender ships numpy), with their own imports.
DEPENDENCIES = (
    "ifcopenshell", "open3d", "pycolmap", "numba", "llvmlite", "networkx", "trimesh", "opencv-python-headless", "scipy",
    "matplotlib", "contourpy", "cycler", "fonttools", "kiwisolver", "pyparsing", "python-dateutil", "pillow",
    "laspy", "lazrs", "pye57", "pyquaternion", "manifold3d", "rtree", "shapely",
    "ifctester", "xmlschema", "elementpath", "bcf-client", "xsdata",
)
PYTHON_VERSION = "3.11"
#: glibc levels accepted for the linux-x64 platform; open3d 0.20 needs 2.35 (Debian 12 has 2.36).
MANYLINUX_TAGS = ("manylinux2014_x86_64", "manylinux_2_17_x86_64", "manylinux_2_24_x86_64", "manylinux_2_27_x86_64",
                  "manylinux_2_28_x86_64", "manylinux_2_31_x86_64", "manylinux_2_34_x86_64", "manylinux_2_35_x86_64")

SHIM = '''"""Workface as a Blender extension: the add-on is workface.addon, installed from the bundled wheel."""

from workface.addon import register, unregister  # noqa: F401
'''


def blender_ext_cli() -> Path:
    """``blender_ext.py`` inside the installed bpy wheel (found without importing bpy)."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise SystemExit("build_extension: the bpy module is not installed (run `make setup`)")
    found = sorted(Path(spec.origin).parent.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        raise SystemExit(f"build_extension: no bl_pkg/cli/blender_ext.py under {Path(spec.origin).parent}")
    return found[-1]


def build_workface_wheel(wheels_dir: Path, build_dir: Path) -> Path:
    """Build the workface wheel into ``wheels_dir``, with setuptools' scratch files under ``build_dir``.

    Left to itself setuptools builds in the checkout's ``build/lib``, where files deleted from the
    sources would linger and end up in later wheels.
    """
    config = build_dir / "setuptools-build.cfg"
    config.write_text(f"[build]\nbuild_base = {build_dir / 'setuptools'}\n")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(wheels_dir),
                    str(REPO_ROOT)], check=True, env=dict(os.environ, DIST_EXTRA_CONFIG=str(config)))
    return max(wheels_dir.glob("workface-*.whl"), key=lambda p: p.stat().st_mtime)


def download_dependency_wheels(wheels_dir: Path) -> None:
    platforms = [argument for tag in MANYLINUX_TAGS for argument in ("--platform", tag)]
    subprocess.run(
        [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps", "--only-binary=:all:", *platforms,
         "--python-version", PYTHON_VERSION, "--implementation", "cp", "-c", str(REPO_ROOT / "constraints.txt"),
         "-d", str(wheels_dir), *DEPENDENCIES],
        check=True,
    )


def manifest_with_wheels(manifest_text: str, wheel_names: list[str]) -> str:
    """``manifest_text`` with its ``wheels = [...]`` list replaced by ``./wheels/<name>`` entries."""
    entries = "".join(f'  "./wheels/{name}",\n' for name in sorted(wheel_names))
    replaced, count = re.subn(r"(?ms)^wheels\s*=\s*\[.*?^\]", f"wheels = [\n{entries}]", manifest_text)
    if count != 1:
        raise SystemExit(f"build_extension: {MANIFEST} must have exactly one `wheels = [...]` list")
    return replaced


def stage(build_dir: Path, workface_only: bool) -> Path:
    """Fill ``build_dir/source`` with the manifest, the shim and the wheels; return it."""
    source = build_dir / "source"
    if source.exists():
        shutil.rmtree(source)
    wheels_dir = source / "wheels"
    wheels_dir.mkdir(parents=True)
    build_workface_wheel(wheels_dir, build_dir)
    if not workface_only:
        download_dependency_wheels(wheels_dir)
    names = [p.name for p in wheels_dir.glob("*.whl")]
    (source / "blender_manifest.toml").write_text(manifest_with_wheels(MANIFEST.read_text(), names))
    (source / "__init__.py").write_text(SHIM)
    return source


def run_cli(*arguments: str) -> None:
    subprocess.run([sys.executable, str(blender_ext_cli()), *arguments], check=True)


def build(build_dir: Path, output: Path, workface_only: bool = False) -> Path:
    """Stage, build and validate the extension zip; return its path."""
    source = stage(build_dir, workface_only)
    output.parent.mkdir(parents=True, exist_ok=True)
    run_cli("build", "--source-dir", str(source), "--output-filepath", str(output))
    run_cli("validate", str(output))
    return output


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--build-dir", type=Path, default=REPO_ROOT / "build" / "extension")
    parser.add_argument("-o", "--output", type=Path, help="zip to write (default: BUILD_DIR/workface-<version>.zip)")
    parser.add_argument("--workface-only", action="store_true", help="bundle only the workface wheel (no downloads)")
    args = parser.parse_args(argv)
    version = re.search(r'(?m)^version\s*=\s*"([^"]+)"', MANIFEST.read_text()).group(1)
    output = args.output or args.build_dir / f"workface-{version}.zip"
    try:
        print(build(args.build_dir, output, args.workface_only))
    except subprocess.CalledProcessError as error:
        command = " ".join(map(str, error.cmd[:4]))
        print(f"build_extension: failed: {command} ... (exit {error.returncode})", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
