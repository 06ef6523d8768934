"""Faults under ``grasp up``: kill -9 a service mid-episode, restart the router, Ctrl-C mid-episode.

One real ``grasp up`` (router + six services, restart supervision) and the real ``grasp run``
command line; the kills land while the executive is in a known phase (from its events).
"""

from __future__ import annotations

import re
import signal

import pytest

from common.keys import Keys
from common.transport import wait_alive, wait_gone
from tests.zgrasp.up import EPISODE_TIMEOUT_S, READY_TIMEOUT_S, Up, assert_recorded, finished, kill_mid_episode

# service -> (the executive phase during which it is killed, the phase the episode then fails in):
# the arm and the sim die while executing a move; the planner and the gripper die in the phase
# before the one that needs them.
KILLS = {
    "arm": ("pregrasp", "pregrasp"),
    "sim": ("lift", "lift"),
    "planner": ("look", "plan"),
    "gripper": ("approach", "close"),
}


@pytest.fixture(scope="module")
def up(tmp_path_factory):
    u = Up(tmp_path_factory.mktemp("faults"), "--set", "restart_backoff_initial_s=0.5")
    try:
        u.wait_ready()
        yield u
    finally:
        u.close()


@pytest.mark.parametrize("service", list(KILLS))
def test_a_service_killed_mid_episode_leaves_a_full_record(up, service):
    kill_phase, failed_phase = KILLS[service]
    run, result = kill_mid_episode(up, service, kill_phase)
    assert run.returncode == 1 and not result["success"]
    assert result["failure_phase"] == failed_phase, result["failure_reason"]
    assert re.search(rf"\b{service}\b", result["failure_reason"]), result["failure_reason"]
    assert_recorded(up, result)
    up.wait_ready([service])  # the supervisor brought it back
    log = up.log_path.read_text()
    assert re.search(rf"\[supervisor\] {service} died \(killed by signal 9\); restarting it", log), log[-2000:]
    assert re.search(rf"\[supervisor\] {service} restarted \(pid \d+", log), log[-2000:]


def test_the_next_episode_succeeds_on_the_restarted_services(up):
    result = finished(up.run(seed=0))
    assert result["success"], f"{result['failure_phase']}: {result['failure_reason']}"
    assert_recorded(up, result)


def test_router_restart_services_reconnect_and_the_next_episode_succeeds(up):
    probe = Keys(up.robot).alive("executive")
    up.kill("router")
    assert wait_gone(up.session, [probe], READY_TIMEOUT_S) == []
    assert wait_alive(up.session, [probe], READY_TIMEOUT_S) == [], "the test's own session did not reconnect"
    up.wait_ready()
    result = finished(up.run(seed=0))
    assert result["success"], f"{result['failure_phase']}: {result['failure_reason']}"
    assert_recorded(up, result)
    assert "[supervisor] router died (killed by signal 9); restarting it" in up.log_path.read_text()


def test_ctrl_c_mid_episode_stops_the_stack_after_the_episode_is_recorded(up):
    """Last: it stops the module's stack."""
    earlier = {ev.episode_id for ev in up.events.messages}
    run = up.run(seed=0)
    started = up.events.wait_for(lambda ev: ev.phase == "approach" and ev.episode_id not in earlier, EPISODE_TIMEOUT_S)
    assert started is not None, "the episode never reached the approach"
    up.proc.send_signal(signal.SIGINT)
    result = finished(run)
    assert result["episode_id"] == started.episode_id
    assert_recorded(up, result)
    assert up.proc.wait(timeout=READY_TIMEOUT_S) == 0
