"""Planner replies: a grasp, a next view, or no grasp (mirrors the ``grasp plan --json`` contract)."""

from __future__ import annotations

from typing import ClassVar, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from zgrasp.common.messages.codec import JSON_INF_NAN, ArrayRule, Message
from zgrasp.common.messages.fields import Pose, Seq
from zgrasp.common.messages.motion import OBSTACLES, no_obstacles


class RankedGrasp(BaseModel):
    """One of a plan's ranked grasps: pose, width and opening (m), balance numbers, its score in
    (0, 1] and the score's cost parts (``xoy_delta``, ``xoz_diff``, ``friction``, ``table_clearance``,
    ``com_offset``, ``approach_tilt``), and the approach frame that found it."""

    model_config = ConfigDict(extra="forbid", ser_json_inf_nan=JSON_INF_NAN)
    T_world_tcp: Pose
    width: float
    opening: float
    xoy_angle: float
    xoz_diff: float
    score: float = 1.0
    score_parts: dict[str, float] = Field(default_factory=dict)
    approach: str = "line_of_sight"


class ViewCandidate(BaseModel):
    """One ranked candidate next sensor pose, its rotation magnitude (rad), distance to Oc (m) and why."""

    model_config = ConfigDict(extra="forbid", ser_json_inf_nan=JSON_INF_NAN)
    T_world_sensor: Pose
    beta: float
    distance: float = 0.0
    rule: str = ""
    reason: str = ""


class GraspPlan(Message):
    """A grasp: TCP pose (docs/DESIGN.md TCP frame), object width and finger opening (m), balance numbers.

    The top-level fields are the best grasp; ``grasps`` is every ranked grasp, best first (the
    first equals the top-level fields). ``obstacles`` (N, 3) float32, world frame, m: what the cloud
    showed standing on the table (the object and whatever stands near it), for the arm's moves to
    keep clear of (``MoveRequest.obstacles``)."""

    SCHEMA: ClassVar[str] = "zgrasp/GraspPlan"
    ARRAYS: ClassVar[dict[str, ArrayRule]] = {"obstacles": OBSTACLES}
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
    grasps: list[RankedGrasp] = Field(default_factory=list)
    obstacles: np.ndarray = Field(default_factory=no_obstacles)


class NextView(Message):
    """No grasp from this view: where to put the sensor next (eq. 4), the angle beta and why.

    The top-level fields are the best view; ``candidates`` is every ranked view, best first, so
    the caller can take the first one the arm reaches. ``obstacles``: as :class:`GraspPlan`'s."""

    SCHEMA: ClassVar[str] = "zgrasp/NextView"
    ARRAYS: ClassVar[dict[str, ArrayRule]] = {"obstacles": OBSTACLES}
    T_world_sensor: Pose
    beta: float
    reason: str
    cloud_seq: Seq = 0
    cloud_crc32: int = 0
    cloud_stamp: float = 0.0
    timing_ms: dict[str, float] = Field(default_factory=dict)
    candidates: list[ViewCandidate] = Field(default_factory=list)
    obstacles: np.ndarray = Field(default_factory=no_obstacles)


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
