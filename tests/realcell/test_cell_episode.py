"""The executive's episode without the simulator, and its dry run (services/executive/cell.py),
run in the test process against real service processes on loopback.

- Dry run against a sim stack: it looks, plans and checks every move, and the arm service never
  gets a move (its log has none) and the arm has not moved.
- A cell with no simulator at all: the camera replays an MCAP recorded from the sim stack, the
  arm is the ``virtual`` backend, the gripper is the ``robotiq_2f85`` backend against a loopback
  URCap stand-in holding a 40 mm object: the episode runs to a gripper verdict (a box, which the
  planner grasps from one view: the replay has no second one).
"""

import os
import sys

import numpy as np
import pytest

from tests.realcell.conftest import look_at_an_object, run_grasp, service_process
from tests.realcell.urcap import FakeURCap
from zgrasp.common.keys import Keys
from zgrasp.common.messages import EpisodeRequest, EpisodeResult, JointState
from zgrasp.common.recording import EpisodeRecorder
from zgrasp.common.transport import Latest, open_session, request, wait_alive
from zgrasp.services.executive.cell import CellEpisode, DryRunEpisode, episode_class
from zgrasp.services.executive.episode import Episode
from zgrasp.services.executive.params import ExecutiveParams
from zgrasp.services.executive.service import ExecutiveContext
from zgrasp.stack import Stack, free_loopback_endpoint


@pytest.fixture(scope="module")
def sim_stack(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    logs = tmp_path_factory.mktemp("logs")
    stack = Stack(robot=f"dry{os.getpid()}", router=free_loopback_endpoint(), log=sys.stdout, log_dir=logs,
                  services=("sim", "arm", "gripper", "camera", "planner"), extra_env={"ZGRASP_RUNS_DIR": str(runs)})
    stack.start(ready_timeout_s=300.0)
    client = open_session(stack.router)
    try:
        look_at_an_object(client, Keys(stack.robot))
        yield stack, client, runs, logs
    finally:
        client.close()
        stack.stop()


def context(client, robot: str, **params) -> ExecutiveContext:
    return ExecutiveContext(client, Keys(robot), ExecutiveParams(**params), EpisodeRecorder("executive"))


def test_dry_run_plans_and_checks_but_the_arm_never_moves(sim_stack):
    stack, client, runs, logs = sim_stack
    keys = Keys(stack.robot)
    joints = Latest(client, keys.arm_joint_states, JointState)
    before = joints.wait(10.0)
    ctx = context(client, stack.robot)
    assert episode_class(ctx, dry_run=True) is DryRunEpisode
    assert episode_class(ctx, dry_run=False) is Episode  # the sim is required (the default) and alive
    result = DryRunEpisode(ctx, EpisodeRequest(object="water_bottle", seed=0, runs_dir=str(runs))).run()
    assert (result.failure_phase, result.success) == ("verdict", False), result.failure_reason
    assert result.failure_reason.startswith("dry run: a grasp was planned and its")
    assert result.plan and result.views_used >= 1
    after = joints.wait(10.0, after_count=joints.count)
    np.testing.assert_allclose(after.positions, before.positions, atol=1e-4)
    arm_log = (logs / f"{stack.robot}-arm.log").read_text()
    assert "move " in arm_log  # the survey move of the fixture went through the arm service ...
    assert arm_log.count("move ") == 1  # ... and nothing of the dry run did


def test_a_cell_without_a_simulator_runs_to_the_grippers_verdict(sim_stack, tmp_path):
    stack, client, runs, _ = sim_stack
    look_at_an_object(client, Keys(stack.robot), "box")  # a box: graspable from the one view the replay has
    view = tmp_path / "view.mcap"
    rec = run_grasp(["record", str(view), "--robot", stack.robot, "--router", stack.router, "--capture", "1"], stack.router)
    assert rec.returncode == 0, rec.stderr
    robot, urcap = f"cell{os.getpid()}", FakeURCap(object_m=0.040)
    flags = {
        "camera": ["--set", "backend=replay", "--set", f"backends.replay.path={view}"],
        "arm": ["--set", "backend=virtual"],
        "gripper": ["--set", "backend=robotiq_2f85", "--set", "backends.robotiq_2f85.host=127.0.0.1",
                    "--set", f"backends.robotiq_2f85.port={urcap.port}", "--set", "backends.robotiq_2f85.poll_period_s=0.001"],
        "planner": [],
    }
    try:
        with (service_process("camera", robot, stack.router, flags["camera"]),
              service_process("arm", robot, stack.router, flags["arm"]),
              service_process("gripper", robot, stack.router, flags["gripper"]),
              service_process("planner", robot, stack.router, flags["planner"])):
            assert not wait_alive(client, [Keys(robot).alive(s) for s in flags], timeout_s=120)
            ctx = context(client, robot, hold_s=0.2, required_services=["camera", "planner", "arm", "gripper"])
            assert episode_class(ctx, dry_run=False) is CellEpisode  # no alive/sim for this robot
            result = CellEpisode(ctx, EpisodeRequest(object="box", seed=0, runs_dir=str(runs))).run()
    finally:
        urcap.close()
    assert result.success, (result.failure_phase, result.failure_reason)
    assert result.verdict["reason"].startswith("gripper: still on the object")
    assert result.ground_truth == {}
    assert "SET ACT 1" in urcap.log and urcap.log.count("SET GTO 1") >= 3  # open, close, close again


@pytest.mark.parametrize("asked_by", ["executive parameter", "episode request"])
def test_the_executive_service_runs_a_dry_run_when_asked(sim_stack, asked_by):
    stack, client, runs, logs = sim_stack
    moves_before = (logs / f"{stack.robot}-arm.log").read_text().count("move ")
    by_param = asked_by == "executive parameter"
    args = (["--set", "dry_run=true"] if by_param else []) + ["--runs-dir", str(runs)]
    with service_process("executive", stack.robot, stack.router, args):
        assert not wait_alive(client, [Keys(stack.robot).alive("executive")], timeout_s=120)
        req = EpisodeRequest(object="water_bottle", seed=1, dry_run=not by_param)
        result = request(client, Keys(stack.robot).executive_run, req, EpisodeResult, timeout_s=300)
    assert result.failure_reason.startswith("dry run: a grasp was planned"), result.failure_reason
    assert (runs / result.episode_id / "result.json").exists()
    assert (logs / f"{stack.robot}-arm.log").read_text().count("move ") == moves_before  # the arm got nothing
