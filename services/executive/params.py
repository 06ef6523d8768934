"""Executive parameters: the episode's geometry, limits and timeouts."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from zgrasp.common.config import CONFIG_DIR, load_params
from zgrasp.common.geometry import look_at
from zgrasp.common.messages.selectors import MAX_ALTERNATIVES, MAX_VIEWS

EXECUTIVE_TOML = CONFIG_DIR / "executive.toml"


class ExecutiveParams(BaseModel):
    """One grasp episode: where to look first, how to approach, lift and judge."""

    model_config = ConfigDict(extra="forbid")

    max_views: int = Field(2, ge=1, le=MAX_VIEWS, description="planner views per episode (the paper: at most two)")
    survey_eye_m: list[float] = Field([0.22, 0.0, 0.58], description="first view: sensor position in the world (m)")
    survey_target_m: list[float] = Field([0.50, 0.0, 0.0], description="first view: point the sensor looks at (m)")
    survey_up_hint: list[float] = Field([0.0, 0.0, 1.0], description="world direction shown up in the image")
    pregrasp_offset_m: float = Field(0.10, gt=0, description="pre-grasp pose: this far back along the approach axis")
    pregrasp_near_offset_m: float = Field(
        0.05, ge=0, description="pre-grasp pose when the arm has no IK solution at pregrasp_offset_m: this far "
                                "back along the approach instead (0: none); a pre-grasp on the robot's side of "
                                "the object can fall inside the arm's inner workspace around its base")
    lift_m: float = Field(0.15, gt=0, description="lift height after closing")
    lift_free_when_refused: bool = Field(
        True, description="when the arm refuses the straight lift before moving (an IK branch change on the way, "
                          "a collision of its links), lift to the same pose by a free move instead")
    hold_s: float = Field(2.0, gt=0, description="hold time for the physics verdict")
    min_lift_m: float = Field(0.10, gt=0, description="the object must rise at least this much to count as held")
    close_force_n: float = Field(40.0, gt=0)
    approach_speed_scale: float = Field(0.3, gt=0, le=1)
    free_speed_scale: float = Field(1.0, gt=0, le=1)
    free_moves_avoid_obstacles: bool = Field(
        True, description="a free move (to a pre-grasp, a next view) sends the arm what the last plan saw above "
                          "the table (the plan's obstacles), and the arm's path and goal keep clear of it; a "
                          "straight-line move follows the line the planner checked")
    approach_avoids_obstacles: bool = Field(
        True, description="a grasp's straight approach also sends the plan's obstacles: the planner checked the "
                          "hand, the arm checks its other links (and the camera) against them; and the pre-grasp "
                          "move asks for the joints from which that line is clear (MoveRequest.then_linear_to): "
                          "of a pre-grasp's IK branches the nearest can bring the upper arm down onto a tall "
                          "object on the way in")
    exclusive_robot: bool = Field(True, description="while an episode runs, the arm, gripper and sim refuse commands "
                                  "from anyone else (false: allow manual jogging during episodes)")
    required_services: list[str] = Field(["sim", "camera", "planner", "arm", "gripper"])
    dry_run: bool = Field(False, description="plan, check every move and record, but move nothing (services/executive/cell.py)")
    recorded_services: list[str] = Field(["sim", "camera", "planner", "arm", "gripper", "executive"])
    service_wait_s: float = Field(3.0, gt=0, description="how long to wait for required services at start")
    move_timeout_s: float = Field(60.0, gt=0)
    plan_timeout_s: float = Field(30.0, gt=0)
    capture_timeout_s: float = Field(30.0, gt=0)
    reset_timeout_s: float = Field(120.0, gt=0)
    ground_truth_timeout_s: float = Field(2.0, gt=0, description="evaluation only: wait this long for the sim's ground truth")
    max_alternatives: int = Field(3, ge=0, le=MAX_ALTERNATIVES,
                                  description="when the arm refuses a grasp or a next view, ask the planner for the "
                                              "next best this many times")
    look_again_after_blocked_approach: bool = Field(
        True, description="an approach the arm stopped short of its goal (it met something) may have moved the "
                          "object: back out along the approach, return the sensor to where the cloud was taken "
                          "and look again, as the next view, instead of trying that cloud's other grasps")
    look_again_after_empty_close: bool = Field(
        True, description="the gripper closed on nothing (its own width feedback): open, back out along the "
                          "approach, return the sensor to where the cloud was taken and look again, as the next "
                          "view, while a view is left (the approach may have pushed or knocked the object)")
    recording_wait_s: float = Field(10.0, gt=0, description="how long to wait for services to open/close their parts")

    def survey_view(self) -> np.ndarray:
        """The first view's sensor pose (world, m): at ``survey_eye_m``, looking at ``survey_target_m``."""
        return look_at(np.array(self.survey_eye_m), np.array(self.survey_target_m), np.array(self.survey_up_hint))


def load_executive_params(path: str | Path | None = None, overrides: list[str] | dict[str, Any] | None = None
                          ) -> ExecutiveParams:
    """Defaults, then ``path`` (default ``config/executive.toml`` when it exists), then ``--set`` overrides."""
    if path is None and EXECUTIVE_TOML.exists():
        path = EXECUTIVE_TOML
    return load_params(ExecutiveParams, path, overrides)
