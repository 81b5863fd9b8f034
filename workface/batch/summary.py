"""The batch's summary: ``OUT/summary.csv`` and ``OUT/summary.json``, one row per capture.

Columns: ``capture, model, date, status (ok|failed), current_step, tasks_complete, tasks_in_progress,
deliver`` (a short text such as ``7 x Standard brick``), ``seconds`` (the capture's stages, summed),
``worker`` (the Dask worker of its detect stage), ``reused`` (an earlier batch's result, its inputs
unchanged) and ``error``. summary.json also gives each capture's wall and CPU seconds per stage.
"""

import csv
import io
import os
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from workface.core.io.atomic_files import write_json_atomic, write_text_atomic

SUMMARY_COLUMNS = ("capture", "model", "date", "status", "current_step", "tasks_complete", "tasks_in_progress",
                   "deliver", "seconds", "worker", "reused", "error")
CSV_NAME = "summary.csv"
JSON_NAME = "summary.json"
#: The deliver text when the current step is past the last one.
NOTHING_TO_DELIVER = "nothing (complete)"


def deliver_text(materials) -> str:
    """``"7 x Standard brick; 2 x CMU"`` from MaterialDelivery entries (a material in several tasks summed)."""
    counts = Counter()
    for material in materials:
        counts[material.material] += material.count
    return "; ".join(f"{count} x {name}" for name, count in counts.items()) or NOTHING_TO_DELIVER


def failed_row(capture, error: str, stage_seconds: dict[str, float] | None = None, worker: str = "") -> dict:
    """The summary row of a capture that failed with ``error``."""
    stage_seconds = stage_seconds or {}
    return {"capture": capture.capture, "model": str(capture.model),
            "date": capture.date.isoformat() if capture.date else "", "status": "failed", "current_step": None,
            "tasks_complete": None, "tasks_in_progress": None, "deliver": "",
            "seconds": round(sum(stage_seconds.values()), 2), "worker": worker, "reused": False, "error": error,
            "stage_seconds": rounded_seconds(stage_seconds)}


def rounded_seconds(seconds: dict[str, float]) -> dict[str, float]:
    """Seconds per stage to the millisecond, as the summary gives them."""
    return {stage: round(value, 3) for stage, value in seconds.items()}


def write_summary(out_dir: str | os.PathLike, rows: Sequence[dict]) -> tuple[Path, Path]:
    """Write summary.csv and summary.json into ``out_dir``, each atomically; returns their paths."""
    out_dir = Path(out_dir)
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=SUMMARY_COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows({name: "" if row.get(name) is None else row.get(name) for name in SUMMARY_COLUMNS}
                     for row in rows)
    csv_path = write_text_atomic(out_dir / CSV_NAME, text.getvalue())
    counts = Counter(row["status"] for row in rows)
    json_path = write_json_atomic(out_dir / JSON_NAME, {
        "format": "workface-batch-summary", "version": 1, "n_captures": len(rows), "n_ok": counts["ok"],
        "n_failed": counts["failed"], "n_reused": sum(bool(row["reused"]) for row in rows), "captures": list(rows)})
    return csv_path, json_path
