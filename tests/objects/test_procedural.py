"""The procedural family: >= 200 distinct seeded shapes, a stable disjoint split by seed, every shape
watertight and sized for the 85 mm gripper, and the sim resolves each by its name alone."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from zgrasp.services.sim import procedural as P
from zgrasp.services.sim.objects import get_object
from zgrasp.services.sim.params import SimParams

COUNT = 200
GRIPPER_OPENING_M = 0.085


def _narrowest_width(xy: np.ndarray) -> float:
    """Least extent over 1-degree directions: the test's own caliper, not the generator's."""
    a = np.radians(np.arange(180))
    proj = xy @ np.stack([np.cos(a), np.sin(a)])
    return float(np.min(np.ptp(proj, axis=0)))


@pytest.fixture(scope="module")
def family():
    names = P.procedural_names("train", COUNT) + P.procedural_names("heldout", COUNT)
    return {n: get_object(n, SimParams()) for n in names}


def test_at_least_200_distinct_names_and_shapes_per_split(family):
    assert len(family) == 2 * COUNT
    for split in P.SPLITS:
        shapes = {round(float(s.visual_mesh().volume), 12) for n, s in family.items() if f"-{split}-" in n}
        assert len(shapes) >= COUNT * 0.99, f"{split}: only {len(shapes)} distinct volumes"


def test_split_is_by_crc32_of_the_seed_disjoint_and_stable():
    train = [P.split_seed("train", i) for i in range(COUNT)]
    heldout = [P.split_seed("heldout", i) for i in range(COUNT)]
    assert not set(train) & set(heldout)
    assert all(zlib.crc32(str(s).encode()) % 5 == 0 for s in heldout)
    assert all(zlib.crc32(str(s).encode()) % 5 != 0 for s in train)
    # together they are exactly the first seeds, in order: nothing skipped, nothing reordered
    assert sorted(train + heldout)[: COUNT] == list(range(COUNT))
    assert [P.split_seed("heldout", i) for i in range(1000)][:COUNT] == heldout   # asking for more changes nothing


def test_every_shape_is_watertight_on_the_table_and_graspable_across_some_direction(family):
    for name, spec in family.items():
        for part in spec.parts:
            assert part.mesh.is_watertight and part.mesh.volume > 0, name
        mesh = spec.visual_mesh()
        lo, hi = mesh.bounds
        assert abs(lo[2]) < 1e-9, f"{name}: base at z = {lo[2]}"
        assert np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-9), f"{name}: footprint not centred"
        assert 0.01 <= hi[2] <= 0.30 and mesh.extents.max() <= 0.30, f"{name}: extents {mesh.extents}"
        assert _narrowest_width(mesh.vertices[:, :2]) < GRIPPER_OPENING_M, name
        assert spec.mass_kg == pytest.approx(sum(p.mesh.volume for p in spec.parts) * SimParams().object_density_kg_m3)


def test_every_category_appears_in_both_splits_and_some_shapes_are_deliberately_hard(family):
    for split in P.SPLITS:
        cats = {s.category for n, s in family.items() if f"-{split}-" in n}
        assert cats == set(P.CATEGORIES), split
    near_limit = [n for n, s in family.items() if _narrowest_width(s.visual_mesh().vertices[:, :2]) > 0.077]
    assert len(near_limit) >= 0.05 * len(family)


def test_same_seed_same_shape():
    for seed in (0, 7, 123, 4096):
        (c1, parts1, _), (c2, parts2, _) = P.generate(seed), P.generate(seed)
        assert c1 == c2
        for a, b in zip(parts1, parts2, strict=True):
            assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)


@pytest.mark.parametrize("bad", ["proc-test-0001", "proc-train-12", "proc-heldout-x001", "proc-train-0001/../x"])
def test_names_outside_the_pattern_are_unknown_objects(bad):
    with pytest.raises(KeyError, match="unknown object"):
        get_object(bad, SimParams())
