"""``grasp run --object box.obj`` end to end: the real command, a real stack of processes over real
Zenoh on loopback, and the sim's part of the recording read back to show it simulated that mesh."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from rerun.chunk import RrdReader

from zgrasp.common.gripper import load_gripper_spec
from zgrasp.services.sim.render_env import default_mesa_cache
from zgrasp.stack import Stack, free_loopback_endpoint

REPO = Path(__file__).resolve().parents[2]
EPISODE_TIMEOUT_S = 600


SIZE_M = (0.05, 0.06, 0.11)


def box_mesh() -> trimesh.Trimesh:
    """A 50 x 60 x 110 mm box already in the object frame (base centre at the origin, z up), so the
    sim keeps its vertices as they are in the file."""
    box = trimesh.creation.box(SIZE_M)
    box.apply_translation((0, 0, SIZE_M[2] / 2))
    return box


def sim_mesh_vertices(rrd: Path) -> np.ndarray:
    """The object mesh the sim logged (``/sim/object/mesh``), as an (N, 3) array."""
    for chunk in RrdReader(str(rrd)).stream():
        if str(chunk.entity_path) == "/sim/object/mesh":
            batch = chunk.to_record_batch()
            name = next(n for n in batch.schema.names if n.endswith("vertex_positions"))
            return np.asarray(batch.column(name).to_pylist()[0], float).reshape(-1, 3)
    raise AssertionError(f"no /sim/object/mesh in {rrd}")


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mesh-episode")
    env = {"ZGRASP_STATE_DIR": str(tmp / "state"), "MESA_SHADER_CACHE_DIR": str(default_mesa_cache()),
           "ZGRASP_RUNS_DIR": str(tmp / "runs")}
    mesh = box_mesh()
    mesh.export(tmp / "box.obj")
    stack = Stack(robot=f"mesh{os.getpid()}", router=free_loopback_endpoint(), log_dir=tmp / "logs", extra_env=env)
    stack.start(ready_timeout_s=240.0)
    try:
        proc = subprocess.run([sys.executable, "-m", "zgrasp.cli", "run", "--object", str(tmp / "box.obj"), "--seed", "1",
                               "--robot", stack.robot, "--router", stack.router, "--runs-dir", str(tmp / "runs"), "--json"],
                              cwd=REPO, env={**os.environ, **env}, capture_output=True, text=True,
                              timeout=EPISODE_TIMEOUT_S, check=False)
    finally:
        stack.stop()
    return mesh, tmp, proc


def test_the_request_names_the_registered_mesh_and_the_planner_grasps_that_object(episode):
    mesh, tmp, proc = episode
    assert proc.returncode in (0, 1), proc.stderr
    result = json.loads(proc.stdout)
    registry = list((tmp / "state" / "meshes").glob("*.npz"))
    assert [f"mesh-{p.stem}" for p in registry] == [result["object"]]
    with np.load(registry[0]) as data:
        assert np.allclose(data["vertices"], mesh.vertices)
    # the grasp the planner sent is on the box where the sim put it (ground truth, object frame): the TCP,
    # at the middle of the pads, within half a pad length of the box
    T_obj = np.asarray(result["ground_truth"]["reset"]["T_world_object"])
    tcp = (np.linalg.inv(T_obj) @ np.asarray(result["plan"]["T_world_tcp"])[:, 3])[:3]
    reach = load_gripper_spec().pad_length_m / 2
    lo, hi = np.array([-SIZE_M[0] / 2, -SIZE_M[1] / 2, 0.0]) - reach, np.array([SIZE_M[0] / 2, SIZE_M[1] / 2, SIZE_M[2]]) + reach
    assert np.all((tcp > lo) & (tcp < hi)), tcp


def test_the_episode_holds_the_mesh(episode):
    result = json.loads(episode[2].stdout)
    assert result["success"], f"{result['failure_phase']}: {result['failure_reason']}"
    assert result["verdict"]["held"]


def test_the_sim_simulated_that_mesh(episode):
    mesh, tmp, proc = episode
    result = json.loads(proc.stdout)
    rrd = Path(result["recording"])
    assert rrd.exists()
    logged = sim_mesh_vertices(rrd)
    assert logged.shape == mesh.vertices.shape and np.allclose(logged, mesh.vertices, atol=1e-6)
