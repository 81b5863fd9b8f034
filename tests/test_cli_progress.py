"""The command line's progress: a bar on a terminal, a line now and then in a log."""

from workface.cli._progress import ProgressBar


def test_a_redirected_run_writes_a_progress_line_once_its_interval_has_passed(capsys):
    with ProgressBar("evaluate", log_interval=0.0) as progress:
        progress(0.25, "case 1 of 4: rendering")
        progress(0.5, "case 2 of 4: reconstructing")
    assert capsys.readouterr().err.splitlines() == ["evaluate: 25% case 1 of 4: rendering",
                                                   "evaluate: 50% case 2 of 4: reconstructing"]


def test_a_short_redirected_run_writes_no_progress_lines(capsys):
    with ProgressBar("detect") as progress:
        for step in range(100):
            progress(step / 100, f"step {step}")
    assert capsys.readouterr().err == ""
