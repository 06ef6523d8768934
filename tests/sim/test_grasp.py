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


def _rings_held_across(params, names: list[str]) -> set[str]:
    """Which of the rings ``names`` a hand-placed grasp holds: from above across the ring's centre,
    the TCP 26 mm above the table (the planner's fingertips just clear it, so the pads meet the
    ring's outer wall near their lower ends)."""
    from zgrasp.services.sim.kinematics import top_down_tcp
    from zgrasp.services.sim.world import SimWorld

    world = SimWorld(params, render=False)
    held = set()
    for name in names:
        world.reset(name, seed=1)
        T_obj, mesh = world.object_pose(), world.object_spec.visual_mesh()
        centre = T_obj[:3, :3] @ mesh.center_mass + T_obj[:3, 3]
        T = top_down_tcp(np.array([centre[0], centre[1], 0.026]), closing_yaw_rad=0.0)
        if scripted_grasp(world, T_grasp=T).verdict.held:
            held.add(name)
    return held


def test_the_pads_patch_holds_rings_that_point_contacts_let_turn():
    """A ring lying flat, held across its diameter, touches each flat pad at one point of its outer
    wall, and the line between the two passes through its centre of mass: nothing but friction
    about that line keeps it from turning in the hand. With point contacts (patch radius 0) most
    of these rings turn tens of degrees during the hold; with the pads' torsional friction over
    ``pad_torsional_patch_radius_m`` (a rubber pad pressed onto the wall) more hold, and every
    ring point contacts held still holds."""
    from zgrasp.services.sim.objects import get_object
    from zgrasp.services.sim.params import load_sim_params

    rings = [n for n in (f"house-train-{i:04d}" for i in range(60)) if get_object(n).category == "ring"][:8]
    params = load_sim_params()
    assert params.pad_torsional_patch_radius_m > 0
    with_patch = _rings_held_across(params, rings)
    points = _rings_held_across(params.model_copy(update={"pad_torsional_patch_radius_m": 0.0}), rings)
    assert points <= with_patch
    assert len(with_patch) >= len(points) + 2, (sorted(points), sorted(with_patch))
    assert len(points) <= len(rings) - 3


def test_an_off_centre_light_cup_is_centred_and_pressed_with_the_commanded_force():
    """Light open cups (14-37 g), each closed on 8 mm off the TCP's centre along the closing axis: the
    fingers stall on the cup and switch to force mode, so each presses with the commanded force and the
    equal springs push the cup back to the middle. Read from the joint velocities, the stall was missed
    on such cups (pressed on them the fingers chatter in place at 0.1-0.4 m/s): the fingers then pressed
    at their force limit, stayed off-centre, and the cup drifted in the hand with them."""
    from zgrasp.services.sim.kinematics import top_down_tcp
    from zgrasp.services.sim.objects import get_object
    from zgrasp.services.sim.params import load_sim_params
    from zgrasp.services.sim.world import SimWorld

    cups = [n for n in (f"house-train-{i:04d}" for i in range(40)) if get_object(n).category == "open_cup"]
    assert len(cups) >= 5
    world = SimWorld(load_sim_params(), render=False)
    for name in cups:
        world.reset(name, seed=1)
        T_obj, mesh = world.object_pose(), world.object_spec.visual_mesh()
        centre = T_obj[:3, :3] @ mesh.center_mass + T_obj[:3, 3]
        T = top_down_tcp(np.array([centre[0], centre[1], mesh.bounds[1, 2] - 0.012]), closing_yaw_rad=0.0)
        T[:3, 3] += 0.008 * T[:3, 1]
        out = scripted_grasp(world, T_grasp=T)
        left, right = world.finger_positions_m()
        assert abs(left - right) < 1e-3, (name, left, right)
        assert out.grip.force_n == pytest.approx(world.gripper.max_force_n, rel=0.05), name
        assert out.verdict.held and out.verdict.slip_m < 1e-3, (name, out.verdict.reason)
