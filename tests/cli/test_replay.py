"""``grasp replay``: the web viewer on loopback for machines with no display, and hints that work
from where they are printed."""

from __future__ import annotations

import os
import queue
import shlex
import signal
import subprocess
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from zgrasp.replay import replay_hint
from zgrasp.services.planner.sample import sample_cloud
from zgrasp.stack import free_loopback_endpoint

from .conftest import GRASP

LISTEN_STATE = "0A"
LOOPBACK_HEX = "0100007F"  # 127.0.0.1 as /proc/net/tcp writes it


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """A real recording: ``grasp plan --rrd`` on a sample cloud, stored as episode ``ep1`` of a runs dir."""
    folder = tmp_path_factory.mktemp("replay")
    points, T = sample_cloud(seed=0)
    np.savez(folder / "cloud.npz", points=points, T_world_sensor=T)
    rrd = folder / "elsewhere-runs" / "ep1" / "episode.rrd"
    rrd.parent.mkdir(parents=True)
    out = subprocess.run([GRASP, "plan", str(folder / "cloud.npz"), "--rrd", str(rrd)], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0 and rrd.stat().st_size > 0, out.stderr
    return rrd


def listeners(port: int) -> set[str]:
    """Local addresses (hex, as the kernel lists them) with a TCP socket listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.rsplit(":", 1)
            if state == LISTEN_STATE and int(hex_port, 16) == port:
                found.add(address)
    return found


def wait_for_line(proc: subprocess.Popen, needle: str, timeout_s: float) -> str:
    """Read the process's output until a line contains ``needle``; what it printed if it never does.
    A thread reads the lines: select() on the pipe would not see lines already in the text buffer."""
    lines: queue.Queue[str | None] = queue.Queue()

    def pump():
        for line in proc.stdout:
            lines.put(line)
        lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    seen, deadline = [], time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        try:
            line = lines.get(timeout=left)
        except queue.Empty:
            break
        if line is None:
            break
        seen.append(line)
        if needle in line:
            return line
    pytest.fail(f"never printed {needle!r}:\n{''.join(seen)[-2000:]}")


def test_web_viewer_serves_on_loopback_only(recording):
    web_port, grpc_port = (int(free_loopback_endpoint().rsplit(":", 1)[1]) for _ in range(2))
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.Popen([GRASP, "replay", str(recording), "--web", "--web-port", str(web_port),
                             "--grpc-port", str(grpc_port)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        wait_for_line(proc, "Hosting a web-viewer", timeout_s=60)
        with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=10) as page:
            assert page.status == 200
        assert listeners(web_port) == {LOOPBACK_HEX} and listeners(grpc_port) == {LOOPBACK_HEX}
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)


def test_no_display_and_no_web_is_one_line_naming_the_fix(recording):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = subprocess.run([GRASP, "replay", str(recording)], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    assert "--web" in out.stderr


def test_replay_hint_works_from_where_it_is_printed(recording, tmp_path, monkeypatch):
    runs_dir = recording.parent.parent
    monkeypatch.chdir(tmp_path)  # somewhere the default ./runs does not hold the episode
    hint = replay_hint("ep1", runs_dir)
    assert "--runs-dir" in hint
    words = shlex.split(hint)
    assert words[:2] == ["grasp", "replay"]
    out = subprocess.run([GRASP, *words[1:], "--print-path"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert Path(out.stdout.strip()).resolve() == recording.resolve()
