"""Scene reset: deterministic seeded placement, settled resting pose, errors; URDF; config."""

from __future__ import annotations

import tomllib
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from zgrasp.common.config import CONFIG_DIR
from zgrasp.services.sim.objects import collision_hulls, get_object, object_names
from zgrasp.services.sim.params import SimParams
from zgrasp.services.sim.urdf import make_urdf


def test_same_seed_same_pose(world):
    a = np.asarray(world.reset("spray_bottle", seed=42).T_world_object)
    world.reset("mug", seed=3)
    world.reset("box", seed=42)
    b = np.asarray(world.reset("spray_bottle", seed=42).T_world_object)
    assert np.abs(a - b).max() < 1e-6
    c = np.asarray(world.reset("spray_bottle", seed=43).T_world_object)
    assert np.linalg.norm(a[:3, 3] - c[:3, 3]) > 1e-3


def test_reset_places_in_reach_upright_settled_arm_home(world):
    p = world.params
    for seed in range(5):
        info = world.reset("cylinder", seed=seed)
        T = np.asarray(info.T_world_object)
        assert p.object_x_range_m[0] - 0.01 <= T[0, 3] <= p.object_x_range_m[1] + 0.01
        assert p.object_y_range_m[0] - 0.01 <= T[1, 3] <= p.object_y_range_m[1] + 0.01
        assert abs(T[2, 3]) < 2e-3 and T[2, 2] > 0.999  # resting upright on the table top
        assert 0 < info.settle_s <= p.settle_max_s and info.sim_time_s == pytest.approx(world.sim_time_s)
    np.testing.assert_allclose(world.arm_qpos(), world.robot_model.home_joints_rad, atol=1e-3)
    assert world.gripper_width() == pytest.approx(world.gripper.max_opening_m, abs=1e-3)
    gt = world.ground_truth()
    assert gt.object == "cylinder"
    np.testing.assert_allclose(np.asarray(gt.T_world_tcp), world.tcp_pose())


@pytest.mark.parametrize(("name", "seed"), [("oatmeal_box", 1706065987), ("oatmeal_box", 1935503207),
                                          ("spray_bottle", 1252426294), ("spray_bottle", 60330685)])
def test_a_tall_object_stands_where_the_reset_put_it(world, name, seed):
    """Placed under a hand at home 0.28 m above the table these were thrown by the reset (the 28 cm box
    0.56 m away, on its side); the home keeps the hand above any object of the library."""
    seeded = world.random_object_pose(get_object(name, world.params), seed)
    T = np.asarray(world.reset(name, seed=seed).T_world_object)
    assert np.linalg.norm(T[:2, 3] - seeded[:2, 3]) < 5e-3 and T[2, 2] > 0.999
    hand_bottom = world.tcp_pose()[2, 3] - 0.5 * world.gripper.pad_length_m
    tallest = max(max(p.mesh.bounds[1][2] for p in get_object(n, world.params).parts) for n in object_names())
    assert hand_bottom > tallest + 0.1


def test_reset_with_given_pose(world):
    T = np.eye(4)
    T[:3, 3] = (0.5, -0.05, 0.0)
    info = world.reset("box", pose=T)
    assert np.linalg.norm(np.asarray(info.T_world_object)[:3, 3] - T[:3, 3]) < 2e-3


def test_pose_off_the_table_is_refused(world):
    from zgrasp.services.sim.world import SimError

    T = np.eye(4)
    T[:3, 3] = (0.5, 0.0, -0.2)
    with pytest.raises(SimError, match="table"):
        world.reset("box", pose=T)


def test_unknown_object(world):
    from zgrasp.services.sim.world import UnknownObject

    with pytest.raises(UnknownObject, match="the library has"):
        world.reset("teapot")


def test_library_has_the_papers_objects_and_more():
    names = set(object_names())
    assert {"spray_bottle", "ikea_cup", "water_bottle", "oatmeal_box", "beer_bottle", "mayo_jar"} <= names
    assert {"box", "cylinder", "flat_box", "cone", "mug"} <= names
    for n in names:
        spec = get_object(n)
        assert 0.05 < spec.mass_kg < 1.0 and 0.2 < spec.friction <= 1.5
        assert all(part.mesh.is_watertight for part in spec.parts)
    flat = get_object("flat_box").visual_mesh().extents
    assert sorted(flat)[0] < 0.085 < sorted(flat)[1]  # thin enough one way only


def test_concave_parts_are_decomposed_and_cached(tmp_path):
    p = SimParams(cache_dir=str(tmp_path))
    spec = get_object("beer_bottle")
    hulls = collision_hulls(spec, p)
    assert len(hulls) > len(spec.parts)  # the neck and the body are separate hulls
    files = list((tmp_path / "coacd").glob("*.npz"))
    assert len(files) == 1
    again = collision_hulls(spec, p)
    assert all(np.array_equal(a, b) for a, b in zip(hulls, again))


def test_urdf_is_well_formed(world):
    root = ET.fromstring(make_urdf(world.robot_model, world.gripper, world.params))
    joints = {j.get("name"): j.get("type") for j in root.findall("joint")}
    for n in world.robot_model.joint_names:
        assert joints[n] == "revolute"
    assert joints["finger_left_joint"] == joints["finger_right_joint"] == "prismatic"
    assert all(link.find("inertial") is not None for link in root.findall("link"))


def test_sim_toml_names_every_parameter():
    with open(CONFIG_DIR / "sim.toml", "rb") as f:
        data = tomllib.load(f)
    assert set(data) == set(SimParams.model_fields)
    SimParams(**data)
