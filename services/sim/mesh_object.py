"""Any watertight mesh in metres as an object, registered by content hash so no path crosses the wire.

``grasp run --object FILE`` / ``grasp bench --objects DIR`` call :func:`register_mesh_file` on the
client: the file is read and checked there (one-line :class:`MeshError` naming the problem: empty or
unreadable, not watertight, in millimetres, too small, too many faces), moved into the object frame
(centre of the base footprint at the origin, z up as in the file) and written as
``<cache>/meshes/<hash>.npz`` in the sim's state directory, where ``<hash>`` is the first 16 hex
digits of the SHA-256 of its vertices and faces. The request then names the object
``mesh-<hash>``. The sim accepts only names matching ``mesh-[0-9a-f]{16}``, reads that one file of
its own directory, checks the content hash and the mesh again (:func:`registered_object`): a name
from the wire can choose which registered mesh, never a path. Mass = volume x
``object_density_kg_m3``; friction ``mesh_friction``; a non-convex mesh is decomposed with coacd
(child process, convex-hull fallback) like the library's concave parts.
"""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path

import numpy as np
import trimesh

from zgrasp.services.sim.objects import GraspHint, ObjectSpec, Part
from zgrasp.services.sim.params import SimParams

MESH_NAME = re.compile(r"^mesh-([0-9a-f]{16})$")
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")


class MeshError(ValueError):
    """A mesh that cannot be an object; the message is one line naming the file and the problem."""


def is_mesh_name(name: str) -> bool:
    return MESH_NAME.match(name) is not None


def registry_dir(params: SimParams) -> Path:
    return params.cache_path / "meshes"


def looks_like_mesh_path(text: str) -> bool:
    """``grasp run --object`` takes a mesh file when the value ends like one or is a path (has a '/')."""
    return text.lower().endswith(MESH_SUFFIXES) or os.path.sep in text


def load_mesh_file(path: str | Path, params: SimParams) -> trimesh.Trimesh:
    """Read, check and place one mesh file (module doc); :class:`MeshError` when it cannot be an object."""
    path = Path(path)
    label = path.name
    if not path.is_file():
        raise MeshError(f"{label}: no such mesh file ({path})")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=True)
    except Exception as e:  # noqa: BLE001  (trimesh raises many kinds on bad files)
        raise MeshError(f"{label}: unreadable mesh ({type(e).__name__}: {str(e).splitlines()[0][:120] if str(e) else ''})"
                        ) from None
    mesh = loaded if isinstance(loaded, trimesh.Trimesh) else None
    return prepare_mesh(mesh, label, params)


def prepare_mesh(mesh: trimesh.Trimesh | None, label: str, params: SimParams) -> trimesh.Trimesh:
    """Check ``mesh`` (module doc) and move it into the object frame."""
    check_mesh(mesh, label, params)
    mesh = mesh.copy()
    mesh.fix_normals()
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return mesh


def check_mesh(mesh: trimesh.Trimesh | None, label: str, params: SimParams) -> None:
    """Raise :class:`MeshError` with one line naming the problem, or return."""
    if mesh is None or len(mesh.faces) == 0 or len(mesh.vertices) < 4:
        raise MeshError(f"{label}: empty mesh (no triangles)")
    if len(mesh.faces) > params.mesh_max_faces:
        raise MeshError(f"{label}: {len(mesh.faces)} triangles, more than mesh_max_faces = {params.mesh_max_faces}")
    if not np.all(np.isfinite(mesh.vertices)):
        raise MeshError(f"{label}: vertices with NaN or infinite coordinates")
    extent = mesh.extents
    size = " x ".join(f"{e:.3g}" for e in extent)
    if extent.max() > params.mesh_max_extent_m:
        raise MeshError(f"{label}: {size} m across, larger than mesh_max_extent_m = {params.mesh_max_extent_m:g} m "
                        f"(in millimetres? the file must be in metres)")
    if extent.max() < params.mesh_min_extent_m:
        raise MeshError(f"{label}: {size} m across, smaller than mesh_min_extent_m = {params.mesh_min_extent_m:g} m "
                        f"(the file must be in metres)")
    if not mesh.is_watertight:
        open_edges = len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))
        raise MeshError(f"{label}: not watertight ({open_edges} open edges): the mesh must be closed to have a "
                        f"volume and an inside")


def content_hash(mesh: trimesh.Trimesh) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return h.hexdigest()[:16]


def register_mesh(mesh: trimesh.Trimesh, label: str, params: SimParams) -> str:
    """Write a prepared mesh into the sim's registry; returns its object name ``mesh-<hash>``."""
    digest = content_hash(mesh)
    path = registry_dir(params) / f"{digest}.npz"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{digest}.{os.getpid()}.tmp.npz")
        np.savez(tmp, vertices=np.asarray(mesh.vertices, np.float64), faces=np.asarray(mesh.faces, np.int64),
                 label=np.array(label))
        tmp.replace(path)
    return f"mesh-{digest}"


def register_mesh_file(path: str | Path, params: SimParams) -> str:
    """Client side of ``--object FILE``: check the file, register it, return the object name to send."""
    return register_mesh(load_mesh_file(path, params), Path(path).name, params)


def registered_object(name: str, params: SimParams) -> ObjectSpec:
    """The sim side: the object ``mesh-<hash>`` from the registry; KeyError (one line) when it is not there
    or its content does not match its name."""
    m = MESH_NAME.match(name)
    if m is None:
        raise KeyError(f"{name!r} is not a registered mesh name (mesh-<16 hex digits>)")
    path = registry_dir(params) / f"{m.group(1)}.npz"
    try:
        with np.load(path) as data:
            mesh = trimesh.Trimesh(data["vertices"], data["faces"], process=False)
            label = str(data["label"])
    except (OSError, ValueError, KeyError):
        raise KeyError(f"mesh object {name!r} is not registered in this sim's {registry_dir(params)} "
                       f"(grasp run --object FILE registers it; the sim must share that state directory)") from None
    if content_hash(mesh) != m.group(1):
        raise KeyError(f"mesh object {name!r}: registry file content does not match its hash")
    try:
        check_mesh(mesh, label, params)
    except MeshError as e:
        raise KeyError(str(e)) from None
    return mesh_spec(name, label, mesh, params)


def mesh_spec(name: str, label: str, mesh: trimesh.Trimesh, params: SimParams) -> ObjectSpec:
    """An object from a checked mesh in the object frame."""
    height = float(mesh.bounds[1, 2])
    return ObjectSpec(name=name, description=f"mesh {label}", mass_kg=float(mesh.volume) * params.object_density_kg_m3,
                      friction=params.mesh_friction, color=tuple(params.mesh_color),
                      grasp_hint=GraspHint(tcp_z_m=max(0.5 * height, height - 0.02)),
                      parts=[Part(mesh, concave=not mesh.is_convex)], category="mesh")
