"""Arm service parameters (``config/arm.toml``), units in the names."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PositiveFloat,
    PositiveInt,
    model_validator,
)

from zgrasp.common.backends import fold_dotted_keys
from zgrasp.common.config import CONFIG_DIR, load_params
from zgrasp.common.gripper import load_gripper_spec

ARM_TOML = CONFIG_DIR / "arm.toml"


class ArmParams(BaseModel):
    """Everything the arm's IK, collision model, planner and service loop can be tuned by."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    # --- inverse kinematics -------------------------------------------------------------------
    ik_refine_iterations: PositiveInt = 10
    ik_damping: float = Field(default=1e-6, ge=0.0)
    ik_position_tolerance_m: PositiveFloat = 1e-4  # accepted pose error after refinement
    ik_angle_tolerance_rad: PositiveFloat = 1.745e-4  # 0.01 deg
    ik_singularity_epsilon: PositiveFloat = 1e-6  # |sin q5| below this: wrist singular, q6 kept
    ik_joint_weights: list[float] = Field(default=[2.0, 2.0, 1.5, 1.0, 1.0, 1.0], min_length=6, max_length=6)

    # --- collision model ----------------------------------------------------------------------
    table_margin_m: float = Field(default=0.01, ge=0.0)  # every checked body stays this far above z = 0
    finger_table_margin_m: float = Field(  # the finger tips, when contact is allowed: the planner's number too
        default_factory=lambda: load_gripper_spec().finger_table_clearance_m, ge=0.0)
    self_collision_margin_m: float = Field(default=0.0, ge=0.0)
    obstacle_margin_m: float = Field(default=0.005, ge=0.0)
    # a move's obstacle points this near a body of the arm where it stands are the arm itself, seen by
    # its own camera: dropped before the move is planned
    obstacle_self_filter_m: float = Field(default=0.03, ge=0.0)
    base_radius_m: PositiveFloat = 0.075
    shoulder_radius_m: PositiveFloat = 0.06
    upper_arm_radius_m: PositiveFloat = 0.055
    forearm_radius_m: PositiveFloat = 0.045
    wrist_radius_m: PositiveFloat = 0.045
    tool_coupling_radius_m: PositiveFloat = 0.04
    palm_radius_m: PositiveFloat = 0.02
    camera_radius_m: PositiveFloat = 0.02
    camera_half_length_m: PositiveFloat = 0.045
    collision_check_step_rad: PositiveFloat = 0.02  # max joint change between two checked configurations
    # a move of the sensor prefers IK solutions whose arm links stay out of the camera's view: a cone of
    # this half angle about the optical axis, from view_clear_near_m to view_clear_far_m ahead
    view_clear_half_angle_rad: float = Field(default=0.26, ge=0.0)
    view_clear_near_m: PositiveFloat = 0.10
    view_clear_far_m: PositiveFloat = 1.0
    view_clear_step_m: PositiveFloat = 0.02  # spacing of the checked points along each ray of the cone

    # --- trajectories -------------------------------------------------------------------------
    trajectory_dt_s: PositiveFloat = 0.01
    velocity_scale: float = Field(default=0.5, gt=0.0, le=1.0)  # fraction of the model's joint limits
    acceleration_scale: float = Field(default=0.5, gt=0.0, le=1.0)
    limit_safety: float = Field(default=0.98, gt=0.0, le=1.0)  # final check keeps under this fraction
    linear_step_m: PositiveFloat = 0.005  # Cartesian step of a linear move
    linear_step_rad: PositiveFloat = 0.035  # rotation step of a linear move
    linear_max_joint_jump_rad: PositiveFloat = 0.15  # any joint changing more per step: a jump, rejected
    linear_max_bisections: int = Field(default=4, ge=0)
    then_line_check_step_m: PositiveFloat = 0.02  # Cartesian IK step of the line a pre-grasp's joints are chosen for
    lift_heights_m: list[PositiveFloat] = Field(default=[0.10, 0.20, 0.30])  # via-waypoint retract heights

    # --- service ------------------------------------------------------------------------------
    state_timeout_s: PositiveFloat = 2.0  # asking the backend for joints
    execute_timeout_margin_s: PositiveFloat = 5.0  # on top of the trajectory's duration
    move_timeout_s: PositiveFloat = 120.0  # longest trajectory accepted
    arrival_position_tolerance_m: PositiveFloat = 0.005  # verify: FK of reported joints vs target
    arrival_angle_tolerance_rad: PositiveFloat = 0.02
    joint_state_rate_hz: PositiveFloat = 20.0  # polling when the relay from the backend is quiet

    # --- backend and the caps every backend is held to (services/arm/backends/) ----------------
    backend: str = "sim"  # sim | ur_rtde
    backends: dict[str, dict[str, Any]] = Field(default_factory=dict)  # [backends.<name>] sections
    workspace_min_xyz_m: list[float] = Field(default=[-1.2, -1.2, -0.05], min_length=3, max_length=3)  # TCP box, world
    workspace_max_xyz_m: list[float] = Field(default=[1.2, 1.2, 1.3], min_length=3, max_length=3)
    max_tcp_speed_m_s: PositiveFloat = 2.0

    _fold = model_validator(mode="before")(fold_dotted_keys)


def load_arm_params(path: str | Path | None = None, overrides: list[str] | dict | None = None) -> ArmParams:
    """Defaults, then ``path`` (default ``config/arm.toml`` when it exists), then ``--set`` overrides."""
    if path is None and ARM_TOML.exists():
        path = ARM_TOML
    return load_params(ArmParams, path, overrides)
