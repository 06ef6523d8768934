"""Scene reset settles the object: still for ``settle_still_s`` without a break, not for one instant.

Two procedural train shapes on rounded bottoms rock after they are dropped; at a turn of the rocking
their velocity passes below the settle thresholds, and a reset that stopped there left them
rolling 8-12 cm across the table while the camera looked and the hand approached.
"""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.bench.episodes import episode_seed

ROCKERS = ("proc-train-0030", "proc-train-0036")


@pytest.mark.parametrize("name", ROCKERS)
def test_a_reset_object_stays_where_it_settled(world, name):
    info = world.reset(name, seed=episode_seed(0, name, 0))
    settled = world.object_pose()[:3, 3].copy()
    world.hold(3.0)
    assert np.linalg.norm(world.object_pose()[:3, 3] - settled) < 1e-3
    assert info.settle_s >= world.params.settle_still_s

