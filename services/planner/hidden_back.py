"""A model of the object's back, which one view cannot see (for the ``multi_approach`` planner).

The camera sees the front of the object; its back is somewhere along each pixel's ray behind the
observed surface. The model counts as object the space behind each observed point along its ray
up to a depth, bounded by three facts:

- the occlusion shadow: at most ``hidden_back_depth_m`` behind the observed surface;
- symmetry: seen across the table, the back ends near where the observed front and top end: at
  most ``hidden_back_margin_share`` of the object's observed extent beyond its farthest observed
  point (a box whose top is seen has no back behind the top's far edge; a ball seen from 45
  degrees shows 85 % of its depth);
- the table's extent under the object: nothing of the object is below the table top.

The points of this model join the observed ones in every approach's XOY contour (so the hand
opens around the back too), in the centre-of-mass estimate and in the collision check. Pure numpy.
"""

from __future__ import annotations

import numpy as np

from zgrasp.services.planner.collision import occlusion_shadow
from zgrasp.services.planner.plane import Plane


def horizontal_view_direction(sensor_position: np.ndarray, centre: np.ndarray, up: np.ndarray) -> np.ndarray | None:
    """Unit direction, across the table normal ``up``, from the sensor toward ``centre`` (None: looking straight down)."""
    ray = centre - sensor_position
    ray = ray - (ray @ up) * up
    norm = float(np.linalg.norm(ray))
    return ray / norm if norm > 1e-6 else None


def hidden_back(points_world: np.ndarray, sensor_position: np.ndarray, table: Plane, depth_m: float,
                samples: int, margin_share: float) -> np.ndarray:
    """Points standing for the unseen back of the object behind ``points_world`` (world frame, m).

    Each observed point is pushed away from the sensor along its ray in ``samples`` steps up to
    ``depth_m``; pushed points below the ``table`` plane are dropped (the table is there), and so
    are those farther from the sensor, across the table, than the object's farthest observed point
    by more than ``margin_share`` of the object's observed extent that way (symmetry: the back is
    about where the front and the top say it ends).
    """
    if len(points_world) == 0 or samples == 0 or depth_m == 0:
        return np.zeros((0, 3))
    shadow = occlusion_shadow(points_world, sensor_position, depth_m, samples)
    shadow = shadow[table.signed_distance(shadow) >= 0.0]
    away = horizontal_view_direction(sensor_position, points_world.mean(axis=0), table.normal)
    if away is None:
        return shadow
    seen = points_world @ away
    limit = float(seen.max() + margin_share * np.ptp(seen))
    return shadow[shadow @ away <= limit]


def centre_of_mass_estimate(observed_world: np.ndarray, back_world: np.ndarray) -> np.ndarray:
    """Centre-of-mass estimate (world, m): the mean of the observed points and the modelled back,
    each weighted by its count (uniform density over the modelled volume's surface samples)."""
    both = np.concatenate([observed_world, back_world]) if len(back_world) else observed_world
    return both.mean(axis=0)
