"""Column-wise reductions for ``(N, k)`` point arrays, and the cross product of two 3-vectors.

NumPy reduces an ``(N, 3)`` array along axis 0 with an inner loop of length 3, ten times slower
than reducing each column on its own; these helpers do the latter. Same results as
``a.min(axis=0)`` and friends. ``np.cross`` and ``np.median`` cost about 20 us a call whatever
the size, most of it set-up; :func:`cross3` and :func:`median` are the same arithmetic for the
few points a grasp's contacts have.
"""

from __future__ import annotations

import numpy as np


def column_min(a: np.ndarray) -> np.ndarray:
    """``a.min(axis=0)``, one column at a time."""
    return np.array([a[:, k].min() for k in range(a.shape[1])])


def column_max(a: np.ndarray) -> np.ndarray:
    """``a.max(axis=0)``, one column at a time."""
    return np.array([a[:, k].max() for k in range(a.shape[1])])


def column_mean(a: np.ndarray) -> np.ndarray:
    """``a.mean(axis=0)`` in float64, one column at a time."""
    return np.array([a[:, k].mean(dtype=np.float64) for k in range(a.shape[1])])


def finite_rows(a: np.ndarray) -> np.ndarray:
    """``np.isfinite(a).all(axis=1)``: a sum is finite only when every term is."""
    total = a[:, 0].copy()
    for k in range(1, a.shape[1]):
        total += a[:, k]
    return np.isfinite(total)


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross(a, b)`` of two 3-vectors, to the last bit (the same products, then differences)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def median(values: np.ndarray) -> float:
    """``np.median`` of a 1-D array, to the last bit: the middle order statistic, or the mean of
    the two middle ones (their sum halved); NaN when any value is NaN, as NumPy's."""
    n = len(values)
    if n == 0:
        return float("nan")
    middle = [(n - 1) // 2, n // 2]
    part = np.partition(values, [*dict.fromkeys(middle), n - 1])   # the largest last: NaN sorts there
    if np.isnan(part[-1]):
        return float("nan")
    return float(part[middle[0]]) if n % 2 else float((part[middle[0]] + part[middle[1]]) / 2.0)


def column_median(a: np.ndarray) -> np.ndarray:
    """``np.median(a, axis=0)`` of an ``(N, k)`` array (N > 0), to the last bit, as :func:`median`
    does each column."""
    n = len(a)
    s = np.sort(a, axis=0)                         # NaN sorts last
    middle = s[(n - 1) // 2] if n % 2 else (s[n // 2 - 1] + s[n // 2]) / 2.0
    return np.where(np.isnan(s[-1]), np.nan, middle)
