"""One SAPIEN world (with rendering) for the whole sim test session: the first picture costs seconds."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.common.geometry import look_at

# the publish hook at its sim-time rate, uncapped in wall time (the cap: test_physics.py)
UNCAPPED_PUBLISHING = {"joint_state_publish_max_wall_hz": 1e9}


@pytest.fixture(scope="session")
def world():
    from zgrasp.services.sim.params import load_sim_params
    from zgrasp.services.sim.world import SimWorld

    w = SimWorld(load_sim_params(overrides=UNCAPPED_PUBLISHING))
    w.capture()  # pay the pipeline build once
    return w


@pytest.fixture()
def home(world):
    """The world with the arm at home and no object moving it."""
    world.set_arm_qpos(np.asarray(world.robot_model.home_joints_rad), gripper_width_m=world.gripper.max_opening_m)
    return world


def view_from_above(world, target_xy=(0.5, 0.0), height_m=0.6):
    """Move the arm so the depth sensor looks straight down at ``target_xy`` from ``height_m``."""
    from zgrasp.services.sim.kinematics import solve_ik

    eye = np.array([target_xy[0], target_xy[1], height_m])
    T = look_at(eye, np.array([target_xy[0], target_xy[1], 0.0]), np.array([1.0, 0.0, 0.0]))
    q = solve_ik(world.robot_model, T, world.arm_qpos(), world.robot_model.T_flange_sensor)
    assert q is not None, "no IK solution for the view"
    r = world.move_joints(q)
    assert r.ok, r.reason
    return T


@pytest.fixture()
def view():
    return view_from_above
