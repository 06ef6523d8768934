"""Paths and their timing: free joint-space moves, Cartesian straight lines, time parameterisation.

- :meth:`MotionPlanner.plan` picks the goal joints (IK solutions nearest the current joints) and
  builds a collision-free piecewise-linear joint path: ``free`` = straight in joint space, else
  via waypoints straight above start and/or goal (retract up, traverse, descend); ``linear`` =
  the frame's pose interpolated (position linear, rotation slerp) in small steps, IK at each with
  continuity, jumps rejected.
- :func:`time_parameterize` turns a path into a :class:`JointTrajectory` sampled every ``dt``: a
  time-optimal velocity profile along the path (forward/backward passes on s-dot squared) under
  per-joint velocity and acceleration limits, with corners slowed so that the sampled finite
  differences stay within the limits; the samples are then checked, and the timing stretched if
  needed. The last sample is exactly the path's end.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from zgrasp.common.messages import JointTrajectory
from zgrasp.services.arm.collision import CollisionModel, densify
from zgrasp.services.arm.ik import ArmKinematics, pose_error
from zgrasp.services.arm.params import ArmParams

_CORNER_FRACTION = 0.5  # share of the acceleration limit a corner's velocity change may use


@dataclass
class PlanResult:
    """A joint path (``waypoints`` (M, 6), starting at the current joints), or why there is none."""

    code: str
    waypoints: np.ndarray | None = None
    reason: str = ""
    goal: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.code == "ok"


class MotionPlanner:
    """Plans collision-free joint paths to a pose of a flange-fixed frame (TCP or sensor)."""

    def __init__(self, kinematics: ArmKinematics, collision: CollisionModel, params: ArmParams | None = None):
        self.kin = kinematics
        self.collision = collision
        self.params = params or kinematics.params

    # ----------------------------------------------------------------------------- entry
    def plan(self, q0: np.ndarray, T_world_frame: np.ndarray, T_flange_frame: np.ndarray | None = None,
             motion: str = "free", allow_contact: bool = False, points: np.ndarray | None = None,
             then_linear_to: np.ndarray | None = None) -> PlanResult:
        """Path from joints ``q0`` to the frame pose ``T_world_frame`` (codes: ok, unreachable,
        ik_failure, collision); ``points`` (N, 3, world): obstacles the bodies keep
        ``obstacle_margin_m`` from, the hand (coupling, palm, fingers) excepted when ``allow_contact``:
        the planner checked the hand against the cloud on its approach. ``then_linear_to`` (a free
        move to a pre-grasp): the frame pose the arm goes on to in a straight line, the hand allowed
        contact; the goal joints from which that line is clear go first
        (:meth:`_clear_line_first`)."""
        q0 = np.asarray(q0, float)
        T_flange_frame = self.kin.model.T_flange_tcp if T_flange_frame is None else np.asarray(T_flange_frame, float)
        T_goal = np.asarray(T_world_frame, float)
        ik = self.kin.solve(T_goal, seed=q0, T_flange_frame=T_flange_frame)
        if not ik.ok:
            return PlanResult(ik.code, reason=ik.reason)
        points = None if points is None or len(points) == 0 else np.asarray(points, float)
        kw = dict(allow_contact=allow_contact, points=points, ignore_hand_for_points=allow_contact, relax_from=q0)
        if motion == "linear":
            return self._plan_linear(q0, T_goal, T_flange_frame, kw)
        if motion != "free":
            return PlanResult("bad_request", reason=f"unknown motion {motion!r}")
        goals = self._view_clear_first(ik.solutions, T_goal) if self._is_sensor(T_flange_frame) else ik.solutions
        if then_linear_to is not None:
            goals = self._clear_line_first(goals, np.asarray(then_linear_to, float), T_flange_frame, points)
        return self._plan_free(q0, goals, T_flange_frame, kw)

    def _is_sensor(self, T_flange_frame: np.ndarray) -> bool:
        return bool(np.allclose(T_flange_frame, self.kin.model.T_flange_sensor))

    def _view_clear_first(self, solutions: list[np.ndarray], T_world_sensor: np.ndarray) -> list[np.ndarray]:
        """``solutions`` (nearest the current joints first) with those whose arm hides the sensor's
        view (:meth:`CollisionModel.view_blocked`) moved last, each group in its order: the wrist
        camera is sent somewhere to look, and an elbow or forearm across the image sees nothing."""
        if not solutions:
            return solutions
        blocked = self.collision.view_blocked(np.array(solutions), T_world_sensor)
        return [q for q, b in zip(solutions, blocked) if not b] + [q for q, b in zip(solutions, blocked) if b]

    def _clear_line_first(self, solutions: list[np.ndarray], T_then: np.ndarray, T_flange_frame: np.ndarray,
                          points: np.ndarray | None) -> list[np.ndarray]:
        """``solutions`` with the first one (in their order) from which the straight line on to
        ``T_then`` has IK all the way and keeps the arm clear of ``points`` and the table (the hand
        allowed contact, as on a grasp's approach) moved to the front: of a pre-grasp's IK branches,
        the nearest can bring the upper arm down onto a tall object's side on the way in. Unchanged
        when none is clear (the straight move, checked on its own, is then refused). The line gets
        IK every ``then_line_check_step_m`` (the joints between are densified, as on every path);
        the move along it, when it comes, is planned every ``linear_step_m``."""
        kw = dict(allow_contact=True, points=points, ignore_hand_for_points=True)
        step = self.params.then_line_check_step_m
        for k, q in enumerate(solutions):
            if self._plan_linear(q, T_then, T_flange_frame, dict(kw, relax_from=q), step).ok:
                return [q, *solutions[:k], *solutions[k + 1:]]
        return solutions

    # ----------------------------------------------------------------------------- free
    def _plan_free(self, q0: np.ndarray, goals: list[np.ndarray], T_flange_frame: np.ndarray, kw: dict) -> PlanResult:
        goal_kw = dict(kw, relax_from=None)
        free_goals, goal_hits = [], []
        for q1 in goals:
            rep = self.collision.check(q1, **goal_kw)
            (goal_hits if rep.any else free_goals).append(rep.reason(0) if rep.any else q1)
        if not free_goals:
            return PlanResult("collision", reason=f"all {len(goals)} IK solutions collide at the goal: {goal_hits[0]}")
        first_reason = ""
        for q1 in free_goals:
            direct = np.array([q0, q1])
            rep = self.collision.check_path(direct, **kw)
            if not rep.any:
                return PlanResult("ok", waypoints=direct, goal=q1)
            first_reason = first_reason or f"straight joint path hits: {rep.reason()}"
            via = self._plan_via(q0, q1, kw)
            if via is not None:
                return PlanResult("ok", waypoints=via, goal=q1, notes=[first_reason])
        return PlanResult("collision", reason=f"no collision-free path ({first_reason}; via waypoints lifted "
                                              f"{self.params.lift_heights_m} m and via home failed too)")

    def _plan_via(self, q0: np.ndarray, q1: np.ndarray, kw: dict) -> np.ndarray | None:
        """Retract straight up from the start and/or descend straight onto the goal; failing
        that, pass through the home posture (turned to the start's and the goal's pan)."""
        F0, F1 = self.kin.flange_pose(q0), self.kin.flange_pose(q1)
        ident = np.eye(4)
        lifts, drops = [], []
        for h in self.params.lift_heights_m:
            lift = self._linear_joints(q0, F0, self._lifted(F0, h), ident)  # q0 -> above start
            drop = self._linear_joints(q1, F1, self._lifted(F1, h), ident)  # q1 -> above goal
            lifts.append(lift)
            drops.append(None if drop is None else drop[::-1])
            candidates = []
            if lift is not None:
                candidates.append(np.concatenate([lift, [q1]]))
            if drop is not None:
                candidates.append(np.concatenate([[q0], drops[-1]]))
            if lift is not None and drop is not None:
                candidates.append(np.concatenate([lift, drops[-1]]))
            for path in candidates:
                if not self.collision.check_path(path, **kw).any:
                    return _dedupe_rows(path)
        home = np.asarray(self.kin.model.home_joints_rad, float)
        tuck0, tuck1 = home.copy(), home.copy()
        tuck0[[0, 5]], tuck1[[0, 5]] = q0[[0, 5]], q1[[0, 5]]
        for lift, drop in zip([np.array([q0])] + lifts, [np.array([q1])] + drops):
            if lift is None or drop is None:
                continue
            path = np.concatenate([lift, [tuck0, tuck1], drop])
            if not self.collision.check_path(path, **kw).any:
                return _dedupe_rows(path)
        return None

    @staticmethod
    def _lifted(T: np.ndarray, h: float) -> np.ndarray:
        T = T.copy()
        T[2, 3] += h
        return T

    # ----------------------------------------------------------------------------- linear
    def _plan_linear(self, q0: np.ndarray, T_goal: np.ndarray, T_flange_frame: np.ndarray, kw: dict,
                     step_m: float | None = None) -> PlanResult:
        T_start = self.kin.flange_pose(q0) @ T_flange_frame
        path = self._linear_joints(q0, T_start, T_goal, T_flange_frame, step_m)
        if path is None:
            return PlanResult("ik_failure", reason=self._linear_failure)
        rep = self.collision.check_path(path, **kw)
        if rep.any:
            return PlanResult("collision", reason=f"straight-line path hits at step {rep.first_hit}: {rep.reason()}")
        return PlanResult("ok", waypoints=path, goal=path[-1])

    def _linear_joints(self, q0: np.ndarray, T_a: np.ndarray, T_b: np.ndarray, T_flange_frame: np.ndarray,
                       step_m: float | None = None) -> np.ndarray | None:
        """Joints along the straight line (slerp) from frame pose ``T_a`` (at ``q0``) to ``T_b``, IK
        every ``step_m`` (default ``linear_step_m``) and ``linear_step_rad``."""
        p = self.params
        dist, ang = pose_error(T_a, T_b)
        n = max(1, int(np.ceil(dist / (step_m or p.linear_step_m))), int(np.ceil(ang / p.linear_step_rad)))
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T_a[:3, :3], T_b[:3, :3]])))

        def pose_at(s: float) -> np.ndarray:
            T = np.eye(4)
            T[:3, :3] = slerp([s]).as_matrix()[0]
            T[:3, 3] = (1 - s) * T_a[:3, 3] + s * T_b[:3, 3]
            return T

        qs = [np.asarray(q0, float)]
        s_prev = 0.0
        for k in range(1, n + 1):
            s_next = k / n
            seg = self._linear_step(qs[-1], s_prev, s_next, pose_at, T_flange_frame, p.linear_max_bisections)
            if seg is None:
                return None
            qs.extend(seg)
            s_prev = s_next
        return np.array(qs)

    def _linear_step(self, q: np.ndarray, s0: float, s1: float, pose_at, T_flange_frame: np.ndarray, depth: int):
        res = self.kin.solve(pose_at(s1), seed=q, T_flange_frame=T_flange_frame)
        if not res.ok:
            self._linear_failure = f"no IK on the straight line at {s1:.0%} of the way: {res.reason}"
            return None
        jump = float(np.max(np.abs(res.q - q)))
        if jump <= self.params.linear_max_joint_jump_rad:
            return [res.q]
        if depth <= 0:
            self._linear_failure = (f"joint jump of {jump:.2f} rad at {s1:.0%} of the straight line "
                                    f"(a singularity or a branch change on the way)")
            return None
        sm = 0.5 * (s0 + s1)
        first = self._linear_step(q, s0, sm, pose_at, T_flange_frame, depth - 1)
        if first is None:
            return None
        second = self._linear_step(first[-1], sm, s1, pose_at, T_flange_frame, depth - 1)
        return None if second is None else first + second

    _linear_failure = ""


# --------------------------------------------------------------------------------- timing
def joint_limits(model, params: ArmParams, speed_scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration limits used for a move: the model's, times the service's scales
    and the request's ``speed_scale``."""
    v = np.asarray(model.joint_max_velocity_rad_s, float) * params.velocity_scale * speed_scale
    a = np.asarray(model.joint_max_acceleration_rad_s2, float) * params.acceleration_scale * speed_scale
    return v, a


def time_parameterize(waypoints: np.ndarray, vmax: np.ndarray, amax: np.ndarray, dt: float,
                      safety: float = 0.98, max_stretches: int = 8) -> JointTrajectory:
    """Sample a piecewise-linear joint path at ``dt`` under velocity/acceleration limits.

    Starts and ends at rest; the last sample is exactly ``waypoints[-1]``. The sampled finite
    differences (see :func:`finite_differences`) stay within ``safety`` x the limits.
    """
    W = _dedupe_rows(np.atleast_2d(np.asarray(waypoints, float)))
    vmax, amax = np.asarray(vmax, float), np.asarray(amax, float)
    if len(W) < 2:
        return JointTrajectory(times=np.array([0.0, dt]), positions=np.array([W[0], W[0]]))
    v_lim, a_lim = vmax * safety, amax * safety
    s_nodes, profile_T, sample = _profile(W, v_lim, a_lim, dt)
    stretch = 1.0
    for _ in range(max_stretches + 1):
        T = profile_T * stretch
        n = max(1, int(np.ceil(T / dt - 1e-9)))
        t_prof = np.arange(n + 1) * (profile_T / n)
        s = sample(t_prof)
        s[-1] = s_nodes[-1]
        Q = _path_at(W, s_nodes, s)
        Q[-1] = W[-1]
        times = np.arange(n + 1) * dt
        vel, acc = finite_differences(times, Q)
        rv = np.max(np.abs(vel) / vmax) if len(vel) else 0.0
        ra = np.max(np.abs(acc) / amax) if len(acc) else 0.0
        if rv <= safety + 1e-9 and ra <= safety + 1e-9:
            break
        stretch *= max(1.01, rv / safety, np.sqrt(ra / safety))
    return JointTrajectory(times=times, positions=Q)


def finite_differences(times: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocities between samples and accelerations at samples, from rest and back to rest."""
    dt = np.diff(times)[:, None]
    vel = np.diff(Q, axis=0) / dt
    v_ext = np.concatenate([np.zeros((1, Q.shape[1])), vel, np.zeros((1, Q.shape[1]))])
    dt_ext = np.concatenate([dt[:1], 0.5 * (dt[1:] + dt[:-1]), dt[-1:]]) if len(dt) > 1 else np.concatenate([dt, dt])
    acc = np.diff(v_ext, axis=0) / dt_ext
    return vel, acc


def _profile(W: np.ndarray, vmax: np.ndarray, amax: np.ndarray, dt: float):
    """Time-optimal s(t) along the path (s = joint-space arc length), with corner limits."""
    D = np.diff(W, axis=0)
    ds = np.linalg.norm(D, axis=1)
    U = D / ds[:, None]  # unit directions per segment
    with np.errstate(divide="ignore"):
        seg_v = np.min(vmax / np.abs(U), axis=1)  # max s-dot per segment
        seg_a = np.min(amax / np.abs(U), axis=1)  # max s-ddot per segment
    m = len(W)
    x_max = np.empty(m)  # bound on s-dot^2 at the nodes
    x_max[0] = x_max[-1] = 0.0
    for i in range(1, m - 1):
        dU = np.abs(U[i] - U[i - 1])
        v = min(seg_v[i - 1], seg_v[i])
        with np.errstate(divide="ignore", invalid="ignore"):
            k = _CORNER_FRACTION * amax
            by_dt = np.where(dU > 1e-12, k * dt / dU, np.inf)
            by_len = np.where(dU > 1e-12, np.sqrt(k * min(ds[i - 1], ds[i]) / dU), np.inf)
        v = min(v, float(np.min(by_dt)), float(np.min(by_len)))
        x_max[i] = v * v
    x = x_max.copy()
    for i in range(m - 1):  # forward: reachable by accelerating
        x[i + 1] = min(x[i + 1], x[i] + 2 * seg_a[i] * ds[i])
    for i in range(m - 2, -1, -1):  # backward: able to stop
        x[i] = min(x[i], x[i + 1] + 2 * seg_a[i] * ds[i])
    # phases per segment: accelerate, cruise, decelerate; collect (t0, s0, v0, acc, duration)
    phases = []
    t, s_acc = 0.0, 0.0
    for i in range(m - 1):
        a, L = seg_a[i], ds[i]
        xp = min(seg_v[i] ** 2, (2 * a * L + x[i] + x[i + 1]) / 2)
        xp = max(xp, x[i], x[i + 1])
        v0, vp, v1 = np.sqrt(x[i]), np.sqrt(xp), np.sqrt(x[i + 1])
        d1 = (xp - x[i]) / (2 * a)
        d3 = (xp - x[i + 1]) / (2 * a)
        d2 = max(0.0, L - d1 - d3)
        s = s_acc
        for v_start, acc, dur, dist in (
            (v0, a, (vp - v0) / a, d1),
            (vp, 0.0, d2 / vp if vp > 0 else 0.0, d2),
            (vp, -a, (vp - v1) / a, d3),
        ):
            if dur > 0:
                phases.append((t, s, v_start, acc, dur))
                t += dur
                s += dist
        s_acc += L
    ph = np.array(phases) if phases else np.zeros((1, 5))
    s_nodes = np.concatenate([[0.0], np.cumsum(ds)])
    total = t

    def sample(tq: np.ndarray) -> np.ndarray:
        k = np.clip(np.searchsorted(ph[:, 0], tq, side="right") - 1, 0, len(ph) - 1)
        tau = np.clip(tq - ph[k, 0], 0.0, ph[k, 4])
        return np.clip(ph[k, 1] + ph[k, 2] * tau + 0.5 * ph[k, 3] * tau * tau, 0.0, s_nodes[-1])

    return s_nodes, total, sample


def _path_at(W: np.ndarray, s_nodes: np.ndarray, s: np.ndarray) -> np.ndarray:
    k = np.clip(np.searchsorted(s_nodes, s, side="right") - 1, 0, len(W) - 2)
    L = s_nodes[k + 1] - s_nodes[k]
    f = np.clip((s - s_nodes[k]) / np.where(L > 0, L, 1.0), 0.0, 1.0)[:, None]
    return W[k] + f * (W[k + 1] - W[k])


def _dedupe_rows(W: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    keep = [0] + [i for i in range(1, len(W)) if np.max(np.abs(W[i] - W[i - 1])) > tol]
    return W[keep]


__all__ = ["MotionPlanner", "PlanResult", "densify", "finite_differences", "joint_limits", "time_parameterize"]
