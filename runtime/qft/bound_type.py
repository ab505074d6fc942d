"""The :class:`Bound` type: allowed nominal open-loop magnitudes per phase at one frequency.

How bounds are computed is in :mod:`.horowitz`; how a bound answers between grid phases (its
closed form, or the grid rule) is in the docstring there and in :meth:`Bound.allows`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .bound_checks import check_phases
from .interval_sets import intersect_intervals

__all__ = ["Bound"]


@dataclass(frozen=True)
class Bound:
    """Allowed nominal open-loop magnitudes per phase at one frequency.

    Attributes
    ----------
    spec : str
        Name of the specification (``"a & b"`` for intersections).
    phases_deg : numpy.ndarray
        Strictly ascending phase grid in degrees within [-360, 0], shape (n_phase,).
    intervals : numpy.ndarray
        Allowed magnitudes ``[lo_db, hi_db]`` of the nominal open loop, shape
        (n_phase, n_intervals, 2); per phase sorted and disjoint, ``-inf``/``+inf`` allowed as
        ends, padded with empty intervals ``[+inf, -inf]``. The intervals are closed (the
        forbidden sets are open); isolated allowed points (two forbidden intervals touching)
        are dropped.
    omega : float or None
        Frequency in rad/s, when known.
    exact : callable or None
        ``exact(phases_deg) -> intervals`` (shape ``(n, k, 2)``, the layout of ``intervals``) at
        any phases in [-360, 0]: the closed form the bound was computed with. Bounds from
        :func:`bound` and :func:`bounds` carry it, and intersections keep it when both sides
        have it; :meth:`allows` and :meth:`violation_db` then are exact at every phase. None:
        the grid rule of the module docstring.
    """

    spec: str
    phases_deg: np.ndarray
    intervals: np.ndarray
    omega: float | None = None
    exact: Callable[[np.ndarray], np.ndarray] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        phases = check_phases(self.phases_deg)
        iv = np.asarray(self.intervals, dtype=float)
        if iv.ndim != 3 or iv.shape[0] != phases.size or iv.shape[2] != 2 or iv.shape[1] < 1:
            raise ValueError(
                f"intervals must have shape (n_phase={phases.size}, n_intervals>=1, 2), got {iv.shape}"
            )
        if np.isnan(iv).any():
            raise ValueError("intervals contain NaN")
        iv = iv.copy()
        iv.setflags(write=False)
        object.__setattr__(self, "phases_deg", phases)
        object.__setattr__(self, "intervals", iv)
        if self.omega is not None:
            object.__setattr__(self, "omega", float(self.omega))

    @property
    def feasible(self) -> bool:
        """True when some magnitude is allowed at some grid phase."""
        return bool(np.any(self.intervals[..., 0] < self.intervals[..., 1]))

    @property
    def feasible_phases(self) -> np.ndarray:
        """Bool per grid phase: some magnitude is allowed there."""
        return np.any(self.intervals[..., 0] < self.intervals[..., 1], axis=-1)

    def with_omega(self, omega: float) -> "Bound":
        """The same bound labelled with frequency ``omega`` (rad/s).

        Parameters
        ----------
        omega : float
            The frequency (rad/s).

        Returns
        -------
        Bound
        """
        return Bound(self.spec, self.phases_deg, self.intervals, float(omega), self.exact)

    def relabel(self, spec: str, omega: float | None = None) -> "Bound":
        """The same bound under another name (and frequency, when given), keeping :attr:`exact`.

        Parameters
        ----------
        spec : str
            New name.
        omega : float, optional
            Frequency in rad/s (default: keep).

        Returns
        -------
        Bound
        """
        return Bound(spec, self.phases_deg, self.intervals, self.omega if omega is None else float(omega),
                     self.exact)

    def intervals_at(self, phase_deg: np.ndarray) -> np.ndarray:
        """Allowed magnitude intervals (dB) at arbitrary phases, from :attr:`exact`.

        Parameters
        ----------
        phase_deg : array_like
            Phases in degrees, any shape and value (taken modulo 360).

        Returns
        -------
        numpy.ndarray
            Shape ``phase_deg.shape + (k, 2)``, the layout of :attr:`intervals`.

        Raises
        ------
        ValueError
            If the bound has no exact evaluator, or a phase is not finite.
        """
        if self.exact is None:
            raise ValueError(f"bound {self.spec!r} has no exact evaluator (built from intervals alone)")
        p = np.asarray(phase_deg, dtype=float)
        if not np.all(np.isfinite(p)):
            raise ValueError("phase_deg must be finite")
        q = np.where((p >= -360.0) & (p <= 0.0), p, np.mod(p, 360.0) - 360.0)
        uniq, inverse = np.unique(q.ravel(), return_inverse=True)
        iv = np.asarray(self.exact(uniq), dtype=float)
        return iv[inverse.ravel()].reshape(p.shape + iv.shape[1:])

    def allows_on_grid(self, mag_db: np.ndarray) -> np.ndarray:
        """Allowed at every grid phase, exactly.

        Parameters
        ----------
        mag_db : array_like
            Magnitudes in dB, shape (..., n_phase) (broadcast against the phase grid).

        Returns
        -------
        numpy.ndarray
            Bool, broadcast shape of ``mag_db`` and (n_phase,).
        """
        m = np.asarray(mag_db, dtype=float)[..., None]
        iv = self.intervals
        return np.any((iv[..., 0] <= m) & (m <= iv[..., 1]), axis=-1)

    def allows(self, phase_deg: np.ndarray, mag_db: np.ndarray) -> np.ndarray:
        """Whether ``L0 = 10**(mag_db/20) exp(j deg2rad(phase_deg))`` satisfies the bound.

        Exact at every phase when the bound carries its closed form (:attr:`exact`, as every
        bound from :func:`bound` and :func:`bounds` does): the intervals are evaluated at the
        given phases. Otherwise exact at grid phases, and between neighbouring grid phases a
        magnitude is allowed only if it is allowed at both (see the module docstring).

        Parameters
        ----------
        phase_deg, mag_db : array_like
            Broadcast together; phases in degrees (any value, taken modulo 360), magnitudes in
            dB (``-inf`` allowed).

        Returns
        -------
        numpy.ndarray
            Bool of the broadcast shape.
        """
        p, m = np.broadcast_arrays(np.asarray(phase_deg, dtype=float), np.asarray(mag_db, dtype=float))
        if not np.all(np.isfinite(p)):
            raise ValueError("phase_deg must be finite")
        if np.isnan(m).any():
            raise ValueError("mag_db must not be NaN")
        if self.exact is not None:
            sel = self.intervals_at(p)
            return np.any((sel[..., 0] <= m[..., None]) & (m[..., None] <= sel[..., 1]), axis=-1)
        grid, iv = self._extended_grid()
        # into [-360, 0]; phases already there are kept bit-exact so grid phases stay on the grid
        q = np.where((p >= -360.0) & (p <= 0.0), p, np.mod(p, 360.0) - 360.0)
        out = np.zeros(p.shape, bool)
        for shift in (0.0, 360.0):
            out |= self._allows_between(grid, iv, q + shift, m)
        return out

    def violation_db(self, phase_deg: np.ndarray, mag_db: np.ndarray) -> np.ndarray:
        """Distance in dB from ``mag_db`` to the nearest allowed magnitude (0 where allowed).

        Uses the same phase rule as :meth:`allows`: exact at the given phase when the bound
        carries :attr:`exact`; otherwise between two neighbouring grid phases the larger of the
        two distances. ``inf`` where nothing is allowed (or off the grid). A
        smooth measure for loop-shaping optimisers; ``violation_db == 0`` exactly where
        :meth:`allows` is True.

        Parameters
        ----------
        phase_deg, mag_db : array_like
            Broadcast together (phases in degrees, any value; magnitudes in dB, finite).

        Returns
        -------
        numpy.ndarray
            Non-negative float of the broadcast shape.
        """
        p, m = np.broadcast_arrays(np.asarray(phase_deg, dtype=float), np.asarray(mag_db, dtype=float))
        if not np.all(np.isfinite(p)) or not np.all(np.isfinite(m)):
            raise ValueError("phase_deg and mag_db must be finite")
        if self.exact is not None:
            return self._distance(self.intervals_at(p), m)
        grid, iv = self._extended_grid()
        q = np.where((p >= -360.0) & (p <= 0.0), p, np.mod(p, 360.0) - 360.0)
        out = np.full(p.shape, np.inf)
        for shift in (0.0, 360.0):
            out = np.minimum(out, self._violation_between(grid, iv, q + shift, m))
        return out

    def margin_db(self, phase_deg: np.ndarray, mag_db: np.ndarray) -> np.ndarray:
        """Signed margin in dB: > 0 inside an allowed interval (distance to its nearer end),
        < 0 outside (minus the distance to the nearest allowed interval); ``margin_db > 0``
        implies :meth:`allows`, and ``margin_db < 0`` implies not. Exact at any phase when the
        bound carries :attr:`exact` (otherwise: the smaller margin of the two neighbouring grid
        phases, the grid rule of :meth:`allows`).

        Parameters
        ----------
        phase_deg, mag_db : array_like
            Broadcast together (phases in degrees, any value; magnitudes in dB, finite).

        Returns
        -------
        numpy.ndarray
            Float of the broadcast shape (``-inf`` where nothing is allowed).
        """
        p, m = np.broadcast_arrays(np.asarray(phase_deg, dtype=float), np.asarray(mag_db, dtype=float))
        if not np.all(np.isfinite(p)) or not np.all(np.isfinite(m)):
            raise ValueError("phase_deg and mag_db must be finite")
        if self.exact is not None:
            return self._signed(self.intervals_at(p), m)
        grid, iv = self._extended_grid()
        q = np.where((p >= -360.0) & (p <= 0.0), p, np.mod(p, 360.0) - 360.0)
        out = np.full(p.shape, -np.inf)
        for shift in (0.0, 360.0):
            qs = q + shift
            inside = (qs >= grid[0]) & (qs <= grid[-1])
            k_hi = np.clip(np.searchsorted(grid, qs, side="left"), 0, grid.size - 1)
            k_lo = np.where(grid[k_hi] == qs, k_hi, np.maximum(k_hi - 1, 0))
            both = np.minimum(self._signed(iv[k_lo], m), self._signed(iv[k_hi], m))
            out = np.where(inside, np.maximum(out, both), out)
        return out

    @staticmethod
    def _signed(sel: np.ndarray, m: np.ndarray) -> np.ndarray:
        """Signed distance of ``m`` to the intervals ``sel (..., k, 2)``: > 0 inside."""
        valid = sel[..., 0] < sel[..., 1]
        with np.errstate(invalid="ignore"):
            inner = np.minimum(m[..., None] - sel[..., 0], sel[..., 1] - m[..., None])
        inner = np.where(valid, inner, -np.inf)
        best = np.max(inner, axis=-1)
        return np.where(best > 0, best, -Bound._distance(sel, m))

    @staticmethod
    def _distance(sel: np.ndarray, m: np.ndarray) -> np.ndarray:
        """dB from ``m`` to the nearest of the intervals ``sel (..., k, 2)`` (inf: none)."""
        valid = sel[..., 0] < sel[..., 1]
        with np.errstate(invalid="ignore"):
            d = np.maximum(np.maximum(sel[..., 0] - m[..., None], m[..., None] - sel[..., 1]), 0.0)
        return np.min(np.where(valid, d, np.inf), axis=-1)

    @staticmethod
    def _violation_between(grid: np.ndarray, iv: np.ndarray, q: np.ndarray, m: np.ndarray) -> np.ndarray:
        inside = (q >= grid[0]) & (q <= grid[-1])
        k_hi = np.clip(np.searchsorted(grid, q, side="left"), 0, grid.size - 1)
        k_lo = np.where(grid[k_hi] == q, k_hi, np.maximum(k_hi - 1, 0))

        def dist(k: np.ndarray) -> np.ndarray:
            sel = iv[k]
            valid = sel[..., 0] < sel[..., 1]
            with np.errstate(invalid="ignore"):
                d = np.maximum(np.maximum(sel[..., 0] - m[..., None], m[..., None] - sel[..., 1]), 0.0)
            return np.min(np.where(valid, d, np.inf), axis=-1)

        return np.where(inside, np.maximum(dist(k_lo), dist(k_hi)), np.inf)

    def intersect(self, other: "Bound") -> "Bound":
        """Intersection of two bounds on the same phase grid (and frequency, when both known).

        Parameters
        ----------
        other : Bound

        Returns
        -------
        Bound
        """
        if not isinstance(other, Bound):
            raise TypeError(f"other must be a Bound, got {type(other).__name__}")
        if not np.array_equal(self.phases_deg, other.phases_deg):
            raise ValueError("other has a different phase grid; bounds must share phases_deg")
        if self.omega is not None and other.omega is not None and self.omega != other.omega:
            raise ValueError(f"other is at omega={other.omega}, this bound at omega={self.omega}")
        omega = self.omega if self.omega is not None else other.omega
        exact = None
        if self.exact is not None and other.exact is not None:
            first, second = self.exact, other.exact
            exact = lambda ph: intersect_intervals(first(ph), second(ph))  # noqa: E731
        return Bound(f"{self.spec} & {other.spec}", self.phases_deg,
                     intersect_intervals(self.intervals, other.intervals), omega, exact)

    # -- helpers ------------------------------------------------------------------------
    def _extended_grid(self) -> tuple[np.ndarray, np.ndarray]:
        g, iv = self.phases_deg, self.intervals
        if g.size >= 2:
            wrap_gap = g[0] + 360.0 - g[-1]
            if 0.0 < wrap_gap <= np.max(np.diff(g)) * (1 + 1e-12):
                return np.append(g, g[0] + 360.0), np.concatenate([iv, iv[:1]])
        return g, iv

    @staticmethod
    def _allows_between(grid: np.ndarray, iv: np.ndarray, q: np.ndarray, m: np.ndarray) -> np.ndarray:
        inside = (q >= grid[0]) & (q <= grid[-1])
        k_hi = np.clip(np.searchsorted(grid, q, side="left"), 0, grid.size - 1)
        on_grid = grid[k_hi] == q
        k_lo = np.where(on_grid, k_hi, np.maximum(k_hi - 1, 0))

        def ok(k: np.ndarray) -> np.ndarray:
            sel = iv[k]  # (..., n_intervals, 2)
            return np.any((sel[..., 0] <= m[..., None]) & (m[..., None] <= sel[..., 1]), axis=-1)

        return inside & ok(k_lo) & ok(k_hi)
