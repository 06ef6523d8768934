"""Arm backends, one module each; chosen by ``backend = "…"`` in ``config/arm.toml``.

Whatever the backend, :func:`make_arm_backend` wraps it in :class:`LimitedBackend`, so every
trajectory is checked against the workspace bounds and speed caps of ``config/arm.toml`` before
it reaches the hardware.
"""

from __future__ import annotations

from zgrasp.common.backends import BackendError, BackendRegistry
from zgrasp.services.arm.backends.base import ArmContext
from zgrasp.services.arm.backends.limits import LimitedBackend

ARM_BACKENDS = BackendRegistry("arm", {
    "sim": "zgrasp.services.arm.backends.sim:SimArmBackend",
    "ur_rtde": "zgrasp.services.arm.backends.ur_rtde:URRtdeBackend",
    "virtual": "zgrasp.services.arm.backends.virtual:VirtualArm",
})


def make_arm_backend(context: ArmContext) -> LimitedBackend:
    """The configured backend behind the arm's limits; BackendError (one line) when it cannot start."""
    p = context.params
    return LimitedBackend(ARM_BACKENDS.create(p.backend, p.backends, context), context.model, p)


__all__ = ["ARM_BACKENDS", "ArmContext", "BackendError", "LimitedBackend", "make_arm_backend"]
