"""Episodes: the executive's request, its phase events and its result."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field

from zgrasp.common.messages.codec import Message
from zgrasp.common.messages.fields import Pose
from zgrasp.common.messages.selectors import MAX_VIEWS

EPISODE_NAME = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$"  # the same set as zgrasp.common.recording.NAME_PATTERN
NAME_OR_EMPTY = r"^(?:[A-Za-z0-9][A-Za-z0-9_.-]{0,127})?$"


class EpisodeRequest(Message):
    """Run one grasp episode on ``object`` with a seeded pose; ``max_views`` planner views at most.

    The executive checks every name before it makes a file (``services/executive/service.py``):
    ``object`` and ``episode_id`` must be plain names, ``runs_dir`` a folder inside the executive's
    own runs directory (absolute, or relative to it); anything else is a ``bad_request``.
    ``survey_pose``: the first view's sensor pose (world, m) instead of the executive's survey view
    (the arm refuses one it cannot reach, and the episode fails in ``survey``)."""

    SCHEMA: ClassVar[str] = "zgrasp/EpisodeRequest"
    object: str = Field(max_length=128)
    seed: int = 0
    max_views: int = Field(default=2, ge=1, le=MAX_VIEWS)
    episode_id: str | None = Field(default=None, max_length=128)
    planner: str = "multi_approach"
    runs_dir: str | None = Field(default=None, max_length=1024)
    dry_run: bool = False   # plan, check every move and record, but move nothing (also the executive's dry_run)
    survey_pose: Pose | None = None


class EpisodeEvent(Message):
    """A phase change of the running episode.

    Events carry names, never paths: each service records ``begin`` … ``end`` into
    ``<its own runs directory>/<runs_subdir>/<episode_id>/parts/`` (``common/recording.py``)."""

    SCHEMA: ClassVar[str] = "zgrasp/EpisodeEvent"
    episode_id: str = Field(pattern=EPISODE_NAME)
    phase: str = Field(max_length=64)
    detail: str = ""
    t_s: float = 0.0
    recording_id: str = Field(default="", pattern=r"^[A-Za-z0-9-]{0,64}$")
    runs_subdir: str = Field(default="", max_length=4 * 129)
    start_wall_s: float = 0.0
    # ``begin`` only: what the episode is, so a supervisor can still write its result if the executive dies
    object: str = Field(default="", pattern=NAME_OR_EMPTY)
    seed: int = 0
    planner: str = Field(default="", pattern=NAME_OR_EMPTY)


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
