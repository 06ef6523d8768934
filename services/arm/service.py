"""The arm service: ``…/arm/move`` (MoveRequest -> MoveResult) and ``…/arm/joint_states``.

A move: IK of the target (TCP, or the depth sensor through the hand-eye transform), a
collision-checked joint path (free or linear), a time parameterisation under the joint limits,
execution on the backend (the sim's hardware keys), and a check of where the arm ended by
forward kinematics of the joints the backend reports. Failures are replies, never crashes:
``MoveResult(ok=False, code=...)`` with code ``unreachable``, ``ik_failure``, ``collision``,
``execution_failed`` or ``timeout``; a request that does not decode gets an error reply with
code ``bad_request``.

Run: ``grasp serve arm --robot sim0`` or ``python -m zgrasp.services.arm.service``.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np

from zgrasp.common.backends import exit_on_backend_error
from zgrasp.common.gripper import GripperSpec, load_gripper_spec
from zgrasp.common.messages import JointState, JointTrajectory, MoveRequest, MoveResult
from zgrasp.common.messages.fields import as_array
from zgrasp.common.robot_model import RobotModel, load_robot_model
from zgrasp.common.service_runtime import ServiceRuntime, run_service
from zgrasp.common.transport import RemoteError, publisher, serve, subscribe
from zgrasp.services.arm.backend import ArmBackend, positions_in_model_order
from zgrasp.services.arm.backends import ArmContext, make_arm_backend
from zgrasp.services.arm.collision import CollisionModel
from zgrasp.services.arm.ik import ArmKinematics, pose_error
from zgrasp.services.arm.params import ArmParams
from zgrasp.services.arm.trajectory import MotionPlanner, joint_limits, time_parameterize

log = logging.getLogger("zgrasp.arm")


class ArmService:
    """Moves on request; talks to the hardware only through its backend (usable without Zenoh)."""

    def __init__(self, model: RobotModel, gripper: GripperSpec, params: ArmParams, backend: ArmBackend,
                 recorder=None):
        self.model = model
        self.params = params
        self.backend = backend
        self.kin = ArmKinematics(model, params)
        self.collision = CollisionModel(model, gripper, params, self.kin)
        self.planner = MotionPlanner(self.kin, self.collision, params)
        # zgrasp.common.recording.EpisodeRecorder (or anything with .active and .with_stream(fn(rec)))
        self.recorder = recorder
        self._lock = threading.Lock()

    def frame_transform(self, frame: str) -> np.ndarray:
        return self.model.T_flange_sensor if frame == "sensor" else self.model.T_flange_tcp

    def move(self, req: MoveRequest) -> MoveResult:
        with self._lock:  # one move at a time
            t0 = time.monotonic()
            result = self._move(req)
            if not result.duration_s:
                result.duration_s = time.monotonic() - t0
            log.info("move %s/%s -> %s %s", req.frame, req.motion, result.code, result.reason)
            return result

    def _move(self, req: MoveRequest) -> MoveResult:
        p = self.params
        T_goal = as_array(req.target)
        T_flange_frame = self.frame_transform(req.frame)
        # 1. reachable at all? (needs no hardware)
        first = self.kin.solve(T_goal, seed=np.asarray(self.model.home_joints_rad), T_flange_frame=T_flange_frame)
        if first.code == "unreachable":
            return _fail("unreachable", f"{req.frame} target: {first.reason}")
        # 2. where the arm is
        try:
            q0 = positions_in_model_order(self.backend.joint_state(), self.model)
        except RemoteError as e:
            return _fail("timeout" if e.code == "no_reply" else "execution_failed", f"no joint state from the arm backend: {e}")
        except ValueError as e:
            return _fail("execution_failed", f"bad joint state from the arm backend: {e}")
        # 3. path and timing
        not_finite = int((~np.isfinite(req.obstacles).all(axis=1)).sum())
        if not_finite:
            return _fail("bad_request", f"obstacles: {not_finite} of {len(req.obstacles)} points are not finite")
        obstacles = self.collision.outside_arm(req.obstacles, q0)
        then = None if req.then_linear_to is None else as_array(req.then_linear_to)
        plan = self.planner.plan(q0, T_goal, T_flange_frame, motion=req.motion, allow_contact=req.allow_contact,
                                 points=obstacles, then_linear_to=then)
        if not plan.ok:
            return _fail(plan.code, plan.reason)
        vmax, amax = joint_limits(self.model, p, req.speed_scale)
        traj = time_parameterize(plan.waypoints, vmax, amax, p.trajectory_dt_s, safety=p.limit_safety)
        duration = float(traj.times[-1])
        if duration > p.move_timeout_s:
            return _fail("timeout", f"the trajectory would take {duration:.1f} s, over move_timeout_s = {p.move_timeout_s} s")
        if self.recorder is not None and self.recorder.active:
            target = T_goal if req.frame == "tcp" else None
            try:
                self.recorder.with_stream(lambda rec: log_trajectory(rec, traj, self.model, target=target,
                                                                     obstacles=obstacles))
            except Exception:  # a recording problem never fails a move
                log.exception("logging the trajectory failed")
        # 4. execute
        try:
            res = self.backend.execute(traj, timeout_s=duration + p.execute_timeout_margin_s)
        except RemoteError as e:
            code = "timeout" if e.code == "no_reply" else "execution_failed"
            return _fail(code, f"executing a {duration:.2f} s trajectory: {e}", waypoints=len(traj.times))
        if not res.ok:
            return _fail("execution_failed", res.reason or "the backend did not finish the trajectory",
                         waypoints=len(traj.times), duration_s=res.duration_s)
        # 5. verify where it ended, by FK of the joints the backend reports
        q_final = np.asarray(res.final_positions, float)
        if q_final.shape != (len(self.model.joint_names),):
            return _fail("execution_failed", f"backend reported {q_final.shape} final joints", waypoints=len(traj.times))
        T_reached = self.kin.flange_pose(q_final) @ T_flange_frame
        dp, da = pose_error(T_reached, T_goal)
        ok = dp <= p.arrival_position_tolerance_m and da <= p.arrival_angle_tolerance_rad
        return MoveResult(
            ok=ok, code="ok" if ok else "execution_failed",
            reason="" if ok else f"arrived {dp * 1e3:.1f} mm / {np.degrees(da):.2f} deg from the target "
                                 f"(tolerance {p.arrival_position_tolerance_m * 1e3:.1f} mm / "
                                 f"{np.degrees(p.arrival_angle_tolerance_rad):.2f} deg)",
            position_error_m=dp, angle_error_rad=da, duration_s=res.duration_s or duration, waypoints=len(traj.times),
        )


def _fail(code: str, reason: str, waypoints: int = 0, duration_s: float = 0.0) -> MoveResult:
    return MoveResult(ok=False, code=code, reason=reason, waypoints=waypoints, duration_s=duration_s)


def log_trajectory(rec, traj: JointTrajectory, model: RobotModel, entity: str = "/arm/trajectory",
                   target: np.ndarray | None = None, coordinate_frame: str | None = None,
                   obstacles: np.ndarray | None = None) -> None:
    """Draw a trajectory's TCP path (world frame) as a LineStrips3D at ``{entity}/tcp_path``, its end
    point, the target TCP position when given, and the obstacle points the move kept clear of (at
    ``{entity}/obstacles``, cleared when it had none). ``rec`` is a ``rerun.RecordingStream`` (None:
    no-op); ``coordinate_frame`` names the Rerun transform frame the points are in (e.g. "world")."""
    if rec is None:
        return
    import rerun as rr

    if not entity.startswith("/arm"):
        raise ValueError(f"arm entity paths start with /arm, got {entity!r}")
    kin = ArmKinematics(model)
    F = kin.link_frames(np.asarray(traj.positions, float))[:, -1] @ model.T_flange_tcp
    pts = F[:, :3, 3]
    items = {
        f"{entity}/tcp_path": rr.LineStrips3D([pts], radii=0.002, colors=[[255, 160, 0]]),
        f"{entity}/tcp_end": rr.Points3D(pts[-1:], radii=0.006, colors=[[255, 80, 0]]),
    }
    if target is not None:
        items[f"{entity}/target"] = rr.Points3D(np.asarray(target, float)[None, :3, 3], radii=0.008, colors=[[0, 200, 80]])
    if obstacles is not None:
        items[f"{entity}/obstacles"] = rr.Points3D(np.asarray(obstacles, np.float32).reshape(-1, 3), radii=0.004,
                                                   colors=[[200, 60, 200]])
    for path, archetype in items.items():
        rec.log(path, archetype)
        if coordinate_frame:
            rec.log(path, rr.CoordinateFrame(coordinate_frame))


class _JointStateRelay:
    """Republishes the backend's joint states; polls the backend when its stream is quiet."""

    def __init__(self, backend: ArmBackend, publish, rate_hz: float):
        self.backend = backend
        self.publish = publish
        self.period = 1.0 / rate_hz
        self._last = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, name="arm-joint-state-poll", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def on_state(self, msg: JointState) -> None:
        self._last = time.monotonic()
        self.publish(msg)

    def _poll(self) -> None:
        failures = 0
        while not self._stop.wait(self.period if failures == 0 else min(5.0, self.period * 2 ** failures)):
            if time.monotonic() - self._last < 2 * self.period:
                continue
            try:
                self.publish(self.backend.joint_state())
                failures = 0
            except Exception as e:  # the sim may be down: keep trying, quietly
                if failures == 0:
                    log.warning("polling joint states: %s", e)
                failures = min(failures + 1, 6)


@dataclass
class _RunningArm:
    """What ``start_arm`` declared; ``close`` stops the relay and undeclares the keys."""

    relay: "_JointStateRelay"
    declarations: tuple

    def close(self) -> None:
        self.relay.stop()
        for declaration in self.declarations:
            declaration.undeclare()


def start_arm(rt: ServiceRuntime, params: ArmParams) -> _RunningArm:
    """Declare the arm's keys on ``rt`` and start relaying joint states."""
    model = load_robot_model()
    backend = make_arm_backend(ArmContext(rt.session, rt.keys, params, model))
    service = ArmService(model, load_gripper_spec(), params, backend, recorder=rt.recorder)
    relay = _JointStateRelay(backend, publisher(rt.session, rt.keys.arm_joint_states), params.joint_state_rate_hz)
    declarations = (subscribe(rt.session, rt.keys.sim("joint_states"), JointState, relay.on_state),
                    serve(rt.session, rt.keys.arm_move, MoveRequest, service.move, name="arm/move"))
    relay.start()
    rt.log.info("serving %s, publishing %s", rt.keys.arm_move, rt.keys.arm_joint_states)
    return _RunningArm(relay, declarations)


def _run(argv: list[str] | None = None) -> int:
    return run_service("arm", "the arm service: IK, trajectories, execution", ArmParams, start_arm, argv)


main = exit_on_backend_error(_run, "grasp serve arm")


if __name__ == "__main__":
    sys.exit(main())
