"""The code's shape is checked, not hoped for: import-linter's layer contracts and ruff."""

import os
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
CONTRACTS = REPO_ROOT / "tests" / "import_contracts.ini"
#: Import packages kept in top-level folders of their own (pyproject.toml's package-dir).
MAPPED_PACKAGES = ("core", "ifc_tools", "addon", "sample_models")


def _tool(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


def workface_tree(folder: Path) -> Path:
    """``folder/workface``: the installed package as one tree of links, as import-linter needs it."""
    tree = folder / "workface"
    tree.mkdir()
    for entry in (REPO_ROOT / "workface").iterdir():
        if entry.name != "__pycache__":
            (tree / entry.name).symlink_to(entry)
    for name in MAPPED_PACKAGES:
        (tree / name).symlink_to(REPO_ROOT / name)
    return tree


def test_the_import_contracts_hold(tmp_path):
    workface_tree(tmp_path)
    result = subprocess.run([_tool("lint-imports"), "--config", str(CONTRACTS)], cwd=tmp_path,
                            capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(tmp_path)))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


def test_ruff_finds_nothing():
    result = subprocess.run([_tool("ruff"), "check", "--no-cache", str(REPO_ROOT)], cwd=REPO_ROOT,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
