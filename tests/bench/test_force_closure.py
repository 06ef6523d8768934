"""Force closure on analytic cases: the friction a two-contact parallel-jaw grasp needs."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from zgrasp.bench.force_closure import (
    MU_SWEEP,
    PAD_GRID,
    faces_in_pad_path,
    grasp_quality,
    ray_mesh_first_hit,
    required_friction,
)
from zgrasp.common.geometry import make_transform
from zgrasp.common.gripper import load_gripper_spec
from zgrasp.common.messages import EpisodeResult

SPEC = load_gripper_spec()


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def test_ray_hits_the_nearest_face_only_in_front():
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    origins = np.array([[-1.0, 0, 0], [-1.0, 0.2, 0], [0.0, 0, 0]])
    dirs = np.array([[1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]])
    dist, face = ray_mesh_first_hit(origins, dirs, box.vertices, box.faces)
    assert dist[0] == pytest.approx(0.95) and face[0] >= 0
    assert np.isinf(dist[1]) and face[1] == -1                    # passes beside the box
    assert dist[2] == pytest.approx(0.05)                          # from inside: the exit face


def test_the_faces_a_pad_can_meet_hold_every_face_its_rays_hit():
    """The pads' rays are cast only at the faces in their path: on a lumpy mesh, at random grasps
    (some inside it, some beside it), every face any ray hits in the whole mesh is among them, and
    most faces are not."""
    rng = np.random.default_rng(4)
    mesh = trimesh.creation.icosphere(3, 0.04)
    mesh.vertices *= 1.0 + 0.3 * rng.random((len(mesh.vertices), 1))
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    xs = np.linspace(-0.5 * SPEC.pad_width_m, 0.5 * SPEC.pad_width_m, PAD_GRID)
    zs = np.linspace(-0.5 * SPEC.pad_length_m, 0.5 * SPEC.pad_length_m, PAD_GRID)
    pad = np.array([(x, z) for x in xs for z in zs])
    hit_somewhere = 0
    for _ in range(40):
        R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        R[:, 2] = np.cross(R[:, 0], R[:, 1])              # right-handed
        T = make_transform(R, rng.normal(size=3) * 0.03)
        for side in (-1.0, 1.0):
            origins = T[:3, 3] + side * 0.04 * R[:, 1] + pad[:, :1] * R[:, 0] + pad[:, 1:] * R[:, 2]
            _, face = ray_mesh_first_hit(origins, np.tile(-side * R[:, 1], (len(origins), 1)), vertices, faces)
            in_path = faces_in_pad_path(vertices, faces, T, side, 0.08, SPEC)
            assert set(face[face >= 0].tolist()) <= set(in_path.tolist())
            assert len(in_path) < 0.5 * len(faces)
            hit_somewhere += int((face >= 0).any())
    assert hit_somewhere > 40      # most pads met the mesh


def test_box_across_its_faces_needs_no_friction():
    box = trimesh.creation.box((0.05, 0.04, 0.12))
    for yaw in (0.0, np.pi / 2):
        # closing (TCP y) along a box axis, approach from the side
        T = make_transform(rot_z(yaw), np.array([0.0, 0.0, 0.02]))
        r = required_friction(box.vertices, box.faces, T, 0.075, SPEC)
        assert r.mu_needed == pytest.approx(0.0, abs=1e-6), r.reason
        assert r.mu_class == MU_SWEEP[0] == 0.2
        a, b = r.contacts
        assert abs(abs((b.point - a.point) @ T[:3, 1]) - (0.04 if yaw == 0 else 0.05)) < 1e-9


def test_sphere_off_centre_needs_more_friction_the_further_off():
    r_s = 0.03
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=r_s)
    centred = required_friction(sphere.vertices, sphere.faces, np.eye(4), 0.08, SPEC)
    assert centred.mu_class == 0.2
    found = []
    for offset in (0.0244, 0.0311):   # mu = 0.5 and 0.9 on the true sphere
        # TCP moved along its x (across the pad width, 11 mm half width): the pads' nearest edge is
        # offset - 11 mm from the sphere's centre line, so the contact normal tilts by asin(d / r)
        T = make_transform(np.eye(3), np.array([offset, 0.0, 0.0]))
        d = offset - SPEC.pad_width_m / 2
        expected = np.tan(np.arcsin(d / r_s))
        point_contact = required_friction(sphere.vertices, sphere.faces, T, 0.08, SPEC, band_m=0.0)
        assert point_contact.mu_needed == pytest.approx(expected, rel=0.04), point_contact.reason
        r = required_friction(sphere.vertices, sphere.faces, T, 0.08, SPEC)     # with the pad's contact patch
        assert expected <= r.mu_needed <= 1.15 * expected
        found.append(r.mu_class)
    assert found == [0.6, 1.0]
    far = make_transform(np.eye(3), np.array([0.05, 0.0, 0.0]))
    miss = required_friction(sphere.vertices, sphere.faces, far, 0.08, SPEC)
    assert miss.mu_class is None and "nothing" in miss.reason


def test_a_pad_a_hair_off_parallel_still_grips_flat():
    """Flat pads 0.6 deg off a box's faces: the contact patch keeps the grasp antipodal (a first-touch
    point contact would jump to the pads' far corners and need mu ~0.6)."""
    box = trimesh.creation.box((0.066, 0.19, 0.28))
    tilt = make_transform(trimesh.transformations.rotation_matrix(0.01, [1, 0, 0])[:3, :3], np.zeros(3))
    T = make_transform(rot_z(np.pi / 2), np.zeros(3)) @ tilt
    assert required_friction(box.vertices, box.faces, T, 0.077, SPEC).mu_class == 0.2
    assert required_friction(box.vertices, box.faces, T, 0.077, SPEC, band_m=0.0).mu_needed > 0.5


def test_a_tilted_grasp_on_a_box_is_not_antipodal():
    box = trimesh.creation.box((0.04, 0.04, 0.12))
    T = make_transform(rot_z(0.35), np.zeros(3))
    r = required_friction(box.vertices, box.faces, T, 0.08, SPEC)
    assert r.mu_needed > 0.2 and r.contacts is not None


def test_a_pad_inside_the_object_has_no_closure():
    box = trimesh.creation.box((0.05, 0.10, 0.12))
    r = required_friction(box.vertices, box.faces, np.eye(4), 0.06, SPEC)    # opening < 100 mm width
    assert r.mu_class is None and "inside" in r.reason


def test_a_planned_grasp_is_judged_where_its_cloud_saw_the_object():
    """The library box (50 x 70 x 120 mm) knocked 0.2 m along x between the reset and the last look:
    a grasp planned on the last cloud closes across it there; judged at the reset pose it would
    close on nothing. Results without a look pose (recorded before) fall back to the reset's."""
    reset, look = make_transform(np.eye(3), np.array([0.4, 0.0, 0.75])), make_transform(np.eye(3), np.array([0.6, 0.0, 0.75]))
    tcp = make_transform(rot_z(np.pi / 2), look[:3, 3] + [0, 0, 0.06])     # closing along x, across the 50 mm
    plan = {"T_world_tcp": tcp.tolist(), "opening": 0.075}
    truth = {"reset": {"T_world_object": reset.tolist()}, "look": {"T_world_object": look.tolist()}}
    r = EpisodeResult(episode_id="e", object="box", seed=0, planner="multi_approach", success=True, plan=plan,
                      ground_truth=truth)
    planned = grasp_quality(r, SPEC, "planned")
    assert planned.contacts is not None and planned.mu_needed == pytest.approx(0.0, abs=1e-6), planned.reason
    before = r.model_copy(update={"ground_truth": {"reset": truth["reset"]}})
    assert grasp_quality(before, SPEC, "planned").contacts is None
