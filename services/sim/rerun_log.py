"""What the sim adds to an episode's recording: the table, the object (mesh at its true pose) and
the hand, after every command, plus the physics verdict. Entity paths start with ``/sim``."""

from __future__ import annotations

import numpy as np
import rerun as rr

from zgrasp.common.messages import GroundTruth, Verdict
from zgrasp.common.messages.fields import as_array
from zgrasp.services.sim.objects import get_object
from zgrasp.services.sim.params import SimParams


def _transform(T: np.ndarray) -> rr.Transform3D:
    return rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3])


def log_scene(rec: rr.RecordingStream, params: SimParams, truth: GroundTruth) -> None:
    """The table top and the object's visual mesh (object frame) at its settled pose."""
    centre = [params.table_center_x_m, params.table_center_y_m, -params.table_thickness_m / 2]
    half = [params.table_size_x_m / 2, params.table_size_y_m / 2, params.table_thickness_m / 2]
    rec.log("/sim/table", rr.Boxes3D(centers=[centre], half_sizes=[half], colors=[[150, 120, 90]], fill_mode="solid"))
    mesh = get_object(truth.object).visual_mesh()
    rec.log("/sim/object/mesh", rr.Mesh3D(vertex_positions=np.asarray(mesh.vertices, np.float32),
                                          triangle_indices=np.asarray(mesh.faces, np.uint32),
                                          albedo_factor=[0.2, 0.6, 0.9, 0.6]))
    log_truth(rec, truth)


def log_truth(rec: rr.RecordingStream, truth: GroundTruth) -> None:
    """Where the object and the TCP really are now (ground truth, evaluation only)."""
    rec.log("/sim/object", _transform(as_array(truth.T_world_object)))
    rec.log("/sim/tcp", _transform(as_array(truth.T_world_tcp)), rr.TransformAxes3D(axis_length=0.05))
    rec.log("/sim/object_height_m", rr.Scalars(float(as_array(truth.T_world_object)[2, 3])))


def log_verdict(rec: rr.RecordingStream, verdict: Verdict, truth: GroundTruth) -> None:
    log_truth(rec, truth)
    rec.log("/sim/verdict", rr.TextLog(f"{'HELD' if verdict.held else 'NOT HELD'}: {verdict.reason} "
                                       f"(height {verdict.object_height_m * 1000:.0f} mm, slip {verdict.slip_m * 1000:.1f} mm)"))
