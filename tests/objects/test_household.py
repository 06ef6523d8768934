"""The household family (``house-<split>-NNNN``): the procedural family's names and split by seed,
its own shapes (every category in both splits, watertight, resting on the table, spannable by the
85 mm gripper), prisms whose caps do not fold, and the bench resolving ``household:<split>:N``."""

from __future__ import annotations

import numpy as np
import pytest

from zgrasp.bench.episodes import resolve_objects
from zgrasp.services.sim import household as H
from zgrasp.services.sim import procedural as P
from zgrasp.services.sim.objects import get_object
from zgrasp.services.sim.params import SimParams

from .test_procedural import GRIPPER_OPENING_M, _narrowest_width

COUNT = 120


@pytest.fixture(scope="module")
def family():
    names = P.procedural_names("train", COUNT, family="house") + P.procedural_names("heldout", COUNT, family="house")
    return {n: get_object(n, SimParams()) for n in names}


def test_every_category_in_both_splits_and_the_shapes_distinct(family):
    for split in P.SPLITS:
        specs = [s for n, s in family.items() if f"-{split}-" in n]
        assert {s.category for s in specs} == set(H.CATEGORIES), split
        assert len({round(float(s.visual_mesh().volume), 12) for s in specs}) >= 0.99 * COUNT
        assert all(s.description.startswith("household ") for s in specs)


def test_every_shape_is_watertight_on_the_table_and_spannable(family):
    for name, spec in family.items():
        assert all(p.mesh.is_watertight and p.mesh.volume > 0 for p in spec.parts), name
        mesh = spec.visual_mesh()
        lo, hi = mesh.bounds
        assert abs(lo[2]) < 1e-9 and np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-9), name
        assert 0.009 <= hi[2] <= 0.30, f"{name}: {mesh.extents}"
        assert _narrowest_width(mesh.vertices[:, :2]) < GRIPPER_OPENING_M, name


def test_a_prisms_caps_face_out(family):
    """A prism is a fan from one point of its outline; from a point that does not see the whole
    outline (an L's vertex mean) some cap triangles fold back over it, and a ray's inside test on
    the true mesh goes wrong. Every face lying in a box side faces out of the box."""
    for name, spec in family.items():
        mesh = spec.visual_mesh()
        normals, centres = mesh.face_normals, mesh.triangles_center
        for k in range(3):
            for end, sign in ((mesh.bounds[0, k], -1.0), (mesh.bounds[1, k], 1.0)):
                cap = (np.abs(centres[:, k] - end) < 1e-9) & (np.abs(normals[:, k]) > 0.99)
                assert np.all(np.sign(normals[cap, k]) == sign), (name, spec.category, k)


def test_the_families_share_seeds_not_shapes():
    assert P.split_seed("train", 5) == P.split_seed("train", 5)
    house, proc = get_object("house-train-0005", SimParams()), get_object("proc-train-0005", SimParams())
    assert house.category in H.CATEGORIES and proc.category in P.CATEGORIES
    assert house.visual_mesh().volume != pytest.approx(proc.visual_mesh().volume)


def test_the_bench_resolves_household_splits():
    assert resolve_objects("household:heldout:3:2", []) == ["house-heldout-0002", "house-heldout-0003",
                                                             "house-heldout-0004"]
    with pytest.raises(ValueError, match="household"):
        resolve_objects("household:test:3", [])
    with pytest.raises(ValueError, match="unknown procedural family"):
        P.procedural_names("train", 1, family="toys")
