"""The bench's reaper: stops the stacks a bench started when the bench dies without stopping them.

Started by the bench before any stack, in its own session, with a pipe as stdin. The bench writes
one line ``<pid> <start time>`` per process it spawns (``<pid> <start time> executive`` for an
executive) and ``done`` when it has stopped them itself. End of file without ``done`` means the
bench died (even by SIGKILL, which no handler sees): the reaper then SIGKILLs the executives --
nothing is left to collect their episodes, and one cut short by the stop (its services gone) must
not leave a result that reads as finished: it runs again on resume -- and does what
:meth:`zgrasp.stack.Stack.stop` does with the rest: SIGTERM to each process group, and SIGKILL to
whatever still runs after a grace period (a service busy mid-episode may never finish its
shutdown). A pid is only signalled while its start time still matches, so a reused pid is never touched.
"""

from __future__ import annotations

import os
import signal
import sys
import time

GRACE_S = 8.0
EXECUTIVE = "executive"  # the tag of an executive's line


def start_time(pid: int) -> str | None:
    """The process's start time (clock ticks since boot, field 22 of /proc/<pid>/stat); None when
    there is no such process or it has exited (a zombie)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return None if len(fields) < 20 or fields[0] in ("Z", "X") else fields[19]


def _alive(pid: int, started: str) -> bool:
    return start_time(pid) == started


def _signal(pid: int, sig: int) -> None:
    try:
        os.killpg(pid, sig)        # each service runs in its own session: pgid == pid
    except ProcessLookupError:
        pass
    except PermissionError:
        pass


def reap(procs: dict[int, str], grace_s: float = GRACE_S, executives: frozenset[int] = frozenset()) -> None:
    for pid in executives:
        if pid in procs and _alive(pid, procs[pid]):
            _signal(pid, signal.SIGKILL)
    for pid, started in procs.items():
        if _alive(pid, started):
            _signal(pid, signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    while time.monotonic() < deadline and any(_alive(p, s) for p, s in procs.items()):
        time.sleep(0.2)
    for pid, started in procs.items():
        if _alive(pid, started):
            _signal(pid, signal.SIGKILL)


def main() -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # a Ctrl-C is the bench's to handle
    procs: dict[int, str] = {}
    executives: set[int] = set()
    for line in sys.stdin:
        words = line.split()
        if words == ["done"]:
            return 0
        if len(words) in (2, 3) and words[0].isdigit():
            procs[int(words[0])] = words[1]
            if words[2:] == [EXECUTIVE]:
                executives.add(int(words[0]))
    reap(procs, executives=frozenset(executives))
    return 0


if __name__ == "__main__":
    sys.exit(main())
