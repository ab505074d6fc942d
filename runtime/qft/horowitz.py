# Over 600 lines because: one concept (closed-form bounds), most of it the derivation in the docstrings.
"""Horowitz (QFT) bounds on the nominal open loop, closed form, with multi-valued (union) bounds.

Conventions
-----------
The nominal open loop at one frequency is ``L0 = m exp(j phi)`` with ``m = 10**(mag_db/20)``.
Template point ``i`` sees ``L_i = L0 P_i / P0 = x exp(j psi)`` with ``x = m r_i``,
``r_i = |P_i / P0|`` and ``psi = phi + arg(P_i / P0)``. With ``c = cos(psi)``,
``|1 + L_i|**2 = 1 + 2 c x + x**2``, so every magnitude specification becomes a quadratic
inequality in ``x`` (exact in magnitude):

* ``|L/(1+L)| <= w``  (stability, sensor noise):  ``(1 - w**2) x**2 - 2 w**2 c x - w**2 <= 0``
* ``|1/(1+L)| <= w``  (output disturbance):       ``x**2 + 2 c x + 1 - 1/w**2 >= 0``
* input disturbance ``|P_i/(1+L_i)| <= W`` is the output-disturbance form with
  ``w = W / |P_i|``; control effort ``|G/(1+L_i)| <= W`` with ``|G| = m / |P0| = x / |P_i|`` is
  the stability form with ``w = W |P_i|``. Both are handled per point, exactly.

For each point and phase the FORBIDDEN set of ``x >= 0`` is a single open interval (possibly
empty, possibly unbounded), so the allowed set over the whole template is the complement of a
union of open intervals. That union is computed without pairing starts and ends: with the
interval starts ``lo`` and ends ``hi`` sorted separately, ``[hi_(k), lo_(k+1)]`` is uncovered
exactly when ``hi_(k) < lo_(k+1)`` (k intervals have begun before it and k have ended). This keeps
every allowed interval (multi-valued bounds), vectorised over points and phases with two sorts.
Points whose forbidden set is one-sided (``(u, inf)`` for ``w <= 1`` in the first form,
``[0, h)`` for ``w < 1`` in the second: the classical single-valued bounds) collapse to one
interval by a min/max first, so only the two-sided points (``w > 1``) are sorted.

Boundary-only templates: see :func:`enclosure_bound` for the loops a boundary misses.

Tracking (:func:`tracking_bound`): the spread condition ``max_i |T_i| / min_k |T_k| <= D``,
``T = L/(1+L)``, ``D = 10**(delta_db/20)``, is the set of pair conditions
``|T_i| <= D |T_k|`` for all ordered pairs; each is, after cancelling ``m**2``,
``m**2 r_i**2 r_k**2 (1 - D**2) + 2 m r_i r_k (r_i c_k - D**2 r_k c_i) + r_i**2 - D**2 r_k**2 <= 0``,
a quadratic with negative leading coefficient, whose forbidden set is again one open interval.
The same union machinery applies. Only the pairs (nearest, farthest) of ``P0/P`` along each phase
ray can be extreme, and they cover the union of all pairs exactly (:func:`_extreme_pairs`), so
the cost is O(n_points n_phase) times the number of envelope pieces, not O(n_points**2 n_phase)
(1000 points x 145 phases: about 0.03 CPU-s).

Phases between grid points (:meth:`Bound.allows`): every bound from :func:`bound` and
:func:`bounds` (and every intersection of such bounds) carries its closed form
(:attr:`Bound.exact`), and :meth:`Bound.allows` / :meth:`Bound.violation_db` evaluate it at the
actual phase of the loop, so they are exact at any phase, also inside forbidden slivers narrower
than the grid step (a resonance). A :class:`Bound` built from intervals alone has no closed form
and uses a rule instead: a magnitude is allowed at a phase between two neighbouring grid phases
only if it is allowed at BOTH of them (conservative except for slivers narrower than the grid
step); at a grid phase the stored intervals are used. Neighbours are consecutive grid phases,
plus the wrap-around pair (last, first + 360) when that gap is no wider than the widest gap
inside the grid; phases farther from the grid are not allowed. Phases are taken modulo 360.

Speed (measured, not a test): 1,000 points x 360 phases x 40 frequencies x 4 specs
(stability, output and input disturbance, control effort) take about 1.4 s CPU in
:func:`bounds` on the project's shared 2-core machine under load (load average 5); the sort of
the two-sided stability intervals is the largest part.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from .specs import GENERAL_KINDS, MAGNITUDE_KINDS, SPEC_KINDS
from .validation import ArgumentTypeError, check_omega, complex_array, nominal_response, real_array, short_repr

__all__ = [
    "Bound",
    "BoundSet",
    "Infeasibility",
    "bound",
    "tracking_bound",
    "enclosure_bound",
    "bounds",
    "general_intervals",
]

_T_FORM = {"stability", "sensor_noise", "control_effort"}  # |L/(1+L)|-type; the rest |1/(1+L)|-type
_EMPTY = (np.inf, -np.inf)  # padding interval
_PAIR_CHUNK = 2_000_000  # elements per chunk of the tracking computation
_BLOCK = 32_768  # elements (phases x points) per cache block of the closed-loop bounds


# --------------------------------------------------------------------------------------------
# the Bound type
# --------------------------------------------------------------------------------------------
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
        phases = _check_phases(self.phases_deg)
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
            exact = lambda ph: _intersect_intervals(first(ph), second(ph))  # noqa: E731
        return Bound(f"{self.spec} & {other.spec}", self.phases_deg,
                     _intersect_intervals(self.intervals, other.intervals), omega, exact)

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


def _intersect_intervals(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise intersection of two interval sets ``(n, k, 2)`` and ``(n, l, 2)``."""
    lo = np.maximum(a[:, :, None, 0], b[:, None, :, 0]).reshape(a.shape[0], -1)
    hi = np.minimum(a[:, :, None, 1], b[:, None, :, 1]).reshape(a.shape[0], -1)
    valid = lo < hi
    lo = np.where(valid, lo, np.inf)
    order = np.argsort(lo, axis=-1, kind="stable")
    lo = np.take_along_axis(lo, order, -1)
    hi = np.take_along_axis(hi, order, -1)
    valid = np.take_along_axis(valid, order, -1)
    return _compact(lo, hi, valid)


# --------------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------------
def _check_phases(phases_deg: Any) -> np.ndarray:
    p = real_array("phases_deg", phases_deg, "degrees")
    if p.ndim != 1 or p.size == 0:
        raise ValueError(f"phases_deg must be a non-empty 1-D array, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("phases_deg must be finite")
    if p.min() < -360.0 or p.max() > 0.0:
        raise ValueError(f"phases_deg must lie within [-360, 0], got [{p.min()}, {p.max()}]")
    if p.size > 1 and np.any(np.diff(p) <= 0):
        raise ValueError("phases_deg must be strictly ascending")
    p = p.copy()
    p.setflags(write=False)
    return p


#: Largest template (points at one frequency) :func:`bound` accepts: the closed-form intervals
#: cost ``n_points x n_phases`` work and memory (1e5 points on 361 phases: about 2 s, 0.3 GB).
#: Reduce a larger family to its Nichols boundary first (``Template.boundaries``): the bounds of
#: magnitude specifications depend on the boundary only.
MAX_TEMPLATE_POINTS = 100_000


def _check_template(template: Any, nominal: Any) -> tuple[np.ndarray, complex]:
    t = complex_array("template", template)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"template must be a non-empty 1-D array of complex plant values, got shape {t.shape}")
    if t.size > MAX_TEMPLATE_POINTS:
        raise ValueError(f"template has {t.size} points, more than MAX_TEMPLATE_POINTS = "
                         f"{MAX_TEMPLATE_POINTS}; reduce it to its Nichols boundary "
                         "(Template.boundaries) first")
    if not np.all(np.isfinite(t)):
        raise ValueError("template contains NaN or infinite values")
    if np.any(t == 0):
        raise ValueError(f"template[{int(np.argmax(t == 0))}] is 0; plant values must be nonzero")
    n = complex_array("nominal", nominal)
    if n.ndim != 0:
        raise ValueError(f"nominal must be a complex scalar, got shape {n.shape}")
    n = complex(n)
    if not np.isfinite(n) or n == 0:
        raise ValueError(f"nominal must be a finite nonzero complex value, got {n!r}")
    return t, n


def _check_positive(name: str, value: Any) -> float:
    if isinstance(value, (str, bytes, bool, np.bool_)) or np.iscomplexobj(value):
        raise ArgumentTypeError(f"{name} must be a real finite scalar > 0, got {short_repr(value)} "
                                f"({type(value).__name__})")
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentTypeError(f"{name} must be a real finite scalar > 0, got {short_repr(value)}") from None
    if v.ndim != 0 or not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a finite scalar > 0, got {short_repr(value)}")
    return float(v)


# --------------------------------------------------------------------------------------------
# closed-form forbidden intervals
# --------------------------------------------------------------------------------------------
def _db(x: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(x)


def _lg(x: np.ndarray) -> np.ndarray:
    # log10 without the factor 20: the hot kernels work in log10 units, converted to dB once
    with np.errstate(divide="ignore"):
        return np.log10(x)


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
        return _lg(w / den)  # den == 0 (w == 1, c >= 0): the ray never leaves, u = +inf


def _t_blob(w: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``|L/(1+L)| <= w`` with ``w > 1``: forbidden ``(log10 w/g, log10 w g/(w**2-1))`` with
    ``g = w |c| + sqrt(E)``, real and positive when ``c < 0`` and ``E > 0``; else (inf, inf)."""
    wc = w * c
    e = wc * wc + (1.0 - w * w)
    meets = (c < 0) & (e > 0)
    g_lg = _lg(np.sqrt(np.maximum(e, 0.0)) - wc)
    w_lg = _lg(w)
    lo = np.where(meets, w_lg - g_lg, np.inf)
    hi = np.where(meets, (w_lg - _lg(w * w - 1.0)) + g_lg, np.inf)
    return lo, hi


def _s_lower(w: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``|1/(1+L)| <= w`` with ``w < 1``: forbidden ``log10 x < h``; returns h.

    The positive root of ``x**2 + 2 c x + q``, ``q = 1 - 1/w**2 < 0``, is ``sqrt(F) - c``,
    ``F = c**2 - q``, written ``-q / (sqrt(F) + c)`` for ``c >= 0``.
    """
    q = 1.0 - 1.0 / (w * w)
    sf = np.sqrt(c * c - q)
    return _lg(np.where(c < 0, sf - c, -q / (sf + c)))


def _s_blob(w: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``|1/(1+L)| <= w`` with ``w >= 1``: forbidden ``(log10 q/h, log10 h)``, ``h = sqrt(F) - c``,
    when ``c < 0`` and ``F > 0``; else (inf, inf)."""
    q = 1.0 - 1.0 / (w * w)
    f = c * c - q
    hit = (c < 0) & (f > 0)
    h_lg = _lg(np.sqrt(np.maximum(f, 0.0)) - c)
    lo = np.where(hit, _lg(q) - h_lg, np.inf)
    hi = np.where(hit, h_lg, np.inf)
    return lo, hi


def _compact(start: np.ndarray, end: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Pack the valid (start, end) pairs of each row (already in ascending order) into
    (n_rows, n_max, 2), padded with empty intervals."""
    count = valid.sum(axis=-1)
    n_max = max(int(count.max(initial=0)), 1)
    out = np.empty((start.shape[0], n_max, 2))
    out[...] = _EMPTY
    rows, cols = np.nonzero(valid)
    slot = (np.cumsum(valid, axis=-1) - 1)[rows, cols]
    out[rows, slot, 0] = start[rows, cols]
    out[rows, slot, 1] = end[rows, cols]
    return out


def _allowed_from_forbidden(lo_db: np.ndarray, hi_db: np.ndarray) -> np.ndarray:
    """Complement of the union of open intervals (lo, hi) along the last axis.

    Empty intervals must be given as (inf, inf). Returns (n_rows, n_max, 2).
    """
    if lo_db.shape[-1] == 0:  # nothing forbidden
        return np.tile([[[-np.inf, np.inf]]], (lo_db.shape[0], 1, 1))
    if np.all(hi_db == np.inf):  # one-sided (classical upper) bound: allowed below min(lo)
        top = lo_db.min(axis=-1)
        return _compact(np.full((top.size, 1), -np.inf), top[:, None], (top > -np.inf)[:, None])
    if np.all(lo_db == -np.inf):  # one-sided (classical lower) bound: allowed above max(hi)
        bottom = hi_db.max(axis=-1)
        return _compact(bottom[:, None], np.full((bottom.size, 1), np.inf), (bottom < np.inf)[:, None])
    lo = np.sort(lo_db, axis=-1)
    hi = np.sort(hi_db, axis=-1)
    pad = np.full(lo.shape[:-1] + (1,), np.inf)
    start = np.concatenate([-pad, hi], axis=-1)
    end = np.concatenate([lo, pad], axis=-1)
    return _compact(start, end, start < end)


def _stack_rows(pieces: list[np.ndarray]) -> np.ndarray:
    """Concatenate (rows, k_i, 2) interval blocks along rows, padding to the widest."""
    width = max(p.shape[1] for p in pieces)
    return np.concatenate(
        [np.concatenate([p, np.tile(_EMPTY, (p.shape[0], width - p.shape[1], 1))], axis=1) for p in pieces]
    )


def _closed_loop_intervals(geometry: "_Geometry", phases: np.ndarray, spec: str, weight: float) -> np.ndarray:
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
    t_form = spec in _T_FORM
    one_sided = w <= 1.0 if t_form else w < 1.0
    idx_one, idx_two = np.flatnonzero(one_sided), np.flatnonzero(~one_sided)
    sl_one = slice(idx_one[0], idx_one[-1] + 1) if idx_one.size else slice(0, 0)
    sl_two = slice(idx_two[0], idx_two[-1] + 1) if idx_two.size else slice(0, 0)
    w_one, w_two = w[sl_one], w[sl_two]
    r_one, r_two = geometry.ratio_lg[sl_one], geometry.ratio_lg[sl_two]
    rows = max(1, _BLOCK // abs_p.size)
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
        pieces.append(_allowed_from_forbidden(lo, hi))
    return 20.0 * _stack_rows(pieces)  # log10 units -> dB (the padding stays +-inf)


def _one_sided(forbidden: tuple[np.ndarray, np.ndarray], t_form: bool) -> np.ndarray:
    """Allowed set of a single forbidden interval (edge, inf) [T] or (-inf, edge) [S] per row."""
    lo, hi = forbidden
    out = np.empty((lo.size, 1, 2))
    if t_form:
        out[:, 0, 0], out[:, 0, 1] = -np.inf, lo
    else:
        out[:, 0, 0], out[:, 0, 1] = hi, np.inf
    out[out[:, 0, 0] >= out[:, 0, 1]] = _EMPTY  # nothing allowed in this row
    return out


@dataclass(frozen=True)
class _Geometry:
    ratio_lg: np.ndarray  # log10 |P_i / P0|, shape (n_points,), points sorted by |P_i|
    cos_theta: np.ndarray  # cos arg(P_i / P0)
    sin_theta: np.ndarray
    abs_p: np.ndarray  # |P_i|, ascending


def _geometry(template: np.ndarray, nominal: complex) -> _Geometry:
    order = np.argsort(np.abs(template), kind="stable")
    t = template[order]
    rel = t / nominal
    theta = np.angle(rel)
    return _Geometry(_lg(np.abs(rel)), np.cos(theta), np.sin(theta), np.abs(t))


# --------------------------------------------------------------------------------------------
# public entry points
# --------------------------------------------------------------------------------------------
def bound(
    template: np.ndarray, nominal: complex, spec: str, weight: float, phases_deg: np.ndarray,
    disk_radius: float = 0.0,
) -> Bound:
    """Bound of a closed-loop magnitude specification at one frequency.

    Parameters
    ----------
    template : array_like
        Complex plant values at one frequency, shape (n_points,), nonzero and finite.
    nominal : complex
        Nominal plant value at that frequency (nonzero).
    spec : str
        One of ``"stability"`` (``|L/(1+L)| <= W``), ``"output_disturbance"``
        (``|1/(1+L)| <= W``), ``"input_disturbance"`` (``|P/(1+L)| <= W``),
        ``"control_effort"`` (``|G/(1+L)| <= W``), ``"sensor_noise"`` (``|L/(1+L)| <= W``).
    weight : float
        The bound W > 0 at this frequency (linear magnitude).
    phases_deg : array_like
        Strictly ascending phases of the nominal open loop, degrees within [-360, 0].
    disk_radius : float
        Unstructured multiplicative uncertainty on every template point: the plants
        ``P_i (1 + delta)``, ``|delta| <= disk_radius < 1``, all satisfy the bound (exact: the
        image of the disk against the spec's region in the L plane, one quadratic per point).

    Returns
    -------
    Bound
        Exact allowed magnitudes of the nominal open loop at each grid phase.

    Raises
    ------
    ValueError
        On an empty or non-finite template, a zero nominal, ``weight <= 0``, an unknown spec
        or phases out of range.
    """
    t, p0 = _check_template(template, nominal)
    if spec not in MAGNITUDE_KINDS:
        raise ValueError(f"spec must be one of {MAGNITUDE_KINDS}, got {spec!r}")
    w = _check_positive("weight", weight)
    phases = _check_phases(phases_deg)
    rho = _check_radius(disk_radius)
    geometry = _geometry(t, p0)
    exact = _closed_loop_exact(geometry, spec, w, rho)
    return Bound(spec, phases, exact(phases), exact=exact)


def _closed_loop_exact(geometry: "_Geometry", spec: str, weight: float,
                       rho: float = 0.0) -> Callable[[np.ndarray], np.ndarray]:
    """The closed form of one closed-loop spec as a function of the phases."""
    if rho > 0:
        return lambda ph: _disk_intervals(geometry, np.asarray(ph, dtype=float), spec, weight, rho)
    return lambda ph: _closed_loop_intervals(geometry, np.asarray(ph, dtype=float), spec, weight)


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
    t, p0 = _check_template(template, nominal)
    delta = _check_positive("delta_db", delta_db)
    phases = _check_phases(phases_deg)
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
        lo_db = _db(np.where(hit, np.maximum(m_lo, 0.0), np.inf))
        hi_db = _db(np.where(hit, m_hi, np.inf))
        pieces.append(_allowed_from_forbidden(lo_db, hi_db))
    return _stack_rows(pieces)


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
    t, p0 = _check_template(boundary, nominal)
    if t.size < 3:
        raise ValueError(f"boundary must have at least 3 points (a polygon), got {t.size}")
    phases = _check_phases(phases_deg)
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
    return Bound("enclosure", phases, _allowed_from_forbidden(lo_db, hi_db))


# --------------------------------------------------------------------------------------------
# all specs at all frequencies
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Infeasibility:
    """A frequency where no nominal open loop satisfies some specifications together.

    Attributes
    ----------
    omega : float
        Frequency in rad/s.
    specs : tuple of str
        Labels of the conflicting specifications (one label: infeasible on its own).
    reason : str
    """

    omega: float
    specs: tuple[str, ...]
    reason: str


@dataclass(frozen=True)
class BoundSet:
    """Bounds of several specifications at several frequencies.

    Attributes
    ----------
    omega : numpy.ndarray
        Frequencies, shape (n_omega,).
    phases_deg : numpy.ndarray
        The shared phase grid.
    labels : tuple of str
        One label per specification (``spec.label``).
    per_spec : tuple of tuple of (Bound or None)
        ``per_spec[j][k]``: bound of specification j at ``omega[k]``; None outside its band.
    combined : tuple of Bound
        Intersection of the active specifications at each frequency (everything allowed when
        none is active).
    infeasible : tuple of Infeasibility
        Frequencies where a specification, or a pair of them, or all of them together, allow
        no magnitude at any phase: no LTI controller can satisfy them there. At one frequency
        each closed-loop spec alone is always satisfiable (``|L/(1+L)|``-type specs by a small
        enough gain, ``|1/(1+L)|``-type ones by a large enough gain, tracking by a large gain),
        so the reports are conflicts between specs, e.g. a disturbance spec that needs more
        gain than the stability or control-effort spec allows wherever the template sits.
    """

    omega: np.ndarray
    phases_deg: np.ndarray
    labels: tuple[str, ...]
    per_spec: tuple[tuple[Bound | None, ...], ...]
    combined: tuple[Bound, ...]
    infeasible: tuple[Infeasibility, ...] = field(default=())

    @property
    def feasible(self) -> bool:
        """True when every frequency has a nonempty combined bound."""
        return all(b.feasible for b in self.combined)


def _template_columns(templates: Any, n_omega: int) -> list[np.ndarray]:
    pts = getattr(templates, "points", templates)
    if isinstance(pts, np.ndarray) and pts.ndim == 2:
        if pts.shape[1] != n_omega:
            raise ValueError(f"templates must have shape (n_points, n_omega={n_omega}), got {pts.shape}")
        return [pts[:, k] for k in range(n_omega)]
    cols = list(pts)
    if len(cols) != n_omega:
        raise ValueError(f"templates must hold one array per frequency ({n_omega}), got {len(cols)}")
    # single-frequency Templates (e.g. from templates.product(..., boundary=True)) or arrays
    return [np.asarray(c.points)[:, 0] if hasattr(c, "points") else np.asarray(c) for c in cols]


def _tracking_on_boundary(t: np.ndarray, p0: complex, delta_db: float, phases: np.ndarray) -> Bound:
    """Tracking bound of a large cloud from its boundary points, made safe by the enclosure
    bound (maximum-modulus principle: |T| is extreme on the boundary unless -1 is enclosed).

    This bounds the REGION the boundary encloses; :func:`tracking_bound` of the whole cloud is
    the exact bound of the samples themselves and, being near-linear now, is as cheap."""
    from .templates import nichols_boundary  # templates does not import bounds: no cycle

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


def _general_exact(t: np.ndarray, p0: complex, coeffs: tuple, weight: float,
                   rho: float) -> Callable[[np.ndarray], np.ndarray]:
    return lambda ph: general_intervals(t, p0, coeffs, weight, ph, rho)


def _radii(value: Any, omega: np.ndarray) -> np.ndarray:
    """Disk radius per frequency from None, a constant, an array (n_omega,) or a callable."""
    if value is None:
        return np.zeros(omega.size)
    raw = value(omega) if callable(value) else value
    r = np.broadcast_to(real_array("disk_radius", raw), omega.shape) if np.ndim(raw) <= 1 else np.asarray(raw)
    if r.shape != omega.shape or not np.all((r >= 0) & (r < 1)):
        raise ValueError(f"disk_radius must be in [0, 1), a constant or one per frequency {omega.shape}, "
                         f"got {short_repr(value)}")
    return np.asarray(r, dtype=float)


def _tracking_exact(track: Callable[..., Bound], t: np.ndarray, p0: complex,
                    delta: float) -> Callable[[np.ndarray], np.ndarray]:
    """The tracking computation used for a bound, as a function of (ascending, unique) phases."""
    return lambda ph: track(t, p0, delta, np.asarray(ph, dtype=float)).intervals


def bounds(
    templates: Any,
    nominal: Any,
    specs: Sequence[Any],
    omega: np.ndarray,
    phases_deg: np.ndarray,
    tracking_max_points: int = 200,
    disk_radius: Any = None,
) -> BoundSet:
    """Bounds of all specifications at all frequencies, their intersections, and conflicts.

    Parameters
    ----------
    templates : numpy.ndarray, sequence of arrays, or Template
        Plant values: complex (n_points, n_omega), one 1-D array (or single-frequency
        Template) per frequency, or an object with such a ``points`` attribute
        (:class:`trilayer.runtime.qft.templates.Template`).
    nominal : control.LTI, callable or array_like
        Nominal plant ``P0``: a python-control SISO system, a callable ``omega -> P0(j omega)``,
        or its complex values (n_omega,) at ``omega``.
    specs : sequence of spec objects
        From :mod:`trilayer.runtime.qft.specs`: each has ``kind`` (a closed-loop spec name or
        ``"tracking"``), ``label``, ``active(omega)``, and ``weight(omega)`` (closed-loop specs)
        or ``delta_db(omega)`` (tracking).
    omega : array_like
        Frequencies in rad/s, shape (n_omega,).
    phases_deg : array_like
        Phase grid in degrees within [-360, 0].
    tracking_max_points : int
        Tracking bounds cost O(n_points**2); templates with more points use their boundary
        (alpha shape on the Nichols plane, relative to the nominal) intersected with
        :func:`enclosure_bound`: exact for the region the boundary encloses (maximum-modulus
        principle), slightly more permissive than the raw cloud where interior samples stick
        out of the polygon between boundary samples. Relative phases are wrapped to
        (-180, 180] for this; a template whose relative phases span 180 degrees or more falls
        back to every pair (exact, O(n_points**2)).
    disk_radius : float, array_like, callable or None
        Unstructured multiplicative uncertainty around every template point, ``P_i (1 +
        delta)`` with ``|delta| <= rho(omega) < 1``: a constant, one radius per frequency
        ``(n_omega,)`` or a callable of omega. Default: the template's own ``disk_radius``
        attribute if it has one, else none. The closed-loop and general bounds account for it
        exactly (see :func:`bound`, :func:`general_intervals`); tracking bounds do not support
        it (ValueError): add points on each disk's boundary to the template instead.

    Returns
    -------
    BoundSet
        Bounds labelled with their frequency; conflicts reported as data in ``infeasible``.

    Examples
    --------
    >>> import control, numpy as np
    >>> from trilayer.runtime import qft
    >>> omega = np.array([1.0, 10.0])
    >>> plants = [control.tf([k], [1.0, 1.0]) for k in (1.0, 2.0, 4.0)]
    >>> points = np.array([[complex(np.squeeze(p(1j * w))) for w in omega] for p in plants])
    >>> bset = qft.bounds(points, plants[0], [qft.robust_stability(1.3)], omega, np.arange(-360.0, 0.1, 5.0))
    >>> len(bset.combined), bset.feasible
    (2, True)
    """
    w = check_omega(omega)
    values = np.ravel(np.asarray(nominal, dtype=complex)) if isinstance(nominal, (np.ndarray, list, tuple)) else nominal
    nom = nominal_response(values, w, "nominal")
    cols = _template_columns(templates, w.size)
    phases = _check_phases(phases_deg)
    specs = list(specs)
    for s in specs:
        if getattr(s, "kind", None) not in SPEC_KINDS:
            raise ValueError(f"specs must be spec objects with a known kind, got {s!r}")
    labels = tuple(s.label for s in specs)
    radii = _radii(getattr(templates, "disk_radius", None) if disk_radius is None else disk_radius, w)
    per_spec: list[list[Bound | None]] = [[] for _ in specs]
    combined: list[Bound] = []
    report: list[Infeasibility] = []
    everything = np.tile([[-np.inf, np.inf]], (phases.size, 1, 1))
    for k, om in enumerate(w):  # loop over frequencies; each step is vectorised over points x phases
        t, p0 = _check_template(cols[k], nom[k])
        geometry = _geometry(t, p0)
        active: list[Bound] = []
        for j, s in enumerate(specs):
            if not bool(s.active(om)):
                per_spec[j].append(None)
                continue
            if s.kind == "tracking" and radii[k] > 0:
                raise ValueError(f"specs: tracking bounds with disk uncertainty (disk_radius={radii[k]:g} at "
                                 f"omega={om:g}) are not supported; sample the disk boundaries into the template")
            if s.kind in GENERAL_KINDS:
                wt = _check_positive(f"weight of {s.label} at omega={om}", s.weight(om))
                coeffs = s.coefficients(om, t)
                exact = _general_exact(t, p0, coeffs, wt, float(radii[k]))
                b = Bound(s.kind, phases, exact(phases))
            elif s.kind == "tracking":
                delta = float(s.delta_db(om))
                track = _tracking_on_boundary if t.size > tracking_max_points else tracking_bound
                b = track(t, p0, delta, phases)
                exact = _tracking_exact(track, t, p0, delta)
            else:
                wt = _check_positive(f"weight of {s.label} at omega={om}", s.weight(om))
                exact = _closed_loop_exact(geometry, s.kind, wt, float(radii[k]))
                b = Bound(s.kind, phases, exact(phases))
            b = Bound(s.label, phases, b.intervals, float(om), exact)
            per_spec[j].append(b)
            active.append(b)
        total = Bound("all", phases, everything, float(om), lambda ph: np.tile([[[-np.inf, np.inf]]], (len(ph), 1, 1)))
        for b in active:
            total = total.intersect(b)
        combined.append(total.relabel("all", float(om)))
        report.extend(_conflicts(active, total, float(om)))
    return BoundSet(w, phases, labels, tuple(tuple(p) for p in per_spec), tuple(combined), tuple(report))


def _conflicts(active: list[Bound], total: Bound, omega: float) -> list[Infeasibility]:
    out = []
    for b in active:
        if not b.feasible:
            out.append(Infeasibility(omega, (b.spec,), "no open-loop magnitude at any phase satisfies it"))
    if out or total.feasible:
        return out
    pairs = []
    for a in range(len(active)):
        for c in range(a + 1, len(active)):
            if not active[a].intersect(active[c]).feasible:
                names = (active[a].spec, active[c].spec)
                pairs.append(Infeasibility(omega, names, "the two bounds do not overlap at any phase"))
    if pairs:
        return pairs
    return [Infeasibility(omega, tuple(b.spec for b in active), "each pair overlaps but all together allow nothing")]


# --------------------------------------------------------------------------------------------
# the general form |(A + B L)/(C + D L)| <= W, and disk (multiplicative) uncertainty
# --------------------------------------------------------------------------------------------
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
    lg1 = _lg(np.maximum(r1, 0.0))
    lg2 = _lg(np.maximum(r2, 0.0))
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
    lg_lin = _lg(np.where(lin > 0, lin, 1.0))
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
            cut = np.where(pos & ~empty, _lg(r0 / (rho * au)), np.inf)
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
    return 20.0 * _allowed_from_forbidden(lo[:, keep], hi[:, keep])


def _phase_blocks(phases: np.ndarray, n_points: int, rows_fn: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    rows = max(1, _BLOCK // max(1, n_points))
    pieces = [rows_fn(np.exp(1j * np.deg2rad(phases[start:start + rows]))[:, None])
              for start in range(0, phases.size, rows)]
    return _stack_rows(pieces)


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
    t, p0 = _check_template(template, nominal)
    w = _check_positive("weight", weight)
    rho = _check_radius(disk_radius)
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


def _check_radius(disk_radius: Any) -> float:
    rho = float(np.asarray(disk_radius, dtype=float)) if not isinstance(disk_radius, (str, bytes)) else np.nan
    if not (0.0 <= rho < 1.0):
        raise ValueError(f"disk_radius must lie in [0, 1) (a multiplicative disk), got {short_repr(disk_radius)}")
    return rho


def _disk_intervals(geometry: "_Geometry", phases: np.ndarray, kind: str, weight: float, rho: float) -> np.ndarray:
    q = 10.0 ** geometry.ratio_lg * (geometry.cos_theta + 1j * geometry.sin_theta)
    return _phase_blocks(phases, q.size, lambda e: _forbidden_to_allowed(
        _disk_forbidden(kind, e * q, geometry.abs_p, weight, rho)))
