"""Tracking bounds (spread of ``|L/(1+L)|`` over a template) and enclosure bounds.

:func:`tracking_bound` is exact at every grid phase from the extreme point pairs only
(:func:`_extreme_pairs`, near-linear in the template size); :func:`enclosure_bound` forbids the
loops a boundary-only template misses (the template region enclosing the critical point).
"""

from __future__ import annotations

import numpy as np

from .boundaries import nichols_boundary
from .bound_checks import check_phases, check_positive, check_template
from .bound_type import Bound
from .interval_sets import allowed_from_forbidden, db, stack_rows

__all__ = ["tracking_bound", "enclosure_bound"]

_PAIR_CHUNK = 2_000_000  # elements per chunk of the tracking computation


def tracking_bound(template: np.ndarray, nominal: complex, delta_db: float, phases_deg: np.ndarray) -> Bound:
    """Tracking bound: spread of ``|L/(1+L)|`` over the template at most ``delta_db``.

    Exact in magnitude at each grid phase: the union of the forbidden intervals of all ordered
    point pairs (the pair quadratics of the module docstring), computed from the few pairs that
    can be extreme (see :func:`_extreme_pairs`), so the cost is
    O(n_points n_phase (e_near + e_far)) with ``e`` the number of envelope pieces per phase
    (tens for a 1000-point template), not O(n_points**2 n_phase).

    Parameters
    ----------
    template : array_like
        Complex plant values at one frequency, shape (n_points,).
    nominal : complex
        Nominal plant value at that frequency.
    delta_db : float
        Allowed spread ``20 log10(B_U/B_L)`` in dB, > 0.
    phases_deg : array_like
        Strictly ascending phases in degrees within [-360, 0].

    Returns
    -------
    Bound
    """
    t, p0 = check_template(template, nominal)
    delta = check_positive("delta_db", delta_db)
    phases = check_phases(phases_deg)
    if t.size == 1:  # a single point has no spread
        return Bound("tracking", phases, np.array([[[-np.inf, np.inf]]] * phases.size))
    near, far = _extreme_pairs(p0 / t, np.deg2rad(phases))
    return Bound("tracking", phases, _pair_intervals(t / p0, delta, phases, near, far))


def _pair_intervals(rel: np.ndarray, delta: float, phases: np.ndarray, i: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Allowed intervals of the pair conditions ``|T_i| <= D |T_k|`` for the ordered pairs
    ``(i[p, j], k[p, j])`` at phase ``p`` (index arrays of shape (n_phase, n_pairs))."""
    r, th = np.abs(rel), np.angle(rel)
    d2 = 10.0 ** (delta / 10.0)
    chunk = max(1, _PAIR_CHUNK // max(i.shape[1], 1))
    pieces = []
    for start in range(0, phases.size, chunk):
        sl = slice(start, start + chunk)
        ri, rk, ti, tk = r[i[sl]], r[k[sl]], th[i[sl]], th[k[sl]]
        phi = np.deg2rad(phases[sl])[:, None]
        alpha = ri * ri * rk * rk * (1.0 - d2)
        gamma = ri * ri - d2 * rk * rk
        beta = 2.0 * ri * rk * (ri * np.cos(phi + tk) - d2 * rk * np.cos(phi + ti))
        disc = beta * beta - 4.0 * alpha * gamma
        sq = np.sqrt(np.maximum(disc, 0.0))
        qq = -0.5 * (beta + np.where(beta >= 0, sq, -sq))
        with np.errstate(divide="ignore", invalid="ignore"):
            r1, r2 = qq / alpha, gamma / qq
        m_lo, m_hi = np.minimum(r1, r2), np.maximum(r1, r2)
        hit = (disc > 0) & (qq != 0) & (m_hi > 0)
        lo_db = db(np.where(hit, np.maximum(m_lo, 0.0), np.inf))
        hi_db = db(np.where(hit, m_hi, np.inf))
        pieces.append(allowed_from_forbidden(lo_db, hi_db))
    return stack_rows(pieces)


def _extreme_pairs(w: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ordered pairs whose forbidden intervals make up the tracking bound, per phase.

    With ``w_i = P0 / P_i`` and ``L0 = m exp(j phi)``, ``|T_i| = m / |w_i + L0|``: the largest
    ``|T|`` belongs to the point nearest to ``q = -L0`` and the smallest to the farthest. On the
    ray ``q = -m exp(j phi)``, ``m >= 0``, the squared distances are ``m**2 + l_i(m)`` with
    lines ``l_i(m) = |w_i|**2 + 2 m Re(w_i exp(-j phi))``, so the nearest points are the lines
    of the lower envelope of the ``l_i`` over ``m >= 0`` and the farthest those of the upper
    envelope. The spread exceeds ``D`` at ``m`` exactly when ``|T_near(m)| > D |T_far(m)|``,
    i.e. ``m`` lies in the forbidden interval of the pair (near, far); and the forbidden
    interval of ANY pair lies inside the forbidden set of the template. So the union over the
    pairs (envelope line below) x (envelope line above) equals the union over all n**2 pairs:
    the same bound, exactly (the same pair formula, on a subset of pairs that covers it).

    Returns index arrays ``(near, far)`` of shape (n_phase, n_pairs), padded by repetition.
    """
    b = np.abs(w) ** 2
    a = 2.0 * (w.real[None, :] * np.cos(phi)[:, None] + w.imag[None, :] * np.sin(phi)[:, None])
    low = _envelope(a, b, lower=True)
    up = _envelope(a, b, lower=False)
    n_phase = phi.size
    near = np.repeat(low, up.shape[1], axis=1)
    far = np.tile(up, (1, low.shape[1]))
    return near.reshape(n_phase, -1), far.reshape(n_phase, -1)


def _envelope(a: np.ndarray, b: np.ndarray, lower: bool) -> np.ndarray:
    """Indices of the lines ``b_i + a[p, i] m`` on the lower (upper) envelope over ``m >= 0``.

    Walks the envelope from ``m = 0`` for all phases at once: from the current line, the next
    one is, among the lines with a smaller (larger) slope, the one it meets first. Every step
    strictly lowers (raises) the slope, so the walk ends after at most n steps; it records
    the lines of shape (n_phase, n_steps), padded by repeating the last line of each phase.
    """
    sign = 1.0 if lower else -1.0
    a, b = sign * a, sign * b  # the upper envelope is the lower one of the negated lines
    rows = np.arange(a.shape[0])
    first = b == b.min()
    cur = np.argmin(np.where(first[None, :], a, np.inf), axis=1)
    out = [cur]
    while True:
        ac = a[rows, cur][:, None]
        steeper = a < ac
        if not steeper.any():
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            meet = np.where(steeper, (b[None, :] - b[cur][:, None]) / (ac - a), np.inf)
        nxt = np.argmin(meet, axis=1)
        cur = np.where(steeper.any(axis=1), nxt, cur)
        out.append(cur)
    return np.stack(out, axis=1)


def enclosure_bound(boundary: np.ndarray, nominal: complex, phases_deg: np.ndarray) -> Bound:
    """Forbid nominal loops for which the template region encloses the critical point.

    Bounds computed from template boundary points alone miss the loops ``L0`` for which
    ``L0 P/P0 = -1`` for some plant value INSIDE the boundary (the maximum-modulus argument
    of :mod:`.templates` fails exactly there). Intersect this bound with them to make
    boundary-only bounds safe. With the boundary as a polygon in relative Nichols coordinates
    ``(arg(P/P0) [deg, unwrapped along the boundary], 20 log10|P/P0|)``, ``L0 = m e^{j phi}``
    is forbidden when the point ``(180 - phi + 360 n, -20 log10 m)`` lies inside the polygon for
    some integer n; per phase this is a union of magnitude intervals (even-odd rule on the
    crossings of a vertical line with the polygon edges), exact for the polygon.

    Parameters
    ----------
    boundary : array_like
        Complex plant values along the template boundary, in order (e.g. one entry of
        :meth:`trilayer.runtime.qft.templates.Template.boundaries`), at least 3.
    nominal : complex
        Nominal plant value at this frequency.
    phases_deg : array_like
        Phase grid in degrees within [-360, 0].

    Returns
    -------
    Bound
        Spec ``"enclosure"``.
    """
    t, p0 = check_template(boundary, nominal)
    if t.size < 3:
        raise ValueError(f"boundary must have at least 3 points (a polygon), got {t.size}")
    phases = check_phases(phases_deg)
    rel = t / p0
    x = np.rad2deg(np.unwrap(np.angle(rel)))
    x -= 360.0 * np.round(x[0] / 360.0)
    y = 20.0 * np.log10(np.abs(rel))
    xa, xb, ya, yb = x, np.roll(x, -1), y, np.roll(y, -1)
    if abs(xb[-1] - xa[-1]) > 180.0:  # the boundary winds around the origin: not a polygon in phase
        raise ValueError("boundary winds around P = 0 (relative phase span > 360 deg); enclosure is undefined")
    shifts = 360.0 * np.arange(np.floor((x.min() - 180.0) / 360.0) - 1, np.ceil((x.max() + 540.0) / 360.0) + 1)
    line = (180.0 - phases)[:, None] + shifts[None, :]  # (n_phase, n_shift): vertical lines
    lx = line[..., None]
    # crossings of each vertical line with the edges (half-open in x: a vertex counts once);
    # sorted in y, consecutive pairs bound the inside runs (even-odd rule)
    cross = (xa <= lx) != (xb <= lx)
    with np.errstate(divide="ignore", invalid="ignore"):
        yc = ya + (lx - xa) * (yb - ya) / (xb - xa)
    yc = np.sort(np.where(cross, yc, np.inf), axis=-1)  # (n_phase, n_shift, n_edges)
    starts, ends = yc[..., 0:-1:2], yc[..., 1::2]
    valid = np.isfinite(ends)
    # L0 magnitude is -y, so an inside run (y0, y1) forbids (-y1, -y0)
    lo_db = np.where(valid, -ends, np.inf).reshape(phases.size, -1)
    hi_db = np.where(valid, -starts, np.inf).reshape(phases.size, -1)
    return Bound("enclosure", phases, allowed_from_forbidden(lo_db, hi_db))


def tracking_on_boundary(t: np.ndarray, p0: complex, delta_db: float, phases: np.ndarray) -> Bound:
    """Tracking bound of a large cloud from its boundary points, made safe by the enclosure
    bound (maximum-modulus principle: |T| is extreme on the boundary unless -1 is enclosed).

    This bounds the REGION the boundary encloses; :func:`tracking_bound` of the whole cloud is
    the exact bound of the samples themselves and, being near-linear now, is as cheap."""
    rel = t / p0
    phase = np.rad2deg(np.angle(rel))
    if np.ptp(phase) >= 180.0:
        # the boundary is computed on phases wrapped to (-180, 180]: a template spanning 180 deg
        # or more around its nominal (a delay, a resonance) would be cut open there and its
        # boundary would miss points, so the bound falls back to the exact bound of all points
        return tracking_bound(t, p0, delta_db, phases)
    idx = nichols_boundary(phase, 20.0 * np.log10(np.abs(rel)))
    b = tracking_bound(t[idx], p0, delta_db, phases)
    if idx.size >= 3:
        b = b.intersect(enclosure_bound(t[idx], p0, phases))
    return b
