"""Pieces of one object stacked above each other, cut apart by step A's clustering (issue 8).

Seen from nearly straight above, a bottle's neck top lies a depth jump away from its shoulder: the
neck's wall is edge-on to the rays and returns almost nothing, so Euclidean clustering makes the
neck top a cluster of its own. The planner then grasped the shoulder alone and took the neck for
another object, with an occlusion shadow in front of it. The multi-approach planner merges into
the object every cluster whose footprint on the table lies on the object's (two solids side by
side on a table have disjoint footprints); the paper's planner keeps step A as the paper has it.
"""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.services.planner.acquire import acquire, stacked_clusters, with_stacked_clusters_merged
from zgrasp.services.planner.frames import to_world
from zgrasp.services.planner.multi_approach import MultiApproachPlanner

from . import scenes as S
from .conftest import TABLE_HEIGHT as TH
from .conftest import hand_sample_points, render

BOTTLE_HEIGHT_M = 0.245


def bottle_from_above(azimuth_deg: float):
    scene = S.Scene([S.on_table(S.bottle(0.03, 0.115, 0.012, BOTTLE_HEIGHT_M), TH)], TH)
    return scene, *render(scene, S.orbit_pose((0, 0, TH + 0.12), 0.62, 88, azimuth_deg), seed=0)


@pytest.mark.parametrize("azimuth_deg", [10, 100])
def test_a_bottle_seen_from_above_is_one_object_with_its_neck(params, azimuth_deg):
    scene, points, T = bottle_from_above(azimuth_deg)
    acq = acquire(points, T, params)
    assert len(np.bincount(acq.cluster_labels)) > 1                  # step A cut it: the case under test
    assert to_world(acq.object_voxels, T)[:, 2].max() - TH < BOTTLE_HEIGHT_M - 0.03
    result = MultiApproachPlanner(points, T, params, 0, 0).run()
    assert result.trace.object_world[:, 2].max() - TH > BOTTLE_HEIGHT_M - 0.005   # the neck's top is the object's
    assert result.kind == "grasp"
    hand = hand_sample_points(result.grasp.T_world_tcp, result.grasp.opening_m, params.gripper)
    assert not S.occupancy(scene.objects, hand).any()


@pytest.mark.parametrize("gap_m, elevation_deg, azimuth_deg", [(0.03, 85, 0), (0.03, 60, 0), (0.05, 40, 0),
                                                                (0.05, 60, 90)])
def test_an_object_beside_the_target_stays_another_object(params, gap_m, elevation_deg, azimuth_deg):
    can = S.on_table(S.cylinder(0.03, 0.08), TH)
    box = S.on_table(S.box((0.06, 0.06, 0.2)), TH, xy=(0.06 + gap_m, 0.0))
    points, T = render(S.Scene([can, box], TH), S.orbit_pose((0, 0, TH + 0.04), 0.6, elevation_deg, azimuth_deg))
    acq = acquire(points, T, params)
    assert len(np.bincount(acq.cluster_labels)) > 1
    merged = with_stacked_clusters_merged(acq, params)
    assert np.array_equal(merged.cluster_labels, acq.cluster_labels)


def ring(radius_m: float, height_m: float, centre=(0.0, 0.0), count: int = 60) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, count, endpoint=False)
    return np.column_stack([centre[0] + radius_m * np.cos(a), centre[1] + radius_m * np.sin(a), np.full(count, height_m)])


def test_stacked_means_one_footprint_on_the_other():
    up = np.array([0.0, 0.0, 1.0])
    shoulder, neck_top = ring(0.03, 0.12), ring(0.01, 0.24)
    beside = ring(0.01, 0.24, centre=(0.05, 0.0))
    touching = ring(0.01, 0.24, centre=(0.041, 0.0))    # beside the shoulder, a few points within the 6 mm margin
    voxels = np.concatenate([shoulder, neck_top, beside, touching])
    labels = np.repeat([0, 1, 2, 3], 60)
    assert stacked_clusters(voxels, labels, 0, up, 3, 0.006, 0.5) == [1]
    assert stacked_clusters(voxels, labels, 1, up, 3, 0.006, 0.5) == [0]   # the other way round alike
    assert stacked_clusters(voxels, labels, 0, up, 61, 0.006, 0.5) == []  # too small to count


def test_the_paper_planner_keeps_step_a_as_the_paper_has_it(params):
    from zgrasp.services.planner.pipeline import plan

    _, points, T = bottle_from_above(10)
    result = plan(points, T, params)
    assert result.trace.object_world[:, 2].max() - TH < BOTTLE_HEIGHT_M - 0.03
