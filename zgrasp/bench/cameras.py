"""Where the planner-only evaluator's camera looks from: the executive's survey view, or a seeded
random camera for each episode (``grasp bench --offline --cameras random``).

A cell's wrist camera is not always where ours is. A random camera is drawn per episode from its
seed: a sensor of ``sensors_px_deg`` (width, height, horizontal field of view), placed on an orbit
about a point ``target_height_m`` above the object's base, at an elevation, azimuth and distance
drawn uniformly from the ranges given, and delivering its cloud organised (H, W, 3) or, for
``unorganised_share`` of the episodes, as the valid points alone in a shuffled (N, 3) list, the way
some drivers do. The next view of an episode keeps the episode's sensor and delivery. Numpy only.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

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


def delivered(points: np.ndarray, unorganised: bool, seed: int) -> np.ndarray:
    """``points`` ((H, W, 3), NaN = no return) as the camera delivers them: as they are, or the valid
    points alone, shuffled by ``seed``."""
    if not unorganised:
        return points
    flat = points.reshape(-1, 3)
    flat = flat[np.isfinite(flat).all(axis=1)]
    return flat[np.random.default_rng(seed).permutation(len(flat))]
