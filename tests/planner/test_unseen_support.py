"""The unseen support of an object seen from high above (issue 8, the hidden back).

Seen from nearly straight above, a tall box shows its top and hardly any of its sides: its lowest
observed point is far above the table, and the hidden back (``hidden_back_depth_m`` along each
ray) models a slab floating over it. The box is too wide for the hand from above, so the plan was
a level grasp closing up and down across that slab, with its lower finger inside the box. When the
hidden back ends more than ``hidden_back_support_gap_m`` above the table everywhere, whatever holds
the object up is unseen: the hand now keeps out of every observed point's shadow down to the table.
"""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.services.planner.hidden_back import unseen_support
from zgrasp.services.planner.multi_approach import MultiApproachPlanner
from zgrasp.services.planner.plane import Plane

from . import scenes as S
from .conftest import TABLE_HEIGHT as TH
from .conftest import hand_sample_points, render


def hand_samples_inside_the_box(params, size, elevation_deg: float, azimuth_deg: float) -> int:
    """Samples of the planned open hand inside the true box (0 when the plan is not a grasp)."""
    scene = S.Scene([S.on_table(S.box(size), TH)], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + size[2]), 0.55, elevation_deg, azimuth_deg), seed=0)
    result = MultiApproachPlanner(points, T, params, 0, 0).run()
    if result.kind != "grasp":
        return 0
    hand = hand_sample_points(result.grasp.T_world_tcp, result.grasp.opening_m, params.gripper)
    return int(S.occupancy(scene.objects, hand).sum())


@pytest.mark.parametrize("size, elevation_deg, azimuth_deg", [
    ((0.10, 0.095, 0.16), 85, 0), ((0.10, 0.095, 0.16), 85, 30), ((0.10, 0.10, 0.12), 80, 30)])
def test_no_hand_into_a_tall_box_seen_from_above(params, size, elevation_deg, azimuth_deg):
    """The support alone keeps the hand out; so, alone, does the pixel check of the shadow
    (``services/planner/shadow.py``, ``hand_shadow_min_samples``): both are off for the "before"."""
    neither = params.model_copy(update={"hidden_back_support_gap_m": None, "hand_shadow_min_samples": 0})
    assert hand_samples_inside_the_box(neither, size, elevation_deg, azimuth_deg) > 100   # a level grasp into it
    support_alone = params.model_copy(update={"hand_shadow_min_samples": 0})
    assert hand_samples_inside_the_box(support_alone, size, elevation_deg, azimuth_deg) == 0
    shadow_alone = params.model_copy(update={"hidden_back_support_gap_m": None})
    assert hand_samples_inside_the_box(shadow_alone, size, elevation_deg, azimuth_deg) == 0
    assert hand_samples_inside_the_box(params, size, elevation_deg, azimuth_deg) == 0


def plate(height_m: float) -> np.ndarray:
    """A 60 mm square of points ``height_m`` above a table at z = 0 (world, m)."""
    g = np.linspace(-0.03, 0.03, 13)
    x, y = np.meshgrid(g, g)
    return np.column_stack([x.ravel(), y.ravel(), np.full(x.size, height_m)])


def test_the_support_runs_down_each_ray_to_the_table_and_no_further():
    table, sensor = Plane(np.array([0.0, 0.0, 1.0]), 0.0, 0), np.array([0.1, 0.0, 0.6])
    support = unseen_support(plate(0.15), sensor, table, 0.05, 5, 0.01, 0.3)
    assert support[:, 2].min() >= 0.0 and support[:, 2].min() < 0.01        # down to the table
    assert support[:, 2].max() < 0.15 - 0.04                                 # beyond the hidden back's 50 mm
    rays = support - sensor
    corner = np.array([0.03, 0.03, 0.15]) - sensor                          # the support stays in the plate's shadow
    assert np.all(np.abs(rays[:, 1] / -rays[:, 2]) <= abs(corner[1] / -corner[2]) + 1e-9)


def test_no_support_for_an_object_seen_down_to_the_table():
    table, sensor = Plane(np.array([0.0, 0.0, 1.0]), 0.0, 0), np.array([0.1, 0.0, 0.6])
    low = np.concatenate([plate(0.15), plate(0.01)])
    assert len(unseen_support(low, sensor, table, 0.05, 5, 0.01, 0.3)) == 0   # its shadow reaches the table
    assert len(unseen_support(plate(0.15), sensor, table, 0.05, 5, None, 0.3)) == 0
