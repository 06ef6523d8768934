"""Synchronisation by message arrival for tests: collect what a key delivers, wait for a match."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Generic, TypeVar

import zenoh

from zgrasp.common.messages import Message
from zgrasp.common.transport import subscribe

M = TypeVar("M", bound=Message)


class Inbox(Generic[M]):
    """Every decoded message that arrives on ``key``, in arrival order."""

    def __init__(self, session: zenoh.Session, key: str, model: type[M]):
        self._cond = threading.Condition()
        self._messages: list[M] = []
        self._sub = subscribe(session, key, model, self._add)

    def _add(self, msg: M) -> None:
        with self._cond:
            self._messages.append(msg)
            self._cond.notify_all()

    @property
    def messages(self) -> list[M]:
        with self._cond:
            return list(self._messages)

    def wait_for(self, match: Callable[[M], bool], timeout_s: float) -> M | None:
        """The first message (already here or still to come) for which ``match`` is true, or None."""
        found: list[M] = []

        def seen() -> bool:
            found[:] = [m for m in self._messages if match(m)][:1]
            return bool(found)

        with self._cond:
            self._cond.wait_for(seen, timeout=timeout_s)
        return found[0] if found else None

    def wait_until_live(self, trigger: Callable[[], object], timeout_s: float, retry_s: float = 0.5) -> None:
        """Call ``trigger`` (something that makes the publisher publish) until a message arrives:
        then the subscription has reached the publisher. Raises TimeoutError."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            trigger()
            if self.wait_for(lambda m: True, min(retry_s, max(0.0, deadline - time.monotonic()))) is not None:
                return
        raise TimeoutError(f"no message within {timeout_s:.0f} s: the subscription never went live")

    def close(self) -> None:
        self._sub.undeclare()


def wait_matching(publisher: zenoh.Publisher, timeout_s: float) -> bool:
    """Wait until a subscriber somewhere matches ``publisher`` (Zenoh's matching status): from then
    on what it publishes reaches that subscriber. True when matched within ``timeout_s``."""
    matched = threading.Event()
    listener = publisher.declare_matching_listener(lambda status: matched.set() if status.matching else None)
    try:
        return publisher.matching_status.matching or matched.wait(timeout_s)
    finally:
        listener.undeclare()
