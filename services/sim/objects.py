"""The library of unknown objects, generated from parameters with trimesh (nothing downloaded).

Real sizes, metres and kilograms. Each object is a list of parts; a convex part collides as its
own hull, a concave part (a hollow cup body, a handle, a bottle profile with a waist or a neck)
is split with ``coacd`` (in a child process, ``zgrasp.services.sim.decompose``; the convex hull when coacd
crashes or times out) and the hulls are cached on disk, keyed by a hash of the mesh and the
decomposition settings. Besides the library, ``get_object`` knows the procedural family
(``zgrasp.services.sim.procedural``) and meshes registered by content hash (``zgrasp.services.sim.mesh_object``).
The object frame has its origin at the centre of the base footprint, z up: the object rests
upright on the table in that frame.

``grasp_hint`` is sim-side evaluation data (a known-good top-down grasp used by tests and
benchmarks); it never reaches the planner.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from zgrasp.services.sim.decompose import decompose_in_child
from zgrasp.services.sim.params import SimParams

log = logging.getLogger("zgrasp.sim.objects")
CACHE_VERSION = 1
SECTIONS = 48


@dataclass(frozen=True)
class GraspHint:
    """A top-down grasp in the object frame: TCP height and the closing direction's yaw."""

    tcp_z_m: float
    closing_yaw_rad: float = np.pi / 2  # closing along object y by default


@dataclass
class Part:
    mesh: trimesh.Trimesh
    concave: bool = False


@dataclass
class ObjectSpec:
    name: str
    description: str
    mass_kg: float
    friction: float
    color: tuple[float, float, float]
    grasp_hint: GraspHint
    parts: list[Part] = field(default_factory=list)
    yaw_range_rad: tuple[float, float] = (-np.pi, np.pi)
    category: str = "library"  # procedural family: its shape category; "mesh" for a mesh file

    @property
    def concave(self) -> bool:
        return any(p.concave for p in self.parts)

    def visual_mesh(self) -> trimesh.Trimesh:
        return trimesh.util.concatenate([p.mesh for p in self.parts])

    @property
    def height_m(self) -> float:
        return float(self.visual_mesh().bounds[1, 2])


# --- shape builders ---------------------------------------------------------------------------

def revolve_profile(profile: list[tuple[float, float]], scale_xy: tuple[float, float] = (1.0, 1.0)) -> trimesh.Trimesh:
    """Solid of revolution about z from an (r, z) polyline that starts and ends on the axis."""
    mesh = trimesh.creation.revolve(np.asarray(profile, dtype=float), sections=SECTIONS)
    if scale_xy != (1.0, 1.0):
        mesh.apply_transform(np.diag([scale_xy[0], scale_xy[1], 1.0, 1.0]))
    mesh.fix_normals()
    return mesh


def _box(sx: float, sy: float, sz: float, x: float = 0.0, y: float = 0.0, z0: float = 0.0) -> trimesh.Trimesh:
    mesh = trimesh.creation.box(extents=(sx, sy, sz))
    mesh.apply_translation((x, y, z0 + sz / 2))
    return mesh


def _cylinder_x(radius: float, length: float, x0: float, z: float) -> trimesh.Trimesh:
    """A cylinder along x from ``x0`` to ``x0 + length`` at height ``z``."""
    mesh = trimesh.creation.cylinder(radius=radius, height=length, sections=24)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    mesh.apply_translation((x0 + length / 2, 0, z))
    return mesh


def cup_profile(r_bottom: float, r_top: float, height: float, wall: float, floor: float) -> list[tuple[float, float]]:
    slope = (r_top - r_bottom) / height
    return [(0.0, 0.0), (r_bottom, 0.0), (r_top, height), (r_top - wall, height),
            (r_bottom + slope * floor - wall, floor), (0.0, floor)]


def _tube(path: np.ndarray, radius: float, sides: int = 12) -> trimesh.Trimesh:
    """A closed tube of circular section along a polyline (end caps as fans)."""
    path = np.asarray(path, dtype=float)
    tangents = np.gradient(path, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    ref = np.array([0.0, 1.0, 0.0])  # the paths here lie in the xz plane: y is normal to them
    rings = []
    for p, t in zip(path, tangents):
        u = np.cross(t, ref)
        u /= np.linalg.norm(u)
        v = np.cross(t, u)
        a = np.linspace(0, 2 * np.pi, sides, endpoint=False)
        rings.append(p + radius * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v))
    verts = np.vstack(rings + [path[:1], path[-1:]])
    n, m = len(path), sides
    faces = []
    for i in range(n - 1):
        for j in range(m):
            a, b = i * m + j, i * m + (j + 1) % m
            c, d = a + m, b + m
            faces += [(a, b, d), (a, d, c)]
    s0, s1 = n * m, n * m + 1
    for j in range(m):
        faces.append((s0, (j + 1) % m, j))
        faces.append((s1, (n - 1) * m + j, (n - 1) * m + (j + 1) % m))
    mesh = trimesh.Trimesh(verts, np.asarray(faces), process=True)
    mesh.fix_normals()
    return mesh


def d_handle(x_side: float, z_mid: float, span: float, reach: float, thickness: float) -> trimesh.Trimesh:
    """A D-shaped handle in the xz plane on the +x side of a cup: a tube along half an ellipse."""
    a = np.linspace(-np.pi / 2, np.pi / 2, 13)
    embed = thickness  # the ends sink this far into the cup wall
    path = np.stack([x_side - embed + (reach + embed) * np.cos(a), np.zeros_like(a), z_mid + span / 2 * np.sin(a)], axis=1)
    return _tube(path, thickness)


# --- the library -----------------------------------------------------------------------------

def _library() -> dict[str, ObjectSpec]:
    lib: list[ObjectSpec] = []

    # The paper's objects.
    body_h = 0.19
    lib.append(ObjectSpec(
        "spray_bottle", "trigger spray bottle, 500 ml (paper, sim and experiment)", 0.45, 0.8, (0.2, 0.5, 0.9),
        GraspHint(tcp_z_m=0.252), parts=[
            Part(revolve_profile([(0, 0), (0.030, 0), (0.030, body_h - 0.03), (0.014, body_h), (0, body_h)], (1.5, 1.0))),
            Part(revolve_profile([(0, body_h - 0.005), (0.014, body_h - 0.005), (0.014, 0.225), (0, 0.225)])),
            Part(_box(0.075, 0.035, 0.05, x=0.012, z0=0.222)),
            Part(_cylinder_x(0.006, 0.014, 0.049, 0.262)),
            Part(_box(0.012, 0.02, 0.05, x=0.038, z0=0.175)),
        ]))
    lib.append(ObjectSpec(
        "ikea_cup", "Ikea-style cup with a handle (paper sim)", 0.25, 0.8, (0.95, 0.6, 0.1),
        GraspHint(tcp_z_m=0.08), parts=[
            Part(revolve_profile(cup_profile(0.032, 0.0375, 0.095, 0.003, 0.004)), concave=True),
            Part(d_handle(x_side=0.035, z_mid=0.05, span=0.055, reach=0.028, thickness=0.006), concave=True),
        ]))
    lib.append(ObjectSpec(
        "water_bottle", "sport water bottle with a grip waist and a push-pull cap (paper sim)", 0.40, 0.7, (0.1, 0.7, 0.5),
        GraspHint(tcp_z_m=0.207), parts=[
            Part(revolve_profile([(0, 0), (0.034, 0), (0.036, 0.004), (0.036, 0.07), (0.031, 0.10), (0.036, 0.13),
                           (0.036, 0.165), (0.020, 0.19), (0.020, 0.215), (0.010, 0.215), (0.010, 0.232), (0, 0.232)]),
                 concave=True),
        ]))
    lib.append(ObjectSpec(
        "oatmeal_box", "oatmeal crisp cereal box standing upright (paper sim: the two-view case)", 0.45, 0.8,
        (0.8, 0.7, 0.4), GraspHint(tcp_z_m=0.262, closing_yaw_rad=np.pi / 2),
        parts=[Part(_box(0.19, 0.066, 0.28))], yaw_range_rad=(np.pi / 2 - 0.35, np.pi / 2 + 0.35)))
    lib.append(ObjectSpec(
        "beer_bottle", "330 ml long-neck glass beer bottle (paper experiment)", 0.50, 0.6, (0.45, 0.25, 0.05),
        GraspHint(tcp_z_m=0.213), parts=[
            Part(revolve_profile([(0, 0), (0.027, 0), (0.0305, 0.004), (0.0305, 0.145), (0.028, 0.16), (0.018, 0.178),
                           (0.0128, 0.195), (0.0125, 0.222), (0.0135, 0.224), (0.0135, 0.232), (0, 0.232)]),
                 concave=True),
        ]))
    lib.append(ObjectSpec(
        "mayo_jar", "400 g mayonnaise jar with a screw lid (paper experiment)", 0.45, 0.7, (0.95, 0.95, 0.85),
        GraspHint(tcp_z_m=0.112), parts=[
            Part(revolve_profile([(0, 0), (0.036, 0), (0.038, 0.005), (0.038, 0.098), (0.033, 0.106), (0.033, 0.11),
                           (0.036, 0.11), (0.036, 0.13), (0, 0.13)]), concave=True),
        ]))

    # Primitives and awkward shapes.
    lib.append(ObjectSpec("box", "small box 50 x 70 x 120 mm", 0.20, 0.8, (0.8, 0.2, 0.2),
                          GraspHint(tcp_z_m=0.102, closing_yaw_rad=0.0), parts=[Part(_box(0.05, 0.07, 0.12))]))
    lib.append(ObjectSpec("cylinder", "can-like cylinder, 60 mm diameter, 120 mm tall", 0.25, 0.8, (0.6, 0.6, 0.65),
                          GraspHint(tcp_z_m=0.10),
                          parts=[Part(revolve_profile([(0, 0), (0.03, 0), (0.03, 0.12), (0, 0.12)]))]))
    lib.append(ObjectSpec(
        "flat_box", "book-like box 200 x 50 x 140 mm standing on its long edge, broad face toward the robot: "
        "from the front its silhouette is wider than the gripper in every direction across its principal axis; "
        "from above (step H's rotation about that axis) its 50 mm thickness is graspable",
        0.35, 0.8, (0.3, 0.3, 0.8), GraspHint(tcp_z_m=0.122, closing_yaw_rad=np.pi / 2),
        parts=[Part(_box(0.20, 0.05, 0.14))], yaw_range_rad=(np.pi / 2 - 0.35, np.pi / 2 + 0.35)))
    lib.append(ObjectSpec(
        "cone", "truncated cone (frustum), 80 mm base, 24 mm top, 120 mm tall: inclined faces", 0.15, 0.8,
        (0.9, 0.4, 0.7), GraspHint(tcp_z_m=0.097),
        parts=[Part(revolve_profile([(0, 0), (0.04, 0), (0.012, 0.12), (0, 0.12)]))]))
    lib.append(ObjectSpec(
        "mug", "ceramic mug, 80 mm diameter (2.5 mm inside the gripper's range each side), with a handle",
        0.35, 0.8, (0.9, 0.9, 0.95), GraspHint(tcp_z_m=0.08), parts=[
            Part(revolve_profile(cup_profile(0.04, 0.04, 0.095, 0.005, 0.006)), concave=True),
            Part(d_handle(x_side=0.0395, z_mid=0.05, span=0.06, reach=0.03, thickness=0.007), concave=True),
        ]))
    return {o.name: o for o in lib}


@lru_cache(maxsize=1)
def library() -> dict[str, ObjectSpec]:
    """All objects by name (built once per process)."""
    return _library()


def object_names() -> list[str]:
    return sorted(library())


def get_object(name: str, params: SimParams | None = None) -> ObjectSpec:
    """The object called ``name``: a library object, a procedural one (``proc-train-0042``,
    ``zgrasp.services.sim.procedural``) or a registered mesh (``mesh-<content hash>``,
    ``zgrasp.services.sim.mesh_object``). KeyError (one line) for anything else."""
    lib = library()
    if name in lib:
        return lib[name]
    if name not in _BUILT:
        _BUILT[name] = _build_named(name, params or SimParams())
    return _BUILT[name]


_BUILT: dict[str, ObjectSpec] = {}  # procedural and mesh objects built so far (deterministic per name)


def _build_named(name: str, params: SimParams) -> ObjectSpec:
    from zgrasp.services.sim import mesh_object, procedural

    if procedural.is_procedural(name):
        return procedural.procedural_object(name, params.object_density_kg_m3)
    if mesh_object.is_mesh_name(name):
        return mesh_object.registered_object(name, params)
    raise KeyError(f"unknown object {name!r}; the library has: {', '.join(sorted(library()))}; "
                   f"or a procedural name (proc-train-NNNN, proc-heldout-NNNN, house-train-NNNN, house-heldout-NNNN), or a mesh "
                   f"file given to grasp run")


def seeded_object_pose(spec: ObjectSpec, seed: int, p: SimParams) -> np.ndarray:
    """The seeded placement: x, y in the reach box, a yaw in the object's range, upright (object frame
    origin ``object_drop_height_m`` above the table top)."""
    rng = np.random.default_rng(abs(int(seed)))
    x = rng.uniform(*p.object_x_range_m)
    y = rng.uniform(*p.object_y_range_m)
    yaw = rng.uniform(*spec.yaw_range_rad)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", yaw).as_matrix()
    T[:3, 3] = (x, y, p.object_drop_height_m)
    return T


# --- collision hulls ----------------------------------------------------------------------------

def coacd_settings(p: SimParams) -> dict:
    return dict(threshold=p.coacd_threshold, max_convex_hull=p.coacd_max_convex_hull,
                preprocess_resolution=p.coacd_preprocess_resolution, resolution=p.coacd_resolution,
                mcts_nodes=p.coacd_mcts_nodes, mcts_iterations=p.coacd_mcts_iterations,
                mcts_max_depth=p.coacd_mcts_max_depth, seed=p.coacd_seed)


def _decompose(mesh: trimesh.Trimesh, params: SimParams) -> list[np.ndarray]:
    """coacd hull vertex sets for one concave part, from the disk cache when there."""
    settings = coacd_settings(params)
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    h.update(json.dumps({"v": CACHE_VERSION, **settings}, sort_keys=True).encode())
    path = params.cache_path / "coacd" / f"{h.hexdigest()[:24]}.npz"
    if path.exists():
        try:
            with np.load(path) as data:
                return [data[k] for k in sorted(data.files, key=lambda s: int(s[1:]))]
        except (OSError, ValueError, KeyError):
            log.warning("unreadable coacd cache %s: recomputing", path)
    hulls = decompose_in_child(mesh, settings, params.coacd_timeout_s, path.parent)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npz")
    np.savez(tmp, **{f"h{i}": v for i, v in enumerate(hulls)})
    tmp.replace(path)
    return hulls


def collision_hulls(spec: ObjectSpec, params: SimParams) -> list[np.ndarray]:
    """Vertex sets of the convex pieces the object collides as (object frame)."""
    hulls: list[np.ndarray] = []
    for part in spec.parts:
        if part.concave:
            hulls.extend(_decompose(part.mesh, params))
        else:
            hulls.append(np.asarray(part.mesh.convex_hull.vertices, dtype=np.float64))
    return hulls


def hull_volume(vertices: np.ndarray) -> float:
    return float(trimesh.convex.convex_hull(vertices).volume)


def warm_cache(params: SimParams, names: list[str] | None = None) -> dict[str, int]:
    """Decompose every concave object now (e.g. in setup) and return hulls per object."""
    return {n: len(collision_hulls(get_object(n), params)) for n in (names or object_names())}


def cache_dir(params: SimParams) -> Path:
    return params.cache_path / "coacd"
