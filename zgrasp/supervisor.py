"""The supervisor of ``grasp up``: what happens when a process of the stack dies.

``restart`` (default): the dead process is started again after a back-off (doubling from
``restart_backoff_initial_s`` up to ``restart_backoff_max_s``, back to the start once it ran
``restart_backoff_reset_after_s``), and the log says so; the executive keeps running, so the
episode that was in progress fails with the phase it was in and still writes its result, index
line and recording, and the next episode runs on the restarted service. When the executive itself
dies mid-episode, the supervisor writes that episode's result, index line and recording (merged from
the parts the other services finished) before restarting it. Clients reconnect to a restarted
router by themselves.

``stop``: the stack stops. Whenever the stack stops (this, Ctrl-C, SIGTERM) the services stop
first, then the executive once the episode in progress (if any) has its result on disk (at most
``episode_grace_s``), the router last.
"""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from zgrasp.common.keys import SERVICES, Keys
from zgrasp.common.messages import EpisodeEvent, EpisodeResult
from zgrasp.common.recording import episode_dir, merge_parts
from zgrasp.common.transport import open_session, subscribe, wait_gone
from zgrasp.services.executive.results import write_result
from zgrasp.stack import OPERATOR, Stack


class SupervisorParams(BaseModel):
    """``grasp up``'s reaction to a process that dies (``config/supervisor.toml``, ``--set``)."""

    model_config = ConfigDict(extra="forbid")

    on_service_death: Literal["restart", "stop"] = Field("restart", description="restart the dead process, or stop the stack")
    restart_backoff_initial_s: float = Field(1.0, gt=0, description="wait before the first restart")
    restart_backoff_max_s: float = Field(30.0, gt=0, description="the back-off doubles per restart up to this")
    restart_backoff_reset_after_s: float = Field(60.0, gt=0,
                                                 description="a process that ran this long restarts with the initial back-off")
    max_restarts: int = Field(10, ge=0, description="give up (and stop the stack) after this many restarts in a row")
    parts_wait_s: float = Field(10.0, gt=0, description="executive died mid-episode: how long the other services "
                                                        "may take to close their recording parts before the merge")
    episode_grace_s: float = Field(120.0, gt=0,
                                   description="on stopping: how long the episode in progress may take to write its result")
    poll_interval_s: float = Field(0.2, gt=0, description="how often the processes are checked")


@dataclass
class _Restarts:
    count: int = 0
    due_s: float | None = None  # monotonic time of the pending restart
    started_s: float = 0.0


class EpisodeWatch:
    """The episode the executive is running, from its events; done once its result is on disk."""

    def __init__(self, stack: Stack, runs_dir: Path):
        self.runs_dir = runs_dir
        self.episode_id = ""
        self.begin: EpisodeEvent | None = None
        self.phase = ""
        self._result: Path | None = None
        self.keys = Keys(stack.robot)
        self.session = open_session(stack.router, config_file=stack.config_for(OPERATOR))
        self._sub = subscribe(self.session, self.keys.executive_events, EpisodeEvent, self._on_event)

    def _on_event(self, ev: EpisodeEvent) -> None:
        if ev.phase == "begin":
            self.episode_id, self.begin, self.phase = ev.episode_id, ev, "begin"
            self._result = episode_dir(self.runs_dir, ev.runs_subdir, ev.episode_id) / "result.json"
        elif ev.episode_id == self.episode_id and ev.phase not in ("end", "done"):
            self.phase = ev.phase

    def write_lost_record(self, why: str, parts_wait_s: float) -> Path | None:
        """The executive died mid-episode: write the result it could not (failed in the phase it was
        in), its index line, and the recording merged from the parts the other services finished
        (they close them when the executive's liveliness token goes). None when no episode was open."""
        begin = self.begin
        if begin is None or not self.in_progress():
            return None
        folder = self._result.parent
        recorders = [self.keys.recording(s) for s in SERVICES if s != "executive"]
        wait_gone(self.session, recorders, parts_wait_s)
        try:
            recording = str(merge_parts(folder))
        except (OSError, subprocess.CalledProcessError):
            recording = ""   # no finished part, or the merge failed: the result still says what happened
        result = EpisodeResult(episode_id=begin.episode_id, object=begin.object or "unknown", seed=begin.seed,
                               planner=begin.planner or "unknown", success=False, failure_phase=self.phase,
                               failure_reason=f"{why} during {self.phase}: the supervisor wrote this record",
                               recording=recording, wall_time_s=max(0.0, time.time() - begin.start_wall_s))
        return write_result(folder.parent, result)

    def in_progress(self) -> bool:
        result = self._result
        return result is not None and not result.exists()

    def close(self) -> None:
        self.session.close()


class Supervisor:
    """Watches a started :class:`Stack` until ``stop_requested()``; returns the exit status."""

    def __init__(self, stack: Stack, params: SupervisorParams, runs_dir: Path, say: Callable[[str], None]):
        self.stack, self.params, self.say = stack, params, say
        now = time.monotonic()
        self.restarts = {name: _Restarts(started_s=now) for name in stack.processes}
        self.watch = EpisodeWatch(stack, runs_dir)

    def run(self, stop_requested: Callable[[float], bool]) -> int:
        """Supervise until a stop is requested (0) or a death means the stack must stop (1)."""
        while not stop_requested(self.params.poll_interval_s):
            if not self._tick(time.monotonic()):
                return 1
        return 0

    def stop_stack(self) -> None:
        """Stop the stack, giving the episode in progress time to write its record."""
        try:
            self.stack.stop(before_executive=self._wait_for_record)
        finally:
            self.watch.close()

    def _tick(self, now: float) -> bool:
        """Handle deaths and due restarts; False when the stack must stop."""
        for name in self.stack.dead():
            state = self.restarts[name]
            if state.due_s is None:
                if not self._schedule(name, state, now):
                    return False
            elif now >= state.due_s:
                pid = self.stack.restart(name)
                state.due_s, state.started_s = None, now
                self.say(f"{name} restarted (pid {pid}, restart {state.count})")
        return True

    def _schedule(self, name: str, state: _Restarts, now: float) -> bool:
        code = self.stack.processes[name].returncode
        died = f"{name} died ({_exit(code)})"
        if name == "executive" and self.watch.in_progress():
            written = self.watch.write_lost_record(f"the executive died ({_exit(code)})", self.params.parts_wait_s)
            died += f" during episode {self.watch.episode_id}; its record is written: {written}"
        if self.params.on_service_death == "stop":
            self.say(f"{died}; stopping the stack (the episode in progress first writes its result)")
            return False
        if now - state.started_s >= self.params.restart_backoff_reset_after_s:
            state.count = 0
        if state.count >= self.params.max_restarts:
            self.say(f"{died}; gave up after {state.count} restarts in a row: stopping the stack")
            return False
        delay = min(self.params.restart_backoff_initial_s * 2 ** state.count, self.params.restart_backoff_max_s)
        state.count += 1
        state.due_s = now + delay
        self.say(f"{died}; restarting it in {delay:.1f} s (restart {state.count} of at most {self.params.max_restarts})")
        return True

    def _wait_for_record(self) -> None:
        """Until the episode in progress has its result on disk, the executive exits, or the grace ends."""
        executive = self.stack.processes["executive"]
        deadline = time.monotonic() + self.params.episode_grace_s
        if self.watch.in_progress():
            self.say(f"waiting up to {self.params.episode_grace_s:.0f} s for episode {self.watch.episode_id} to write its result")
        while self.watch.in_progress() and executive.poll() is None and time.monotonic() < deadline:
            time.sleep(self.params.poll_interval_s)
        if self.watch.in_progress():
            why = "the executive exited" if executive.poll() is not None else f"not within {self.params.episode_grace_s:.0f} s"
            self.say(f"episode {self.watch.episode_id} wrote no result: {why}")


def _exit(code: int | None) -> str:
    return f"killed by signal {-code}" if code is not None and code < 0 else f"exit status {code}"
