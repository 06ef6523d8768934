"""``grasp up``: configuration errors in one line, the Zenoh config file merged under zgrasp's
defaults, the insecure-listen warning, and the stop policy keeping the failing episode's record."""

from __future__ import annotations

import json
import os
import re
import select
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import pytest

from tests.zgrasp.up import Up, assert_recorded, children, kill_mid_episode
from zgrasp.common.config import ConfigError
from zgrasp.common.service_runtime import RUNS_DIR_ENV
from zgrasp.common.transport import (
    ROUTER_ENV,
    ZENOH_CONFIG_ENV,
    RemoteError,
    insecure_listen_warning,
    open_session,
    session_config,
)
from zgrasp.stack import Stack, free_loopback_endpoint


def grasp_up(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    env = {**{k: v for k, v in os.environ.items() if k != ZENOH_CONFIG_ENV}, **(env or {})}
    return subprocess.run([sys.executable, "-m", "zgrasp.cli", "up", *args], check=False, capture_output=True,
                          text=True, env=env, timeout=120)


def assert_one_line_error(done: subprocess.CompletedProcess, *words: str) -> None:
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    for word in words:
        assert word in lines[0], lines[0]


def test_a_tls_endpoint_without_certificates_is_a_one_line_error():
    tls = free_loopback_endpoint().replace("tcp/", "tls/")
    done = grasp_up("--router", tls, "--robot", "nocerts")
    assert_one_line_error(done, tls, "needs TLS certificates", "listen_certificate", "grasp certs")


def test_a_missing_zenoh_config_file_is_a_one_line_error(tmp_path):
    missing = tmp_path / "nowhere.json5"
    assert_one_line_error(grasp_up("--router", free_loopback_endpoint(), "--zenoh-config", str(missing)), str(missing))
    assert_one_line_error(grasp_up("--router", free_loopback_endpoint(), env={ZENOH_CONFIG_ENV: str(missing)}),
                          str(missing))


def test_a_bad_supervisor_parameter_is_refused_before_anything_starts():
    done = grasp_up("--router", free_loopback_endpoint(), "--set", "on_service_death=explode")
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    assert done.stderr.startswith("grasp up: bad parameters for SupervisorParams") and "on_service_death" in done.stderr
    assert "ready" not in done.stdout


def test_the_file_is_merged_under_zgrasps_endpoints_and_scouting_stays_off(tmp_path):
    conf_file = tmp_path / "z.json5"
    conf_file.write_text("""{
      // comments and unquoted keys: JSON5
      mode: "peer", connect: { endpoints: ["tcp/192.0.2.1:7447"] },
      transport: { unicast: { max_links: 3, }, },
    }""")
    conf = session_config("client", connect=["tcp/127.0.0.1:7001"], config_file=str(conf_file))
    assert json.loads(conf.get_json("transport/unicast/max_links")) == 3  # from the file
    assert json.loads(conf.get_json("mode")) == "client"  # zgrasp's role and endpoint win
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7001"]
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False


def test_scouting_follows_the_file_when_it_says_so(tmp_path):
    conf_file = tmp_path / "scout.json5"
    conf_file.write_text('{ "scouting": { multicast: { enabled: true } } }')
    conf = session_config("client", connect=["tcp/127.0.0.1:7001"], config_file=str(conf_file))
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is True


def test_the_environment_names_the_file(tmp_path, monkeypatch):
    conf_file = tmp_path / "env.json5"
    conf_file.write_text("{ transport: { unicast: { max_links: 2 } } }")
    monkeypatch.setenv(ZENOH_CONFIG_ENV, str(conf_file))
    assert json.loads(session_config("client", connect=["tcp/127.0.0.1:7001"]).get_json("transport/unicast/max_links")) == 2


def test_a_file_zenoh_rejects_is_a_config_error_naming_it(tmp_path):
    conf_file = tmp_path / "bad.json5"
    conf_file.write_text('{ mode: 3 }')
    with pytest.raises(ConfigError, match=re.escape(str(conf_file))):
        session_config("client", connect=["tcp/127.0.0.1:7001"], config_file=str(conf_file))


@pytest.mark.parametrize("endpoint, loud", [
    ("tcp/0.0.0.0:7447", True), ("tcp/192.0.2.7:7447", True), ("tcp/router:7447", True), ("tcp/[::]:7447", True),
    ("tcp/127.0.0.1:7447", False), ("tcp/localhost:7447", False), ("tcp/[::1]:7447", False),
    ("tls/0.0.0.0:7447", False),
])
def test_listening_off_loopback_without_tls_is_warned_in_one_line(endpoint, loud):
    warning = insecure_listen_warning(endpoint)
    assert (warning is not None) == loud
    if loud:
        assert "WARNING" in warning and endpoint in warning and "\n" not in warning


def test_stop_policy_stops_the_stack_only_after_the_failing_episode_is_recorded(tmp_path):
    up = Up(tmp_path, "--set", "on_service_death=stop")
    try:
        up.wait_ready()
        run, result = kill_mid_episode(up, "arm", "pregrasp")
        assert run.returncode == 1 and result["failure_phase"] == "pregrasp"
        assert re.search(r"\barm\b", result["failure_reason"]), result["failure_reason"]
        assert_recorded(up, result)
        assert up.proc.wait(timeout=120) == 1
        log = up.log_path.read_text()
        assert "[supervisor] arm died (killed by signal 9); stopping the stack (the episode in progress" in log, log[-2000:]
        assert not [line for line in log.splitlines() if "restarted" in line]
    finally:
        up.close()


def wait_exit(pid: int) -> None:
    """Block until process ``pid`` (not our child) has exited."""
    fd = os.pidfd_open(pid)
    try:
        select.select([fd], [], [])
    finally:
        os.close(fd)


STACK_READY = re.compile(r"^grasp up: stack \S+ ready on ", re.MULTILINE)


def wait_until(ready: Callable[[], bool], what: str, up: subprocess.Popen, log: Path, timeout_s: float) -> None:
    """Until ``ready()``; fails when ``grasp up`` exits or ``timeout_s`` passes first."""
    deadline = time.monotonic() + timeout_s
    while not ready():
        assert up.poll() is None, f"grasp up exited ({up.returncode}): {log.read_text()[-2000:]}"
        assert time.monotonic() < deadline, f"no {what} after {timeout_s:.0f} s: {log.read_text()[-2000:]}"
        time.sleep(0.1)


def router_answers(router: str) -> bool:
    try:
        open_session(router, wait_for_router=False).close()
    except RemoteError:
        return False
    return True


def test_restarts_back_off_and_give_up_after_max_restarts(tmp_path):
    router = free_loopback_endpoint()
    with open(tmp_path / "up.log", "w") as log:
        up = subprocess.Popen([sys.executable, "-m", "zgrasp.cli", "up", "--router", router, "--services", "",
                               "--set", "restart_backoff_initial_s=0.2", "--set", "max_restarts=2"],
                              stdout=log, stderr=subprocess.STDOUT, text=True)
        try:
            log_path = tmp_path / "up.log"
            # supervising only once ready: a router killed before that is a failed start
            wait_until(lambda: STACK_READY.search(log_path.read_text()) is not None, "ready line", up, log_path, 120.0)
            for _ in range(3):
                wait_until(lambda: router_answers(router), f"router on {router}", up, log_path, 60.0)
                pid = children(up.pid)["router"]
                os.kill(pid, signal.SIGKILL)
                wait_exit(pid)
            assert up.wait(timeout=60) == 1
        finally:
            if up.poll() is None:
                up.kill()
    text = (tmp_path / "up.log").read_text()
    assert "router died (killed by signal 9); restarting it in 0.2 s (restart 1 of at most 2)" in text, text
    assert "router died (killed by signal 9); restarting it in 0.4 s (restart 2 of at most 2)" in text, text
    assert "router died (killed by signal 9); gave up after 2 restarts in a row: stopping the stack" in text, text


def test_services_start_with_one_blas_thread_unless_the_caller_sets_it(monkeypatch, tmp_path):
    """A second OpenBLAS thread spins between a service's small matrix products (the planner used
    2 s of CPU per second of planning with two): the stack's services get one, the caller's own
    setting wins, and the stack's router, config and runs directory are set on top."""
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    stack = Stack(robot="env0", router="tcp/127.0.0.1:7999", runs_dir=tmp_path, extra_env={"ZGRASP_X": "1"})
    env = stack.environment("planner")
    assert env["OPENBLAS_NUM_THREADS"] == "1"
    assert env[ROUTER_ENV] == "tcp/127.0.0.1:7999" and env[RUNS_DIR_ENV] == str(tmp_path.resolve())
    assert env["ZGRASP_X"] == "1" and env["PATH"] == os.environ["PATH"]
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")
    assert stack.environment("sim")["OPENBLAS_NUM_THREADS"] == "4"
