"""The physics clock's publish hook: once every publish period of sim time, capped in wall time."""

from __future__ import annotations

import time

import numpy as np

from zgrasp.services.sim.physics import Physics


def _hook_calls(world, max_wall_hz: float, hold_s: float) -> tuple[list[tuple[int, float]], float, Physics]:
    """(step, monotonic time) of each hook call while a fresh clock on ``world``'s scene holds ``hold_s``."""
    params = world.params.model_copy(update={"joint_state_publish_max_wall_hz": max_wall_hz})
    calls: list[tuple[int, float]] = []
    physics = Physics(world.scene, world._robot, world._fingers, params,
                      lambda: calls.append((physics.steps, time.monotonic())))
    t0 = time.monotonic()
    physics.hold(hold_s)
    return calls, time.monotonic() - t0, physics


def _period_steps(world) -> int:
    return round(world.params.physics_hz / world.params.joint_state_publish_hz)


def test_hook_runs_every_publish_period_of_sim_time(home):
    calls, _, physics = _hook_calls(home, max_wall_hz=1e9, hold_s=1.0)
    period = _period_steps(home)
    assert [step for step, _ in calls] == list(range(period, physics.steps + 1, period))


def test_hook_is_capped_in_wall_time(home):
    cap_hz = 20.0
    calls, wall_s, physics = _hook_calls(home, max_wall_hz=cap_hz, hold_s=3.0)
    assert physics.steps == 1500
    # the first period publishes; after that at most one call per 1 / cap_hz of wall time, on period steps
    assert 1 <= len(calls) <= 1 + wall_s * cap_hz
    assert calls[0][0] == _period_steps(home)
    assert all(step % _period_steps(home) == 0 for step, _ in calls)
    assert np.all(np.diff([t for _, t in calls]) >= 1 / cap_hz - 1e-3)
