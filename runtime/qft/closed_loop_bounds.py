"""Closed-form bounds of the closed-loop magnitude specs (the ``|L/(1+L)|`` and ``|1/(1+L)|`` forms).

The quadratic inequalities of :mod:`.horowitz` (module docstring), solved for all template
points and phases at once in cache-sized phase blocks; points whose forbidden set is one-sided
collapse by a min/max, only the two-sided ones are sorted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .general_bounds import BLOCK, disk_intervals
from .interval_sets import EMPTY, allowed_from_forbidden, lg, stack_rows

__all__: list[str] = []

T_FORM = {"stability", "sensor_noise", "control_effort"}  # |L/(1+L)|-type; the rest |1/(1+L)|-type


def _t_upper(w: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``|L/(1+L)| <= w`` with ``w <= 1``: forbidden ``log10 x > u``; returns u (+inf: none).

    The positive root of ``(1 - w**2) x**2 - 2 w**2 c x - w**2`` is ``w / (sqrt(E) - w c)``,
    ``E = w**2 c**2 + 1 - w**2``, written ``w (sqrt(E) + w c) / (1 - w**2)`` for ``c > 0`` to
    avoid cancellation.
    """
    wc = w * c
    se = np.sqrt(np.maximum(wc * wc + (1.0 - w * w), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        den = np.where(c <= 0, se - wc, (1.0 - w * w) / (se + wc))
        return lg(w / den)  # den == 0 (w == 1, c >= 0): the ray never leaves, u = +inf


def _t_blob(w: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``|L/(1+L)| <= w`` with ``w > 1``: forbidden ``(log10 w/g, log10 w g/(w**2-1))`` with
    ``g = w |c| + sqrt(E)``, real and positive when ``c < 0`` and ``E > 0``; else (inf, inf)."""
    wc = w * c
    e = wc * wc + (1.0 - w * w)
    meets = (c < 0) & (e > 0)
    g_lg = lg(np.sqrt(np.maximum(e, 0.0)) - wc)
    w_lg = lg(w)
    lo = np.where(meets, w_lg - g_lg, np.inf)
    hi = np.where(meets, (w_lg - lg(w * w - 1.0)) + g_lg, np.inf)
    return lo, hi


def _s_lower(w: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``|1/(1+L)| <= w`` with ``w < 1``: forbidden ``log10 x < h``; returns h.

    The positive root of ``x**2 + 2 c x + q``, ``q = 1 - 1/w**2 < 0``, is ``sqrt(F) - c``,
    ``F = c**2 - q``, written ``-q / (sqrt(F) + c)`` for ``c >= 0``.
    """
    q = 1.0 - 1.0 / (w * w)
    sf = np.sqrt(c * c - q)
    return lg(np.where(c < 0, sf - c, -q / (sf + c)))


def _s_blob(w: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``|1/(1+L)| <= w`` with ``w >= 1``: forbidden ``(log10 q/h, log10 h)``, ``h = sqrt(F) - c``,
    when ``c < 0`` and ``F > 0``; else (inf, inf)."""
    q = 1.0 - 1.0 / (w * w)
    f = c * c - q
    hit = (c < 0) & (f > 0)
    h_lg = lg(np.sqrt(np.maximum(f, 0.0)) - c)
    lo = np.where(hit, lg(q) - h_lg, np.inf)
    hi = np.where(hit, h_lg, np.inf)
    return lo, hi


def _closed_loop_intervals(geometry: Geometry, phases: np.ndarray, spec: str, weight: float) -> np.ndarray:
    """Allowed intervals of one closed-loop spec, computed in phase blocks that fit in cache.

    Points are sorted by ``|P_i|``, so the per-point weight ``w_i`` (constant, ``W |P_i|`` or
    ``W / |P_i|``) splits them into two contiguous slices: one-sided points, whose forbidden sets
    ``(u_i, inf)`` or ``(-inf, h_i)`` collapse to a single interval by a min/max, and two-sided
    points, whose union needs the sort.
    """
    abs_p = geometry.abs_p
    if spec == "input_disturbance":
        w = weight / abs_p  # decreasing along the sorted points
    elif spec == "control_effort":
        w = weight * abs_p  # increasing
    else:
        w = np.full(abs_p.shape, float(weight))
    t_form = spec in T_FORM
    one_sided = w <= 1.0 if t_form else w < 1.0
    idx_one, idx_two = np.flatnonzero(one_sided), np.flatnonzero(~one_sided)
    sl_one = slice(idx_one[0], idx_one[-1] + 1) if idx_one.size else slice(0, 0)
    sl_two = slice(idx_two[0], idx_two[-1] + 1) if idx_two.size else slice(0, 0)
    w_one, w_two = w[sl_one], w[sl_two]
    r_one, r_two = geometry.ratio_lg[sl_one], geometry.ratio_lg[sl_two]
    rows = max(1, BLOCK // abs_p.size)
    pieces = []
    for start in range(0, phases.size, rows):  # cache blocking; each block is fully vectorised
        phi = np.deg2rad(phases[start : start + rows])[:, None]
        cos_phi, sin_phi = np.cos(phi), np.sin(phi)
        n_rows = phi.shape[0]

        def cos_psi(sl: slice) -> np.ndarray:
            # cos(phi + theta) by the addition theorem: products instead of a transcendental
            return cos_phi * geometry.cos_theta[sl] - sin_phi * geometry.sin_theta[sl]

        with np.errstate(divide="ignore", invalid="ignore"):
            if t_form:
                edge = np.min(_t_upper(w_one, cos_psi(sl_one)) - r_one, axis=1, initial=np.inf)
                one = (edge, np.full(n_rows, np.inf))  # forbidden (edge, inf)
                two = _t_blob(w_two, cos_psi(sl_two)) if idx_two.size else None
            else:
                edge = np.max(_s_lower(w_one, cos_psi(sl_one)) - r_one, axis=1, initial=-np.inf)
                one = (np.full(n_rows, -np.inf), edge)  # forbidden (-inf, edge)
                two = _s_blob(w_two, cos_psi(sl_two)) if idx_two.size else None
        if two is None:
            pieces.append(_one_sided(one, t_form))
            continue
        lo, hi = two
        hit = np.isfinite(hi).any(axis=0)
        if not hit.all():  # points whose forbidden interval is empty at every phase of the block
            lo, hi, r_hit = lo[:, hit], hi[:, hit], r_two[hit]
        else:
            r_hit = r_two
        lo -= r_hit
        hi -= r_hit
        if idx_one.size:
            lo = np.concatenate([lo, one[0][:, None]], axis=1)
            hi = np.concatenate([hi, one[1][:, None]], axis=1)
        pieces.append(allowed_from_forbidden(lo, hi))
    return 20.0 * stack_rows(pieces)  # log10 units -> dB (the padding stays +-inf)


def _one_sided(forbidden: tuple[np.ndarray, np.ndarray], t_form: bool) -> np.ndarray:
    """Allowed set of a single forbidden interval (edge, inf) [T] or (-inf, edge) [S] per row."""
    lo, hi = forbidden
    out = np.empty((lo.size, 1, 2))
    if t_form:
        out[:, 0, 0], out[:, 0, 1] = -np.inf, lo
    else:
        out[:, 0, 0], out[:, 0, 1] = hi, np.inf
    out[out[:, 0, 0] >= out[:, 0, 1]] = EMPTY  # nothing allowed in this row
    return out


@dataclass(frozen=True)
class Geometry:
    ratio_lg: np.ndarray  # log10 |P_i / P0|, shape (n_points,), points sorted by |P_i|
    cos_theta: np.ndarray  # cos arg(P_i / P0)
    sin_theta: np.ndarray
    abs_p: np.ndarray  # |P_i|, ascending


def geometry_of(template: np.ndarray, nominal: complex) -> Geometry:
    order = np.argsort(np.abs(template), kind="stable")
    t = template[order]
    rel = t / nominal
    theta = np.angle(rel)
    return Geometry(lg(np.abs(rel)), np.cos(theta), np.sin(theta), np.abs(t))


def closed_loop_exact(geometry: Geometry, spec: str, weight: float,
                       rho: float = 0.0) -> Callable[[np.ndarray], np.ndarray]:
    """The closed form of one closed-loop spec as a function of the phases."""
    if rho > 0:
        return lambda ph: disk_intervals(geometry, np.asarray(ph, dtype=float), spec, weight, rho)
    return lambda ph: _closed_loop_intervals(geometry, np.asarray(ph, dtype=float), spec, weight)
