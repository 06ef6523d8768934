"""A seeded procedural family of objects (pure trimesh/numpy): every shape is a function of one seed.

Names are ``proc-<split>-<index>`` (``proc-train-0042``, ``proc-heldout-0007``): the index-th
seed of that split, counting seeds 0, 1, 2, ... in order. A seed is **held out** when
``crc32(str(seed)) % HELDOUT_MODULUS == 0`` (one seed in five), otherwise it is **train**; the split
is a property of the seed alone, so it is disjoint and stable however many objects are asked for.
Tune on ``proc-train-*``, report ``proc-heldout-*``.

Categories (chosen by the seed): superquadrics, random extruded polygons, revolved random profiles
(bottles, vases, jars), objects with handles, thin / flat objects, short objects and lumpy blobs.
Each is sized so an 85 mm parallel gripper can span it across at least one horizontal direction
(``min_width_m`` <= ``GRASPABLE_WIDTH_M``); about one in eight is deliberately near that limit.
The object frame is the library's: origin at the centre of the base footprint, z up. Mass comes
from the volume and the sim's ``object_density_kg_m3``; nothing is read from or written to disk.
"""

from __future__ import annotations

import re
import zlib
from functools import lru_cache

import numpy as np
import trimesh

from zgrasp.services.sim.objects import GraspHint, ObjectSpec, Part, d_handle, revolve_profile

HELDOUT_MODULUS = 5
SPLITS = ("train", "heldout")
NAME = re.compile(r"^(proc|house)-(train|heldout)-(\d{4,6})$")
FAMILIES = ("proc", "house")   # proc: this module's categories; house: zgrasp.services.sim.household's
MAX_INDEX = 99999
CATEGORIES = ("superquadric", "extrusion", "revolved", "handle", "thin", "short", "blob")
GRASPABLE_WIDTH_M = 0.084      # the widest a shape may be across its narrowest horizontal direction
HARD_SHARE = 0.125             # shapes made deliberately near that limit
FRICTION_RANGE = (0.5, 0.9)
SPHERE_SUBDIVISIONS = 3


# --- names and the split ------------------------------------------------------------------------

def is_heldout(seed: int) -> bool:
    """The split rule: a seed is held out when crc32 of its decimal string is 0 mod 5."""
    return zlib.crc32(str(int(seed)).encode()) % HELDOUT_MODULUS == 0


@lru_cache(maxsize=4)
def _split_seeds(split: str, count: int) -> tuple[int, ...]:
    want_heldout = split == "heldout"
    seeds, s = [], 0
    while len(seeds) < count:
        if is_heldout(s) == want_heldout:
            seeds.append(s)
        s += 1
    return tuple(seeds)


def split_seed(split: str, index: int) -> int:
    """The seed of ``proc-<split>-<index>``."""
    if split not in SPLITS or not 0 <= index <= MAX_INDEX:
        raise KeyError(f"no procedural object {split!r} #{index} (splits: {', '.join(SPLITS)}; index 0..{MAX_INDEX})")
    return _split_seeds(split, 1 << max(8, int(index).bit_length()))[index]


def procedural_names(split: str, count: int, start: int = 0, family: str = "proc") -> list[str]:
    """``<family>-<split>-<start>`` ... ``<family>-<split>-<start + count - 1>`` (family ``proc`` or
    ``house``, the household family of :mod:`zgrasp.services.sim.household`)."""
    if split not in SPLITS:
        raise ValueError(f"unknown procedural split {split!r} (one of {', '.join(SPLITS)})")
    if family not in FAMILIES:
        raise ValueError(f"unknown procedural family {family!r} (one of {', '.join(FAMILIES)})")
    return [f"{family}-{split}-{i:04d}" for i in range(start, start + count)]


def is_procedural(name: str) -> bool:
    return NAME.match(name) is not None


def procedural_object(name: str, density_kg_m3: float) -> ObjectSpec:
    """The object called ``name`` (``proc-train-0042``, ``house-heldout-0007``); KeyError when the name is not one."""
    m = NAME.match(name)
    if m is None:
        raise KeyError(f"{name!r} is not a procedural object name (proc-train-NNNN or proc-heldout-NNNN, "
                       f"house-train-NNNN or house-heldout-NNNN)")
    family, seed = m.group(1), split_seed(m.group(2), int(m.group(3)))
    category, parts, concave = generate(seed) if family == "proc" else generate_household(seed)
    rng = np.random.default_rng([seed, 1])
    volume = float(sum(p.volume for p in parts))
    height = float(max(p.bounds[1, 2] for p in parts))
    label = "procedural" if family == "proc" else "household"
    return ObjectSpec(
        name=name, description=f"{label} {category} (seed {seed})", mass_kg=volume * density_kg_m3,
        friction=float(rng.uniform(*FRICTION_RANGE)), color=tuple(float(c) for c in rng.uniform(0.2, 0.9, 3)),
        grasp_hint=GraspHint(tcp_z_m=max(0.5 * height, height - 0.02)),
        parts=[Part(p, concave=concave) for p in parts], category=category)


def generate(seed: int) -> tuple[str, list[trimesh.Trimesh], bool]:
    """``(category, watertight parts in the object frame, concave)`` for one seed."""
    rng = np.random.default_rng(seed)
    category = CATEGORIES[int(rng.integers(len(CATEGORIES)))]
    hard = bool(rng.random() < HARD_SHARE)
    parts, concave = BUILDERS[category](rng, hard)
    return category, on_table_centred(parts), concave


def generate_household(seed: int) -> tuple[str, list[trimesh.Trimesh], bool]:
    """:func:`generate` for the household family (:mod:`zgrasp.services.sim.household`)."""
    from zgrasp.services.sim import household

    rng = np.random.default_rng([seed, 7])
    category = household.CATEGORIES[int(rng.integers(len(household.CATEGORIES)))]
    parts, concave = household.BUILDERS[category](rng)
    return category, on_table_centred(parts), concave


def on_table_centred(parts: list[trimesh.Trimesh]) -> list[trimesh.Trimesh]:
    """``parts`` moved so the lowest point is at z = 0 and the footprint's box is centred on the origin."""
    lift = min(p.bounds[0, 2] for p in parts)
    centre = 0.5 * (np.min([p.bounds[0, :2] for p in parts], axis=0) + np.max([p.bounds[1, :2] for p in parts], axis=0))
    for p in parts:
        p.apply_translation([-centre[0], -centre[1], -lift])
    return parts


# --- geometry helpers ---------------------------------------------------------------------------

def min_width_m(points_xy: np.ndarray, directions: int = 180) -> float:
    """The narrowest extent of a planar point set over ``directions`` evenly spaced directions (m)."""
    a = np.linspace(0.0, np.pi, directions, endpoint=False)
    proj = points_xy @ np.stack([np.cos(a), np.sin(a)])
    return float(np.min(proj.max(axis=0) - proj.min(axis=0)))


def _target_width(rng: np.random.Generator, hard: bool, low: float = 0.03, high: float = 0.075) -> float:
    return float(rng.uniform(0.078, GRASPABLE_WIDTH_M) if hard else rng.uniform(low, high))


def _fit_width(mesh: trimesh.Trimesh, width_m: float) -> trimesh.Trimesh:
    """Scale x and y so the footprint's narrowest width is ``width_m``."""
    s = width_m / min_width_m(mesh.vertices[:, :2])
    mesh.apply_transform(np.diag([s, s, 1.0, 1.0]))
    return mesh


def _star_mesh(radius_fn, subdivisions: int = SPHERE_SUBDIVISIONS) -> trimesh.Trimesh:
    """A closed surface r(d) * d over the unit sphere's directions d (star-shaped, so watertight)."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    d = sphere.vertices / np.linalg.norm(sphere.vertices, axis=1, keepdims=True)
    mesh = trimesh.Trimesh(d * radius_fn(d)[:, None], sphere.faces, process=True)
    mesh.fix_normals()
    return mesh


def star_prism(polygon_xy: np.ndarray, height: float) -> trimesh.Trimesh:
    """A straight extrusion of a polygon star-shaped about the origin (fans from the origin)."""
    n = len(polygon_xy)
    bottom = np.column_stack([polygon_xy, np.zeros(n)])
    top = np.column_stack([polygon_xy, np.full(n, height)])
    verts = np.vstack([bottom, top, [[0, 0, 0], [0, 0, height]]])
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, n + j), (i, n + j, n + i), (2 * n, j, i), (2 * n + 1, n + i, n + j)]
    mesh = trimesh.Trimesh(verts, np.asarray(faces), process=True)
    mesh.fix_normals()
    return mesh


# --- the categories -----------------------------------------------------------------------------

def _superquadric(rng: np.random.Generator, hard: bool) -> tuple[list[trimesh.Trimesh], bool]:
    """Superellipsoid (|x/a|^(2/e2) + |y/b|^(2/e2))^(e2/e1) + |z/c|^(2/e1) = 1, e1, e2 <= 2 (convex)."""
    e1, e2 = rng.uniform(0.25, 1.6, 2)
    a, b = rng.uniform(0.02, 0.045, 2)
    c = rng.uniform(0.025, 0.09)

    def radius(d):
        x, y, z = np.abs(d).T + 1e-12
        f = ((x / a) ** (2 / e2) + (y / b) ** (2 / e2)) ** (e2 / e1) + (z / c) ** (2 / e1)
        return f ** (-e1 / 2)

    return [_fit_width(_star_mesh(radius), _target_width(rng, hard))], False


def _extrusion(rng: np.random.Generator, hard: bool) -> tuple[list[trimesh.Trimesh], bool]:
    """A random star-shaped polygon (5-9 corners) extruded straight up."""
    n = int(rng.integers(5, 10))
    angles = np.sort(rng.uniform(0, 2 * np.pi, n))
    angles += np.linspace(0, 2 * np.pi, n, endpoint=False) - angles.mean() + np.pi  # spread them out
    angles = np.sort(np.mod(angles, 2 * np.pi))
    r = rng.uniform(0.55, 1.0, n)
    polygon = np.column_stack([r * np.cos(angles), r * np.sin(angles)])
    mesh = star_prism(polygon, float(rng.uniform(0.04, 0.2)))
    return [_fit_width(mesh, _target_width(rng, hard))], True


def _revolved(rng: np.random.Generator, hard: bool) -> tuple[list[trimesh.Trimesh], bool]:
    """A bottle, a vase or a jar: a random (r, z) profile revolved about z."""
    kind = rng.choice(("bottle", "vase", "jar"))
    r = 0.5 * _target_width(rng, hard, 0.045, 0.08)
    if kind == "bottle":
        body, total = rng.uniform(0.09, 0.18), rng.uniform(0.19, 0.28)
        neck = rng.uniform(0.25, 0.5) * r
        shoulder = body + rng.uniform(0.3, 0.7) * (total - body)
        profile = [(0, 0), (r, 0), (r, body), (neck, shoulder), (neck, total), (0, total)]
    elif kind == "vase":
        height = rng.uniform(0.1, 0.25)
        zs = np.linspace(0, height, 7)
        rs = r * rng.uniform(0.55, 1.0, 7)
        rs[int(rng.integers(7))] = r
        profile = [(0, 0), *zip(rs, zs), (0, height)]
    else:
        height = rng.uniform(0.06, 0.15)
        lid = rng.uniform(0.85, 0.97) * r
        profile = [(0, 0), (r, 0), (r, 0.8 * height), (lid, 0.82 * height), (lid, height), (0, height)]
    return [revolve_profile([(float(a), float(b)) for a, b in profile])], True


def _with_handle(rng: np.random.Generator, hard: bool) -> tuple[list[trimesh.Trimesh], bool]:
    """A mug or jug body (revolved) with a D-shaped handle on +x."""
    height = rng.uniform(0.07, 0.14)
    taper = rng.uniform(0.85, 1.1)
    r = 0.5 * _target_width(rng, hard, 0.05, 0.08) / max(1.0, taper)   # the wider end spans the target
    body = revolve_profile([(0, 0), (r, 0), (float(r * taper), float(height)), (0, float(height))])
    span = rng.uniform(0.45, 0.7) * height
    handle = d_handle(x_side=float(min(r, r * taper)), z_mid=float(rng.uniform(0.4, 0.6) * height), span=float(span),
                     reach=float(rng.uniform(0.02, 0.035)), thickness=float(rng.uniform(0.005, 0.008)))
    return [body, handle], True


def _thin(rng: np.random.Generator, hard: bool) -> tuple[list[trimesh.Trimesh], bool]:
    """A flat plate lying down, or a book-like slab standing on an edge (thin across y)."""
    thickness = rng.uniform(0.012, 0.035)
    if rng.random() < 0.5:
        mesh = trimesh.creation.box((rng.uniform(0.06, 0.18), _target_width(rng, hard, 0.04, 0.08), thickness))
    else:
        mesh = trimesh.creation.box((rng.uniform(0.08, 0.16), thickness, rng.uniform(0.06, 0.16)))
    return [mesh], False


def _short(rng: np.random.Generator, hard: bool) -> tuple[list[trimesh.Trimesh], bool]:
    """A puck, a low box or a low prism 2-5 cm tall."""
    height = float(rng.uniform(0.02, 0.05))
    width = _target_width(rng, hard, 0.03, 0.075)
    kind = rng.choice(("puck", "box", "prism"))
    if kind == "puck":
        mesh = trimesh.creation.cylinder(radius=width / 2, height=height, sections=48)
    elif kind == "box":
        mesh = trimesh.creation.box((width * rng.uniform(1.0, 1.8), width, height))
    else:
        n = int(rng.integers(3, 7))
        a = np.linspace(0, 2 * np.pi, n, endpoint=False) + rng.uniform(0, np.pi)
        mesh = _fit_width(star_prism(np.column_stack([np.cos(a), np.sin(a)]), height), width)
    return [mesh], False


def _blob(rng: np.random.Generator, hard: bool) -> tuple[list[trimesh.Trimesh], bool]:
    """An ellipsoid with smooth random lumps: r(d) = 1 + sum_k a_k exp(-|d - c_k|^2 / s_k^2), scaled."""
    k = int(rng.integers(3, 8))
    centres = rng.normal(size=(k, 3))
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    amps, widths = rng.uniform(-0.2, 0.35, k), rng.uniform(0.35, 0.8, k)
    axes = np.array([*rng.uniform(0.02, 0.045, 2), rng.uniform(0.025, 0.08)])

    def radius(d):
        bumps = np.exp(-np.sum((d[:, None, :] - centres[None]) ** 2, axis=-1) / widths ** 2) @ amps
        return (1.0 + bumps) / np.linalg.norm(d / axes, axis=1)

    return [_fit_width(_star_mesh(radius), _target_width(rng, hard))], True


BUILDERS = {"superquadric": _superquadric, "extrusion": _extrusion, "revolved": _revolved, "handle": _with_handle,
            "thin": _thin, "short": _short, "blob": _blob}
