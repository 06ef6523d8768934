"""Mesh files as objects: bad ones get one line naming the problem from the real ``grasp run``
command; good ones are registered by content hash and the sim resolves only that name."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from zgrasp.services.sim import mesh_object as M
from zgrasp.services.sim.objects import get_object
from zgrasp.services.sim.params import SimParams

REPO = Path(__file__).resolve().parents[2]


def grasp_run(object_arg: str, state_dir: Path) -> subprocess.CompletedProcess:
    """The real command line; the router named is a closed loopback port, never reached on bad input."""
    env = {**os.environ, "ZGRASP_STATE_DIR": str(state_dir)}
    return subprocess.run([sys.executable, "-m", "zgrasp.cli", "run", "--object", object_arg, "--router",
                           "tcp/127.0.0.1:9", "--runs-dir", str(state_dir / "runs")],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=120, check=False)


def open_box(path: Path) -> Path:
    box = trimesh.creation.box((0.05, 0.06, 0.1))
    trimesh.Trimesh(box.vertices, box.faces[:-1], process=False).export(path)   # one triangle gone: 3 open edges
    return path


def millimetre_box(path: Path) -> Path:
    trimesh.creation.box((50.0, 60.0, 100.0)).export(path)
    return path


def empty(path: Path) -> Path:
    path.write_text("")
    return path


def garbage(path: Path) -> Path:
    path.write_bytes(bytes(range(256)) * 3)
    return path


@pytest.mark.parametrize(("make", "name", "problem"), [
    (open_box, "open.obj", "not watertight (3 open edges)"),
    (millimetre_box, "mm.stl", "in millimetres?"),
    (empty, "empty.obj", "empty mesh"),
    (garbage, "junk.stl", "empty mesh"),
])
def test_bad_mesh_gets_one_line_naming_the_problem(tmp_path, make, name, problem):
    path = make(tmp_path / name)
    proc = grasp_run(str(path), tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"grasp run: {name}: ") and problem in lines[0], lines[0]
    assert not (tmp_path / "meshes").exists() or not any((tmp_path / "meshes").iterdir())


def test_missing_file_is_named(tmp_path):
    proc = grasp_run(str(tmp_path / "nowhere.obj"), tmp_path)
    expected = f"grasp run: nowhere.obj: no such mesh file ({tmp_path / 'nowhere.obj'})"
    assert proc.returncode == 2 and proc.stderr.strip() == expected


def test_registered_mesh_is_placed_weighed_and_found_by_its_hash_only(tmp_path):
    params = SimParams(cache_dir=str(tmp_path))
    box = trimesh.creation.box((0.05, 0.06, 0.1))
    box.apply_translation((0.3, -0.2, 0.07))               # anywhere in the file: the object frame is recomputed
    path = tmp_path / "box.obj"
    box.export(path)
    name = M.register_mesh_file(path, params)
    assert M.is_mesh_name(name)
    spec = get_object(name, params)
    lo, hi = spec.visual_mesh().bounds
    assert np.allclose(lo, (-0.025, -0.03, 0.0), atol=1e-9) and np.allclose(hi, (0.025, 0.03, 0.1), atol=1e-9)
    assert spec.mass_kg == pytest.approx(0.05 * 0.06 * 0.1 * params.object_density_kg_m3)
    assert not spec.concave and spec.category == "mesh"
    assert M.register_mesh_file(path, params) == name        # same content, same name, one registry file
    assert len(list((tmp_path / "meshes").iterdir())) == 1


def test_sim_refuses_unregistered_or_tampered_names(tmp_path):
    params = SimParams(cache_dir=str(tmp_path))
    with pytest.raises(KeyError, match="not registered"):
        M.registered_object("mesh-0123456789abcdef", params)
    name = M.register_mesh(M.prepare_mesh(trimesh.creation.icosphere(radius=0.03), "ball", params), "ball", params)
    registry_file = tmp_path / "meshes" / f"{name[5:]}.npz"
    other = trimesh.creation.box((0.04, 0.04, 0.04))
    np.savez(registry_file, vertices=other.vertices, faces=other.faces, label=np.array("ball"))
    with pytest.raises(KeyError, match="does not match its hash"):
        M.registered_object(name, params)
    for bad in ("mesh-../../etc/passwd", "mesh-0123456789ABCDEF", "/tmp/x.obj"):
        with pytest.raises(KeyError):
            get_object(bad, params)
