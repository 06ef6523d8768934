"""Parameters of the simulated world (``config/sim.toml``): physics, table, camera, noise, drives, verdict.

Every number the sim uses lives here, with its unit in its name. Load with
``zgrasp.common.config.load_params(SimParams, SIM_TOML, overrides)``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, NonNegativeFloat, PositiveFloat, PositiveInt, model_validator

from zgrasp.common.config import CONFIG_DIR, load_params

SIM_TOML = CONFIG_DIR / "sim.toml"
Vec6 = list[float]


class SimParams(BaseModel):
    """Everything the SAPIEN world needs besides the robot model and the gripper spec."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    # --- physics -----------------------------------------------------------------------------
    physics_hz: PositiveFloat = 500.0
    gravity_m_s2: PositiveFloat = 9.81
    solver_position_iterations: PositiveInt = 16
    solver_velocity_iterations: int = Field(default=2, ge=0)
    contact_offset_m: PositiveFloat = 0.002
    rest_offset_m: NonNegativeFloat = 0.0
    bounce_threshold_m_s: PositiveFloat = 2.0
    enhanced_determinism: bool = True
    enable_tgs: bool = True
    sleep_threshold: NonNegativeFloat = 0.0  # 0: bodies never sleep (a held object must not freeze)

    # --- table and floor (world z = 0 is the table top; the robot stands on it) ---------------
    table_center_x_m: float = 0.35
    table_center_y_m: float = 0.0
    table_size_x_m: PositiveFloat = 1.4
    table_size_y_m: PositiveFloat = 1.2
    table_thickness_m: PositiveFloat = 0.04
    table_height_m: PositiveFloat = 0.75  # the floor is this far below the table top
    table_leg_size_m: PositiveFloat = 0.05
    table_friction: NonNegativeFloat = 0.5
    floor_friction: NonNegativeFloat = 0.5
    floor_half_size_m: PositiveFloat = 4.0
    arm_link_friction: NonNegativeFloat = 0.5  # arm and gripper body (the pads have pad_friction)
    restitution: NonNegativeFloat = 0.0

    # --- wrist depth camera (Asus Xtion / Kinect class) ---------------------------------------
    camera_width_px: PositiveInt = 640
    camera_height_px: PositiveInt = 480
    camera_hfov_deg: float = Field(default=60.0, gt=1.0, lt=170.0)
    camera_near_m: PositiveFloat = 0.35  # sensor range: nearer returns are NaN
    camera_far_m: PositiveFloat = 3.0  # farther returns are NaN
    render_near_m: PositiveFloat = 0.02  # GL clip planes: keep near geometry so it occludes (no see-through)
    render_far_m: PositiveFloat = 4.0
    render_shader: str = "minimal"
    render: bool = True  # false: physics only (no Vulkan needed; depth requests fail)
    # depth pictures: "raycast" casts the pixel rays on the CPU against the triangles SAPIEN would draw
    # (no render pipeline to build); "sapien" rasterises with SAPIEN's camera (Vulkan, lavapipe here)
    depth_renderer: Literal["raycast", "sapien"] = "raycast"

    # --- depth noise: axial sigma(z, theta) after Nguyen et al. 2012 (Kinect) ------------------
    depth_noise: bool = True
    depth_sigma_base_m: NonNegativeFloat = 0.0012
    depth_sigma_quad_m_per_m2: NonNegativeFloat = 0.0019  # sigma_z = base + quad (z - ref)^2
    depth_sigma_ref_m: NonNegativeFloat = 0.4
    depth_sigma_angle_m: NonNegativeFloat = 0.0001  # + angle / sqrt(z) * theta^2 / (pi/2 - theta)^2
    depth_disparity_step_px: NonNegativeFloat = 0.125  # structured-light disparity quantisation (0: off)
    depth_baseline_m: PositiveFloat = 0.075  # projector-camera baseline for the quantisation
    dropout_grazing_start_deg: float = Field(default=70.0, ge=0.0, le=90.0)  # incidence angle: dropout starts
    dropout_grazing_full_deg: float = Field(default=85.0, ge=0.0, le=90.0)  # ... and is certain
    dropout_edge_jump_m: PositiveFloat = 0.03  # depth jump to a neighbour that marks an edge ...
    dropout_edge_jump_per_m: NonNegativeFloat = 0.02  # ... plus this much per metre of depth
    dropout_edge_prob: float = Field(default=0.6, ge=0.0, le=1.0)  # chance an edge pixel has no return
    dropout_random_prob: float = Field(default=0.002, ge=0.0, le=1.0)
    depth_seed: int = 0  # frame noise seed = hash(depth_seed, scene seed, frame count)

    # --- arm drives (PD on joint positions, gravity compensated) -------------------------------
    arm_stiffness_nm_rad: Vec6 = [20000.0, 20000.0, 12000.0, 3000.0, 3000.0, 1500.0]
    arm_damping_nms_rad: Vec6 = [800.0, 800.0, 500.0, 80.0, 80.0, 40.0]
    arm_force_limit_nm: Vec6 = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]  # UR5 joint torque limits
    joint_friction: NonNegativeFloat = 0.0  # PhysX joint friction coefficient (its default 0.05 sticks the arm)
    arm_link_masses_kg: list[float] = [4.0, 3.7, 8.393, 2.275, 1.219, 1.219, 0.1879]  # base, links 1..6
    arm_link_radius_m: list[float] = [0.075, 0.06, 0.054, 0.045, 0.04, 0.04, 0.04]

    # --- trajectory execution --------------------------------------------------------------------
    trajectory_max_duration_s: PositiveFloat = 120.0
    trajectory_max_waypoints: PositiveInt = 100000
    trajectory_start_tolerance_rad: PositiveFloat = 0.05  # first waypoint at t=0 must be this close
    trajectory_velocity_margin: PositiveFloat = 1.1  # reject segments faster than margin * joint limit
    trajectory_limit_margin_rad: NonNegativeFloat = 1e-6
    execute_settle_s: NonNegativeFloat = 0.5  # at most this long holding the last waypoint to arrive
    execute_goal_tolerance_rad: PositiveFloat = 1e-3  # "arrived": every joint this close (a held load sags ~2e-4)
    execute_settle_velocity_rad_s: PositiveFloat = 0.002  # ... and moving slower than this
    execute_abort_error_rad: PositiveFloat = 0.15  # protective stop: tracking error beyond this
    joint_state_publish_hz: PositiveFloat = 50.0  # sim-time rate of joint/gripper states during commands
    # ... and at most this often in wall time: the sim runs ~30x faster than real time, and states
    # published at 50 Hz of sim time would be ~1500 a second to encode, route and decode
    joint_state_publish_max_wall_hz: PositiveFloat = 50.0

    # --- gripper (parallel jaw per config/gripper_spec.toml) ---------------------------------------
    # Robotiq-like control: both fingers track one width target that closes at the gripper speed and
    # stops once each finger presses with the commanded force (stiffness * penetration of the target);
    # the unsaturated, equal drives centre the object like the real linkage does.
    gripper_stiffness_n_m: PositiveFloat = 20000.0  # per finger
    gripper_force_limit_factor: PositiveFloat = 1.25  # drive force cap = factor * commanded force
    gripper_damping_ns_m: PositiveFloat = 60.0  # about critical for a 50 g finger on 20 kN/m
    gripper_speed_m_s: PositiveFloat = 0.1  # per finger (Robotiq 2F-85 closes at 20-150 mm/s)
    gripper_body_mass_kg: PositiveFloat = 0.8
    gripper_finger_mass_kg: PositiveFloat = 0.05
    gripper_body_radius_m: PositiveFloat = 0.035  # coupling cylinder between flange and palm
    camera_mass_kg: PositiveFloat = 0.1
    pad_friction: NonNegativeFloat = 1.0
    pad_torsional_patch_radius_m: NonNegativeFloat = 0.002  # pads: PhysX torsional friction patch (0: point contacts)
    gripper_stall_velocity_m_s: PositiveFloat = 0.005  # closing stops only once the fingers have stalled ...
    gripper_settle_velocity_m_s: PositiveFloat = 0.002  # fingers count as stopped below this
    # the fingers' speed: between the mean positions of two such windows (rounded up to an even number of steps)
    gripper_speed_window_s: PositiveFloat = 0.01
    gripper_settle_min_s: NonNegativeFloat = 0.05
    gripper_detect_margin_m: PositiveFloat = 0.003  # stopped this far short of the target: object
    gripper_min_object_width_m: NonNegativeFloat = 0.002  # narrower than this: closed on nothing
    gripper_max_settle_s: PositiveFloat = 10.0

    # --- objects and scene reset -----------------------------------------------------------------
    object_x_range_m: tuple[float, float] = (0.40, 0.60)
    object_y_range_m: tuple[float, float] = (-0.15, 0.15)
    object_drop_height_m: NonNegativeFloat = 0.001
    object_linear_damping: NonNegativeFloat = 0.05
    object_angular_damping: NonNegativeFloat = 0.05
    settle_min_s: NonNegativeFloat = 0.3
    settle_max_s: PositiveFloat = 6.0
    settle_still_s: NonNegativeFloat = 0.5   # ... still this long without a break (not one still instant)
    settle_linear_velocity_m_s: PositiveFloat = 0.002
    settle_angular_velocity_rad_s: PositiveFloat = 0.02
    settle_linear_damping: NonNegativeFloat = 5.0   # the object's damping while a reset settles it (then
    settle_angular_damping: NonNegativeFloat = 5.0  # object_*_damping again): PhysX has no rolling resistance
    off_table_height_m: float = -0.05  # object below this z: it fell off the table
    cache_dir: str = ""  # generated URDF and coacd hulls; "" = $ZGRASP_STATE_DIR or ~/.cache/zgrasp

    # --- convex decomposition of concave parts (coacd; cached on disk) ------------------------
    coacd_threshold: PositiveFloat = 0.05
    coacd_max_convex_hull: int = 12
    coacd_preprocess_resolution: PositiveInt = 30
    coacd_resolution: PositiveInt = 1000
    coacd_mcts_nodes: PositiveInt = 10
    coacd_mcts_iterations: PositiveInt = 60
    coacd_mcts_max_depth: PositiveInt = 2
    coacd_seed: int = 0
    coacd_timeout_s: PositiveFloat = 300.0  # coacd runs in a child process; past this (or a crash): convex hull

    # --- objects from meshes and the procedural family (services/sim/mesh_object.py, procedural.py)
    object_density_kg_m3: PositiveFloat = 400.0  # mass = volume x density (household items: hollow, ~0.2-0.9 g/cm3)
    mesh_friction: NonNegativeFloat = 0.7
    mesh_color: tuple[float, float, float] = (0.55, 0.6, 0.75)
    mesh_max_extent_m: PositiveFloat = 1.0  # a side longer than this: the file is in millimetres (or not an object)
    mesh_min_extent_m: PositiveFloat = 0.005  # every side shorter than this: the file is in kilometres-ish units
    mesh_max_faces: PositiveInt = 200000

    # --- verdict -----------------------------------------------------------------------------------
    verdict_max_slip_m: PositiveFloat = 0.01  # object drift relative to the TCP during the hold
    verdict_max_rotation_deg: PositiveFloat = 10.0
    verdict_pad_margin_m: NonNegativeFloat = 0.01  # contact points may lie this far outside the pads
    verdict_shake_amplitude_rad: NonNegativeFloat = 0.0  # optional wrist shake during the hold (0: off)
    verdict_shake_hz: PositiveFloat = 2.0

    @model_validator(mode="after")
    def _check(self) -> "SimParams":
        if self.camera_far_m <= self.camera_near_m:
            raise ValueError("camera_far_m must exceed camera_near_m")
        if not (self.render_near_m < self.camera_near_m and self.render_far_m > self.camera_far_m):
            raise ValueError("render clip range must contain the sensor range")
        if self.dropout_grazing_full_deg < self.dropout_grazing_start_deg:
            raise ValueError("dropout_grazing_full_deg must be >= dropout_grazing_start_deg")
        for name in ("arm_stiffness_nm_rad", "arm_damping_nms_rad", "arm_force_limit_nm"):
            if len(getattr(self, name)) != 6:
                raise ValueError(f"{name} needs 6 values")
        if len(self.arm_link_masses_kg) != 7 or len(self.arm_link_radius_m) != 7:
            raise ValueError("arm_link_masses_kg and arm_link_radius_m need 7 values (base + 6 links)")
        for lo, hi in (self.object_x_range_m, self.object_y_range_m):
            if hi < lo:
                raise ValueError("object ranges must be (low, high)")
        return self

    @property
    def dt_s(self) -> float:
        return 1.0 / self.physics_hz

    @property
    def cache_path(self) -> Path:
        if self.cache_dir:
            return Path(self.cache_dir).expanduser()
        return Path(os.environ.get("ZGRASP_STATE_DIR") or Path.home() / ".cache" / "zgrasp").expanduser()


def load_sim_params(path: str | Path | None = None, overrides: list[str] | dict | None = None) -> SimParams:
    """``config/sim.toml`` (or ``path``) plus ``name=value`` overrides."""
    toml = Path(path) if path else (SIM_TOML if SIM_TOML.exists() else None)
    return load_params(SimParams, toml, overrides)


def config_copy_with_sim(dest: str | Path, **values) -> Path:
    """A full copy of the parameter files in ``dest`` (for ``$ZGRASP_CONFIG_DIR``) whose ``sim.toml``
    sets ``values`` (e.g. ``depth_renderer="sapien"``): how a bench or test starts whole stacks on
    other sim parameters. Each value is checked against :class:`SimParams` first."""
    SimParams(**values)
    dest = Path(dest)
    shutil.copytree(CONFIG_DIR, dest, dirs_exist_ok=True)
    sim = dest / "sim.toml"
    text = sim.read_text() if sim.exists() else ""
    for name, value in values.items():
        line = f"{name} = {json.dumps(value)}"
        text, n = re.subn(rf"(?m)^{re.escape(name)}\s*=.*$", line, text)
        text += "" if n else f"\n{line}\n"
    sim.write_text(text)
    return dest
