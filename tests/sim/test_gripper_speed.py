"""The fingers' speed as the stall and the settle read it: from their mean positions, not their
chattering joint velocities (services/sim/gripper_drive.py)."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.services.sim.gripper_drive import windowed_speed

DT_S = 0.002


def _chattering(steps: int, amplitude_m: float = 0.3e-3, drift_m_s: float = 0.0) -> np.ndarray:
    """Two fingers pressed in place, flipping by ``amplitude_m`` every step (as under PhysX's TGS on a
    light object), drifting at ``drift_m_s``."""
    k = np.arange(steps)
    flip = amplitude_m * (k % 2)
    return np.column_stack([0.03 + flip + drift_m_s * k * DT_S, 0.031 - flip])


def test_a_chattering_pair_that_stays_put_reads_still_with_an_even_window():
    assert windowed_speed(_chattering(40), 6, DT_S) == pytest.approx(0.0, abs=1e-12)


def test_an_odd_window_keeps_a_share_of_the_chatter():
    # 0.3 mm flips over five steps leave 0.06 mm between the two means: 6 mm/s, above the stall's 5
    assert windowed_speed(_chattering(40), 5, DT_S) == pytest.approx(0.3e-3 / 5 / (5 * DT_S))


def test_a_steady_close_reads_its_speed_through_the_chatter():
    assert windowed_speed(_chattering(40, drift_m_s=0.05), 6, DT_S) == pytest.approx(0.05)


def test_no_speed_until_both_windows_are_filled():
    assert windowed_speed(_chattering(11), 6, DT_S) == float("inf")
    assert np.isfinite(windowed_speed(_chattering(12), 6, DT_S))
