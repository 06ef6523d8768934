"""Analytic grasp quality on the true mesh: the friction a two-contact grasp needs for force closure.

For a planned grasp (TCP pose and opening, docs/DESIGN.md TCP frame: z approach, y closing) and the
object's true mesh at its true pose, each pad is closed inward along the TCP y axis from the open
position: rays are cast from a grid of points over the pad's face (the centre ray passes through
the TCP line). The pad touches first where its ray is shortest; everything it meets within
``CONTACT_BAND_M`` of further travel is its contact patch (a rubber pad's compliance), whose
centroid and mean surface normal are the contact. Without the band a pad a hair off parallel to a
flat face would "touch" only at its far corner, and the contact line would jump to the pad's
diagonal. With the two contacts c1, c2 and their outward surface normals n1, n2, the grasp is
force-closure under
Coulomb friction mu exactly when the contact line lies inside both friction cones (Nguyen 1988):
the angle between c1->c2 and the inward normal -n1, and between c2->c1 and -n2, are both at most
atan(mu). The needed mu is tan of the larger angle; the report gives it as the smallest value of
the GraspNet-style sweep 0.2, 0.4, ..., 1.2 that closes, or ``None`` (no closure at mu <= 1.2,
one pad touching nothing, or a pad that already starts inside the object: the open hand at the
planned pose intersects the true object, so the grasp relied on pushing it).

Pure numpy (Moller-Trumbore ray/triangle intersection, vectorised over rays x triangles).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zgrasp.common.gripper import GripperSpec

MU_SWEEP = (0.2, 0.4, 0.6, 0.8, 1.0, 1.2)
PAD_GRID = 9        # rays per pad side: PAD_GRID x PAD_GRID over the pad face (odd: the centre ray is one)
CONTACT_BAND_M = 0.002   # a pad's contact patch: what it meets within this much travel after its first touch
_EPS = 1e-9
PATH_MARGIN_M = 1e-6     # a face this near a pad's path still gets its rays (far above the hit test's rounding)


def ray_mesh_first_hit(origins: np.ndarray, directions: np.ndarray, vertices: np.ndarray, faces: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Distance along each ray (unit ``directions``) to its first triangle, and that triangle's index
    (``inf`` and -1 for a miss). Hits at t <= 0 (behind the origin) are ignored."""
    if len(faces) == 0:
        return np.full(len(origins), np.inf), np.full(len(origins), -1)
    v0, v1, v2 = (vertices[faces[:, k]] for k in range(3))
    e1, e2 = v1 - v0, v2 - v0                                       # (F, 3)
    p = np.cross(directions[:, None, :], e2[None])                  # (R, F, 3)
    det = np.einsum("fk,rfk->rf", e1, p)
    ok = np.abs(det) > _EPS
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origins[:, None, :] - v0[None]
    u = np.einsum("rfk,rfk->rf", s, p) * inv
    q = np.cross(s, e1[None])
    v = np.einsum("rk,rfk->rf", directions, q) * inv
    t = np.einsum("fk,rfk->rf", e2, q) * inv
    hit = ok & (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1 + 1e-9) & (t > 1e-7)
    t = np.where(hit, t, np.inf)
    face = np.argmin(t, axis=1)
    dist = t[np.arange(len(t)), face]
    return dist, np.where(np.isfinite(dist), face, -1)


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    n = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), _EPS)


@dataclass
class Contact:
    point: np.ndarray        # world (m)
    normal: np.ndarray       # outward surface normal (unit)
    travel_m: float          # how far the pad moved from the open position to touch it


@dataclass
class ClosureResult:
    contacts: tuple[Contact, Contact] | None
    angles_rad: tuple[float, float] | None
    mu_needed: float          # inf when there is no two-contact closure at any friction
    reason: str

    @property
    def mu_class(self) -> float | None:
        """Smallest mu of the sweep with force closure, or None."""
        return next((mu for mu in MU_SWEEP if self.mu_needed <= mu + 1e-9), None)

    def to_dict(self) -> dict:
        return {"mu_needed": None if not np.isfinite(self.mu_needed) else float(self.mu_needed),
                "mu_class": self.mu_class, "reason": self.reason,
                "angles_deg": None if self.angles_rad is None else [float(np.degrees(a)) for a in self.angles_rad],
                "contacts": None if self.contacts is None else [c.point.tolist() for c in self.contacts]}


def faces_in_pad_path(vertices: np.ndarray, faces: np.ndarray, T_world_tcp: np.ndarray, side: float,
                      opening_m: float, spec: GripperSpec) -> np.ndarray:
    """Indices (ascending) of the ``faces`` a ray of the pad on ``side`` can meet anywhere along its
    way (:func:`pad_contact`): those whose bounding box in the TCP frame overlaps the pad's face
    across x and z, and reaches the pad's open position or beyond it toward the other pad (grown by
    ``PATH_MARGIN_M``). The first hit among them is the first hit among all faces: the rest miss."""
    R, o = T_world_tcp[:3, :3], T_world_tcp[:3, 3]
    corners = ((vertices - o) @ R)[faces]                          # (F, 3, 3) in the TCP frame
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    half_x, half_z = 0.5 * spec.pad_width_m + PATH_MARGIN_M, 0.5 * spec.pad_length_m + PATH_MARGIN_M
    start_y = side * 0.5 * opening_m
    across = (lo[:, 0] <= half_x) & (hi[:, 0] >= -half_x) & (lo[:, 2] <= half_z) & (hi[:, 2] >= -half_z)
    ahead = lo[:, 1] <= start_y + PATH_MARGIN_M if side > 0 else hi[:, 1] >= start_y - PATH_MARGIN_M
    return np.flatnonzero(across & ahead)


def pad_contact(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray, T_world_tcp: np.ndarray,
                side: float, opening_m: float, spec: GripperSpec, grid: int = PAD_GRID,
                band_m: float = CONTACT_BAND_M) -> Contact | str:
    """First contact of the pad on ``side`` (-1: the pad at -y, +1: at +y) closing toward the TCP."""
    R, o = T_world_tcp[:3, :3], T_world_tcp[:3, 3]
    x, y, z = R[:, 0], R[:, 1], R[:, 2]
    xs = np.linspace(-0.5 * spec.pad_width_m, 0.5 * spec.pad_width_m, grid)
    zs = np.linspace(-0.5 * spec.pad_length_m, 0.5 * spec.pad_length_m, grid)
    gx, gz = np.meshgrid(xs, zs, indexing="ij")
    origins = o + side * 0.5 * opening_m * y + gx.reshape(-1, 1) * x + gz.reshape(-1, 1) * z
    direction = -side * y
    reachable = faces_in_pad_path(vertices, faces, T_world_tcp, side, opening_m, spec)
    dist, face = ray_mesh_first_hit(origins, np.tile(direction, (len(origins), 1)), vertices, faces[reachable])
    if len(reachable):
        face = np.where(face >= 0, reachable[np.maximum(face, 0)], -1)   # back to the mesh's own face indices
    name = "+y" if side > 0 else "-y"
    hit = face >= 0
    if np.any(normals[face[hit]] @ direction > 0):             # the first face a ray meets is an exit face
        return f"the {name} pad starts inside the object"
    dist = np.where(dist <= opening_m, dist, np.inf)           # beyond the other pad: not touched
    k = int(np.argmin(dist))
    if not np.isfinite(dist[k]):
        return f"the {name} pad closes on nothing"
    patch = dist <= dist[k] + band_m
    normal = normals[face[patch]].mean(axis=0)
    norm = float(np.linalg.norm(normal))
    normal = normal / norm if norm > 1e-6 else normals[face[k]]
    point = (origins[patch] + dist[patch, None] * direction).mean(axis=0)
    return Contact(point, normal, float(dist[k]))


def contact_angles(c1: Contact, c2: Contact) -> tuple[float, float]:
    """Angles between the contact line and each inward normal (rad)."""
    d = c2.point - c1.point
    length = float(np.linalg.norm(d))
    if length < 1e-6:
        return (np.pi / 2, np.pi / 2)
    d /= length
    a1 = float(np.arccos(np.clip(d @ -c1.normal, -1.0, 1.0)))
    a2 = float(np.arccos(np.clip(-d @ -c2.normal, -1.0, 1.0)))
    return a1, a2


def required_friction(vertices_world: np.ndarray, faces: np.ndarray, T_world_tcp: np.ndarray, opening_m: float,
                      spec: GripperSpec, grid: int = PAD_GRID, band_m: float = CONTACT_BAND_M) -> ClosureResult:
    """The friction coefficient a parallel-jaw grasp needs for two-contact force closure (module doc)."""
    vertices_world = np.asarray(vertices_world, float)
    faces = np.asarray(faces, np.int64)
    T = np.asarray(T_world_tcp, float)
    normals = face_normals(vertices_world, faces)
    found = [pad_contact(vertices_world, faces, normals, T, side, opening_m, spec, grid, band_m) for side in (-1.0, 1.0)]
    problems = [f for f in found if isinstance(f, str)]
    if problems:
        return ClosureResult(None, None, np.inf, "; ".join(problems))
    c1, c2 = found
    a1, a2 = contact_angles(c1, c2)
    worst = max(a1, a2)
    mu = float(np.tan(worst)) if worst < np.pi / 2 - 1e-9 else np.inf
    return ClosureResult((c1, c2), (a1, a2), mu, f"contact angles {np.degrees(a1):.1f} / {np.degrees(a2):.1f} deg")


def grasp_quality(result, spec: GripperSpec, moment: str = "planned") -> ClosureResult | None:
    """Force closure of an episode's planned grasp on the true mesh, at the ground-truth pose of
    ``moment``: "planned", the planned TCP and the object where it was when the camera took the cloud
    the grasp was planned from (the last "look"; a first try may have knocked it over; results
    without one: the pose after the reset); "close", as executed, with the TCP where it was at the
    close. None when the episode has no grasp or no ground truth."""
    gt_all = result.ground_truth or {}
    plan = result.plan or {}
    gt = gt_all.get("look", gt_all.get("reset", {})) if moment == "planned" else gt_all.get(moment, {})
    if not plan or "T_world_object" not in gt:
        return None
    T_obj = np.asarray(gt["T_world_object"], float)
    T_tcp = np.asarray(plan["T_world_tcp"] if moment == "planned" else gt["T_world_tcp"], float)
    mesh = _mesh(result.object)
    vertices = mesh[0] @ T_obj[:3, :3].T + T_obj[:3, 3]
    return required_friction(vertices, mesh[1], T_tcp, float(plan["opening"]), spec)


_MESHES: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def _mesh(name: str) -> tuple[np.ndarray, np.ndarray]:
    if name not in _MESHES:
        from zgrasp.services.sim.objects import get_object  # trimesh: only the evaluation needs the true mesh
        m = get_object(name).visual_mesh()
        _MESHES[name] = (np.asarray(m.vertices, float), np.asarray(m.faces, np.int64))
    return _MESHES[name]
