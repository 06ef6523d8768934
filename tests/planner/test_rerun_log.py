"""The Rerun log of a plan: the paper's panels under /planner, readable back from the .rrd file."""

from __future__ import annotations

import numpy as np
from rerun.chunk import RrdReader

from zgrasp.common.recording import open_recording
from zgrasp.services.planner.pipeline import plan
from zgrasp.services.planner.rerun_log import log_plan

from . import scenes as S
from .conftest import TABLE_HEIGHT as TH
from .conftest import render


def logged_paths(tmp_path, result, prefix="/planner") -> set[str]:
    path = tmp_path / "plan.rrd"
    rec = open_recording("zgrasp_test", "planner-log-test", path)
    log_plan(rec, result, prefix=prefix)
    rec.flush()
    del rec
    return {str(chunk.entity_path) for chunk in RrdReader(path).stream()}


def test_next_view_plan_logs_main_plane_and_next_pose(params, tmp_path):
    scene = S.Scene([S.on_table(S.box((0.14, 0.05, 0.25)), TH, yaw_rad=np.radians(25))], TH)
    points, T = render(scene, S.orbit_pose((0, 0, TH + 0.12), 0.6, 20, 0))
    result = plan(points, T, params)
    assert result.kind == "next_view"
    paths = logged_paths(tmp_path, result)
    for entity in ("/planner/world/next_view", "/planner/world/main_plane", "/planner/xoz/main_plane",
                   "/planner/xoy/concave_hull", "/planner/summary"):
        assert entity in paths, entity
    assert "/planner/world/grasp/hand" not in paths


def test_no_object_plan_still_logs(params, tmp_path):
    points, T = render(S.Scene([], TH), S.orbit_pose((0, 0, TH), 0.5, 45, 0))
    paths = logged_paths(tmp_path, plan(points, T, params), prefix="/planner/view0")
    assert "/planner/view0/summary" in paths and "/planner/view0/world/sensor" in paths
