"""The paper's algorithm end to end: ``plan(points, T_world_sensor, params) -> PlanResult``.

Steps A-H run in order, each timed; every intermediate is kept (by reference, not copied) in a
:class:`PlanTrace` for the service and the Rerun log. The result is a grasp, a next view (steps
D-G found nothing on the first view, step H says where to look), or no grasp with the step that
failed. Pure numpy: no I/O here.
"""

from __future__ import annotations

import time
from collections import defaultdict
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Iterator

import numpy as np

from zgrasp.common.geometry import invert_transform
from zgrasp.services.planner.acquire import Acquisition, acquire, grid_keys
from zgrasp.services.planner.balance import (
    SearchCurve,
    XozBalance,
    force_balance_xoy,
    force_balance_xoz,
    rank_rectangles,
)
from zgrasp.services.planner.collision import (
    CollisionReport,
    hand_collisions,
    hand_half_extents_m,
    hand_reach_m,
    near_points,
    occlusion_shadow,
)
from zgrasp.services.planner.contour import Contour, concave_hull, project_xoy
from zgrasp.services.planner.frames import ObjectFrame, object_frame, to_world
from zgrasp.services.planner.grasp_pose import GraspGeometry, depth_candidates, grasp_geometry, tcp_pose
from zgrasp.services.planner.next_view import NextView, plan_next_view
from zgrasp.services.planner.params import PlannerParams
from zgrasp.services.planner.plane import Plane
from zgrasp.services.planner.zone import Zone, graspable_zone

STEPS = ("acquire", "world_transform", "object_frame", "hidden_back", "contour", "graspable_zone",
         "force_balance_xoy", "force_balance_xoz", "grasp_pose", "antipodality", "next_view", "obstacles")


class Stopwatch:
    """Wall time per named step (ms), accumulated over repeated entries."""

    def __init__(self) -> None:
        self.ms: dict[str, float] = defaultdict(float)
        self._start = time.perf_counter()

    @contextmanager
    def __call__(self, step: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.ms[step] += (time.perf_counter() - t0) * 1e3

    def report(self) -> dict[str, float]:
        """Per-step times and the total since construction (ms)."""
        out = {step: round(self.ms[step], 4) for step in STEPS if step in self.ms}
        out["total"] = round((time.perf_counter() - self._start) * 1e3, 4)
        return out


@dataclass
class Candidate:
    """One rectangle tried as the grasp: its balance and what stopped it (or "chosen")."""

    rectangle: int
    delta_rad: float
    xoz_diff_m: float
    outcome: str
    depth_z_m: float | None = None
    approach: str = "line_of_sight"


@dataclass
class Grasp:
    """The chosen grasp (docs/DESIGN.md TCP frame) and the paper's two balance values."""

    T_world_tcp: np.ndarray
    width_m: float
    opening_m: float
    xoy_angle_rad: float
    xoz_diff_m: float
    rectangle: int
    geometry: GraspGeometry
    collision: CollisionReport
    depth_z_m: float           # TCP depth along the object's Z (m)
    approach: str = "line_of_sight"                      # which approach frame found it
    score: float = 1.0                                   # ranking score in (0, 1], higher is better
    score_parts: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The grasp's part of the JSON contract (m, rad)."""
        return {"T_world_tcp": self.T_world_tcp.tolist(), "width": self.width_m, "opening": self.opening_m,
                "xoy_angle": self.xoy_angle_rad, "xoz_diff": self.xoz_diff_m, "approach": self.approach,
                "score": self.score, "score_parts": dict(self.score_parts)}


@dataclass
class PlanTrace:
    """Every intermediate of one plan, for logging (arrays are references into the computation)."""

    T_world_sensor: np.ndarray
    view_index: int
    params: PlannerParams
    acquisition: Acquisition | None = None
    table_world: Plane | None = None
    object_world: np.ndarray | None = None       # (N, 3) object voxels, world frame
    frame: ObjectFrame | None = None
    object_points: np.ndarray | None = None      # (N, 3) object voxels, object frame
    contour_points: np.ndarray | None = None     # (P, 2) raw object points on XOY (the hull's input)
    contour: Contour | None = None
    zone: Zone | None = None
    curve: SearchCurve | None = None
    ranking: np.ndarray | None = None
    candidates: list[Candidate] = field(default_factory=list)
    best_rectangle: int | None = None
    xoz: XozBalance | None = None
    next_view: NextView | None = None

    @property
    def projection(self) -> np.ndarray | None:
        """Fig. 2(e): the object on XOY (a view of ``object_points``)."""
        return None if self.object_points is None else project_xoy(self.object_points)

    def obstacles_world(self, params: PlannerParams) -> np.ndarray:
        """What step A found standing on the table, for the arm's moves to keep clear of
        (:meth:`Acquisition.standing_voxels`: the object and the clusters of at least
        ``obstacle_min_points`` voxels within ``arm_obstacle_support_m`` of the table), one voxel per
        cube of side ``arm_obstacle_voxel_m``, evenly strided to at most ``arm_obstacle_max_points``;
        world frame (m, float32); none when step A found no table."""
        p, acq = params, self.acquisition
        if acq is None or acq.table_sensor is None or p.arm_obstacle_max_points <= 0:
            return np.zeros((0, 3), np.float32)
        world = to_world(acq.standing_voxels(p.obstacle_min_points, p.arm_obstacle_support_m), self.T_world_sensor)
        if not len(world):
            return world.astype(np.float32)
        keys, _ = grid_keys(np.floor(world / p.arm_obstacle_voxel_m), 1.0)    # cubes anchored at the world origin
        _, first = np.unique(keys, return_index=True)
        world = world[np.sort(first)]
        return world[::-(-len(world) // p.arm_obstacle_max_points) or 1].astype(np.float32)


@dataclass
class PlanResult:
    """``kind`` is "grasp", "next_view" or "no_grasp"; ``failed_step`` names the step that gave up."""

    kind: str
    reason: str
    grasp: Grasp | None
    next_view: NextView | None
    timing_ms: dict[str, float]
    trace: PlanTrace
    failed_step: str | None = None
    grasps: list[Grasp] = field(default_factory=list)         # ranked, best first (``grasp`` is the first)
    next_views: list[NextView] = field(default_factory=list)  # ranked, best first (``next_view`` is the first)
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))   # for the arm's moves

    @property
    def ranked_grasps(self) -> list[Grasp]:
        """Every grasp of this plan, best first (the paper's planner has one)."""
        return self.grasps or ([self.grasp] if self.grasp is not None else [])

    @property
    def ranked_views(self) -> list[NextView]:
        """Every candidate next view, best first."""
        return self.next_views or ([self.next_view] if self.next_view is not None else [])

    def to_dict(self) -> dict[str, Any]:
        """The docs/DESIGN.md JSON contract (absent parts are null), plus the ranked ``grasps`` and
        ``next_views`` lists."""
        grasp = None if self.grasp is None else {k: v for k, v in self.grasp.to_dict().items()
                                                 if k in ("T_world_tcp", "width", "opening", "xoy_angle", "xoz_diff")}
        view = None if self.next_view is None else {k: v for k, v in view_to_dict(self.next_view).items()
                                                    if k in ("T_world_sensor", "beta", "reason")}
        return {"kind": self.kind, "grasp": grasp, "next_view": view, "reason": self.reason,
                "timing_ms": dict(self.timing_ms), "grasps": [g.to_dict() for g in self.ranked_grasps],
                "next_views": [view_to_dict(v) for v in self.ranked_views]}


def view_to_dict(view: NextView) -> dict[str, Any]:
    """One candidate next view for the JSON contract (m, rad)."""
    return {"T_world_sensor": view.T_world_sensor.tolist(), "beta": view.beta_rad, "reason": view.reason,
            "distance": view.distance_m, "rule": view.rule}


def plane_to_world(plane: Plane, T_world_sensor: np.ndarray) -> Plane:
    """A sensor-frame plane in the world: n_w = R n_s, offset_w = offset_s - n_w . t."""
    normal = T_world_sensor[:3, :3] @ plane.normal
    return Plane(normal, float(plane.offset - normal @ T_world_sensor[:3, 3]), plane.inliers)


PASSED_OVER = "passed over: the caller asked for an alternative"


class _Planner:
    """One run of the algorithm: holds the trace and the clock so each step stays a short method."""

    def __init__(self, points: np.ndarray, T_world_sensor: np.ndarray, params: PlannerParams, view_index: int,
                 alternative: int = 0):
        self.points, self.params, self.alternative = points, params, alternative
        self.T = np.asarray(T_world_sensor, dtype=float)
        self.clock = Stopwatch()
        self.trace = PlanTrace(self.T, view_index, params)

    def result(self, kind: str, reason: str, grasp: Grasp | None = None, view: NextView | None = None,
               failed: str | None = None) -> PlanResult:
        """The plan; a grasp or a next view with the scene's obstacles for the arm's moves
        (:meth:`PlanTrace.obstacles_world`), timed as a step of its own."""
        obstacles = np.zeros((0, 3), np.float32)
        if kind != "no_grasp":
            with self.clock("obstacles"):
                obstacles = self.trace.obstacles_world(self.params)
        return PlanResult(kind, reason, grasp, view, self.clock.report(), self.trace, failed, obstacles=obstacles)

    def acquire(self) -> Acquisition:
        """Step A as the paper does it."""
        return acquire(self.points, self.T, self.params)

    def least_object_voxels(self) -> int:
        """The fewest voxels step A takes as an object."""
        return self.params.cluster_min_points

    def segment(self) -> PlanResult | None:
        """Steps A-C: the object isolated, in the world and in its own frame; the no-grasp result
        when step A finds no table or no object (else None)."""
        p, t = self.params, self.trace
        with self.clock("acquire"):
            t.acquisition = acq = self.acquire()
        if acq.table_sensor is None:
            return self.result("no_grasp", f"A: no table plane among {acq.valid_points} valid points", failed="A")
        if acq.object_label < 0:
            return self.result("no_grasp", f"A: no object of >= {self.least_object_voxels()} voxels above the table",
                               failed="A")
        with self.clock("world_transform"):
            t.object_world = to_world(acq.object_voxels, self.T)
            t.table_world = plane_to_world(acq.table_sensor, self.T)
        with self.clock("object_frame"):
            t.frame = object_frame(t.object_world, self.T, p, up=t.table_world.normal)
            t.object_points = t.frame.to_object(t.object_world)
        return None

    def run(self) -> PlanResult:
        failed = self.segment()
        if failed is not None:
            return failed
        p, t = self.params, self.trace
        with self.clock("contour"):
            t.contour_points = self.raw_object_xoy()
            t.contour = concave_hull(t.contour_points, p.hull_cell_m, p.hull_alpha_m, p.hull_band_cells)
        with self.clock("graspable_zone"):
            t.zone = graspable_zone(t.contour.segments, p.scan_step_m, p.max_graspable_width_m)
        if not t.zone.graspable.any():
            widest = np.nanmin(t.zone.width) if np.isfinite(t.zone.width).any() else np.nan
            return self.exception("E", f"E: no graspable zone (narrowest scan line {widest * 1000:.1f} mm "
                                       f"> {p.max_graspable_width_m * 1000:.1f} mm)")
        with self.clock("force_balance_xoy"):
            t.curve = force_balance_xoy(t.zone, float(p.hand_width_m), p.scan_step_m)
            t.ranking = rank_rectangles(t.curve, p.xoy_angle_tie_rad, p.max_grasp_candidates)
        if len(t.curve) == 0:
            return self.exception("F", f"F: graspable zone narrower than the hand width "
                                       f"{float(p.hand_width_m) * 1000:.0f} mm")
        grasp = self.choose_grasp()
        if grasp is not None:
            return self.result("grasp", f"grasp at rectangle {grasp.rectangle} of {len(t.curve)}: "
                                        f"delta = {grasp.xoy_angle_rad:.4g} rad, |Z1-Z2| = "
                                        f"{grasp.xoz_diff_m * 1000:.2f} mm, width {grasp.width_m * 1000:.1f} mm",
                               grasp=grasp)
        return self.exception(*self.why_no_candidate())

    def raw_object_xoy(self) -> np.ndarray:
        """Steps B-D for the object's raw points (not voxel centroids, so the contour keeps the true
        outline): sensor frame straight to XOY of the object frame, one affine map."""
        index = self.trace.acquisition.object_point_index
        index = index[::max(1, len(index) // self.params.hull_max_points)]
        T_object_sensor = invert_transform(self.trace.frame.T_world_object) @ self.T
        raw = self.points.reshape(-1, 3)[index]
        return raw @ T_object_sensor[:2, :3].T + T_object_sensor[:2, 3]  # (x, y) rows of the object frame

    def obstacles(self) -> np.ndarray:
        """Observed points near the object that the hand could touch, and the unseen space just
        behind them (world frame)."""
        p, acq, t = self.params, self.trace.acquisition, self.trace
        points = to_world(acq.obstacle_voxels(p.obstacle_min_points), self.T)
        extent = float(np.max(np.linalg.norm(t.object_world - t.frame.origin, axis=1)))
        reach = hand_reach_m(p.gripper, p.max_opening_m, p.approach_distance_m)
        points = near_points(points, t.frame.origin, extent + reach)
        shadow = occlusion_shadow(points, self.T[:3, 3], p.occlusion_depth_m, p.occlusion_samples)
        return np.concatenate([points, shadow])

    def choose_grasp(self) -> Grasp | None:
        """Steps F-G and the pose: the first ranked rectangle balanced on XOZ with a collision-free hand."""
        p, t = self.params, self.trace
        obstacles = y_sorted(self.obstacles(), t.frame)
        tried_y: list[float] = []
        passed_over = 0
        for i in t.ranking:
            i = int(i)
            y_c = float(t.curve.y_centre[i])
            if any(abs(y_c - y) < p.candidate_min_spacing_m for y in tried_y):
                continue
            tried_y.append(y_c)
            with self.clock("force_balance_xoz"):
                xoz = force_balance_xoz(t.object_points, t.curve, i, p.scan_step_m, p.xoz_boundary_band_m)
            delta = float(t.curve.delta[i])
            if not xoz.diff < p.xoz_diff_max_m:
                t.candidates.append(Candidate(i, delta, xoz.diff, "G: |Z1-Z2| too large"))
                continue
            with self.clock("grasp_pose"):
                found = self.collision_free_pose(i, xoz, obstacles)
            if isinstance(found, Grasp) and passed_over < self.alternative:
                passed_over += 1  # the caller could not execute this one: the next best is wanted
                t.candidates.append(Candidate(i, delta, xoz.diff, PASSED_OVER, found.depth_z_m))
                continue
            if isinstance(found, Grasp):
                t.candidates.append(Candidate(i, delta, xoz.diff, "chosen", found.depth_z_m))
                t.best_rectangle, t.xoz = i, xoz
                return found
            t.candidates.append(Candidate(i, delta, xoz.diff, f"collision: {found}"))
        return None

    def collision_free_pose(self, i: int, xoz: XozBalance, obstacles: SortedObstacles) -> Grasp | str:
        """The deepest collision-free TCP pose for rectangle ``i`` (:func:`collision_free_grasp`)."""
        t = self.trace
        return collision_free_grasp(t.frame, t.curve, t.zone, i, xoz, obstacles, t.table_world, self.params)

    def why_no_candidate(self) -> tuple[str, str]:
        """Step letter and reason when every ranked rectangle failed G or the collision check."""
        tried = self.trace.candidates
        failed_xoz = sum(c.outcome.startswith("G") for c in tried)
        passed = sum(c.outcome == PASSED_OVER for c in tried)
        if passed:
            return "alternative", (f"no grasp left after the {passed} the caller could not execute "
                                   f"({len(tried) - passed} other rectangles failed G or the collision check)")
        if failed_xoz == len(tried):
            best = min(c.xoz_diff_m for c in tried)
            return "G", (f"G: XOZ force balance failed on all {len(tried)} rectangles tried "
                         f"(least |Z1-Z2| {best * 1000:.1f} mm >= {self.params.xoz_diff_max_m * 1000:.1f} mm)")
        return "collision", (f"collision: no collision-free grasp among {len(tried)} rectangles "
                             f"({failed_xoz} failed XOZ; first: "
                             f"{next(c.outcome for c in tried if c.outcome.startswith('collision'))})")

    def exception(self, step: str, why: str) -> PlanResult:
        """Step H: a next view on the first view; on the last view, no grasp naming the failed step."""
        t = self.trace
        if t.view_index + 1 >= self.params.max_views:
            return self.result("no_grasp", f"{why} (view {t.view_index + 1} of {self.params.max_views})", failed=step)
        with self.clock("next_view"):
            # alternatives spent on grasps the caller could not execute do not count against views
            passed = sum(c.outcome == PASSED_OVER for c in t.candidates)
            view = plan_next_view(t.object_points, t.frame, self.T, t.table_world, self.params, why,
                                  max(0, self.alternative - passed) if passed == 0 else 0)
        if isinstance(view, str):
            return self.result("no_grasp", view, failed="H")
        t.next_view = view
        return self.result("next_view", view.reason, view=view, failed=step)


@dataclass(frozen=True)
class SortedObstacles:
    """What the hand must not touch (world, m) in ascending order of their object-frame y, and
    those y (m): the input of :func:`collision_free_grasp`, where a hand's slab along Y is then one
    slice (sorted once per frame)."""

    points: np.ndarray
    y: np.ndarray

    def within(self, y_m: float, reach_m: float) -> np.ndarray:
        """The points whose y is within ``reach_m`` of ``y_m``."""
        return self.points[np.searchsorted(self.y, y_m - reach_m, "left"):np.searchsorted(self.y, y_m + reach_m, "right")]


def y_sorted(obstacles: np.ndarray, frame: ObjectFrame) -> SortedObstacles:
    """Obstacles (world, m) sorted by their ``frame`` y (:class:`SortedObstacles`)."""
    y = frame.to_object(obstacles)[:, 1]
    order = np.argsort(y)   # not stable: only how many points fall in a box counts, not their order
    return SortedObstacles(obstacles[order], y[order])


def hand_reach_y(geometry: GraspGeometry, params: PlannerParams) -> float:
    """Half extent (m) along the object frame's Y of the open hand of ``geometry`` with its boxes
    grown by the points' clearance (as :func:`hand_collisions` grows them), turned with the closing
    direction (the approach runs along Z): no point farther from the TCP along Y is inside it."""
    half_x, half_y = (h + params.point_clearance_m for h in hand_half_extents_m(params.gripper, geometry.opening_m))
    return half_x * abs(float(geometry.closing_xy[0])) + half_y * abs(float(geometry.closing_xy[1]))


def collision_free_grasp(frame: ObjectFrame, curve: SearchCurve, zone: Zone, i: int, xoz: XozBalance,
                         obstacles: SortedObstacles, table: Plane, params: PlannerParams,
                         depths: np.ndarray | None = None, geometry: GraspGeometry | None = None) -> Grasp | str:
    """The deepest collision-free TCP pose for rectangle ``i`` of ``curve`` in ``frame``, or why
    every depth collides (the hand boxes vs the observed points and the table plane).

    ``depths`` (object Z, m, deepest first) default to :func:`depth_candidates` of the contact line;
    ``geometry`` to the rectangle's own (:func:`grasp_geometry`).
    Only obstacles whose object-frame y is within the hand's reach along Y are checked: one slice
    of the sorted obstacles (:meth:`SortedObstacles.within`)."""
    p = params
    geometry = grasp_geometry(curve, i, zone, p) if geometry is None else geometry
    obstacles = obstacles.within(geometry.centre_xy[1], hand_reach_y(geometry, p))
    depths = depth_candidates(xoz.contact_z, p) if depths is None else depths
    T_deepest = tcp_pose(frame, geometry, float(depths[0]))
    reports = hand_collisions(T_deepest, depths[0] - depths, obstacles, table, p.gripper,
                              geometry.opening_m, p.approach_distance_m, p.point_clearance_m, p.table_gap_m)
    for k, (depth, report) in enumerate(zip(depths, reports)):
        if report.free:
            T = T_deepest if k == 0 else tcp_pose(frame, geometry, float(depth), T_deepest[:3, :3])
            return Grasp(T, geometry.width_m, geometry.opening_m,
                         float(curve.delta[i]), xoz.diff, i, geometry, report, float(depth))
    return reports[-1].reason


def plan(points: np.ndarray, T_world_sensor: np.ndarray, params: PlannerParams | None = None,
         view_index: int = 0, alternative: int = 0) -> PlanResult:
    """Plan a grasp from one cloud ``points`` ((H, W, 3) or (N, 3), sensor frame, m, NaN = no return).

    ``view_index`` counts the views already used for this object (0 for the first); on the last
    allowed view (``params.max_views``) a failure gives ``no_grasp`` instead of another next view.
    ``alternative`` = k asks for the (k+1)-th answer: the arm could not execute the first k
    (grasps in ranked order, else the other next view); when no grasp is left, step H answers.
    """
    return _Planner(points, T_world_sensor, params or PlannerParams(), view_index, alternative).run()
