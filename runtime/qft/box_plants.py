"""Box plants: uncertain plant families over a parameter box, the input of the certification.

:class:`BoxPlant` is the structural type :mod:`.certify` works on (enclosures of ``P(j w; x)``
over sub-boxes and frequency intervals, plus an independent member evaluation);
:class:`IntervalTFPlant` makes an :class:`~.interval.IntervalTF` one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import control
import numpy as np

from .enclosures import Sector, poly_rect, poly_tail_ratio_bound, select_sector
from .interval import IntervalTF

__all__ = ["BoxPlant", "IntervalTFPlant"]


class BoxPlant(Protocol):
    """An uncertain plant family over a parameter box (see the module docstring).

    A structural type: any object with these attributes and methods is a box plant
    (:class:`IntervalTFPlant`, :class:`trilayer.runtime.model.plant_box.ActuatorBox`).

    Parameters
    ----------
    *args, **kwargs
        A protocol is not instantiated.

    Attributes
    ----------
    names : tuple of str
        Parameter names, one per box dimension.
    lo, hi : numpy.ndarray
        The box, shape ``(d,)``.
    """

    names: tuple[str, ...]
    lo: np.ndarray
    hi: np.ndarray

    def enclose(self, lo: np.ndarray, hi: np.ndarray, w_lo: np.ndarray, w_hi: np.ndarray) -> Sector:
        """Sector containing ``P(j w; x)`` for every ``x`` in each sub-box and ``w`` in each interval.

        Parameters
        ----------
        lo, hi : numpy.ndarray
            Sub-boxes, ``(n, d)``.
        w_lo, w_hi : numpy.ndarray
            Frequency intervals, ``(n,)``; ``w_hi = inf`` asks for the tail.

        Returns
        -------
        Sector
        """

    def evaluate(self, x: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Values ``P(j omega_i; x_i)`` by a path independent of :meth:`enclose`.

        Parameters
        ----------
        x : numpy.ndarray
            Members, ``(n, d)``.
        omega : numpy.ndarray
            One frequency per member, ``(n,)``.

        Returns
        -------
        numpy.ndarray
            Complex ``(n,)``.
        """

    def member(self, x: np.ndarray) -> control.LTI:
        """One member as a python-control system (for its closed-loop poles).

        Parameters
        ----------
        x : numpy.ndarray
            ``(d,)``.

        Returns
        -------
        control.LTI
        """


@dataclass(frozen=True)
class IntervalTFPlant:
    """An :class:`~.interval.IntervalTF` as a :class:`BoxPlant`: the uncertain coefficients are the box.

    Parameters
    ----------
    family : IntervalTF
        Numerator degree <= denominator degree (a proper family).
    """

    family: IntervalTF
    names: tuple[str, ...] = field(init=False)
    lo: np.ndarray = field(init=False)
    hi: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.family, IntervalTF):
            raise TypeError(f"family must be an IntervalTF, got {type(self.family).__name__}")
        f = self.family
        if f.num_lo.size > f.den_lo.size:
            raise ValueError(f"family must be proper, got numerator degree {f.num_lo.size - 1} > "
                             f"denominator degree {f.den_lo.size - 1}")
        lo = np.concatenate([f.num_lo, f.den_lo])
        hi = np.concatenate([f.num_hi, f.den_hi])
        free = np.flatnonzero(lo < hi)
        n = f.num_lo.size
        names = tuple(f"num[{i}]" if i < n else f"den[{i - n}]" for i in free)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "lo", lo[free])
        object.__setattr__(self, "hi", hi[free])
        object.__setattr__(self, "_free", free)
        object.__setattr__(self, "_base", (lo, hi))

    def _coefficients(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        base_lo, base_hi = self._base
        c_lo = np.broadcast_to(base_lo, lo.shape[:-1] + base_lo.shape).copy()
        c_hi = np.broadcast_to(base_hi, lo.shape[:-1] + base_hi.shape).copy()
        c_lo[..., self._free] = lo
        c_hi[..., self._free] = hi
        return c_lo, c_hi

    def enclose(self, lo: np.ndarray, hi: np.ndarray, w_lo: np.ndarray, w_hi: np.ndarray) -> Sector:
        """Sector containing ``N(j w)/D(j w)`` over sub-boxes and frequency intervals.

        Parameters
        ----------
        lo, hi : numpy.ndarray
            Sub-boxes of the uncertain coefficients, ``(n, d)``.
        w_lo, w_hi : numpy.ndarray
            Frequency intervals ``(n,)``; ``w_hi = inf`` gives the tail bound (every phase).

        Returns
        -------
        Sector
        """
        c_lo, c_hi = self._coefficients(lo, hi)
        n = self.family.num_lo.size
        tail = ~np.isfinite(w_hi)
        wh = np.where(tail, w_lo, w_hi)
        num = poly_rect(c_lo[:, :n], c_hi[:, :n], w_lo, wh).to_sector()
        den = poly_rect(c_lo[:, n:], c_hi[:, n:], w_lo, wh).to_sector()
        out = num / den
        if np.any(tail):
            bound = poly_tail_ratio_bound(c_lo[:, :n], c_hi[:, :n], c_lo[:, n:], c_hi[:, n:], np.maximum(w_lo, 1e-300))
            disc = Sector.disc(bound)
            out = select_sector(tail, disc, out)
        return out

    def evaluate(self, x: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Member values by Horner's rule (independent of the interval path).

        Parameters
        ----------
        x : numpy.ndarray
            Uncertain coefficients of the members, ``(n, d)``.
        omega : numpy.ndarray
            One frequency per member, ``(n,)``.

        Returns
        -------
        numpy.ndarray
            Complex ``(n,)``.
        """
        c, _ = self._coefficients(x, x)
        n = self.family.num_lo.size
        s = 1j * np.asarray(omega, float)
        num = np.zeros(s.shape, complex)
        for k in range(n):
            num = num * s + c[:, k]
        den = np.zeros(s.shape, complex)
        for k in range(n, c.shape[1]):
            den = den * s + c[:, k]
        return num / den

    def member(self, x: np.ndarray) -> control.TransferFunction:
        """Member ``x`` as a ``control.TransferFunction``.

        Parameters
        ----------
        x : numpy.ndarray
            Uncertain coefficients, ``(d,)``.

        Returns
        -------
        control.TransferFunction
        """
        c, _ = self._coefficients(np.atleast_2d(x), np.atleast_2d(x))
        n = self.family.num_lo.size
        return control.tf(c[0, :n], c[0, n:])
