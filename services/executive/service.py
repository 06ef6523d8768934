"""Executive service: runs one grasp episode per request on ``…/executive/run``."""

from __future__ import annotations

import threading

from common.messages import EpisodeRequest, EpisodeResult
from common.service_runtime import ServiceRuntime, run_service
from common.transport import RemoteError, serve
from services.executive.episode import Episode, EpisodeContext
from services.executive.params import ExecutiveParams


class ExecutiveService:
    def __init__(self, rt: ServiceRuntime, params: ExecutiveParams):
        self.ctx = EpisodeContext(rt.session, rt.keys, params, rt.recorder)
        self._busy = threading.Lock()
        self._queryable = serve(rt.session, rt.keys.executive_run, EpisodeRequest, self.run, "executive")

    def run(self, req: EpisodeRequest) -> EpisodeResult:
        if not self._busy.acquire(blocking=False):
            raise RemoteError("busy", "an episode is already running on this robot")
        try:
            return Episode(self.ctx, req).run()
        finally:
            self._busy.release()


def main(argv: list[str] | None = None) -> int:
    return run_service("executive", __doc__, ExecutiveParams, ExecutiveService, argv)

