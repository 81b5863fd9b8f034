"""The evaluation report folder: Table 2 and the case records as JSON, the Markdown report and its figures.

:func:`write_evaluation_report` turns the case records of a run (:func:`workface.evaluation.runner.run_grid`)
into ``evaluation.json`` (the rows, :func:`workface.evaluation.table.aggregate`), ``evaluation-cases.json``
(the records, which a later run can reuse), the P histograms of each detection method, the board of
the paper's failure case, and ``evaluation.md``.
"""

import shutil
from collections.abc import Sequence
from pathlib import Path

from workface.evaluation import table


def write_evaluation_report(results: Sequence[dict], work_dir: Path, output: Path,
                            command: str) -> tuple[list[dict], str]:
    """Write the report folder ``output`` for the case records ``results``; return its rows and Markdown.

    Parameters
    ----------
    results : sequence of dict
        Case records (``runner.run_case``), in grid order.
    work_dir : Path
        The run's work folder, where the cases' report folders are.
    output : Path
        The report folder.
    command : str
        The command line that made the report, quoted in it.
    """
    from workface.core.detection.pipeline import DetectionParameters

    rows = table.aggregate(results)
    threshold = DetectionParameters().threshold
    margin_by_method = table.margins_by_method(results, threshold)
    figures = [table.plot_distributions(group, threshold, output / table.histogram_name(method), method).name
               for method, group in table.by_detection_method(results).items()]
    failure = copy_failure_board(results, work_dir, output)
    if failure is not None:
        figures.append(failure)
    stage_seconds = sum(sum(r["seconds"].values()) for r in results)
    table.write_json(output / "evaluation.json", rows)
    table.write_json(output / "evaluation-cases.json", results)
    markdown = table.markdown(rows, margin_by_method, stage_seconds, figures, command)
    (output / "evaluation.md").write_text(markdown)
    return rows, markdown


def mistaken_without_occlusion(rows: Sequence[dict]) -> int:
    """Mistaken steps over the rows of :func:`~workface.evaluation.table.aggregate` but the occluded ones
    (``sim. occluded...``): the paper's method failed there too, and the rows measure how."""
    return sum(row["mistaken_steps"] for row in rows if not row["setting"].startswith("sim. occluded"))


def copy_failure_board(results: Sequence[dict], work_dir: Path, output: Path) -> str | None:
    """Copy the progress board of the paper's failure case (step 23 occluded), if it ran; return its name.

    A report rewritten from reused records, in a fresh work folder, has no board to copy: it keeps
    the one an earlier run of those records left in ``output``.
    """
    for result in results:
        case = result["case"]
        if case["occluders"] and case["built_through"] == 23 and not case.get("occlusion_aware"):
            board = Path(work_dir) / result["report_dir"] / "board.png"
            target = output / "evaluation-occluded-step23-board.png"
            if board.exists():
                shutil.copyfile(board, target)
            if target.exists():
                return target.name
    return None
