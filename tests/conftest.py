"""Fixtures every test folder shares: the planner's default parameters and the one gripper spec."""

from __future__ import annotations

import pytest

from zgrasp.common.gripper import load_gripper_spec
from zgrasp.services.planner.params import PlannerParams


@pytest.fixture(scope="session")
def params() -> PlannerParams:
    return PlannerParams()


@pytest.fixture(scope="session")
def spec():
    return load_gripper_spec()


@pytest.fixture(scope="module")
def router() -> str:
    """A Zenoh router of the test module's own on a free loopback port: its endpoint."""
    from zgrasp.common.transport import open_router
    from zgrasp.stack import free_loopback_endpoint

    endpoint = free_loopback_endpoint()
    hub = open_router(endpoint)
    yield endpoint
    hub.close()
