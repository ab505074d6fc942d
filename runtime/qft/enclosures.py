"""Rigorous enclosures for certification: real intervals, complex rectangles and polar sectors.

Every operation is vectorised over boxes (any array shape) and rounds outward, on the real
intervals of :mod:`.real_intervals` (the rounding rules are there).

Three representations:

* :class:`Interval` - a real interval ``[lo, hi]`` (``-inf``/``inf`` allowed);
* :class:`Rect` - a complex rectangle ``re x im`` (what sums need);
* :class:`Sector` - a polar sector ``{r e^{j t} : r in [r_lo, r_hi], t in [t_lo, t_hi]}`` with an
  unwrapped phase interval (what products need: magnitudes multiply, phases add, no wrapping
  effect); a phase interval of width >= 2 pi is the whole circle.

For a sector enclosing the open loop ``L`` the suprema of ``|L/(1+L)|`` and ``|1/(1+L)|`` over
the sector are closed forms (:func:`sup_t`, :func:`sup_s`): for every ``r`` the modulus depends on
the phase only through ``cos t`` and grows as ``cos t`` falls, so the supremum is at the smallest
cosine ``c`` of the phase interval, and ``1 + 2 c x + x^2`` is minimised over an interval at
``x = clip(-c)``.

Factor enclosures over a frequency interval ``[w_lo, w_hi]`` (``w_hi`` may be ``inf``):
:func:`zpk_sector` for a system given by zeros, poles and gain (each factor ``j w - z`` traces a
vertical segment whose modulus and phase ranges are exact), :func:`poly_rect` for a polynomial
with interval coefficients (each term ``c_k (j w)^k`` is monotone in ``c_k`` and ``w``), and
:func:`zpk_tail_bound` / :func:`poly_tail_ratio_bound` for the high-frequency tail
``[w_b, inf)``, where a monotone bound on the modulus replaces the phase.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .real_intervals import (TWO_PI, Interval, cos_range, down, min_cos, nan_to, sin_range,  # noqa: F401
                             up, widen_trig)

# Interval and min_cos are re-exported from real_intervals
__all__ = ["Rect", "Sector", "sup_t", "sup_s", "zpk_sector", "zpk_tail_bound", "poly_rect", "poly_tail_ratio_bound"]


@dataclass(frozen=True)
class Rect:
    """Complex rectangle ``re x im`` (two :class:`Interval`).

    Parameters
    ----------
    re, im : Interval
        Real and imaginary parts.
    """

    re: Interval
    im: Interval

    def __add__(self, other: "Rect") -> "Rect":
        return Rect(self.re + other.re, self.im + other.im)

    def scale(self, k: Interval) -> "Rect":
        """Product with a real interval.

        Parameters
        ----------
        k : Interval

        Returns
        -------
        Rect
        """
        return Rect(self.re * k, self.im * k)

    def contains_zero(self) -> np.ndarray:
        """Bool: 0 lies in the rectangle.

        Returns
        -------
        numpy.ndarray
        """
        return (self.re.lo <= 0) & (self.re.hi >= 0) & (self.im.lo <= 0) & (self.im.hi >= 0)

    def to_sector(self) -> "Sector":
        """The smallest polar sector containing the rectangle (full circle if it contains 0).

        Returns
        -------
        Sector
        """
        x0, x1, y0, y1 = self.re.lo, self.re.hi, self.im.lo, self.im.hi
        zero = self.contains_zero()
        dx = np.where((x0 <= 0) & (x1 >= 0), 0.0, np.minimum(np.abs(x0), np.abs(x1)))
        dy = np.where((y0 <= 0) & (y1 >= 0), 0.0, np.minimum(np.abs(y0), np.abs(y1)))
        with np.errstate(invalid="ignore"):
            r_lo = np.where(zero, 0.0, np.maximum(down(down(np.hypot(dx, dy))), 0.0))
            r_hi = up(up(np.hypot(np.maximum(np.abs(x0), np.abs(x1)), np.maximum(np.abs(y0), np.abs(y1)))))
            cx = np.where(np.isfinite(x0 + x1), 0.5 * (x0 + x1), np.where(np.isfinite(x0), x0, x1))
            cy = np.where(np.isfinite(y0 + y1), 0.5 * (y0 + y1), np.where(np.isfinite(y0), y0, y1))
            centre = np.arctan2(nan_to(cy, 0.0), nan_to(cx, 1.0))
            ds = []
            for x in (x0, x1):
                for y in (y0, y1):
                    d = np.arctan2(y, x) - centre
                    ds.append((d + np.pi) % TWO_PI - np.pi)  # in [-pi, pi): the rectangle spans < pi
            d_lo, d_hi = np.minimum.reduce(ds), np.maximum.reduce(ds)
        finite = np.isfinite(x0) & np.isfinite(x1) & np.isfinite(y0) & np.isfinite(y1)
        bad = zero | ~finite | np.isnan(d_lo) | np.isnan(d_hi)
        t_lo, _ = widen_trig(centre + d_lo, centre)
        _, t_hi = widen_trig(centre + d_hi, centre)
        t_lo = np.where(bad, -np.pi, t_lo)
        t_hi = np.where(bad, np.pi + TWO_PI, t_hi)
        r_hi = np.where(finite, r_hi, np.inf)
        return Sector(Interval(r_lo, r_hi), Interval(t_lo, t_hi))


@dataclass(frozen=True)
class Sector:
    """Polar sector ``{r e^{j t}}``, ``r in [r.lo, r.hi]`` (>= 0), ``t in [t.lo, t.hi]`` unwrapped.

    Parameters
    ----------
    r : Interval
        Modulus, ``0 <= r.lo <= r.hi <= inf``.
    t : Interval
        Phase in radians; width >= 2 pi means every phase.
    """

    r: Interval
    t: Interval

    @classmethod
    def from_real(cls, k: float | np.ndarray) -> "Sector":
        """The sector of a real number (phase 0 or pi).

        Parameters
        ----------
        k : float or numpy.ndarray
            A real value.

        Returns
        -------
        Sector
        """
        k = np.asarray(k, float)
        t = np.where(k < 0, np.pi, 0.0)
        return cls(Interval.point(np.abs(k)), Interval.point(t))

    @classmethod
    def disc(cls, radius: np.ndarray) -> "Sector":
        """The disc ``|z| <= radius`` (every phase).

        Parameters
        ----------
        radius : numpy.ndarray
            Non-negative.

        Returns
        -------
        Sector
        """
        radius = np.asarray(radius, float)
        return cls(Interval(np.zeros_like(radius), radius), Interval(np.full_like(radius, -np.pi),
                                                                      np.full_like(radius, 3 * np.pi)))

    def __mul__(self, other: "Sector") -> "Sector":
        with np.errstate(invalid="ignore", over="ignore"):
            lo = nan_to(self.r.lo * other.r.lo, 0.0)
            hi = nan_to(self.r.hi * other.r.hi, np.inf)
        t = self.t + other.t
        return Sector(Interval(np.maximum(down(lo), 0.0), up(hi)), t)

    def inverse(self) -> "Sector":
        """``1 / z`` (modulus inverted, phase negated).

        Returns
        -------
        Sector
        """
        with np.errstate(divide="ignore"):
            lo = np.where(self.r.hi == np.inf, 0.0, down(1.0 / self.r.hi))
            hi = np.where(self.r.lo == 0.0, np.inf, up(1.0 / self.r.lo))
        return Sector(Interval(np.maximum(lo, 0.0), hi), -self.t)

    def __truediv__(self, other: "Sector") -> "Sector":
        return self * other.inverse()

    def to_rect(self) -> Rect:
        """The bounding rectangle of the sector.

        Returns
        -------
        Rect
        """
        c = Interval(*cos_range(self.t.lo, self.t.hi))
        s = Interval(*sin_range(self.t.lo, self.t.hi))
        return Rect(self.r * c, self.r * s)


def _q_min(x: Interval, c: np.ndarray) -> np.ndarray:
    """Rigorous lower bound of ``min_{x in X} x^2 + 2 c x + 1`` for ``x >= 0`` and a lower bound ``c``
    of the cosine (``q`` grows with ``c`` for ``x > 0``)."""
    xs = np.clip(-c, x.lo, x.hi)
    xs = np.where(np.isnan(xs), x.lo, xs)
    big = ~np.isfinite(xs)
    xs = np.where(big, 0.0, xs)
    p = Interval.point(xs)
    q = p.square() + p * Interval.point(2.0 * c) + 1.0
    return np.where(big, np.inf, q.lo)


def select_sector(mask: np.ndarray, a: Sector, b: Sector) -> Sector:
    """Elementwise ``a`` where ``mask`` holds, else ``b`` (sectors of broadcastable shapes)."""
    return Sector(Interval(np.where(mask, a.r.lo, b.r.lo), np.where(mask, a.r.hi, b.r.hi)),
                  Interval(np.where(mask, a.t.lo, b.t.lo), np.where(mask, a.t.hi, b.t.hi)))


def sup_t(sector: Sector) -> np.ndarray:
    """Upper bound of ``|L/(1+L)|`` over the sector of ``L`` (``inf`` if it may contain -1).

    Parameters
    ----------
    sector : Sector
        Enclosure of ``L``.

    Returns
    -------
    numpy.ndarray
    """
    return _sup_at_min_cos(sector.inverse().r, sector)


def sup_s(sector: Sector) -> np.ndarray:
    """Upper bound of ``|1/(1+L)|`` over the sector of ``L`` (``inf`` if it may contain -1).

    Parameters
    ----------
    sector : Sector
        Enclosure of ``L``.

    Returns
    -------
    numpy.ndarray
    """
    return _sup_at_min_cos(sector.r, sector)


def _sup_at_min_cos(x: Interval, sector: Sector) -> np.ndarray:
    """``sup 1 / sqrt(x^2 + 2 c x + 1)`` over the radii ``x`` at the smallest cosine of the sector's phases."""
    return _sup_from_q(_q_min(x, min_cos(sector.t.lo, sector.t.hi)))


def _sup_from_q(q: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        out = up(up(np.sqrt(up(1.0 / q))))
    return np.where(q > 0, out, np.inf)


# --------------------------------------------------------------------------------------------
# factor enclosures over frequency intervals
# --------------------------------------------------------------------------------------------

def _segment_phase(a: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Continuous phase of ``a + j t`` along a vertical segment (``a`` fixed)."""
    return np.where(a >= 0, np.arctan2(t, a), np.pi - np.arctan2(t, -a))


def _factor_sector(root: np.ndarray, w_lo: np.ndarray, w_hi: np.ndarray) -> Sector:
    """Sector of ``j w - root`` for ``w in [w_lo, w_hi]`` (finite), broadcast over boxes."""
    a = -root.real
    t0, t1 = w_lo - root.imag, w_hi - root.imag
    tmin = np.where((t0 <= 0) & (t1 >= 0), 0.0, np.minimum(np.abs(t0), np.abs(t1)))
    tmax = np.maximum(np.abs(t0), np.abs(t1))
    r_lo = np.maximum(down(down(np.hypot(a, tmin))), 0.0)
    r_hi = up(up(np.hypot(a, tmax)))
    p0, p1 = _segment_phase(a, t0), _segment_phase(a, t1)
    lo, _ = widen_trig(np.minimum(p0, p1), np.pi)
    _, hi = widen_trig(np.maximum(p0, p1), np.pi)
    through = r_lo <= 0.0
    lo = np.where(through, -np.pi, lo)
    hi = np.where(through, 3 * np.pi, hi)
    return Sector(Interval(r_lo, r_hi), Interval(lo, hi))


def zpk_sector(zeros: np.ndarray, poles: np.ndarray, gain: float, w_lo: np.ndarray,
               w_hi: np.ndarray) -> Sector:
    """Enclosure of ``k prod(j w - z) / prod(j w - p)`` for ``w in [w_lo, w_hi]`` (finite ends).

    Parameters
    ----------
    zeros, poles : numpy.ndarray
        Complex roots (1-D).
    gain : float
        ``k``.
    w_lo, w_hi : numpy.ndarray
        Frequency intervals (rad/s), ``0 <= w_lo <= w_hi < inf``, any common shape.

    Returns
    -------
    Sector
        Same shape as ``w_lo``; modulus ``inf`` where a pole lies on the segment.
    """
    w_lo, w_hi = np.broadcast_arrays(np.asarray(w_lo, float), np.asarray(w_hi, float))
    out = Sector.from_real(np.full(w_lo.shape, float(gain)))
    for z in np.asarray(zeros, complex).ravel():
        out = out * _factor_sector(np.asarray(z), w_lo, w_hi)
    for p in np.asarray(poles, complex).ravel():
        out = out * _factor_sector(np.asarray(p), w_lo, w_hi).inverse()
    return out


def zpk_tail_bound(zeros: np.ndarray, poles: np.ndarray, gain: float, w_b: np.ndarray) -> np.ndarray:
    """Upper bound of ``|k prod(j w - z) / prod(j w - p)|`` over ``w >= w_b`` (proper systems).

    Each zero is paired with a pole: ``|j w - z| / |j w - p| <= (w + |z|) / (w - |p|)``, which
    decreases in ``w`` for ``w > |p|``; each remaining pole gives ``1 / (w - |p|)``.

    Parameters
    ----------
    zeros, poles : numpy.ndarray
        Complex roots, at most as many zeros as poles.
    gain : float
        ``k``.
    w_b : numpy.ndarray
        Start of the tail (rad/s).

    Returns
    -------
    numpy.ndarray
        ``inf`` where ``w_b <= max |p|``.
    """
    z = np.sort(np.abs(np.asarray(zeros, complex).ravel()))
    p = np.sort(np.abs(np.asarray(poles, complex).ravel()))
    if z.size > p.size:
        raise ValueError(f"zeros: an improper system ({z.size} zeros > {p.size} poles) has no tail bound")
    w_b = np.asarray(w_b, float)
    bound = Interval.point(np.full(w_b.shape, abs(float(gain))))
    ok = w_b > (p.max() if p.size else 0.0)
    safe = np.where(ok, w_b, 2.0 * (p.max() if p.size else 0.0) + 1.0)
    for i, pi in enumerate(p):
        den = Interval.point(safe) - float(pi)                 # > 0 where ok
        num = Interval.point(safe) + float(z[i]) if i < z.size else 1.0
        bound = bound * (num / den) if i < z.size else bound / den
    return np.where(ok, bound.hi, np.inf)


def poly_rect(lo: np.ndarray, hi: np.ndarray, w_lo: np.ndarray, w_hi: np.ndarray) -> Rect:
    """Enclosure of ``sum_k c_k (j w)^k`` for ``c_k in [lo_k, hi_k]`` and ``w in [w_lo, w_hi]``.

    Parameters
    ----------
    lo, hi : numpy.ndarray
        Coefficient intervals in DESCENDING powers, shape ``(..., n_coef)`` (boxes first).
    w_lo, w_hi : numpy.ndarray
        Frequency intervals, shape ``(...)``, ``0 <= w_lo <= w_hi < inf``.

    Returns
    -------
    Rect
        Shape ``(...)``.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    n = lo.shape[-1]
    w = Interval(np.asarray(w_lo, float), np.asarray(w_hi, float))
    re = Interval.point(np.zeros(np.broadcast_shapes(lo.shape[:-1], w.lo.shape)))
    im = Interval.point(np.zeros(re.lo.shape))
    power = Interval.point(np.ones(w.lo.shape))
    for k in range(n):  # ascending powers: k = 0 is the last coefficient
        c = Interval(lo[..., n - 1 - k], hi[..., n - 1 - k])
        term = c * power
        if k % 4 == 0:
            re = re + term
        elif k % 4 == 1:
            im = im + term
        elif k % 4 == 2:
            re = re - term
        else:
            im = im - term
        power = power * w
    return Rect(re, im)


def poly_tail_ratio_bound(num_lo: np.ndarray, num_hi: np.ndarray, den_lo: np.ndarray, den_hi: np.ndarray,
                          w_b: np.ndarray) -> np.ndarray:
    """Upper bound of ``|N(j w) / D(j w)|`` over ``w >= w_b`` for interval coefficients.

    ``|N| <= sum a_k w^k`` and ``|D| >= b_n w^n - sum_{k<n} b_k w^k`` (``a``, ``b`` the largest
    and, for the leading one, smallest coefficient moduli); divided by ``w^n`` every power is
    ``<= 0``, so the ratio decreases in ``w`` and its value at ``w_b`` bounds the tail.

    Parameters
    ----------
    num_lo, num_hi, den_lo, den_hi : numpy.ndarray
        Coefficient intervals, descending powers, shapes ``(..., n_num)`` and ``(..., n_den)``
        with ``n_num <= n_den``.
    w_b : numpy.ndarray
        Start of the tail, shape ``(...)``, > 0.

    Returns
    -------
    numpy.ndarray
        ``inf`` where the lower bound of ``|D|`` is not positive.
    """
    a = Interval(np.asarray(num_lo, float), np.asarray(num_hi, float)).abs_max()
    b = Interval(np.asarray(den_lo, float), np.asarray(den_hi, float))
    n = b.lo.shape[-1] - 1
    if a.shape[-1] - 1 > n:
        raise ValueError("num_lo: the numerator degree exceeds the denominator degree (no tail bound)")
    inv = Interval.point(1.0 / np.asarray(w_b, float))
    inv = Interval(down(inv.lo), up(inv.hi))
    num = Interval.point(np.zeros(inv.lo.shape))
    den = Interval.point(b.abs_min()[..., 0])
    power = Interval.point(np.ones(inv.lo.shape))
    na = a.shape[-1]
    for k in range(n + 1):  # after division by w^n: the coefficient of s^(n-k) times w^-k
        i = na - 1 - n + k
        if i >= 0:
            num = num + Interval.point(a[..., i]) * power
        if k > 0:
            den = den - Interval.point(b.abs_max()[..., k]) * power
        power = power * inv
    ok = den.lo > 0
    return np.where(ok, (num / Interval(np.where(ok, den.lo, 1.0), np.where(ok, den.hi, 1.0))).hi, np.inf)
