"""``grasp plan --rrd``: the recording opens with the planner's panels, each showing logged data."""

from __future__ import annotations

import subprocess

import numpy as np
from rerun.chunk import RrdReader

from zgrasp.services.planner.sample import sample_cloud

from .conftest import GRASP

PAPER_FIGURES = {"/planner/object_frame", "/planner/xoy", "/planner/force_balance/curve"}
ORIGIN_COLUMN = "ViewBlueprint:space_origin"


def view_origins(reader: RrdReader) -> set[str]:
    (blueprint,) = reader.blueprints()
    origins = set()
    for chunk in reader.stream(store=blueprint):
        batch = chunk.to_record_batch()
        if ORIGIN_COLUMN in batch.schema.names:
            origins.update(o for row in batch.column(ORIGIN_COLUMN).to_pylist() for o in row or [])
    return origins


def test_plan_recording_has_the_planner_blueprint(tmp_path):
    points, T = sample_cloud(seed=0)
    np.savez(tmp_path / "cloud.npz", points=points, T_world_sensor=T)
    rrd = tmp_path / "plan.rrd"
    out = subprocess.run([GRASP, "plan", str(tmp_path / "cloud.npz"), "--rrd", str(rrd)], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    reader = RrdReader(rrd)
    origins = view_origins(reader)
    assert PAPER_FIGURES <= origins
    logged = {chunk.entity_path for chunk in reader.stream()}
    for origin in origins - {"/"}:
        assert any(path == origin or path.startswith(origin + "/") for path in logged), f"panel {origin} shows nothing"
