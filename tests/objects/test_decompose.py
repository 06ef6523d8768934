"""coacd runs in a child process: its hulls come back, and a child that does not finish leaves the
sim's process alive with the convex hull instead."""

from __future__ import annotations

import numpy as np
import trimesh

from zgrasp.services.sim.decompose import decompose_in_child
from zgrasp.services.sim.objects import coacd_settings, cup_profile, revolve_profile
from zgrasp.services.sim.params import SimParams


def cup() -> trimesh.Trimesh:
    return revolve_profile(cup_profile(0.035, 0.035, 0.09, 0.004, 0.005))


def test_child_decomposes_a_concave_cup_into_several_hulls_inside_its_bounds(tmp_path):
    mesh = cup()
    hulls = decompose_in_child(mesh, coacd_settings(SimParams()), timeout_s=300.0, work_dir=tmp_path)
    assert len(hulls) > 1
    lo, hi = mesh.bounds
    for h in hulls:
        assert np.all(h >= lo - 2e-3) and np.all(h <= hi + 2e-3)
    # the hulls leave the cup's inside mostly empty: together far less than its convex hull
    assert sum(trimesh.convex.convex_hull(h).volume for h in hulls) < 0.7 * mesh.convex_hull.volume
    assert not list(tmp_path.glob("coacd-*"))                # the child's scratch files are gone


def test_a_child_that_runs_out_of_time_falls_back_to_the_convex_hull(tmp_path):
    mesh = cup()
    hulls = decompose_in_child(mesh, coacd_settings(SimParams()), timeout_s=0.01, work_dir=tmp_path)
    assert len(hulls) == 1
    assert np.allclose(np.sort(hulls[0], axis=0), np.sort(mesh.convex_hull.vertices, axis=0))


def test_a_child_that_dies_falls_back_to_the_convex_hull_and_says_why(tmp_path, caplog):
    mesh = cup()
    broken = {**coacd_settings(SimParams()), "no_such_coacd_option": 1}    # coacd raises in the child: exit 1
    with caplog.at_level("WARNING", logger="zgrasp.sim.decompose"):
        hulls = decompose_in_child(mesh, broken, timeout_s=300.0, work_dir=tmp_path)
    assert len(hulls) == 1 and len(hulls[0]) == len(mesh.convex_hull.vertices)
    assert "coacd exited with status 1" in caplog.text and "no_such_coacd_option" in caplog.text
