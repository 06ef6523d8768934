"""Throughput work must not change physics: hand-placed grasps on the paper's objects (no planner) give
the verdicts they gave before it, lift height and slip included, with the sim's default settings
(states published at the wall-clock cap) and an observer building the published states as the service does."""

from __future__ import annotations

import pytest

# (object, seed, grip force N (None: the gripper's maximum), held, object height m, slip m), measured at
# commit c0f2994, before the throughput work (scripted_grasp after reset; the third seed with a weak grip)
REFERENCE = [
    ('spray_bottle', 1, None, True, 0.14985796809196472, 8.249104900366636e-07),
    ('spray_bottle', 2, None, True, 0.14987342804670334, 6.857595022493224e-07),
    ('spray_bottle', 3, 4.0, True, 0.14759641140699387, 0.0012682020382161917),
    ('ikea_cup', 1, None, True, 0.14994040504097939, 3.517163161971453e-07),
    ('ikea_cup', 2, None, True, 0.1499536894261837, 2.3355209706654625e-07),
    ('ikea_cup', 3, 4.0, False, 0.15003878995776176, 0.019717597654350508),
    ('water_bottle', 1, None, True, 0.14770504087209702, 7.586709654331357e-06),
    ('water_bottle', 2, None, True, 0.14794307202100754, 4.636944426028892e-07),
    ('water_bottle', 3, 4.0, True, 0.14618497341871262, 0.00047969806804754966),
    ('oatmeal_box', 1, None, True, 0.14977893233299255, 5.656327429464314e-07),
    ('oatmeal_box', 2, None, True, 0.14987310767173767, 4.483879909601241e-07),
    ('oatmeal_box', 3, 4.0, True, 0.1474204808473587, 0.0011480046296128096),
    ('beer_bottle', 1, None, True, 0.14948820322752, 5.811971837181068e-07),
    ('beer_bottle', 2, None, True, 0.14950364083051682, 3.4599516714826914e-07),
    ('beer_bottle', 3, 4.0, True, 0.14183976501226425, 0.004284016554399313),
    ('mayo_jar', 1, None, True, 0.14985492825508118, 8.293609653705304e-07),
    ('mayo_jar', 2, None, True, 0.14987832307815552, 7.934918004373856e-07),
    ('mayo_jar', 3, 4.0, True, 0.14503607153892517, 0.002706330345015448),
]
# far below the spread of any change to the stepping (a changed settle or step size moves heights by >1e-4 m)
TOLERANCE_M = 1e-6


@pytest.fixture(scope="module")
def default_world():
    from zgrasp.services.sim.world import SimWorld

    world = SimWorld()
    published = []
    world.observer = lambda w: published.append((w.joint_state(), w.gripper_state()))
    return world, published


@pytest.mark.parametrize(("name", "seed", "force_n", "held", "height_m", "slip_m"), REFERENCE)
def test_scripted_grasp_verdict_is_unchanged(default_world, name, seed, force_n, held, height_m, slip_m):
    from zgrasp.services.sim.scripted import scripted_grasp

    world, published = default_world
    world.reset(name, seed=seed)
    before = len(published)
    verdict = scripted_grasp(world, force_n=force_n).verdict
    assert len(published) > before  # states were published meanwhile
    assert verdict.held == held, verdict.reason
    assert verdict.object_height_m == pytest.approx(height_m, abs=TOLERANCE_M)
    assert verdict.slip_m == pytest.approx(slip_m, abs=TOLERANCE_M)
