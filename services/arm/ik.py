"""Analytic UR5 inverse kinematics from the DH parameters, refined by damped Gauss-Newton.

Standard DH (``zgrasp.common.robot_model.dh_transform``), the closed-form solution of the UR family
(shoulder offset d4, spherical-less wrist with d5, d6): up to 8 solutions per flange pose,
from two shoulder (q1), two wrist (q5) and two elbow (q3) branches. Each joint is then wrapped
by multiples of 2 pi into its limits nearest the seed (the current joints), and every solution
is polished by a few damped least-squares iterations on the full pose, so that the remaining
error is far below 0.1 mm / 0.01 deg. At the wrist singularity (sin q5 = 0) q6 is free: it is
kept at the seed's value and q4 takes up the rest.

Poses are world-frame (``T_world_*``); the base placement of ``config/robot.toml`` is applied.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from zgrasp.common.geometry import invert_transform
from zgrasp.common.robot_model import N_JOINTS, RobotModel, dh_transform
from zgrasp.services.arm.params import ArmParams

TWO_PI = 2.0 * np.pi
_DOMAIN_SLACK = 1e-9  # acos / asin arguments this far outside [-1, 1] are clamped (rounding)


@dataclass
class IKResult:
    """Outcome of :meth:`ArmKinematics.solve`: the chosen joints, or a failure code and reason.

    ``code`` is ``ok``, ``unreachable`` (no analytic solution: outside the workspace) or
    ``ik_failure`` (solutions exist but none is within the joint limits, or none converges).
    ``solutions`` holds every valid solution, nearest the seed first.
    """

    code: str
    q: np.ndarray | None = None
    solutions: list[np.ndarray] = field(default_factory=list)
    reason: str = ""
    position_error_m: float = 0.0
    angle_error_rad: float = 0.0

    @property
    def ok(self) -> bool:
        return self.code == "ok"


def pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """Translation distance (m) and rotation angle (rad) between two poses."""
    dp = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    R = T_a[:3, :3].T @ T_b[:3, :3]
    sin_ = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return dp, float(np.arctan2(sin_, (np.trace(R) - 1.0) / 2.0))


class ArmKinematics:
    """FK, Jacobian and IK of one :class:`RobotModel` (batched FK for the collision checker)."""

    def __init__(self, model: RobotModel, params: ArmParams | None = None):
        self.model = model
        self.params = params or ArmParams()
        self.d = np.asarray(model.dh_d_m, float)
        self.a = np.asarray(model.dh_a_m, float)
        self.alpha = np.asarray(model.dh_alpha_rad, float)
        self.lower = np.asarray(model.joint_lower_rad, float)
        self.upper = np.asarray(model.joint_upper_rad, float)
        self.T_world_base = model.T_world_base
        self.T_base_world = invert_transform(self.T_world_base)
        self.weights = np.asarray(self.params.ik_joint_weights, float)
        expected = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])
        if not (np.allclose(self.alpha, expected, atol=1e-6) and abs(self.a[0]) + abs(self.a[3:]).sum() < 1e-12
                and abs(self.d[1]) + abs(self.d[2]) < 1e-12):
            raise ValueError("analytic IK needs a UR-family DH layout (alpha = [pi/2, 0, 0, pi/2, -pi/2, 0], "
                             "a = [0, a2, a3, 0, 0, 0], d = [d1, 0, 0, d4, d5, d6])")

    # ----------------------------------------------------------------------------- forward
    def link_frames(self, Q: np.ndarray) -> np.ndarray:
        """World poses of DH frames 0..6 for a batch of joints: ``(N, 6) -> (N, 7, 4, 4)``."""
        Q = np.atleast_2d(np.asarray(Q, float))
        n = Q.shape[0]
        ct, st = np.cos(Q), np.sin(Q)
        ca, sa = np.cos(self.alpha), np.sin(self.alpha)
        A = np.zeros((n, N_JOINTS, 4, 4))
        A[..., 0, 0], A[..., 0, 1], A[..., 0, 2], A[..., 0, 3] = ct, -st * ca, st * sa, self.a * ct
        A[..., 1, 0], A[..., 1, 1], A[..., 1, 2], A[..., 1, 3] = st, ct * ca, -ct * sa, self.a * st
        A[..., 2, 1], A[..., 2, 2], A[..., 2, 3] = sa, ca, self.d
        A[..., 3, 3] = 1.0
        out = np.empty((n, N_JOINTS + 1, 4, 4))
        out[:, 0] = self.T_world_base
        for i in range(N_JOINTS):
            out[:, i + 1] = out[:, i] @ A[:, i]
        return out

    def flange_pose(self, q: np.ndarray) -> np.ndarray:
        return self.link_frames(q)[0, -1]

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian (6x6, world frame) of the flange: rows [v; w]."""
        F = self.link_frames(q)[0]
        p_e = F[-1, :3, 3]
        J = np.empty((6, N_JOINTS))
        for i in range(N_JOINTS):
            z, p = F[i, :3, 2], F[i, :3, 3]
            J[:3, i] = np.cross(z, p_e - p)
            J[3:, i] = z
        return J

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        q = np.asarray(q, float)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    # ----------------------------------------------------------------------------- inverse
    def analytic(self, T_world_flange: np.ndarray, q6_free: float = 0.0) -> list[np.ndarray]:
        """All closed-form solutions (each joint in (-pi, pi]) for a flange pose; [] when unreachable."""
        T = self.T_base_world @ np.asarray(T_world_flange, float)
        d1, d4, d5, d6 = self.d[0], self.d[3], self.d[4], self.d[5]
        a2, a3 = self.a[1], self.a[2]
        R, p = T[:3, :3], T[:3, 3]
        p05 = p - d6 * R[:, 2]
        r = np.hypot(p05[0], p05[1])
        if r < abs(d4) - _DOMAIN_SLACK or r < 1e-12:
            return []
        psi = np.arctan2(p05[1], p05[0])
        phi = np.arccos(np.clip(d4 / r, -1.0, 1.0))
        sols: list[np.ndarray] = []
        eps = self.params.ik_singularity_epsilon
        for q1 in _unique([psi + phi + np.pi / 2, psi - phi + np.pi / 2]):
            s1, c1 = np.sin(q1), np.cos(q1)
            c5 = (p[0] * s1 - p[1] * c1 - d4) / d6
            if abs(c5) > 1.0 + _DOMAIN_SLACK:
                continue
            a5 = np.arccos(np.clip(c5, -1.0, 1.0))
            for q5 in _unique([a5, -a5]):
                s5 = np.sin(q5)
                if abs(s5) < eps:
                    q6 = q6_free
                else:
                    q6 = np.arctan2((-R[0, 1] * s1 + R[1, 1] * c1) / s5, (R[0, 0] * s1 - R[1, 0] * c1) / s5)
                T01 = dh_transform(q1, d1, 0.0, self.alpha[0])
                T45 = dh_transform(q5, d5, 0.0, self.alpha[4])
                T56 = dh_transform(q6, d6, 0.0, self.alpha[5])
                T14 = invert_transform(T01) @ T @ invert_transform(T45 @ T56)
                x, y = T14[0, 3], T14[1, 3]
                L2 = x * x + y * y
                c3 = (L2 - a2 * a2 - a3 * a3) / (2.0 * a2 * a3)
                if abs(c3) > 1.0 + _DOMAIN_SLACK:
                    continue
                a3_ = np.arccos(np.clip(c3, -1.0, 1.0))
                for q3 in _unique([a3_, -a3_]):
                    q2 = np.arctan2(y, x) - np.arctan2(a3 * np.sin(q3), a2 + a3 * np.cos(q3))
                    T12 = dh_transform(q2, 0.0, a2, 0.0)
                    T23 = dh_transform(q3, 0.0, a3, 0.0)
                    T34 = invert_transform(T12 @ T23) @ T14
                    q4 = np.arctan2(T34[1, 0], T34[0, 0])
                    sols.append(_wrap_pi(np.array([q1, q2, q3, q4, q5, q6])))
        return sols

    def wrap_to_limits(self, q: np.ndarray, seed: np.ndarray) -> np.ndarray | None:
        """Shift each joint by multiples of 2 pi into its limits, nearest the seed; None if impossible."""
        wrapped, ok = self.wrap_rows_to_limits(np.atleast_2d(q), seed)
        return wrapped[0] if ok[0] else None

    def wrap_rows_to_limits(self, Q: np.ndarray, seed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`wrap_to_limits` of every row of ``Q`` (N, 6) at once: the wrapped rows, and which
        could be wrapped (of the shifts k - 1, k, k + 1 turns inside the limits, the first nearest the seed)."""
        k = np.round((seed - Q) / TWO_PI)
        best = np.full(Q.shape, np.nan)
        for kk in (k - 1, k, k + 1):
            v = Q + kk * TWO_PI
            inside = (self.lower - 1e-9 <= v) & (v <= self.upper + 1e-9)
            best = np.where(inside & (np.isnan(best) | (np.abs(v - seed) < np.abs(best - seed))), v, best)
        ok = ~np.isnan(best).any(axis=1)
        return np.clip(np.where(np.isnan(best), 0.0, best), self.lower, self.upper), ok

    def refine(self, q: np.ndarray, T_world_flange: np.ndarray, iterations: int | None = None) -> np.ndarray:
        """Damped Gauss-Newton on the full flange pose, starting at ``q``."""
        q = np.asarray(q, float).copy()
        lam = self.params.ik_damping
        for _ in range(iterations if iterations is not None else self.params.ik_refine_iterations):
            e = _pose_residual(T_world_flange, self.flange_pose(q))
            if _converged(e):
                break
            J = self.jacobian(q)
            q = q + J.T @ np.linalg.solve(J @ J.T + lam * np.eye(6), e)
        return q

    def _first_residuals(self, Q: np.ndarray, T_world_flange: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flange poses (N, 4, 4) of the rows of ``Q`` and :meth:`refine`'s first residuals (N, 6), in
        one batch (each row bit for bit what ``refine`` computes alone)."""
        F = self.link_frames(Q)[:, -1]
        E = np.empty((len(Q), 6))
        E[:, :3] = T_world_flange[:3, 3] - F[:, :3, 3]
        E[:, 3:] = Rotation.from_matrix(T_world_flange[:3, :3] @ np.transpose(F[:, :3, :3], (0, 2, 1))).as_rotvec()
        return F, E

    def distance(self, qa: np.ndarray, qb: np.ndarray) -> float:
        """Weighted joint-space distance used to rank solutions."""
        return float(np.sqrt(np.sum(self.weights * (np.asarray(qa) - np.asarray(qb)) ** 2)))

    def solve_flange(self, T_world_flange: np.ndarray, seed: np.ndarray | None = None) -> IKResult:
        """Every valid solution for a flange pose, nearest ``seed`` first (default: home)."""
        T_world_flange = np.asarray(T_world_flange, float)
        seed = np.asarray(self.model.home_joints_rad if seed is None else seed, float)
        raw = self.analytic(T_world_flange, q6_free=float(seed[5]))
        if not raw:
            p = (self.T_base_world @ T_world_flange)[:3, 3]
            return IKResult("unreachable", reason=f"no IK solution: flange target {np.round(p, 3).tolist()} (base frame) "
                                                   f"is outside the arm's workspace")
        tol_p, tol_a = self.params.ik_position_tolerance_m, self.params.ik_angle_tolerance_rad
        valid: list[tuple[float, np.ndarray, float, float]] = []
        n_limits = n_conv = 0
        worst = (0.0, 0.0)
        # the analytic solutions are usually exact already: one batched FK finds those that need no
        # refinement (the same numbers a solution-by-solution refine would give)
        wrapped, inside = self.wrap_rows_to_limits(np.array(raw), seed)
        n_limits += int(np.count_nonzero(~inside))
        wrapped = wrapped[inside]
        frames, residuals = self._first_residuals(wrapped, T_world_flange) if len(wrapped) else ((), ())
        for qw, F, e in zip(wrapped, frames, residuals):
            exact = _converged(e)
            qr = qw.copy() if exact else self.refine(qw, T_world_flange)
            if not self.within_limits(qr):
                qr2 = self.wrap_to_limits(qr, seed)
                if qr2 is None:
                    n_limits += 1
                    continue
                qr, exact = qr2, False
            ep, ea = pose_error(F if exact else self.flange_pose(qr), T_world_flange)
            if ep > tol_p or ea > tol_a:
                n_conv += 1
                worst = max(worst, (ep, ea))
                continue
            valid.append((self.distance(qr, seed), qr, ep, ea))
        if not valid:
            why = []
            if n_limits:
                why.append(f"{n_limits} outside the joint limits")
            if n_conv:
                why.append(f"{n_conv} not converging (error {worst[0] * 1e3:.3f} mm, {np.degrees(worst[1]):.4f} deg)")
            return IKResult("ik_failure", reason=f"{len(raw)} IK solutions, none usable: " + ", ".join(why))
        valid.sort(key=lambda v: v[0])
        _, q, ep, ea = valid[0]
        return IKResult("ok", q=q, solutions=_dedupe([v[1] for v in valid]), position_error_m=ep, angle_error_rad=ea)

    def solve(self, T_world_frame: np.ndarray, seed: np.ndarray | None = None,
              T_flange_frame: np.ndarray | None = None) -> IKResult:
        """IK for a pose of a frame fixed to the flange (the TCP by default; e.g. the sensor)."""
        T_flange_frame = self.model.T_flange_tcp if T_flange_frame is None else np.asarray(T_flange_frame, float)
        return self.solve_flange(np.asarray(T_world_frame, float) @ invert_transform(T_flange_frame), seed)

    def solve_near(self, T_world_frame: np.ndarray, seed: np.ndarray,
                   T_flange_frame: np.ndarray | None = None) -> np.ndarray | None:
        """The solution nearest ``seed`` (for continuous Cartesian paths), or None."""
        res = self.solve(T_world_frame, seed, T_flange_frame)
        return res.q if res.ok else None


def _pose_residual(T_goal: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Position (m) and rotation-vector (rad) error of flange pose ``T`` toward ``T_goal``, world frame."""
    e = np.empty(6)
    e[:3] = T_goal[:3, 3] - T[:3, 3]
    e[3:] = Rotation.from_matrix(T_goal[:3, :3] @ T[:3, :3].T).as_rotvec()
    return e


def _converged(e: np.ndarray) -> bool:
    return bool(np.linalg.norm(e[:3]) < 1e-9 and np.linalg.norm(e[3:]) < 1e-9)


def _wrap_pi(q: np.ndarray) -> np.ndarray:
    return (q + np.pi) % TWO_PI - np.pi


def _unique(values: list[float], tol: float = 1e-12) -> list[float]:
    out: list[float] = []
    for v in values:
        if all(abs(np.angle(np.exp(1j * (v - u)))) > tol for u in out):
            out.append(v)
    return out


def _dedupe(qs: list[np.ndarray], tol: float = 1e-6) -> list[np.ndarray]:
    out: list[np.ndarray] = []
    for q in qs:
        if all(np.max(np.abs(q - u)) > tol for u in out):
            out.append(q)
    return out
