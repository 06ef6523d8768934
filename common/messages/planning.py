"""Planner replies: a grasp, a next view, or no grasp (mirrors the ``grasp plan --json`` contract)."""

from __future__ import annotations

from typing import ClassVar, Union

from pydantic import Field

from common.messages.codec import Message
from common.messages.fields import Pose, Seq


class GraspPlan(Message):
    """A grasp: TCP pose (DESIGN.md TCP frame), object width and finger opening (m), balance numbers."""

    SCHEMA: ClassVar[str] = "zgrasp/GraspPlan"
    T_world_tcp: Pose
    width: float
    opening: float
    xoy_angle: float
    xoz_diff: float
    reason: str = ""
    cloud_seq: Seq = 0
    cloud_crc32: int = 0
    cloud_stamp: float = 0.0
    timing_ms: dict[str, float] = Field(default_factory=dict)


class NextView(Message):
    """No grasp from this view: where to put the sensor next (eq. 4), the angle beta and why."""

    SCHEMA: ClassVar[str] = "zgrasp/NextView"
    T_world_sensor: Pose
    beta: float
    reason: str
    cloud_seq: Seq = 0
    cloud_crc32: int = 0
    cloud_stamp: float = 0.0
    timing_ms: dict[str, float] = Field(default_factory=dict)


class NoGrasp(Message):
    """No grasp and no further view: the step that failed."""

    SCHEMA: ClassVar[str] = "zgrasp/NoGrasp"
    reason: str
    cloud_seq: Seq = 0
    cloud_crc32: int = 0
    cloud_stamp: float = 0.0
    timing_ms: dict[str, float] = Field(default_factory=dict)


PlanReply = Union[GraspPlan, NextView, NoGrasp]


def plan_reply_types() -> dict[str, type[Message]]:
    return {m.SCHEMA: m for m in (GraspPlan, NextView, NoGrasp)}
