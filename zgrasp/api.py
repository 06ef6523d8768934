"""The planner as a Python function: ``plan(points, T_world_sensor) -> PlanResult`` with ranked grasps.

The same planners, parameters and checks as the planner service and ``grasp plan`` (one registry,
``zgrasp.services.planner.registry``; one parameter loader, ``load_planner_params``), with no process,
no Zenoh and no files written::

    from zgrasp import plan

    result = plan(points, T_world_sensor, k=5)          # (H, W, 3) or (N, 3), sensor frame, m
    for g in result.ranked_grasps:                      # best first
        print(g.score, g.width_m, g.T_world_tcp)        # TCP frame: z approach, y closing
    for c in result.trace.candidates:                   # every rectangle tried, and why it was not chosen
        print(c.approach, c.outcome)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from zgrasp.services.planner.io import validate_points, validate_pose
from zgrasp.services.planner.params import PlannerParams, load_planner_params
from zgrasp.services.planner.pipeline import PlanResult
from zgrasp.services.planner.registry import DEFAULT_PLANNER, PLANNERS, get_planner

__all__ = ["PLANNERS", "DEFAULT_PLANNER", "PlanResult", "plan"]


def plan(points: np.ndarray, T_world_sensor: np.ndarray, *, planner: str = DEFAULT_PLANNER,
         params: PlannerParams | None = None, k: int | None = None, view_index: int = 0,
         config: str | Path | None = None, overrides: dict[str, Any] | list[str] | None = None) -> PlanResult:
    """Plan grasps on one cloud.

    ``points``: an organised ``(H, W, 3)`` or unorganised ``(N, 3)`` cloud in metres in the sensor's
    optical frame (z forward, x right, y down), NaN where there is no return. ``T_world_sensor``: the
    sensor's pose in the world (4x4, m, z up). ``params``: planner parameters, else the defaults of
    ``config/planner.toml`` (or ``config``) with ``overrides`` (``{"top_k": 8}`` or ``["top_k=8"]``).
    ``k``: how many ranked grasps to return (the parameter ``top_k``). ``view_index``: views already
    used for this object (0 = first; on the last allowed view a failure is ``no_grasp``).

    Returns the :class:`PlanResult`: ``kind`` ("grasp", "next_view" or "no_grasp"), ``ranked_grasps``
    (best first, each with its ``score`` and ``score_parts``), ``ranked_views`` when another view is
    needed, ``reason``, ``timing_ms`` and the ``trace`` with each rejected candidate's reason.
    Raises ValueError for a cloud or pose that is not what is described above, KeyError for an
    unknown planner.
    """
    fn = get_planner(planner)
    cloud = validate_points(points)
    pose = validate_pose(T_world_sensor)
    chosen = params if params is not None else load_planner_params(config, overrides)
    if k is not None:
        if int(k) < 1:
            raise ValueError(f"k must be at least 1, got {k}")
        chosen = chosen.model_copy(update={"top_k": int(k)})
    return fn(cloud, pose, chosen, view_index, 0)
