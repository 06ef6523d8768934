"""Scale-out through Zenoh: K local stacks on one router, or every live executive found by liveliness.

A coordinator thread per executive pulls the next episode from one shared queue and sends it to
that robot's ``…/executive/run`` (:func:`zgrasp.episode.run_episode`). Nothing here cares where an
executive runs: stacks on other machines joined to the same router (``grasp up --robot sim7
--router tcp/<host>:<port> --no-router``) are found by ``--attach`` and used the same way. When the
executive writes its result somewhere this machine cannot see, the coordinator writes the result
file from the reply.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from zgrasp.bench.cameras import survey_poses
from zgrasp.bench.episodes import BenchDir, BenchEpisode, Manifest
from zgrasp.bench.reaper import EXECUTIVE, start_time
from zgrasp.common.messages import EpisodeRequest, EpisodeResult
from zgrasp.common.transport import RemoteError, open_session
from zgrasp.episode import run_episode
from zgrasp.stack import Stack
from zgrasp.status import live_services

NEEDED = ("sim", "arm", "gripper", "camera", "planner", "executive")
MAX_ATTEMPTS = 2             # an episode that hits a service error twice is recorded as one
BUSY_BACKOFF_S = 2.0
ATTACH_SCAN_S = 5.0          # with --attach: how often to look for executives that joined


class Reaper:
    """A watchdog process (:mod:`zgrasp.bench.reaper`) that stops every registered process when
    this one dies without saying ``done`` (even by SIGKILL), so a killed bench leaves no stack behind."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "zgrasp.bench.reaper"], stdin=subprocess.PIPE, text=True,
                                     start_new_session=True)

    def register(self, pid: int, executive: bool = False) -> None:
        """Stop ``pid`` if this process dies; an executive is killed before the others are stopped."""
        started = start_time(pid)
        if started is not None and self.proc.stdin is not None:
            self.proc.stdin.write(f"{pid} {started}{' ' + EXECUTIVE if executive else ''}\n")
            self.proc.stdin.flush()

    def close(self) -> None:
        """Stand the reaper down (the stacks were stopped normally)."""
        try:
            self.proc.stdin.write("done\n")
            self.proc.stdin.close()
        except (OSError, ValueError):
            pass
        self.proc.wait(timeout=10)


class BenchStack(Stack):
    """A :class:`Stack` whose processes are registered with the bench's :class:`Reaper`."""

    reaper: Reaper | None = None

    def _spawn(self, name: str) -> None:
        super()._spawn(name)
        if self.reaper is not None:
            self.reaper.register(self.processes[name].pid, executive=name == "executive")


def router_up(router: str) -> bool:
    try:
        open_session(router, wait_for_router=False).close()
        return True
    except RemoteError:
        return False


def start_stacks(count: int, router: str, log_dir: Path, prefix: str = "sim", ready_timeout_s: float = 240.0,
                 say: Callable[[str], None] = print, reaper: Reaper | None = None,
                 runs_dir: Path | None = None) -> list[BenchStack]:
    """``count`` stacks ``{prefix}0..{prefix}{count-1}`` on ``router``; the first starts the router
    unless one already answers there. All spawned first, then waited for in parallel. ``runs_dir``
    becomes the services' own runs directory, so the bench's episode folders are inside it."""
    start_router = not router_up(router)
    stacks = [BenchStack(robot=f"{prefix}{k}", router=router, start_router=start_router and k == 0, log_dir=log_dir,
                         runs_dir=runs_dir) for k in range(count)]
    for s in stacks:
        s.reaper = reaper
    errors: list[str] = []
    try:
        for s in stacks:
            s.spawn()
        threads = [threading.Thread(target=lambda s=s: _wait(s, ready_timeout_s, errors)) for s in stacks]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    except BaseException:
        stop_stacks(stacks)
        raise
    if errors:
        stop_stacks(stacks)
        raise RuntimeError("; ".join(errors) + f" (logs: {log_dir})")
    say(f"[bench] {count} stack(s) ready on {router}: {', '.join(s.robot for s in stacks)}")
    return stacks


def _wait(stack: BenchStack, timeout_s: float, errors: list[str]) -> None:
    try:
        stack._wait_ready(timeout_s)
    except (RuntimeError, TimeoutError) as e:
        errors.append(f"{stack.robot}: {e}")


def stop_stacks(stacks: list[BenchStack]) -> None:
    """Services of every stack first, the one holding the router last."""
    for s in sorted(stacks, key=lambda s: s.start_router):
        s.stop()


def live_robots(router: str) -> list[str]:
    """Robots with a full stack (every service's liveliness token) on ``router``."""
    return sorted(r for r, services in live_services(router).items() if all(n in services for n in NEEDED))


@dataclass
class Progress:
    """Done / total, success so far and an ETA, on one stderr line (rewritten in place on a terminal)."""

    total: int
    done: int = 0
    success: int = 0
    workers: int = 0
    started: float = field(default_factory=time.monotonic)
    done_here: int = 0
    on_result: Callable[[EpisodeResult], None] | None = None
    stream = sys.stderr

    def line(self) -> str:
        rate = (time.monotonic() - self.started) / self.done_here if self.done_here else 0.0
        eta = rate * (self.total - self.done)
        pct = f"{100.0 * self.success / self.done:.1f}%" if self.done else "-"
        eta_s = f"{int(eta // 60)}m{int(eta % 60):02d}s" if self.done_here else "?"
        return (f"[bench] {self.done}/{self.total} done | success {self.success}/{self.done} ({pct}) | "
                f"{self.workers} executive(s) | {rate:.1f} s/episode | ETA {eta_s}")

    def show(self, final: bool = False) -> None:
        tty = self.stream.isatty()
        self.stream.write(("\r" + self.line() + ("\n" if final else "")) if tty else self.line() + "\n")
        self.stream.flush()

    def add(self, result: EpisodeResult) -> None:
        self.done += 1
        self.done_here += 1
        self.success += int(result.success)
        self.show(final=self.done == self.total)
        if self.on_result is not None:
            self.on_result(result)


class Coordinator:
    """Hands the pending episodes of a bench to the executives of ``robots``, one thread each."""

    def __init__(self, bench: BenchDir, manifest: Manifest, router: str, robots: list[str], progress: Progress,
                 episode_timeout_s: float = 300.0, say: Callable[[str], None] = print, attach: bool = False,
                 scan_s: float = ATTACH_SCAN_S):
        self.bench, self.manifest, self.router, self.robots = bench, manifest, router, list(robots)
        self.progress, self.episode_timeout_s, self.say = progress, episode_timeout_s, say
        self.attach, self.scan_s = attach, scan_s
        self._lock = threading.Lock()
        self._queue: list[BenchEpisode] = list(bench.pending(manifest))
        self._survey = survey_poses(manifest.cameras, {ep.seed for ep in self._queue})
        self._attempts: dict[str, int] = {}
        self._in_flight = 0
        self.retired: dict[str, str] = {}

    def run(self) -> list[BenchEpisode]:
        """Run until every episode has a result or no executive is left; the episodes not run.

        With ``attach``, executives that join the router while the bench runs (another machine's
        ``grasp up``) are found by liveliness every ``scan_s`` and given a thread too."""
        threads = {r: self._start(r) for r in self.robots}
        next_scan = time.monotonic() + self.scan_s
        while any(t.is_alive() for t in threads.values()):
            time.sleep(0.2)  # short sleeps keep the main thread responsive to Ctrl-C
            if self.attach and time.monotonic() >= next_scan:
                next_scan = time.monotonic() + self.scan_s
                with self._lock:
                    work_left = bool(self._queue)
                if work_left:
                    for robot in live_robots(self.router):
                        if robot not in threads:
                            self.say(f"[bench] executive {robot} joined: using it too")
                            self.robots.append(robot)
                            self.progress.workers = len(self.robots) - len(self.retired)
                            threads[robot] = self._start(robot)
        return list(self._queue)

    def _start(self, robot: str) -> threading.Thread:
        t = threading.Thread(target=self._worker, args=(robot,), name=f"bench:{robot}", daemon=True)
        t.start()
        return t

    def _next(self) -> BenchEpisode | None:
        with self._lock:
            if not self._queue:
                return None
            self._in_flight += 1
            return self._queue.pop(0)

    def _requeue(self, ep: BenchEpisode, front: bool = True) -> None:
        with self._lock:
            self._in_flight -= 1
            self._queue.insert(0 if front else len(self._queue), ep)

    def _finish(self, ep: BenchEpisode, result: EpisodeResult) -> None:
        if self.bench.read_result(ep) is None:     # the executive ran elsewhere: keep its reply here
            self.bench.write_result(ep, result)
        with self._lock:
            self._in_flight -= 1
            self.progress.add(result)

    def _worker(self, robot: str) -> None:
        while True:
            ep = self._next()
            if ep is None:
                return
            self.bench.clear_partial(ep)
            req = EpisodeRequest(object=ep.object, seed=ep.seed, max_views=self.manifest.max_views, planner=ep.planner,
                                 episode_id=ep.episode_id, runs_dir=self.bench.path.name,  # under each executive's own runs
                                 survey_pose=self._survey[ep.seed])
            try:
                result = run_episode(req, robot, self.router, timeout_s=self.episode_timeout_s)
            except RemoteError as e:
                if e.code == "busy":
                    self._requeue(ep, front=False)
                    time.sleep(BUSY_BACKOFF_S)
                    continue
                self._failed_attempt(ep, robot, f"{e.code}: {e.message}")
                return
            if result.failure_phase == "preflight":  # the stack is broken, not the episode
                self._failed_attempt(ep, robot, f"preflight: {result.failure_reason}")
                return
            self._finish(ep, result)

    def _failed_attempt(self, ep: BenchEpisode, robot: str, why: str) -> None:
        """A service error: retire this executive; run the episode again elsewhere, or record the error."""
        self.retired[robot] = why
        self.say(f"[bench] {robot} retired after a service error on {ep.key}: {why}")
        self._attempts[ep.key] = n = self._attempts.get(ep.key, 0) + 1
        self.bench.clear_partial(ep)
        if self.bench.read_result(ep) is not None:
            self.bench.result_path(ep).unlink()
        if n < MAX_ATTEMPTS or len(self.retired) == len(self.robots):
            self._requeue(ep)   # another executive takes it; with none left it stays pending for a rerun
            return
        result = EpisodeResult(episode_id=ep.episode_id, object=ep.object, seed=ep.seed, planner=ep.planner,
                               success=False, failure_phase="service",
                               failure_reason=f"service error after {n} attempt(s): {why}")
        self._finish(ep, result)
