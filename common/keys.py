"""The key space: every Zenoh key of one robot, under ``zgrasp/{robot}``."""

from __future__ import annotations

from dataclasses import dataclass

ROOT = "zgrasp"
DEFAULT_ROBOT = "sim0"
SERVICES = ("sim", "camera", "planner", "arm", "gripper", "executive")


@dataclass(frozen=True)
class Keys:
    """Key expressions for one robot id."""

    robot: str = DEFAULT_ROBOT

    @property
    def prefix(self) -> str:
        return f"{ROOT}/{self.robot}"

    # camera
    @property
    def camera_cloud(self) -> str:
        return f"{self.prefix}/camera/cloud"

    @property
    def camera_capture(self) -> str:
        return f"{self.prefix}/camera/capture"

    # planner
    @property
    def planner_plan(self) -> str:
        return f"{self.prefix}/planner/plan"

    # arm
    @property
    def arm_joint_states(self) -> str:
        return f"{self.prefix}/arm/joint_states"

    @property
    def arm_move(self) -> str:
        return f"{self.prefix}/arm/move"

    # gripper
    @property
    def gripper_command(self) -> str:
        return f"{self.prefix}/gripper/command"

    @property
    def gripper_state(self) -> str:
        return f"{self.prefix}/gripper/state"

    # executive
    @property
    def executive_run(self) -> str:
        return f"{self.prefix}/executive/run"

    @property
    def executive_events(self) -> str:
        return f"{self.prefix}/executive/events"

    # sim (hardware level, sim backend only)
    def sim(self, name: str) -> str:
        return f"{self.prefix}/sim/{name}"

    # liveliness
    def alive(self, service: str) -> str:
        return f"{self.prefix}/alive/{service}"

    def recording(self, service: str) -> str:
        """Held while ``service`` has the current episode's recording part open."""
        return f"{self.prefix}/recording/{service}"

    @property
    def alive_all(self) -> str:
        return f"{self.prefix}/alive/*"


ALL_ROBOTS_ALIVE = f"{ROOT}/*/alive/*"
