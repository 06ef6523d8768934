"""Throughput work must not change physics: hand-placed grasps on the paper's objects (no planner) give
the verdicts they gave before it, lift height and slip included, with the sim's default settings
(states published at the wall-clock cap) and an observer building the published states as the service does;
and on this machine, to the last bit, the same heights and slips as with a state published every
sim-time period and with no observer at all."""

from __future__ import annotations

import pytest

from zgrasp.services.sim.params import SimParams

# (object, seed, grip force N (None: the gripper's maximum), held, object height m, slip m), measured at
# commit c0f2994, before the throughput work (scripted_grasp after reset; the third seed with a weak grip);
# measured again when the reset's settle rule changed (still for settle_still_s, not one instant): the
# same verdicts, heights within 0.6 mm; and when the arm's home was raised (the hand 0.28 -> 0.46 m above the
# table: the scripted grasp comes down from there): the same, but the weak grip on the Ikea cup, which had
# slipped 19 mm, holds; and when the reset came to settle the object under damping (settle_*_damping) and
# the pads got their torsional patch: the same verdicts, heights within 0.9 mm, the weak grip on the mayo
# jar slipping 3.6 mm instead of 2.5; and when the fingers' stall and settle came to be read from their mean
# positions instead of their chattering joint velocities (GripperDrive.finger_speed): the same verdicts,
# heights within 0.92 mm, the weak grip on the mayo jar slipping 2.4 mm instead of 3.6
REFERENCE = [
    ('spray_bottle', 1, None, True, 0.1498589888215065, 7.595249308730851e-07),
    ('spray_bottle', 2, None, True, 0.14987457543611526, 5.457090066232759e-07),
    ('spray_bottle', 3, 4.0, True, 0.1475241854786873, 0.0013406538416094402),
    ('ikea_cup', 1, None, True, 0.149937953799963, 5.191924417076007e-07),
    ('ikea_cup', 2, None, True, 0.14995066076517105, 3.4299720593529914e-07),
    ('ikea_cup', 3, 4.0, True, 0.14955218881368637, 0.00024668732876697945),
    ('water_bottle', 1, None, True, 0.1476815789937973, 1.1511075745416314e-06),
    ('water_bottle', 2, None, True, 0.14790748804807663, 1.2195836706256086e-06),
    ('water_bottle', 3, 4.0, True, 0.14615106582641602, 0.0009879146053724727),
    ('oatmeal_box', 1, None, True, 0.14986105263233185, 5.223895683303522e-07),
    ('oatmeal_box', 2, None, True, 0.14987386763095856, 4.963325438918204e-07),
    ('oatmeal_box', 3, 4.0, True, 0.14743176102638245, 0.0011064827585626012),
    ('beer_bottle', 1, None, True, 0.14970503747463226, 0.00011796647453295213),
    ('beer_bottle', 2, None, True, 0.1494559645652771, 4.101852555556993e-07),
    ('beer_bottle', 3, 4.0, True, 0.1418568193912506, 0.004297856966979975),
    ('mayo_jar', 1, None, True, 0.14985457062721252, 7.880366915762719e-07),
    ('mayo_jar', 2, None, True, 0.14987638592720032, 6.31281942562555e-07),
    ('mayo_jar', 3, 4.0, True, 0.1456582248210907, 0.002370053813808593),
]
# Across machines: PhysX and numpy take other float paths on another CPU (an AMD EPYC gave heights and
# slips within 0.34 mm of these, measured on an earlier machine, with every verdict the same)
ACROSS_MACHINES_TOLERANCE_M = 1e-3
# On one machine: far below the spread of any change to the stepping (a changed settle or step size
# moves heights by > 1e-4 m)
SAME_MACHINE_TOLERANCE_M = 1e-9
UNCAPPED_WALL_HZ = 1e9  # a state published every sim-time period: no wall-clock cap


def observed_world(params: SimParams | None = None, observed: bool = True):
    from zgrasp.services.sim.world import SimWorld

    world = SimWorld(params)
    published = []
    if observed:
        world.observer = lambda w: published.append((w.joint_state(), w.gripper_state()))
    return world, published


@pytest.fixture(scope="module")
def default_world():
    return observed_world()


def scripted_verdict(world, name: str, seed: int, force_n: float | None):
    from zgrasp.services.sim.scripted import scripted_grasp

    world.reset(name, seed=seed)
    return scripted_grasp(world, force_n=force_n).verdict


@pytest.mark.parametrize(("name", "seed", "force_n", "held", "height_m", "slip_m"), REFERENCE)
def test_scripted_grasp_verdict_is_unchanged(default_world, name, seed, force_n, held, height_m, slip_m):
    world, published = default_world
    before = len(published)
    verdict = scripted_verdict(world, name, seed, force_n)
    assert len(published) > before  # states were published meanwhile
    assert verdict.held == held, verdict.reason
    assert verdict.object_height_m == pytest.approx(height_m, abs=ACROSS_MACHINES_TOLERANCE_M)
    assert verdict.slip_m == pytest.approx(slip_m, abs=ACROSS_MACHINES_TOLERANCE_M)


# the weak-grip grasps: the ones whose slip is the most sensitive to any change in the stepping
WEAK_GRIPS = [(name, seed, force_n) for name, seed, force_n, *_ in REFERENCE if force_n is not None]


@pytest.mark.parametrize(("name", "seed", "force_n"), WEAK_GRIPS[:3])
def test_publishing_states_does_not_change_the_physics(name, seed, force_n):
    uncapped = SimParams(joint_state_publish_max_wall_hz=UNCAPPED_WALL_HZ)
    worlds = {"capped": observed_world(), "every period": observed_world(uncapped),
              "unobserved": observed_world(observed=False)}
    verdicts = {how: scripted_verdict(world, name, seed, force_n) for how, (world, _) in worlds.items()}
    assert len(worlds["every period"][1]) > len(worlds["capped"][1])  # the cap did hold states back
    for how, verdict in verdicts.items():
        assert verdict.held == verdicts["capped"].held, how
        assert verdict.object_height_m == pytest.approx(verdicts["capped"].object_height_m,
                                                        abs=SAME_MACHINE_TOLERANCE_M), how
        assert verdict.slip_m == pytest.approx(verdicts["capped"].slip_m, abs=SAME_MACHINE_TOLERANCE_M), how
