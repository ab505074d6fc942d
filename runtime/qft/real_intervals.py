"""Outward-rounded real intervals and rigorous ranges of cos and sin over phase intervals.

Every operation is vectorised over boxes (any array shape) and rounds outward: each computed
end is moved one unit in the last place away from the interval (:func:`numpy.nextafter`),
which covers the half-ulp error of a correctly rounded ``+ - * / sqrt``; the transcendental
functions (``atan2``, ``cos``, ``sin``) are widened by an absolute ``4e-16 * (1 + |x|)``, above
numpy's documented error of a few ulp. The complex enclosures built on them are in
:mod:`.enclosures`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Interval", "min_cos"]

_TRIG = 4e-16  # absolute widening of atan2, cos and sin (relative to 1 + |argument|)
TWO_PI = 2.0 * np.pi


def down(x: np.ndarray) -> np.ndarray:
    """``x`` moved one ulp towards ``-inf`` (a lower end after a rounded operation).

    Parameters
    ----------
    x : numpy.ndarray
        Values.

    Returns
    -------
    numpy.ndarray
    """
    return np.nextafter(x, -np.inf)


def up(x: np.ndarray) -> np.ndarray:
    """``x`` moved one ulp towards ``+inf`` (an upper end after a rounded operation).

    Parameters
    ----------
    x : numpy.ndarray
        Values.

    Returns
    -------
    numpy.ndarray
    """
    return np.nextafter(x, np.inf)


def nan_to(x: np.ndarray, value: float) -> np.ndarray:
    return np.where(np.isnan(x), value, x)


@dataclass(frozen=True)
class Interval:
    """Real interval ``[lo, hi]``, vectorised (``lo`` and ``hi`` broadcast together).

    Parameters
    ----------
    lo, hi : numpy.ndarray
        Ends, ``lo <= hi``.
    """

    lo: np.ndarray
    hi: np.ndarray

    @classmethod
    def point(cls, x: np.ndarray) -> "Interval":
        """The degenerate interval ``[x, x]``.

        Parameters
        ----------
        x : array_like
            The value.

        Returns
        -------
        Interval
        """
        x = np.asarray(x, float)
        return cls(x, x)

    def __add__(self, other: "Interval | float") -> "Interval":
        o = _as_interval(other)
        with np.errstate(invalid="ignore", over="ignore"):
            return Interval(down(self.lo + o.lo), up(self.hi + o.hi))

    __radd__ = __add__

    def __neg__(self) -> "Interval":
        return Interval(-self.hi, -self.lo)

    def __sub__(self, other: "Interval | float") -> "Interval":
        return self + (-_as_interval(other))

    def __rsub__(self, other: float) -> "Interval":
        return _as_interval(other) + (-self)

    def __mul__(self, other: "Interval | float") -> "Interval":
        o = _as_interval(other)
        with np.errstate(invalid="ignore", over="ignore"):
            p = [nan_to(a * b, 0.0) for a in (self.lo, self.hi) for b in (o.lo, o.hi)]
        return Interval(down(np.minimum.reduce(p)), up(np.maximum.reduce(p)))

    __rmul__ = __mul__

    def reciprocal(self) -> "Interval":
        """``1 / x``; the whole line when the interval contains 0.

        Returns
        -------
        Interval
        """
        with np.errstate(divide="ignore"):
            zero = (self.lo <= 0) & (self.hi >= 0)
            lo = np.where(zero, -np.inf, down(1.0 / self.hi))
            hi = np.where(zero, np.inf, up(1.0 / self.lo))
        return Interval(lo, hi)

    def __truediv__(self, other: "Interval | float") -> "Interval":
        return self * _as_interval(other).reciprocal()

    def __rtruediv__(self, other: float) -> "Interval":
        return _as_interval(other) * self.reciprocal()

    def square(self) -> "Interval":
        """``x^2`` (tight: 0 when the interval contains 0).

        Returns
        -------
        Interval
        """
        a, b = np.abs(self.lo), np.abs(self.hi)
        lo = np.where((self.lo <= 0) & (self.hi >= 0), 0.0, down(np.minimum(a, b) ** 2))
        return Interval(np.maximum(lo, 0.0), up(np.maximum(a, b) ** 2))

    def sqrt(self) -> "Interval":
        """``sqrt(x)`` of a non-negative interval (negative parts clipped to 0).

        Returns
        -------
        Interval
        """
        return Interval(np.maximum(down(np.sqrt(np.maximum(self.lo, 0.0))), 0.0),
                        up(np.sqrt(np.maximum(self.hi, 0.0))))

    def abs_max(self) -> np.ndarray:
        """``max |x|`` over the interval.

        Returns
        -------
        numpy.ndarray
        """
        return np.maximum(np.abs(self.lo), np.abs(self.hi))

    def abs_min(self) -> np.ndarray:
        """``min |x|`` over the interval (0 if it contains 0).

        Returns
        -------
        numpy.ndarray
        """
        return np.where((self.lo <= 0) & (self.hi >= 0), 0.0, np.minimum(np.abs(self.lo), np.abs(self.hi)))

    def hull(self, other: "Interval") -> "Interval":
        """Smallest interval containing both.

        Parameters
        ----------
        other : Interval

        Returns
        -------
        Interval
        """
        return Interval(np.minimum(self.lo, other.lo), np.maximum(self.hi, other.hi))


def _as_interval(x: "Interval | float | np.ndarray") -> Interval:
    return x if isinstance(x, Interval) else Interval.point(x)


def widen_trig(x: np.ndarray, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    eps = _TRIG * (1.0 + np.abs(scale))
    return x - eps, x + eps


def min_cos(t_lo: np.ndarray, t_hi: np.ndarray) -> np.ndarray:
    """A lower bound of ``min cos t`` over ``[t_lo, t_hi]``.

    Parameters
    ----------
    t_lo, t_hi : numpy.ndarray
        Phase interval (radians, unwrapped).

    Returns
    -------
    numpy.ndarray
    """
    return -cos_range(-np.asarray(t_hi) + np.pi, -np.asarray(t_lo) + np.pi)[1]


def cos_range(t_lo: np.ndarray, t_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Enclosure of ``cos`` over ``[t_lo, t_hi]``."""
    t_lo, t_hi = np.broadcast_arrays(np.asarray(t_lo, float), np.asarray(t_hi, float))
    full = ~(t_hi - t_lo < TWO_PI) | ~np.isfinite(t_lo) | ~np.isfinite(t_hi)
    a = np.where(full, 0.0, t_lo)
    b = np.where(full, 0.0, t_hi)
    ca, cb = np.cos(a), np.cos(b)
    lo = np.minimum(ca, cb)
    hi = np.maximum(ca, cb)
    # an extremum inside: a multiple of 2 pi (cos = 1) or an odd multiple of pi (cos = -1)
    k_max = np.ceil(a / TWO_PI)
    has_max = k_max * TWO_PI <= b
    k_min = np.ceil((a - np.pi) / TWO_PI)
    has_min = k_min * TWO_PI + np.pi <= b
    scale = np.maximum(np.abs(a), np.abs(b))
    lo = np.where(has_min | full, -1.0, widen_trig(lo, scale)[0])
    hi = np.where(has_max | full, 1.0, widen_trig(hi, scale)[1])
    return np.maximum(lo, -1.0), np.minimum(hi, 1.0)


def sin_range(t_lo: np.ndarray, t_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return cos_range(np.asarray(t_lo) - np.pi / 2, np.asarray(t_hi) - np.pi / 2)
