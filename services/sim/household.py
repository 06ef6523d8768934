"""A second seeded family, household-like shapes (``house-train-0042``, ``house-heldout-0007``), built
by other rules than the procedural family's, so that a planner tuned on that family meets shapes it
was not tuned on: open cups (hollow, thin walls), cones and frustums, cylinders, capsules and
dumbbells lying on their side, upright prisms of three to six sides, small boxes and pucks narrower
than a pad, side profiles lying down (a toy car, an L or a T), rings lying flat and bent bars (a
banana). Names, the split by seed and the object specs are :mod:`zgrasp.services.sim.procedural`'s;
every shape is watertight, rests on z = 0 and is spannable by the 85 mm gripper across some
horizontal direction. Pure trimesh/numpy.
"""

from __future__ import annotations

import numpy as np
import trimesh

from zgrasp.services.sim.objects import revolve_profile
from zgrasp.services.sim.procedural import min_width_m, star_prism

CATEGORIES = ("open_cup", "cone", "lying", "polyprism", "small", "profile", "ring", "bent")
MAX_SPAN_M = 0.08              # the widest a shape is across its narrowest horizontal direction here


def _lying(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """``mesh`` turned so its z axis lies along y (on its side)."""
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1.0, 0.0, 0.0]))
    return mesh


def _prism(polygon_xy: np.ndarray, depth: float, kernel_xy: np.ndarray | None = None) -> trimesh.Trimesh:
    """The procedural family's prism of ``polygon_xy``, star-shaped about ``kernel_xy`` (default:
    its vertices' mean), extruded ``depth`` (m)."""
    return star_prism(polygon_xy - (polygon_xy.mean(axis=0) if kernel_xy is None else kernel_xy), depth)


def _open_cup(rng: np.random.Generator) -> tuple[list[trimesh.Trimesh], bool]:
    """A hollow cup or glass, open at the top: walls 2.5-5 mm, a little taper either way."""
    r_base, height = rng.uniform(0.022, 0.036), rng.uniform(0.06, 0.11)
    r_top = min(0.5 * MAX_SPAN_M, r_base * rng.uniform(0.9, 1.25))
    wall, floor = rng.uniform(0.0025, 0.005), rng.uniform(0.003, 0.008)
    profile = [(0, 0), (r_base, 0), (r_top, height), (r_top - wall, height), (r_base - wall, floor), (0, floor)]
    return [revolve_profile(profile)], True


def _cone(rng: np.random.Generator) -> tuple[list[trimesh.Trimesh], bool]:
    """A cone, a frustum, or a frustum standing on its narrow end."""
    r_wide, height = rng.uniform(0.02, 0.5 * MAX_SPAN_M), rng.uniform(0.05, 0.11)
    r_narrow = r_wide * rng.choice([0.0, rng.uniform(0.2, 0.7)])
    low, high = (r_wide, r_narrow) if rng.random() < 0.6 else (max(r_narrow, 0.008), r_wide)
    profile = [(0, 0), (low, 0), (high, height), (0, height)] if high > 0 else [(0, 0), (low, 0), (0, height)]
    return [revolve_profile(profile)], False


def _lying_solid(rng: np.random.Generator) -> tuple[list[trimesh.Trimesh], bool]:
    """A cylinder, a capsule or a dumbbell on its side: 10-66 mm across, 6-16 cm long."""
    radius, length = rng.uniform(0.005, 0.033), rng.uniform(0.06, 0.16)
    kind = rng.choice(("cylinder", "capsule", "dumbbell"))
    if kind == "cylinder":
        mesh = trimesh.creation.cylinder(radius=radius, height=length, sections=48)
    elif kind == "capsule":
        mesh = trimesh.creation.capsule(height=max(length - 2 * radius, 0.01), radius=radius, count=[24, 24])
    else:
        bar, end = radius * rng.uniform(0.35, 0.6), length * rng.uniform(0.15, 0.3)
        mesh = revolve_profile([(0, 0), (radius, 0), (radius, end), (bar, end), (bar, length - end),
                                (radius, length - end), (radius, length), (0, length)])
    return [_lying(mesh)], kind == "dumbbell"


def _polyprism(rng: np.random.Generator) -> tuple[list[trimesh.Trimesh], bool]:
    """An upright prism of 3-6 sides, its corners jittered off the regular polygon."""
    n = int(rng.integers(3, 7))
    a = np.linspace(0, 2 * np.pi, n, endpoint=False) + rng.uniform(-0.25, 0.25, n) * (2 * np.pi / n)
    r = rng.uniform(0.85, 1.15, n)
    polygon = np.column_stack([r * np.cos(a), r * np.sin(a)])
    polygon *= rng.uniform(0.03, MAX_SPAN_M) / min_width_m(polygon)
    return [_prism(polygon, rng.uniform(0.04, 0.12))], False


def _small(rng: np.random.Generator) -> tuple[list[trimesh.Trimesh], bool]:
    """A box or a puck 12-30 mm across, narrower than a pad is wide."""
    size = rng.uniform(0.012, 0.03, 3)
    if rng.random() < 0.5:
        return [trimesh.creation.box(tuple(size))], False
    return [trimesh.creation.cylinder(radius=0.5 * size[0], height=size[2], sections=32)], False


def _profile(rng: np.random.Generator) -> tuple[list[trimesh.Trimesh], bool]:
    """A side profile extruded 25-70 mm and lying on it: a toy car, an L or a T standing up."""
    length, height = rng.uniform(0.06, 0.12), rng.uniform(0.03, 0.07)
    kind = rng.choice(("car", "ell", "tee"))
    t = rng.uniform(0.25, 0.45) * height
    kernel = None                                  # a point the whole outline is seen from (its fan's centre)
    if kind == "car":
        outline = [(0, 0), (length, 0), (length, 0.45 * height), (0.8 * length, 0.55 * height),
                   (0.65 * length, height), (0.3 * length, height), (0.2 * length, 0.55 * height), (0, 0.45 * height)]
    elif kind == "ell":
        outline = [(0, 0), (length, 0), (length, t), (t, t), (t, height), (0, height)]
        kernel = np.array([0.5 * t, 0.5 * t])          # in both bars
    else:
        outline = [(0, 0), (length, 0), (length, t), (0.5 * (length + t), t), (0.5 * (length + t), height),
                   (0.5 * (length - t), height), (0.5 * (length - t), t), (0, t)]
        kernel = np.array([0.5 * length, 0.9 * t])      # in the bar, under the stem
    mesh = _prism(np.array(outline, float), rng.uniform(0.025, 0.07), kernel)
    return [_lying(mesh)], kind != "car"


def _ring(rng: np.random.Generator) -> tuple[list[trimesh.Trimesh], bool]:
    """A ring lying flat (a donut, a roll of tape): outer diameter at most the span."""
    minor = rng.uniform(0.006, 0.014)
    major = rng.uniform(minor + 0.008, 0.5 * MAX_SPAN_M - minor)
    return [trimesh.creation.torus(major_radius=major, minor_radius=minor, major_sections=48, minor_sections=16)], True


def _bent(rng: np.random.Generator) -> tuple[list[trimesh.Trimesh], bool]:
    """A capsule bent onto an arc and lying flat (a banana): 20-40 mm thick, 10-18 cm long."""
    radius, length, bend = rng.uniform(0.01, 0.02), rng.uniform(0.1, 0.18), rng.uniform(0.08, 0.2)
    mesh = trimesh.creation.capsule(height=length - 2 * radius, radius=radius, count=[24, 24])
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0.0, 1.0, 0.0]))
    x, y, z = mesh.vertices.T
    angle = x / bend
    mesh.vertices = np.column_stack([(bend + y) * np.sin(angle), (bend + y) * np.cos(angle) - bend, z])
    return [mesh], True


BUILDERS = {"open_cup": _open_cup, "cone": _cone, "lying": _lying_solid, "polyprism": _polyprism, "small": _small,
            "profile": _profile, "ring": _ring, "bent": _bent}
