"""Arm and gripper: joint states, trajectories, Cartesian moves, gripper commands."""

from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from pydantic import Field, NonNegativeFloat, PositiveFloat

from zgrasp.common.messages.codec import ArrayRule, Message
from zgrasp.common.messages.fields import Pose, Seq, Stamp


class JointState(Message):
    """Joint positions (rad) and velocities (rad/s) of the arm, in ``names`` order."""

    SCHEMA: ClassVar[str] = "zgrasp/JointState"
    ARRAYS: ClassVar[dict[str, ArrayRule]] = {
        "positions": ArrayRule("float64", (1,)), "velocities": ArrayRule("float64", (1,)),
    }
    names: list[str]
    positions: np.ndarray
    velocities: np.ndarray
    stamp: Stamp
    seq: Seq = 0


class StateRequest(Message):
    """Ask a hardware backend for its current state (joints or gripper)."""

    SCHEMA: ClassVar[str] = "zgrasp/StateRequest"


class JointTrajectory(Message):
    """Time-parameterised joint waypoints for the hardware: ``times`` (N,) s from start, ``positions`` (N, 6) rad."""

    SCHEMA: ClassVar[str] = "zgrasp/JointTrajectory"
    ARRAYS: ClassVar[dict[str, ArrayRule]] = {
        "times": ArrayRule("float64", (1,)), "positions": ArrayRule("float64", (2,), (None,)),
    }
    times: np.ndarray
    positions: np.ndarray


class ExecutionResult(Message):
    """How the hardware executed a trajectory: final joints, worst tracking error, whether it finished."""

    SCHEMA: ClassVar[str] = "zgrasp/ExecutionResult"
    ARRAYS: ClassVar[dict[str, ArrayRule]] = {"final_positions": ArrayRule("float64", (1,))}
    final_positions: np.ndarray
    max_tracking_error_rad: NonNegativeFloat
    ok: bool
    reason: str = ""
    duration_s: NonNegativeFloat = 0.0


MAX_OBSTACLE_POINTS = 8192   # a move's (or a plan's) obstacle points: 96 KB of float32 at most


def no_obstacles() -> np.ndarray:
    return np.zeros((0, 3), np.float32)


OBSTACLES = ArrayRule("float32", (2,), (3,), max_bytes=MAX_OBSTACLE_POINTS * 3 * 4)
"""The array rule of an ``obstacles`` field: (N, 3) world points, metres."""


class MoveRequest(Message):
    """Move the TCP (or the depth sensor, for a next view) to ``target`` in the world frame.

    ``obstacles`` (N, 3) float32, world frame, m: points the arm, the hand and the camera keep the
    arm's ``obstacle_margin_m`` from on the way and at the goal (the scene a plan saw: its
    ``obstacles``); the hand (coupling, palm, fingers) is not checked against them on a move that
    allows contact. Empty: the table and the arm itself only.

    ``then_linear_to`` (a free move to a pre-grasp, frame ``frame``): where the arm goes next in a
    straight line, the hand allowed contact; of the goal's IK solutions the arm takes the nearest
    from which that line is clear of ``obstacles`` (none: the nearest)."""

    SCHEMA: ClassVar[str] = "zgrasp/MoveRequest"
    ARRAYS: ClassVar[dict[str, ArrayRule]] = {"obstacles": OBSTACLES}
    target: Pose
    frame: Literal["tcp", "sensor"] = "tcp"
    motion: Literal["free", "linear"] = "free"
    speed_scale: float = Field(default=1.0, gt=0.0, le=1.0)
    allow_contact: bool = False
    obstacles: np.ndarray = Field(default_factory=no_obstacles)
    then_linear_to: Pose | None = None


class MoveResult(Message):
    """Reply to a move: arrived, or why not (``code``: unreachable, ik_failure, collision, timeout, ...)."""

    SCHEMA: ClassVar[str] = "zgrasp/MoveResult"
    ok: bool
    code: str = "ok"
    reason: str = ""
    position_error_m: NonNegativeFloat = 0.0
    angle_error_rad: NonNegativeFloat = 0.0
    duration_s: NonNegativeFloat = 0.0
    waypoints: int = 0


class GripperDrive(Message):
    """Hardware-level gripper drive: target opening (m) at a force limit (N)."""

    SCHEMA: ClassVar[str] = "zgrasp/GripperDrive"
    width_m: NonNegativeFloat
    force_n: PositiveFloat
    settle_s: PositiveFloat = 1.0


class GripperState(Message):
    """Gripper opening (m), force applied (N), whether the fingers stopped on an object."""

    SCHEMA: ClassVar[str] = "zgrasp/GripperState"
    width_m: NonNegativeFloat
    force_n: NonNegativeFloat
    object_detected: bool
    stamp: Stamp = 0.0
    seq: Seq = 0


class GripperCommand(Message):
    """Open to ``width_m`` (default: fully), or close with ``force_n`` until the fingers stop."""

    SCHEMA: ClassVar[str] = "zgrasp/GripperCommand"
    action: Literal["open", "close"]
    width_m: NonNegativeFloat | None = None
    force_n: PositiveFloat | None = None


class GripperResult(Message):
    """Reply to a gripper command: final width, object detected from it, or why it failed."""

    SCHEMA: ClassVar[str] = "zgrasp/GripperResult"
    ok: bool
    width_m: NonNegativeFloat
    object_detected: bool
    reason: str = ""
