"""The episode lease: while an episode runs, only the executive that runs it commands the robot.

The executive draws a random key per episode; the lease's public id is the key's SHA-256. The
``begin`` event carries the id, every request the executive makes carries the key (a query reaches
only the queryables on its key, never a subscriber), and the ``end`` event gives the lease up by
revealing the key. A service holds the id it learnt from ``begin`` and refuses commands on the
robot's keys whose key does not hash to it, so a second client — or anyone who only listens to
the events — can neither move the robot nor close the episode's recordings. Services that serve a
command on behalf of a leased request (arm → sim) pass the key on (``common/transport.py``).

On the wire the credential is the ``lease`` entry of a message's JSON header.
"""

from __future__ import annotations

import contextvars
import hashlib
import re
import secrets
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Iterator

from zgrasp.common.messages.codec import Message
from zgrasp.common.messages.episode import EpisodeEvent

LEASE_HEADER = "lease"
# The robot's command keys (relative to ``zgrasp/<robot>/``); reads (states, frames, plans) stay open.
PROTECTED_KEYS = ("arm/move", "gripper/command", "sim/reset", "sim/arm/execute", "sim/gripper/drive", "sim/verdict")
KEY_BYTES = 16
_HEX = re.compile(r"^[0-9a-f]{32,64}$")


def lease_id(key: str) -> str:
    """The public id of a lease key (hex SHA-256)."""
    return hashlib.sha256(key.encode()).hexdigest()


@dataclass(frozen=True)
class Credential:
    """What a message's ``lease`` header entry says: a lease id (``begin``), a key, or nothing."""

    id: str = ""
    key: str = ""
    exclusive: bool = True
    previous_key: str = ""  # the owner's last key: a new ``begin`` may replace a lease whose ``end`` was lost

    def proves(self, held_id: str) -> bool:
        return bool(self.key) and secrets.compare_digest(lease_id(self.key), held_id)


NO_CREDENTIAL = Credential()


def read_credential(header: dict[str, Any]) -> Credential:
    """The credential of a parsed header; anything malformed counts as none."""
    entry = header.get(LEASE_HEADER)
    if not isinstance(entry, dict):
        return NO_CREDENTIAL
    texts = {k: entry.get(k, "") for k in ("id", "key", "previous_key")}
    if not all(isinstance(v, str) and (v == "" or _HEX.match(v)) for v in texts.values()):
        return NO_CREDENTIAL
    return Credential(**texts, exclusive=entry.get("exclusive", True) is not False)


@dataclass(frozen=True)
class Lease:
    """The executive's side: one episode's key."""

    key: str
    exclusive: bool = True
    previous_key: str = ""

    @classmethod
    def new(cls, exclusive: bool, previous: "Lease | None" = None) -> "Lease":
        return cls(secrets.token_hex(KEY_BYTES), exclusive, previous.key if previous else "")

    @property
    def id(self) -> str:
        return lease_id(self.key)

    def on_request(self) -> dict[str, Any]:
        return {"key": self.key}

    def on_publication(self, msg: Message) -> dict[str, Any] | None:
        """``begin`` announces the id, ``end`` gives the lease up with the key; nothing else is marked."""
        if isinstance(msg, EpisodeEvent) and msg.phase == "begin":
            return {"id": self.id, "exclusive": self.exclusive, "previous_key": self.previous_key}
        if isinstance(msg, EpisodeEvent) and msg.phase == "end":
            return {"key": self.key}
        return None


# The lease this thread acts under: the executive's own ``Lease`` while it runs an episode, or the
# key of the request a service is handling (so its own requests carry it on).
_current: contextvars.ContextVar["Lease | str | None"] = contextvars.ContextVar("zgrasp_lease", default=None)


@contextmanager
def acting_under(lease: "Lease | str | None") -> Iterator[None]:
    token = _current.set(lease)
    try:
        yield
    finally:
        _current.reset(token)


def request_credential() -> dict[str, Any] | None:
    current = _current.get()
    if isinstance(current, Lease):
        return current.on_request()
    return {"key": current} if current else None


def publication_credential(msg: Message) -> dict[str, Any] | None:
    """Only the owner marks publications: a relayed key is never published."""
    current = _current.get()
    return current.on_publication(msg) if isinstance(current, Lease) else None


@dataclass(frozen=True)
class HeldLease:
    id: str
    exclusive: bool
    episode_id: str


class LeaseGuard:
    """A service's view of the lease: which episode holds the robot now, if any."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._held: HeldLease | None = None

    @property
    def held(self) -> HeldLease | None:
        with self._lock:
            return self._held

    def begin(self, episode_id: str, cred: Credential) -> bool:
        """Take the lease of a ``begin``; False (ignored) while another episode's lease holds the robot.
        A ``begin`` without a lease (an executive that does not lease) never blocks the next one."""
        with self._lock:
            held = self._held
            if held and held.id and held.id != cred.id and not Credential(key=cred.previous_key).proves(held.id):
                return False
            self._held = HeldLease(cred.id, cred.exclusive and bool(cred.id), episode_id)
            return True

    def end(self, cred: Credential) -> bool:
        """Give the lease up on an ``end``; False (ignored) unless it reveals the held lease's key."""
        with self._lock:
            if self._held and self._held.id and not cred.proves(self._held.id):
                return False
            self._held = None
            return True

    def release(self) -> bool:
        """The owner is gone (its executive stopped or died): the robot is free again."""
        with self._lock:
            was, self._held = self._held, None
            return was is not None

    def refusal(self, relative_key: str, cred: Credential) -> str | None:
        """Why a command on ``relative_key`` is refused now, or None when it may run."""
        held = self.held
        if held is None or not held.exclusive or relative_key not in PROTECTED_KEYS or cred.proves(held.id):
            return None
        return (f"{relative_key} refused: the robot is leased to episode {held.episode_id} of the executive "
                "until it ends (set exclusive_robot=false on the executive to jog during episodes)")
