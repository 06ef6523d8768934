"""The commands a :class:`~zgrasp.services.sim.world.SimWorld` refuses; each carries its error reply's code."""

from __future__ import annotations


class SimError(ValueError):
    """A command the world refuses; ``code`` is the error reply's code."""

    code = "bad_request"


class UnknownObject(SimError):
    code = "unknown_object"


class BadTrajectory(SimError):
    code = "bad_trajectory"


class BadGripperCommand(SimError):
    code = "bad_gripper_command"


class NoObject(SimError):
    code = "no_object"
