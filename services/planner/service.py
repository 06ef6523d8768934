"""Planner service: the planners of ``registry.py`` behind ``…/planner/plan``, every step logged to Rerun.

A request carries a cloud, or an empty cloud naming the ``seq`` of one the camera published
(``seq`` 0: the newest). Selector parameters: ``view_index`` (views already used), ``max_views``,
``alternative`` (the caller could not execute the first k answers),
``planner`` (``multi_approach``, the default; ``force_balance``, the paper's; or a baseline).
"""

from __future__ import annotations

import threading
import zlib
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from zgrasp.common.messages import GraspPlan, Message, NextView, NoGrasp, PointCloud
from zgrasp.common.messages.planning import RankedGrasp, ViewCandidate
from zgrasp.common.service_runtime import ServiceRuntime, run_service
from zgrasp.common.transport import SERVE_BACKLOG, SERVE_WORKERS, RemoteError, serve, subscribe
from zgrasp.services.planner.io import CloudError, validate_points, validate_pose_units
from zgrasp.services.planner.params import PlannerParams
from zgrasp.services.planner.pipeline import PlanResult
from zgrasp.services.planner.registry import PLANNERS, NoAlternative
from zgrasp.services.planner.rerun_log import log_plan

KEPT_CLOUDS = max(4, SERVE_WORKERS + SERVE_BACKLOG)  # every query in flight finds its cloud
CLOUD_WAIT_S = 10.0


@dataclass(frozen=True)
class CheckedCloud:
    """A cloud with its points and sensor pose validated (``io.py``), or the one line why not."""

    cloud: PointCloud
    points: np.ndarray | None = None
    T_world_sensor: np.ndarray | None = None
    error: str = ""


def check_cloud(cloud: PointCloud) -> CheckedCloud:
    """Validate a cloud's points and pose once, as it arrives (the plan's query need not wait for it)."""
    try:
        points = validate_points(cloud.points, f"cloud {cloud.seq}")
        # the message's Pose field has checked it is rigid; only its units are left to check
        T = validate_pose_units(np.asarray(cloud.T_world_sensor), f"cloud {cloud.seq} T_world_sensor")
    except CloudError as e:
        return CheckedCloud(cloud, error=str(e))
    return CheckedCloud(cloud, points, T)


class CloudBuffer:
    """The last few clouds published by the camera, by ``seq``, each checked as it arrived."""

    def __init__(self, rt: ServiceRuntime):
        self._cond = threading.Condition()
        self._clouds: OrderedDict[int, CheckedCloud] = OrderedDict()
        self._sub = subscribe(rt.session, rt.keys.camera_cloud, PointCloud, self._store)

    def _store(self, cloud: PointCloud) -> None:
        checked = check_cloud(cloud)   # here, while the query for it is still on its way
        with self._cond:
            self._clouds[cloud.seq] = checked
            while len(self._clouds) > KEPT_CLOUDS:
                self._clouds.popitem(last=False)
            self._cond.notify_all()

    def get(self, seq: int, timeout_s: float) -> CheckedCloud:
        def ready() -> bool:
            return bool(self._clouds) if seq == 0 else seq in self._clouds

        with self._cond:
            if seq and seq not in self._clouds and self._clouds and seq < next(iter(self._clouds)):
                raise RemoteError("no_cloud", f"cloud seq {seq} is no longer kept (oldest kept: "
                                              f"{next(iter(self._clouds))}); capture a new one")
            if not self._cond.wait_for(ready, timeout=timeout_s):
                raise RemoteError("no_cloud", f"no cloud with seq {seq} from the camera within {timeout_s:.0f} s")
            return self._clouds[seq] if seq else next(reversed(self._clouds.values()))


def cloud_crc32(points: np.ndarray) -> int:
    """Checksum of a cloud's bytes: the reply names exactly which cloud was planned on."""
    return zlib.crc32(np.ascontiguousarray(points))  # the buffer itself: no copy


def to_reply(result: PlanResult, cloud: PointCloud, crc32: int | None = None) -> Message:
    """The planner result as a GraspPlan / NextView / NoGrasp message (``crc32``: the cloud's checksum,
    when already known); a grasp or a next view carries the scene's obstacles for the arm's moves."""
    common = dict(cloud_seq=cloud.seq, cloud_crc32=cloud_crc32(cloud.points) if crc32 is None else crc32,
                  cloud_stamp=cloud.stamp, timing_ms=dict(result.timing_ms))
    data = result.to_dict()
    if result.kind == "no_grasp":
        return NoGrasp(reason=result.reason, **common)
    common["obstacles"] = result.obstacles
    if result.kind == "grasp":
        g = result.grasp
        return GraspPlan(T_world_tcp=g.T_world_tcp.tolist(), width=g.width_m, opening=g.opening_m,
                         xoy_angle=g.xoy_angle_rad, xoz_diff=g.xoz_diff_m, reason=result.reason,
                         grasps=[RankedGrasp(**r) for r in data["grasps"]], **common)
    v = result.next_view
    return NextView(T_world_sensor=v.T_world_sensor.tolist(), beta=v.beta_rad, reason=v.reason,
                    candidates=[ViewCandidate(**c) for c in data["next_views"]], **common)


class PlannerService:
    def __init__(self, rt: ServiceRuntime, params: PlannerParams):
        self.rt, self.params = rt, params
        self.clouds = CloudBuffer(rt)
        # zlib releases the GIL: a cloud's checksum is computed beside the planner, not after it
        self._checksums = ThreadPoolExecutor(SERVE_WORKERS, thread_name_prefix="planner:crc32")
        self._queryable = serve(rt.session, rt.keys.planner_plan, PointCloud, self.plan, "planner", with_parameters=True)

    def plan(self, req: PointCloud, query: dict[str, str]) -> Message:
        checked = self.clouds.get(req.seq, CLOUD_WAIT_S) if req.is_empty else check_cloud(req)
        cloud, points, T = checked.cloud, checked.points, checked.T_world_sensor
        if checked.error:
            raise RemoteError("bad_cloud", checked.error)
        try:
            view_index, max_views = int(query.get("view_index", 0)), int(query.get("max_views", self.params.max_views))
            alternative = int(query.get("alternative", 0))
        except ValueError as e:
            raise RemoteError("bad_cloud", str(e)) from e
        planner = query.get("planner", self.params.planner)
        if planner not in PLANNERS:
            raise RemoteError("unknown_planner", f"unknown planner {planner!r} ({', '.join(PLANNERS)})")
        params = self.params.model_copy(update={"max_views": max_views})
        crc32 = self._checksums.submit(cloud_crc32, points)
        try:
            result = PLANNERS[planner](points, T, params, view_index, alternative)
        except NoAlternative as e:
            return NoGrasp(reason=str(e), cloud_seq=cloud.seq)
        self.rt.log_after_reply(lambda rec: log_plan(rec, result))
        return to_reply(result, cloud, crc32.result())

    def close(self) -> None:
        self._checksums.shutdown(wait=False, cancel_futures=True)


def main(argv: list[str] | None = None) -> int:
    return run_service("planner", __doc__, PlannerParams, PlannerService, argv)

