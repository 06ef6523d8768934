"""Service processes forked from a preloaded zygote: a local stack up in seconds, not tens of them.

A service's imports (numpy, scipy, trimesh, pydantic's message models, the planner, the robot
model) cost about a second of CPU, paid again by every process: 13 of them for two bench stacks,
most of their start-up on 2 cores. The zygote is one process that imports them once and forks
each service from itself; the child shares those pages and goes straight to its ``main``. Each
child is a process of its own as before: its own session (``os.killpg`` on its pid), its own
environment, argv and working directory, stdout and stderr on the pipe its caller reads, and
the command line ``ps`` shows (``python -m zgrasp.cli serve NAME ...``, as a fresh process has).

What the zygote never imports (:data:`NEVER_PRELOADED`): Rerun, whose bindings start a tokio
runtime at import (a runtime's threads do not survive ``fork``: every forked process would hang
on its first use of it), and SAPIEN (the sim's world sets up Vulkan and PhysX, per process). The
zygote imports each service's modules with those refused: a module that needs them is left
unimported, to be imported in the child, and everything below it is loaded. Its only other
threads are OpenBLAS's pool and jemalloc's background thread, both fork-aware.

Environment variables read at import (:func:`import_environment`) pick the zygote: a caller with
another ``$ZGRASP_CONFIG_DIR`` gets a zygote of its own. ``ZGRASP_PREFORK=0`` turns the zygote off
(every service a fresh ``subprocess.Popen``, as the zygote itself falls back to when it cannot
start).

Protocol, on an ``AF_UNIX`` ``SOCK_SEQPACKET`` socket pair: the caller sends one JSON request per
service (``argv``, ``env``, ``cwd``) with the write end of its output pipe attached; the zygote
answers ``{"pid": N}`` (or ``{"error": why}``), and ``{"exit": N, "code": C}`` when that child
ends (``C`` as :attr:`subprocess.Popen.returncode`: negative for a signal).
"""

from __future__ import annotations

import atexit
import gc
import importlib
import importlib.abc
import importlib.util
import json
import logging
import os
import pkgutil
import selectors
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from typing import Mapping

import setproctitle

from zgrasp.bench.reaper import start_time  # None once a process has ended (a zombie counts)

log = logging.getLogger("zgrasp.prefork")

PREFORK_ENV = "ZGRASP_PREFORK"
NEVER_PRELOADED = ("rerun", "rerun_bindings", "sapien", "coacd")
PRELOADED = ("pyarrow", "trimesh", "setproctitle", "zgrasp.cli", "zgrasp.serve")
PRELOADED_PACKAGES = ("zgrasp.common", "zgrasp.services")   # every module in them
IMPORT_ENV_PREFIXES = ("PYTHON", "OPENBLAS", "OMP_", "MKL_", "ZGRASP_CONFIG_DIR")
CLI_PREFIX = ("-m", "zgrasp.cli")   # what the zygote can run: ``python -m zgrasp.cli ...``
MAX_MESSAGE_BYTES = 1 << 20
REPLY_TIMEOUT_S = 60.0   # the first request waits for the zygote's imports
POLL_S = 0.1
UNKNOWN_EXIT = 255   # the exit code of a child whose zygote died before it (no parent left to ask)


def import_environment(env: Mapping[str, str]) -> tuple[tuple[str, str], ...]:
    """The variables of ``env`` that imports may read: processes forked from one zygote share them."""
    return tuple(sorted((k, v) for k, v in env.items()
                        if k.startswith(IMPORT_ENV_PREFIXES) and k != "PYTHONUNBUFFERED"))


# --- the zygote's side ------------------------------------------------------------------------------
class _Refused(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in NEVER_PRELOADED:
            raise ImportError(f"{name} is never preloaded")
        return None


def preloaded_modules() -> list[str]:
    """:data:`PRELOADED` and every module of :data:`PRELOADED_PACKAGES` (found without importing them)."""
    names = list(PRELOADED)
    for package in PRELOADED_PACKAGES:
        spec = importlib.util.find_spec(package)
        for info in pkgutil.walk_packages(spec.submodule_search_locations, prefix=package + "."):
            names.append(info.name)
    return names


def preload() -> list[str]:
    """Import every module of :func:`preloaded_modules` below what :data:`NEVER_PRELOADED` refuses
    (a module stops at its first refused import; what it imported before stays); the modules left
    unimported (refused, or failing to import here: each child that needs one imports it again and
    meets the same error there, where it belongs)."""
    refused = _Refused()
    sys.meta_path.insert(0, refused)
    left = []
    try:
        for name in preloaded_modules():
            try:
                importlib.import_module(name)
            except Exception:   # refused, or an optional backend's library missing: the child imports it
                left.append(name)
    finally:
        sys.meta_path.remove(refused)
    return left


def run_child(request: dict, out_fd: int) -> int:
    """In the forked child: become the requested process and run ``zgrasp.cli``'s main."""
    setproctitle.setproctitle(" ".join([sys.executable, *CLI_PREFIX, *request["argv"]]))   # what `ps` shows
    os.setsid()
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    for fd in (1, 2):
        os.dup2(out_fd, fd)
    os.close(out_fd)
    os.close(devnull)
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    import zgrasp.cli

    sys.argv = [zgrasp.cli.__file__, *request["argv"]]
    try:
        code = zgrasp.cli.main(request["argv"])
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except BaseException:
        traceback.print_exc()
        code = 1
    return int(code or 0)


def fork_child(request: dict, out_fd: int, closed_in_child: list) -> int:
    """Fork one child for ``request``; its pid. ``closed_in_child``: the zygote's files and descriptors."""
    pid = os.fork()
    if pid:
        return pid
    code = 1
    try:
        signal.set_wakeup_fd(-1)
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        for f in closed_in_child:
            f.close() if hasattr(f, "close") else os.close(f)
        code = run_child(request, out_fd)
        atexit._run_exitfuncs()
    except BaseException:
        traceback.print_exc()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:
                pass
        os._exit(code)


def reap(conn: socket.socket) -> None:
    """Report every child that has ended."""
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        conn.send(json.dumps({"exit": pid, "code": os.waitstatus_to_exitcode(status)}).encode())


def zygote_main(fd: int) -> int:
    """The zygote: preload, then fork a child per request until the caller hangs up."""
    conn = socket.socket(fileno=fd)
    preload()
    gc.freeze()   # the preloaded objects out of every child's collections (and their pages shared)
    # set here, before any child changes its environment (the title takes the environment's space)
    setproctitle.setproctitle(f"{sys.executable} -m zgrasp.prefork (zgrasp's service zygote)")
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_w, False)
    os.set_blocking(wake_r, False)
    signal.signal(signal.SIGCHLD, lambda *_: None)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.set_wakeup_fd(wake_w)
    wake = os.fdopen(wake_r, "rb", buffering=0)
    selector = selectors.DefaultSelector()
    selector.register(conn, selectors.EVENT_READ)
    selector.register(wake, selectors.EVENT_READ)
    while True:
        for key, _ in selector.select():
            if key.fileobj is wake:
                while wake.read(4096):
                    pass
                continue
            message, fds, _, _ = socket.recv_fds(conn, MAX_MESSAGE_BYTES, 1)
            if not message:
                return 0   # the caller is gone; the children live on, in sessions of their own
            try:
                pid = fork_child(json.loads(message), fds[0], [conn, wake, wake_w, selector])
                reply = {"pid": pid}
            except (OSError, ValueError, IndexError) as e:
                reply = {"error": f"{type(e).__name__}: {e}"}
            finally:
                for f in fds:
                    os.close(f)
            conn.send(json.dumps(reply).encode())
        reap(conn)


# --- the caller's side ------------------------------------------------------------------------------
class ForkedProcess:
    """A child of the zygote, as much of :class:`subprocess.Popen` as a stack uses: ``pid``,
    ``stdout`` (text lines), ``poll``, ``wait``, ``returncode``, ``terminate``, ``kill``."""

    def __init__(self, pid: int, stdout, zygote: "Zygote"):
        self.pid, self.stdout, self._zygote = pid, stdout, zygote
        self.returncode: int | None = None
        self._ended = threading.Event()

    def _exited(self, code: int) -> None:
        self.returncode = code
        self._ended.set()

    def poll(self) -> int | None:
        if self.returncode is None and not self._zygote.alive() and start_time(self.pid) is None:
            self._exited(UNKNOWN_EXIT)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            left = POLL_S if deadline is None else min(POLL_S, deadline - time.monotonic())
            if left <= 0:
                raise subprocess.TimeoutExpired(f"pid {self.pid}", timeout)
            self._ended.wait(left)
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            os.kill(self.pid, sig)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


class ZygoteError(RuntimeError):
    """The zygote could not start a process (the caller falls back to ``subprocess.Popen``)."""


class Zygote:
    """One preloaded process that forks services on request (module docstring)."""

    def __init__(self, env: Mapping[str, str]):
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self._sock = ours
        self._proc = subprocess.Popen([sys.executable, "-m", "zgrasp.prefork", str(theirs.fileno())],
                                      pass_fds=[theirs.fileno()], env={**env, "PYTHONUNBUFFERED": "1"},
                                      stdin=subprocess.DEVNULL, start_new_session=True)
        theirs.close()
        self._lock = threading.Lock()
        self._replies: list[dict] = []
        self._replied = threading.Condition()
        self._children: dict[int, ForkedProcess] = {}
        self._early_exits: dict[int, int] = {}
        threading.Thread(target=self._read, name="zygote-replies", daemon=True).start()

    def alive(self) -> bool:
        return self._proc.poll() is None

    def close(self, timeout_s: float) -> None:
        """Hang up: the zygote exits (its children run on, in sessions of their own)."""
        try:
            self._sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        try:
            self._proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._sock.close()

    def _read(self) -> None:
        while True:
            try:
                data = self._sock.recv(MAX_MESSAGE_BYTES)
            except OSError:
                data = b""
            if not data:
                with self._replied:
                    self._replied.notify_all()
                return
            message = json.loads(data)
            with self._replied:
                if "exit" in message:
                    child = self._children.pop(message["exit"], None)
                    if child is not None:
                        child._exited(message["code"])
                    else:
                        self._early_exits[message["exit"]] = message["code"]
                else:
                    self._replies.append(message)
                self._replied.notify_all()

    def spawn(self, argv: list[str], env: Mapping[str, str], cwd: str) -> ForkedProcess:
        """Fork ``python -m zgrasp.cli *argv`` with ``env`` in ``cwd``; its output on the handle's ``stdout``."""
        read_fd, write_fd = os.pipe()
        request = json.dumps({"argv": list(argv), "env": dict(env), "cwd": cwd}).encode()
        try:
            with self._lock:
                try:
                    socket.send_fds(self._sock, [request], [write_fd])
                finally:
                    os.close(write_fd)
                reply = self._next_reply()
        except BaseException:
            os.close(read_fd)
            raise
        if "pid" not in reply:
            os.close(read_fd)
            raise ZygoteError(reply.get("error", "no reply"))
        child = ForkedProcess(reply["pid"], os.fdopen(read_fd, "r", errors="replace"), self)
        with self._replied:
            if reply["pid"] in self._early_exits:
                child._exited(self._early_exits.pop(reply["pid"]))
            else:
                self._children[reply["pid"]] = child
        return child

    def _next_reply(self) -> dict:
        deadline = time.monotonic() + REPLY_TIMEOUT_S
        with self._replied:
            while not self._replies:
                left = deadline - time.monotonic()
                if left <= 0 or not self.alive():
                    raise ZygoteError("the zygote did not answer" if self.alive() else
                                      f"the zygote exited (code {self._proc.returncode})")
                self._replied.wait(min(left, 1.0))
            return self._replies.pop(0)


_zygotes: dict[tuple, Zygote] = {}
_zygotes_lock = threading.Lock()


def zygote_for(env: Mapping[str, str]) -> Zygote:
    """The running zygote for ``env``'s import environment (started on first use)."""
    key = import_environment(env)
    with _zygotes_lock:
        zygote = _zygotes.get(key)
        if zygote is None or not zygote.alive():
            zygote = _zygotes[key] = Zygote(env)
        return zygote


def close_zygotes(timeout_s: float = 10.0) -> None:
    """Stop this process's zygotes (the processes they forked run on); the next start makes a new one."""
    with _zygotes_lock:
        zygotes = list(_zygotes.values())
        _zygotes.clear()
    for zygote in zygotes:
        zygote.close(timeout_s)


def enabled(env: Mapping[str, str]) -> bool:
    return env.get(PREFORK_ENV, "1") != "0"


def start_process(command: list[str], env: Mapping[str, str]) -> ForkedProcess | subprocess.Popen:
    """Start ``command`` (``python -m zgrasp.cli ...``) forked from a zygote when it can be, else as
    ``subprocess.Popen`` with stdout and stderr on one text pipe, in a session of its own."""
    if enabled(env) and command[0] == sys.executable and tuple(command[1:3]) == CLI_PREFIX:
        try:
            return zygote_for(env).spawn(command[3:], env, os.getcwd())
        except (ZygoteError, OSError) as e:
            log.warning("no zygote (%s): starting %s as a fresh process", e, " ".join(command[3:5]))
    return subprocess.Popen(command, env=dict(env), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


if __name__ == "__main__":
    sys.exit(zygote_main(int(sys.argv[1])))
