"""A fixed, seeded set of planner-only scenes for the success-rate regression check.

Each case is a known shape on a table at a seeded pose, ray-cast from a seeded camera by the
tests' own renderer (``tests/planner/scenes.py``, independent of the planner). Two-view cases are
boxes wider than the gripper's range seen face-on, and a rotated narrow box: their first view
gives a next view, so step H runs. A case counts as a success when the planner gives a grasp
within two views and that grasp survives the true-mesh checks of ``judge``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh

from tests.planner import scenes as S

CASE_SEED = 20261216        # the whole set follows from this seed: change it and the floor must be re-measured
RANDOM_CASES = 60
ON_SIDE = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])   # a solid of revolution lying along world x

SHAPES: dict[str, Callable[[], trimesh.Trimesh]] = {
    "box_60x50x150": lambda: S.box((0.06, 0.05, 0.15)),
    "box_40x40x40": lambda: S.box((0.04, 0.04, 0.04)),
    "cylinder_r35": lambda: S.cylinder(0.035, 0.15),
    "cylinder_r25": lambda: S.cylinder(0.025, 0.10),
    "puck_r40": lambda: S.cylinder(0.04, 0.05),
    "ikea_cup": S.ikea_cup,
    "spray_bottle": S.spray_bottle,
    "sport_water_bottle": S.sport_water_bottle,
    "beer_bottle": S.beer_bottle,
    "mayonnaise_jar": S.mayonnaise_jar,
    "oatmeal_crisp_box": S.oatmeal_crisp_box,
}
CAN_LIE = {"box_60x50x150", "cylinder_r35", "cylinder_r25", "sport_water_bottle", "beer_bottle"}


@dataclass(frozen=True)
class Case:
    """One scene: the object (world frame, on the table), the table height and the first camera pose."""

    name: str
    scene: S.Scene
    camera: np.ndarray
    render_seed: int
    expects_two_views: bool = False


def random_case(i: int, rng: np.random.Generator) -> Case:
    names = sorted(SHAPES)
    shape = names[int(rng.integers(len(names)))]
    lying = shape in CAN_LIE and rng.random() < 0.3
    table = float(rng.uniform(0.6, 0.9))
    obj = S.on_table(SHAPES[shape](), table, xy=rng.uniform(-0.05, 0.05, 2), yaw_rad=rng.uniform(0, 2 * np.pi),
                     R=ON_SIDE if lying else None)
    cam = S.orbit_pose(obj.bounds.mean(axis=0), rng.uniform(0.4, 0.7), rng.uniform(20, 75), rng.uniform(-180, 180))
    return Case(f"{i:02d}-{shape}{'-lying' if lying else ''}", S.Scene([obj], table), cam, render_seed=i)


def two_view_cases() -> list[Case]:
    """Boxes the first view cannot grasp: a wide face toward the camera (tangent rule) or a box seen
    across its diagonal (perpendicular rule), as in the planner's own two-view scenes."""
    table = 0.75
    out = []
    for k, yaw_deg in enumerate((25, -35, 40, -50)):
        obj = S.on_table(S.box((0.14, 0.05, 0.25)), table, yaw_rad=np.radians(yaw_deg))
        out.append(Case(f"2v-flat_box-yaw{yaw_deg}", S.Scene([obj], table),
                        S.orbit_pose((0, 0, table + 0.12), 0.6, 20, 0), render_seed=200 + k, expects_two_views=True))
    for k, yaw_deg in enumerate((25, -30, 35, -20)):
        obj = S.on_table(S.box((0.07, 0.05, 0.15)), table, yaw_rad=np.radians(yaw_deg))
        out.append(Case(f"2v-narrow_box-yaw{yaw_deg}", S.Scene([obj], table),
                        S.orbit_pose((0, 0, table + 0.075), 0.5, 30, 0), render_seed=210 + k, expects_two_views=True))
    return out


def all_cases() -> list[Case]:
    rng = np.random.default_rng(CASE_SEED)
    return [random_case(i, rng) for i in range(RANDOM_CASES)] + two_view_cases()
