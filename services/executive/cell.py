"""The episode where there is no simulator, and the dry run.

The sim's scene reset, ground truth and physics verdict are optional capabilities, discovered by
the sim's liveliness token (``…/alive/sim``) once ``required_services`` leaves the sim out (a real
cell's ``config/executive.toml``: ``required_services = ["camera", "planner", "arm", "gripper"]``):

- :class:`CellEpisode` (no sim alive): the object is where the operator put it (no reset, no
  ground truth); the verdict is the gripper's — after the lift and ``hold_s``, the hand closes
  again at the same force, and the object is held when the fingers still stop on it
  (``object_detected``); ``slip_m`` is how much the width changed since the grasp closed.
- :class:`DryRunEpisode`: plans, checks reachability and records everything, but never moves
  the arm, the gripper or the scene: each move goes through the arm service's own checks (IK,
  collision, timing, the caps of ``config/arm.toml``) on a :class:`VirtualArm` that starts at the
  real arm's joints, and the episode ends with a verdict saying what was checked.

``episode_class(ctx, dry_run)`` picks the one to run.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from zgrasp.common.gripper import load_gripper_spec
from zgrasp.common.messages import GripperCommand, GripperResult, JointState, MoveResult, Verdict
from zgrasp.common.robot_model import load_robot_model
from zgrasp.common.transport import Latest, RemoteError, alive_keys, wait_alive
from zgrasp.services.arm.backends import ArmContext, LimitedBackend
from zgrasp.services.arm.backends.virtual import VirtualArm, VirtualArmConfig
from zgrasp.services.arm.params import load_arm_params
from zgrasp.services.arm.service import ArmService
from zgrasp.services.executive.episode import Episode, EpisodeContext, EpisodeFailed

SIM = "sim"


def sim_alive(ctx: EpisodeContext) -> bool:
    """Whether this robot has a simulator (its scene reset, ground truth and physics verdict)."""
    return ctx.keys.alive(SIM) in set(alive_keys(ctx.session, ctx.keys.alive_all))


def episode_class(ctx: EpisodeContext, dry_run: bool) -> type[Episode]:
    """The dry run when asked; the sim's episode while the sim is required (the default: its
    preflight names a missing sim) or alive; else the episode of a cell without a simulator."""
    if dry_run:
        return DryRunEpisode
    if SIM in ctx.params.required_services or sim_alive(ctx):
        return Episode
    return CellEpisode


def _no_verdict(reason: str) -> Verdict:
    return Verdict(held=False, reason=reason, object_height_m=0.0, between_fingers=False, moved_with_hand=False,
                   slip_m=0.0)


@dataclass
class CellEpisode(Episode):
    """An episode on real hardware: no reset, no ground truth, the gripper's verdict."""

    closed_width_m: float | None = None

    def _preflight(self) -> None:
        self._phase = "preflight"
        keys = [self.ctx.keys.alive(s) for s in self.ctx.params.required_services if s != SIM]
        missing = wait_alive(self.ctx.session, keys, self.ctx.params.service_wait_s)
        if missing:
            names = ", ".join(k.rsplit("/", 1)[-1] for k in missing)
            raise EpisodeFailed("preflight", f"required services not running: {names}")

    def _reset(self):
        self._event("reset", "skipped: no simulator on this robot, the object is where it was put")

    def _record_ground_truth(self, label: str) -> None:
        pass  # nothing knows where the object truly is

    def _gripper(self, cmd: GripperCommand) -> GripperResult:
        result = super()._gripper(cmd)
        if cmd.action == "close" and self.closed_width_m is None:
            self.closed_width_m = result.width_m
        return result

    def _judge(self) -> Verdict:
        p = self.ctx.params
        time.sleep(p.hold_s)  # the hold itself: the object has to stay in the hand this long
        again = self._gripper(GripperCommand(action="close", force_n=p.close_force_n))
        slip = abs(again.width_m - (self.closed_width_m or again.width_m))
        held = again.object_detected
        reason = (f"gripper: {'still on the object' if held else 'closed on nothing'} after the lift and a "
                  f"{p.hold_s:.1f} s hold (width {again.width_m * 1e3:.1f} mm, changed {slip * 1e3:.1f} mm)")
        return Verdict(held=held, reason=reason, object_height_m=0.0, between_fingers=held, moved_with_hand=held,
                       slip_m=slip)


@dataclass
class DryRunEpisode(CellEpisode):
    """Look, plan and check every move, with nothing moving."""

    checked_moves: int = 0

    def _reset(self):
        self._event("reset", "skipped: dry run")

    def _checker(self) -> ArmService:
        if getattr(self, "_arm", None) is None:
            state = Latest(self.ctx.session, self.ctx.keys.arm_joint_states, JointState).wait(self.ctx.params.service_wait_s)
            if state is None:
                raise EpisodeFailed(self._phase, "dry run: no joint states from the arm to start the checks from")
            model, params = load_robot_model(), load_arm_params()
            context = ArmContext(None, None, params, model)
            virtual = VirtualArm(VirtualArmConfig(start_joints_rad=list(np.asarray(state.positions, float))), context)
            self._arm = ArmService(model, load_gripper_spec(), params, LimitedBackend(virtual, model, params))
        return self._arm

    def _move(self, T: np.ndarray, frame: str, motion: str, speed: float, contact: bool = False,
              raise_on_fail: bool = True, then: np.ndarray | None = None, avoid: bool = False) -> MoveResult:
        try:
            result = self._checker().move(self._move_request(T, frame, motion, speed, contact, then, avoid))
        except RemoteError as e:
            result = MoveResult(ok=False, code="execution_failed", reason=f"{e.code}: {e.message}")
        self.checked_moves += 1
        self._event(self._phase, f"dry run: {frame}/{motion} {'reachable' if result.ok else result.code}, not moved")
        if raise_on_fail and not result.ok:
            raise EpisodeFailed(self._phase, f"{result.code}: {result.reason}")
        return result

    def _gripper(self, cmd: GripperCommand) -> GripperResult:
        return GripperResult(ok=True, width_m=cmd.width_m or 0.0, object_detected=False, reason="dry run: not commanded")

    def _look_again_after(self, closed: GripperResult) -> bool:
        return False    # the gripper was not commanded: its width says nothing about the object

    def _judge(self) -> Verdict:
        return _no_verdict(f"dry run: a grasp was planned and its {self.checked_moves} moves checked reachable; "
                           "nothing moved")
