"""log_trajectory writes the TCP path and the move's obstacles under /arm/... into an .rrd that reads back."""

import numpy as np
import rerun.chunk

from zgrasp.common.messages import JointTrajectory
from zgrasp.common.recording import open_recording
from zgrasp.common.robot_model import load_robot_model
from zgrasp.services.arm.service import log_trajectory


def test_log_trajectory_draws_the_tcp_path(tmp_path):
    model = load_robot_model()
    q = np.array(model.home_joints_rad)
    Q = np.linspace(q, q + 0.3, 25)
    traj = JointTrajectory(times=np.arange(25) * 0.01, positions=Q)
    path = tmp_path / "episode.rrd"
    rec = open_recording("zgrasp", "arm-test", path)
    obstacles = np.array([[0.5, 0.0, 0.1], [0.5, 0.02, 0.1]], np.float32)
    log_trajectory(rec, traj, model, target=model.tcp_pose(Q[-1]), obstacles=obstacles)
    log_trajectory(None, traj, model)  # no recording: nothing happens
    rec.flush()
    rec.disconnect()
    chunks = list(rerun.chunk.RrdReader(path).stream())
    entities = {c.entity_path for c in chunks if not c.entity_path.startswith("/__")}
    assert entities and all(e.startswith("/arm/") for e in entities)
    strip_chunk = next(c for c in chunks if c.entity_path == "/arm/trajectory/tcp_path")
    strips = strip_chunk.to_record_batch().column("LineStrips3D:strips").to_pylist()
    pts = np.array(strips[0][0])
    assert pts.shape == (25, 3)
    expected = np.array([model.tcp_pose(qq)[:3, 3] for qq in Q])
    np.testing.assert_allclose(pts, expected, atol=1e-5)
    obstacle_chunk = next(c for c in chunks if c.entity_path == "/arm/trajectory/obstacles")
    logged = obstacle_chunk.to_record_batch().column("Points3D:positions").to_pylist()[0]
    np.testing.assert_array_equal(np.array(logged, np.float32), obstacles)
