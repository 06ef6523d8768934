"""Executive service: runs one grasp episode per request on ``…/executive/run``.

The executive alone names an episode's files: it checks the request's object name and episode id
(plain names) and its ``runs_dir`` (a folder inside the executive's own runs directory) before
anything is created, and makes the episode id itself when none is asked for. Its events name the
episode's folder relative to the runs directory, never a path. Each episode runs under a fresh
lease (``common/messages/lease.py``): while it runs, the robot obeys this executive alone.
"""

from __future__ import annotations

import re
import threading
from dataclasses import dataclass

from zgrasp.common.messages import EpisodeEvent, EpisodeRequest, EpisodeResult
from zgrasp.common.messages.lease import Lease, acting_under
from zgrasp.common.messages.selectors import NAME_PATTERN
from zgrasp.common.recording import PathError, check_name, subdir_within
from zgrasp.common.service_runtime import ServiceRuntime, run_service
from zgrasp.common.transport import RemoteError, serve
from zgrasp.services.executive.cell import episode_class
from zgrasp.services.executive.episode import EpisodeContext
from zgrasp.services.executive.params import ExecutiveParams
from zgrasp.services.executive.results import new_episode_id


@dataclass
class ExecutiveContext(EpisodeContext):
    """The episode context whose events carry the running episode's folder under the runs directory."""

    runs_subdir: str = ""

    def __post_init__(self):
        super().__post_init__()
        publish = self.publish_event
        self.publish_event = lambda ev: publish(self._placed(ev))

    def _placed(self, ev: EpisodeEvent) -> EpisodeEvent:
        return ev.model_copy(update={"runs_subdir": self.runs_subdir})


class ExecutiveService:
    def __init__(self, rt: ServiceRuntime, params: ExecutiveParams):
        self.params, self.runs_dir = params, rt.runs_dir
        self.ctx = ExecutiveContext(rt.session, rt.keys, params, rt.recorder)
        self._busy = threading.Lock()
        self._lease: Lease | None = None
        self._queryable = serve(rt.session, rt.keys.executive_run, EpisodeRequest, self.run, "executive")

    def run(self, req: EpisodeRequest) -> EpisodeResult:
        placed, subdir = self.checked(req)
        if not self._busy.acquire(blocking=False):
            raise RemoteError("busy", "an episode is already running on this robot")
        try:
            self.ctx.runs_subdir = subdir
            self._lease = Lease.new(self.params.exclusive_robot, self._lease)
            with acting_under(self._lease):
                return episode_class(self.ctx, self.params.dry_run or req.dry_run)(self.ctx, placed).run()
        finally:
            self._busy.release()

    def checked(self, req: EpisodeRequest) -> tuple[EpisodeRequest, str]:
        """The request with its names checked and its folder and episode id made by the executive,
        and that folder relative to the runs directory; ``bad_request`` for anything unsafe."""
        try:
            check_name("object name", req.object)
            subdir = subdir_within(self.runs_dir, req.runs_dir or ".")
            episode_id = check_name("episode id", req.episode_id) if req.episode_id else new_episode_id(req.object, req.seed)
        except PathError as e:
            raise RemoteError("bad_request", str(e)) from None
        if not re.fullmatch(NAME_PATTERN, req.planner):
            raise RemoteError("bad_request", f"planner {req.planner[:40]!r} is not a planner name")
        folder = self.runs_dir / subdir if subdir else self.runs_dir
        return req.model_copy(update={"runs_dir": str(folder), "episode_id": episode_id}), subdir


def main(argv: list[str] | None = None) -> int:
    return run_service("executive", __doc__, ExecutiveParams, ExecutiveService, argv)
