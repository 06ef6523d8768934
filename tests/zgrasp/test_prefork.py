"""Services forked from the preloaded zygote (``zgrasp/prefork.py``): each one a process of its own."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from zgrasp.common.config import CONFIG_ENV
from zgrasp.common.transport import ROUTER_ENV
from zgrasp.prefork import PREFORK_ENV, ForkedProcess, start_process, zygote_for
from zgrasp.stack import free_loopback_endpoint, service_command

LINE_WAIT_S = 60.0
EXIT_WAIT_S = 20.0


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "zgrasp.cli", *args]


def first_line(proc) -> str:
    """The child's first line of output (the test fails rather than hangs on a silent child)."""
    deadline = time.monotonic() + LINE_WAIT_S
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line.strip():
            return line.strip()
        if proc.poll() is not None:
            break
    raise AssertionError(f"no output from pid {proc.pid} (exit {proc.poll()})")


def test_a_forked_router_has_its_own_environment_directory_session_and_output(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    endpoint = free_loopback_endpoint()
    env = {**os.environ, ROUTER_ENV: endpoint}
    proc = start_process(cli("serve", "router"), env)
    try:
        assert isinstance(proc, ForkedProcess)
        assert first_line(proc) == f"[router] listening on {endpoint}"   # $ZGRASP_ROUTER read in the child
        assert os.readlink(f"/proc/{proc.pid}/cwd") == str(tmp_path)
        assert open(f"/proc/{proc.pid}/cmdline").read().strip("\0").split() == cli("serve", "router")   # as `ps` shows it
        assert os.getsid(proc.pid) == proc.pid and os.getpgid(proc.pid) == proc.pid
        assert proc.poll() is None
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
    # 0 once the router's own SIGTERM handler is in (it prints its line first), else killed by it
    assert proc.wait(EXIT_WAIT_S) in (0, -signal.SIGTERM)


def test_a_forked_process_reports_its_exit_code_and_error_output():
    proc = start_process(cli("serve", "no-such-service"), dict(os.environ))
    assert proc.wait(EXIT_WAIT_S) == 2
    assert "usage: grasp serve NAME" in proc.stdout.read()


def test_a_killed_child_reports_the_signal_as_popen_does():
    proc = start_process(cli("serve", "router", "--listen", free_loopback_endpoint()), dict(os.environ))
    first_line(proc)
    os.killpg(proc.pid, signal.SIGKILL)
    assert proc.wait(EXIT_WAIT_S) == -signal.SIGKILL
    running = start_process(cli("serve", "router", "--listen", free_loopback_endpoint()), dict(os.environ))
    try:
        with pytest.raises(subprocess.TimeoutExpired):
            running.wait(0.05)
    finally:
        os.killpg(running.pid, signal.SIGKILL)
    assert running.wait(EXIT_WAIT_S) == -signal.SIGKILL


def test_the_config_directory_picks_the_zygote_and_prefork_can_be_turned_off(tmp_path):
    env = dict(os.environ)
    assert zygote_for(env) is zygote_for({**env, ROUTER_ENV: "tcp/127.0.0.1:1"})   # read at run time
    assert zygote_for(env) is not zygote_for({**env, CONFIG_ENV: str(tmp_path)})   # read at import
    proc = start_process(cli("serve", "no-such-service"), {**env, PREFORK_ENV: "0"})
    assert isinstance(proc, subprocess.Popen)
    assert proc.wait(EXIT_WAIT_S) == 2
    assert not isinstance(start_process([sys.executable, "-c", "pass"], env), ForkedProcess)


PROBE = """
import json, sys, threading
from zgrasp.prefork import preload
left = preload()
print(json.dumps({"left": left, "modules": sorted(sys.modules), "threads": threading.active_count()}))
"""


def test_the_zygote_preloads_the_services_modules_but_never_rerun_or_sapien():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    seen = json.loads(out.stdout.splitlines()[-1])
    tops = {m.split(".")[0] for m in seen["modules"]}
    assert tops & {"rerun", "rerun_bindings", "sapien", "coacd"} == set()
    assert seen["threads"] == 1   # nothing but the main thread may be forked
    assert {"numpy", "scipy", "trimesh", "pydantic", "zenoh", "pyarrow"} <= tops
    assert {"zgrasp.common.messages", "zgrasp.services.planner.multi_approach", "zgrasp.common.robot_model"} <= set(
        seen["modules"])
    assert "zgrasp.services.planner.service" in seen["left"]   # it logs to Rerun: imported in the child


def test_service_commands_are_what_the_zygote_runs():
    assert service_command("gripper", "r", "tcp/127.0.0.1:1")[:3] == cli()
