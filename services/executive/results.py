"""Episode results on disk: ``runs/<id>/result.json`` and one line per episode in ``runs/index.jsonl``."""

from __future__ import annotations

import fcntl
import json
import secrets
import time
from pathlib import Path

from zgrasp.common.messages import EpisodeResult
from zgrasp.common.recording import check_name, episode_dir

OBJECT_IN_ID_CHARS = 64  # an episode id stays within the 128 characters of a name


def new_episode_id(object_name: str, seed: int) -> str:
    """A fresh episode id from a checked object name: ``<date>-<time>-<object>-s<seed>-<4 hex>``."""
    return check_name("episode id", f"{time.strftime('%Y%m%d-%H%M%S')}-{object_name[:OBJECT_IN_ID_CHARS]}-s{seed}-"
                                    f"{secrets.token_hex(2)}")


def write_result(runs_dir: str | Path, result: EpisodeResult) -> Path:
    """Write the result file and append the index line (locked: several executives may share runs/)."""
    runs_dir = Path(runs_dir)
    folder = episode_dir(runs_dir, "", result.episode_id)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "result.json"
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
