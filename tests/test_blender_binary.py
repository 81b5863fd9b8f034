"""Tier 2: Debian's real ``blender`` binary (system Python 3.11) runs workface.ifc_tools from the venv."""

from pathlib import Path

from workface.ifc_tools.elements import load_elements

PRINT_ELEMENT_COUNT = Path(__file__).resolve().parent / "blender" / "print_element_count.py"
MODEL = "schependomlaan-YTONG-Kavel-01.ifc"


def test_blender_binary_loads_an_ifc_model_and_prints_its_element_count(blender, data_dir):
    expected = load_elements(data_dir / MODEL)
    with_geometry = sum(e.has_geometry for e in expected)
    result = blender(PRINT_ELEMENT_COUNT, str(data_dir / MODEL), timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert f"workface elements: {len(expected)} (with geometry: {with_geometry})" in result.stdout


def test_a_failing_blender_script_fails_the_run(blender, tmp_path):
    result = blender(PRINT_ELEMENT_COUNT, str(tmp_path / "missing.ifc"), timeout=300)
    assert result.returncode != 0
    assert "no such file" in result.stdout + result.stderr
    assert "workface elements:" not in result.stdout
