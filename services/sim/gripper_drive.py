"""The force-controlled parallel-jaw fingers.

Both fingers follow one common width target. It ramps toward the commanded width at the gripper
speed; when closing fingers stall against something with the commanded force the drive switches to
force mode and keeps pressing with that force (see :meth:`GripperDrive.update`).
"""

from __future__ import annotations

from collections import deque
from typing import Callable

import numpy as np
import sapien

from zgrasp.common.gripper import GripperSpec
from zgrasp.services.sim.errors import BadGripperCommand
from zgrasp.services.sim.params import SimParams
from zgrasp.services.sim.robot import SimRobot

WIDTH_TOLERANCE_M = 1e-9  # float slack on the command limits
FORCE_TOLERANCE_N = 1e-9


def windowed_speed(positions: np.ndarray, window_steps: int, dt: float) -> float:
    """The largest speed (m/s) of any column of ``positions`` (one row per step of ``dt`` s, oldest
    first) between the means of its last two windows of ``window_steps`` rows; infinite until both
    are filled."""
    n = window_steps
    if len(positions) < 2 * n:
        return float("inf")
    recent = positions[-2 * n:]
    return float(np.max(np.abs(recent[n:].mean(axis=0) - recent[:n].mean(axis=0))) / (n * dt))


class GripperDrive:
    """The fingers' drive state: commanded width (``goal``), ramped common target, force and force mode."""

    def __init__(self, robot: SimRobot, p: SimParams, spec: GripperSpec):
        self._robot = robot
        self._params = p
        self._spec = spec
        self._finger_ids = robot.finger_ids()
        self.goal = spec.max_opening_m
        self.target = spec.max_opening_m
        # an even number of steps: the chatter flips every step, and an odd window's mean keeps a share of it
        self._window_steps = 2 * max(1, int(np.ceil(p.gripper_speed_window_s / p.dt_s / 2)))
        self._recent_qpos: deque[np.ndarray] = deque(maxlen=2 * self._window_steps)
        self._settling = False
        self.set_force(spec.max_force_n)

    # --- drive --------------------------------------------------------------------------------------
    def set_force(self, force_n: float) -> None:
        """Limit each finger's drive to ``force_n`` (with headroom) and leave force mode."""
        p = self._params
        for j in self._robot.finger_joints:
            j.set_drive_property(p.gripper_stiffness_n_m, p.gripper_damping_ns_m,
                                 force_limit=force_n * p.gripper_force_limit_factor, mode="force")
        self.force_n = force_n
        self.blocked = False

    def jump_to(self, width_m: float) -> None:
        """Goal and target at ``width_m`` at once (the fingers were teleported there)."""
        self.goal = self.target = width_m

    def apply_target(self, width_rate_m_s: float = 0.0) -> None:
        for j in self._robot.finger_joints:
            j.set_drive_target(float(self.target / 2))
            j.set_drive_velocity_target(float(width_rate_m_s / 2))

    def command(self, width_m: float, force_n: float) -> None:
        """Start driving toward ``width_m`` with at most ``force_n`` per finger; raises BadGripperCommand."""
        g = self._spec
        if not (0.0 <= width_m <= g.max_opening_m + WIDTH_TOLERANCE_M):
            raise BadGripperCommand(f"width {width_m:.4f} m outside the gripper's range [0, {g.max_opening_m}] m")
        if not (0.0 < force_n <= g.max_force_n + FORCE_TOLERANCE_N):
            raise BadGripperCommand(f"force {force_n:.1f} N outside (0, {g.max_force_n}] N")
        self.set_force(force_n)
        self.goal = float(width_m)
        self._recent_qpos.clear()  # a stall is read only from motion since this command

    def update(self, dt: float) -> None:
        """Advance the common target by one physics step (called before each step)."""
        if self._settling or (not self.blocked and self.target != self.goal):
            self._recent_qpos.append(self._finger_qpos())  # only the ramp and the settle read the speed
        if self.blocked:
            self._press()
        elif self.target != self.goal:
            self._ramp(dt)

    def _press(self) -> None:
        # force mode: a common target F/k inside the fingers' mean position, so each presses with F
        # and an off-centre object is pushed back to the middle (like the real linkage)
        left, right = self._finger_qpos().tolist()
        self.target = max(2 * ((left + right) / 2 - self.force_n / self._params.gripper_stiffness_n_m), self.goal)
        self.apply_target()

    def _ramp(self, dt: float) -> None:
        # the common width target moves at the gripper speed; closing switches to force mode once both
        # fingers have stalled against something with the commanded force
        p = self._params
        step = 2 * p.gripper_speed_m_s * dt
        delta = self.goal - self.target
        stalled = self.finger_speed(dt) < p.gripper_stall_velocity_m_s
        if delta < 0 and stalled and np.min(self._finger_forces()) >= self.force_n:
            self.blocked = True
        else:
            self.target = self.goal if abs(delta) <= step else self.target + np.sign(delta) * step
            moving = self.target != self.goal
            self.apply_target(np.sign(delta) * p.gripper_speed_m_s if moving else 0.0)

    # --- state --------------------------------------------------------------------------------------
    def _finger_qpos(self) -> np.ndarray:
        return self._robot.qpos()[self._robot.finger_idx]

    def finger_speed(self, dt: float) -> float:
        """The faster finger's speed (m/s) since the latest command (:func:`windowed_speed`). Pressed
        on a light object the fingers chatter from step to step with joint velocities of 0.1-0.4 m/s
        while their mean position stays put, so neither a stall nor a settle can be read from the
        joint velocity."""
        return windowed_speed(np.asarray(self._recent_qpos), self._window_steps, dt)

    def _finger_forces(self) -> np.ndarray:
        """Each finger's drive spring force toward the closed side (N): stiffness x (position - target)."""
        return self._params.gripper_stiffness_n_m * (self._finger_qpos() - self.target / 2)

    def width(self) -> float:
        return float(np.sum(self._finger_qpos()))

    def positions(self) -> np.ndarray:
        return self._finger_qpos()

    def reached_goal(self) -> bool:
        """The target is at the goal, or the fingers press on something short of it."""
        return self.blocked or self.target == self.goal

    def object_detected(self, width_m: float) -> bool:
        """The fingers stopped short of the goal on something wider than the smallest graspable object."""
        p = self._params
        stopped_short = self.blocked or (self.target == self.goal and width_m - self.goal > p.gripper_detect_margin_m)
        return bool(stopped_short and width_m > p.gripper_min_object_width_m)

    def settle(self, settle_s: float, dt: float, step: Callable[[], None]) -> None:
        """Step until the fingers have reached their goal and stayed still for a while (or ``settle_s``)."""
        p = self._params
        max_steps = int(round(min(settle_s, p.gripper_max_settle_s) / dt))
        min_still = max(1, int(round(p.gripper_settle_min_s / dt)))
        still = 0
        self._settling = True
        try:
            for _ in range(max_steps):
                step()
                v = self.finger_speed(dt)
                still = still + 1 if (self.reached_goal() and v < p.gripper_settle_velocity_m_s) else 0
                if still >= min_still:
                    break
        finally:
            self._settling = False

    # --- contacts -----------------------------------------------------------------------------------
    def contacts(self, scene: sapien.Scene, obj: sapien.Entity | None,
                 dt: float) -> tuple[list[np.ndarray], list[float]]:
        """Per finger: contact points (world) with ``obj``, and squeeze force (N) on anything but the other finger."""
        points: list[list[np.ndarray]] = [[], []]
        force = [0.0, 0.0]
        obj_id = obj.get_per_scene_id() if obj is not None else None
        for c in scene.physx_system.get_contacts():
            ids = [b.entity.get_per_scene_id() for b in c.bodies]
            for k in (0, 1):
                f = self._finger_ids.get(ids[k])
                if f is None or ids[1 - k] in self._finger_ids:
                    continue
                for pt in c.points:
                    force[f] += abs(float(np.dot(pt.impulse, pt.normal))) / dt
                    if ids[1 - k] == obj_id:
                        points[f].append(np.asarray(pt.position, dtype=np.float64))
        return [np.array(p).reshape(-1, 3) for p in points], force
