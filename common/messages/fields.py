"""Validated field types shared by the messages."""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import AfterValidator, Field

from zgrasp.common.geometry import rigid_rows_error, rigid_transform_error


def _rigid(value: list[list[float]]) -> list[list[float]]:
    four_by_four = len(value) == 4 and all(len(row) == 4 for row in value)
    error = rigid_rows_error(value) if four_by_four else rigid_transform_error(np.asarray(value, dtype=float))
    if error:
        raise ValueError(error)
    return value


Pose = Annotated[list[list[float]], AfterValidator(_rigid)]
"""A rigid 4x4 homogeneous transform as nested lists (metres)."""

Stamp = Annotated[float, Field(ge=0.0)]
"""Seconds (sim time for sim-driven stamps, else wall time since the epoch)."""

Seq = Annotated[int, Field(ge=0)]


def as_array(pose: list[list[float]]) -> np.ndarray:
    return np.asarray(pose, dtype=float)


def as_pose(T: np.ndarray) -> list[list[float]]:
    return np.asarray(T, dtype=float).tolist()
