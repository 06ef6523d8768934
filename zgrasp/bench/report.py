"""The benchmark report: ``report.md`` + PNG plots + ``summary.json``, from the result files alone.

One bench (``runs/bench-<id>/``) or several combined (``grasp bench --report ID1,ID2``: e.g. the
same episodes run once per planner). Every number is recomputed from the episodes' ``result.json``
files (see :mod:`zgrasp.bench.metrics`); the XOY search curve is read back from an episode's
``episode.rrd``.
"""

from __future__ import annotations

import json
import os
import platform
import re
import subprocess
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from zgrasp.bench.episodes import PAPER_OBJECTS, BenchDir, Manifest, atomic_write
from zgrasp.bench.force_closure import MU_SWEEP, grasp_quality
from zgrasp.bench.metrics import CATEGORIES, PHASES, SUCCESS, GroupStats, aggregate, failure_category
from zgrasp.common.gripper import load_gripper_spec
from zgrasp.common.messages import EpisodeResult
from zgrasp.services.planner.registry import DEFAULT_PLANNER, PAPER_PLANNER

# the paper's Tables I (simulation) and II (experiment): XOY (rad), XOZ (mm), per object
PAPER_TABLES = {
    "spray_bottle": {"I": (0.108467, 2.185), "II": (0.117421, 2.63541)},
    "ikea_cup": {"I": (0.797198, 0.4709), "II": (0.218525, 0.50485)},
    "water_bottle": {"I": (0.0446418, 0.01)},
    "oatmeal_box": {"I": (0.000365332, 1.56499)},
    "beer_bottle": {"II": (0.0176721, 0.36314)},
    "mayo_jar": {"II": (0.326855, 0.00208144)},
}
GOAL_SUCCESS = 0.95
GOAL_FIRST_VIEW = 0.80
GOAL_LIBRARY_MIN = 30.0
SEARCH_CURVE_ENTITY = "/planner/force_balance/delta"
PLANNER_ORDER = ("force_balance", "centroid", "min_width")
FIRST_VIEW = {"survey": "the executive's survey view",
              "random": "a seeded random survey view per episode (`--cameras random`, zgrasp/bench/cameras.py)"}


# --- loading -----------------------------------------------------------------------------------------
class BenchData:
    """The manifests, sessions and results of one or more bench directories."""

    def __init__(self, benches: list[BenchDir]):
        self.benches = benches
        self.manifests: list[Manifest] = [b.read_manifest() for b in benches]
        self.results: list[EpisodeResult] = []
        self.dirs: dict[str, Path] = {}           # episode_id -> its directory
        self.expected = 0
        seen: set[str] = set()
        for bench, manifest in zip(benches, self.manifests):
            self.expected += len(manifest.episodes)
            for ep in manifest.episodes:
                r = bench.read_result(ep)
                if r is None or ep.key in seen:
                    continue
                seen.add(ep.key)
                self.results.append(r)
                self.dirs[r.episode_id] = bench.episode_dir(ep)
        self.sessions = [s for b in benches for s in read_sessions(b)]

    @property
    def planners(self) -> list[str]:
        found = {r.planner for r in self.results} | {p for m in self.manifests for p in m.planners}
        return sorted(found, key=lambda p: (PLANNER_ORDER.index(p) if p in PLANNER_ORDER else 99, p))

    @property
    def objects(self) -> list[str]:
        return list(dict.fromkeys(o for m in self.manifests for o in m.objects))

    @property
    def commands(self) -> list[str]:
        return [c for m in self.manifests for c in (m.commands or [])]

    @property
    def bench_wall_s(self) -> float:
        return float(sum(s.get("wall_s", 0.0) for s in self.sessions))

    @property
    def episodes_per_min_per_core(self) -> float | None:
        """Episodes the sessions ran per wall minute per CPU core of this machine (throughput)."""
        run = sum(s.get("episodes_run", 0) for s in self.sessions)
        return run / (self.bench_wall_s / 60) / (os.cpu_count() or 1) if self.bench_wall_s > 0 else None


def read_sessions(bench: BenchDir) -> list[dict]:
    path = bench.path / "sessions.jsonl"
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            continue
    return out


# --- the XOY search curve from a recording --------------------------------------------------------------
def search_curves(rrd_path: str | Path) -> list[np.ndarray]:
    """The delta-per-rectangle curves (Fig. 5) the planner logged, one per view, in log order."""
    from rerun.chunk import RrdReader

    curves: list[list[tuple[int, float]]] = []
    for chunk in RrdReader(str(rrd_path)).stream():
        if str(chunk.entity_path) != SEARCH_CURVE_ENTITY:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "rectangle" not in names:
            continue
        value_col = next(n for n in names if n.endswith("scalars"))
        index = batch.column("rectangle").to_pylist()
        values = [v[0] if isinstance(v, list) else v for v in batch.column(value_col).to_pylist()]
        for i, v in zip(index, values):
            if not curves or (curves[-1] and i <= curves[-1][-1][0]):
                curves.append([])
            curves[-1].append((int(i), float(v)))
    return [np.array(c) for c in curves if c]


def chosen_rectangle(result: EpisodeResult) -> int | None:
    m = re.search(r"rectangle (\d+) of", (result.plan or {}).get("reason", ""))
    return int(m.group(1)) if m else None


def typical_episode(results: list[EpisodeResult], dirs: dict[str, Path]) -> EpisodeResult | None:
    """A force-balance success with one view whose XOY angle is the median of those (a recording on disk)."""
    pool = [r for r in results if r.planner == "force_balance" and r.success and r.views_used == 1 and r.plan
            and (dirs[r.episode_id] / "episode.rrd").exists()]
    if not pool:
        pool = [r for r in results if r.planner == "force_balance" and r.plan
                and (dirs[r.episode_id] / "episode.rrd").exists()]
    if not pool:
        return None
    pool.sort(key=lambda r: r.plan["xoy_angle"])
    return pool[len(pool) // 2]


# --- plots -------------------------------------------------------------------------------------------------
def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_success(out: Path, planners, objects, by_object) -> str:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(max(6, 0.9 * len(objects) + 2), 3.6))
    width = 0.8 / max(1, len(planners))
    x = np.arange(len(objects))
    for k, p in enumerate(planners):
        rates = [100 * by_object[(p, o)].rate if (p, o) in by_object else 0 for o in objects]
        ax.bar(x + (k - (len(planners) - 1) / 2) * width, rates, width, label=p)
    ax.set_xticks(x, objects, rotation=30, ha="right")
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 105)
    ax.axhline(100 * GOAL_SUCCESS, color="grey", lw=0.8, ls="--")
    ax.legend(fontsize=8)
    ax.set_title("Success per object (physics verdict: lifted and held)")
    fig.tight_layout()
    fig.savefig(out / "success_by_object.png", dpi=110)
    plt.close(fig)
    return "success_by_object.png"


def plot_latency(out: Path, planners, by_planner) -> str:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    all_ms = [v for p in planners for v in by_planner[p].planning_ms] or [1.0]
    all_s = [v for p in planners for v in by_planner[p].wall_s] or [1.0]
    ms_bins, s_bins = np.linspace(0, max(all_ms) * 1.02, 40), np.linspace(0, max(all_s) * 1.02, 40)
    for p in planners:
        if by_planner[p].planning_ms:
            axes[0].hist(by_planner[p].planning_ms, bins=ms_bins, alpha=0.55, label=p)
        if by_planner[p].wall_s:
            axes[1].hist(by_planner[p].wall_s, bins=s_bins, alpha=0.55, label=p)
    axes[0].set_xlabel("planner compute time of the final plan (ms)")
    axes[1].set_xlabel("episode wall time (s)")
    for ax in axes:
        ax.set_ylabel("episodes")
        if ax.get_legend_handles_labels()[0]:   # a panel no planner has values for
            ax.legend(fontsize=8)
    fig.suptitle("Latency distribution")
    fig.tight_layout()
    fig.savefig(out / "latency.png", dpi=110)
    plt.close(fig)
    return "latency.png"


def plot_views(out: Path, planners, by_planner) -> str:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 3.2))
    views = sorted({v for p in planners for v in by_planner[p].views})
    width = 0.8 / max(1, len(planners))
    for k, p in enumerate(planners):
        s = by_planner[p]
        ok = [s.success_views.get(v, 0) for v in views]
        bad = [s.views.get(v, 0) - s.success_views.get(v, 0) for v in views]
        xs = np.arange(len(views)) + (k - (len(planners) - 1) / 2) * width
        ax.bar(xs, ok, width, color=f"C{k}", label=f"{p}: held")
        ax.bar(xs, bad, width, bottom=ok, color=f"C{k}", label=f"{p}: failed", alpha=0.35)
    ax.set_xticks(np.arange(len(views)), [f"{v} view{'s' if v != 1 else ''}" for v in views])
    ax.set_ylabel("episodes")
    ax.legend(fontsize=7)
    ax.set_title("Views used per episode")
    fig.tight_layout()
    fig.savefig(out / "views.png", dpi=110)
    plt.close(fig)
    return "views.png"


def plot_mu(out: Path, planners, quality) -> str:
    plt = _plt()
    labels = CLOSURE_COLUMNS
    fig, ax = plt.subplots(figsize=(8, 3.4))
    width = 0.8 / max(1, len(planners))
    for k, p in enumerate(planners):
        c = Counter(_closure_kind(q["planned"]) for q in quality.get(p, {}).values())
        ax.bar(np.arange(len(labels)) + (k - (len(planners) - 1) / 2) * width, [c.get(lb, 0) for lb in labels],
               width, label=p)
    ax.set_xticks(np.arange(len(labels)), [lb.replace(" ", "\n", 1) if len(lb) > 4 else lb for lb in labels],
                  fontsize=7)
    ax.set_xlabel("least friction coefficient with two-contact force closure (true mesh, planned grasp)")
    ax.set_ylabel("planned grasps")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "force_closure_mu.png", dpi=110)
    plt.close(fig)
    return "force_closure_mu.png"


def plot_search_curve(out: Path, result: EpisodeResult, curves: list[np.ndarray]) -> str | None:
    if not curves:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    for k, c in enumerate(curves):
        ax.plot(c[:, 0], c[:, 1], lw=1.2, label=f"view {k + 1}")
    best = chosen_rectangle(result)
    last = curves[-1]
    if best is not None and best in set(last[:, 0].astype(int)):
        v = last[last[:, 0].astype(int) == best, 1][0]
        ax.plot([best], [v], "o", color="red", label=f"chosen rectangle {best}: delta = {v:.4f} rad")
    ax.set_xlabel("rectangle index along Y (scan position)")
    ax.set_ylabel("XOY angle delta (rad)")
    ax.set_title(f"XOY force-balance search (Fig. 5): {result.object}, seed {result.seed}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "xoy_search_curve.png", dpi=110)
    plt.close(fig)
    return "xoy_search_curve.png"


# --- tables ------------------------------------------------------------------------------------------------
def _fmt(v, spec=".1f", none="-") -> str:
    return none if v is None else format(v, spec)


def _mu_label(mu) -> str:
    return "none" if mu is None else f"{mu:.1f}"


def _table(header: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return out


def machine_line() -> str:
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).resolve().parents[2], timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True,
                               cwd=Path(__file__).resolve().parents[2], timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "?", ""
    return (f"{os.cpu_count()} CPU cores, {platform.machine()}, Python {platform.python_version()}, "
            f"git {commit or '?'}{' + uncommitted changes' if dirty else ''}")


def paired(results: list[EpisodeResult], a: str, b: str) -> tuple[int, int, int, int]:
    """On the (object, seed) episodes both planners ran: both held, only a, only b, neither."""
    by = defaultdict(dict)
    for r in results:
        by[(r.object, r.seed)][r.planner] = r.success
    both = only_a = only_b = neither = 0
    for outcome in by.values():
        if a in outcome and b in outcome:
            x, y = outcome[a], outcome[b]
            both += x and y
            only_a += x and not y
            only_b += y and not x
            neither += not x and not y
    return both, only_a, only_b, neither


def compute_quality(results: list[EpisodeResult]) -> dict[str, dict[str, dict]]:
    """``{planner: {episode_id: {"planned": ..., "executed": ...}}}``: force closure of every episode's
    grasp on the true mesh, as planned (the object where it was when the camera took the cloud the
    grasp was planned from, the planned TCP) and as executed (object and TCP where the ground truth
    had them at the close)."""
    spec = load_gripper_spec()
    out: dict[str, dict[str, dict]] = defaultdict(dict)
    for r in results:
        planned = grasp_quality(r, spec, "planned")
        if planned is None:
            continue
        executed = grasp_quality(r, spec, "close")
        out[r.planner][r.episode_id] = {"planned": planned.to_dict(),
                                        "executed": executed.to_dict() if executed is not None else None}
    return dict(out)


def _closure_kind(q: dict | None) -> str:
    """A force-closure dict as one column label: the mu class, or why there is none."""
    if q is None:
        return "-"
    if q["mu_class"] is not None:
        return f"{q['mu_class']:.1f}"
    if "inside" in q["reason"]:
        return "hand intersects object"
    if "nothing" in q["reason"]:
        return "a pad touches nothing"
    return "no closure <= 1.2"


CLOSURE_COLUMNS = [f"{mu:.1f}" for mu in MU_SWEEP] + ["no closure <= 1.2", "hand intersects object",
                                                       "a pad touches nothing"]


def goals(data: BenchData, by_planner: dict[str, GroupStats], by_object) -> list[list[str]]:
    """Issue 8's targets for the default planner (the paper's when the default was not benched)."""
    rows = []
    name = DEFAULT_PLANNER if DEFAULT_PLANNER in by_planner else PAPER_PLANNER
    fb = by_planner.get(name)
    paper_set = set(PAPER_OBJECTS)
    paper_fb = GroupStats()
    on_paper = [r for r in data.results if r.planner == name and r.object in paper_set]
    for r in on_paper:
        paper_fb.add(r)
    if paper_fb.n:
        poses = paper_fb.n / len({r.object for r in on_paper})
        rows.append([f"{name} >= 95% success on the paper's objects ({paper_fb.n} episodes, "
                     f"{poses:.0f} poses each)", f"{100 * paper_fb.rate:.1f}% ({paper_fb.success}/{paper_fb.n})",
                     "yes" if paper_fb.rate >= GOAL_SUCCESS else "**no**"])
        first = sum(r.success and r.views_used == 1 for r in on_paper)
        rows.append([f"{name} first-view success >= {100 * GOAL_FIRST_VIEW:.0f}% on the paper's objects",
                     f"{100 * first / paper_fb.n:.1f}% ({first}/{paper_fb.n})",
                     "yes" if first / paper_fb.n >= GOAL_FIRST_VIEW else "**no**"])
    if fb and fb.success:
        rows.append([f"100% of {name} successes with <= 2 views",
                     f"{100 * fb.success_within_two_views / fb.success:.1f}% ({fb.success_within_two_views}/{fb.success})",
                     "yes" if fb.success_within_two_views == fb.success else "**no**"])
    if fb and "centroid" in by_planner:
        c = by_planner["centroid"]
        lo_fb, hi_c = fb.ci[0], c.ci[1]
        rows.append(["success clearly above the naive (centroid) baseline on the same episodes",
                     f"{100 * fb.rate:.1f}% vs {100 * c.rate:.1f}% (95% CIs {100 * fb.ci[0]:.0f}-{100 * fb.ci[1]:.0f}% "
                     f"vs {100 * c.ci[0]:.0f}-{100 * c.ci[1]:.0f}%)", "yes" if lo_fb > hi_c else "**no**"])
    if data.sessions and set(data.objects) >= set(_library()) and data.bench_wall_s > 0:
        minutes = data.bench_wall_s / 60
        rows.append([f"full library x poses within {GOAL_LIBRARY_MIN:.0f} min on this machine "
                     f"({len(data.results)} episodes, stacks' start-up included)",
                     f"{minutes:.1f} min", "yes" if minutes <= GOAL_LIBRARY_MIN else "**no**"])
    return rows


def executive_lift_hold() -> tuple[float, float]:
    """The lift (m) and hold (s) every episode used: the executive's parameters."""
    from zgrasp.services.executive.params import load_executive_params

    p = load_executive_params()
    return p.lift_m, p.hold_s


def object_category(name: str) -> str:
    """The object's category: ``library``, ``mesh`` or the procedural family's shape category."""
    from zgrasp.services.sim.objects import get_object

    try:
        return get_object(name).category
    except KeyError:
        return "unknown"


def category_section(results: list[EpisodeResult], planners: list[str]) -> list[str]:
    """Success per object category, when the bench has objects beyond the library (procedural, meshes)."""
    cats = {r.object: object_category(r.object) for r in results}
    if set(cats.values()) <= {"library"}:
        return []
    groups: dict[tuple[str, str], GroupStats] = defaultdict(GroupStats)
    for r in results:
        groups[(r.planner, cats[r.object])].add(r)
    rows = []
    for c in sorted(set(cats.values())):
        n = {groups[(p, c)].n for p in planners if (p, c) in groups}
        rows.append([c, "/".join(map(str, sorted(n)))] + [f"{100 * groups[(p, c)].rate:.0f}%" if (p, c) in groups else "-"
                                                          for p in planners])
    return ["## Success per category", "", "Procedural family categories (`services/sim/procedural.py`), `mesh` for "
            "mesh files, `library` for the library.", ""] + _table(["category", "episodes"] + planners, rows) + [""]


def offline_section(offline_dirs: list[Path]) -> list[str]:
    """The tables of planner-only evaluations (``zgrasp.bench.offline``), read back from their summary.json."""
    from zgrasp.bench.offline import describe_run, offline_tables

    lines = []
    for d in offline_dirs:
        data = json.loads((Path(d) / "summary.json").read_text())
        meta = data["meta"]
        lines += [f"## Planner-only evaluation offline-{meta['id']}", "", describe_run(meta), "",
                  f"`{meta['command']}`", ""] + offline_tables(data["planners"], "###")
    return lines


def _library() -> list[str]:
    from zgrasp.services.sim.objects import object_names
    return object_names()


# --- the report ----------------------------------------------------------------------------------------------
def write_report(benches: list[BenchDir], out_dir: Path | None = None, offline_dirs: list[Path] = ()) -> tuple[Path, dict]:
    """Write ``report.md``, its plots and ``summary.json``; return the report's path and the summary.
    ``offline_dirs``: planner-only evaluations (``runs/offline-<id>/``) whose tables the report adds."""
    data = BenchData(benches)
    out = Path(out_dir) if out_dir else benches[0].path
    out.mkdir(parents=True, exist_ok=True)
    planners, objects = data.planners, data.objects
    by_planner, by_object = aggregate(data.results)
    for p in planners:
        by_planner.setdefault(p, GroupStats())
    quality = compute_quality(data.results)
    typical = typical_episode(data.results, data.dirs)
    curves = search_curves(data.dirs[typical.episode_id] / "episode.rrd") if typical else []

    title = " + ".join(f"bench-{b.bench_id}" for b in benches)
    lines = [f"# zgrasp benchmark: {title}", ""]
    lines += ["Episodes: " + ", ".join(f"{len(m.episodes)} in bench-{m.bench_id} ({', '.join(m.planners)} x "
                                       f"{len(m.objects)} objects x {m.poses} poses, seed {m.seed}, at most "
                                       f"{m.max_views} views, first view: {FIRST_VIEW[m.cameras]})"
                                       for m in data.manifests) + ".",
              f"Results on disk: {len(data.results)} of {data.expected}"
              + ("" if len(data.results) == data.expected else " (**bench not finished**: rerun its command to resume)")
              + ".", f"Machine: {machine_line()}.",
              f"Bench wall time: {data.bench_wall_s / 60:.1f} min over {len(data.sessions)} session(s) "
              f"(stack start-up included; executives per session: "
              f"{', '.join(str(s.get('executives', '?')) for s in data.sessions) or '-'}); "
              f"throughput {_fmt(data.episodes_per_min_per_core, '.2f')} episodes per minute per core.", "",
              "Reproduce with:", "", "```"] + (data.commands or ["(no command recorded)"]) + ["```", ""]
    lift_m, hold_s = executive_lift_hold()
    lines += [f"Success is the sim's physics verdict after close, a {lift_m:g} m lift and a {hold_s:g} s hold (the "
              "executive's `lift_m` and `hold_s`, `config/executive.toml`; off the table, "
              "between the pads, no slip). Planning time is the planner's own compute time (`timing_ms.total`) of "
              "the plan that gave the grasp; the episode wall time covers every phase from reset to verdict. "
              "Baselines use one view.", ""]

    # headline
    rows = []
    for p in planners:
        s = by_planner[p]
        lo, hi = s.ci
        rows.append([p, s.n, f"**{s.success}/{s.n} = {100 * s.rate:.1f}%**", f"{100 * lo:.0f}-{100 * hi:.0f}%",
                     f"{s.success_within_two_views}/{s.success}", f"{s.mean_views:.2f}",
                     f"{_fmt(_med(s.planning_ms))} / {_fmt(_p(s.planning_ms, 90))}",
                     f"{_fmt(_med(s.wall_s), '.2f')} / {_fmt(_p(s.wall_s, 90), '.2f')}"])
    lines += ["## Headline", ""] + _table(
        ["planner", "episodes", "success", "95% CI", "successes with <= 2 views", "mean views",
         "planning ms (median / p90)", "episode wall s (median / p90)"], rows) + [""]
    goal_rows = goals(data, by_planner, by_object)
    if goal_rows:
        lines += ["## Targets, measured", ""] + _table(["target", "measured", "met"], goal_rows) + [""]
    if "force_balance" in planners:
        for other in planners:
            if other == "force_balance":
                continue
            both, only_fb, only_other, neither = paired(data.results, "force_balance", other)
            lines += [f"Paired with {other} on the same (object, seed) episodes: both held {both}, only force_balance "
                      f"{only_fb}, only {other} {only_other}, neither {neither}.", ""]

    # per object
    png = plot_success(out, planners, objects, by_object)
    rows = []
    for o in objects:
        row = [o]
        for p in planners:
            s = by_object.get((p, o))
            row.append(f"{s.success}/{s.n} ({100 * s.rate:.0f}%)" if s else "-")
        rows.append(row)
    lines += ["## Success per object", "", f"![success per object]({png})", ""] + _table(["object"] + planners, rows) + [""]
    lines += category_section(data.results, planners)
    lines += offline_section(offline_dirs)

    # failures
    lines += ["## Failure taxonomy", "",
              "Each failed episode's phase and reason mapped to one category (`zgrasp/bench/metrics.py`).", ""]
    present = [c for c in CATEGORIES if any(by_planner[p].categories.get(c) for p in planners)]
    rows = [[c] + [by_planner[p].categories.get(c, 0) for p in planners] for c in present]
    rows.append(["**total failures**"] + [by_planner[p].n - by_planner[p].success for p in planners])
    lines += _table(["category"] + planners, rows) + [""]
    examples: dict[tuple[str, str], EpisodeResult] = {}
    for r in data.results:
        cat = failure_category(r)
        if cat != SUCCESS:
            examples.setdefault((r.planner, cat), r)
    if examples:
        lines += ["Example of each (planner, category):", ""]
        for (p, cat), r in sorted(examples.items(), key=lambda kv: (planners.index(kv[0][0]), kv[0][1])):
            lines.append(f"- {p} / {cat}: `{r.episode_id}`: {r.failure_phase}: {r.failure_reason[:220]}")
        lines.append("")

    # views and latency
    lines += ["## Views used", "", f"![views]({plot_views(out, planners, by_planner)})", ""]
    rows = []
    views = sorted({v for p in planners for v in by_planner[p].views})
    for p in planners:
        s = by_planner[p]
        rows.append([p] + [f"{s.views.get(v, 0)} ({s.success_views.get(v, 0)} held)" for v in views])
    lines += _table(["planner"] + [f"{v} view(s)" for v in views], rows) + [""]
    lines += ["## Latency", "", f"![latency]({plot_latency(out, planners, by_planner)})", "",
              "Median wall time per episode phase (s; `plan` includes the request round trip and every view):", ""]
    phases = [ph for ph in PHASES if any(by_planner[p].phase_s.get(ph) for p in planners)]
    rows = [[p] + [_fmt(_med(by_planner[p].phase_s.get(ph, [])), ".3f") for ph in phases]
            + [_fmt(_med(by_planner[p].wall_s), ".2f")] for p in planners]
    lines += _table(["planner"] + phases + ["episode"], rows) + [""]

    # force balance beside the paper
    if "force_balance" in planners:
        rows = []
        for o in objects:
            s = by_object.get(("force_balance", o))
            if not s:
                continue
            paper = PAPER_TABLES.get(o, {})
            rows.append([o, len(s.xoy_rad), _fmt(_med(s.xoy_rad), ".4f"), _fmt(_p(s.xoy_rad, 90), ".4f"),
                         " / ".join(f"{v[0]:.4g} (T.{t})" for t, v in paper.items()) or "-",
                         _fmt(_med(s.xoz_mm), ".2f"), _fmt(_p(s.xoz_mm, 90), ".2f"),
                         " / ".join(f"{v[1]:.4g} (T.{t})" for t, v in paper.items()) or "-"])
        lines += ["## Force balance beside the paper (Tables I and II)", "",
                  "Over every force_balance grasp planned (held or not). The paper reports one grasp per object.", ""]
        lines += _table(["object", "grasps", "XOY rad median", "XOY p90", "paper XOY rad", "XOZ mm median",
                         "XOZ p90", "paper XOZ mm"], rows) + [""]

    # analytic quality
    if quality:
        results_by_id = {r.episode_id: r for r in data.results}
        lines += ["## Analytic grasp quality: force closure on the true mesh", "",
                  "For each planned grasp, on the object's true mesh: each pad closed along the TCP y axis from the "
                  "planned opening; its contact is the patch it meets within 2 mm of travel after its first touch "
                  "(centroid and mean surface normal); the number is the least friction coefficient of the sweep "
                  "0.2 ... 1.2 at which the two contacts are force-closure (`zgrasp/bench/force_closure.py`). "
                  "*Planned*: the object where it was when the camera took the cloud the grasp was planned from "
                  "(what the planner saw: after a first try it may have been knocked over), the planned TCP. "
                  "*Executed*: object and TCP where the sim had them at the close (after the approach may have "
                  "pushed the object). \"Hand intersects object\": at that pose the open pads are already inside the "
                  "true object, so the grasp only worked by pushing it. Sound: held with a planned mu <= 0.4; lucky: "
                  "held though the planned grasp needs mu > 0.6, has no closure or intersects the object.", "",
                  f"![mu]({plot_mu(out, planners, quality)})", ""]
        for moment in ("planned", "executed"):
            rows = []
            for p in planners:
                q = quality.get(p, {})
                kinds = Counter(_closure_kind(v[moment]) for v in q.values() if v[moment] is not None)
                rows.append([p, sum(kinds.values())] + [kinds.get(c, 0) for c in CLOSURE_COLUMNS])
            lines += [f"{moment.capitalize()} grasps, by the least mu with force closure:", ""]
            lines += _table(["planner", "grasps"] + [f"mu {c}" if c[0].isdigit() else c for c in CLOSURE_COLUMNS],
                            rows) + [""]
        rows = []
        for p in planners:
            q = quality.get(p, {})
            planned = {e: v["planned"]["mu_class"] for e, v in q.items()}
            held = [e for e in q if results_by_id[e].success]
            sound = sum(1 for e in held if planned[e] is not None and planned[e] <= 0.4)
            lucky = sum(1 for e in held if planned[e] is None or planned[e] > 0.6)
            failed_sound = sum(1 for e in q if not results_by_id[e].success and planned[e] is not None
                               and planned[e] <= 0.4)
            rows.append([p, len(q), len(held), sound, len(held) - sound - lucky, lucky, failed_sound])
        lines += ["Physics verdict against the planned grasp's analytic quality:", ""]
        lines += _table(["planner", "grasps planned", "held", "sound (held, mu <= 0.4)", "held, mu 0.6",
                         "lucky (held, mu > 0.6 / none)", "not held though mu <= 0.4"], rows) + [""]

    # search curve
    if typical is not None:
        png = plot_search_curve(out, typical, curves)
        if png:
            lines += ["## XOY search curve of a typical episode", "",
                      f"Episode `{typical.episode_id}` (the median XOY angle among one-view force_balance successes): "
                      f"delta per rectangle read back from its `episode.rrd` ({SEARCH_CURVE_ENTITY}, `rectangle` "
                      f"timeline).", "", f"![xoy curve]({png})", ""]

    # failed episodes
    failed = [r for r in data.results if not r.success]
    if failed:
        lines += ["## Failed episodes", ""]
        rows = [[f"`{r.episode_id}`", r.planner, r.object, r.seed, r.views_used, failure_category(r),
                 (r.failure_phase + ": " + r.failure_reason)[:160].replace("|", "/")] for r in failed]
        lines += _table(["episode", "planner", "object", "seed", "views", "category", "phase: reason"], rows) + [""]

    summary = {
        "benches": [b.bench_id for b in benches], "expected": data.expected, "results": len(data.results),
        "planners": {p: by_planner[p].summary() for p in planners},
        "objects": {p: {o: by_object[(p, o)].summary() for o in objects if (p, o) in by_object} for p in planners},
        "force_closure": {p: {e: {m: ({k: v for k, v in q.items() if k != "contacts"} if q else None)
                                  for m, q in moments.items()} for e, moments in per.items()}
                          for p, per in quality.items()},
        "bench_wall_s": data.bench_wall_s,
        "episodes_per_min_per_core": data.episodes_per_min_per_core,
        "typical_episode": typical.episode_id if typical else None,
        "goals": goal_rows,
    }
    atomic_write(out / "summary.json", json.dumps(summary, indent=1))
    report = out / "report.md"
    atomic_write(report, "\n".join(lines) + "\n")
    return report, summary


def _med(v):
    return float(np.median(v)) if v else None


def _p(v, q):
    return float(np.percentile(v, q)) if v else None
