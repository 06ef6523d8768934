"""The sim as a service: hardware-level Zenoh keys in front of one :class:`SimWorld`.

SAPIEN is not thread-safe and Zenoh callbacks arrive on Zenoh's threads, so one worker thread owns
the world and runs jobs from a queue; each queryable callback submits a job and waits for it.
Run: ``grasp serve sim [--robot sim0] [--params PARAMS.toml] [--set name=value] [--no-render]``.
"""

from __future__ import annotations

import logging
import queue
import sys
import threading
import time
from concurrent.futures import Future
from typing import Callable, TypeVar

from zgrasp.common.keys import Keys
from zgrasp.common.messages import (
    DepthFrame,
    ExecutionResult,
    FrameRequest,
    GripperDrive,
    GripperState,
    GroundTruth,
    GroundTruthRequest,
    JointState,
    JointTrajectory,
    Message,
    SceneInfo,
    SceneReset,
    StateRequest,
    Verdict,
    VerdictRequest,
)
from zgrasp.common.messages.fields import as_array
from zgrasp.common.recording import EpisodeRecorder
from zgrasp.common.service_runtime import ServiceRuntime, run_service
from zgrasp.common.transport import RemoteError, publisher, serve
from zgrasp.services.sim.params import SimParams
from zgrasp.services.sim.rerun_log import log_scene, log_truth, log_verdict

log = logging.getLogger("zgrasp.sim.service")
T = TypeVar("T")


class WorldWorker:
    """One thread that builds and owns the world; everything touching it runs here, in order."""

    def __init__(self, make_world: Callable[[], object]):
        self._jobs: queue.Queue = queue.Queue()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self.world = None
        self._thread = threading.Thread(target=self._run, args=(make_world,), name="sim-world", daemon=True)
        self._thread.start()

    def _run(self, make_world: Callable[[], object]) -> None:
        try:
            self.world = make_world()
        except BaseException as e:  # reported by wait_ready
            self._error = e
            self._ready.set()
            return
        self._ready.set()
        while True:
            item = self._jobs.get()
            if item is None:
                return
            fn, fut = item
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(fn(self.world))
            except BaseException as e:
                fut.set_exception(e)

    def wait_ready(self, timeout_s: float | None = None) -> None:
        if not self._ready.wait(timeout_s):
            raise TimeoutError("the sim world did not start in time")
        if self._error is not None:
            raise RuntimeError(f"the sim world failed to start: {self._error}") from self._error

    def call(self, fn: Callable[[object], T]) -> T:
        fut: Future = Future()
        self._jobs.put((fn, fut))
        return fut.result()

    def stop(self) -> None:
        self._jobs.put(None)
        self._thread.join(timeout=10)


class SimService:
    """Declares the sim's keys on ``session`` for robot ``robot`` and serves them from ``worker``."""

    def __init__(self, session, robot: str, worker: WorldWorker, recorder: EpisodeRecorder | None = None,
                 params=None):
        self.keys = Keys(robot)
        self.session = session
        self.worker = worker
        self.recorder = recorder or EpisodeRecorder("sim")
        self.params = params
        k = self.keys.sim
        self.pub_joints = publisher(session, k("joint_states"))
        self.pub_gripper = publisher(session, k("gripper/state"))
        worker.call(self._attach_observer)
        self.queryables = [
            serve(session, k("depth"), FrameRequest, self._on_depth, "sim/depth"),
            serve(session, k("arm/execute"), JointTrajectory, self._on_execute, "sim/arm/execute"),
            serve(session, k("arm/state"), StateRequest, self._on_arm_state, "sim/arm/state"),
            serve(session, k("gripper/drive"), GripperDrive, self._on_gripper_drive, "sim/gripper/drive"),
            serve(session, k("gripper/state"), StateRequest, self._on_gripper_state, "sim/gripper/state"),
            serve(session, k("reset"), SceneReset, self._on_reset, "sim/reset"),
            serve(session, k("ground_truth"), GroundTruthRequest, self._on_ground_truth, "sim/ground_truth"),
            serve(session, k("verdict"), VerdictRequest, self._on_verdict, "sim/verdict"),
        ]

    # --- plumbing ------------------------------------------------------------------------------------
    def _attach_observer(self, world) -> None:
        world.observer = self._publish_states

    def _publish_states(self, world) -> None:
        try:
            self.pub_joints(world.joint_state())
            self.pub_gripper(world.gripper_state())
        except Exception:  # never let publishing break a command
            log.exception("publishing states failed")

    def _run(self, fn: Callable[[object], Message], publish_after: bool = False) -> Message:
        from zgrasp.services.sim.world import SimError  # sapien is imported by the worker's world

        def job(world):
            try:
                return fn(world)
            finally:
                if publish_after:
                    self._publish_states(world)

        try:
            return self.worker.call(job)
        except SimError as e:
            raise RemoteError(e.code, str(e)) from None
        except KeyError as e:
            raise RemoteError("bad_request", str(e)) from None

    # --- handlers -------------------------------------------------------------------------------------
    def _on_depth(self, req: FrameRequest) -> DepthFrame:
        return self._run(lambda w: w.capture())

    def _on_execute(self, req: JointTrajectory) -> ExecutionResult:
        result = self._run(lambda w: w.execute(req.times, req.positions), publish_after=True)
        self._log(lambda rec, truth: log_truth(rec, truth))
        return result

    def _on_arm_state(self, req: StateRequest) -> JointState:
        return self._run(lambda w: w.joint_state())

    def _on_gripper_drive(self, req: GripperDrive) -> GripperState:
        return self._run(lambda w: w.drive_gripper(req.width_m, req.force_n, req.settle_s), publish_after=True)

    def _on_gripper_state(self, req: StateRequest) -> GripperState:
        return self._run(lambda w: w.gripper_state())

    def _on_reset(self, req: SceneReset) -> SceneInfo:
        pose = as_array(req.pose) if req.pose is not None else None
        info = self._run(lambda w: w.reset(req.object, req.seed, pose), publish_after=True)
        self._log(lambda rec, truth: log_scene(rec, self.params, truth))
        return info

    def _on_ground_truth(self, req: GroundTruthRequest) -> GroundTruth:
        return self._run(lambda w: w.ground_truth())

    def _on_verdict(self, req: VerdictRequest) -> Verdict:
        verdict = self._run(lambda w: w.verdict(req.hold_s, req.min_lift_m), publish_after=True)
        self._log(lambda rec, truth: log_verdict(rec, verdict, truth))
        return verdict

    def _log(self, write: Callable) -> None:
        """Log with the current ground truth, only while an episode is being recorded."""
        if self.recorder.active and self.params is not None:
            truth = self._run(lambda w: w.ground_truth())
            self.recorder.with_stream(lambda rec: write(rec, truth))

    def close(self) -> None:
        for q in self.queryables:
            q.undeclare()


class RunningSim:
    """The sim's world thread and its keys, closed in that order's reverse."""

    def __init__(self, rt: ServiceRuntime, params: SimParams):
        self.worker = WorldWorker(lambda: make_world(params))
        try:
            self.worker.wait_ready()
        except (RuntimeError, TimeoutError) as e:
            print(f"grasp serve sim: {e}", file=sys.stderr)
            raise SystemExit(1) from None
        self.service = SimService(rt.session, rt.keys.robot, self.worker, rt.recorder, params)
        log.info("serving %s", self.service.keys.sim("*"))

    def close(self) -> None:
        log.info("shutting down")
        self.service.close()
        self.worker.stop()


def make_world(params: SimParams):
    """The world, with its first picture taken (with ``depth_renderer = "sapien"`` that builds the
    render pipelines, seconds through lavapipe), paid now."""
    from zgrasp.services.sim.world import SimWorld

    t0 = time.perf_counter()
    world = SimWorld(params, render=params.render)
    if world.camera is not None:
        world.capture()
    log.info("world ready in %.1f s (depth renderer: %s)", time.perf_counter() - t0,
             params.depth_renderer if params.render else "off")
    return world


def main(argv: list[str] | None = None) -> int:
    # `--no-render` is the older spelling of `--set render=false`
    argv = [a for arg in (sys.argv[1:] if argv is None else argv)
            for a in (("--set", "render=false") if arg == "--no-render" else (arg,))]
    return run_service("sim", "the SAPIEN world behind hardware-level Zenoh keys (--no-render: physics only)",
                       SimParams, RunningSim, argv)


if __name__ == "__main__":
    sys.exit(main())
