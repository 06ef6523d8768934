"""A tip the sensor loses (``hidden_back.lost_tip``): a depth sensor drops the pixels at depth
edges and at grazing incidence, so a cone's apex, a few pixels wide, is not seen, and the highest
observed point lies a few millimetres below the true top. Coming down over the seen top, the open
hand's palm then stops where the apex still is. The lost height is the top's narrowing carried on
to where its width, plus what the edges took off every seen width, runs out."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.bench.raycast import render_sim_like
from zgrasp.services.planner.hidden_back import lost_tip
from zgrasp.services.sim.params import load_sim_params

from . import scenes as S
from . import shapes as P

UP = np.array([0.0, 0.0, 1.0])
EDGE_LOSS_M = 0.003   # the seen surface's loss at its edges, as the planner's default assumes


def tip_of(points: np.ndarray, params) -> np.ndarray:
    assert params.hidden_tip_edge_loss_m == EDGE_LOSS_M
    return lost_tip(points, UP, params.hidden_tip_band_m, params.hidden_tip_bands, params.hidden_tip_top_outliers,
                    params.hidden_tip_max_width_m,
                    params.hidden_tip_narrowing, params.hidden_tip_edge_loss_m, params.hidden_tip_max_height_m, 0.001)


def seen_surface(radius_at, height_m: float, rng: np.random.Generator, n: int = 4000) -> np.ndarray:
    """Points on the camera's half (y < 0) of a solid of revolution standing on z = 0, each seen
    radius ``EDGE_LOSS_M / 2`` narrower than the true one (the edges' dropout); none where that
    leaves nothing."""
    z = rng.uniform(0.0, height_m, n)
    angle = rng.uniform(np.pi, 2 * np.pi, n)
    r = radius_at(z) - EDGE_LOSS_M / 2
    keep = r > 0
    return np.stack([r * np.cos(angle), r * np.sin(angle), z], axis=1)[keep]


def test_the_column_reaches_a_cones_lost_apex(params):
    rng = np.random.default_rng(0)
    for radius, height in ((0.03, 0.09), (0.02, 0.06), (0.035, 0.05)):
        points = seen_surface(lambda z, r=radius, h=height: r * (1 - z / h), height, rng)
        lost = height - points[:, 2].max()
        tip = tip_of(points, params)
        assert lost > 0.0015
        assert len(tip), f"cone r {radius} h {height}: no column for {lost * 1000:.1f} mm lost"
        assert abs(tip[:, 2].max() - height) < 0.0015, f"column to {tip[:, 2].max():.4f} m, apex {height} m"
        assert np.allclose(tip[:, :2], tip[0, :2]) and np.all(np.diff(tip[:, 2]) > 0)


@pytest.mark.parametrize("shape", ["can", "dome", "pin"])
def test_a_top_seen_whole_gets_no_column(params, shape):
    rng = np.random.default_rng(1)
    radius_at = {"can": lambda z: np.full_like(z, 0.03),
                 "dome": lambda z: np.sqrt(np.maximum(0.03 ** 2 - (z - 0.02) ** 2, 0.0)) * (z > 0.02) + 0.03 * (z <= 0.02),
                 "pin": lambda z: np.full_like(z, 0.004)}[shape]
    assert len(tip_of(seen_surface(radius_at, 0.05, rng), params)) == 0


def test_off_when_the_band_is_zero(params):
    points = seen_surface(lambda z: 0.03 * (1 - z / 0.09), 0.09, np.random.default_rng(2))
    assert len(tip_of(points, params.model_copy(update={"hidden_tip_band_m": 0.0}))) == 0


def test_the_hand_comes_down_clear_of_a_cones_apex_it_never_saw(params, spec):
    """A cone 60 mm across, 90 mm tall, ray-cast with the sim camera's noise from eight views (two
    turns, 30 and 40 degrees up, 0.45 and 0.7 m): without the column the palm comes down onto the
    unseen apex on several first views (5 of 8 on this machine); with it on none."""
    if P.PLANNER != "multi_approach":
        pytest.skip("the lost tip is the default planner's")
    sim = load_sim_params()
    without = params.model_copy(update={"hidden_tip_band_m": 0.0})
    cone = S.revolved([(0, 0), (0.03, 0), (0, 0.09)])
    hits = {"without": 0, "with": 0}
    for yaw in (0.0, 0.5):
        scene = S.Scene([S.on_table(cone, P.TH, yaw_rad=yaw)], P.TH)
        for elevation in (30, 40):
            for distance in (0.45, 0.7):
                points, T = render_sim_like(scene.meshes(), S.orbit_pose((0, 0, P.TH + 0.04), distance, elevation,
                                                                         10 + 40 * yaw), sim, seed=3)
                for name, prm in (("without", without), ("with", params)):
                    result = P.plan(points, T, prm)
                    if result.kind == "grasp":
                        why = P.grasp_problems(result.grasp, scene, spec, result, points)
                        hits[name] += any("inside the true mesh" in w for w in why)
    assert hits["without"] >= 3, hits
    assert hits["with"] == 0, hits


def test_a_cone_mesh_seen_top_is_below_its_apex():
    """The premise, on the sim's own noise model: the highest point the sensor returns on a sharp
    cone lies below its apex."""
    sim = load_sim_params()
    scene = S.Scene([S.on_table(S.revolved([(0, 0), (0.03, 0), (0, 0.09)]), P.TH)], P.TH)
    points, T = render_sim_like(scene.meshes(), S.orbit_pose((0, 0, P.TH + 0.04), 0.7, 30, 10), sim, seed=3)
    world = points.reshape(-1, 3) @ T[:3, :3].T + T[:3, 3]
    world = world[np.isfinite(world).all(axis=1)]
    assert world[:, 2].max() < P.TH + 0.09 - 0.002
