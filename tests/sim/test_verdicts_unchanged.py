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
# heights within 0.95 mm, the weak grip on the mayo jar slipping 2.3 mm instead of 3.6
REFERENCE = [
    ('spray_bottle', 1, None, True, 0.14985907822847366, 9.367420875471975e-07),
    ('spray_bottle', 2, None, True, 0.14987444132566452, 4.99941882682249e-07),
    ('spray_bottle', 3, 4.0, True, 0.1474192515015602, 0.0015288977066117283),
    ('ikea_cup', 1, None, True, 0.14993767067790031, 5.786026572370981e-07),
    ('ikea_cup', 2, None, True, 0.14995088428258896, 3.796457952038634e-07),
    ('ikea_cup', 3, 4.0, True, 0.14956537634134293, 0.00020673999844482785),
    ('water_bottle', 1, None, True, 0.14767415821552277, 2.016633786924857e-06),
    ('water_bottle', 2, None, True, 0.1479446217417717, 5.046993917895717e-07),
    ('water_bottle', 3, 4.0, True, 0.14623013138771057, 0.00042725674750589485),
    ('oatmeal_box', 1, None, True, 0.1498611718416214, 5.906416043824999e-07),
    ('oatmeal_box', 2, None, True, 0.14987412095069885, 5.054964211511634e-07),
    ('oatmeal_box', 3, 4.0, True, 0.14760561287403107, 0.0009388169490754963),
    ('beer_bottle', 1, None, True, 0.1497054398059845, 0.00011193011742984475),
    ('beer_bottle', 2, None, True, 0.14945867657661438, 3.9237104398045084e-07),
    ('beer_bottle', 3, 4.0, True, 0.1418321579694748, 0.004283558641345026),
    ('mayo_jar', 1, None, True, 0.14985433220863342, 7.234959760209511e-07),
    ('mayo_jar', 2, None, True, 0.14987610280513763, 6.143761428768639e-07),
    ('mayo_jar', 3, 4.0, True, 0.14568865299224854, 0.002275852106269365),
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
