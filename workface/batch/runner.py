"""A whole batch: reuse what is unchanged, submit the rest, gather every capture, write the summary.

A capture is reused when its folder holds the record of an ok result (``batch-capture.json``) whose
inputs' hash matches the capture's now and its report is still there. Every other capture is
submitted (:mod:`workface.batch.capture_graph`) and gathered as it finishes; one that fails is a row
with its error and the batch goes on. Stopped (Ctrl-C, SIGTERM), the batch cancels what is still
running; finished captures stay in their folders, and the next run reuses them.
"""

import json
import uuid
from collections.abc import Sequence
from pathlib import Path

from workface.batch.capture_graph import capture_outcome, submit_capture
from workface.batch.input_hashes import capture_hash
from workface.batch.manifest import Capture
from workface.batch.stages import RECORD_NAME, BatchSettings
from workface.batch.summary import write_summary
from workface.batch.summary_page import write_summary_page
from workface.core.io.output_folders import check_output_folder
from workface.core.io.report import REPORT_NAME
from workface.core.progress import ProgressCallback, report


def run_batch(captures: Sequence[Capture], out_dir, client, settings: BatchSettings | None = None,
              retries: int = 1, progress: ProgressCallback | None = None) -> list[dict]:
    """Run ``captures`` on ``client``'s cluster into ``out_dir``; returns the summary rows, in manifest order.

    ``out_dir`` receives one folder per capture and summary.csv, summary.json and summary.html.
    ``retries``: how often a crashed stage runs again (:func:`~workface.batch.capture_graph.submit_capture`).
    """
    from distributed import as_completed

    settings = settings or BatchSettings()
    # Workers on other machines, or started elsewhere, know no working folder of ours.
    out_dir = check_output_folder(out_dir, "batch folder").absolute()
    run_id = uuid.uuid4().hex[:8]
    rows, pending = {}, {}
    for capture in captures:
        inputs_hash = capture_hash(capture, settings.to_dict())
        reused = reused_row(out_dir / capture.capture, inputs_hash)
        if reused is not None:
            rows[capture.capture] = reused
        else:
            pending[submit_capture(client, capture, out_dir, settings, inputs_hash, run_id, retries)] = capture
    _report(progress, rows, len(captures))
    try:
        for future in as_completed(list(pending)):
            capture = pending.pop(future)
            rows[capture.capture] = capture_outcome(future, capture)
            _report(progress, rows, len(captures))
    except BaseException:
        client.cancel(list(pending))
        raise
    ordered = [rows[capture.capture] for capture in captures]
    write_summary(out_dir, ordered)
    write_summary_page(out_dir, ordered)
    return ordered


def reused_row(folder: Path, inputs_hash: str | None) -> dict | None:
    """The recorded row of ``folder``'s capture, marked reused, when its inputs' hash is ``inputs_hash``."""
    if inputs_hash is None or not (folder / REPORT_NAME).is_file():
        return None
    try:
        record = json.loads((folder / RECORD_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("inputs_hash") != inputs_hash or not isinstance(
            record.get("row"), dict):
        return None
    return record["row"] | {"reused": True}


def _report(progress: ProgressCallback | None, rows: dict, total: int) -> None:
    failed = sum(row["status"] == "failed" for row in rows.values())
    report(progress, len(rows) / total, f"{len(rows)}/{total} captures done, {failed} failed")
