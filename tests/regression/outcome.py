"""Plan a regression case within two views and judge the grasp on the true mesh."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tests.planner import scenes as S
from tests.planner.conftest import hand_sample_points, observed_points_in_hand
from tests.regression.cases import Case
from zgrasp.bench.force_closure import required_friction
from zgrasp.common.gripper import GripperSpec
from zgrasp.services.planner.params import PlannerParams
from zgrasp.services.planner.pipeline import PlanResult
from zgrasp.services.planner.registry import get_planner

MAX_VIEWS = 2                # the paper's limit
TABLE_MARGIN_M = 0.002       # the open hand and its approach stay this far above the true table: more than the
                             # depth noise (1.5 mm at 0.5 m) the planner's table estimate is made from
MU_MAX = 0.6                 # force closure must need at most this Coulomb friction on the true mesh: above it the
                             # bench report calls a held grasp "lucky" (zgrasp/bench/report.py)


@dataclass(frozen=True)
class Outcome:
    """What became of one case: success, the views used, the friction needed, why it failed, and
    ``unsafe``: what the planned hand would hit on the true scene ("" when nothing)."""

    name: str
    success: bool
    views: int
    mu_needed: float
    why: str
    unsafe: str = ""
    xoz_diffs_m: tuple[float, ...] = ()   # |Z1 - Z2| of every ranked grasp the planner returned


_FIRST_VIEWS: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def first_view(case: Case) -> tuple[np.ndarray, np.ndarray]:
    """The case's first cloud, ray-cast once and shared by every planner checked."""
    if case.name not in _FIRST_VIEWS:
        _FIRST_VIEWS[case.name] = S.render(case.scene, case.camera, seed=case.render_seed)
    return _FIRST_VIEWS[case.name]


def plan_within_two_views(case: Case, planner: str, params: PlannerParams) -> tuple[PlanResult, np.ndarray, int]:
    """The planner on the case's first cloud and, when it asks for one, on its next view's cloud."""
    plan = get_planner(planner)
    points, T = first_view(case)
    result = plan(points, T, params, 0, 0)
    views = 1
    if result.kind == "next_view" and views < MAX_VIEWS:
        points, T = S.render(case.scene, result.next_view.T_world_sensor, seed=case.render_seed + 1000)
        result = plan(points, T, params, 1, 0)
        views = 2
    return result, points, views


def true_mesh_problem(case: Case, result: PlanResult, points: np.ndarray, spec: GripperSpec) -> str:
    """Why the grasp would fail on the real object ("" when it would not): the open hand and its
    approach come within ``TABLE_MARGIN_M`` of the true table or dip into the object, or touch an
    observed point (the pads' friction is judged in :func:`judge`)."""
    g, scene = result.grasp, case.scene
    hand = hand_sample_points(g.T_world_tcp, g.opening_m, spec)
    gap_m = hand[:, 2].min() - scene.table_height_m
    if gap_m <= 0:
        return f"fingers {-1000 * gap_m:.1f} mm into the table"
    if gap_m < TABLE_MARGIN_M:
        return f"fingers {1000 * gap_m:.1f} mm above the table, under the {1000 * TABLE_MARGIN_M:.0f} mm margin"
    inside = int(S.occupancy(scene.objects, hand).sum())
    if inside:
        return f"{inside} hand samples inside the object"
    hits = observed_points_in_hand(result, points, spec, scene)
    if hits:
        return f"{hits} observed points inside the hand"
    return ""


def judge(case: Case, planner: str, params: PlannerParams, spec: GripperSpec) -> Outcome:
    """Plan the case with ``planner`` (a name of the planner registry) and judge its (best) grasp."""
    result, points, views = plan_within_two_views(case, planner, params)
    if result.kind != "grasp":
        return Outcome(case.name, False, views, np.inf, f"{result.kind}: {result.reason}")
    unsafe = true_mesh_problem(case, result, points, spec)
    mesh = case.scene.objects[0]
    closure = required_friction(mesh.vertices, mesh.faces, result.grasp.T_world_tcp, result.grasp.opening_m, spec)
    problem = unsafe
    if not problem and not closure.mu_needed <= MU_MAX:
        problem = f"force closure needs mu {closure.mu_needed:.2f} > {MU_MAX} ({closure.reason})"
    xoz = tuple(float(g.xoz_diff_m) for g in result.ranked_grasps)
    return Outcome(case.name, not problem, views, closure.mu_needed, problem, unsafe, xoz)
