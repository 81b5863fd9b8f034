"""``OUT/summary.html``: the one page a site manager opens in the morning.

Every capture with its board picture (``<capture>/board.png``, linked, not copied), its current step,
its task counts and what to deliver; failed captures with their error. The page is self-contained
HTML with relative links, so the whole OUT folder can be copied or served as it is.
"""

import html
import os
from collections.abc import Sequence
from pathlib import Path
from urllib.parse import quote

from workface.core.io.atomic_files import write_text_atomic
from workface.core.io.report import BOARD_PNG_NAME

PAGE_NAME = "summary.html"
_STYLE = """body{font-family:sans-serif;margin:2em}section{border-top:1px solid #ccc;padding:1em 0}
.failed h2{color:#b00}img{max-width:48em;width:100%}dt{font-weight:bold;float:left;width:10em}dd{margin-left:11em}"""


def write_summary_page(out_dir: str | os.PathLike, rows: Sequence[dict], title: str = "Workface batch") -> Path:
    """Write summary.html for ``rows`` (summary rows, :mod:`workface.batch.summary`) into ``out_dir``."""
    ok = sum(row["status"] == "ok" for row in rows)
    body = "\n".join(_section(row) for row in rows)
    page = (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>"
            f"<style>{_STYLE}</style></head>\n<body><h1>{html.escape(title)}</h1>\n"
            f"<p>{ok} of {len(rows)} captures ok, {len(rows) - ok} failed.</p>\n{body}\n</body></html>\n")
    return write_text_atomic(Path(out_dir) / PAGE_NAME, page)


def _section(row: dict) -> str:
    capture = html.escape(row["capture"])
    facts = [("Model", Path(row["model"]).name), ("Date", row["date"] or "–")]
    if row["status"] != "ok":
        facts.append(("Error", row["error"]))
        return f"<section class=\"failed\"><h2>{capture}: failed</h2>{_facts(facts)}</section>"
    facts += [("Current step", row["current_step"]), ("Tasks", f"{row['tasks_complete']} complete, "
                                                              f"{row['tasks_in_progress']} in progress"),
              ("Deliver", row["deliver"]), ("Reused", "yes" if row["reused"] else "no")]
    board = f"{quote(row['capture'])}/{BOARD_PNG_NAME}"
    return (f"<section class=\"ok\"><h2>{capture}</h2>{_facts(facts)}"
            f"<a href=\"{board}\"><img src=\"{board}\" alt=\"progress board of {capture}\"></a></section>")


def _facts(facts) -> str:
    items = "".join(f"<dt>{html.escape(name)}</dt><dd>{html.escape(str(value))}</dd>" for name, value in facts)
    return f"<dl>{items}</dl>"
