"""The gripper spec shared by the sim, the planner and the evaluation (``config/gripper_spec.toml``)."""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, NonNegativeFloat, PositiveFloat

from zgrasp.common.config import CONFIG_DIR, load_toml

GRIPPER_TOML = CONFIG_DIR / "gripper_spec.toml"


class GripperSpec(BaseModel):
    """Parallel-jaw gripper geometry in the TCP frame of docs/DESIGN.md (z approach, y closing).

    The TCP sits between the pads, at the middle of their length.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    max_opening_m: PositiveFloat = 0.085
    pad_width_m: PositiveFloat = 0.022
    pad_length_m: PositiveFloat = 0.040
    finger_thickness_m: PositiveFloat = 0.010
    palm_size_y_m: PositiveFloat = 0.10
    palm_size_x_m: PositiveFloat = 0.04
    palm_size_z_m: PositiveFloat = 0.03
    palm_gap_m: PositiveFloat = 0.005
    max_force_n: PositiveFloat = 40.0
    finger_table_clearance_m: NonNegativeFloat = 0.003   # the one table clearance of the fingers: planner and arm

    @property
    def finger_capsule_radius_m(self) -> float:
        """Radius of a finger as a capsule (the arm's collision model): half the pad width."""
        return self.pad_width_m / 2

    def finger_capsules(self) -> tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...]:
        """The two fingers as capsule axes (end points in the TCP frame, at the widest opening),
        radius :attr:`finger_capsule_radius_m`: from the palm's near face to the pad tips. The arm's
        table check and the planner's both use this model with ``finger_table_clearance_m``."""
        y = self.max_opening_m / 2 + self.finger_thickness_m / 2
        back, tip = self.palm_near_face_z_m, self.pad_length_m / 2 - self.finger_capsule_radius_m
        return tuple(((0.0, side * y, back), (0.0, side * y, tip)) for side in (1.0, -1.0))

    @property
    def palm_near_face_z_m(self) -> float:
        """TCP-frame z of the palm's near face (negative: behind the pads)."""
        return -(self.pad_length_m / 2 + self.palm_gap_m)


def load_gripper_spec(path: str | Path | None = None) -> GripperSpec:
    """Read the gripper spec TOML (default: the repository's ``config/gripper_spec.toml``)."""
    return GripperSpec(**load_toml(Path(path) if path else GRIPPER_TOML))
