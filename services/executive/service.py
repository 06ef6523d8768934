"""Executive service: runs one grasp episode per request on ``…/executive/run``."""

from __future__ import annotations

import argparse
import threading

from common.config import add_param_flags, service_params
from common.messages import EpisodeRequest, EpisodeResult
from common.service_runtime import ServiceRuntime, add_runtime_flags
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
    parser = argparse.ArgumentParser(prog="grasp serve executive", description=__doc__)
    add_runtime_flags(parser)
    add_param_flags(parser)
    args = parser.parse_args(argv)
    params = service_params(ExecutiveParams, "executive", args)
    with ServiceRuntime("executive", args) as rt:
        ExecutiveService(rt, params)
        rt.run_forever()
    return 0
