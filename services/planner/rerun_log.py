"""Log one plan to Rerun as the paper's figures: Fig. 2 panels, the Fig. 5 curve, the Fig. 6 result.

Entity paths (``prefix`` defaults to ``/planner``):

- ``{prefix}/world/...``: 3-D data in world coordinates: the sensor pose and its filtered cloud
  (Fig. 2(b)), the object cloud (2(c)), the table plane, the object frame's axes, the grasp with
  the hand drawn as its three collision boxes (Fig. 6 / 2(j)), the main plane and the next view.
- ``{prefix}/object_frame/...``: the object cloud in the object frame (Fig. 2(d)) and the XOZ
  boundary points of step G (Fig. 8).
- ``{prefix}/xoy/...``: 2-D panels in millimetres: projection (2(e)), concave hull (2(f)),
  crossings (2(g)), graspable zone (2(h)), best rectangle and fitted side lines (Fig. 6).
- ``{prefix}/xoz/...``: 2-D, millimetres: boundary points of both sides and the main plane line.
- ``{prefix}/force_balance/delta``: delta per rectangle on the ``rectangle`` timeline (Fig. 5).
- ``{prefix}/summary``: the plan's outcome as text.
"""

from __future__ import annotations

import json

import numpy as np
import rerun as rr

from zgrasp.services.planner.collision import BOX_NAMES, gripper_boxes
from zgrasp.services.planner.pipeline import PlanResult, PlanTrace

MM = 1000.0
GREY, BLUE, GREEN, RED, ORANGE, PURPLE = (
    (150, 150, 150), (60, 110, 230), (40, 180, 80), (220, 50, 50), (240, 150, 30), (150, 70, 200))


def _transform(T: np.ndarray) -> rr.Transform3D:
    return rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3])


def log_world(rec: rr.RecordingStream, prefix: str, trace: PlanTrace) -> None:
    """Sensor, filtered cloud, object cloud, table and object frame in world coordinates."""
    rec.log(f"{prefix}/world/sensor", _transform(trace.T_world_sensor), rr.TransformAxes3D(0.05))
    acq = trace.acquisition
    if acq is not None and len(acq.scene_voxels):
        colors = np.where((acq.cluster_labels == acq.object_label)[:, None], BLUE, GREY)
        rec.log(f"{prefix}/world/sensor/filtered_cloud", rr.Points3D(acq.scene_voxels, colors=colors, radii=0.0012))
    if trace.object_world is not None:
        rec.log(f"{prefix}/world/object_cloud", rr.Points3D(trace.object_world, colors=BLUE, radii=0.0012))
    if trace.table_world is not None and trace.frame is not None:
        log_table(rec, prefix, trace)
    if trace.frame is not None:
        rec.log(f"{prefix}/world/object_frame", _transform(trace.frame.T_world_object), rr.TransformAxes3D(0.08))


def log_table(rec: rr.RecordingStream, prefix: str, trace: PlanTrace) -> None:
    """The table plane as a thin square under the object."""
    n = trace.table_world.normal
    foot = trace.frame.origin - trace.table_world.signed_distance(trace.frame.origin[None])[0] * n
    x = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(n, x), n])
    rec.log(f"{prefix}/world/table", _transform(np.block([[R, foot[:, None]], [np.zeros((1, 3)), 1]])),
            rr.Boxes3D(half_sizes=[0.25, 0.25, 0.0005], colors=[(200, 180, 140)]))


def log_object_frame(rec: rr.RecordingStream, prefix: str, trace: PlanTrace) -> None:
    """Fig. 2(d) and step G's boundary points, in object-frame coordinates."""
    if trace.object_points is None:
        return
    rec.log(f"{prefix}/object_frame/points", rr.Points3D(trace.object_points, colors=BLUE, radii=0.0012))
    rec.log(f"{prefix}/object_frame/axes", rr.TransformAxes3D(0.08))
    if trace.xoz is not None:
        rec.log(f"{prefix}/object_frame/xoz_boundary_left", rr.Points3D(trace.xoz.left_points, colors=RED, radii=0.002))
        rec.log(f"{prefix}/object_frame/xoz_boundary_right",
                rr.Points3D(trace.xoz.right_points, colors=ORANGE, radii=0.002))


def log_xoy(rec: rr.RecordingStream, prefix: str, trace: PlanTrace) -> None:
    """Fig. 2(e)-(h) and Fig. 6 as 2-D panels in millimetres."""
    if trace.contour_points is None:
        return
    rec.log(f"{prefix}/xoy/projection", rr.Points2D(trace.contour_points[::4] * MM, colors=GREY, radii=0.4))
    contour = trace.contour
    if contour is not None and len(contour.edges):
        rec.log(f"{prefix}/xoy/concave_hull", rr.LineStrips2D(contour.segments * MM, colors=BLUE, radii=0.3))
    zone = trace.zone
    if zone is not None and len(zone.y):
        hit = np.isfinite(zone.left)
        ends = np.concatenate([np.column_stack([zone.left, zone.y])[hit], np.column_stack([zone.right, zone.y])[hit]])
        rec.log(f"{prefix}/xoy/crossings", rr.Points2D(ends * MM, colors=RED, radii=0.6))
        ok = zone.graspable
        kept = np.concatenate([np.column_stack([zone.left, zone.y])[ok], np.column_stack([zone.right, zone.y])[ok]])
        rec.log(f"{prefix}/xoy/graspable_zone", rr.Points2D(kept * MM, colors=GREEN, radii=0.8))
    if trace.curve is not None and trace.best_rectangle is not None:
        log_best_region(rec, prefix, trace)


def log_best_region(rec: rr.RecordingStream, prefix: str, trace: PlanTrace) -> None:
    """Fig. 6: the best rectangle and the two fitted side lines."""
    curve, i, zone = trace.curve, trace.best_rectangle, trace.zone
    lines = slice(curve.start[i], curve.start[i] + curve.lines_per_rectangle)
    y = zone.y[lines]
    lo = np.array([zone.left[lines].min(), y.min()])
    hi = np.array([zone.right[lines].max(), y.max()])
    rec.log(f"{prefix}/xoy/best_region", rr.Boxes2D(mins=[lo * MM], sizes=[(hi - lo) * MM], colors=[PURPLE]))
    ends = y[[0, -1]]
    strips = [np.column_stack([curve.x_left(i, ends), ends]) * MM, np.column_stack([curve.x_right(i, ends), ends]) * MM]
    rec.log(f"{prefix}/xoy/fitted_lines", rr.LineStrips2D(strips, colors=[RED, ORANGE], radii=0.5))


def log_search_curve(rec: rr.RecordingStream, prefix: str, trace: PlanTrace) -> None:
    """Fig. 5: delta (rad) against the rectangle index: a bar chart on the episode's timeline, and a
    time series on the ``rectangle`` timeline."""
    curve = trace.curve
    if curve is None or len(curve) == 0:
        return
    rec.log(f"{prefix}/force_balance/curve", rr.BarChart(curve.delta))  # the same curve on the episode timeline
    rec.send_columns(f"{prefix}/force_balance/delta",
                     indexes=[rr.TimeColumn("rectangle", sequence=np.arange(len(curve)))],
                     columns=rr.Scalars.columns(scalars=curve.delta))


def log_xoz(rec: rr.RecordingStream, prefix: str, trace: PlanTrace) -> None:
    """Step G's boundary points and step H's main plane line on XOZ (millimetres)."""
    if trace.xoz is not None:
        rec.log(f"{prefix}/xoz/boundary_left", rr.Points2D(trace.xoz.left_points[:, [0, 2]] * MM, colors=RED, radii=0.8))
        rec.log(f"{prefix}/xoz/boundary_right",
                rr.Points2D(trace.xoz.right_points[:, [0, 2]] * MM, colors=ORANGE, radii=0.8))
    if trace.next_view is not None and trace.next_view.line is not None:
        line = trace.next_view.line
        rec.log(f"{prefix}/xoz/main_plane", rr.LineStrips2D([line.ends_xz * MM], colors=PURPLE, radii=0.6))


def log_hand(rec: rr.RecordingStream, path: str, grasp, spec, color) -> None:
    """One grasp: the TCP pose and the open hand as its collision boxes."""
    boxes = gripper_boxes(spec, grasp.opening_m)
    rec.log(path, _transform(grasp.T_world_tcp), rr.TransformAxes3D(0.04))
    rec.log(f"{path}/hand", rr.Boxes3D(centers=boxes.mean(axis=1), half_sizes=(boxes[:, 1] - boxes[:, 0]) / 2,
                                       colors=[color] * 3, labels=list(BOX_NAMES)))


def log_grasp(rec: rr.RecordingStream, prefix: str, result: PlanResult) -> None:
    """Fig. 6 / 2(j): the chosen grasp, and every ranked grasp under ``world/ranked/<rank>`` with
    its score and approach."""
    spec = result.trace.params.gripper
    log_hand(rec, f"{prefix}/world/grasp", result.grasp, spec, GREEN)
    for rank, grasp in enumerate(result.ranked_grasps):
        path = f"{prefix}/world/ranked/{rank}"
        log_hand(rec, path, grasp, spec, GREEN if rank == 0 else ORANGE)
        rec.log(f"{path}/label", rr.TextDocument(f"#{rank + 1} {grasp.approach} score {grasp.score:.3f} "
                                                 f"{json.dumps({k: round(v, 3) for k, v in grasp.score_parts.items()})}"))


def log_next_view(rec: rr.RecordingStream, prefix: str, trace: PlanTrace) -> None:
    """Step H: the main plane's inliers and the next sensor pose."""
    view = trace.next_view
    rec.log(f"{prefix}/world/next_view", _transform(view.T_world_sensor), rr.TransformAxes3D(0.05))
    if view.line is not None:
        inliers = trace.object_world[view.line.inliers]
        rec.log(f"{prefix}/world/main_plane", rr.Points3D(inliers, colors=PURPLE, radii=0.0015))


def log_plan(rec: rr.RecordingStream, result: PlanResult, prefix: str = "/planner") -> None:
    """Log every intermediate of ``result`` (see the module docstring for the entity paths)."""
    trace = result.trace
    rec.set_time("view", sequence=trace.view_index)
    log_world(rec, prefix, trace)
    log_object_frame(rec, prefix, trace)
    log_xoy(rec, prefix, trace)
    log_search_curve(rec, prefix, trace)
    log_xoz(rec, prefix, trace)
    if result.grasp is not None:
        log_grasp(rec, prefix, result)
    if trace.next_view is not None:
        log_next_view(rec, prefix, trace)
    rec.log(f"{prefix}/summary", rr.TextDocument(json.dumps(result.to_dict(), indent=1), media_type="text/plain"))
