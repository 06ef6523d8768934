"""``grasp bench`` starts its watchdog (``python -m zgrasp.bench.reaper``) without a runpy warning:
the package must not import the module it is asked to run as ``__main__``."""

from __future__ import annotations

import subprocess
import sys


def test_bench_watchdog_starts_without_warnings(tmp_path):
    out = subprocess.run([sys.executable, "-W", "error::RuntimeWarning", "-m", "zgrasp.bench.reaper"], input="done\n",
                         cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "RuntimeWarning" not in out.stderr, out.stderr
