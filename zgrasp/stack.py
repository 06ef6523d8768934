"""A whole zgrasp stack as local processes: the Zenoh router plus every service, one config.

Used by ``grasp up``, ``grasp run`` (when no stack is running), ``grasp demo``, the tests and the
benchmark's workers. Each child's output is prefixed with its name. With ``zenoh_config`` every
process gets its own Zenoh config file (``{name}`` in the path is the process name: the secure
profile's per-service certificates); the stack's own sessions use the ``operator`` one.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Self, TextIO

from zgrasp.cli import PROCESS_ENV_DEFAULTS
from zgrasp.common.keys import SERVICES, Keys
from zgrasp.common.service_runtime import RUNS_DIR_ENV
from zgrasp.common.transport import ROUTER_ENV, ZENOH_CONFIG_ENV, RemoteError, open_session, wait_alive
from zgrasp.prefork import ForkedProcess, start_process
from zgrasp.services.sim.render_env import sim_startup_note

START_ORDER = ("sim", "arm", "gripper", "camera", "planner", "executive")  # all started at once
OPERATOR = "operator"  # the name the stack's own sessions (and grasp run) use in a per-name Zenoh config
DEAD_OUTPUT_WAIT_S = 2.0  # how long a dead process's last output may take to arrive before it is reported


def free_loopback_endpoint() -> str:
    """A TCP endpoint on a loopback port that is free now (for a private router)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def service_command(name: str, robot: str, router: str) -> list[str]:
    """The command that starts one process (the same one docker-compose.yml runs)."""
    if name == "router":
        return [sys.executable, "-m", "zgrasp.cli", "serve", "router", "--listen", router]
    return [sys.executable, "-m", "zgrasp.cli", "serve", name, "--robot", robot, "--router", router]


def startup_note(name: str, env: dict[str, str]) -> str:
    """The progress line for service ``name`` while the stack comes up (the sim's depth renderer
    decides: the ray caster has nothing to build, SAPIEN's camera builds its render pipeline unless
    Mesa's cache already holds it)."""
    return sim_startup_note(env) if name == "sim" else "starting"


@dataclass
class Stack:
    robot: str = "sim0"
    router: str = "tcp/127.0.0.1:7447"
    start_router: bool = True
    services: tuple[str, ...] = START_ORDER
    log: TextIO | None = None
    log_dir: Path | None = None
    extra_env: dict[str, str] = field(default_factory=dict)
    zenoh_config: str | None = None
    runs_dir: Path | None = None  # every service's runs directory (default: theirs, ``runs`` in the cwd)
    processes: dict[str, subprocess.Popen | ForkedProcess] = field(default_factory=dict)
    _last_line: dict[str, str] = field(default_factory=dict)   # each process's last non-blank output line
    _pumps: dict[str, threading.Thread] = field(default_factory=dict)

    def config_for(self, name: str) -> str | None:
        """The Zenoh config file of process ``name`` (``{name}`` in ``zenoh_config`` replaced)."""
        return self.zenoh_config.replace("{name}", name) if self.zenoh_config else None

    def start(self, ready_timeout_s: float = 180.0) -> Self:
        """Start the router and the services; return once every service holds its liveliness token."""
        self.spawn()
        self._wait_ready(ready_timeout_s)
        return self

    def spawn(self) -> None:
        """Start the processes without waiting for them to be ready."""
        if self.log_dir:
            Path(self.log_dir).mkdir(parents=True, exist_ok=True)
        if self.start_router:
            self._spawn("router")  # the services wait for it: no pause before them
        for name in self.services:
            self._spawn(name)

    def environment(self, name: str) -> dict[str, str]:
        """The environment process ``name`` starts with: ``grasp``'s own defaults
        (:data:`zgrasp.cli.PROCESS_ENV_DEFAULTS`: one OpenBLAS thread) under this process's
        environment, then the stack's router, config, runs directory and ``extra_env``."""
        env = {**PROCESS_ENV_DEFAULTS, **os.environ, ROUTER_ENV: self.router, "PYTHONUNBUFFERED": "1", **self.extra_env}
        if self.zenoh_config:
            env[ZENOH_CONFIG_ENV] = self.config_for(name)
        if self.runs_dir:
            env[RUNS_DIR_ENV] = str(Path(self.runs_dir).resolve())
        return env

    def _spawn(self, name: str) -> None:
        proc = start_process(service_command(name, self.robot, self.router), self.environment(name))
        self.processes[name] = proc
        self._pumps[name] = threading.Thread(target=self._pump, args=(name, proc), daemon=True)
        self._pumps[name].start()

    def _pump(self, name: str, proc: subprocess.Popen | ForkedProcess) -> None:
        log_file = self.log_dir / f"{self.robot}-{name}.log" if self.log_dir else None
        with open(log_file, "a") if log_file else contextlib.nullcontext() as sink:
            prefix = f"[{self.robot}/{name}] "
            for line in proc.stdout:
                if line.strip():
                    self._last_line[name] = line.strip()
                if self.log is not None:
                    self.log.write(prefix + line)
                    self.log.flush()
                if sink:
                    sink.write(line)
                    sink.flush()

    def _wait_ready(self, timeout_s: float) -> None:
        keys = Keys(self.robot)
        started = time.monotonic()
        deadline = started + timeout_s
        for name in self.services:
            self._progress(f"{name}: {startup_note(name, self.environment(name))}")
        session = self._connect(deadline)
        try:
            missing = [keys.alive(s) for s in self.services]
            while missing and time.monotonic() < deadline:
                self._fail_if_dead()
                still = wait_alive(session, missing, timeout_s=1.0)
                for key in (k for k in missing if k not in still):
                    self._progress(f"{key.rsplit('/', 1)[-1]}: up after {time.monotonic() - started:.1f} s")
                missing = still
            if missing:
                self.stop()
                names = ", ".join(m.rsplit("/", 1)[-1] for m in missing)
                raise TimeoutError(f"services not ready after {timeout_s:.0f} s: {names}")
        finally:
            session.close()

    def _progress(self, line: str) -> None:
        if self.log is not None:
            self.log.write(f"[{self.robot}/stack] {line}\n")
            self.log.flush()

    def _connect(self, deadline: float):
        """A session on the router once it answers; fails at once if a process exits meanwhile
        (a session that waits for the router would wait for ever on a router that died)."""
        while True:
            self._fail_if_dead()
            try:
                return open_session(self.router, wait_for_router=False, config_file=self.config_for(OPERATOR))
            except RemoteError:
                if time.monotonic() > deadline:
                    self.stop()
                    raise TimeoutError(f"no router answers on {self.router}") from None
                time.sleep(0.2)

    def _fail_if_dead(self) -> None:
        dead = self.dead()
        if dead:
            self.stop()
            raise RuntimeError(f"process(es) exited during start-up: {'; '.join(map(self._death, dead))}")

    def _death(self, name: str) -> str:
        """``name (exit CODE: its last line of output)``."""
        self._pumps[name].join(DEAD_OUTPUT_WAIT_S)
        last = self._last_line.get(name)
        return f"{name} (exit {self.processes[name].returncode}" + (f": {last})" if last else ")")

    def dead(self) -> list[str]:
        """Names of processes that have exited."""
        return [n for n, p in self.processes.items() if p.poll() is not None]

    def restart(self, name: str) -> int:
        """Start process ``name`` again (after it exited); its new pid."""
        self.processes[name].wait()
        self._spawn(name)
        return self.processes[name].pid

    def stop(self, timeout_s: float = 10.0, before_executive: Callable[[], None] | None = None) -> None:
        """SIGTERM the services, then (after ``before_executive()``, e.g. waiting for the episode in
        progress to write its record) the executive, then the router; SIGKILL whatever is left after
        ``timeout_s`` at each step."""
        services = [n for n in reversed(list(self.processes)) if n not in ("router", "executive")]
        self._terminate(services, timeout_s)
        if before_executive is not None and "executive" in self.processes:
            before_executive()
        for name in ("executive", "router"):
            if name in self.processes:
                self._terminate([name], timeout_s)

    def _terminate(self, names: list[str], timeout_s: float) -> None:
        for name in names:
            if self.processes[name].poll() is None:
                try:
                    os.killpg(self.processes[name].pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout_s
        for name in names:
            proc = self.processes[name]
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()

    def __enter__(self) -> Self:
        # `with Stack(...).start() as stack` must not spawn a second set of processes (the first would leak)
        return self if self.processes else self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


assert set(START_ORDER) == set(SERVICES)
