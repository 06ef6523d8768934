"""Fixtures every test folder shares: the planner's default parameters and the one gripper spec."""

from __future__ import annotations

import pytest

from common.gripper import load_gripper_spec
from services.planner.params import PlannerParams


@pytest.fixture(scope="session")
def params() -> PlannerParams:
    return PlannerParams()


@pytest.fixture(scope="session")
def spec():
    return load_gripper_spec()
