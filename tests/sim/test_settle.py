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


def _distances_from_placement(params, name: str, seeds: range) -> list[float]:
    """How far (m, across the table) the reset leaves the object from its seeded placement."""
    from zgrasp.services.sim.objects import get_object
    from zgrasp.services.sim.placement import random_object_pose
    from zgrasp.services.sim.world import SimWorld

    world = SimWorld(params, render=False)
    moved = []
    for seed in seeds:
        placed = random_object_pose(get_object(name, params), seed, params)
        world.reset(name, seed)
        moved.append(float(np.linalg.norm(world.object_pose()[:2, 3] - placed[:2, 3])))
    return moved


def test_a_can_lying_on_the_table_is_settled_where_it_was_placed():
    """A can lying on its side (a 32-sided cylinder's hull) rocks on its facets after the drop, and
    PhysX has no rolling resistance: with the object's own light damping while it settled it rolled
    on, half a metre at some seeds, to the arm's base, out of the camera's view. The reset settles it
    under ``settle_*_damping``: it stays where it was placed."""
    import trimesh

    from zgrasp.services.sim.mesh_object import register_mesh
    from zgrasp.services.sim.params import load_sim_params

    can = trimesh.creation.cylinder(radius=0.02, height=0.1, sections=32)
    can.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1.0, 0.0, 0.0]))
    can.apply_translation([0.0, 0.0, -can.bounds[0, 2]])
    params = load_sim_params()
    name = register_mesh(can, "lying can", params)
    light = params.model_copy(update={"settle_linear_damping": params.object_linear_damping,
                                      "settle_angular_damping": params.object_angular_damping})
    assert max(_distances_from_placement(light, name, range(6))) > 0.1
    assert max(_distances_from_placement(params, name, range(6))) < 0.005
