"""The default planner, ``multi_approach``: the paper's steps C-G over a family of approaches, ranked.

Steps A-C are the paper's (``_Planner.segment``). Then, for each approach frame of
:mod:`zgrasp.services.planner.approaches` (the paper's frame of eq. (1) first), the same segmented cloud,
with the modelled hidden back (:mod:`zgrasp.services.planner.hidden_back`), is re-projected onto that
frame's XOY (an approach with a slab: only the object's part within it of the nearest point along
its Z, :meth:`MultiApproachPlanner.near_part`) and run through the paper's own step functions:
concave hull (D), graspable zone (E),
force balance on XOY (F) and XOZ (G), then the TCP pose with the deepest collision-free depth
(table-aware: the depth slides back along the approach until the fingertips clear the table with
``table_clearance_m``; higher rectangles slide the grasp up the object). Every sound grasp
(balanced, collision-free, friction needed <= ``max_friction_mu``, closing line near the centre of
mass) is scored (:mod:`zgrasp.services.planner.antipodal`) and the top ``top_k`` distinct ones are returned,
best first by score (in the paper's own frame with the paper's steps exactly: its hull, G, obstacle
set and depths); each rejected candidate with why.
The friction a grasp needs is the larger of two estimates: the cloud's surface normals at step G's
boundary points within the pads' length along the approach (:func:`within_pads_length`; weighted by
``friction_normals_weight``: near a silhouette seen at a grazing angle
they turn toward the camera, and alone they would refuse most grasps of a bottle from the side), and
the pads closed onto the concave hull of the observed points alone on the approach's XOY
(:func:`zgrasp.services.planner.antipodal.contour_friction`: the corner a pad rests on, which step
F's fitted side lines average away). To it is added, weighted by ``friction_patch_weight``, the tilt
of the modelled surface (seen voxels and hidden back) under each pad
(:func:`zgrasp.services.planner.antipodal.patch_friction`): the XOY estimates do not see a surface that
slopes along the approach, a dome or a bottle's shoulder, which the pads squeeze out of their grip.
Off the paper's frame the pad on the far side from the camera then takes the opening's slack
(``far_pad_slack_share``, :func:`zgrasp.services.planner.grasp_pose.opened_toward_far_side`): the far
side is the modelled one, and from a low view it ends beyond the model.
A sound grasp whose closing axis leaves the table plane by more than ``max_level_closing_tilt_rad``
is tilted: flat pads squeezing a wall a few degrees off its normal rest on it at opposite ends. Tilted
grasps are ranked after every level one and do not count toward ``enough_sound_grasps``, so the scan
goes on looking for level ones; they are answered when no level grasp is found.
A grasp whose open hand reaches where the view cut the object off (beyond the image's border, or
nearer than the sensor's minimum range: :mod:`zgrasp.services.planner.field_of_view`) is refused,
and the first next view then looks again from farther back.
Approaches stop once ``enough_sound_grasps`` are found. Only when no approach gives a sound grasp
does the plan ask for another view, with ranked candidate views (:mod:`zgrasp.services.planner.views`);
on the last view the grasps refused only for their friction are returned instead, least first.
Pure numpy: no I/O.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from zgrasp.services.planner.acquire import (
    Acquisition,
    acquire,
    depth_noise_sigma,
    with_small_object_picked,
    with_stacked_clusters_merged,
)
from zgrasp.services.planner.antipodal import (
    HandTurns,
    NormalField,
    grasp_friction,
    hand_turns,
    patch_friction,
    score,
    score_parts,
)
from zgrasp.services.planner.approaches import PAPER_APPROACH, Approach, approach_family
from zgrasp.services.planner.arrays import median
from zgrasp.services.planner.balance import (
    XozBalance,
    force_balance_xoy,
    force_balance_xoz,
    lines_per_rectangle,
    rank_rectangles,
)
from zgrasp.services.planner.collision import (
    box_grid,
    gripper_boxes,
    hand_reach_m,
    near_points,
    occlusion_shadow,
    points_between_pads,
)
from zgrasp.services.planner.contour import Contour, concave_hull, turned_contour
from zgrasp.services.planner.field_of_view import largest_unseen_table_hole, organised_from_rays, pinhole
from zgrasp.services.planner.frames import to_world
from zgrasp.services.planner.grasp_pose import GraspGeometry, depth_candidates, opened_toward_far_side
from zgrasp.services.planner.hidden_back import (
    SymmetryBounds,
    centre_of_mass_estimate,
    hidden_back,
    horizontal_view_direction,
    lost_tip,
    symmetry_bounds,
    symmetry_bounds_hold,
    trimmed_top,
    unseen_support,
)
from zgrasp.services.planner.next_view import NextView
from zgrasp.services.planner.params import PlannerParams
from zgrasp.services.planner.pipeline import (
    Candidate,
    Grasp,
    PlanResult,
    SortedObstacles,
    _Planner,
    collision_free_grasp,
    y_sorted,
)
from zgrasp.services.planner.shadow import ShadowImage, in_object_shadow, shadow_image
from zgrasp.services.planner.view_cuts import view_cuts
from zgrasp.services.planner.views import backed_off_view, closer_view, ranked_next_views
from zgrasp.services.planner.zone import Zone, graspable_zone


def shared_xoz(xoz: XozBalance) -> XozBalance:
    """Step G on the depths both sides show: each side's boundary points restricted to the Z range
    the other side also covers, then the paper's median Z1, Z2. Off the line of sight a side is
    often seen only near its top (the rest hidden), so its median alone would compare different
    heights; a side with no observed point takes the seen side's Z (the hidden-back symmetry)."""
    left, right = xoz.left_points, xoz.right_points
    if len(left) == 0 or len(right) == 0:
        z = xoz.z1 if len(left) else xoz.z2
        return XozBalance(left, right, z, z)
    lo = max(left[:, 2].min(), right[:, 2].min())
    hi = min(left[:, 2].max(), right[:, 2].max())
    left, right = (s[(s[:, 2] >= lo) & (s[:, 2] <= hi)] for s in (left, right))
    if len(left) == 0 or len(right) == 0:
        return XozBalance(xoz.left_points, xoz.right_points, np.nan, np.nan)
    return XozBalance(left, right, median(left[:, 2]), median(right[:, 2]))


def sliding_depths(xoz: XozBalance, params: PlannerParams) -> np.ndarray:
    """TCP depths (object Z, m), deepest first: from the paper's deepest for the contact line up to
    the shallowest that keeps both sides' tops ``pad_contact_margin_m`` inside the pads; the
    collision check then takes the deepest whose fingertips clear the table (the grasp slides
    back along the approach and up the object instead of being discarded)."""
    deepest = depth_candidates(xoz.contact_z, params)[0]
    tops = [float(s[:, 2].min()) for s in (xoz.left_points, xoz.right_points) if len(s)]
    top = max(tops) if tops else xoz.contact_z
    shallowest = top - 0.5 * params.gripper.pad_length_m + params.pad_contact_margin_m
    if deepest <= shallowest:
        return np.array([deepest])
    return np.linspace(deepest, shallowest, 2 * params.depth_samples)


def rectangle_width_m(zone: Zone, params: PlannerParams) -> float:
    """Step F's rectangle width (m) off the paper's frame: the hand's (``hand_width_m``), or for an
    object narrower along Y than that but at least ``narrow_object_min_width_m`` wide, the span of
    all its scan lines: one rectangle over every line, its side lines fitted to all of them (the
    pads overhang the object at both ends). The paper's rectangle spans ``w_hand`` of graspable
    lines, so such an object, a die or a pen seen along its length, has none."""
    lines, step = len(zone.y), params.scan_step_m
    if lines_per_rectangle(params.narrow_object_min_width_m, step) <= lines \
            < lines_per_rectangle(float(params.hand_width_m), step):
        return (lines - 1 + 1e-6) * step
    return float(params.hand_width_m)


def within_pads_length(points_world: np.ndarray, T_world_tcp: np.ndarray, params: PlannerParams) -> np.ndarray:
    """The points (world, m) within the pads' length along the approach of the grasp at
    ``T_world_tcp`` (the pads are centred on the TCP): only those can be the pads' contacts."""
    if not params.contact_within_pad_length:
        return points_world
    along = (points_world - T_world_tcp[:3, 3]) @ T_world_tcp[:3, 2]
    return points_world[np.abs(along) <= 0.5 * params.gripper.pad_length_m]


def horizontal_offset(point: np.ndarray, origin: np.ndarray, direction: np.ndarray, up: np.ndarray) -> float:
    """Distance (m), in the table plane (normal ``up``), from ``point`` to the line through ``origin``
    along ``direction``, both projected on the table (to a point when ``direction`` is vertical).
    A grasp whose closing line passes far from the centre of mass across the table lets the object
    turn in the hand (a mug by its handle)."""
    flat = lambda v: v - (v @ up) * up  # noqa: E731
    d, axis = flat(point - origin), flat(direction)
    norm = float(np.linalg.norm(axis))
    if norm < 1e-6:
        return float(np.linalg.norm(d))
    axis /= norm
    return float(np.linalg.norm(d - (d @ axis) * axis))


def distinct(grasp: Grasp, kept: list[Grasp], params: PlannerParams) -> bool:
    """A grasp is distinct from the kept ones when its TCP is far enough from each, or its closing
    axis or approach differs enough."""
    cos = np.cos(params.grasp_min_separation_rad)
    for other in kept:
        near = np.linalg.norm(grasp.T_world_tcp[:3, 3] - other.T_world_tcp[:3, 3]) < params.grasp_min_separation_m
        same_axis = abs(grasp.T_world_tcp[:3, 1] @ other.T_world_tcp[:3, 1]) >= cos
        same_approach = grasp.T_world_tcp[:3, 2] @ other.T_world_tcp[:3, 2] >= cos
        if near and same_axis and same_approach:
            return False
    return True


def ranking_key(grasp: Grasp) -> float:
    """Order of the ranked list: by score, highest first, whichever approach found the grasp (the
    paper's own frame keeps its steps, obstacle set and depths, not its order: on the procedural
    train split its order, least delta first, put a grasp the score ranks lower first 5 times in 120)."""
    return -grasp.score


def turned_from_twin(approach: Approach, contour: Contour, into: Approach) -> Contour | None:
    """``contour`` (drawn in ``approach``'s XOY) seen in ``into``'s XOY when the two share their Z
    and their slab (twins turned about Z: only the axes differ), else None."""
    frame, other = approach.frame, into.frame
    if approach.slab_m != into.slab_m or frame.rotation[:, 2] @ other.rotation[:, 2] <= 1.0 - 1e-12:
        return None
    return turned_contour(contour, other.rotation[:, :2].T @ frame.rotation[:, :2])   # old xy -> new xy


def turned_from_any_twin(drawn, into: Approach) -> Contour | None:
    """The first of ``drawn`` ((approach, contour) pairs, in the order made) that has a twin of
    ``into`` (:func:`turned_from_twin`), its contour turned into ``into``'s XOY; None if none has."""
    turned = (turned_from_twin(approach, contour, into) for approach, contour in drawn)
    return next((c for c in turned if c is not None), None)


def top_grasps(sound: list[Grasp], params: PlannerParams, count: int) -> list[Grasp]:
    """The ``count`` best distinct sound grasps, in :func:`ranking_key` order (ties: the order found)."""
    kept: list[Grasp] = []
    if count <= 0:
        return kept
    for g in sorted(sound, key=ranking_key):
        if distinct(g, kept, params):
            kept.append(g)
        if len(kept) == count:
            break
    return kept


class MultiApproachPlanner(_Planner):
    """One run of the multi-approach planner (module docstring)."""

    def acquire(self) -> Acquisition:
        """Step A, a small object picked when no cluster reaches the threshold, and the pieces
        stacked on or under the object merged into it."""
        return with_stacked_clusters_merged(with_small_object_picked(acquire(self.points, self.T, self.params),
                                                                     self.params), self.params)

    def least_object_voxels(self) -> int:
        """The fewest voxels step A takes as an object: the small object's, when there is one."""
        p = self.params
        return p.cluster_min_points if p.small_object_min_points is None else min(p.cluster_min_points,
                                                                                  p.small_object_min_points)

    def run(self) -> PlanResult:
        failed = self.segment()
        if failed is not None:
            return self.nothing_within_range(failed)
        p, t = self.params, self.trace
        with self.clock("hidden_back"):
            sources = t.object_world[::max(1, len(t.object_world) // p.hidden_back_max_points)]
            self.back = hidden_back(sources, self.T[:3, 3], t.table_world, p.hidden_back_depth_m,
                                    p.hidden_back_samples, p.hidden_back_margin_share, p.hidden_back_footprint_margin_m,
                                    p.hidden_back_turned_top_band_m, p.hidden_back_top_trim_share,
                                    p.hidden_back_top_unseen_margin_m)
            self.support = unseen_support(sources, self.T[:3, 3], t.table_world, p.hidden_back_depth_m,
                                          p.hidden_back_samples, p.hidden_back_support_gap_m,
                                          p.hidden_back_support_max_depth_m)
            self.model_points = np.concatenate([t.object_world, self.back])
            self.com = centre_of_mass_estimate(t.object_world, self.back, t.table_world.normal)
            self.away = horizontal_view_direction(self.T[:3, 3], t.object_world.mean(axis=0), t.table_world.normal)
            self.raw_world = to_world(self.raw_object_sensor(p.approach_hull_max_points), self.T)
            self.outline = np.concatenate([self.raw_world, self.back])
            self._obstacles_with_back: np.ndarray | None = None   # made when an approach off the paper's needs it
            self.paper_obstacles = self.obstacles()   # the paper's frame: the paper's own obstacle set
            self.normals = NormalField(t.object_world, p.normal_neighbours)
            self.cuts = view_cuts(self.points, t.acquisition.object_point_index, self.T, self.normals.normals_at,
                                  t.table_world.normal, p)
        self._contours: list[tuple] = []   # (approach, contour) of each hull drawn afresh off the paper's frame
        self._seen_contours: dict[str, tuple] = {}   # approach name -> (approach, hull of the observed points alone)
        self._slippery: list[tuple[float, Grasp]] = []   # (mu needed, grasp) refused only for its friction
        self._tilted: list[Grasp] = []   # sound, but the closing axis out of the table plane: ranked last
        sound: list[Grasp] = []
        self.intermediates: dict[int, tuple] = {}   # id(grasp) -> (frame, contour, zone, curve, xoz), for the log
        for approach in approach_family(t.object_world, t.frame, self.T[:3, 3], t.table_world.normal, p):
            sound += self.scan(approach, p.enough_sound_grasps - len(sound))
            if len(sound) >= p.enough_sound_grasps:
                break
        wanted = p.top_k + self.alternative
        level = top_grasps(sound, p, wanted)
        ranked = (level + top_grasps(self._tilted, p, wanted - len(level)))[self.alternative:]
        if ranked:
            return self.grasp_result(ranked, len(sound) + len(self._tilted))
        if t.view_index + 1 >= p.max_views and self._slippery:
            return self.least_slippery()
        return self.no_sound_grasp(len(sound))

    # -- shared inputs ---------------------------------------------------------------------------
    def raw_object_sensor(self, max_points: int | None = None) -> np.ndarray:
        """The object's raw points in the sensor frame (evenly strided to ``max_points``; None: all)."""
        index = self.trace.acquisition.object_point_index
        if max_points is not None:
            index = index[::max(1, len(index) // max_points)]
        return self.points.reshape(-1, 3)[index].astype(float)

    def lost_tip(self) -> np.ndarray:
        """:func:`zgrasp.services.planner.hidden_back.lost_tip` of the object's raw points near its top."""
        p = self.params
        near_top = self.raw_object_top_world(p.hidden_tip_band_m * p.hidden_tip_bands, p.hidden_tip_top_outliers)
        return lost_tip(near_top, self.trace.table_world.normal, p.hidden_tip_band_m, p.hidden_tip_bands,
                        p.hidden_tip_top_outliers, p.hidden_tip_max_width_m, p.hidden_tip_narrowing,
                        p.hidden_tip_edge_loss_m, p.hidden_tip_max_height_m, p.voxel_size_m)

    def raw_object_top_world(self, depth_m: float, outliers: int) -> np.ndarray:
        """Every raw point of the object above ``depth_m`` below its top (along the table's normal;
        :func:`zgrasp.services.planner.hidden_back.trimmed_top` of ``outliers``) in the world; the
        heights come from one product in the sensor frame."""
        raw = self.raw_object_sensor()
        if len(raw) == 0:
            return raw
        height = raw @ (self.T[:3, :3].T @ self.trace.table_world.normal)
        return to_world(raw[height >= trimmed_top(height, outliers) - depth_m], self.T)

    def obstacles_with_back(self) -> np.ndarray:
        """What the hand must not touch (world): the observed voxels near the object, the unseen
        space behind other objects (the occlusion shadow), the object's modelled back, a tip the
        sensor lost above its top and its unseen support, if any (made once)."""
        if self._obstacles_with_back is not None:
            return self._obstacles_with_back
        p, acq, t = self.params, self.trace.acquisition, self.trace
        big = acq.large_clusters(p.obstacle_min_points)[acq.cluster_labels]
        others = to_world(acq.scene_voxels[big & (acq.cluster_labels != acq.object_label)], self.T)
        extent = float(np.max(np.linalg.norm(t.object_world - t.frame.origin, axis=1)))
        reach = extent + hand_reach_m(p.gripper, p.max_opening_m, p.approach_distance_m)
        others = near_points(others, t.frame.origin, reach)
        shadow = occlusion_shadow(others, self.T[:3, 3], p.occlusion_depth_m, p.occlusion_samples)
        self._obstacles_with_back = np.concatenate([t.object_world, self.back, self.lost_tip(), self.support, others,
                                                    shadow])
        return self._obstacles_with_back

    @cached_property
    def shadow_image(self) -> ShadowImage | None:
        """:func:`zgrasp.services.planner.shadow.shadow_image` of this view (made when a grasp first
        reaches the check)."""
        p = self.params
        return shadow_image(self.points, self.trace.acquisition.object_point_index, p.hand_shadow_gap_px,
                            p.near_range_hole_grid_tolerance_px, p.near_range_hole_grid_min_share)

    def hand_in_shadow(self, T_world_tcp: np.ndarray, opening_m: float) -> bool:
        """Whether ``hand_shadow_min_samples`` or more samples of the open fingers at ``T_world_tcp`` lie in
        the object's shadow (:func:`zgrasp.services.planner.shadow.in_object_shadow`), above the table
        and where the back's symmetry bounds keep them (:attr:`shadow_bounds`)."""
        p, t = self.params, self.trace
        if p.hand_shadow_min_samples == 0 or (image := self.shadow_image) is None:
            return False
        hand_world = self.hand_samples(opening_m) @ T_world_tcp[:3, :3].T + T_world_tcp[:3, 3]
        hand_sensor = (hand_world - self.T[:3, 3]) @ self.T[:3, :3]
        tolerance = np.maximum(p.point_clearance_m, 3.0 * depth_noise_sigma(hand_sensor[:, 2], p.depth_noise_at_1m_m))
        depth = p.hidden_back_bounded_depth_m if self.bounds_hold else p.hidden_back_depth_m
        shadowed = hand_world[in_object_shadow(image, hand_sensor, tolerance, depth)]
        shadowed = shadowed[t.table_world.signed_distance(shadowed) >= 0.0]
        if self.bounds_hold and len(shadowed) >= p.hand_shadow_min_samples:
            shadowed = shadowed[self.shadow_bounds.contains(shadowed)]
        return len(shadowed) >= p.hand_shadow_min_samples

    @cached_property
    def bounds_hold(self) -> bool:
        """:func:`zgrasp.services.planner.hidden_back.symmetry_bounds_hold` for this view."""
        t = self.trace
        return symmetry_bounds_hold(t.object_world, self.T[:3, 3], t.table_world, self.params.hidden_back_top_unseen_margin_m)

    @cached_property
    def finger_grids(self) -> tuple[np.ndarray, np.ndarray]:
        """(TCP-frame samples of both fingers at no opening, ``hand_shadow_spacing_m`` apart; each
        sample's side, -1 or +1 along y)."""
        p = self.params
        grids = [box_grid(box, p.hand_shadow_spacing_m) for box in gripper_boxes(p.gripper, 0.0)[:2]]
        return np.concatenate(grids), np.repeat([-1.0, 1.0], [len(g) for g in grids])

    def hand_samples(self, opening_m: float) -> np.ndarray:
        """(N, 3) TCP-frame samples of the open fingers at ``opening_m`` (what closes around the object;
        the palm stays behind them): :attr:`finger_grids`, each moved out by half the opening."""
        grid, side = self.finger_grids
        return grid + np.outer(side * 0.5 * opening_m, [0.0, 1.0, 0.0])

    @cached_property
    def shadow_bounds(self) -> SymmetryBounds | None:
        """:func:`zgrasp.services.planner.hidden_back.symmetry_bounds` of every observed voxel, with
        ``hand_shadow_footprint_margin_m`` (made when a grasp first has fingers in the shadow; None: no
        bound holds): a top seen at a grazing angle is a few sparse returns, which the hidden back's
        strided points may leave out."""
        p, t = self.params, self.trace
        return symmetry_bounds(t.object_world, self.T[:3, 3], t.table_world, p.hidden_back_margin_share,
                               p.hand_shadow_footprint_margin_m, p.hidden_back_turned_top_band_m,
                               p.hidden_back_top_trim_share, p.hidden_back_top_unseen_margin_m)

    # -- one approach: steps D-G and the pose -------------------------------------------------
    def scan(self, approach: Approach, wanted: int) -> list[Grasp]:
        """Steps D-G in ``approach``'s frame: the sound grasps found (at most ``wanted``), rejections
        kept in the trace."""
        p, frame = self.params, approach.frame
        self._sorted_obstacles = None    # this frame's y-sorted obstacles, made when a rectangle first passes G
        with self.clock("contour"):
            contour = self.contour(approach)
        with self.clock("graspable_zone"):
            zone = graspable_zone(contour.segments, p.scan_step_m, p.max_graspable_width_m)
        with self.clock("force_balance_xoy"):
            width = float(p.hand_width_m) if approach.name == PAPER_APPROACH else rectangle_width_m(zone, p)
            curve = force_balance_xoy(zone, width, p.scan_step_m)
            tries = p.max_grasp_candidates if approach.name == PAPER_APPROACH else p.approach_max_candidates
            ranking = rank_rectangles(curve, p.xoy_angle_tie_rad, tries)
        if len(curve) == 0:
            why = "E: no graspable zone" if not zone.graspable.any() else "F: zone narrower than the hand width"
            self.trace.candidates.append(Candidate(-1, np.nan, np.nan, why, approach=approach.name))
            return []
        observed = frame.to_object(self.near_part(approach, self.trace.object_world))
        found, tried_y = [], []
        for i in (int(i) for i in ranking):
            y_c = float(curve.y_centre[i])
            if any(abs(y_c - y) < p.candidate_min_spacing_m for y in tried_y):
                continue
            tried_y.append(y_c)
            grasp = self.try_rectangle(approach, observed, contour, curve, zone, i)
            if grasp is not None:
                found.append(grasp)
                if len(found) >= wanted:
                    break
        return found

    def contour(self, approach: Approach) -> Contour:
        """Step D on ``approach``'s XOY; an approach off the paper's frame with the same Z and slab as
        one made already (its ``_across`` twin, the XOY axes turned 90 degrees, or a turn of a
        straight-down approach) reuses that one's hull, turned."""
        if approach.name == PAPER_APPROACH:
            return self.drawn_contour(approach)
        contour = turned_from_any_twin(self._contours, approach)
        if contour is None:
            contour = self.drawn_contour(approach)
            self._contours.append((approach, contour))
        return contour

    def drawn_contour(self, approach: Approach) -> Contour:
        """Step D's concave hull drawn afresh on ``approach``'s XOY."""
        p = self.params
        return concave_hull(self.outline_xoy(approach), p.hull_cell_m, p.hull_alpha_m, p.hull_band_cells)

    def seen_contour(self, approach: Approach, contour: Contour) -> Contour:
        """The concave hull of the observed points alone on ``approach``'s XOY (the paper's frame: its
        own contour), made once per approach (its ``_across`` twin turns it): the surface the pads
        can be known to touch."""
        if approach.name == PAPER_APPROACH:
            return contour
        if approach.name not in self._seen_contours:
            self._seen_contours[approach.name] = (approach, self.twin_seen_contour(approach)
                                                  or self.hull_of_seen(approach))
        return self._seen_contours[approach.name][1]

    def hull_of_seen(self, approach: Approach) -> Contour:
        p = self.params
        seen = approach.frame.to_object(self.near_part(approach, self.raw_world))[:, :2]
        return concave_hull(seen, p.hull_cell_m, p.hull_alpha_m, p.hull_band_cells)

    def twin_seen_contour(self, approach: Approach) -> Contour | None:
        """The seen hull of an approach with the same Z, made already, turned into ``approach``'s XOY."""
        return turned_from_any_twin(self._seen_contours.values(), approach)

    def sorted_obstacles(self, approach: Approach) -> SortedObstacles:
        """What the hand must not touch in ``approach`` (the paper's own set in its frame), sorted by
        the frame's y (:func:`zgrasp.services.planner.pipeline.y_sorted`), once per frame."""
        if self._sorted_obstacles is None:
            paper = approach.name == PAPER_APPROACH
            self._sorted_obstacles = y_sorted(self.paper_obstacles if paper else self.obstacles_with_back(),
                                              approach.frame)
        return self._sorted_obstacles

    def near_part(self, approach: Approach, points_world: np.ndarray) -> np.ndarray:
        """``points_world`` within ``approach.slab_m`` along its Z of the observed object's nearest
        point (all of them when the approach has no slab)."""
        if approach.slab_m <= 0:
            return points_world
        z = lambda w: (w - approach.frame.origin) @ approach.frame.rotation[:, 2]  # noqa: E731
        return points_world[z(points_world) <= z(self.trace.object_world).min() + approach.slab_m]

    def outline_xoy(self, approach: Approach) -> np.ndarray:
        """Step D's input on ``approach``'s XOY: in the paper's own frame exactly the paper's (the
        object's raw points; the hidden back lies behind them along Z), else the raw points and the
        modelled hidden back."""
        if approach.name == PAPER_APPROACH:
            return self.raw_object_xoy()
        return approach.frame.to_object(self.near_part(approach, self.outline))[:, :2]

    def try_rectangle(self, approach: Approach, observed: np.ndarray, contour, curve, zone, i: int,
) -> Grasp | None:
        """Steps G, pose, antipodality and score of rectangle ``i``; None (and why, in the trace) if unsound."""
        p, frame = self.params, approach.frame
        delta = float(curve.delta[i])
        if approach.name != PAPER_APPROACH and delta > p.approach_max_xoy_angle_rad:   # F's veto first: cheap
            self.trace.candidates.append(Candidate(
                i, delta, np.nan, f"F: delta {delta:.3f} rad > {p.approach_max_xoy_angle_rad:.3f} rad off the "
                "paper's frame", approach=approach.name))
            return None
        with self.clock("force_balance_xoz"):
            xoz = force_balance_xoz(observed, curve, i, p.scan_step_m, p.xoz_boundary_band_m)
            if approach.name != PAPER_APPROACH:      # the paper's own G in its own frame
                xoz = shared_xoz(xoz)
        reject = lambda why, depth=None: self.trace.candidates.append(  # noqa: E731
            Candidate(i, delta, xoz.diff, why, depth, approach=approach.name))
        if not xoz.diff < p.xoz_diff_max_m:
            return reject("G: |Z1-Z2| too large")
        with self.clock("grasp_pose"):
            found = self.collision_free(approach, (curve, zone, i), xoz)
        if isinstance(found, str):
            return reject(f"collision: {found}")
        support = points_between_pads(self.outline, found.T_world_tcp, p.gripper, found.opening_m)
        if support < p.min_points_between_pads:
            return reject(f"nothing to close on: {support} object points between the pads", found.depth_z_m)
        with self.clock("antipodality"):
            turns = self.hand_turns(approach, contour, found)
            mu, how = self.friction_needed(approach, found, xoz, delta, turns.unturned_mu)
            turned = self.turned_for_friction(approach, (curve, zone, i), found, xoz, delta, mu, turns)
            if turned is not None:
                found, mu, how = turned
            closing = found.T_world_tcp[:3, 1]
        found = self.far_pad_opened(approach, (curve, zone, i), found, xoz)
        if self.cuts.fingers_beyond_border(found.T_world_tcp, found.opening_m, p):
            return reject("view: an open finger beyond the image's border, where the object runs on unseen",
                          found.depth_z_m)
        if self.cuts.hand_nearer_than_range(found.T_world_tcp, found.opening_m, p):
            return reject("view: the open hand nearer than the sensor's minimum range next to where the object "
                          "reaches it, where the object may run on unseen", found.depth_z_m)
        with self.clock("hidden_back"):     # the hidden back, checked pixel by pixel
            in_shadow = self.hand_in_shadow(found.T_world_tcp, found.opening_m)
        if in_shadow:
            return reject("collision: the open hand reaches into the object's shadow (the hidden back, pixel by "
                          "pixel)", found.depth_z_m)
        limit = p.paper_frame_max_friction_mu if approach.name == PAPER_APPROACH else p.max_friction_mu
        com = horizontal_offset(self.com, found.T_world_tcp[:3, 3], closing, self.trace.table_world.normal)
        found.approach = approach.name
        closing_tilt = float(np.arcsin(min(1.0, abs(closing @ self.trace.table_world.normal))))
        found.score_parts = score_parts(delta, xoz.diff, mu, found.collision.table_gap_m, com,
                                        approach.tilt_from_view_rad, closing_tilt, p)
        found.score = score(found.score_parts)
        self.intermediates[id(found)] = (frame, contour, zone, curve, xoz)
        if mu > limit:
            if com <= p.max_com_offset_m:
                self._slippery.append((mu, found))
            return reject(f"friction: mu {mu:.2f} needed > {limit:.2f} ({how})", found.depth_z_m)
        if com > p.max_com_offset_m:
            return reject(f"centre of mass: {com * 1000:.0f} mm from the closing line across the table "
                          f"> {p.max_com_offset_m * 1000:.0f} mm", found.depth_z_m)
        if closing_tilt > p.max_level_closing_tilt_rad:
            self._tilted.append(found)
            return reject(f"tilted: the closing axis {np.degrees(closing_tilt):.1f} deg out of the table plane > "
                          f"{np.degrees(p.max_level_closing_tilt_rad):.1f} deg (ranked after the level grasps)",
                          found.depth_z_m)
        self.trace.candidates.append(Candidate(i, delta, xoz.diff, "sound", found.depth_z_m, approach=approach.name))
        return found

    def collision_free(self, approach: Approach, rectangle: tuple, xoz: XozBalance,
                       geometry: GraspGeometry | None = None) -> Grasp | str:
        """:func:`collision_free_grasp` of step F's ``rectangle`` (curve, zone, index) in ``approach``
        (``geometry``: the hand's own, else the rectangle's), with the depths sliding up the object
        except in the paper's frame (the paper's depths there)."""
        depths = None if approach.name == PAPER_APPROACH else sliding_depths(xoz, self.params)
        return collision_free_grasp(approach.frame, *rectangle, xoz, self.sorted_obstacles(approach),
                                    self.trace.table_world, self.params, depths, geometry)

    def hand_turns(self, approach: Approach, contour: Contour, grasp: Grasp) -> HandTurns:
        """The pads of ``grasp`` closed onto the seen hull, the hand not turned and turned about its
        approach (:func:`zgrasp.services.planner.antipodal.hand_turns`)."""
        g = grasp.geometry
        return hand_turns(self.seen_contour(approach, contour).segments, g.centre_xy, g.closing_xy, grasp.opening_m,
                          self.params)

    def friction_needed(self, approach: Approach, grasp: Grasp, xoz: XozBalance, delta: float, mu_seen: float
                        ) -> tuple[float, str]:
        """(mu, how): the larger of the cloud normals' estimate, weighted by ``friction_normals_weight``,
        and ``mu_seen``, the pads' on the seen hull; plus the pads' patch on the modelled object
        (:func:`zgrasp.services.planner.antipodal.patch_friction`), weighted by ``friction_patch_weight``."""
        frame, p = approach.frame, self.params
        mu, how = 0.0, ""
        if p.friction_normals_weight > 0:
            sides = [within_pads_length(frame.to_world(s), grasp.T_world_tcp, p) for s in (xoz.left_points, xoz.right_points)]
            mu, how = grasp_friction(self.normals, *sides, grasp.T_world_tcp[:3, 1], delta, p)
            mu *= p.friction_normals_weight
        mu, how = (mu_seen, "the pads' contacts on the contour of the seen points") if mu_seen > mu else (mu, how)
        patch = 0.0 if p.friction_patch_weight == 0 else \
            p.friction_patch_weight * patch_friction(self.model_points, grasp.T_world_tcp, grasp.opening_m, p)
        return (mu + patch, f"{how}, plus {patch:.2f} for the slope under the pads") if patch > 0 else (mu, how)

    def far_pad_opened(self, approach: Approach, rectangle: tuple, grasp: Grasp, xoz: XozBalance) -> Grasp:
        """``grasp`` with its far pad opened wider (:func:`zgrasp.services.planner.grasp_pose.opened_toward_far_side`),
        collision-checked again; ``grasp`` itself in the paper's frame, looking straight down, with
        no slack, or when the wider hand collides. ``rectangle``: (curve, zone, index) of step F."""
        p, g = self.params, grasp.geometry
        if approach.name == PAPER_APPROACH or self.away is None:
            return grasp
        along = float((approach.frame.rotation[:, :2] @ g.closing_xy) @ self.away)
        wider = opened_toward_far_side(g, along, p.max_opening_m, p.far_pad_slack_share)
        if wider is None:
            return grasp
        found = self.collision_free(approach, rectangle, xoz, wider)
        return grasp if isinstance(found, str) else found

    def turned_for_friction(self, approach: Approach, rectangle: tuple, grasp: Grasp, xoz: XozBalance,
                            delta: float, mu: float, turns: HandTurns) -> tuple[Grasp, float, str] | None:
        """The grasp turned about its approach so the pads need less friction on the seen hull (the
        least of ``turns``), collision-checked again and its friction found again; None when no turn
        gains ``contact_yaw_min_gain`` or the turned hand collides. ``rectangle``: (curve, zone,
        index) of step F's rectangle the grasp came from."""
        p, g = self.params, grasp.geometry
        if mu < p.contact_yaw_min_gain or not p.contact_yaw_offsets_rad:   # no turn can gain that much
            return None
        closing, opening, mu_turned = turns.least()
        if not mu_turned < mu - p.contact_yaw_min_gain:
            return None
        turned = self.collision_free(approach, rectangle, xoz,
                                     GraspGeometry(g.centre_xy, closing, g.width_m, g.max_span_m, opening))
        if isinstance(turned, str):
            return None
        mu_after, how = self.friction_needed(approach, turned, xoz, delta, mu_turned)
        return (turned, mu_after, f"{how}, turned about the approach") if mu_after < mu else None

    # -- answers ------------------------------------------------------------------------------
    def grasp_result(self, ranked: list[Grasp], n_sound: int) -> PlanResult:
        """The plan: the ranked grasps, the best one's intermediates in the trace for the log."""
        t, best = self.trace, ranked[0]
        t.frame, t.contour, t.zone, t.curve, t.xoz = self.intermediates[id(best)]
        t.best_rectangle = best.rectangle
        t.object_points = t.frame.to_object(t.object_world)
        t.contour_points = t.frame.to_object(self.outline)[:, :2]
        reason = (f"{len(ranked)} ranked grasps of {n_sound} sound; best from {best.approach}: score "
                  f"{best.score:.3f}, delta = {best.xoy_angle_rad:.4g} rad, |Z1-Z2| = {best.xoz_diff_m * 1000:.2f} mm, "
                  f"width {best.width_m * 1000:.1f} mm")
        result = self.result("grasp", reason, grasp=best)
        result.grasps = ranked
        return result

    def least_slippery(self) -> PlanResult:
        """The last view and no sound grasp: the grasps refused only for the friction they need,
        least first (one that may slip beats none at all), and the plan's reason says so."""
        kept: list[Grasp] = []
        for mu, g in sorted(self._slippery, key=lambda entry: entry[0]):
            if distinct(g, kept, self.params):
                kept.append(g)
            if len(kept) == self.params.top_k:
                break
        result = self.grasp_result(kept, 0)
        least = min(mu for mu, _ in self._slippery)
        result.reason = f"last view, no sound grasp: the least friction needed is mu {least:.2f}; {result.reason}"
        return result

    def nothing_within_range(self, failed: PlanResult) -> PlanResult:
        """Step A found the table and no object on it (``failed``): when a hole where the table should
        be seen returns nothing (:func:`zgrasp.services.planner.field_of_view.largest_unseen_table_hole`:
        something nearer than the sensor's minimum range), the same view ``near_range_back_off_m``
        farther back, or on the last view no grasp saying so; otherwise the view moved closer
        (:meth:`look_closer`)."""
        p, acq = self.params, self.trace.acquisition
        if acq.table_sensor is None or acq.object_label >= 0:
            return failed
        if p.near_range_hole_min_share <= 0 or p.near_range_back_off_m <= 0:
            return self.look_closer(failed)
        image = self.image()
        if image is None:
            return self.look_closer(failed)
        hole, expected = largest_unseen_table_hole(*image, acq.table_sensor, p.sensor_min_range_m, p.sensor_max_range_m,
                                                   p.near_range_hole_min_incidence_cos, p.table_inlier_threshold_m)
        if hole == 0 or hole < p.near_range_hole_min_share * expected:
            return self.look_closer(failed)
        why = (f"{failed.reason}, but {hole} pixels where the table should be seen return nothing: something is "
               f"nearer than the sensor's minimum range ({p.sensor_min_range_m:.2f} m)")
        if self.trace.view_index + 1 >= p.max_views:
            return self.result("no_grasp", f"{why} (view {self.trace.view_index + 1} of {p.max_views})", failed="A")
        return self.one_view_after_step_a(backed_off_view(self.T, acq.table_sensor, p.near_range_back_off_m, why))

    def look_closer(self, failed: PlanResult) -> PlanResult:
        """Step A found the table and nothing on it from afar: the same view moved in along its optical
        axis to ``closer_view_distance_m`` from the table (:func:`zgrasp.services.planner.views.
        closer_view`; the table's noise band, 3 sigma of the depth noise, is 16 mm deep at 0.95 m and
        4.5 mm at 0.5 m, and a small object lower than it is not seen); ``failed`` itself on the last
        view, or when the view is that close already."""
        p, t = self.params, self.trace
        if p.closer_view_distance_m <= 0 or t.view_index + 1 >= p.max_views:
            return failed
        view = closer_view(self.T, t.acquisition.table_sensor, p.closer_view_distance_m,
                           f"{failed.reason} from this far")
        return failed if view is None else self.one_view_after_step_a(view)

    def one_view_after_step_a(self, view: NextView) -> PlanResult:
        """The plan asking for ``view`` alone, step A having found no object in this one."""
        self.trace.next_view = view
        result = self.result("next_view", view.reason, view=view, failed="A")
        result.next_views = [view]
        return result

    def image(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The cloud as an image and its :func:`pinhole` camera: an organised cloud as it is, an
        unorganised one put back on its sensor's grid (:func:`organised_from_rays`; None when its rays
        keep none)."""
        if self.points.ndim == 3:
            return self.points, pinhole(self.points)
        p = self.params
        return organised_from_rays(self.points.reshape(-1, 3), p.near_range_hole_max_pixels,
                                   p.near_range_hole_grid_tolerance_px, p.near_range_hole_grid_min_share)

    def no_sound_grasp(self, n_sound: int) -> PlanResult:
        """No sound grasp from any approach: ranked next views, or no grasp on the last view."""
        p, t = self.params, self.trace
        counts: dict[str, int] = {}
        for c in t.candidates:
            key = c.outcome.split(":")[0]
            counts[key] = counts.get(key, 0) + 1
        summary = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
        step = max(counts, key=counts.get) if counts else "E"
        why = (f"{step}: no sound grasp from any approach ({summary})" if not self.alternative else
               f"alternative: no grasp left after the {self.alternative} the caller could not execute "
               f"({n_sound} sound)")
        if self.alternative:
            step = "alternative"
        if t.view_index + 1 >= p.max_views:
            return self.result("no_grasp", f"{why} (view {t.view_index + 1} of {p.max_views})", failed=step)
        with self.clock("next_view"):
            views = ranked_next_views(t.object_points, t.frame, self.T, t.table_world, p, why,
                                      self.cuts.recentre_back_off_m(p))
        if not views:
            return self.result("no_grasp", f"H: no next view above the table (after {why})", failed="H")
        t.next_view = views[0]
        result = self.result("next_view", views[0].reason, view=views[0], failed=step)
        result.next_views = views
        return result


def plan_multi_approach(points: np.ndarray, T_world_sensor: np.ndarray, params: PlannerParams | None = None,
                        view_index: int = 0, alternative: int = 0) -> PlanResult:
    """Plan ranked grasps from one cloud (module docstring); same inputs and result as
    :func:`zgrasp.services.planner.pipeline.plan`, with ``result.grasps`` (best first, ``top_k``) or
    ``result.next_views`` (best first). ``alternative`` = k drops the first k ranked grasps."""
    return MultiApproachPlanner(points, T_world_sensor, params or PlannerParams(), view_index, alternative).run()
