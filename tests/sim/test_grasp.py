"""Gripper and verdict: hand-placed grasps from ground truth, and the ways a grasp fails."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.services.sim.scripted import hint_tcp_pose, scripted_grasp
from zgrasp.services.sim.world import _matrix_to_pose


@pytest.mark.parametrize("name", ["box", "beer_bottle"])
def test_close_lift_hold_is_held(world, name):
    world.reset(name, seed=7)
    out = scripted_grasp(world)
    assert out.grip.object_detected
    assert out.grip.force_n == pytest.approx(world.gripper.max_force_n, rel=0.2)
    v = out.verdict
    assert v.held, v.reason
    assert v.between_fingers and v.moved_with_hand and v.object_height_m > 0.14 and v.slip_m < 0.005


def test_closing_on_nothing_is_not_held(world):
    world.reset("box", seed=7)
    T = hint_tcp_pose(world)
    T[1, 3] += 0.15  # beside the box
    out = scripted_grasp(world, T_grasp=T)
    assert not out.grip.object_detected and out.grip.width_m < 0.002
    assert not out.verdict.held and "nothing" in out.verdict.reason


def test_too_weak_a_grip_drops_the_bottle(world):
    """At 1 N the fingers still stop on the bottle, but it slides out as the hand rises and stays
    on the table (the same grasp at full force is held: test_close_lift_hold_is_held)."""
    world.reset("beer_bottle", seed=7)
    lift_m = 0.15
    out = scripted_grasp(world, force_n=1.0, lift_m=lift_m)
    # the widest the neck gets along the pads (the hinted grasp is on the neck), from the true mesh
    spec, pad_half = world.object_spec, world.gripper.pad_length_m / 2
    v = np.asarray(spec.visual_mesh().vertices)
    along_pads = np.abs(v[:, 2] - spec.grasp_hint.tcp_z_m) <= pad_half
    neck_m = 2 * np.hypot(v[along_pads, 0], v[along_pads, 1]).max()
    assert out.grip.object_detected and out.grip.width_m == pytest.approx(neck_m, abs=0.002)
    assert out.grip.force_n <= 1.0 + 1e-6                          # the force limit was kept
    assert world.tcp_pose()[2, 3] - out.T_world_tcp[2, 3] == pytest.approx(lift_m, abs=0.01)  # the hand rose
    v = out.verdict
    assert not v.held and not v.between_fingers
    assert abs(v.object_height_m) < 0.01, v.reason                 # the bottle stayed where it stood


def test_object_knocked_off_the_table_is_not_held(world):
    world.reset("cylinder", seed=3)
    T = np.eye(4)
    T[:3, 3] = (world.params.table_center_x_m + world.params.table_size_x_m / 2 + 0.1, 0.0, 0.2)
    world.object_entity.set_pose(_matrix_to_pose(T))  # swept off the far edge
    world.hold(1.0)
    v = world.verdict(hold_s=0.5)
    assert not v.held and "off the table" in v.reason


def test_gripper_drive_limits_and_state(world):
    from zgrasp.services.sim.world import BadGripperCommand

    world.reset("box", seed=1)
    g = world.gripper
    with pytest.raises(BadGripperCommand):
        world.drive_gripper(g.max_opening_m + 0.01, 10.0)
    with pytest.raises(BadGripperCommand):
        world.drive_gripper(0.02, g.max_force_n * 2)
    s = world.drive_gripper(0.04, 20.0)
    assert s.width_m == pytest.approx(0.04, abs=1e-3) and not s.object_detected and s.force_n == 0.0
    s2 = world.gripper_state()
    assert s2.seq > s.seq and s2.stamp == pytest.approx(world.sim_time_s)
    world.drive_gripper(g.max_opening_m, g.max_force_n)
    assert world.gripper_width() == pytest.approx(g.max_opening_m, abs=1e-3)


def test_verdict_needs_an_object(world):
    from zgrasp.services.sim.world import NoObject

    world._remove_object()
    with pytest.raises(NoObject):
        world.verdict()
