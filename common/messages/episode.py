"""Episodes: the executive's request, its phase events and its result."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field

from common.messages.codec import Message


class EpisodeRequest(Message):
    """Run one grasp episode on ``object`` with a seeded pose; ``max_views`` planner views at most."""

    SCHEMA: ClassVar[str] = "zgrasp/EpisodeRequest"
    object: str
    seed: int = 0
    max_views: int = Field(default=2, ge=1, le=5)
    episode_id: str | None = None
    planner: str = "multi_approach"
    runs_dir: str | None = None


class EpisodeEvent(Message):
    """A phase change of the running episode."""

    SCHEMA: ClassVar[str] = "zgrasp/EpisodeEvent"
    episode_id: str
    phase: str
    detail: str = ""
    t_s: float = 0.0
    recording_id: str = ""
    episode_dir: str = ""
    start_wall_s: float = 0.0


class EpisodeResult(Message):
    """Outcome of one episode, also written to ``runs/<id>/result.json``."""

    SCHEMA: ClassVar[str] = "zgrasp/EpisodeResult"
    episode_id: str
    object: str
    seed: int
    planner: str = "force_balance"
    success: bool
    views_used: int = 0
    failure_reason: str = ""
    failure_phase: str = ""
    phase_times_s: dict[str, float] = Field(default_factory=dict)
    plan: dict = Field(default_factory=dict)
    verdict: dict = Field(default_factory=dict)
    recording: str = ""
    wall_time_s: float = 0.0
    ground_truth: dict = Field(default_factory=dict)  # evaluation only: {"reset"|"close": GroundTruth fields}
