"""Gripper service: open / close with width and force; object detection from the final width."""

from __future__ import annotations

import threading

import rerun as rr

from zgrasp.common.backends import exit_on_backend_error
from zgrasp.common.gripper import GripperSpec, load_gripper_spec
from zgrasp.common.messages import GripperCommand, GripperResult, GripperState
from zgrasp.common.service_runtime import ServiceRuntime, run_service
from zgrasp.common.transport import publisher, serve
from zgrasp.services.gripper.backends import GRIPPER_BACKENDS, GripperBackend, GripperContext
from zgrasp.services.gripper.params import GripperParams


class GripperService:
    def __init__(self, rt: ServiceRuntime, params: GripperParams, spec: GripperSpec, backend: GripperBackend):
        self.rt, self.params, self.spec, self.backend = rt, params, spec, backend
        self._publish = publisher(rt.session, rt.keys.gripper_state)
        self._lock = threading.Lock()
        self._queryable = serve(rt.session, rt.keys.gripper_command, GripperCommand, self.command, "gripper")

    def command(self, cmd: GripperCommand) -> GripperResult:
        with self._lock:
            if cmd.action == "open":
                width = min(cmd.width_m if cmd.width_m is not None else self.spec.max_opening_m, self.spec.max_opening_m)
                state = self.backend.drive(width, cmd.force_n or self.params.open_force_n, self.params.settle_s)
                detected = False
            else:
                force = min(cmd.force_n or self.params.default_force_n, self.spec.max_force_n)
                target = cmd.width_m or 0.0
                state = self.backend.drive(target, force, self.params.settle_s)
                detected = state.width_m > max(target, self.params.min_object_width_m)
            state = GripperState(width_m=state.width_m, force_n=state.force_n, object_detected=detected,
                                 stamp=state.stamp, seq=state.seq)
            self._publish(state)
            self.rt.recorder.log("width_m", rr.Scalars(state.width_m))
            self.rt.recorder.log("object_detected", rr.Scalars(float(detected)))
            return GripperResult(ok=True, width_m=state.width_m, object_detected=detected,
                                 reason="" if detected or cmd.action == "open" else "closed on nothing")


def make_backend(rt: ServiceRuntime, params: GripperParams, spec: GripperSpec) -> GripperBackend:
    context = GripperContext(rt.session, rt.keys, params.command_timeout_s, spec)
    return GRIPPER_BACKENDS.create(params.backend, params.backends, context)


def _build(rt: ServiceRuntime, params: GripperParams) -> GripperService:
    spec = load_gripper_spec()
    return GripperService(rt, params, spec, make_backend(rt, params, spec))


def _run(argv: list[str] | None = None) -> int:
    return run_service("gripper", __doc__, GripperParams, _build, argv)


main = exit_on_backend_error(_run, "grasp serve gripper")

