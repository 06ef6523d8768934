"""Antipodality of a two-finger grasp from the cloud's surface normals, and the grasp's score.

Two contacts c1, c2 with outward normals n1, n2 are in force closure under Coulomb friction mu
when the line between them lies inside both friction cones (Nguyen 1988): the angle between the
closing force and each inward normal is at most atan(mu). The normal of a contact is the median
PCA normal (``normal_neighbours`` nearest voxels) of the outermost boundary points of that side
(step G's), signed to point out of the grasp. A side the camera did not see takes the mirror of the
other side (the symmetry assumption of the hidden-back model); a grasp with no seen side is
scored from the XOY angle between its sides alone. Pure numpy (scipy's KD-tree for the neighbours).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from zgrasp.common.geometry import point_segment_distance
from zgrasp.services.planner.arrays import column_median
from zgrasp.services.planner.collision import tcp_rows
from zgrasp.services.planner.params import PlannerParams

ORDER_TOLERANCE = 1e-9   # rounding slack of a quantile's position, in order-statistic steps


class NormalField:
    """Surface normals of the object's voxels, fitted on demand at query points (world frame) and
    kept per point: a plan asks again at the same boundary points for every rectangle that shares
    them and for the hand turned about its approach."""

    def __init__(self, voxels_world: np.ndarray, neighbours: int):
        self.voxels = voxels_world
        self.k = min(neighbours, len(voxels_world))
        self.tree = cKDTree(voxels_world) if len(voxels_world) else None
        self._fitted: dict[bytes, np.ndarray] = {}   # query point's bytes -> its unit normal

    def normals_at(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) unit normals (unsigned) of the surface around each of ``points``: the least
        principal axis of its ``k`` nearest voxels (each point's own, whichever points it is asked with)."""
        if self.tree is None or len(points) == 0 or self.k < 3:
            return np.zeros((len(points), 3))
        keys = [row.tobytes() for row in np.ascontiguousarray(points, float)]
        new = [key for key in dict.fromkeys(keys) if key not in self._fitted]
        if new:
            self._fitted.update(zip(new, self.fit(np.frombuffer(b"".join(new)).reshape(-1, 3))))
        return np.array([self._fitted[key] for key in keys])

    def fit(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) least principal axes of the ``k`` nearest voxels of each of ``points``."""
        _, index = self.tree.query(points, k=self.k)
        near = self.voxels[index]                                  # (N, k, 3)
        centred = near - near.mean(axis=1, keepdims=True)
        cov = np.einsum("nki,nkj->nij", centred, centred)
        return np.linalg.eigh(cov)[1][:, :, 0]


def outermost(points_xy_closing: np.ndarray, share: float, outward_sign: float) -> np.ndarray:
    """Mask of the ``share`` of points farthest along ``outward_sign`` x the given coordinate."""
    if len(points_xy_closing) == 0:
        return np.zeros(0, bool)
    key = outward_sign * points_xy_closing
    # key >= its linearly interpolated (1 - share) quantile  <=>  key >= the order statistic just above it;
    # the tolerance keeps a position such as 0.7 * 10 = 7.000000000000001 on its order statistic
    rank = min(len(key) - 1, int(np.ceil((len(key) - 1) * (1.0 - share) - ORDER_TOLERANCE)))
    return key >= np.partition(key, rank)[rank]


def side_normal(field: NormalField, contact_world: np.ndarray, outward: np.ndarray, min_cos: float
                ) -> np.ndarray | None:
    """Median outward normal (unit, world) of one side's contact points that face the finger
    (normal within acos(``min_cos``) of ``outward``), or None when none does: near a silhouette
    the camera sees the faces turned toward it, not the one the finger will touch."""
    if len(contact_world) == 0:
        return None
    normals = field.normals_at(contact_world)
    normals *= np.where(normals @ outward < 0, -1.0, 1.0)[:, None]
    normals = normals[normals @ outward >= min_cos]
    if len(normals) == 0:
        return None
    n = column_median(normals)
    norm = float(np.linalg.norm(n))
    return n / norm if norm > 1e-9 else None


def friction_needed(n_minus: np.ndarray, n_plus: np.ndarray, closing: np.ndarray) -> float:
    """Friction coefficient the contacts need: tan of the larger angle between each finger's
    closing force (the finger at -closing pushes along +closing) and the inward normal."""
    a_minus = np.arccos(np.clip(-n_minus @ closing, -1.0, 1.0))
    a_plus = np.arccos(np.clip(n_plus @ closing, -1.0, 1.0))
    worst = float(max(a_minus, a_plus))
    return float(np.tan(worst)) if worst < 0.5 * np.pi - 1e-9 else np.inf


def grasp_friction(field: NormalField, minus_world: np.ndarray, plus_world: np.ndarray, closing: np.ndarray,
                   delta_rad: float, params: PlannerParams) -> tuple[float, str]:
    """(mu needed, how it was found) for boundary points of the side at -closing and at +closing;
    with neither side's face seen, the XOY angle between the sides: mu = tan(delta / 2)."""
    sides = []
    for pts, sign in ((minus_world, -1.0), (plus_world, 1.0)):
        contact = pts[outermost(pts @ closing, params.contact_outer_share, sign)] if len(pts) else pts
        contact = contact[::max(1, len(contact) // params.contact_max_points)]
        sides.append(side_normal(field, contact, sign * closing, params.contact_normal_min_cos))
    n_minus, n_plus = sides
    if n_minus is None and n_plus is None:
        return float(np.tan(0.5 * delta_rad)), "no contact face seen: from the XOY angle"
    if n_minus is None or n_plus is None:
        seen = n_plus if n_minus is None else n_minus
        mirror = seen - 2.0 * (seen @ closing) * closing          # the other side by symmetry
        n_minus, n_plus = (mirror, seen) if n_minus is None else (seen, mirror)
        return friction_needed(n_minus, n_plus, closing), "one side seen, other by symmetry"
    return friction_needed(n_minus, n_plus, closing), "both sides seen"


def score_parts(delta_rad: float, xoz_diff_m: float, mu: float, table_gap_m: float, com_offset_m: float,
                tilt_rad: float, closing_tilt_rad: float, params: PlannerParams) -> dict[str, float]:
    """The score's parts (each a cost, 0 is ideal) from the physical values (rad, m, mu)."""
    return {
        "xoy_delta": delta_rad / params.score_delta_scale_rad,
        "xoz_diff": xoz_diff_m / params.xoz_diff_max_m,
        "friction": mu / params.score_mu_scale,
        "table_clearance": max(0.0, 1.0 - table_gap_m / params.score_clearance_m),
        "com_offset": com_offset_m / params.score_com_scale_m,
        "approach_tilt": params.score_approach_cost * tilt_rad,
        "closing_tilt": params.score_closing_tilt_cost * closing_tilt_rad,
    }


def score(parts: dict[str, float]) -> float:
    """Score in (0, 1]: 1 / (1 + the sum of the cost parts)."""
    return 1.0 / (1.0 + float(sum(parts.values())))


def segment_hits(origins: np.ndarray, directions: np.ndarray, segments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance (m) along ``directions`` (unit, 2D: one per ray (R, 2), or one for all (2,)) from
    each of ``origins`` (R, 2) to the first of ``segments`` (E, 2, 2) it crosses, and that
    segment's index (``inf`` and -1 for a miss)."""
    if len(segments) == 0:
        return np.full(len(origins), np.inf), np.full(len(origins), -1)
    d = np.broadcast_to(np.asarray(directions, float), origins.shape)
    d0, d1 = d[:, 0:1], d[:, 1:2]                                          # (R, 1)
    a0, a1 = segments[:, 0, 0], segments[:, 0, 1]
    e0, e1 = segments[:, 1, 0] - a0, segments[:, 1, 1] - a1                # (E,): each segment's edge
    denom = d0 * e1 - d1 * e0                                              # cross(direction, edge): (R, E)
    ok = np.abs(denom) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, denom, 1.0), 0.0)
    s0, s1 = a0 - origins[:, 0:1], a1 - origins[:, 1:2]                    # ray origin to segment start: (R, E)
    t = (s0 * e1 - s1 * e0) * inv                                          # along the ray
    u = (s0 * d1 - s1 * d0) * inv                                          # along the segment
    t = np.where(ok & (u >= 0.0) & (u <= 1.0) & (t >= 0.0), t, np.inf)
    first = np.argmin(t, axis=1)
    dist = t[np.arange(len(origins)), first]
    return dist, np.where(np.isfinite(dist), first, -1)


def segments_within(segments: np.ndarray, centre: np.ndarray, radius_m: float) -> np.ndarray:
    """The ``segments`` (E, 2, 2) that come within ``radius_m`` of ``centre`` (2D, m), in their order:
    a closing pad's rays cannot meet the others before they pass the other pad."""
    if len(segments) == 0:
        return segments
    distance = point_segment_distance(np.asarray(centre, float)[None], segments[:, 0], segments[:, 1])[:, 0]
    return segments[distance <= radius_m * (1.0 + 1e-9) + 1e-12]


def pad_contacts_2d(segments: np.ndarray, centre: np.ndarray, closings: np.ndarray, openings_m: np.ndarray,
                    pad_width_m: float, band_m: float, rays: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each pad of K hand poses (closing directions ``closings`` (K, 2), unit, and openings
    ``openings_m`` (K,) about ``centre``, on the approach's XOY, m) first touches the contour
    when it closes from the open position: ``rays`` rays over the pad's width travel toward the
    centre, and what they meet within ``band_m`` of further travel after the first touch is the
    contact patch (the pad's compliance). Returns (K, 2, 2) patch centroids and (K, 2, 2) mean
    outward edge normals (unit, turned toward the pad) for the pads at -closing and +closing, and
    a (K, 2) mask of the pads that touch anything."""
    k = len(closings)
    segments = segments_within(segments, centre, float(np.hypot(0.5 * np.max(openings_m), 0.5 * pad_width_m)))
    if len(segments) == 0:                                         # nothing within reach: both pads close on air
        return np.zeros((k, 2, 2)), np.zeros((k, 2, 2)), np.zeros((k, 2), bool)
    sides = np.array([-1.0, 1.0])
    across = np.column_stack([-closings[:, 1], closings[:, 0]])                       # (K, 2)
    offsets = np.linspace(-0.5 * pad_width_m, 0.5 * pad_width_m, rays)
    start = centre + sides[None, :, None] * 0.5 * openings_m[:, None, None] * closings[:, None, :]   # (K, 2, 2)
    origins = start[:, :, None, :] + offsets[None, None, :, None] * across[:, None, None, :]    # (K, 2, R, 2)
    directions = np.broadcast_to(-sides[None, :, None, None] * closings[:, None, None, :], origins.shape)
    dist, hit = segment_hits(origins.reshape(-1, 2), directions.reshape(-1, 2), segments)
    dist, hit = dist.reshape(k, 2, rays), hit.reshape(k, 2, rays)
    dist = np.where(dist <= openings_m[:, None, None], dist, np.inf)
    first = dist.min(axis=2)
    touches = np.isfinite(first)
    patch = (dist <= first[..., None] + band_m) & touches[..., None]                   # (K, 2, R)
    edges = segments[np.maximum(hit, 0), 1] - segments[np.maximum(hit, 0), 0]          # (K, 2, R, 2)
    normals = np.stack([edges[..., 1], -edges[..., 0]], axis=-1)
    normals /= np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-12)
    normals *= np.where(np.sum(normals * directions, axis=-1) > 0, -1.0, 1.0)[..., None]   # facing the pad
    count = np.maximum(patch.sum(axis=2), 1)[..., None]
    normal = np.sum(np.where(patch[..., None], normals, 0.0), axis=2) / count
    normal /= np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-12)
    points = origins + np.where(patch, dist, 0.0)[..., None] * directions
    point = np.sum(np.where(patch[..., None], points, 0.0), axis=2) / count
    return point, normal, touches


def contour_frictions(segments: np.ndarray, centre: np.ndarray, closings: np.ndarray, openings_m: np.ndarray,
                      params: PlannerParams) -> np.ndarray:
    """Friction the two pads need on the contour of step D for each of K hand poses (Nguyen's
    two-contact force closure in the approach's XOY): tan of the larger angle between the line
    joining the pads' contacts (:func:`pad_contacts_2d`) and each contact's inward normal; inf
    when a pad closes on nothing. Unlike step F's fitted side lines it sees the corner a pad
    actually rests on."""
    point, normal, touches = pad_contacts_2d(segments, centre, closings, openings_m, params.gripper.pad_width_m,
                                             params.contact_band_m, params.contact_rays)
    line = point[:, 1] - point[:, 0]
    length = np.linalg.norm(line, axis=1)
    line /= np.maximum(length, 1e-12)[:, None]
    worst = np.maximum(np.arccos(np.clip(-np.sum(normal[:, 0] * line, axis=1), -1.0, 1.0)),
                       np.arccos(np.clip(np.sum(normal[:, 1] * line, axis=1), -1.0, 1.0)))
    mu = np.where(worst < 0.5 * np.pi - 1e-9, np.tan(np.minimum(worst, 0.5 * np.pi - 1e-9)), np.inf)
    return np.where(touches.all(axis=1) & (length >= 1e-9), mu, np.inf)


def contour_friction(segments: np.ndarray, centre: np.ndarray, closing: np.ndarray, opening_m: float,
                     params: PlannerParams) -> float:
    """:func:`contour_frictions` of one hand pose."""
    return float(contour_frictions(segments, centre, closing[None], np.array([opening_m]), params)[0])


def surface_slopes(across: np.ndarray, along: np.ndarray, height: np.ndarray, min_spread_m: float) -> np.ndarray:
    """(a, b) of the plane height = a * across + b * along + c fitted by least squares to points at
    ``across``, ``along`` (N,) (m) of ``height`` (N,) (m): the tangents of its tilt along each
    axis. A direction the points spread over by less than ``min_spread_m`` (standard deviation, m)
    tells nothing of the slope along it and counts as level (a pad on a rod's line of contact).
    The fit is done along the principal axes of the points' 2x2 covariance, in closed form."""
    n = len(height)
    u, v, h = across - across.mean(), along - along.mean(), height - height.mean()
    suu, svv, suv = float(u @ u) / n, float(v @ v) / n, float(u @ v) / n
    rise_u, rise_v = float(h @ u) / n, float(h @ v) / n
    mean, half_gap = 0.5 * (suu + svv), float(np.hypot(0.5 * (suu - svv), suv))
    turn = 0.5 * float(np.arctan2(2.0 * suv, suu - svv))            # the axis of the larger spread
    c, s = np.cos(turn), np.sin(turn)
    slopes = np.zeros(2)
    for spread, axis in ((mean + half_gap, (c, s)), (mean - half_gap, (-s, c))):
        if spread >= min_spread_m ** 2:
            slopes += (rise_u * axis[0] + rise_v * axis[1]) / spread * np.array(axis)
    return slopes


def pad_box(x: np.ndarray, y: np.ndarray, z: np.ndarray, opening_m: float, grow_m: float,
            params: PlannerParams) -> np.ndarray:
    """Mask of the points at ``x``, ``y``, ``z`` (TCP frame, m) between the open pads (``opening_m``
    apart along y) and within their face grown by ``grow_m`` on every side (x across the pads'
    width, z along their length)."""
    g = params.gripper
    return ((np.abs(y) <= 0.5 * opening_m) & (np.abs(x) <= 0.5 * g.pad_width_m + grow_m)
            & (np.abs(z) <= 0.5 * g.pad_length_m + grow_m))


def pad_patch_tan(points_tcp: np.ndarray, side: float, opening_m: float, params: PlannerParams) -> float:
    """Friction the pad at ``side`` (-1 or +1 along the TCP's closing axis y) needs on the modelled
    surface (step G's antipodality in 3D): tan of the tilt of the surface the pad first touches,
    sqrt(a^2 + b^2) of its :func:`surface_slopes`, seen from the pad as a height map: over a grid of
    ``voxel_size_m`` cells on the pad's face grown by ``contact_patch_margin_m`` (x across the pad's
    width, z along its length), each cell's point nearest the pad among those between the open
    pads, kept when within ``contact_patch_depth_m`` of the first touch along the closing.
    ``points_tcp`` (N, 3) are in the TCP frame (m; fastest as the transpose of (3, N) rows),
    ``opening_m`` the pads' open distance (m).
    Unlike the XOY estimates it sees the surface tilting along the approach (a dome, a bottle's
    shoulder), and the modelled back; a face turned away from the pad (a box's top beyond its rim)
    hides behind the rim. NaN when fewer than ``contact_patch_min_points`` points lie under the pad
    or cells hold one."""
    x, y, z = points_tcp.T
    near = pad_box(x, y, z, opening_m, params.contact_patch_margin_m, params)
    across, along, outward = x[near], z[near], side * y[near]
    under = pad_box(across, outward, along, opening_m, 0.0, params)
    if np.count_nonzero(under) < params.contact_patch_min_points:
        return float("nan")
    kept = outward >= float(outward[under].max()) - params.contact_patch_depth_m
    across, along, outward = across[kept], along[kept], outward[kept]                # m
    cell = params.voxel_size_m
    cell_x, cell_z = np.floor(across / cell).astype(np.int64), np.floor(along / cell).astype(np.int64)
    order = np.lexsort((outward, cell_z, cell_x))
    cell_x, cell_z = cell_x[order], cell_z[order]
    last = np.ones(len(order), bool)                                             # each cell's nearest point
    last[:-1] = (cell_x[1:] != cell_x[:-1]) | (cell_z[1:] != cell_z[:-1])
    nearest = order[last]
    if len(nearest) < params.contact_patch_min_points:
        return float("nan")
    return float(np.linalg.norm(surface_slopes(across[nearest], along[nearest], outward[nearest], cell)))


def patch_friction(points_world: np.ndarray, T_world_tcp: np.ndarray, opening_m: float,
                   params: PlannerParams) -> float:
    """The larger of the two pads' :func:`pad_patch_tan` on ``points_world`` (N, 3, m: the modelled
    object, seen voxels and hidden back) for the hand at ``T_world_tcp`` (4x4) opened ``opening_m``
    (m); 0 when neither pad has a patch. The points go into the hand's frame as contiguous rows
    (:func:`zgrasp.services.planner.collision.tcp_rows`), and only those within both pads' grown
    faces (the same box for either pad) go on to each pad."""
    rows_tcp = tcp_rows(T_world_tcp, points_world)
    rows_tcp = rows_tcp[:, pad_box(*rows_tcp, opening_m, params.contact_patch_margin_m, params)]
    tans = [pad_patch_tan(rows_tcp.T, side, opening_m, params) for side in (-1.0, 1.0)]
    return max((t for t in tans if not np.isnan(t)), default=0.0)


@dataclass(frozen=True)
class HandTurns:
    """The hand turned about its approach by 0 and each of ``contact_yaw_offsets_rad``, in that
    order: closing directions (K, 2) (unit, XOY), openings (K,) (m) and :func:`contour_frictions` (K,)."""

    closings: np.ndarray
    openings_m: np.ndarray
    mu: np.ndarray

    @property
    def unturned_mu(self) -> float:
        """The friction the pads need with the hand as step F closes it (not turned)."""
        return float(self.mu[0])

    def least(self) -> tuple[np.ndarray, float, float]:
        """(closing, opening, mu) of the turn that needs the least friction (the first of equals,
        not turning first)."""
        best = int(np.argmin(self.mu))
        return self.closings[best], float(self.openings_m[best]), float(self.mu[best])


def hand_turns(segments: np.ndarray, centre: np.ndarray, closing: np.ndarray, opening_m: float,
               params: PlannerParams) -> HandTurns:
    """The hand turned about its approach by each of ``contact_yaw_offsets_rad`` (and not at all,
    first): the closing direction, the opening (m: widened by 1 / cos of the turn, at most the
    gripper's) and :func:`contour_frictions` of every turn, in one batch (the unturned one's is
    :func:`contour_friction`'s, to the last bit: each pose's rays are its own)."""
    yaws = np.array([0.0, *params.contact_yaw_offsets_rad])
    c, s = np.cos(yaws), np.sin(yaws)
    closings = np.column_stack([c * closing[0] - s * closing[1], s * closing[0] + c * closing[1]])
    closings[0] = closing
    openings = np.minimum(opening_m / c, params.max_opening_m)
    openings[0] = opening_m
    return HandTurns(closings, openings, contour_frictions(segments, centre, closings, openings, params))
