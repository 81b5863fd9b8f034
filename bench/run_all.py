"""Run every ``bench/bench_*.py`` in turn and print their tables.

Each bench runs in its own process (so one bench's imports and threads cannot skew another's
timings) with this interpreter; the exit code is non-zero if any bench failed.

Run: ``.venv/bin/python bench/run_all.py [NAME_FRAGMENT ...]`` (fragments select benches by file name).
"""

import subprocess
import sys
import time
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent


def bench_scripts(fragments: list[str]) -> list[Path]:
    """The bench scripts, sorted by name; only those whose name contains one of ``fragments`` if any are given."""
    scripts = sorted(BENCH_DIR.glob("bench_*.py"))
    if fragments:
        scripts = [s for s in scripts if any(fragment in s.name for fragment in fragments)]
    return scripts


def main(argv: list[str] | None = None) -> int:
    fragments = sys.argv[1:] if argv is None else argv
    scripts = bench_scripts(fragments)
    if not scripts:
        print("no bench scripts matched", file=sys.stderr)
        return 2
    failed = []
    for script in scripts:
        print(f"## {script.name}\n", flush=True)
        start = time.perf_counter()
        result = subprocess.run([sys.executable, str(script)], cwd=BENCH_DIR.parent)
        print(f"\n({script.name}: {time.perf_counter() - start:.0f} s, exit code {result.returncode})\n", flush=True)
        if result.returncode != 0:
            failed.append(script.name)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
