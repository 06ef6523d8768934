"""The family of approach frames the ``multi_approach`` planner runs steps C-G in.

The paper runs steps D-G once, in the object frame of eq. (1) whose Z is the camera's line of
sight. A grasp that the line of sight cannot give (the lower finger in the table on a short
object, an object too wide across the one scanned axis) is often easy from above or across the
other axis. Each approach here is an object frame with the same origin Oc (step C) and a
different Z (the approach, from the hand into the object): the line of sight, straight down
(-table normal), tilts between them, level with the table along the line of sight's horizontal
part, and straight down tilted to either side across the view; last, straight down over only the
object's top ``approach_top_slab_m`` (``slab_m``: the part the hand meets first, a bottle's neck or
a spray bottle's head, scanned on its own instead of inside the body's wider outline).
Each Z comes with two in-plane Y axes (steps E-F scan along Y and close across it): the cloud's
principal axis across Z, and the axis perpendicular to it. The two straight-down approaches are
scanned again, after all the others, with those axes turned about the table normal by each of
``approach_down_turns_rad``: seen from above, a prism's whole cross-section is its top face, but
step F's rectangles find two nearly parallel walls only when the scan runs across them, and a
random polygon's best pair lies along neither principal axis. Pure numpy.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from zgrasp.services.planner.frames import ObjectFrame, axis_across_view
from zgrasp.services.planner.params import PlannerParams

PAPER_APPROACH = "line_of_sight"   # the paper's own frame of eq. (1)


@dataclass(frozen=True)
class Approach:
    """One object frame to run steps D-G in, and its name (``line_of_sight``, ``down``, ``tilt_k``...)."""

    name: str
    frame: ObjectFrame
    tilt_from_view_rad: float     # angle between this Z and the line of sight
    slab_m: float = 0.0           # > 0: only the object's part within this depth of its nearest point along Z


def frame_from_axes(origin: np.ndarray, z: np.ndarray, y_hint: np.ndarray) -> ObjectFrame:
    """Right-handed frame with Z = ``z`` and Y the part of ``y_hint`` across it; X = Y x Z."""
    z = z / np.linalg.norm(z)
    y = y_hint - (y_hint @ z) * z
    y /= np.linalg.norm(y)
    return ObjectFrame(origin, np.column_stack([np.cross(y, z), y, z]), False)


def slerp(a: np.ndarray, b: np.ndarray, fraction: float) -> np.ndarray:
    """Unit vector ``fraction`` of the way along the great circle from unit ``a`` to unit ``b``."""
    angle = float(np.arccos(np.clip(a @ b, -1.0, 1.0)))
    if angle < 1e-9:
        return a.copy()
    return (np.sin((1 - fraction) * angle) * a + np.sin(fraction * angle) * b) / np.sin(angle)


def approach_directions(view_dir: np.ndarray, up: np.ndarray, params: PlannerParams) -> list[tuple[str, np.ndarray]]:
    """Named approach directions (unit, into the object), the line of sight first, near duplicates dropped.

    ``view_dir`` is the line of sight from the sensor to Oc, ``up`` the table normal.
    """
    down = -up
    out = [("line_of_sight", view_dir), ("down", down)]
    steps = params.approach_tilt_steps
    out += [(f"tilt_{k}", slerp(view_dir, down, k / (steps + 1))) for k in range(1, steps + 1)]
    level = view_dir - (view_dir @ up) * up
    if params.approach_level and np.linalg.norm(level) > 1e-6:
        out.append(("level", level))
    side = np.cross(view_dir, up)
    if params.approach_side_tilt_rad > 0 and np.linalg.norm(side) > 1e-6:
        side /= np.linalg.norm(side)
        for sign, name in ((1.0, "down_right"), (-1.0, "down_left")):
            out.append((name, np.cos(params.approach_side_tilt_rad) * down
                        + sign * np.sin(params.approach_side_tilt_rad) * side))
    kept: list[tuple[str, np.ndarray]] = []
    for name, d in out:
        d = d / np.linalg.norm(d)
        if all(np.arccos(np.clip(d @ k, -1, 1)) >= params.approach_min_separation_rad for _, k in kept):
            kept.append((name, d))
    return kept


def approach_family(points_world: np.ndarray, paper_frame: ObjectFrame, sensor_position: np.ndarray,
                    up: np.ndarray, params: PlannerParams) -> Iterator[Approach]:
    """Every approach frame, the paper's own frame of eq. (1) first, then its 90-degree twin about
    Z, then for each further direction the cloud's principal axis across it and its perpendicular,
    last the straight-down ones (whole object, then top slab) with those axes turned about Z by
    each of ``approach_down_turns_rad``.
    Made one at a time (a generator): a plan that stops early pays for no principal axis it skips."""
    origin = paper_frame.origin
    view_dir = origin - sensor_position
    view_dir /= np.linalg.norm(view_dir)
    paper_y, paper_z = paper_frame.rotation[:, 1], paper_frame.rotation[:, 2]
    yield Approach(PAPER_APPROACH, paper_frame, 0.0)
    yield Approach("line_of_sight_across", frame_from_axes(origin, paper_z, np.cross(paper_z, paper_y)), 0.0)
    down_y = None   # the cloud's principal axis across straight down: every straight-down approach's Y
    for name, z in approach_directions(view_dir, up, params)[1:]:
        y = axis_across_view(points_world, z)
        down_y = y if name == "down" else down_y
        yield from twin_approaches(name, z, y, origin, view_dir)
    down = -up / np.linalg.norm(up)
    down_y = axis_across_view(points_world, down) if down_y is None else down_y   # "down" dropped: a view from above
    slabs = [("down", 0.0)]
    if params.approach_top_slab_m > 0:       # the part the hand meets first from above: a bottle's neck
        slabs.append(("down_top", params.approach_top_slab_m))
        yield from twin_approaches("down_top", down, down_y, origin, view_dir, params.approach_top_slab_m)
    for name, slab_m in slabs:
        for turn in params.approach_down_turns_rad:
            yield from twin_approaches(f"{name}_turn{round(np.degrees(turn))}", down, down_y, origin, view_dir,
                                       slab_m, turn)


def twin_approaches(name: str, z: np.ndarray, y: np.ndarray, origin: np.ndarray, view_dir: np.ndarray,
                    slab_m: float = 0.0, turn_rad: float = 0.0) -> Iterator[Approach]:
    """The approach along ``z`` (unit) with ``y`` (the cloud's principal axis across it,
    :func:`zgrasp.services.planner.frames.axis_across_view`) turned about Z by ``turn_rad`` as Y,
    then its ``_across`` twin (Y turned 90 degrees about Z)."""
    if turn_rad:
        y = np.cos(turn_rad) * y + np.sin(turn_rad) * np.cross(y, z)
    tilt = float(np.arccos(np.clip(z @ view_dir, -1.0, 1.0)))
    yield Approach(name, frame_from_axes(origin, z, y), tilt, slab_m)
    yield Approach(f"{name}_across", frame_from_axes(origin, z, np.cross(z, y)), tilt, slab_m)
