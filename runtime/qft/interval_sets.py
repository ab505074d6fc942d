"""Sets of allowed magnitude intervals per phase: packing, complement of a union, intersection.

The machinery under every Horowitz bound (:mod:`.horowitz`): an interval set is an array
``(n_rows, n_intervals, 2)`` of ``[lo, hi]`` pairs per row (phase), sorted and disjoint, padded
with the empty interval :data:`EMPTY` ``= (+inf, -inf)``. The union of open forbidden intervals is
complemented without pairing starts and ends (two sorts, see :mod:`.horowitz`). Internal to the
bound modules: no public names.
"""

from __future__ import annotations

import numpy as np

__all__: list[str] = []


EMPTY = (np.inf, -np.inf)  # padding interval


def db(x: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(x)


def lg(x: np.ndarray) -> np.ndarray:
    # log10 without the factor 20: the hot kernels work in log10 units, converted to dB once
    with np.errstate(divide="ignore"):
        return np.log10(x)


def compact_intervals(start: np.ndarray, end: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Pack the valid (start, end) pairs of each row (already in ascending order) into
    (n_rows, n_max, 2), padded with empty intervals."""
    count = valid.sum(axis=-1)
    n_max = max(int(count.max(initial=0)), 1)
    out = np.empty((start.shape[0], n_max, 2))
    out[...] = EMPTY
    rows, cols = np.nonzero(valid)
    slot = (np.cumsum(valid, axis=-1) - 1)[rows, cols]
    out[rows, slot, 0] = start[rows, cols]
    out[rows, slot, 1] = end[rows, cols]
    return out


def allowed_from_forbidden(lo_db: np.ndarray, hi_db: np.ndarray) -> np.ndarray:
    """Complement of the union of open intervals (lo, hi) along the last axis.

    Empty intervals must be given as (inf, inf). Returns (n_rows, n_max, 2).
    """
    if lo_db.shape[-1] == 0:  # nothing forbidden
        return np.tile([[[-np.inf, np.inf]]], (lo_db.shape[0], 1, 1))
    if np.all(hi_db == np.inf):  # one-sided (classical upper) bound: allowed below min(lo)
        top = lo_db.min(axis=-1)
        return compact_intervals(np.full((top.size, 1), -np.inf), top[:, None], (top > -np.inf)[:, None])
    if np.all(lo_db == -np.inf):  # one-sided (classical lower) bound: allowed above max(hi)
        bottom = hi_db.max(axis=-1)
        return compact_intervals(bottom[:, None], np.full((bottom.size, 1), np.inf), (bottom < np.inf)[:, None])
    lo = np.sort(lo_db, axis=-1)
    hi = np.sort(hi_db, axis=-1)
    pad = np.full(lo.shape[:-1] + (1,), np.inf)
    start = np.concatenate([-pad, hi], axis=-1)
    end = np.concatenate([lo, pad], axis=-1)
    return compact_intervals(start, end, start < end)


def stack_rows(pieces: list[np.ndarray]) -> np.ndarray:
    """Concatenate (rows, k_i, 2) interval blocks along rows, padding to the widest."""
    width = max(p.shape[1] for p in pieces)
    return np.concatenate(
        [np.concatenate([p, np.tile(EMPTY, (p.shape[0], width - p.shape[1], 1))], axis=1) for p in pieces]
    )


def intersect_intervals(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise intersection of two interval sets ``(n, k, 2)`` and ``(n, l, 2)``."""
    lo = np.maximum(a[:, :, None, 0], b[:, None, :, 0]).reshape(a.shape[0], -1)
    hi = np.minimum(a[:, :, None, 1], b[:, None, :, 1]).reshape(a.shape[0], -1)
    valid = lo < hi
    lo = np.where(valid, lo, np.inf)
    order = np.argsort(lo, axis=-1, kind="stable")
    lo = np.take_along_axis(lo, order, -1)
    hi = np.take_along_axis(hi, order, -1)
    valid = np.take_along_axis(valid, order, -1)
    return compact_intervals(lo, hi, valid)
