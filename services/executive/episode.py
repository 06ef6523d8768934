"""One grasp episode as a state machine: reset, survey, look, plan, (next view, look, plan),
pre-grasp, approach, close, lift, hold and verdict. A failed episode still writes its result."""

from __future__ import annotations

import subprocess
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
import zenoh

from zgrasp.common.geometry import make_transform
from zgrasp.common.keys import Keys
from zgrasp.common.messages import (
    EpisodeEvent,
    EpisodeRequest,
    EpisodeResult,
    FrameRequest,
    GraspPlan,
    GripperCommand,
    GripperResult,
    GroundTruth,
    GroundTruthRequest,
    MoveRequest,
    MoveResult,
    NextView,
    NoGrasp,
    PointCloud,
    SceneInfo,
    SceneReset,
    Verdict,
    VerdictRequest,
)
from zgrasp.common.messages.motion import no_obstacles
from zgrasp.common.messages.selectors import MAX_ALTERNATIVES
from zgrasp.common.recording import EpisodeRecorder, merge_parts
from zgrasp.common.transport import RemoteError, alive_keys, publisher, request, wait_alive
from zgrasp.services.executive.blueprint import episode_blueprint
from zgrasp.services.executive.params import ExecutiveParams
from zgrasp.services.executive.results import new_episode_id, write_result

FLIP_ABOUT_APPROACH = make_transform(np.diag([-1.0, -1.0, 1.0]), np.zeros(3))
GROUND_TRUTH_TIMEOUT_S = 5.0
PLANNING_REFUSALS = ("ik_failure", "collision")   # MoveResult codes of a move refused before the arm moved


def ranked_plans(reply: GraspPlan) -> list[GraspPlan]:
    """Every ranked grasp of a plan as its own GraspPlan, best first (the reply itself when it
    carries no ranked list: the paper's planner and the baselines)."""
    if not reply.grasps:
        return [reply]
    return [reply.model_copy(update={"T_world_tcp": g.T_world_tcp, "width": g.width, "opening": g.opening,
                                     "xoy_angle": g.xoy_angle, "xoz_diff": g.xoz_diff,
                                     "reason": f"ranked grasp {k + 1} of {len(reply.grasps)} ({g.approach}, score "
                                               f"{g.score:.3f}): {reply.reason}"})
            for k, g in enumerate(reply.grasps)]


def ranked_views(reply: NextView) -> list[NextView]:
    """Every ranked candidate view of a next-view reply as its own NextView, best first."""
    if not reply.candidates:
        return [reply]
    return [reply.model_copy(update={"T_world_sensor": c.T_world_sensor, "beta": c.beta, "reason": c.reason})
            for c in reply.candidates]


class EpisodeFailed(Exception):
    def __init__(self, phase: str, reason: str):
        super().__init__(f"{phase}: {reason}")
        self.phase, self.reason = phase, reason


class TokenWatch:
    """The liveliness tokens alive under ``selector``, kept up to date by a subscriber (with history), so
    that a wait ends when the last token appears or goes rather than at the next poll (an episode
    waits twice for the services' recording tokens: polled, that cost ~0.2 s of every episode)."""

    def __init__(self, session: zenoh.Session, selector: str):
        self._alive: set[str] = set()
        self._changed = threading.Condition()
        self._subscriber = session.liveliness().declare_subscriber(selector, self._on_sample, history=True)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self._changed:
            key = str(sample.key_expr)
            if sample.kind == zenoh.SampleKind.PUT:
                self._alive.add(key)
            else:
                self._alive.discard(key)
            self._changed.notify_all()

    def wait(self, keys: list[str], alive: bool, timeout_s: float) -> list[str]:
        """Wait until every key in ``keys`` is alive (or, ``alive=False``, gone); those not so after ``timeout_s``."""
        with self._changed:
            self._changed.wait_for(lambda: all((k in self._alive) == alive for k in keys), timeout_s)
            return [k for k in keys if (k in self._alive) != alive]


def back_off(offset_m: float) -> np.ndarray:
    """TCP-frame transform ``offset_m`` back along the approach (the TCP's -z): ``T_grasp @ back_off(d)``."""
    return make_transform(np.eye(3), np.array([0.0, 0.0, -offset_m]))


@dataclass
class EpisodeContext:
    session: zenoh.Session
    keys: Keys
    params: ExecutiveParams
    recorder: EpisodeRecorder

    def __post_init__(self):
        self.publish_event = publisher(self.session, self.keys.executive_events)
        self.recording_tokens = TokenWatch(self.session, self.keys.recording("*"))


@dataclass
class Episode:
    ctx: EpisodeContext
    req: EpisodeRequest
    episode_id: str = ""
    phase_times_s: dict[str, float] = field(default_factory=dict)
    views_used: int = 0
    plan: GraspPlan | None = None
    ground_truth: dict[str, dict] = field(default_factory=dict)

    def __post_init__(self):
        self.episode_id = self.req.episode_id or new_episode_id(self.req.object, self.req.seed)
        self.runs_dir = Path(self.req.runs_dir)  # checked and placed by the service
        self.episode_dir = self.runs_dir / self.episode_id
        self.start_wall_s = time.time()
        self.verdict: Verdict | None = None
        self._blocked = False    # an approach of the current view's cloud was blocked (see _reach_grasp)
        self._last_cloud_pose: np.ndarray | None = None   # T_world_sensor of the last cloud planned on
        self._obstacles = no_obstacles()   # what the last plan saw above the table: free moves keep clear of it

    # -- the episode ---------------------------------------------------------------------------
    def run(self) -> EpisodeResult:
        failure = EpisodeFailed("", "")
        self._begin_recording()
        try:
            self._preflight()
            self._phases()
        except EpisodeFailed as e:
            failure = e
        except RemoteError as e:
            failure = EpisodeFailed(getattr(self, "_phase", "unknown"), f"{e.code}: {e.message}")
        success = failure.phase == "" and self.verdict is not None and self.verdict.held
        if failure.phase == "" and not success:
            failure = EpisodeFailed("verdict", self.verdict.reason if self.verdict else "no verdict")
        self._event("done", "success" if success else f"failed in {failure.phase}: {failure.reason}")
        self.ctx.recorder.log("verdict", rr.TextLog(("HELD" if success else "NOT HELD") + f" {failure.reason}".rstrip()))
        recording = self._end_recording()
        result = EpisodeResult(
            episode_id=self.episode_id, object=self.req.object, seed=self.req.seed, planner=self.req.planner,
            success=success, views_used=self.views_used, failure_reason=failure.reason, failure_phase=failure.phase,
            phase_times_s=self.phase_times_s, plan=self.plan.header_fields() if self.plan else {},
            verdict=self.verdict.header_fields() if self.verdict else {}, recording=recording,
            wall_time_s=time.time() - self.start_wall_s, ground_truth=self.ground_truth,
        )
        write_result(self.runs_dir, result)
        return result

    def _phases(self) -> None:
        p = self.ctx.params
        self._timed("reset", self._reset)
        self._record_ground_truth("reset")
        self._timed("open", lambda: self._gripper(GripperCommand(action="open")))
        survey = self._survey_pose()
        self._timed("survey", lambda: self._move(survey, "sensor", "free", p.free_speed_scale))
        T_grasp = self._plan_and_reach()
        closed = self._close()
        while self._look_again_after(closed):
            T_grasp = self._look_again_after_empty_close(T_grasp)
            closed = self._close()
        lift = make_transform(np.eye(3), np.array([0.0, 0.0, p.lift_m])) @ T_grasp
        self._timed("lift", lambda: self._lift(lift))
        self.verdict = self._timed("verdict", self._judge)

    # -- phases --------------------------------------------------------------------------------
    def _lift(self, T_lift: np.ndarray) -> None:
        """Straight up to ``T_lift``; when the arm refuses that line before moving (an IK branch
        change on the way, or its links meeting each other or the table), the same pose by a free
        move, whose path the arm chooses clear of the table and itself (``lift_free_when_refused``)."""
        p = self.ctx.params
        straight = self._move(T_lift, "tcp", "linear", p.approach_speed_scale, contact=True, raise_on_fail=False)
        if straight.ok:
            return
        if not (p.lift_free_when_refused and straight.code in PLANNING_REFUSALS):
            raise EpisodeFailed(self._phase, f"{straight.code}: {straight.reason}")
        self._event("lift", f"the straight lift refused ({straight.code}: {straight.reason}): lifting by a free move")
        self._move(T_lift, "tcp", "free", p.approach_speed_scale, contact=True)

    def _survey_pose(self) -> np.ndarray:
        """The first view's sensor pose: the request's, else the survey view of the parameters."""
        if self.req.survey_pose is not None:
            return np.asarray(self.req.survey_pose, float)
        return self.ctx.params.survey_view()

    def _preflight(self) -> None:
        self._phase = "preflight"
        keys = [self.ctx.keys.alive(s) for s in self.ctx.params.required_services]
        missing = wait_alive(self.ctx.session, keys, self.ctx.params.service_wait_s)
        if missing:
            names = ", ".join(k.rsplit("/", 1)[-1] for k in missing)
            raise EpisodeFailed("preflight", f"required services not running: {names} (start them with `grasp up`)")

    def _reset(self) -> SceneInfo:
        info = request(self.ctx.session, self.ctx.keys.sim("reset"), SceneReset(object=self.req.object, seed=self.req.seed),
                       SceneInfo, timeout_s=self.ctx.params.reset_timeout_s)
        self.ctx.recorder.log("scene", rr.TextLog(f"object {info.object} seed {info.seed}"))
        return info

    def _max_views(self) -> int:
        p = self.ctx.params
        return min(self.req.max_views, p.max_views) if self.req.max_views else p.max_views

    def _plan_and_reach(self, first_view: int = 0) -> np.ndarray:
        """Look and plan from views ``first_view`` .. ``max_views`` - 1, and reach the grasp. When the
        arm refuses a grasp or a next view, the planner is asked for its next best answer on the same
        cloud (``max_alternatives`` times a view); after a blocked approach the next view looks again
        from the same pose (:meth:`_look_again_from`). Returns the TCP pose reached, ready to close."""
        p = self.ctx.params
        max_views = self._max_views()
        refusals: list[str] = []
        for view in range(first_view, max_views):
            self.views_used = view + 1
            header = self._timed("look", lambda: request(self.ctx.session, self.ctx.keys.camera_capture, FrameRequest(seq=view),
                                                         PointCloud, timeout_s=p.capture_timeout_s))
            self._last_cloud_pose = np.asarray(header.T_world_sensor)
            self._record_ground_truth("look")   # the object as this cloud saw it (a first try may have moved it)
            self._blocked = False
            if not self._answer_from_view(header.seq, view, max_views, refusals):
                raise EpisodeFailed(self._phase, "; ".join(refusals))
            if self._reached is not None:
                return self._reached
            if self._blocked:
                self._look_again_from(self._last_cloud_pose, view + 1 < max_views, refusals)
        raise EpisodeFailed("plan", "no views left")

    def _close(self) -> GripperResult:
        p = self.ctx.params
        closed = self._timed("close", lambda: self._gripper(GripperCommand(action="close", force_n=p.close_force_n)))
        self._record_ground_truth("close")
        if not closed.object_detected:
            self._event("close", "gripper closed on nothing")
        return closed

    def _look_again_after(self, closed: GripperResult) -> bool:
        """Whether to look again after this close: it closed on nothing, ``look_again_after_empty_close``
        is on and a view is left."""
        return (not closed.object_detected and self.ctx.params.look_again_after_empty_close
                and self.views_used < self._max_views())

    def _look_again_after_empty_close(self, T_grasp: np.ndarray) -> np.ndarray:
        """The gripper closed on nothing at ``T_grasp``: open, back out along the approach to the
        pre-grasp, return the sensor to where the last cloud was taken and plan and reach from
        there as the next view (the object may have been pushed or knocked over). Returns the TCP
        pose reached."""
        p = self.ctx.params
        self._event("look_again", "the gripper closed on nothing: backing out to look again")
        self._timed("open", lambda: self._gripper(GripperCommand(action="open")))
        self._timed("approach", lambda: self._move(T_grasp @ back_off(p.pregrasp_offset_m), "tcp", "linear",
                                                   p.approach_speed_scale, raise_on_fail=False))
        self._look_again_from(self._last_cloud_pose, True, [])
        return self._plan_and_reach(first_view=self.views_used)

    def _look_again_from(self, T_world_sensor: np.ndarray, view_left: bool, refusals: list[str]) -> None:
        """After a blocked approach: the sensor back where the last cloud was taken, to look again
        (the scene may have changed), or the episode fails when no view is left."""
        if not view_left:
            raise EpisodeFailed("approach", f"{'; '.join(refusals)}; the object may have moved and no view is "
                                            "left to look again")
        self._event("look_again", "an approach was blocked: looking again from the same pose")
        moved = self._timed("next_view", lambda: self._move(T_world_sensor, "sensor", "free", self.ctx.params.free_speed_scale,
                                                            raise_on_fail=False))
        if not moved.ok:
            raise EpisodeFailed("next_view", f"back to the last view {moved.code}: {moved.reason}")

    def _answer_from_view(self, seq: int, view: int, max_views: int, refusals: list[str]) -> bool:
        """Act on the planner's answers for one cloud: True once a grasp is reached, the sensor
        is at the next view or an approach was blocked; False when every answer was refused. The ranked grasps of one reply
        are tried in order with the arm's feedback, then the ranked next views until the arm
        reaches one; only then is the planner asked for its next answer (``alternative`` = how
        many answers the arm has refused so far)."""
        p = self.ctx.params
        self._reached = None
        alternative = 0
        for _ in range(p.max_alternatives + 1):
            if alternative > MAX_ALTERNATIVES:
                break   # the planner ranks no more answers on one cloud
            reply = self._timed("plan", lambda: self._plan(seq, view, max_views, alternative))
            if isinstance(reply, (GraspPlan, NextView)):
                self._obstacles = reply.obstacles
            if isinstance(reply, NoGrasp) or (isinstance(reply, NextView) and view + 1 == max_views):
                refused = f" (after the arm refused: {'; '.join(refusals)})" if refusals else ""
                raise EpisodeFailed("plan", reply.reason + refused)
            if isinstance(reply, GraspPlan):
                for ranked in ranked_plans(reply):
                    alternative += 1
                    self._timed("open", lambda: self._gripper(GripperCommand(action="open", width_m=ranked.opening)))
                    self._reached = self._reach_grasp(np.asarray(ranked.T_world_tcp), refusals)
                    if self._reached is not None:
                        self.plan = ranked
                        return True
                    if self._blocked:
                        return True     # the cloud may no longer show the scene: look again
                continue
            for candidate in ranked_views(reply):
                alternative += 1
                self._event("next_view", f"beta={candidate.beta:.3f} rad: {candidate.reason}")
                moved = self._timed("next_view", lambda: self._move(np.asarray(candidate.T_world_sensor), "sensor", "free",
                                                                    p.free_speed_scale, raise_on_fail=False))
                if moved.ok:
                    return True
                self._refused(refusals, f"next view {moved.code}: {moved.reason}")
        return False

    def _plan(self, seq: int, view: int, max_views: int, alternative: int = 0):
        return request(self.ctx.session, self.ctx.keys.planner_plan, PointCloud(points=np.zeros((0, 3), np.float32), seq=seq),
                       (GraspPlan, NextView, NoGrasp), timeout_s=self.ctx.params.plan_timeout_s,
                       parameters={"view_index": view, "max_views": max_views, "planner": self.req.planner,
                                   "alternative": alternative})

    def _reach_grasp(self, T_grasp: np.ndarray, refusals: list[str]) -> np.ndarray | None:
        """Pre-grasp, then the straight approach; the TCP pose reached, or None (reasons appended).

        A parallel-jaw grasp may also be taken turned 180 deg about its approach: the twin that keeps
        the wrist camera (on the hand's +x side) higher goes first."""
        p = self.ctx.params
        twins = sorted((T_grasp, T_grasp @ FLIP_ABOUT_APPROACH), key=lambda T: -T[2, 0])
        for candidate in twins:
            back = self._reach_pregrasp(candidate, refusals)
            if back is None:
                continue
            approach = self._timed("approach", lambda: self._move(candidate, "tcp", "linear", p.approach_speed_scale,
                                                                  contact=True, raise_on_fail=False,
                                                                  avoid=p.approach_avoids_obstacles))
            if approach.ok:
                return candidate
            self._refused(refusals, f"approach {approach.code}: {approach.reason}")
            if approach.code == "execution_failed" and p.look_again_after_blocked_approach:
                self._blocked = True
                self._timed("approach", lambda: self._move(candidate @ back, "tcp", "linear", p.approach_speed_scale,
                                                           raise_on_fail=False))
                return None
        return None

    def _reach_pregrasp(self, T_grasp: np.ndarray, refusals: list[str]) -> np.ndarray | None:
        """Move to the pre-grasp of ``T_grasp``, ``pregrasp_offset_m`` back along its approach, or,
        when the arm has no IK solution there, ``pregrasp_near_offset_m`` back (a pre-grasp on the
        robot's side of the object can fall inside the arm's inner workspace, around its base, where
        the grasp itself does not). Returns the back-off transform reached, or None (reasons appended)."""
        p = self.ctx.params
        offsets = [p.pregrasp_offset_m] + ([p.pregrasp_near_offset_m] if p.pregrasp_near_offset_m > 0 else [])
        for offset in offsets:
            back = back_off(offset)
            pre = self._timed("pregrasp", lambda: self._move(T_grasp @ back, "tcp", "free", p.free_speed_scale,
                                                             raise_on_fail=False,
                                                             then=T_grasp if p.approach_avoids_obstacles else None))
            if pre.ok:
                return back
            self._refused(refusals, f"pregrasp {pre.code}: {pre.reason}")
            if pre.code != "unreachable":
                return None
        return None

    def _judge(self) -> Verdict:
        p = self.ctx.params
        return request(self.ctx.session, self.ctx.keys.sim("verdict"), VerdictRequest(hold_s=p.hold_s, min_lift_m=p.min_lift_m),
                       Verdict, timeout_s=p.move_timeout_s)

    def _record_ground_truth(self, label: str) -> None:
        """Evaluation only: where the object truly is (the sim's ground truth), kept in the result."""
        try:
            truth = request(self.ctx.session, self.ctx.keys.sim("ground_truth"), GroundTruthRequest(), GroundTruth,
                            timeout_s=self.ctx.params.ground_truth_timeout_s)
        except RemoteError as e:  # a backend without ground truth (real hardware): the result goes without
            self._event(label, f"no ground truth: {e.code}")
            return
        self.ground_truth[label] = truth.header_fields()

    # -- service calls -------------------------------------------------------------------------
    def _move_request(self, T: np.ndarray, frame: str, motion: str, speed: float, contact: bool,
                      then: np.ndarray | None = None, avoid: bool = False) -> MoveRequest:
        """A move of ``frame`` to ``T``; a free move (its path is the arm's to choose) keeps clear of
        what the last plan saw above the table (``free_moves_avoid_obstacles``), as does a move with
        ``avoid`` (a grasp's straight approach: the arm's links, the hand excepted); ``then``: where
        the arm goes on to in a straight line (a pre-grasp's grasp)."""
        avoid = avoid or (motion == "free" and self.ctx.params.free_moves_avoid_obstacles)
        return MoveRequest(target=T.tolist(), frame=frame, motion=motion, speed_scale=speed, allow_contact=contact,
                           obstacles=self._obstacles if avoid else no_obstacles(),
                           then_linear_to=None if then is None else np.asarray(then).tolist())

    def _move(self, T: np.ndarray, frame: str, motion: str, speed: float, contact: bool = False,
              raise_on_fail: bool = True, then: np.ndarray | None = None, avoid: bool = False) -> MoveResult:
        msg = self._move_request(T, frame, motion, speed, contact, then, avoid)
        result = request(self.ctx.session, self.ctx.keys.arm_move, msg, MoveResult, timeout_s=self.ctx.params.move_timeout_s)
        if raise_on_fail and not result.ok:
            raise EpisodeFailed(self._phase, f"{result.code}: {result.reason}")
        return result

    def _gripper(self, cmd: GripperCommand) -> GripperResult:
        result = request(self.ctx.session, self.ctx.keys.gripper_command, cmd, GripperResult,
                         timeout_s=self.ctx.params.move_timeout_s)
        if not result.ok:
            raise EpisodeFailed(self._phase, result.reason)
        return result

    # -- bookkeeping ---------------------------------------------------------------------------
    def _timed(self, phase: str, fn):
        self._phase = phase
        self._event(phase, "start")
        t0 = time.perf_counter()
        try:
            return fn()
        finally:
            self.phase_times_s[phase] = self.phase_times_s.get(phase, 0.0) + time.perf_counter() - t0

    def _refused(self, refusals: list[str], why: str) -> None:
        """What the arm refused, kept for the failure reason and logged as it happens (a refusal
        the episode recovers from would otherwise leave no trace in the recording)."""
        refusals.append(why)
        self._event("refused", why)

    def _event(self, phase: str, detail: str) -> None:
        self.ctx.publish_event(EpisodeEvent(episode_id=self.episode_id, phase=phase, detail=detail,
                                            t_s=time.time() - self.start_wall_s))
        self.ctx.recorder.log("events", rr.TextLog(f"{phase}: {detail}"))

    def _begin_recording(self) -> None:
        self.episode_dir.mkdir(parents=True, exist_ok=True)
        self.ctx.publish_event(EpisodeEvent(
            episode_id=self.episode_id, phase="begin", recording_id=str(uuid.uuid4()), start_wall_s=self.start_wall_s,
            object=self.req.object, seed=self.req.seed, planner=self.req.planner))
        live = set(alive_keys(self.ctx.session, self.ctx.keys.alive_all))
        self._recorders = [s for s in self.ctx.params.recorded_services if self.ctx.keys.alive(s) in live]
        self.ctx.recording_tokens.wait([self.ctx.keys.recording(s) for s in self._recorders], True,
                                       self.ctx.params.recording_wait_s)
        self.ctx.recorder.with_stream(lambda rec: rec.send_blueprint(episode_blueprint()))

    def _end_recording(self) -> str:
        self.ctx.publish_event(EpisodeEvent(episode_id=self.episode_id, phase="end", t_s=time.time() - self.start_wall_s))
        self.ctx.recording_tokens.wait([self.ctx.keys.recording(s) for s in self._recorders], False,
                                       self.ctx.params.recording_wait_s)
        try:
            return str(merge_parts(self.episode_dir))
        except (OSError, subprocess.CalledProcessError) as e:
            return f"(no recording: {e})"
