"""The bench's watchdog, as a real process: when the bench dies (its pipe closes without ``done``),
executives are killed outright -- an episode cut short by the stop must not write a result that
reads as finished -- and the other processes are asked to stop (SIGTERM) first."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

from zgrasp.bench.reaper import EXECUTIVE, start_time

# a stand-in service: notes a SIGTERM in its file and exits; says when its handler is in place
SERVICE = """
import signal, sys, time
def stop(*_):
    open(sys.argv[1], "w").write("SIGTERM")
    sys.exit(0)
signal.signal(signal.SIGTERM, stop)
print("ready", flush=True)
time.sleep(120)
"""


def _service(marker: Path) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", SERVICE, str(marker)], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    assert proc.stdout.readline().strip() == "ready"
    return proc


def test_a_dead_bench_gets_its_executive_killed_and_its_services_stopped(tmp_path: Path):
    executive, service = _service(tmp_path / "executive"), _service(tmp_path / "service")
    reaper = subprocess.Popen([sys.executable, "-m", "zgrasp.bench.reaper"], stdin=subprocess.PIPE, text=True,
                              start_new_session=True)
    try:
        reaper.stdin.write(f"{executive.pid} {start_time(executive.pid)} {EXECUTIVE}\n")
        reaper.stdin.write(f"{service.pid} {start_time(service.pid)}\n")
        reaper.stdin.close()  # the bench is gone without saying "done"
        assert reaper.wait(timeout=60) == 0
        assert executive.wait(timeout=30) == -signal.SIGKILL
        assert not (tmp_path / "executive").exists()  # never asked to stop: it could not finish its episode
        assert service.wait(timeout=30) == 0
        assert (tmp_path / "service").read_text() == "SIGTERM"
    finally:
        for proc in (executive, service, reaper):
            if proc.poll() is None:
                proc.kill()
