"""The executive's contract over real Zenoh: every phase's failure still writes the result, its
index line and the merged recording, and an arm refusal makes it ask the planner again.

The stack here is the real sim, arm, gripper, camera and planner on a robot id of its own; each
scenario starts a real executive process with the parameters that make one phase fail.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tests.common.inbox import Inbox
from tests.services.test_episode import column
from zgrasp.common.keys import Keys
from zgrasp.common.messages import EpisodeEvent, EpisodeRequest, EpisodeResult
from zgrasp.common.transport import open_session, request, wait_alive, wait_gone
from zgrasp.stack import Stack, free_loopback_endpoint, service_command

READY_S = 120.0                    # bounds on event waits on a loaded machine, never timing assertions
EPISODE_TIMEOUT_S = 300.0
PARTIAL = ("sim", "arm", "gripper", "camera", "planner")

# scenario: executive --set overrides, episode request fields, the phase that fails, words in the reason
SCENARIOS = {
    "preflight": (['required_services=["sim","ghost"]', "service_wait_s=0.5"], {}, "preflight", "ghost"),
    "reset": ([], {"object": "no_such_object"}, "reset", "no_such_object"),
    "survey": (["survey_eye_m=[3.0,0.0,0.5]"], {}, "survey", "unreachable"),
    "look": (["capture_timeout_s=0.001"], {}, "look", "no_reply"),
    "plan": ([], {"planner": "no_such_planner"}, "plan", "no_such_planner"),
    "verdict": (["min_lift_m=0.5"], {}, "verdict", "not lifted"),
}


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    """Everything but the executive, recording under one runs directory."""
    runs = tmp_path_factory.mktemp("runs")
    stack = Stack(robot=f"exec{os.getpid()}", router=free_loopback_endpoint(), services=PARTIAL,
                  log_dir=tmp_path_factory.mktemp("logs"), log=sys.stdout, runs_dir=runs)
    stack.start(ready_timeout_s=240.0)
    session = open_session(stack.router)
    yield stack, session, runs
    session.close()
    stack.stop()


class Executive:
    """One executive process with ``--set`` overrides; a new one replaces it when they differ."""

    def __init__(self, stack: Stack, session, runs):
        self.stack, self.session, self.runs = stack, session, runs
        self.keys = Keys(stack.robot)
        self.proc: subprocess.Popen | None = None
        self.sets: tuple[str, ...] | None = None

    def use(self, sets: tuple[str, ...]) -> None:
        if self.proc is not None and self.sets == sets and self.proc.poll() is None:
            return
        self.stop()
        flags = ["--runs-dir", str(self.runs), *(a for s in sets for a in ("--set", s))]
        self.proc = subprocess.Popen([*service_command("executive", self.stack.robot, self.stack.router), *flags],
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.sets = sets
        assert wait_alive(self.session, [self.keys.alive("executive")], READY_S) == [], "executive never came up"

    def stop(self) -> None:
        if self.proc is None:
            return
        self.proc.terminate()
        self.proc.wait(timeout=60)
        assert wait_gone(self.session, [self.keys.alive("executive")], READY_S) == []
        self.proc = None

    def run(self, folder: str, **fields) -> EpisodeResult:
        req = EpisodeRequest(runs_dir=str(self.runs / folder), **{"object": "water_bottle", "seed": 0, **fields})
        return request(self.session, self.keys.executive_run, req, EpisodeResult, timeout_s=EPISODE_TIMEOUT_S)


@pytest.fixture(scope="module")
def executive(cell):
    stack, session, runs = cell
    ex = Executive(stack, session, runs)
    yield ex
    ex.stop()


def assert_written(result: EpisodeResult, folder, phase: str) -> list[str]:
    """result.json, one index line and a merged recording whose event log ends the failed phase;
    returns the recorded event log."""
    episode = folder / result.episode_id
    assert json.loads((episode / "result.json").read_text()) == result.header_fields()
    index = [json.loads(line) for line in (folder / "index.jsonl").read_text().splitlines()]
    assert [(r["episode_id"], r["success"], r["failure_phase"]) for r in index] == [(result.episode_id, False, phase)]
    rrd = episode / "episode.rrd"
    assert result.recording == str(rrd) and rrd.exists(), result.recording
    log = [t for row in column(rrd, "/executive/events", "text") for t in (row if isinstance(row, list) else [row])]
    assert any(text.startswith(f"done: failed in {phase}") for text in log), log
    return log


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_a_failed_phase_still_writes_result_index_and_recording(executive, scenario):
    sets, fields, phase, needle = SCENARIOS[scenario]
    executive.use(tuple(sets))
    result = executive.run(scenario, **fields)
    assert not result.success and result.failure_phase == phase, (result.failure_phase, result.failure_reason)
    assert needle in result.failure_reason, result.failure_reason
    assert_written(result, executive.runs / scenario, phase)
    parts = {p.stem for p in (executive.runs / scenario / result.episode_id / "parts").glob("*.rrd")}
    assert parts == {*PARTIAL, "executive"}, parts          # every live service's part, all finished


def test_an_arm_refusal_makes_the_executive_ask_the_planner_again(executive):
    """No pre-grasp 1.5 m back along the approach is reachable (and no nearer one is tried): each
    grasp the planner gives is refused by the arm (both twins), and the executive asks the planner
    for its next answer."""
    executive.use(("pregrasp_offset_m=1.5", "pregrasp_near_offset_m=0"))
    events = Inbox(executive.session, executive.keys.executive_events, EpisodeEvent)
    try:
        result = executive.run("refused")
    finally:
        events.close()
    assert not result.success
    refusals = [r for r in result.failure_reason.split("; ") if "pregrasp" in r]
    assert len(refusals) >= 2, result.failure_reason
    phases = [e.phase for e in events.messages if e.episode_id == result.episode_id and e.detail == "start"]
    assert phases and phases[0] == "reset", f"the episode's events did not all arrive: {phases}"
    first_refusal = phases.index("pregrasp")
    assert "plan" in phases[first_refusal:], f"the planner was not asked again after the refusal: {phases}"
    assert "approach" not in phases                          # nothing was executed past a refused pre-grasp
    assert_written(result, executive.runs / "refused", result.failure_phase)
