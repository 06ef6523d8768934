"""Sim-only hardware keys: scene reset, ground truth (evaluation only), the physics verdict."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field, NonNegativeFloat

from zgrasp.common.messages.codec import Message
from zgrasp.common.messages.fields import Pose


class SceneReset(Message):
    """Put ``object`` into the scene at a seeded random pose (or ``pose``), settle, arm to home."""

    SCHEMA: ClassVar[str] = "zgrasp/SceneReset"
    object: str
    seed: int = 0
    pose: Pose | None = None


class SceneInfo(Message):
    """The scene after a reset: the object and its resting pose (ground truth, evaluation only)."""

    SCHEMA: ClassVar[str] = "zgrasp/SceneInfo"
    object: str
    seed: int
    T_world_object: Pose
    settle_s: NonNegativeFloat = 0.0
    sim_time_s: NonNegativeFloat = 0.0


class GroundTruthRequest(Message):
    SCHEMA: ClassVar[str] = "zgrasp/GroundTruthRequest"


class GroundTruth(Message):
    """The object's true pose now (evaluation only; never given to the planner)."""

    SCHEMA: ClassVar[str] = "zgrasp/GroundTruth"
    object: str
    T_world_object: Pose
    T_world_tcp: Pose
    sim_time_s: NonNegativeFloat


class VerdictRequest(Message):
    """Hold the current pose for ``hold_s`` and judge: is the object held?"""

    SCHEMA: ClassVar[str] = "zgrasp/VerdictRequest"
    hold_s: float = Field(default=2.0, gt=0.0, le=30.0)
    min_lift_m: float = Field(default=0.10, gt=0.0)


class Verdict(Message):
    """Physics verdict after lift and hold: off the table, between the fingers, moving with the hand."""

    SCHEMA: ClassVar[str] = "zgrasp/Verdict"
    held: bool
    reason: str
    object_height_m: float
    between_fingers: bool
    moved_with_hand: bool
    slip_m: NonNegativeFloat
