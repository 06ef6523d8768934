"""A private Zenoh router on a free loopback port, and a helper to run one ``grasp`` command."""

import os
import subprocess
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

from zgrasp.common.keys import Keys
from zgrasp.common.messages import FrameRequest, MoveRequest, MoveResult
from zgrasp.common.messages.sensing import PointCloud
from zgrasp.common.messages.sim import SceneInfo, SceneReset
from zgrasp.common.transport import ROUTER_ENV, request, subscribe
from zgrasp.services.executive.params import load_executive_params
from zgrasp.stack import service_command

REPO = Path(__file__).resolve().parents[2]


def run_grasp(args: list[str], router: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, **{ROUTER_ENV: router, "PYTHONPATH": str(REPO)})
    return subprocess.run([sys.executable, "-m", "zgrasp.cli", *args], check=False, cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=timeout_s)


@contextmanager
def service_process(name: str, robot: str, router: str, extra_args: list[str]):
    """One service as ``grasp up`` starts it, plus ``extra_args``; its output is printed at the end."""
    env = dict(os.environ, **{ROUTER_ENV: router, "PYTHONPATH": str(REPO)})
    proc = subprocess.Popen(service_command(name, robot, router) + extra_args, cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        yield proc
    finally:
        proc.terminate()
        print(proc.communicate(timeout=20)[0][-3000:])


def capture(session, keys: Keys, n: int, timeout_s: float = 60.0) -> list[PointCloud]:
    """Ask the camera for ``n`` frames; the clouds it published for them, in order."""
    got, cond = [], threading.Condition()

    def keep(cloud: PointCloud) -> None:
        with cond:
            got.append(cloud)
            cond.notify_all()

    sub = subscribe(session, keys.camera_cloud, PointCloud, keep)
    try:
        for k in range(n):
            request(session, keys.camera_capture, FrameRequest(), PointCloud, timeout_s=timeout_s)
            with cond:
                assert cond.wait_for(lambda k=k: len(got) > k, timeout=timeout_s), f"cloud {k + 1} never arrived"
    finally:
        sub.undeclare()
    return got


def look_at_an_object(client, keys: Keys, name: str = "water_bottle") -> None:
    """Object ``name`` on the table, the sensor at the executive's first view (config/executive.toml)."""
    request(client, keys.sim("reset"), SceneReset(object=name, seed=0), SceneInfo, timeout_s=120)
    view = load_executive_params().survey_view()
    moved = request(client, keys.arm_move, MoveRequest(target=view.tolist(), frame="sensor", motion="free"),
                    MoveResult, timeout_s=120)
    assert moved.ok, moved.reason
