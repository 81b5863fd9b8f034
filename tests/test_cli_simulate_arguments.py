"""``workface simulate`` checks what it is asked for before it renders anything."""

import pytest

from workface.cli import main


@pytest.mark.parametrize("built_through", ["999", "-1"])
def test_a_step_outside_the_plan_is_one_error_line_and_nothing_is_rendered(sample_dir, tmp_path, capsys,
                                                                           built_through):
    # cmu_corner.ifc has 10 steps; synth-cloud refuses the same steps.
    out = tmp_path / "photos"
    assert main(["simulate", str(sample_dir / "cmu_corner.ifc"), "--built-through", built_through,
                 "--rig-preset", "group4", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"workface: error: --built-through must be between 0 and the last plan step 10, "
                   f"got {built_through}\n")
    assert not out.exists()
