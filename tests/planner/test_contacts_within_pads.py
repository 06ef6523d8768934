"""The cloud normals' friction estimate looks only where the pads can touch (issue 8).

Step G's boundary points of a side run over every depth the camera saw along the approach. A hand
that takes a bottle from above by its shoulder has its pads on the taper, while the body below the
fingertips is wider: its points are the side's outermost, and counted as the contact they judge a
surface the pads never touch (the paper bench's beer bottle: grasps by the shoulder planned sound
needed mu 0.64 on the true mesh and slipped 78 mm in the hold; here the body's silhouette, seen
from above, asks for mu 1.3 where the shoulder needs 0.45). Only the boundary points within the
pads' length along the approach (``contact_within_pad_length``) are the contact. Here a bottle, ray-cast from the
executive's survey view with the sim camera's noise, is taken from above with the pads on its
shoulder, a 24 degree taper. The planner's 16-voxel normals read the taper as mu 0.5-0.8 over four
noise seeds (the body's silhouette 1.2-1.7), hence the tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from zgrasp.bench.offline import Evaluator
from zgrasp.bench.raycast import render_sim_like
from zgrasp.services.planner.antipodal import NormalField, grasp_friction
from zgrasp.services.planner.multi_approach import MultiApproachPlanner, within_pads_length
from zgrasp.services.planner.params import PlannerParams

BODY_R_M, NECK_R_M = 0.030, 0.012
SHOULDER_Z_M = (0.12, 0.16)                  # the taper, bottom and top: 18 mm in over 40 mm
TAPER_MU = (BODY_R_M - NECK_R_M) / (SHOULDER_Z_M[1] - SHOULDER_Z_M[0])
CENTRE_M = np.array([0.5, 0.0])


@pytest.fixture(scope="module")
def bottle_seen():
    """The planner's object voxels (world) of a standing bottle, ray-cast from the survey view."""
    ev = Evaluator()
    profile = [[0, 0], [BODY_R_M, 0], [BODY_R_M, SHOULDER_Z_M[0]], [NECK_R_M, SHOULDER_Z_M[1]], [NECK_R_M, 0.2], [0, 0.2]]
    bottle = trimesh.creation.revolve(np.array(profile, float), sections=96)
    bottle.apply_translation([*CENTRE_M, ev.params.table_z_m])
    points, T = render_sim_like([*ev.table_meshes(), bottle], ev.survey_pose(), ev.sim, seed=5)
    planner = MultiApproachPlanner(points, T, ev.planner_params, 0, 0)
    assert planner.segment() is None
    return planner.trace.object_world, ev.planner_params


def shoulder_grasp_from_above() -> np.ndarray:
    """TCP pose: approach straight down, closing along world y, the pads' centre halfway up the taper."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [*CENTRE_M, np.mean(SHOULDER_Z_M)]
    return T


def side_boundary(voxels: np.ndarray, sign: float, params) -> np.ndarray:
    """Voxels of one side (y of that sign) within the pads' width of the closing plane, at every height."""
    near = np.abs(voxels[:, 0] - CENTRE_M[0]) <= 0.5 * params.gripper.pad_width_m
    return voxels[near & (sign * (voxels[:, 1] - CENTRE_M[1]) > 0.0)]


def test_only_points_within_the_pads_length_along_the_approach_are_kept():
    T = shoulder_grasp_from_above()
    heights = np.array([0.105, 0.125, 0.14, 0.155, 0.165])
    points = np.column_stack([np.full(5, CENTRE_M[0]), np.full(5, 0.02), heights])
    kept = within_pads_length(points, T, PlannerParams())
    assert kept[:, 2].tolist() == [0.125, 0.14, 0.155]     # the pads span 0.12 .. 0.16 about the TCP's 0.14


def test_the_friction_a_shoulder_grasp_needs_is_the_tapers_not_the_bodys(bottle_seen):
    voxels, params = bottle_seen
    T = shoulder_grasp_from_above()
    field = NormalField(voxels, params.normal_neighbours)
    closing = T[:3, 1]
    minus, plus = side_boundary(voxels, -1.0, params), side_boundary(voxels, 1.0, params)
    assert (minus[:, 2] < SHOULDER_Z_M[0]).any()                 # the body below the pads is seen
    mu_everywhere, _ = grasp_friction(field, minus, plus, closing, 0.0, params)
    mu_pads, _ = grasp_friction(field, within_pads_length(minus, T, params), within_pads_length(plus, T, params),
                                closing, 0.0, params)
    assert abs(mu_pads - TAPER_MU) < 0.3, (mu_pads, TAPER_MU)    # the taper the pads rest on (read 0.71)
    assert abs(mu_everywhere - TAPER_MU) > 0.3, mu_everywhere   # the body's silhouette below the fingertips
