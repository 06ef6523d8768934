"""A sample cloud for demonstrating ``grasp plan``: a box on a table, ray-cast from a wrist camera.

``python -m zgrasp.services.planner.sample OUT.npz`` (or :func:`write_sample_cloud`) writes ``points``
(480x640x3 float32, sensor optical frame, NaN where no return) and ``T_world_sensor`` in the
docs/DESIGN.md .npz format, with Kinect-like depth noise.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from zgrasp.common.geometry import look_at

WIDTH, HEIGHT, HFOV_RAD = 640, 480, np.radians(60.0)
TABLE_TOP_M = 0.74
BOX_SIZE_M = (0.06, 0.05, 0.15)           # width x depth x height, standing on the table
CAMERA_EYE_M = (0.0, -0.42, 1.02)         # about 0.5 m from the box, looking down ~30 degrees
NOISE_AT_1M_M = 0.006                      # axial sigma = this * z^2


def _box_triangles(size, centre) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    mesh = trimesh.creation.box(size)
    mesh.apply_translation(centre)
    return np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.uint32)


def sample_cloud(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(points (480, 640, 3) float32, T_world_sensor (4, 4))`` of a box on a table."""
    import open3d as o3d

    box_centre = (0.0, 0.0, TABLE_TOP_M + BOX_SIZE_M[2] / 2)
    T = look_at(np.array(CAMERA_EYE_M), np.array(box_centre), np.array([0.0, 0.0, 1.0]))
    scene = o3d.t.geometry.RaycastingScene()
    for size, centre in ((BOX_SIZE_M, box_centre), ((1.2, 0.8, 0.04), (0.0, 0.0, TABLE_TOP_M - 0.02))):
        scene.add_triangles(*map(o3d.core.Tensor, _box_triangles(size, centre)))
    f = 0.5 * WIDTH / np.tan(HFOV_RAD / 2)
    u, v = np.meshgrid(np.arange(WIDTH) + 0.5, np.arange(HEIGHT) + 0.5)
    dirs = np.stack([(u - WIDTH / 2) / f, (v - HEIGHT / 2) / f, np.ones_like(u)], axis=-1)
    world = dirs @ T[:3, :3].T
    rays = np.concatenate([np.broadcast_to(T[:3, 3], world.shape), world], axis=-1).astype(np.float32)
    depth = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)
    depth[~np.isfinite(depth)] = np.nan
    depth += np.random.default_rng(seed).normal(size=depth.shape) * NOISE_AT_1M_M * depth ** 2
    return (dirs * depth[..., None]).astype(np.float32), T


def write_sample_cloud(path: str | Path, seed: int = 0) -> Path:
    """Write the sample cloud to ``path`` (.npz with ``points`` and ``T_world_sensor``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    points, T = sample_cloud(seed)
    np.savez_compressed(path, points=points, T_world_sensor=T)
    return path


if __name__ == "__main__":
    print(write_sample_cloud(sys.argv[1] if len(sys.argv) > 1 else "runs/sample_cloud.npz"))
