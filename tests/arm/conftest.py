"""Fixtures shared by the arm tests: the robot as mounted and the arm's default parameters."""

import pytest

from zgrasp.common.robot_model import load_robot_model
from zgrasp.services.arm.params import ArmParams


@pytest.fixture(scope="module")
def model():
    return load_robot_model()


@pytest.fixture(scope="module")
def params():
    return ArmParams()
