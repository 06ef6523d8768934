"""Rerun recordings: one per episode, every entity path under the service that logs it.

Each service writes its own part, ``runs/<id>/parts/<service>.rrd``, into the episode's recording
(same recording id); the executive merges the parts into ``runs/<id>/episode.rrd``. Services
learn when an episode begins and ends from the executive's events.
"""

from __future__ import annotations

import importlib.util
import re
import shutil
import subprocess
import sys
import threading
import time
from datetime import timedelta
from pathlib import Path
from typing import Any

import rerun as rr

APP_ID = "zgrasp"
EPISODE_TIMELINE = "episode_time"
PARTS_DIR = "parts"
# Episode ids, object names and the folders under a runs directory: letters, digits, '_', '-', '.',
# not starting with '.', so no name is '..', hidden, absolute or holds a separator.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,127}")
MAX_SUBDIR_DEPTH = 4
# Rerun 0.41 never drops a RecordingStream made from Python, only disconnects it: each closed one
# keeps its batcher thread, which wakes every flush tick (the default 0.2 s: 0.18 ms of CPU a second
# per closed stream, one per episode and service: 6.5% of a core by the end of a 60-episode bench,
# a whole core after a thousand). With this tick a closed stream costs nothing; an open one's data
# reach its file when 2 MiB gather (a cloud does at once) and when the part is closed (flushed).
BATCHER_FLUSH_TICK_S = 3600.0


class PathError(ValueError):
    """A name or folder that would put an episode's files outside the runs directory."""


def check_name(kind: str, value: object) -> str:
    """``value`` if it is a safe file name (:data:`NAME_PATTERN`), else :class:`PathError` naming ``kind``."""
    if isinstance(value, str) and NAME_PATTERN.fullmatch(value):
        return value
    raise PathError(f"{kind} {str(value)[:80]!r} is not allowed: use 1-128 letters, digits, '_', '-' or '.', "
                    "not starting with '.'")


def check_subdir(value: str) -> str:
    """A folder relative to a runs directory: up to :data:`MAX_SUBDIR_DEPTH` safe names joined by '/'."""
    if not value:
        return ""
    parts = value.split("/")
    if len(parts) > MAX_SUBDIR_DEPTH:
        raise PathError(f"runs folder {value[:80]!r} is more than {MAX_SUBDIR_DEPTH} levels deep")
    for part in parts:
        check_name("runs folder", part)
    return value


def subdir_within(runs_dir: str | Path, folder: str | Path) -> str:
    """``folder`` (absolute, or relative to ``runs_dir``) as a checked subdir of ``runs_dir``;
    :class:`PathError` when it resolves anywhere else."""
    root = Path(runs_dir).resolve()
    resolved = (root / folder).resolve()
    if not resolved.is_relative_to(root):
        raise PathError(f"runs_dir {str(folder)[:120]!r} is outside this executive's runs directory {root}")
    relative = resolved.relative_to(root).as_posix()
    return "" if relative == "." else check_subdir(relative)


def episode_dir(runs_dir: str | Path, subdir: str, episode_id: str) -> Path:
    """``runs_dir/subdir/episode_id`` from checked names, resolved and confined to ``runs_dir``."""
    root = Path(runs_dir).resolve()
    path = (root / check_subdir(subdir) / check_name("episode id", episode_id)).resolve()
    if not path.is_relative_to(root):  # a symlink inside the runs directory pointing out of it
        raise PathError(f"episode {episode_id!r} resolves outside the runs directory {root}")
    return path


def open_recording(app_id: str, recording_id: str, path: str | Path) -> rr.RecordingStream:
    """A recording stream that writes ``path`` (an .rrd file) and needs no viewer.

    Several processes may open the same ``recording_id``; their files merge into one recording.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(app_id, recording_id=recording_id, batcher_config=batcher_config())
    rec.set_sinks(rr.FileSink(str(path)))
    return rec


def batcher_config() -> rr.ChunkBatcherConfig:
    """Rerun's default batching, but flushed on a :data:`BATCHER_FLUSH_TICK_S` tick."""
    config = rr.ChunkBatcherConfig.DEFAULT()
    config.flush_tick = timedelta(seconds=BATCHER_FLUSH_TICK_S)
    return config


def close_recording(rec: rr.RecordingStream) -> None:
    """Flush everything to the sink and detach it, so the file is complete on disk."""
    rec.flush(timeout_sec=10.0)
    rec.disconnect()


def part_path(episode_dir: str | Path, service: str) -> Path:
    return Path(episode_dir) / PARTS_DIR / f"{service}.rrd"


def rerun_cli() -> str:
    """The ``rerun`` executable bundled with rerun-sdk: its native binary (``rerun_cli/rerun`` in
    site-packages: half the CPU of the Python wrapper, and every episode's merge waits on it), else
    the wrapper beside this interpreter, else on PATH."""
    spec = importlib.util.find_spec("rerun_cli")
    native = Path(spec.origin).parent / "rerun" if spec is not None and spec.origin else None
    if native is not None and native.exists():
        return str(native)
    bundled = Path(sys.executable).parent / "rerun"
    return str(bundled) if bundled.exists() else (shutil.which("rerun") or "rerun")


def merge_parts(episode_dir: str | Path, out_name: str = "episode.rrd") -> Path:
    """Merge every finished part of an episode into one ``.rrd`` with the bundled ``rerun`` CLI."""
    episode_dir = Path(episode_dir)
    parts = sorted(p for p in (episode_dir / PARTS_DIR).glob("*.rrd") if not p.name.endswith(".partial.rrd"))
    out = episode_dir / out_name
    if not parts:
        raise FileNotFoundError(f"no recording parts under {episode_dir / PARTS_DIR}")
    subprocess.run([rerun_cli(), "rrd", "merge", *map(str, parts), "-o", str(out)], check=True, capture_output=True)
    return out


class EpisodeRecorder:
    """A service's handle on the current episode's recording; logging is a no-op between episodes.

    ``begin``/``end`` are driven by the executive's events (``common/service_runtime.py``, which
    derives ``episode_dir`` with :func:`episode_dir` from its own runs directory); each log call
    stamps the shared ``episode_time`` timeline (seconds since the episode began, wall clock).
    """

    def __init__(self, service: str):
        self.service = service
        self._lock = threading.Lock()
        self._rec: rr.RecordingStream | None = None
        self._start_wall_s = 0.0
        self.episode_id = ""

    @property
    def active(self) -> bool:
        return self._rec is not None

    def begin(self, episode_id: str, recording_id: str, episode_dir: str, start_wall_s: float) -> None:
        with self._lock:
            self._close_locked()
            self._rec = open_recording(APP_ID, recording_id, part_path(episode_dir, self.service + ".partial"))
            self._final_path = part_path(episode_dir, self.service)
            self._start_wall_s = start_wall_s or time.time()
            self.episode_id = episode_id

    def end(self) -> None:
        with self._lock:
            self._close_locked()

    def _close_locked(self) -> None:
        if self._rec is None:
            return
        close_recording(self._rec)
        partial = part_path(self._final_path.parent.parent, self.service + ".partial")
        partial.replace(self._final_path)  # the executive merges only finished parts
        self._rec = None
        self.episode_id = ""

    def log(self, path: str, entity: Any, static: bool = False) -> None:
        """Log ``entity`` at ``/<service>/<path>`` (or an absolute ``/world/...`` path) if recording."""
        with self._lock:
            if self._rec is None:
                return
            full = path if path.startswith("/") else f"/{self.service}/{path}"
            self._rec.set_time(EPISODE_TIMELINE, duration=max(0.0, time.time() - self._start_wall_s))
            self._rec.log(full, entity, static=static)

    def with_stream(self, fn) -> None:
        """Call ``fn(rec)`` with the live stream (time already set) for multi-entity logging."""
        with self._lock:
            if self._rec is None:
                return
            self._rec.set_time(EPISODE_TIMELINE, duration=max(0.0, time.time() - self._start_wall_s))
            fn(self._rec)
