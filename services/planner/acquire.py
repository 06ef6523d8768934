"""Step A of the paper: acquire the point cloud of the target object from one raw sensor cloud.

Distance filter, RANSAC table removal, voxel down sampling and Euclidean clustering, keeping the
cluster nearest the image centre. Everything runs in the sensor optical frame (z forward, x right,
y down) so that grids do not depend on where the world frame is; only the table's "up" prior comes
from ``T_world_sensor``.

For speed the table plane is found on an evenly strided subsample and then classifies every point
with one matrix-vector product, so only the points above the table are compacted and voxelised
(the paper down samples first; the result is the same object cloud at a fraction of the cost).

Off the paper (the default planner only): the clusters stacked on or under the chosen one, which
the clustering cut from it at a depth jump, merged back into it (:func:`with_stacked_clusters_merged`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from zgrasp.services.planner.arrays import column_max, column_min, finite_rows
from zgrasp.services.planner.hidden_back import footprint_hull, table_plane_axes, within_hull
from zgrasp.services.planner.params import PlannerParams
from zgrasp.services.planner.plane import Plane, RansacSettings, ransac_plane

# the 13 "forward" neighbours of a grid cell: with their mirror images, all 26
_FORWARD_NEIGHBOURS = np.array(
    [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1) if (dx, dy, dz) > (0, 0, 0)]
)


@dataclass
class Acquisition:
    """Result of step A, in the sensor frame; ``object_label`` picks the object's voxels."""

    table_sensor: Plane | None          # table plane in the sensor frame (normal points up)
    scene_voxels: np.ndarray            # (M, 3) float64 voxel centroids above the table
    voxel_counts: np.ndarray            # (M,) raw points per voxel
    cluster_labels: np.ndarray          # (M,) cluster id per voxel
    object_label: int                   # the chosen cluster, -1 when none
    valid_points: int                   # raw points that passed the finite and distance filters
    above_index: np.ndarray             # (P,) flat indices of the raw points above the table
    voxel_of_point: np.ndarray          # (P,) voxel of each of those raw points

    @property
    def object_voxels(self) -> np.ndarray:
        """(K, 3) sensor-frame voxels of the target object."""
        return self.scene_voxels[self.cluster_labels == self.object_label]

    @property
    def object_point_index(self) -> np.ndarray:
        """Flat indices into the raw cloud of the object's raw points (for the contour, step D)."""
        return self.above_index[self.cluster_labels[self.voxel_of_point] == self.object_label]

    def large_clusters(self, min_points: int) -> np.ndarray:
        """(K,) per cluster id: whether it has at least ``min_points`` voxels."""
        sizes = np.bincount(self.cluster_labels) if len(self.cluster_labels) else np.zeros(0, int)
        return sizes >= min_points

    def obstacle_voxels(self, min_points: int) -> np.ndarray:
        """Voxels of every cluster with at least ``min_points`` voxels (object included)."""
        return self.scene_voxels[self.large_clusters(min_points)[self.cluster_labels]]

    def standing_voxels(self, min_points: int, max_gap_m: float) -> np.ndarray:
        """Voxels of the object and of every other cluster of at least ``min_points`` voxels whose
        lowest voxel is within ``max_gap_m`` (m) of the table: what stands on it. A cluster that
        floats above the table is the robot's own arm seen by its camera (or a hand over the scene)."""
        labels = self.cluster_labels
        if not len(labels) or self.table_sensor is None:
            return self.scene_voxels[:0]
        large = self.large_clusters(min_points)
        low = self.table_sensor.signed_distance(self.scene_voxels) <= max_gap_m
        standing = large & (np.bincount(labels[low], minlength=len(large)) > 0)
        if self.object_label >= 0:
            standing[self.object_label] = True
        return self.scene_voxels[standing[labels]]


def depth_range_mask(depth: np.ndarray, min_m: float, max_m: float) -> np.ndarray:
    """Paper's distance filter: depth (optical z, m) within [min_m, max_m]; NaN is never kept."""
    return (depth >= min_m) & (depth <= max_m)


def depth_noise_sigma(depth: np.ndarray, sigma_at_1m: float) -> np.ndarray:
    """Kinect-class axial noise model: sigma(z) = sigma_at_1m * z^2 (m)."""
    return sigma_at_1m * depth * depth


def up_in_sensor(T_world_sensor: np.ndarray) -> np.ndarray:
    """World +z (up) expressed in the sensor frame."""
    return np.asarray(T_world_sensor, float)[2, :3].copy()


def ransac_settings(params: PlannerParams, threshold_m: float) -> RansacSettings:
    """The RANSAC budget of ``params`` with the given inlier threshold (m)."""
    return RansacSettings(threshold_m, params.ransac_max_iterations, params.ransac_batch,
                          params.ransac_confidence, params.ransac_seed)


def strided_sample(index: np.ndarray, count: int) -> np.ndarray:
    """About ``count`` entries of ``index`` at an even stride (deterministic, covers the image)."""
    step = max(1, len(index) // count)
    return index[::step]


def find_table(points: np.ndarray, valid_index: np.ndarray, up: np.ndarray, params: PlannerParams) -> Plane | None:
    """Step A: the table as the best-supported near-horizontal plane with the sensor above it.

    RANSAC (seeded, early stop) scores hypotheses on a strided subsample of the valid points;
    the plane's normal is within ``table_max_tilt_rad`` of world up. None when too few points fit.
    """
    sample = points[strided_sample(valid_index, params.ransac_sample_points)]
    plane = ransac_plane(
        sample, ransac_settings(params, params.table_inlier_threshold_m),
        normal_prior=up, min_prior_cos=float(np.cos(params.table_max_tilt_rad)),
        positive_side_point=np.zeros(3),
    )
    if plane is None or plane.inliers < params.table_min_fraction * len(sample):
        return None
    return plane


def above_table(points: np.ndarray, valid: np.ndarray, table: Plane, params: PlannerParams
                ) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices and coordinates of the points above the table by more than the margin
    (the larger of ``object_min_height_m`` and 3 sigma(z) of depth noise) and below the ceiling."""
    with np.errstate(invalid="ignore"):    # an inf return (no return, as some drivers send it) gives NaN; not valid
        height = table.signed_distance(points)
    candidate = valid & (height > params.object_min_height_m) & (height < params.object_max_height_m)
    index = np.flatnonzero(candidate)
    above = points[index]
    margin = np.maximum(params.object_min_height_m, 3.0 * depth_noise_sigma(above[:, 2], params.depth_noise_at_1m_m))
    keep = (height[index] > margin) & finite_rows(above)
    return index[keep], above[keep]


def grid_keys(points: np.ndarray, cell_m: float, pad: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """One int64 key per point for its cubic cell of edge ``cell_m`` (m), and the grid's shape;
    ``pad`` spare cells on every side, so that neighbour offsets never wrap."""
    q = ((points - column_min(points)) * (1.0 / cell_m)).astype(np.int64) + pad  # floor: all >= 0
    dims = column_max(q) + 1 + pad
    return (q[:, 0] * dims[1] + q[:, 1]) * dims[2] + q[:, 2], dims


@dataclass(frozen=True)
class Voxels:
    """Paper's down sampled cloud: centroids (M, 3), raw points per voxel, voxel of each raw point,
    and occupied neighbours of each voxel among its 26."""

    centroids: np.ndarray
    counts: np.ndarray
    of_point: np.ndarray
    neighbours: np.ndarray


def voxel_downsample(points: np.ndarray, voxel_m: float) -> Voxels:
    """Paper's down sampling: one centroid per occupied voxel of edge ``voxel_m`` (input's frame)."""
    if len(points) == 0:
        none = np.zeros(0, np.int64)
        return Voxels(np.zeros((0, 3)), none, none, none)
    keys, dims = grid_keys(points, voxel_m, pad=1)
    cells, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    sums = np.stack([np.bincount(inverse, weights=points[:, k], minlength=len(counts)) for k in range(3)], axis=1)
    return Voxels(sums / counts[:, None], counts, inverse, grid_neighbours(cells, dims)[0])


def grid_neighbours(cells: np.ndarray, dims: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For sorted unique keys ``cells`` of a grid of shape ``dims`` (padded by one cell): occupied
    neighbours of each cell among its 26, and the (cell, neighbour) index pairs, each pair once."""
    strides = np.array([dims[1] * dims[2], dims[2], 1])
    rows, cols = [], []
    for offset in _FORWARD_NEIGHBOURS @ strides:
        target = cells + offset
        pos = np.minimum(np.searchsorted(cells, target), len(cells) - 1)
        hit = np.flatnonzero(cells[pos] == target)
        rows.append(hit)
        cols.append(pos[hit])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    return np.bincount(rows, minlength=len(cells)) + np.bincount(cols, minlength=len(cells)), rows, cols


def euclidean_clusters(points: np.ndarray, gap_m: float) -> np.ndarray:
    """Connected components of the occupied ``gap_m`` grid (26-neighbourhood): a label per point.

    Two points nearer than ``gap_m`` always share a label; points whose cells are two apart never
    link directly.
    """
    if len(points) == 0:
        return np.zeros(0, np.int64)
    keys, dims = grid_keys(points, gap_m, pad=1)
    cells, inverse = np.unique(keys, return_inverse=True)
    _, rows, cols = grid_neighbours(cells, dims)
    every = np.arange(len(cells))
    graph = coo_matrix((np.ones(len(cells) + len(rows), np.int8),
                        (np.concatenate([every, rows]), np.concatenate([every, cols]))), shape=(len(cells), len(cells)))
    _, cell_labels = connected_components(graph, directed=False)
    return cell_labels[inverse]


def central_cluster(points: np.ndarray, labels: np.ndarray, min_points: int) -> int:
    """The cluster (>= ``min_points``) whose centroid is nearest the optical axis, by angle; -1 if none."""
    if len(labels) == 0:
        return -1
    sizes = np.bincount(labels)
    centroids = np.stack([np.bincount(labels, weights=points[:, k]) for k in range(3)], axis=1)
    centroids /= np.maximum(sizes, 1)[:, None]
    angle = np.arctan2(np.hypot(centroids[:, 0], centroids[:, 1]), centroids[:, 2])
    angle[sizes < min_points] = np.inf
    best = int(np.argmin(angle))
    return best if np.isfinite(angle[best]) else -1


def drop_stray_voxels(voxels: Voxels, raw_index: np.ndarray, min_neighbours: int) -> tuple[Voxels, np.ndarray]:
    """The voxels with at least ``min_neighbours`` occupied neighbours (the others hold stray points
    and flying pixels), and the flat indices of the raw points they hold."""
    kept = voxels.neighbours >= min_neighbours
    raw_kept = kept[voxels.of_point]
    renumber = np.cumsum(kept) - 1
    return (Voxels(voxels.centroids[kept], voxels.counts[kept], renumber[voxels.of_point[raw_kept]],
                   voxels.neighbours[kept]), raw_index[raw_kept])


def acquire(points: np.ndarray, T_world_sensor: np.ndarray, params: PlannerParams) -> Acquisition:
    """Step A on a raw cloud ``(H, W, 3)`` or ``(N, 3)`` in the sensor frame (m, NaN = no return):
    distance filter, table removal, down sampling, stray-point removal, clustering."""
    flat = points.reshape(-1, 3)
    depth = np.ascontiguousarray(flat[:, 2])   # compared twice: a strided column costs six times more
    valid = depth_range_mask(depth, params.sensor_min_range_m, params.sensor_max_range_m)
    valid_index = np.flatnonzero(valid)
    table = find_table(flat, valid_index, up_in_sensor(T_world_sensor), params) if len(valid_index) >= 3 else None
    if table is None:
        none = np.zeros(0, np.int64)
        return Acquisition(None, np.zeros((0, 3)), none, none, -1, len(valid_index), none, none)
    index, above = above_table(flat, valid, table, params)
    voxels, index = drop_stray_voxels(voxel_downsample(above, params.voxel_size_m), index, params.voxel_min_neighbours)
    labels = euclidean_clusters(voxels.centroids, params.cluster_gap_m)
    label = central_cluster(voxels.centroids, labels, params.cluster_min_points)
    return Acquisition(table, voxels.centroids, voxels.counts, labels, label, len(valid_index), index, voxels.of_point)


def stacked_clusters(voxels: np.ndarray, labels: np.ndarray, label: int, up: np.ndarray, min_points: int,
                     margin_m: float, min_share: float) -> list[int]:
    """The clusters of at least ``min_points`` voxels stacked on or under cluster ``label``: seen
    from above (along the table normal ``up``), at least ``min_share`` of the voxels of the one with
    the smaller footprint lie within ``margin_m`` (m) of the other's footprint (convex hulls).

    Two solids resting side by side on a table have disjoint footprints; one whose footprint lies
    on another's is part of it or rests on it. Seen from high above, a bottle's neck top is a depth
    jump away from its shoulder, and a wide top away from its base: Euclidean clustering (step A)
    cuts one object into such stacked pieces."""
    sizes = np.bincount(labels)
    if label >= len(sizes) or sizes[label] < min_points:
        return []
    axes = table_plane_axes(up)
    prints = {int(k): voxels[labels == k] @ axes for k in np.flatnonzero(sizes >= min_points)}
    hulls = {k: footprint_hull(xy) for k, xy in prints.items()}
    stacked = []
    for k in prints:
        if k == label:
            continue
        pair = [(hulls[j].volume if hulls[j] is not None else 0.0, j) for j in (k, label)]
        (_, small), (large_area, large) = sorted(pair)
        if large_area > 0 and float(np.mean(within_hull(prints[small], hulls[large], margin_m))) >= min_share:
            stacked.append(k)
    return stacked


def with_small_object_picked(acq: Acquisition, params: PlannerParams) -> Acquisition:
    """``acq`` with, when no cluster reaches ``cluster_min_points``, the central cluster of at least
    ``small_object_min_points`` voxels as the object (:func:`central_cluster`): a box 15 mm across
    seen from 0.8 m fills fewer voxels than a larger object's threshold, and stray points fill
    fewer still; unchanged when an object was found or the fallback is None."""
    if params.small_object_min_points is None or acq.object_label >= 0 or acq.table_sensor is None:
        return acq
    label = central_cluster(acq.scene_voxels, acq.cluster_labels, params.small_object_min_points)
    return acq if label < 0 else replace(acq, object_label=label)


def with_stacked_clusters_merged(acq: Acquisition, params: PlannerParams) -> Acquisition:
    """``acq`` with the clusters stacked on or under the object (:func:`stacked_clusters`) relabelled
    as the object; unchanged when there are none or ``params.stacked_cluster_min_share`` is None."""
    if params.stacked_cluster_min_share is None or acq.object_label < 0 or acq.table_sensor is None:
        return acq
    if len(acq.cluster_labels) == 0 or acq.cluster_labels.max() == 0:
        return acq
    stacked = stacked_clusters(acq.scene_voxels, acq.cluster_labels, acq.object_label, acq.table_sensor.normal,
                               params.obstacle_min_points, params.stacked_cluster_margin_m,
                               params.stacked_cluster_min_share)
    if not stacked:
        return acq
    labels = np.where(np.isin(acq.cluster_labels, stacked), acq.object_label, acq.cluster_labels)
    return replace(acq, cluster_labels=labels)
