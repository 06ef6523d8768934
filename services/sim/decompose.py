"""Convex decomposition with coacd in a child process, falling back to the convex hull.

coacd aborts the whole process (SIGABRT, exit 134) on some meshes and can run for minutes on
others, so it never runs in the sim's own process: the parent writes the mesh and the settings to
a temporary ``.npz``, runs ``python -m zgrasp.services.sim.decompose IN OUT`` and reads the hulls back.
When the child crashes, times out or writes nothing usable, the part collides as its convex hull
(logged as a warning); the caller caches either answer, so a mesh that crashed once is not retried.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh

import zgrasp

log = logging.getLogger("zgrasp.sim.decompose")
# The directory `zgrasp` is imported from: the source tree, or site-packages for the wheel.
IMPORT_ROOT = Path(zgrasp.__file__).resolve().parents[1]


def decompose_in_child(mesh: trimesh.Trimesh, settings: dict, timeout_s: float, work_dir: Path) -> list[np.ndarray]:
    """coacd's hull vertex sets for ``mesh``, or ``[convex hull vertices]`` when coacd fails."""
    work_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=work_dir, prefix="coacd-") as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, vertices=np.asarray(mesh.vertices, np.float64), faces=np.asarray(mesh.faces, np.int64),
                 settings=np.array(json.dumps(settings)))
        why = _run_child(src, dst, timeout_s)
        if why is None:
            try:
                with np.load(dst) as data:
                    hulls = [data[k] for k in sorted(data.files, key=lambda s: int(s[1:]))]
                if hulls:
                    return hulls
                why = "coacd returned no hulls"
            except (OSError, ValueError, KeyError) as e:
                why = f"unreadable coacd output ({e})"
    log.warning("convex decomposition failed (%s): the part collides as its convex hull", why)
    return [np.asarray(mesh.convex_hull.vertices, dtype=np.float64)]


def _run_child(src: Path, dst: Path, timeout_s: float) -> str | None:
    """None when the child wrote ``dst``; otherwise why not."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(IMPORT_ROOT), os.environ.get("PYTHONPATH", "")])}
    try:
        proc = subprocess.run([sys.executable, "-m", "zgrasp.services.sim.decompose", str(src), str(dst)], check=False,
                              cwd=IMPORT_ROOT,
                              env=env, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return f"coacd took longer than {timeout_s:g} s"
    if proc.returncode != 0:
        tail = (proc.stderr or "").strip().splitlines()[-1:] or ["no message"]
        return f"coacd exited with status {proc.returncode}: {tail[0][:200]}"
    return None if dst.exists() else "coacd wrote no output"


def _child(src: str, dst: str) -> int:
    import coacd

    with np.load(src) as data:
        vertices, faces, settings = data["vertices"], data["faces"], json.loads(str(data["settings"]))
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(vertices, faces), **settings)
    tmp = Path(dst).with_suffix(".tmp.npz")
    np.savez(tmp, **{f"h{i}": np.asarray(v, dtype=np.float64) for i, (v, _) in enumerate(parts)})
    tmp.replace(dst)
    return 0


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1], sys.argv[2]))
