"""zgrasp: grasping unknown objects from one, at most two, wrist-camera point clouds.

``from zgrasp import plan`` gives the planner as a function (:mod:`zgrasp.api`); it is imported on
first use, so the ``grasp`` commands that do not plan load no numpy or scipy.
"""

__all__ = ["plan"]


def __getattr__(name: str):
    if name == "plan":
        from zgrasp.api import plan

        return plan
    raise AttributeError(f"module 'zgrasp' has no attribute {name!r}")
