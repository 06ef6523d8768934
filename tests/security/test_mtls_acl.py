"""The secure profile: mTLS on loopback and access control by certificate common name.

Certificates from the real ``grasp certs``; a real router and the six services started with their
own per-service configs (``config/zenoh/secure-*.json5``); clients with the executive's, the
operator's and an unlisted ("visitor") certificate, all signed by the CA; the real ``grasp run``
and ``grasp status`` with the operator's and the visitor's.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import zenoh

from tests.common.inbox import Inbox
from zgrasp.certs import DEFAULT_NAMES
from zgrasp.common.keys import Keys
from zgrasp.common.messages import EpisodeEvent, Message, MoveRequest
from zgrasp.common.transport import ZENOH_CONFIG_ENV, RemoteError, open_session, publisher, request, wait_alive
from zgrasp.stack import Stack, free_loopback_endpoint

SERVED = ("planner", "arm", "gripper")
NAMES = (*DEFAULT_NAMES, "visitor")
READY_TIMEOUT_S = 240.0
QUERY_TIMEOUT_S = 5.0
FAR_AWAY = np.array([[1, 0, 0, 5.0], [0, 1, 0, 5.0], [0, 0, 1, 5.0], [0, 0, 0, 1]]).tolist()  # unreachable: no motion


@pytest.fixture(scope="module")
def certs(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("certs")
    subprocess.run([sys.executable, "-m", "zgrasp.cli", "certs", "--out", str(out), "--names", ",".join(NAMES)],
                   check=True, capture_output=True, text=True)
    return out


@pytest.fixture(scope="module")
def secure_stack(certs, tmp_path_factory):
    router = free_loopback_endpoint().replace("tcp/", "tls/")
    stack = Stack(robot=f"tls{os.getpid()}", router=router, zenoh_config=str(certs / "{name}.json5"),
                  runs_dir=tmp_path_factory.mktemp("runs"), log_dir=tmp_path_factory.mktemp("logs"), log=sys.stdout)
    stack.start(READY_TIMEOUT_S)
    yield stack
    stack.stop()


@pytest.fixture(scope="module")
def as_(certs, secure_stack):
    """``as_(name)``: a client session with ``name``'s certificate (closed at the end)."""
    opened: list[zenoh.Session] = []

    def session(name: str) -> zenoh.Session:
        opened.append(open_session(secure_stack.router, config_file=str(certs / f"{name}.json5")))
        return opened[-1]

    yield session
    for s in opened:
        s.close()


def replies(session: zenoh.Session, key: str) -> int:
    """How many replies a query gets: a malformed request is answered at once with a ``bad_request``
    error reply when it reaches the service, and gets none when the router drops it."""
    return len(list(session.get(key, payload=b"not a message", timeout=QUERY_TIMEOUT_S)))


def commands(keys: Keys) -> dict[str, str]:
    return {"planner": keys.planner_plan, "arm": keys.arm_move, "gripper": keys.gripper_command,
            "sim": keys.sim("reset"), "camera": keys.camera_capture}


def test_the_executive_queries_the_planner_and_commands_the_robot(as_, secure_stack):
    session = as_("executive")
    for service, key in commands(Keys(secure_stack.robot)).items():
        assert replies(session, key) == 1, service


def test_an_unlisted_client_is_connected_but_refused(as_, secure_stack):
    keys = Keys(secure_stack.robot)
    visitor = as_("visitor")
    assert wait_alive(visitor, [keys.alive(s) for s in SERVED], READY_TIMEOUT_S) == []  # authenticated, connected
    for service, key in commands(keys).items():
        assert replies(visitor, key) == 0, service
    with pytest.raises(RemoteError) as refused:
        request(visitor, keys.arm_move, MoveRequest(target=FAR_AWAY), Message, timeout_s=QUERY_TIMEOUT_S)
    assert refused.value.code == "no_reply"


def test_the_operator_runs_episodes_but_does_not_drive_the_arm(as_, secure_stack):
    operator = as_("operator")
    keys = Keys(secure_stack.robot)
    assert replies(operator, keys.arm_move) == 0
    assert replies(operator, keys.executive_run) == 1


def test_a_client_without_a_certificate_cannot_connect(certs, secure_stack, tmp_path):
    anonymous = tmp_path / "anonymous.json5"
    anonymous.write_text('{ transport: { link: { tls: { root_ca_certificate: "%s" } } } }' % (certs / "ca.pem"))
    with pytest.raises(RemoteError) as refused:
        open_session(secure_stack.router, wait_for_router=False, config_file=str(anonymous)).close()
    assert refused.value.code == "no_router"


def test_a_certificate_from_another_ca_is_refused(secure_stack, tmp_path):
    other = tmp_path / "other"
    subprocess.run([sys.executable, "-m", "zgrasp.cli", "certs", "--out", str(other), "--names", "executive"],
                   check=True, capture_output=True, text=True)
    with pytest.raises(RemoteError):
        open_session(secure_stack.router, wait_for_router=False, config_file=str(other / "executive.json5")).close()


def grasp_as(name: str, certs: Path, stack: Stack, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, ZENOH_CONFIG_ENV: str(certs / f"{name}.json5")}
    return subprocess.run([sys.executable, "-m", "zgrasp.cli", *args, "--router", stack.router], check=False,
                          capture_output=True, text=True, env=env, timeout=300)


def test_the_operator_runs_a_whole_episode_over_mtls(certs, secure_stack):
    status = grasp_as("operator", certs, secure_stack, "status")
    assert status.returncode == 0 and secure_stack.robot in status.stdout and "missing" not in status.stdout, status
    done = grasp_as("operator", certs, secure_stack, "run", "--robot", secure_stack.robot, "--json",
                    "--runs-dir", str(secure_stack.runs_dir), "--object", "water_bottle", "--seed", "0")
    assert done.stdout.strip(), done.stderr
    result = json.loads(done.stdout)
    assert result["success"], f"{result['failure_phase']}: {result['failure_reason']}"
    assert (secure_stack.runs_dir / result["episode_id"] / "episode.rrd").exists()


def test_an_unlisted_client_cannot_start_an_episode(certs, secure_stack):
    index = secure_stack.runs_dir / "index.jsonl"
    before = index.read_text() if index.exists() else ""
    done = grasp_as("visitor", certs, secure_stack, "run", "--robot", secure_stack.robot,
                    "--runs-dir", str(secure_stack.runs_dir))
    assert done.returncode == 2 and "no reply" in done.stderr, done.stderr
    assert (index.read_text() if index.exists() else "") == before


def test_an_unlisted_client_cannot_forge_the_executives_events(as_, secure_stack):
    key = Keys(secure_stack.robot).executive_events
    listener = Inbox(as_("operator"), key, EpisodeEvent)
    forger, executive = publisher(as_("visitor"), key), publisher(as_("executive"), key)
    marker = EpisodeEvent(episode_id="acl-marker", phase="note")
    listener.wait_until_live(lambda: executive(marker), READY_TIMEOUT_S)
    for _ in range(20):
        forger(EpisodeEvent(episode_id="forged", phase="end"))
    executive(EpisodeEvent(episode_id="acl-marker-2", phase="note"))  # published after the forgeries
    assert listener.wait_for(lambda ev: ev.episode_id == "acl-marker-2", READY_TIMEOUT_S) is not None
    assert not [ev for ev in listener.messages if ev.episode_id == "forged"]


def openssl(*args: str) -> str:
    return subprocess.run(["openssl", *args], check=True, capture_output=True, text=True).stdout


def test_grasp_certs_makes_ca_signed_certificates_named_after_each_process(certs):
    for name in NAMES:
        assert openssl("verify", "-CAfile", str(certs / "ca.pem"), str(certs / f"{name}.pem")).strip().endswith("OK")
        assert f"CN = {name}" in openssl("x509", "-in", str(certs / f"{name}.pem"), "-noout", "-subject")
    router_text = openssl("x509", "-in", str(certs / "router.pem"), "-noout", "-text")
    assert "IP Address:127.0.0.1" in router_text and "DNS:localhost" in router_text
    assert (certs / "ca.key").stat().st_mode & 0o077 == 0
    for config in certs.glob("*.json5"):
        assert "${" not in config.read_text(), config
