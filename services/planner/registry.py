"""Every planner by name, one signature: ``(points, T_world_sensor, params, view_index, alternative) -> PlanResult``.

``multi_approach`` (the default) returns ranked grasps (``result.grasps``) or ranked next views;
``force_balance`` is the paper's algorithm exactly (the reference of the benchmark, one grasp, the
``alternative`` = k-th answer on request); the baselines have one answer and no alternative.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from zgrasp.services.planner.baselines import BASELINES
from zgrasp.services.planner.multi_approach import plan_multi_approach
from zgrasp.services.planner.params import PlannerParams
from zgrasp.services.planner.pipeline import PlanResult, plan

PlannerFn = Callable[[np.ndarray, np.ndarray, PlannerParams, int, int], PlanResult]
DEFAULT_PLANNER = "multi_approach"
PAPER_PLANNER = "force_balance"


class NoAlternative(ValueError):
    """A planner with one answer was asked for its k-th."""


def _one_answer(name: str, fn) -> PlannerFn:
    def planner(points, T_world_sensor, params, view_index=0, alternative=0):
        if alternative:
            raise NoAlternative(f"{name}: a baseline has one answer, no alternative")
        return fn(points, T_world_sensor, params, view_index)
    planner.__doc__ = fn.__doc__
    return planner


PLANNERS: dict[str, PlannerFn] = {
    DEFAULT_PLANNER: plan_multi_approach,
    PAPER_PLANNER: plan,
    **{name: _one_answer(name, fn) for name, fn in BASELINES.items()},
}


def planner_names(spec: str) -> list[str]:
    """The planners of a comma-separated ``spec`` (order kept, repeats dropped); ValueError naming
    the unknown ones and the known ones."""
    names = list(dict.fromkeys(p.strip() for p in spec.split(",") if p.strip()))
    unknown = [p for p in names if p not in PLANNERS]
    if unknown or not names:
        raise ValueError(f"unknown planner(s) {', '.join(unknown) or '(none)'}; known: {', '.join(PLANNERS)}")
    return names


def get_planner(name: str) -> PlannerFn:
    """The planner called ``name``; KeyError naming the known ones otherwise."""
    if name not in PLANNERS:
        raise KeyError(f"unknown planner {name!r} ({', '.join(PLANNERS)})")
    return PLANNERS[name]
