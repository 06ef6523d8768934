"""Where a benchmark writes its report.

By default into ``bench/out/`` (untracked), so running a benchmark never rewrites the committed
reference; ``UPDATE_REFERENCE=1`` writes ``bench/results/`` (the numbers the README quotes), and
``BENCH_OUT_DIR`` names another folder.
"""

from __future__ import annotations

import os
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent
REFERENCE_DIR = BENCH_DIR / "results"
SCRATCH_DIR = BENCH_DIR / "out"


def report_path(name: str) -> Path:
    """The file a benchmark writes its report ``name`` to (its folder is made when written)."""
    if os.environ.get("UPDATE_REFERENCE") == "1":
        return REFERENCE_DIR / name
    return Path(os.environ.get("BENCH_OUT_DIR") or SCRATCH_DIR) / name


def write_report(path: Path, text: str) -> None:
    """Write a benchmark's report ``text`` to ``path`` (from :func:`report_path`), making its folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
