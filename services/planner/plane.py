"""Seeded, vectorised RANSAC plane fitting with early stopping (steps A and H of the paper).

A plane is ``(normal, offset)`` with ``normal . p + offset = 0`` and a unit normal; the signed
distance of a point is ``normal . p + offset`` (m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zgrasp.services.planner.arrays import column_mean


@dataclass(frozen=True)
class Plane:
    """A plane n . p + offset = 0 (unit normal, offset in m) and the inlier count that chose it."""

    normal: np.ndarray
    offset: float
    inliers: int

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m) of ``(N, 3)`` points; positive on the normal's side."""
        return points @ self.normal.astype(points.dtype) + points.dtype.type(self.offset)


@dataclass(frozen=True)
class RansacSettings:
    """How hard RANSAC tries: threshold (m), hypothesis budget and batch, early-stop confidence, seed."""

    threshold_m: float
    max_iterations: int
    batch: int
    confidence: float
    seed: int


def iterations_needed(inlier_ratio: float, confidence: float, sample_size: int = 3) -> float:
    """RANSAC's standard bound: hypotheses for ``confidence`` of one all-inlier sample."""
    p_good = inlier_ratio ** sample_size
    if p_good <= 0.0:
        return np.inf
    if p_good >= 1.0:
        return 1.0
    return np.log(1.0 - confidence) / np.log(1.0 - p_good)


def _hypotheses(points: np.ndarray, rng: np.random.Generator, batch: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``batch`` planes through random point triples: unit normals (B, 3), offsets (B,), usable mask."""
    idx = rng.integers(0, len(points), size=(batch, 3))
    a, b, c = points[idx[:, 0]], points[idx[:, 1]], points[idx[:, 2]]
    normals = np.cross(b - a, c - a).astype(np.float64)
    norms = np.linalg.norm(normals, axis=1)
    usable = norms > 1e-12
    normals[usable] /= norms[usable, None]
    offsets = -np.einsum("ij,ij->i", normals, a)
    return normals, offsets, usable


def _orient(normals: np.ndarray, offsets: np.ndarray, prior: np.ndarray) -> None:
    """Flip planes in place so each normal points along ``prior``."""
    flip = normals @ prior < 0
    normals[flip] *= -1.0
    offsets[flip] *= -1.0


def ransac_plane(
    points: np.ndarray,
    settings: RansacSettings,
    normal_prior: np.ndarray | None = None,
    min_prior_cos: float = -1.0,
    max_prior_cos: float = 1.0,
    positive_side_point: np.ndarray | None = None,
) -> Plane | None:
    """Best plane of ``(N, 3)`` points by inlier count, or None when no hypothesis is admissible.

    Hypotheses are scored in vectorised batches and sampling stops once
    :func:`iterations_needed` says the best so far is found with ``settings.confidence``.
    With ``normal_prior`` the normal is oriented along it and must satisfy
    ``min_prior_cos <= n . prior <= max_prior_cos``; with ``positive_side_point`` that point must
    lie on the normal's side (e.g. the sensor above the table).
    """
    if len(points) < 3:
        return None
    rng = np.random.default_rng(settings.seed)
    best_count, best = 0, None
    needed, done = float(settings.max_iterations), 0
    while done < min(needed, settings.max_iterations):
        normals, offsets, usable = _hypotheses(points, rng, settings.batch)
        done += settings.batch
        if normal_prior is not None:
            _orient(normals, offsets, normal_prior)
            cos = normals @ normal_prior
            usable &= (cos >= min_prior_cos) & (cos <= max_prior_cos)
        if positive_side_point is not None:
            usable &= normals @ positive_side_point + offsets > 0
        if not usable.any():
            continue
        dist = np.abs(points @ normals[usable].T.astype(points.dtype) + offsets[usable].astype(points.dtype))
        counts = np.count_nonzero(dist < settings.threshold_m, axis=0)
        k = int(np.argmax(counts))
        if counts[k] > best_count:
            best_count = int(counts[k])
            best = (normals[usable][k], float(offsets[usable][k]))
            needed = iterations_needed(best_count / len(points), settings.confidence)
    if best is None:
        return None
    return refine_plane(points, Plane(best[0], best[1], best_count), settings.threshold_m)


def refine_plane(points: np.ndarray, plane: Plane, threshold_m: float) -> Plane:
    """Least-squares (SVD) refit of ``plane`` on its inliers, keeping the normal's orientation."""
    inliers = np.abs(plane.signed_distance(points)) < threshold_m
    sel = points[inliers].astype(np.float64)
    if len(sel) < 3:
        return plane
    centre = column_mean(sel)
    normal = np.linalg.svd(sel - centre, full_matrices=False)[2][2]
    if normal @ plane.normal < 0:
        normal = -normal
    refined = Plane(normal, float(-normal @ centre), 0)
    count = int(np.count_nonzero(np.abs(refined.signed_distance(points)) < threshold_m))
    return Plane(normal, refined.offset, count)
