"""Bounds of the general closed-loop form ``|(A + B L)/(C + D L)| <= W`` and of disk uncertainty.

Every template point gives one quadratic inequality in the nominal loop magnitude per phase
(:func:`general_intervals`); a disk of multiplicative uncertainty ``P (1 + delta)``,
``|delta| <= rho``, around every point is handled exactly by the image of the disk against the
spec's region in the ``L`` plane.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

from .bound_checks import check_positive, check_radius, check_template
from .interval_sets import allowed_from_forbidden, lg, stack_rows
from .validation import complex_array

if TYPE_CHECKING:
    from .closed_loop_bounds import Geometry

__all__ = ["general_intervals"]

#: elements (phases x points) per cache block of the closed-loop bounds
BLOCK = 32_768


def _quadratic_forbidden(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, ...]:
    """Forbidden set ``{m > 0 : a m**2 + b m + c > 0}`` as two open intervals in log10 m,
    ``(lo1, hi1)`` and ``(lo2, hi2)`` (empty: ``(inf, inf)``). Roots by the cancellation-free
    pair ``q / a``, ``c / q``; ``a == 0`` is the linear case."""
    inf = np.full(np.broadcast(a, b, c).shape, np.inf)
    lo1, hi1, lo2, hi2 = inf.copy(), inf.copy(), inf.copy(), inf.copy()
    disc = b * b - 4.0 * a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.maximum(disc, 0.0))
        q = -0.5 * (b + np.where(b >= 0, sq, -sq))
        ra, rb = q / a, np.where(q != 0, c / q, 0.0)
        r1, r2 = np.minimum(ra, rb), np.maximum(ra, rb)
        lin = np.where(b != 0, -c / b, np.nan)
    lg1 = lg(np.maximum(r1, 0.0))
    lg2 = lg(np.maximum(r2, 0.0))
    every = np.full(inf.shape, -np.inf)
    # a > 0: forbidden outside [r1, r2] (everything when disc <= 0)
    pos = a > 0
    all_pos = pos & ((disc <= 0) | (r2 <= 0))
    two = pos & (disc > 0) & (r2 > 0)
    lo1 = np.where(all_pos, every, lo1)
    hi1 = np.where(all_pos, np.inf, hi1)
    lo1 = np.where(two & (r1 > 0), -np.inf, lo1)
    hi1 = np.where(two & (r1 > 0), lg1, hi1)
    lo2 = np.where(two, lg2, lo2)
    hi2 = np.where(two, np.inf, hi2)
    # a < 0: forbidden inside (r1, r2)
    neg = (a < 0) & (disc > 0) & (r2 > 0)
    lo1 = np.where(neg, lg1, lo1)  # log10(0) = -inf when r1 <= 0
    hi1 = np.where(neg, lg2, hi1)
    # a == 0: b m + c > 0
    zero = a == 0
    lg_lin = lg(np.where(lin > 0, lin, 1.0))
    up = zero & (b > 0)
    lo1 = np.where(up, np.where(lin > 0, lg_lin, -np.inf), lo1)
    hi1 = np.where(up, np.inf, hi1)
    down = zero & (b < 0) & (lin > 0)
    lo1 = np.where(down, -np.inf, lo1)
    hi1 = np.where(down, lg_lin, hi1)
    flat = zero & (b == 0) & (c > 0)
    lo1 = np.where(flat, -np.inf, lo1)
    hi1 = np.where(flat, np.inf, hi1)
    return lo1, hi1, lo2, hi2


def _region(coeffs: tuple[np.ndarray, ...], w: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``|A + B L| <= w |C + D L|`` as ``alpha |L|**2 + 2 Re(beta L) + gamma <= 0``."""
    a, b, c, d = coeffs
    w2 = w * w
    alpha = np.abs(b) ** 2 - w2 * np.abs(d) ** 2
    beta = np.conj(a) * b - w2 * np.conj(c) * d
    gamma = np.abs(a) ** 2 - w2 * np.abs(c) ** 2
    return alpha, beta, gamma


def _general_forbidden(u: np.ndarray, region: tuple[np.ndarray, ...], rho: float) -> list[tuple[np.ndarray, ...]]:
    """Forbidden log10 m of ``L = m u (1 + delta)``, ``|delta| <= rho``, leaving the region
    ``alpha |L|**2 + 2 Re(beta L) + gamma <= 0`` for some delta (exact, disk against disk)."""
    alpha, beta, gamma = region
    au, ru = np.abs(u), np.real
    with np.errstate(divide="ignore", invalid="ignore"):
        c0 = np.where(alpha != 0, -np.conj(beta) / alpha, 0.0)  # centre of the boundary circle
        r2 = np.where(alpha != 0, (np.abs(beta) ** 2 - alpha * gamma) / (alpha * alpha), 0.0)
    r0 = np.sqrt(np.maximum(r2, 0.0))
    re_uc = ru(u * np.conj(c0))
    k = (1.0 - rho * rho) * au * au
    k0 = np.abs(c0) ** 2 - r2
    # alpha > 0, the allowed region is a disk: |m u - c0| + m rho |u| <= r0
    qa_p, qb_p = k, 2.0 * (r0 * rho * au - re_uc)
    # alpha < 0, the exterior of a disk: |m u - c0| >= r0 + m rho |u|  (forbidden where < )
    qa_n, qb_n = -k, 2.0 * (re_uc + r0 * rho * au)
    # alpha == 0, a half-plane: 2 m (Re(beta u) + |beta| rho |u|) + gamma <= 0
    qb_0 = 2.0 * (ru(beta * u) + np.abs(beta) * rho * au)
    pos, neg = alpha > 0, alpha < 0
    a = np.where(pos, qa_p, np.where(neg, qa_n, 0.0))
    b = np.where(pos, qb_p, np.where(neg, qb_n, qb_0))
    c = np.where(pos, k0, np.where(neg, -k0, gamma))
    empty = pos & (r2 < 0)  # nothing allowed
    free = neg & (r2 < 0)  # everything allowed
    a = np.where(empty, 0.0, np.where(free, 0.0, a))
    b = np.where(empty | free, 0.0, b)
    c = np.where(empty, 1.0, np.where(free, -1.0, c))
    out = [_quadratic_forbidden(a, b, c)]
    if rho > 0:  # the disk's radius must fit: m rho |u| <= r0
        with np.errstate(divide="ignore"):
            cut = np.where(pos & ~empty, lg(r0 / (rho * au)), np.inf)
        inf = np.full(cut.shape, np.inf)
        out.append((cut, inf, inf, inf))
    return out


def _disk_forbidden(kind: str, u: np.ndarray, abs_p: np.ndarray, w: float, rho: float) -> list[tuple[np.ndarray, ...]]:
    """Forbidden log10 m of the five closed-loop kinds with a multiplicative disk ``rho`` on
    every template point (exact): ``P = P_i (1 + delta)``, ``L = m u (1 + delta)``."""
    one, zero = np.ones(1, complex), np.zeros(1, complex)
    if kind in ("stability", "sensor_noise"):
        return _general_forbidden(u, _region((zero, one, one, one), w), rho)
    if kind == "output_disturbance":
        return _general_forbidden(u, _region((one, zero, one, one), w), rho)
    au = np.abs(u)
    if kind == "control_effort":
        # G = m u / P_i is not perturbed: |1 + m u| - m rho |u| >= m |u| / (|P_i| W)
        kappa = rho + 1.0 / (abs_p * w)
        return [_quadratic_forbidden(au * au * (kappa * kappa - 1.0), -2.0 * np.real(u), -np.ones(u.shape))]
    # input disturbance: |1/(1 + delta) + m u| >= |P_i| / W; 1/(1 + delta) fills the disk
    # centred 1/(1 - rho^2) with radius rho/(1 - rho^2)
    c1, r1 = 1.0 / (1.0 - rho * rho), rho / (1.0 - rho * rho)
    need = abs_p / w + r1
    return [_quadratic_forbidden(-au * au, -2.0 * c1 * np.real(u), need * need - c1 * c1)]


def _forbidden_to_allowed(pieces: list[tuple[np.ndarray, ...]]) -> np.ndarray:
    """Allowed intervals (dB) from lists of forbidden log10 intervals ``(rows, n)`` each."""
    lo = np.concatenate([p[k] for p in pieces for k in (0, 2)], axis=1)
    hi = np.concatenate([p[k] for p in pieces for k in (1, 3)], axis=1)
    keep = np.any(lo < np.inf, axis=0)  # drop the columns that are empty at every phase
    return 20.0 * allowed_from_forbidden(lo[:, keep], hi[:, keep])


def _phase_blocks(phases: np.ndarray, n_points: int, rows_fn: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    rows = max(1, BLOCK // max(1, n_points))
    pieces = [rows_fn(np.exp(1j * np.deg2rad(phases[start:start + rows]))[:, None])
              for start in range(0, phases.size, rows)]
    return stack_rows(pieces)


def general_intervals(template: np.ndarray, nominal: complex, coefficients: Sequence[Any], weight: float,
                      phases_deg: np.ndarray, disk_radius: float = 0.0) -> np.ndarray:
    """Allowed nominal-loop magnitudes of ``|(A + B L)/(C + D L)| <= W`` (the toolbox's genbnds form).

    ``L = L0 P_i / P0`` is the loop of template point ``i``; with a disk, ``L = L0 P_i (1 +
    delta) / P0`` for every ``|delta| <= disk_radius``. Per point and phase the condition is
    ``alpha |L|**2 + 2 Re(beta L) + gamma <= 0`` (a disk, a disk's exterior or a half-plane in
    the L plane), and the image of the uncertainty disk lies in it exactly when a quadratic in
    ``m = |L0|`` (and, for a disk region, a linear cut) holds: exact, closed form.

    Parameters
    ----------
    template : array_like
        Complex plant values at one frequency, (n_points,).
    nominal : complex
        Nominal plant value.
    coefficients : sequence of 4 array_like
        ``A, B, C, D`` at this frequency, complex scalars or one per point (n_points,). They
        must not depend on the perturbation ``delta`` when ``disk_radius > 0``.
    weight : float
        ``W > 0``.
    phases_deg : array_like
        Phases of the nominal loop, degrees within [-360, 0] (any order).
    disk_radius : float
        Multiplicative disk radius in [0, 1).

    Returns
    -------
    numpy.ndarray
        Intervals ``(n_phase, k, 2)`` in dB (layout of :attr:`Bound.intervals`).
    """
    t, p0 = check_template(template, nominal)
    w = check_positive("weight", weight)
    rho = check_radius(disk_radius)
    if len(coefficients) != 4:
        raise ValueError(f"coefficients must be (A, B, C, D), got {len(coefficients)} entries")
    coeffs = tuple(np.broadcast_to(complex_array(name, x), t.shape) for name, x in zip("ABCD", coefficients))
    for name, x in zip("ABCD", coeffs):
        if not np.all(np.isfinite(x)):
            raise ValueError(f"coefficient {name} is not finite")
    region = _region(coeffs, w)
    q = t / p0
    phases = np.asarray(phases_deg, dtype=float)
    return _phase_blocks(phases, t.size, lambda e: _forbidden_to_allowed(_general_forbidden(e * q, region, rho)))


def disk_intervals(geometry: Geometry, phases: np.ndarray, kind: str, weight: float, rho: float) -> np.ndarray:
    """Allowed intervals of a closed-loop spec ``kind`` with a disk of radius ``rho`` on every point."""
    q = 10.0 ** geometry.ratio_lg * (geometry.cos_theta + 1j * geometry.sin_theta)
    return _phase_blocks(phases, q.size, lambda e: _forbidden_to_allowed(
        _disk_forbidden(kind, e * q, geometry.abs_p, weight, rho)))
