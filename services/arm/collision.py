"""Collision model of the arm, the gripper and the wrist camera: capsules along the links.

Each body is a capsule (a segment with a radius) fixed in one frame: a DH frame of the arm
(``RobotModel.link_transforms``), the TCP frame (gripper: coupling, palm, two fingers at full
opening) or the sensor frame (camera body). Checked against

- the table: the half-space z < 0; a body is hit when its lowest point is below the table margin
  (``table_margin_m``); the finger tips may go down to ``finger_table_margin_m`` when a move
  allows contact (the last centimetres of a grasp approach). The base is bolted to the table and
  not checked;
- itself: capsule-capsule distance between bodies at least two joints apart (plus the pairs that
  can really meet, e.g. the tool against the forearm), minus the wrist pair that is adjacent by
  construction;
- optionally a set of obstacle points in the world (e.g. the object cloud) for approach checks.

All checks are batched over configurations ``(N, 6)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from zgrasp.common.geometry import point_segment_distance
from zgrasp.common.gripper import GripperSpec
from zgrasp.common.robot_model import RobotModel
from zgrasp.services.arm.ik import ArmKinematics
from zgrasp.services.arm.params import ArmParams

# Out-of-plane offsets of the UR5 links along the shoulder/elbow axes (the DH model folds them
# into d4): shoulder-to-upper-arm 0.13585 m, elbow back by 0.1197 m.
_UPPER_ARM_OFFSET_M = 0.13585
_FOREARM_OFFSET_M = 0.13585 - 0.1197

FRAME_TCP = 7
FRAME_SENSOR = 8


@dataclass(frozen=True)
class Body:
    """A capsule from ``a`` to ``b`` (metres, in frame ``frame``) of radius ``radius``.

    ``frame`` is a DH frame index 0..6 (6 = flange), or FRAME_TCP / FRAME_SENSOR. ``group`` is the
    number of joints that move it (0 = base); bodies in groups less than two apart are not checked
    against each other.
    """

    name: str
    frame: int
    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float
    group: int
    table: bool = True
    finger: bool = False


@dataclass
class CollisionReport:
    """What a batch check found: per configuration whether it is hit, and why (first hits)."""

    hit: np.ndarray  # (N,) bool
    reasons: list[list[str]] = field(default_factory=list)  # per configuration, empty when free

    @property
    def any(self) -> bool:
        return bool(self.hit.any())

    @property
    def first_hit(self) -> int | None:
        idx = np.flatnonzero(self.hit)
        return int(idx[0]) if idx.size else None

    def reason(self, i: int | None = None) -> str:
        i = self.first_hit if i is None else i
        return "; ".join(self.reasons[i]) if i is not None and self.reasons[i] else ""


class CollisionModel:
    """Capsule model of one robot + gripper + camera, with table, self and obstacle checks."""

    def __init__(self, model: RobotModel, gripper: GripperSpec, params: ArmParams | None = None,
                 kinematics: ArmKinematics | None = None):
        self.model = model
        self.gripper = gripper
        self.params = p = params or ArmParams()
        self.kin = kinematics or ArmKinematics(model, p)
        d, a = model.dh_d_m, model.dh_a_m
        g = gripper
        tcp_flange_z = -float(model.flange_to_tcp_xyz_m[2])  # flange origin in TCP z (straight mount)
        palm_back_z = g.palm_near_face_z_m - g.palm_size_z_m
        (left_back, left_tip), (right_back, right_tip) = g.finger_capsules()  # the planner's finger model too
        palm_half = max(g.palm_size_y_m / 2 - p.palm_radius_m, 1e-3)
        cam_h = p.camera_half_length_m
        self.bodies: list[Body] = [
            Body("base", 0, (0, 0, 0), (0, 0, d[0]), p.base_radius_m, 0, table=False),
            Body("shoulder", 1, (0, 0, 0), (0, 0, _UPPER_ARM_OFFSET_M), p.shoulder_radius_m, 1),
            Body("upper_arm", 2, (-a[1], 0, _UPPER_ARM_OFFSET_M), (0, 0, _UPPER_ARM_OFFSET_M), p.upper_arm_radius_m, 2),
            Body("elbow", 2, (0, 0, _FOREARM_OFFSET_M), (0, 0, _UPPER_ARM_OFFSET_M), p.forearm_radius_m, 2),
            Body("forearm", 3, (-a[2], 0, _FOREARM_OFFSET_M), (0, 0, _FOREARM_OFFSET_M), p.forearm_radius_m, 3),
            Body("wrist1", 3, (0, 0, _FOREARM_OFFSET_M), (0, 0, d[3]), p.wrist_radius_m, 3),
            Body("wrist2", 4, (0, 0, 0), (0, 0, d[4]), p.wrist_radius_m, 4),
            Body("wrist3", 5, (0, 0, 0), (0, 0, d[5]), p.wrist_radius_m, 5),
            Body("tool_coupling", FRAME_TCP, (0, 0, tcp_flange_z + p.tool_coupling_radius_m),
                 (0, 0, palm_back_z - p.tool_coupling_radius_m / 2), p.tool_coupling_radius_m, 6),
            Body("palm", FRAME_TCP, (0, -palm_half, palm_back_z + g.palm_size_z_m / 2),
                 (0, palm_half, palm_back_z + g.palm_size_z_m / 2), p.palm_radius_m, 6),
            Body("finger_left", FRAME_TCP, left_back, left_tip, g.finger_capsule_radius_m, 6, finger=True),
            Body("finger_right", FRAME_TCP, right_back, right_tip, g.finger_capsule_radius_m, 6, finger=True),
            Body("camera", FRAME_SENSOR, (-cam_h, 0, -p.camera_radius_m), (cam_h, 0, -p.camera_radius_m), p.camera_radius_m, 6),
        ]
        names = [b.name for b in self.bodies]
        skip = {frozenset(("wrist1", "wrist3"))}  # adjacent by construction (d5 apart, at right angles)
        pairs = [(i, j) for i in range(len(self.bodies)) for j in range(i + 1, len(self.bodies))
                 if abs(self.bodies[i].group - self.bodies[j].group) >= 2
                 and frozenset((names[i], names[j])) not in skip]
        self.pairs = np.array(pairs, dtype=int)
        self.radii = np.array([b.radius for b in self.bodies])
        self._a = np.array([b.a for b in self.bodies], float)
        self._b = np.array([b.b for b in self.bodies], float)
        self._frames = np.array([b.frame for b in self.bodies])
        self._table = np.array([b.table for b in self.bodies])
        self._finger = np.array([b.finger for b in self.bodies])
        self._arm_link = np.array([b.group <= 5 for b in self.bodies])   # not the hand or the camera
        self._hand = np.array([b.frame == FRAME_TCP for b in self.bodies])  # coupling, palm, fingers

    # ----------------------------------------------------------------------------- geometry
    def capsules(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World endpoints of every body for a batch of joints: two ``(N, B, 3)`` arrays."""
        F = self.kin.link_frames(Q)  # (N, 7, 4, 4)
        n = F.shape[0]
        allF = np.empty((n, 9, 4, 4))
        allF[:, :7] = F
        allF[:, FRAME_TCP] = F[:, 6] @ self.model.T_flange_tcp
        allF[:, FRAME_SENSOR] = F[:, 6] @ self.model.T_flange_sensor
        Fb = allF[:, self._frames]  # (N, B, 4, 4)
        A = np.einsum("nbij,bj->nbi", Fb[..., :3, :3], self._a) + Fb[..., :3, 3]
        B = np.einsum("nbij,bj->nbi", Fb[..., :3, :3], self._b) + Fb[..., :3, 3]
        return A, B

    def table_margins(self, allow_contact: bool = False) -> np.ndarray:
        """Per body: how far above z = 0 its lowest point must stay (-inf: not checked)."""
        m = np.where(self._table, self.params.table_margin_m, -np.inf)
        if allow_contact:
            m = np.where(self._finger, self.params.finger_table_margin_m, m)
        return m

    def clearances(self, Q: np.ndarray, points: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Raw distances: ``table`` (N, B) lowest point height, ``self`` (N, P) surface gaps,
        ``points`` (N, B) nearest obstacle point gap (inf when no points)."""
        A, B = self.capsules(Q)
        out = {"table": np.minimum(A[..., 2], B[..., 2]) - self.radii}
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        out["self"] = segment_distance(A[:, i], B[:, i], A[:, j], B[:, j]) - self.radii[i] - self.radii[j]
        out["points"] = (np.full(A.shape[:2], np.inf) if points is None or not len(points)
                         else points_gaps(np.asarray(points, float).reshape(-1, 3), A, B, self.radii))
        return out

    def outside_arm(self, points: np.ndarray, q: np.ndarray) -> np.ndarray:
        """``points`` (N, 3, world) less those within ``obstacle_self_filter_m`` of a body of the arm,
        the hand or the camera at joints ``q``: the robot itself, as its own camera saw it."""
        P = np.asarray(points, float).reshape(-1, 3)
        if not len(P):
            return P
        A, B = self.capsules(np.asarray(q, float)[None])
        gaps = point_segment_distance(P, A[0], B[0]) - self.radii[:, None]      # (B, N)
        return P[np.all(gaps > self.params.obstacle_self_filter_m, axis=0)]

    def view_cone_points(self, T_world_sensor: np.ndarray) -> np.ndarray:
        """World points filling the sensor's central view (``view_clear_*``): rays on a 7 x 7 grid
        within the half angle about the optical axis, sampled every step from near to far (m)."""
        p = self.params
        t = np.tan(np.linspace(-p.view_clear_half_angle_rad, p.view_clear_half_angle_rad, 7))
        x, y = np.meshgrid(t, t)
        rays = np.column_stack([x.ravel(), y.ravel(), np.ones(x.size)])    # optical frame, unit z
        depths = np.arange(p.view_clear_near_m, p.view_clear_far_m + 1e-9, p.view_clear_step_m)
        local = (rays[:, None, :] * depths[None, :, None]).reshape(-1, 3)
        T = np.asarray(T_world_sensor, float)
        return local @ T[:3, :3].T + T[:3, 3]

    def view_blocked(self, Q: np.ndarray, T_world_sensor: np.ndarray) -> np.ndarray:
        """Per configuration of ``Q`` (N, 6) that holds the sensor at ``T_world_sensor``: whether an
        arm link (not the hand or the camera, which are fixed in the image) is inside the sensor's
        central view (:meth:`view_cone_points`), hiding what the camera was sent to look at."""
        arm = self._arm_link
        A, B = self.capsules(np.atleast_2d(np.asarray(Q, float)))
        gaps = point_segment_distance(self.view_cone_points(T_world_sensor), A[:, arm], B[:, arm]).min(axis=-1)
        return np.any(gaps < self.radii[arm], axis=1)

    # ----------------------------------------------------------------------------- checks
    def check(self, Q: np.ndarray, allow_contact: bool = False, points: np.ndarray | None = None,
              ignore_hand_for_points: bool = False, relax_from: np.ndarray | None = None) -> CollisionReport:
        """Check a batch of configurations; ``relax_from`` (a start configuration already in contact)
        lets each body / pair stay as deep as it is there, but not go deeper."""
        Q = np.atleast_2d(np.asarray(Q, float))
        c = self.clearances(Q, points)
        t_lim = np.broadcast_to(self.table_margins(allow_contact), c["table"].shape[1:]).copy()
        s_lim = np.full(len(self.pairs), self.params.self_collision_margin_m)
        p_lim = np.full(len(self.bodies), self.params.obstacle_margin_m)
        if ignore_hand_for_points:
            p_lim = np.where(self._hand, -np.inf, p_lim)
        if relax_from is not None:
            c0 = self.clearances(np.asarray(relax_from, float)[None], points)
            slack = 1e-4
            t_lim = np.minimum(t_lim, c0["table"][0] - slack)
            s_lim = np.minimum(s_lim, c0["self"][0] - slack)
            p_lim = np.minimum(p_lim, c0["points"][0] - slack)
        t_hit = c["table"] < t_lim
        s_hit = c["self"] < s_lim
        p_hit = c["points"] < p_lim
        hit = t_hit.any(axis=1) | s_hit.any(axis=1) | p_hit.any(axis=1)
        reasons: list[list[str]] = [[] for _ in range(len(Q))]
        for n in np.flatnonzero(hit):
            r = reasons[n]
            for b in np.flatnonzero(t_hit[n]):
                r.append(f"{self.bodies[b].name} {c['table'][n, b] * 1e3:.1f} mm above the table (limit {t_lim[b] * 1e3:.1f} mm)")
            for k in np.flatnonzero(s_hit[n]):
                i, j = self.pairs[k]
                r.append(f"{self.bodies[i].name} hits {self.bodies[j].name} (gap {c['self'][n, k] * 1e3:.1f} mm)")
            for b in np.flatnonzero(p_hit[n]):
                r.append(f"{self.bodies[b].name} within {c['points'][n, b] * 1e3:.1f} mm of an obstacle point")
        return CollisionReport(hit=hit, reasons=reasons)

    def in_collision(self, q: np.ndarray, allow_contact: bool = False, points: np.ndarray | None = None) -> bool:
        return self.check(q, allow_contact, points).any

    def check_path(self, waypoints: np.ndarray, step_rad: float | None = None, **kw) -> CollisionReport:
        """Check a piecewise-linear joint path at a resolution of ``step_rad`` per joint."""
        return self.check(densify(waypoints, step_rad or self.params.collision_check_step_rad), **kw)


EXACT_WITHIN_M = 0.05   # bodies whose bound on the gap to the points is above this get the bound, not the exact gap


def points_gaps(P: np.ndarray, A: np.ndarray, B: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Gap (m) from each capsule ``A``-``B`` (N, S, 3) of radius ``radii`` (S,) to the nearest of
    ``P`` (M, 3): (N, S). A capsule farther than ``EXACT_WITHIN_M`` from the points' bounding sphere
    gets its gap to that sphere (a lower bound, above every margin) instead of the exact value: most
    of the arm is far from the scene, and M x N x S distances would be most of a move's planning time."""
    centre = P.mean(axis=0)
    extent = float(np.max(np.linalg.norm(P - centre, axis=1)))
    bound = point_segment_distance(centre[None], A, B)[..., 0] - extent - radii
    out = bound.copy()
    near = np.argwhere(bound <= EXACT_WITHIN_M)
    chunk = max(1, int(2_000_000 // len(P)))
    for k in range(0, len(near), chunk):
        n, s = near[k:k + chunk, 0], near[k:k + chunk, 1]
        out[n, s] = point_segment_distance(P, A[n, s], B[n, s]).min(axis=-1) - radii[s]
    return out


def densify(waypoints: np.ndarray, step_rad: float) -> np.ndarray:
    """Insert points along a piecewise-linear joint path so no joint moves more than ``step_rad``."""
    W = np.atleast_2d(np.asarray(waypoints, float))
    if len(W) < 2:
        return W
    out = [W[:1]]
    for q0, q1 in zip(W[:-1], W[1:]):
        n = max(1, int(np.ceil(np.max(np.abs(q1 - q0)) / step_rad)))
        s = np.arange(1, n + 1)[:, None] / n
        out.append(q0 + s * (q1 - q0))
    return np.concatenate(out)


def segment_distance(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distance between segments p1-q1 and p2-q2, elementwise over leading dims (Ericson 5.1.9)."""
    eps = 1e-12
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    f = np.einsum("...i,...i", d2, r)
    c = np.einsum("...i,...i", d1, r)
    b = np.einsum("...i,...i", d1, d2)
    a_s, e_s = np.maximum(a, eps), np.maximum(e, eps)
    denom = a * e - b * b
    s = np.where(denom > eps, np.clip((b * f - c * e) / np.where(denom > eps, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / e_s
    s = np.where(t < 0, np.clip(-c / a_s, 0.0, 1.0), np.where(t > 1, np.clip((b - c) / a_s, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    c1 = p1 + s[..., None] * d1
    c2 = p2 + t[..., None] * d2
    return np.linalg.norm(c1 - c2, axis=-1)
