"""common/service_runtime.py through a real service process (the gripper: it starts without a sim):
flags and parameters, the liveliness token, the recording part per episode, a clean SIGTERM."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest

from tests.common.inbox import wait_matching
from zgrasp.common.keys import Keys
from zgrasp.common.messages import EpisodeEvent
from zgrasp.common.recording import part_path
from zgrasp.common.transport import open_router, open_session, publisher, wait_alive, wait_gone
from zgrasp.stack import free_loopback_endpoint, service_command

READY_S = 60.0   # bounds on event waits on a loaded machine, not timing assertions
SERVICE = "gripper"


def serve(*extra: str, robot: str = "rt", router: str = "tcp/127.0.0.1:1") -> subprocess.Popen:
    return subprocess.Popen([*service_command(SERVICE, robot, router), *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})


@pytest.mark.parametrize("flags, needle", [
    (["--set", "default_force_n=-1"], "default_force_n"),
    (["--set", "no_such_parameter=1"], "no_such_parameter"),
    (["--set", "novalue"], "name=value"),
    (["--params", "/nonexistent/gripper.toml"], "parameter file not found"),
])
def test_bad_parameters_exit_2_naming_the_problem_before_any_session(flags, needle):
    """The router endpoint leads nowhere: the parameters are refused before a session is opened."""
    proc = serve(*flags)
    _, err = proc.communicate(timeout=READY_S)
    assert proc.returncode == 2, err
    first = err.strip().splitlines()[0]
    assert first.startswith(f"grasp serve {SERVICE}: ") and needle in err, err


@pytest.fixture(scope="module")
def running(tmp_path_factory):
    endpoint = free_loopback_endpoint()
    router = open_router(endpoint)
    robot = f"rt{os.getpid()}"
    runs = tmp_path_factory.mktemp("runs")
    proc = serve("--runs-dir", str(runs), robot=robot, router=endpoint)
    session = open_session(endpoint)
    keys = Keys(robot)
    try:
        if wait_alive(session, [keys.alive(SERVICE)], READY_S):
            proc.kill()
            pytest.fail(f"{SERVICE} never came up: {proc.communicate(timeout=10)}")
        yield proc, session, keys, runs
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        session.close()
        router.close()


def test_episode_events_open_and_close_the_services_recording_part(running):
    """The part goes under the service's own runs directory, in the event's folder and episode names."""
    proc, session, keys, runs = running
    events = publisher(session, keys.executive_events)
    assert wait_matching(events.publisher, READY_S), "the service does not follow the executive's events"
    token = keys.recording(SERVICE)
    where = runs / "bench-x" / "ep"
    events(EpisodeEvent(episode_id="ep", phase="begin", recording_id="rec-rt", runs_subdir="bench-x",
                        start_wall_s=time.time()))
    assert wait_alive(session, [token], READY_S) == [], "no recording token after the episode began"
    assert part_path(where, SERVICE + ".partial").exists() and not part_path(where, SERVICE).exists()
    events(EpisodeEvent(episode_id="ep", phase="end"))
    assert wait_gone(session, [token], READY_S) == [], "recording token still held after the episode ended"
    assert part_path(where, SERVICE).exists() and not part_path(where, SERVICE + ".partial").exists()
    assert proc.poll() is None


def test_sigterm_withdraws_the_token_and_exits_cleanly(running):
    proc, session, keys, _ = running
    proc.send_signal(signal.SIGTERM)
    assert wait_gone(session, [keys.alive(SERVICE)], READY_S) == []
    proc.wait(timeout=READY_S)
    out, err = proc.communicate()
    assert proc.returncode == 0, err
    assert f"[{SERVICE}] INFO zgrasp.{SERVICE}: ready (robot {keys.robot})" in err + out
