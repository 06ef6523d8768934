"""Lockstep physics: the one place the scene steps, and the sim clock."""

from __future__ import annotations

import time
from typing import Callable

import sapien

from zgrasp.services.sim.gripper_drive import GripperDrive
from zgrasp.services.sim.params import SimParams
from zgrasp.services.sim.robot import SimRobot


class Physics:
    """Fixed ``dt`` steps: gripper drive update, gravity compensation, one PhysX step, the publish hook.

    The hook runs every ``joint_state_publish_hz`` period of sim time, but no more often than
    ``joint_state_publish_max_wall_hz`` in wall time (physics runs many times faster than real time;
    the service publishes the final state after every command anyway)."""

    def __init__(self, scene: sapien.Scene, robot: SimRobot, gripper: GripperDrive, p: SimParams,
                 on_publish: Callable[[], None]):
        self._step_physx = scene.physx_system.step   # bound once: the scene wrapper looks the system up per step
        self._robot = robot
        self._gripper = gripper
        self._on_publish = on_publish  # called every publish period of sim time
        self._publish_every = max(1, int(round(p.physics_hz / p.joint_state_publish_hz)))
        self._publish_gap_wall_s = 1.0 / p.joint_state_publish_max_wall_hz
        self._last_publish_wall_s = -float("inf")
        self.dt = p.dt_s
        self.steps = 0
        self.sim_time_s = 0.0

    def step(self) -> None:
        self._gripper.update(self.dt)
        self._robot.compensate_gravity()
        self._step_physx()
        self.steps += 1
        self.sim_time_s += self.dt
        if self.steps % self._publish_every == 0:
            self._publish_if_due()

    def _publish_if_due(self) -> None:
        now = time.monotonic()
        if now - self._last_publish_wall_s >= self._publish_gap_wall_s:
            self._last_publish_wall_s = now
            self._on_publish()

    def hold(self, duration_s: float) -> None:
        """Advance physics with every drive target held."""
        for _ in range(int(round(duration_s / self.dt))):
            self.step()
