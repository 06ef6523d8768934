"""Jerk-limited timing of a straight joint-space move with Ruckig (``pip install ruckig``), for the
servo stream of a real arm.

The arm service's own timing (``services/arm/trajectory.py``) limits velocity and acceleration,
so the acceleration steps at its switch points; a real controller prefers a bounded jerk. For a
move that is one straight line in joint space from rest to rest (a free move without via
points), Ruckig's phase-synchronised profile keeps every joint on that same line — the
collision-checked path is unchanged — with velocity, acceleration and jerk limited. Other paths
(via points, Cartesian lines) keep the service's timing.
"""

from __future__ import annotations

import importlib.util

import numpy as np

from zgrasp.common.messages import JointTrajectory
from zgrasp.services.arm.trajectory import finite_differences

_STRAIGHT_TOLERANCE_RAD = 1e-9  # samples this close to the start-goal line: a straight move


def ruckig_available() -> bool:
    return importlib.util.find_spec("ruckig") is not None


def straight_line(traj: JointTrajectory) -> bool:
    """True when every sample of ``traj`` lies on the joint-space segment from its start to its goal."""
    Q = np.asarray(traj.positions, float)
    d = Q[-1] - Q[0]
    if not np.any(d):
        return False
    s = np.clip((Q - Q[0]) @ d / (d @ d), 0.0, 1.0)
    return bool(np.max(np.abs(Q - (Q[0] + s[:, None] * d))) < _STRAIGHT_TOLERANCE_RAD)


def planned_speed_fraction(traj: JointTrajectory, vmax: np.ndarray, amax: np.ndarray) -> tuple[float, float]:
    """The largest fraction of the velocity and of the acceleration caps ``traj`` uses (its
    request's speed scale, as planned)."""
    vel, acc = finite_differences(np.asarray(traj.times, float), np.asarray(traj.positions, float))
    return float(np.max(np.abs(vel) / vmax)), float(np.max(np.abs(acc) / amax))


def jerk_limited_commands(traj: JointTrajectory, period_s: float, vmax: np.ndarray, amax: np.ndarray,
                          jmax: np.ndarray) -> np.ndarray:
    """Joint targets (M, 6) every ``period_s`` of a rest-to-rest, phase-synchronised Ruckig profile
    from ``traj``'s start to its goal, under ``vmax`` (rad/s), ``amax`` (rad/s^2), ``jmax``
    (rad/s^3) scaled to the fraction of the caps ``traj`` was planned at. Call only for a
    :func:`straight_line` trajectory; the last target is exactly the goal."""
    from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory

    Q = np.asarray(traj.positions, float)
    n = Q.shape[1]
    v_frac, a_frac = planned_speed_fraction(traj, vmax, amax)
    inp = InputParameter(n)
    inp.current_position, inp.target_position = Q[0].tolist(), Q[-1].tolist()
    inp.current_velocity = inp.current_acceleration = inp.target_velocity = inp.target_acceleration = [0.0] * n
    inp.max_velocity = (vmax * max(v_frac, 1e-6)).tolist()
    inp.max_acceleration = (amax * max(a_frac, 1e-6)).tolist()
    inp.max_jerk = (jmax * max(a_frac, 1e-6)).tolist()
    inp.synchronization = Synchronization.Phase
    profile = Trajectory(n)
    result = Ruckig(n).calculate(inp, profile)
    if result not in (Result.Working, Result.Finished):
        raise ValueError(f"ruckig could not time the move: {result}")
    steps = max(1, int(np.ceil(profile.duration / period_s - 1e-9)))
    t = np.minimum(np.arange(steps + 1) * period_s, profile.duration)
    out = np.array([profile.at_time(float(ti))[0] for ti in t])
    out[-1] = Q[-1]
    return out
