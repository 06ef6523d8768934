"""Where the evaluators' camera looks from: the executive's survey view, or a seeded random camera
for each episode (planner-only: ``grasp bench --offline --cameras random``; in physics, ``grasp bench
--cameras random``: a random survey view of the wrist camera, :func:`random_survey_pose`).

A cell's wrist camera is not always where ours is. A random camera is drawn per episode from its
seed: a sensor of ``sensors_px_deg`` (width, height, horizontal field of view), placed on an orbit
about a point ``target_height_m`` above the object's base, at an elevation, azimuth and distance
drawn uniformly from the ranges given, and delivering its cloud organised (H, W, 3) or, for
``unorganised_share`` of the episodes, as the valid points alone in a shuffled (N, 3) list, the way
some drivers do. The next view of an episode keeps the episode's sensor and delivery. Numpy only,
but for the arm's own reach check of a physics survey view (:func:`arm_reaches_sensor_pose`).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Callable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

CAMERAS = ("survey", "random")


class RandomCameraParams(BaseModel):
    """Ranges of the random cameras (degrees, metres)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    elevation_deg: tuple[float, float] = Field((25.0, 85.0), description="above the table plane")
    azimuth_deg: tuple[float, float] = Field((0.0, 360.0), description="about the table normal")
    distance_m: tuple[float, float] = Field((0.35, 0.9), description="from the look-at point")
    target_height_m: float = Field(0.05, description="the look-at point above the object's base")
    sensors_px_deg: list[tuple[int, int, float]] = Field(
        [(320, 240, 60.0), (640, 480, 60.0), (848, 480, 70.0), (1280, 720, 69.0)],
        description="(width px, height px, horizontal field of view deg), one drawn per episode")
    unorganised_share: float = Field(1.0 / 3.0, ge=0.0, le=1.0,
                                     description="episodes whose clouds come as a shuffled list of the valid points")


class RandomSurveyParams(BaseModel):
    """Ranges of the physics bench's random survey views (degrees, metres): the wrist camera on an
    orbit about the executive's survey target, on the arm's side of it (azimuth from the executive's
    own survey view's)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    elevation_deg: tuple[float, float] = Field((30.0, 75.0), description="above the table plane")
    azimuth_offset_deg: tuple[float, float] = Field((-60.0, 60.0), description="about the table normal, from the "
                                                                                "survey view's azimuth")
    distance_m: tuple[float, float] = Field(
        (0.5, 0.75), description="from the survey target (the executive's survey view: 0.64 m); nearer than 0.5 m the "
                                 "top of an object 0.15-0.28 m tall is inside the sensor's 0.35 m dead zone "
                                 "(the near range has its own evaluation, README)")
    max_draws: int = Field(50, ge=1, description="draws per episode until the arm can reach one")


@dataclass(frozen=True)
class Camera:
    """One episode's camera: the first view's pose, the sensor's intrinsics and how it delivers clouds."""

    T_world_sensor: np.ndarray
    width_px: int
    height_px: int
    hfov_deg: float
    unorganised: bool


def camera_rng(seed: int) -> np.random.Generator:
    """The random camera's generator for an episode seed (its own stream: the pose and the noise keep theirs)."""
    return np.random.default_rng(zlib.crc32(f"camera:{seed}".encode()))


def random_camera(params: RandomCameraParams, object_base_world: np.ndarray, seed: int) -> Camera:
    """The seeded random camera of one episode (module docstring), looking at the point
    ``params.target_height_m`` above ``object_base_world`` (m)."""
    from zgrasp.bench.raycast import orbit_pose

    rng = camera_rng(seed)
    width, height, hfov = params.sensors_px_deg[int(rng.integers(len(params.sensors_px_deg)))]
    elevation, azimuth, distance = (float(rng.uniform(*r)) for r in
                                    (params.elevation_deg, params.azimuth_deg, params.distance_m))
    target = np.asarray(object_base_world, float) + [0.0, 0.0, params.target_height_m]
    return Camera(orbit_pose(target, distance, elevation, azimuth), int(width), int(height), float(hfov),
                  bool(rng.random() < params.unorganised_share))


def random_survey_pose(params: RandomSurveyParams, survey_eye_m, survey_target_m, seed: int,
                       reachable: Callable[[np.ndarray], bool] | None = None) -> np.ndarray:
    """The seeded random survey view (sensor pose, world) of one physics episode: looking at
    ``survey_target_m`` from an elevation, an azimuth offset from ``survey_eye_m``'s and a distance
    drawn uniformly from ``params``' ranges (the offline random camera's stream, :func:`camera_rng`),
    the first of ``params.max_draws`` draws that is ``reachable`` (the last when none is)."""
    from zgrasp.bench.raycast import orbit_pose

    target = np.asarray(survey_target_m, float)
    offset = np.asarray(survey_eye_m, float) - target
    azimuth = float(np.degrees(np.arctan2(offset[0], -offset[1])))    # orbit_pose's: 0 looks along +y
    rng = camera_rng(seed)
    for _ in range(params.max_draws):
        elevation, turn, distance = (float(rng.uniform(*r)) for r in
                                     (params.elevation_deg, params.azimuth_offset_deg, params.distance_m))
        T = orbit_pose(target, distance, elevation, azimuth + turn)
        if reachable is None or reachable(T):
            break
    return T


def arm_reaches_sensor_pose() -> Callable[[np.ndarray], bool]:
    """Whether this cell's arm (``config/robot.toml``, ``config/arm.toml``) can hold its wrist camera
    at a sensor pose: an IK solution within the joint limits whose arm clears the table and itself
    (the arm service's own goal check, ``services/arm/trajectory.py``; the path there is not checked)."""
    from zgrasp.common.gripper import load_gripper_spec
    from zgrasp.common.robot_model import load_robot_model
    from zgrasp.services.arm.collision import CollisionModel
    from zgrasp.services.arm.ik import ArmKinematics
    from zgrasp.services.arm.params import load_arm_params

    model, params = load_robot_model(), load_arm_params()
    kinematics = ArmKinematics(model, params)
    collision = CollisionModel(model, load_gripper_spec(), params, kinematics)

    def reachable(T_world_sensor: np.ndarray) -> bool:
        ik = kinematics.solve(T_world_sensor, T_flange_frame=model.T_flange_sensor)
        return ik.ok and any(not collision.check(q).any for q in ik.solutions)
    return reachable


def survey_poses(cameras: str, seeds) -> dict[int, list[list[float]] | None]:
    """The first view's sensor pose each physics episode (by its seed) asks the executive for: None
    (the executive's own survey view) or, with ``cameras`` "random", its :func:`random_survey_pose`
    about the survey view of ``config/executive.toml`` that this cell's arm can reach
    (:func:`arm_reaches_sensor_pose`)."""
    if cameras == "survey":
        return {seed: None for seed in seeds}
    from zgrasp.services.executive.params import load_executive_params

    e, reachable = load_executive_params(), arm_reaches_sensor_pose()
    return {seed: random_survey_pose(RandomSurveyParams(), e.survey_eye_m, e.survey_target_m, seed, reachable).tolist()
            for seed in seeds}


def delivered(points: np.ndarray, unorganised: bool, seed: int) -> np.ndarray:
    """``points`` ((H, W, 3), NaN = no return) as the camera delivers them: as they are, or the valid
    points alone, shuffled by ``seed``."""
    if not unorganised:
        return points
    flat = points.reshape(-1, 3)
    flat = flat[np.isfinite(flat).all(axis=1)]
    return flat[np.random.default_rng(seed).permutation(len(flat))]
