"""An empty close on the real stack: the executive backs out, looks again and grasps.

The gripper's own width feedback says when it closed on nothing: the approach pushed the object,
or the hidden back was not where the cloud suggested. While a view is left the executive opens,
backs out along the approach to the pre-grasp, returns the sensor to where the last cloud was
taken and plans from a fresh cloud as the next view, instead of lifting an empty hand. Here the
open hand is lowered beside a standing box on purpose: the real gripper closes on nothing, the real
planner plans from the second look, the real sim holds the box.
"""

from __future__ import annotations

import numpy as np

from zgrasp.common.geometry import look_at, make_transform
from zgrasp.common.messages import GripperCommand
from zgrasp.services.executive.episode import Episode

BESIDE_THE_BOX_M = np.array([0.0, 0.12, 0.06])    # the library's box is 50 x 70 x 120 mm: 85 mm open pads miss it


def reach_beside_the_box(ep: Episode, T_box: np.ndarray) -> np.ndarray:
    """The first view taken from the survey pose, then the open hand lowered beside the box: the TCP pose reached."""
    p = ep.ctx.params
    survey = look_at(np.array(p.survey_eye_m), np.array(p.survey_target_m), np.array(p.survey_up_hint))
    ep._move(survey, "sensor", "free", p.free_speed_scale)
    ep._last_cloud_pose, ep.views_used = survey, 1
    ep._gripper(GripperCommand(action="open"))
    refusals: list[str] = []
    reached = ep._reach_grasp(make_transform(np.diag([1.0, -1.0, -1.0]), T_box[:3, 3] + BESIDE_THE_BOX_M), refusals)
    assert reached is not None, refusals
    return reached


def test_an_empty_close_backs_out_looks_again_as_the_next_view_and_grasps_the_object(box_episode):
    ep, _, T_box = box_episode
    empty = reach_beside_the_box(ep, T_box)
    assert not ep._close().object_detected
    T_grasp = ep._look_again_after_empty_close(empty)
    assert ep.views_used == 2 and ep.plan is not None
    assert np.linalg.norm(T_grasp[:2, 3] - T_box[:2, 3]) < 0.04, T_grasp[:3, 3]    # planned on the box this time
    assert ep._close().object_detected
