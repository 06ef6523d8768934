"""Is a planned grasp sound on the TRUE mesh? The planner-only evaluator's judge (no physics).

A grasp (TCP pose, docs/DESIGN.md TCP frame: z approach, y closing; and the opening) is sound when

1. the open hand's boxes (``zgrasp.services.planner.collision.gripper_boxes``, built from
   ``common/gripper.py``), swept back along the approach by the executive's pre-grasp distance,
   stay above the table top (every corner at or above it, the table being a plane);
2. none of them meets the object: no point of a dense, seeded sample of the true surface lies in
   the swept boxes (a box cannot enter a closed surface without containing some of it, and the
   sweep starts outside);
3. the pads close into two-contact force closure needing friction at most ``mu_max``
   (``zgrasp.bench.force_closure.required_friction``).

The first failing check names the verdict (a :data:`VERDICTS` entry) with the numbers behind it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from zgrasp.bench.force_closure import PAD_GRID, required_friction
from zgrasp.common.geometry import invert_transform, transform_points
from zgrasp.common.gripper import GripperSpec
from zgrasp.services.planner.collision import (
    box_corners,
    gripper_boxes,
    points_inside_boxes,
    swept_boxes,
)

SOUND = "sound"
VERDICTS = (SOUND, "hand below the table top", "hand hits the object on the approach", "hand hits the object at the grasp",
            "a pad closes on nothing", "a pad starts inside the object", "needs more friction")


@dataclass(frozen=True)
class TrueObject:
    """The object's true mesh in the world and a fixed sample of its surface."""

    vertices: np.ndarray      # (V, 3) world, m
    faces: np.ndarray         # (F, 3)
    surface: np.ndarray       # (S, 3) world points on the surface, m

    @classmethod
    def from_mesh(cls, mesh: trimesh.Trimesh, T_world_object: np.ndarray, samples: int, seed: int = 0) -> TrueObject:
        world = mesh.copy()
        world.apply_transform(T_world_object)
        surface, _ = trimesh.sample.sample_surface(world, samples, seed=seed)
        return cls(np.asarray(world.vertices, float), np.asarray(world.faces, np.int64),
                   np.vstack([surface, world.vertices]))


@dataclass(frozen=True)
class GraspScore:
    verdict: str
    detail: str
    mu_needed: float | None = None

    @property
    def sound(self) -> bool:
        return self.verdict == SOUND


def score_grasp(T_world_tcp: np.ndarray, opening_m: float, obj: TrueObject, table_z_m: float, spec: GripperSpec,
                approach_m: float, mu_max: float, table_margin_m: float = 0.0, pad_rays: int = PAD_GRID) -> GraspScore:
    """The checks of the module doc in order; the first that fails is the verdict. ``table_margin_m``:
    how far above the table top the hand must stay (0: touching it is allowed); ``pad_rays``: the
    force-closure check's rays per pad side."""
    T = np.asarray(T_world_tcp, float)
    boxes = gripper_boxes(spec, opening_m)
    swept = swept_boxes(boxes, approach_m)
    lowest = float(transform_points(T, box_corners(swept).reshape(-1, 3))[:, 2].min())
    if lowest < table_z_m + table_margin_m:
        return GraspScore(VERDICTS[1], f"{(table_z_m - lowest) * 1000:.1f} mm below the table top")
    in_tcp = transform_points(invert_transform(T), obj.surface)
    if points_inside_boxes(in_tcp, boxes, 0.0).any():
        return GraspScore(VERDICTS[3], "the open hand at the grasp pose overlaps the true object")
    if points_inside_boxes(in_tcp, swept, 0.0).any():
        return GraspScore(VERDICTS[2], f"the hand's sweep over the last {approach_m * 1000:.0f} mm meets the true object")
    closure = required_friction(obj.vertices, obj.faces, T, opening_m, spec, grid=pad_rays)
    if closure.contacts is None:
        verdict = VERDICTS[5] if "inside" in closure.reason else VERDICTS[4]
        return GraspScore(verdict, closure.reason)
    mu = closure.mu_needed
    if not mu <= mu_max:
        return GraspScore(VERDICTS[6], f"needs mu {mu:.2f} > {mu_max:g} ({closure.reason})",
                          float(mu) if np.isfinite(mu) else None)
    return GraspScore(SOUND, f"mu {mu:.2f} ({closure.reason})", float(mu))
