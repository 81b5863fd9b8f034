"""The Blender 4.2+ extension: the zip builds with Blender's own CLI, validates, installs and enables.

The test builds the zip with only the workface wheel (``--workface-only``): the full build
downloads several hundred MB of dependency wheels, too slow for every CI run. The bpy module
running the install already has those dependencies in its environment.
"""

import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
BUILD_SCRIPT = REPO_ROOT / "addon" / "build_extension.py"
INSTALL_SCRIPT = REPO_ROOT / "tests" / "blender" / "install_extension.py"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def extension_zip(tmp_path_factory) -> Path:
    build_dir = tmp_path_factory.mktemp("extension")
    output = build_dir / "workface.zip"
    completed = subprocess.run([sys.executable, str(BUILD_SCRIPT), "--build-dir", str(build_dir), "-o", str(output),
                                "--workface-only"], capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stdout + completed.stderr
    return output


def test_manifest_declares_what_blender_requires():
    manifest = tomllib.loads((REPO_ROOT / "addon" / "blender_manifest.toml").read_text())
    assert manifest["id"] == "workface"
    assert manifest["blender_version_min"] == "4.2.0"
    assert manifest["license"] == ["SPDX:GPL-3.0-or-later"]
    assert manifest["platforms"] == ["linux-x64"]
    wheels = " ".join(manifest["wheels"])
    for package in ("workface", "ifcopenshell", "open3d", "pycolmap", "networkx", "trimesh", "opencv_python_headless"):
        assert f"./wheels/{package}-" in wheels


def test_zip_holds_manifest_shim_and_workface_wheel(extension_zip):
    with zipfile.ZipFile(extension_zip) as archive:
        names = archive.namelist()
        manifest = tomllib.loads(archive.read("blender_manifest.toml").decode())
    assert "__init__.py" in names
    wheels = [name for name in names if name.startswith("wheels/")]
    assert len(wheels) == 1 and wheels[0].startswith("wheels/workface-0.1.0-")
    assert manifest["wheels"] == ["./" + wheels[0]]


def test_zip_installs_into_the_user_repository_and_enables(extension_zip, tmp_path):
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "blender-user"))
    completed = subprocess.run([sys.executable, str(INSTALL_SCRIPT), str(extension_zip)], capture_output=True,
                               text=True, timeout=300, env=env)
    assert completed.returncode == 0, completed.stdout + completed.stderr
    assert "enabled: ['bl_ext.user_default.workface']" in completed.stdout
    installed = tmp_path / "blender-user" / "extensions" / "user_default" / "workface" / "blender_manifest.toml"
    assert installed.is_file()
