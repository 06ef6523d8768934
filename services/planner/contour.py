"""Step D of the paper: project the object onto XOY and extract its concave hull contour.

The concave hull is an alpha shape: Delaunay triangles whose circumradius exceeds ``alpha`` are
dropped and the contour is the set of edges that belong to exactly one kept triangle. To make it
independent of point density the projection is first reduced to one vertex per occupied grid
cell: the cell's outermost sample toward each empty neighbouring cell (its mean otherwise), so
that the contour hugs the silhouette instead of sitting half a cell inside it. Cells deeper than a
few cells inside the silhouette cannot shape the hull and are left out of the triangulation, and
cells with no occupied neighbour (stray points) are dropped.

Holes (a cup handle's eye, dropouts) give inner loops in the edge set; they never change the
leftmost and rightmost crossings step E keeps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import triangle

from zgrasp.services.planner.arrays import column_max, column_min


@dataclass(frozen=True)
class Contour:
    """Concave hull of the XOY projection: vertices (M, 2) in m and boundary edges (E, 2) as indices."""

    vertices: np.ndarray
    edges: np.ndarray
    cell_points: int          # occupied grid cells of the projection
    triangles_kept: int

    @property
    def segments(self) -> np.ndarray:
        """(E, 2, 2) edge end points, for drawing and for the scan-line crossings."""
        return self.vertices[self.edges]


def project_xoy(points_object: np.ndarray) -> np.ndarray:
    """Paper's Fig. 2(e): object-frame points ``(N, 3)`` projected onto XOY, i.e. their (x, y) (a view)."""
    return points_object[:, :2]


def occupancy_grid(points2d: np.ndarray, cell_m: float, pad: int) -> tuple[np.ndarray, np.ndarray]:
    """Cell of each point on a ``cell_m`` grid with ``pad`` empty cells around: (N, 2) index, grid shape."""
    q = ((points2d - column_min(points2d)) * (1.0 / cell_m)).astype(np.int64) + pad  # floor: all >= 0
    return q, column_max(q) + 1 + pad


def cell_vertices(points2d: np.ndarray, q: np.ndarray, shape: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Occupancy grid and one vertex per cell (grid-shaped (X, Y, 2)): along each axis the cell's
    extreme sample on the side of an empty neighbour, else the mean of its samples."""
    flat = q[:, 0] * shape[1] + q[:, 1]
    size = int(shape[0] * shape[1])
    counts = np.bincount(flat, minlength=size)
    grid = (counts > 0).reshape(shape)
    vertex = np.empty((size, 2))
    for axis in (0, 1):
        values = points2d[:, axis]
        mean = np.bincount(flat, weights=values, minlength=size) / np.maximum(counts, 1)
        low, high = np.full(size, np.inf), np.full(size, -np.inf)
        np.minimum.at(low, flat, values)
        np.maximum.at(high, flat, values)
        open_low = ~np.roll(grid, 1, axis=axis).reshape(-1)    # neighbour at index - 1 is empty
        open_high = ~np.roll(grid, -1, axis=axis).reshape(-1)  # neighbour at index + 1 is empty
        vertex[:, axis] = np.where(open_low & ~open_high, low, np.where(open_high & ~open_low, high, mean))
    return grid, vertex.reshape(int(shape[0]), int(shape[1]), 2)


def neighbourhood_views(grid: np.ndarray) -> list[np.ndarray]:
    """The 9 views of ``grid`` (zero-padded by one cell) shifted by -1, 0, +1 cells on each axis."""
    padded = np.pad(grid, 1)
    h, w = grid.shape
    return [padded[i:i + h, j:j + w] for i in range(3) for j in range(3)]


def boundary_band(grid: np.ndarray, band_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Occupied cells within ``band_cells`` of an empty one (8-connected, outside the grid empty),
    and occupied cells with no occupied neighbour."""
    interior = grid
    for _ in range(band_cells):       # a binary erosion by the 3x3 square
        interior = np.logical_and.reduce(neighbourhood_views(interior))
    neighbours = np.sum(neighbourhood_views(grid.astype(np.uint8)), axis=0) - grid
    return grid & ~interior, grid & (neighbours == 0)


def circumradii(points2d: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Circumradius (m) of each triangle: R = abc / (4 area); inf for degenerate ones."""
    a, b, c = (points2d[triangles[:, k]] for k in range(3))
    la, lb, lc = (np.linalg.norm(u - v, axis=1) for u, v in ((b, c), (c, a), (a, b)))
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    area2 = np.abs(cross)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(area2 > 0, la * lb * lc / (2.0 * area2), np.inf)


def boundary_edges(triangles: np.ndarray) -> np.ndarray:
    """Edges (E, 2) that belong to exactly one of ``triangles`` (the boundary of their union)."""
    if len(triangles) == 0:
        return np.zeros((0, 2), np.int64)
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    n = int(triangles.max()) + 1
    keys, counts = np.unique(edges[:, 0].astype(np.int64) * n + edges[:, 1], return_counts=True)
    single = keys[counts == 1]
    return np.column_stack([single // n, single % n])


def delaunay_triangles(points2d: np.ndarray) -> np.ndarray:
    """(T, 3) vertex indices of the Delaunay triangulation of ``points2d`` (N, 2): Shewchuk's
    Triangle, whose exact predicates keep it Delaunay on the near-regular grid of cell vertices
    (Qhull took 3-4 times as long on them). No triangle when the points span no area; a repeated
    point is left out. Where several points lie on one circle the triangulation is not unique, but
    every triangle of that polygon has the same circumradius, so the alpha shape is."""
    if len(points2d) < 3:
        return np.zeros((0, 3), np.int64)
    out = triangle.triangulate({"vertices": np.ascontiguousarray(points2d, float)}, "Q")   # Q: quiet
    return np.asarray(out.get("triangles", np.zeros((0, 3))), np.int64)


def alpha_shape(points2d: np.ndarray, alpha_m: float) -> tuple[np.ndarray, int]:
    """Concave hull by Delaunay + circumradius filter: boundary edges (E, 2) and kept triangle count."""
    triangles = delaunay_triangles(points2d)
    kept = triangles[circumradii(points2d, triangles) <= alpha_m]
    return boundary_edges(kept), len(kept)


def concave_hull(points2d: np.ndarray, cell_m: float, alpha_m: float, band_cells: int) -> Contour:
    """Step D: density-independent concave hull contour of the XOY projection (paper's Fig. 2(f))."""
    if len(points2d) < 3:
        return Contour(np.zeros((0, 2)), np.zeros((0, 2), np.int64), len(points2d), 0)
    q, shape = occupancy_grid(points2d, cell_m, pad=band_cells + 1)
    grid, vertex = cell_vertices(points2d, q, shape)
    band, isolated = boundary_band(grid, band_cells)
    vertices = vertex[band & ~isolated]
    edges, kept = alpha_shape(vertices, alpha_m)
    return Contour(vertices, edges, int(grid.sum()), kept)


def turned_contour(contour: Contour, rotation_2d: np.ndarray) -> Contour:
    """Step D's contour of the same projection seen in an XOY frame turned about Z: the vertices
    mapped by the 2x2 ``rotation_2d`` (new xy = rotation_2d @ old xy), the edges unchanged (the
    hull of a plane figure does not depend on the axes it is drawn in; only the grid does)."""
    return Contour(contour.vertices @ rotation_2d.T, contour.edges, contour.cell_points, contour.triangles_kept)
