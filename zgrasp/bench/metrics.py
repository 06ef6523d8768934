"""Benchmark metrics from episode results: success, views, latency, phases, a failure taxonomy.

Every number the report prints comes from here, computed from the result files alone, so a test
(or a reader) can recompute it.
"""

from __future__ import annotations

import math
import re
from collections import Counter, defaultdict
from dataclasses import dataclass, field

import numpy as np

from zgrasp.common.messages import EpisodeResult

SUCCESS = "success"
# failure categories (tests and the report name them through these constants)
NO_OBJECT = "no object segmented (A)"
TOO_WIDE = "no zone: object wider than the hand's range (E)"
ZONE_TOO_NARROW = "zone narrower than the hand (F)"
XOZ_REJECTED = "XOZ balance rejected (G)"
NO_COLLISION_FREE_GRASP = "no collision-free grasp"
NO_NEXT_VIEW = "no next view (H)"
NEXT_VIEW_REFUSED = "next view unreachable / refused"
IK_FAILURE = "IK failure / unreachable"
PREGRASP_COLLISION = "arm collision on the way to pre-grasp"
APPROACH_COLLISION = "collision on approach"
CLOSED_ON_NOTHING = "closed on nothing"
PUSHED_AWAY = "pushed away before the close"
SLIPPED_LIFT = "slipped during lift"
SLIPPED_HOLD = "slipped during hold"
KNOCKED_OFF = "knocked off the table"
SETUP_FAILURE = "setup failure (reset/survey/look)"
SERVICE_ERROR = "service error"
OTHER = "other"
# ... in the order the report lists them
CATEGORIES = (
    NO_OBJECT, TOO_WIDE, ZONE_TOO_NARROW, XOZ_REJECTED, NO_COLLISION_FREE_GRASP, NO_NEXT_VIEW, NEXT_VIEW_REFUSED,
    IK_FAILURE, PREGRASP_COLLISION, APPROACH_COLLISION, CLOSED_ON_NOTHING, PUSHED_AWAY, SLIPPED_LIFT, SLIPPED_HOLD,
    KNOCKED_OFF, SETUP_FAILURE, SERVICE_ERROR, OTHER,
)
PUSHED_M = 0.025       # the object moved this far between the reset and the close
PHASES = ("reset", "open", "survey", "look", "plan", "next_view", "pregrasp", "approach", "close", "lift", "verdict")
_STEP = re.compile(r"^(?:[a-z_]+: )?([A-H]|collision):")


def object_displacement_m(result: EpisodeResult) -> float | None:
    """How far the object moved between the reset and the close (ground truth), or None."""
    gt = result.ground_truth or {}
    try:
        a, b = np.asarray(gt["reset"]["T_world_object"]), np.asarray(gt["close"]["T_world_object"])
    except (KeyError, TypeError, ValueError):
        return None
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3]))


def failure_category(result: EpisodeResult) -> str:
    """The taxonomy of one episode's outcome (``success`` for a held object)."""
    if result.success:
        return SUCCESS
    phase, reason = result.failure_phase, result.failure_reason
    low = reason.lower()
    if phase in ("service", "preflight", "unknown") or low.startswith(("internal:", "no_reply:", "bad_cloud:",
                                                                        "no_cloud:", "unknown_planner:")):
        return SERVICE_ERROR
    if phase == "plan":
        m = _STEP.match(reason)
        step = m.group(1) if m else ""
        if low.startswith(("centroid: the cloud reaches", "min_width: least hull width")):
            step = "E"
        return {"A": NO_OBJECT, "D": TOO_WIDE, "E": TOO_WIDE, "F": ZONE_TOO_NARROW, "G": XOZ_REJECTED,
                "collision": NO_COLLISION_FREE_GRASP, "H": NO_NEXT_VIEW}.get(step, OTHER)
    if phase == "next_view":
        return NEXT_VIEW_REFUSED
    if phase in ("pregrasp", "approach"):
        return _reach_category(phase, reason)
    if "unreachable" in low or "ik_failure" in low:
        return IK_FAILURE
    if phase in ("reset", "open", "survey", "look"):
        return SETUP_FAILURE
    if phase in ("verdict", "lift", "close"):
        if "fell off the table" in low:
            return KNOCKED_OFF
        moved = object_displacement_m(result)
        if moved is not None and moved > PUSHED_M:
            return PUSHED_AWAY          # also when the pads then closed on nothing: the object was gone
        if "closed on nothing" in low:
            return CLOSED_ON_NOTHING
        if "moved in the hand" in low:
            return SLIPPED_HOLD
        if "not lifted" in low or "not between" in low or phase == "lift":
            return SLIPPED_LIFT
    return OTHER


def _reach_category(phase: str, reason: str) -> str:
    """Pre-grasp / approach failures. The executive tries both 180-degree twins of the grasp and joins
    their reasons ("pregrasp <code>: ...; approach <code>: ..."): the furthest stage reached names it."""
    parts = [p.strip() for p in reason.split(";") if p.strip()]
    tagged = [(p.split(" ", 1)[0], p.split(" ", 1)[1] if " " in p else "") for p in parts]
    stages = [(st, rest) for st, rest in tagged if st in ("pregrasp", "approach")]
    if not stages:                       # one untagged reason: the phase it failed in
        stages = [(phase, reason)]
    stage = "approach" if any(st == "approach" for st, _ in stages) else "pregrasp"
    text = " ".join(rest for st, rest in stages if st == stage).lower()
    if "unreachable" in text or "ik_failure" in text:
        return IK_FAILURE
    return APPROACH_COLLISION if stage == "approach" else PREGRASP_COLLISION


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a success rate k/n."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def planning_ms(result: EpisodeResult) -> float | None:
    """Planner compute time of the plan that gave the grasp (its ``timing_ms.total``), or None."""
    t = (result.plan or {}).get("timing_ms", {})
    return float(t["total"]) if "total" in t else None


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def _pct(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


@dataclass
class GroupStats:
    """Aggregates of a set of episodes (one planner, one object or both)."""

    n: int = 0
    success: int = 0
    views: Counter = field(default_factory=Counter)
    success_views: Counter = field(default_factory=Counter)
    planning_ms: list[float] = field(default_factory=list)
    plan_phase_s: list[float] = field(default_factory=list)
    wall_s: list[float] = field(default_factory=list)
    phase_s: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    categories: Counter = field(default_factory=Counter)
    xoy_rad: list[float] = field(default_factory=list)
    xoz_mm: list[float] = field(default_factory=list)

    def add(self, r: EpisodeResult) -> None:
        self.n += 1
        self.success += int(r.success)
        self.views[r.views_used] += 1
        if r.success:
            self.success_views[r.views_used] += 1
        ms = planning_ms(r)
        if ms is not None:
            self.planning_ms.append(ms)
        if "plan" in r.phase_times_s:
            self.plan_phase_s.append(r.phase_times_s["plan"])
        self.wall_s.append(r.wall_time_s)
        for phase, s in r.phase_times_s.items():
            self.phase_s[phase].append(s)
        self.categories[failure_category(r)] += 1
        if r.plan and r.planner == "force_balance":
            self.xoy_rad.append(float(r.plan["xoy_angle"]))
            self.xoz_mm.append(1000.0 * float(r.plan["xoz_diff"]))

    @property
    def rate(self) -> float:
        return self.success / self.n if self.n else 0.0

    @property
    def ci(self) -> tuple[float, float]:
        return wilson_interval(self.success, self.n)

    @property
    def success_within_two_views(self) -> int:
        return sum(c for v, c in self.success_views.items() if v <= 2)

    @property
    def mean_views(self) -> float:
        return sum(v * c for v, c in self.views.items()) / self.n if self.n else 0.0

    def summary(self) -> dict:
        """Plain numbers (for ``summary.json`` and the tables)."""
        return {
            "episodes": self.n, "success": self.success, "success_rate": self.rate, "success_ci95": list(self.ci),
            "views": {str(k): v for k, v in sorted(self.views.items())},
            "success_views": {str(k): v for k, v in sorted(self.success_views.items())},
            "successes_within_2_views": self.success_within_two_views,
            "mean_views": self.mean_views,
            "planning_ms_median": _median(self.planning_ms), "planning_ms_p90": _pct(self.planning_ms, 90),
            "plan_phase_s_median": _median(self.plan_phase_s),
            "wall_s_median": _median(self.wall_s), "wall_s_p90": _pct(self.wall_s, 90),
            "wall_s_total": float(sum(self.wall_s)),
            "phase_s_median": {p: _median(v) for p, v in self.phase_s.items()},
            "categories": dict(self.categories),
            "xoy_rad_median": _median(self.xoy_rad), "xoz_mm_median": _median(self.xoz_mm),
        }


def aggregate(results: list[EpisodeResult]) -> tuple[dict[str, GroupStats], dict[tuple[str, str], GroupStats]]:
    """Stats per planner and per (planner, object)."""
    by_planner: dict[str, GroupStats] = defaultdict(GroupStats)
    by_object: dict[tuple[str, str], GroupStats] = defaultdict(GroupStats)
    for r in results:
        by_planner[r.planner].add(r)
        by_object[(r.planner, r.object)].add(r)
    return dict(by_planner), dict(by_object)
