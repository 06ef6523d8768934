"""Episode results on disk: ``runs/<id>/result.json`` and one line per episode in ``runs/index.jsonl``."""

from __future__ import annotations

import fcntl
import json
import secrets
import time
from pathlib import Path

from common.messages import EpisodeResult


def new_episode_id(object_name: str, seed: int) -> str:
    return f"{time.strftime('%Y%m%d-%H%M%S')}-{object_name}-s{seed}-{secrets.token_hex(2)}"


def write_result(runs_dir: str | Path, result: EpisodeResult) -> Path:
    """Write the result file and append the index line (locked: several executives may share runs/)."""
    runs_dir = Path(runs_dir)
    episode_dir = runs_dir / result.episode_id
    episode_dir.mkdir(parents=True, exist_ok=True)
    path = episode_dir / "result.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(result.header_fields(), indent=2))
    tmp.replace(path)
    line = json.dumps({k: v for k, v in result.header_fields().items() if k not in ("plan", "verdict")})
    with open(runs_dir / "index.jsonl", "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        f.write(line + "\n")
    return path


def read_result(runs_dir: str | Path, episode_id: str) -> EpisodeResult:
    return EpisodeResult(**json.loads((Path(runs_dir) / episode_id / "result.json").read_text()))
