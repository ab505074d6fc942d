# Over 600 lines because: the LP first cut and the refinement share the bound table and merit function.
"""Automatic QFT loop shaping on Horowitz bounds.

.bounds.Bound`): at each design frequency the allowed nominal open-loop magnitudes per phase.
It runs

1. a *sequential linear programme* in the spirit of Chait, Chen and Hollot (fixed poles, the
   numerator coefficients as LP variables, ``scipy.optimize.linprog``). Convexification: at each
   design frequency the nominal loop ``L0 = P0 N / D`` (linear in the coefficients of ``N``) is
   kept in a phase sector of +-``sector_deg`` around its current phase (two half-planes through
   the origin), and in one magnitude interval ``[lo, hi]`` allowed at every grid phase of the
   sector (the one nearest the current magnitude). ``|L0| >= lo`` is replaced by the chord
   ``Re(L0 e^{-j phi_c}) >= lo`` and ``|L0| <= hi`` by four inscribed chords of the arc: a
   polygon *inside* the allowed region, so an LP solution without slack satisfies the bound at
   the sampled phases. The magnitude rows carry one slack per frequency (an elastic LP, always
   feasible from a violating start); the objective is an L1 proxy of the cost of feedback
   (``|G(j w)| <= t_q`` by outer octagons at 20 frequencies beyond the last bound, minimising
   ``sum t_q dw``) plus a penalty on the slacks. A step is accepted when it lowers
   the merit function ``log10(cost) + 10 sum(v) + sum(v**2)`` (``v`` the margin shortfalls in
   dB) and keeps the nominal loop stable; otherwise the sector is halved (a trust region).
   Right half-plane zeros of the LP numerator are reflected into the left half-plane;
2. a *local refinement* (from the LP result, the seed and deterministic perturbations) over
   the gain, poles and zeros of the controller in log coordinates (zeta as a logit), inside a
   search box (corner frequencies within a factor 100 of the design band, damping ratios in
   [0.005, 0.995], the gain within e^25 of its start: no degenerate controllers), on the
   vectorised merit of :mod:`~trilayer.runtime.qft.merit` (many candidates per numpy call):
   an SQP with batched finite-difference Jacobians (kept where it lowers the merit), then a
   Nelder-Mead polish of the same merit function. The stability barrier works for every plant
   kind: the Nyquist count of the nominal loop on a fixed dense grid, graded by the spectral
   abscissa (rational plants) or the adaptive Nyquist count (callable plants) where the
   count says unstable or cannot resolve the curve;
3. an exact *verification* with ``Bound.allows`` at every design frequency, the last
   (high-frequency) bound on a dense grid above the last design frequency (failures there are
   added to the design frequencies and the loop is reshaped, ``dense_rounds``), the given
   closed-loop ``specs`` on the nominal loop on a dense grid, and nominal closed-loop stability
   (:func:`~trilayer.runtime.qft.stability.closed_loop_stability`) with a damping floor
   (``min_damping``). ``feasible`` means all of these hold; the result is never worse than the
   gain-scanned seed.

Margins between grid phases follow the rule of ``Bound.allows`` (a phase between two grid
phases takes the smaller margin of the two). The highest-frequency bound is also enforced at
multiples of the last design frequency (``extend_last``), QFT's high-frequency bound.

The cost of feedback is ``sqrt(int |G(j w)|^2 dw / w_last)`` over ``[w_last, 1e4 w_last]``
(``w_last`` the highest design frequency): the sensor-noise power the controller passes to the
plant input beyond the last bound, so it charges both high-frequency gain and bandwidth (a
plateau ``g`` up to a pole at ``w_p`` costs about ``g sqrt(2 w_p / w_last)``). The asymptotic
gain ``|lim s**e G(s)|`` alone can be lowered by pushing zeros out to infinity; it is reported
as ``Controller.high_frequency_gain``.

Limits: between the design frequencies the bounds are not known here (only the nominal loop
is checked there, against ``specs``), so a finished design must be checked on a
dense sampling of the family (:mod:`trilayer.runtime.qft.checks`) and design frequencies
added where it fails. ``blocking`` names the bounds the best controller found still violates;
it proves infeasibility only where a bound allows nothing at any phase (margin ``-inf``).
The state-space realisation is exact in its poles; its frequency response carries the
unavoidable cancellation error ``~ eps |G(inf)| / |G(j omega)|`` of a biproper controller
with a large high- to low-frequency gain ratio (the factored :meth:`Controller.at_omega` has
none).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence
from typing import Any

import control
import numpy as np
import scipy.optimize

from .checks import check_frequency_specs
from .controller import Controller
from .elements import ComplexPole, ComplexZero, Element, Gain, Integrator, Notch, RealPole, RealZero, SecondOrder
from .realisation import series, state_space_arrays, unity_feedback_matrix, well_scaled_realisation
from .merit import (LoopMerit, ParametricController, damping_floor, nyquist_grid, origin_poles_of, rhp_poles_of, sqp_refine,
                    winding_count)
from .stability import closed_loop_stability
from .validation import check_real, complex_array, nominal_response, real_array, zeros_poles_gain

__all__ = [
    "bound_margins",
    "LoopShapeResult",
    "default_structure",
    "feedback_cost",
    "shape_loop",
]

# --------------------------------------------------------------------------------------------
# bounds as a table of allowed magnitude intervals
# --------------------------------------------------------------------------------------------
_CAP_DB = 120.0  # margins are clipped to +-_CAP_DB (an unbounded interval has infinite margin)


@dataclasses.dataclass(frozen=True)
class _BoundTable:
    """All bounds of a design, one (intersected) bound per design frequency, stacked."""

    omega: np.ndarray  # (n_f,)
    phases: np.ndarray  # (n_p,) ascending
    lo: np.ndarray  # (n_f, n_p, n_i) dB, empty intervals have lo > hi
    hi: np.ndarray
    bounds: tuple  # the intersected Bound objects, one per frequency
    labels: tuple  # spec names per frequency
    components: tuple = ()  # per frequency: the original bounds that were intersected

    def margins(self, loop: np.ndarray, smooth: bool = False) -> np.ndarray:
        """Signed distance in dB of the nominal loop values ``loop[..., i]`` (at ``omega[i]``)
        to the edge of the allowed region: > 0 inside, < 0 outside (the distance to the
        nearest allowed interval). Between two grid phases the smaller of the two margins is
        taken, so a positive margin never claims more than the grid computed. ``smooth``:
        linear interpolation in phase between the two instead (continuous in the loop value:
        the optimiser's constraints; the verdict never uses it)."""
        with np.errstate(divide="ignore"):
            mag_raw = 20.0 * np.log10(np.abs(loop))
        mag = np.clip(mag_raw, -1e6, 1e6)  # keeps inf - inf out of the interval arithmetic
        ph = np.degrees(np.angle(loop))
        grid = self.phases
        ph = grid[0] + np.mod(ph - grid[0], 360.0)  # into [grid0, grid0 + 360)
        n_p = grid.size
        j = np.clip(np.searchsorted(grid, ph, side="right") - 1, 0, n_p - 1)
        on_grid = np.abs(ph - grid[j]) <= 1e-9
        # the same neighbour rule as Bound.allows: the wrap-around pair counts as neighbours
        # when its gap is no wider than the widest gap inside the grid
        wrap_gap = grid[0] + 360.0 - grid[-1]
        spacing = np.max(np.diff(grid)) if n_p > 1 else 0.0
        cyclic = 0.0 < wrap_gap <= spacing * (1 + 1e-12)
        k = np.where(on_grid, j, j + 1)
        beyond = k >= n_p
        k = np.where(beyond, 0, k)  # between the last grid phase and the first one + 360
        f = np.broadcast_to(np.arange(self.omega.size), mag.shape)
        m_j = np.clip(self._signed(f, j, mag), -_CAP_DB, _CAP_DB)
        m_k = np.clip(self._signed(f, k, mag), -_CAP_DB, _CAP_DB)
        if smooth:
            gap = np.mod(grid[k] - grid[j], 360.0)
            t = np.where(gap > 0, np.mod(ph - grid[j], 360.0) / np.where(gap > 0, gap, 1.0), 0.0)
            m = (1.0 - t) * m_j + t * m_k
        else:
            m = np.minimum(m_j, m_k)
        if not cyclic:
            m = np.where(beyond & ~on_grid, -_CAP_DB, m)
        m = np.where(np.isnan(mag_raw), -_CAP_DB, m)
        return np.clip(m, -_CAP_DB, _CAP_DB)

    def exact_margins(self, loop: np.ndarray) -> np.ndarray:
        """:meth:`margins` from each bound's own ``margin_db`` (exact at any phase for bounds
        with a closed form, the grid rule otherwise): the sign agrees with ``Bound.allows``.
        One call per frequency, vectorised over the leading axes."""
        loop = np.asarray(loop, complex)
        out = np.full(loop.shape, -_CAP_DB)
        ok = np.isfinite(loop) & (loop != 0)
        with np.errstate(divide="ignore"):
            mag = np.where(ok, 20.0 * np.log10(np.where(ok, np.abs(loop), 1.0)), 0.0)
        ph = np.degrees(np.angle(loop))
        for f, b in enumerate(self.bounds):
            if not hasattr(b, "margin_db"):  # a Bound-like object without it: the grid rule
                out[..., f] = self.margins(loop)[..., f]
                continue
            out[..., f] = np.where(ok[..., f], b.margin_db(ph[..., f], mag[..., f]), -_CAP_DB)
        return np.clip(np.nan_to_num(out, nan=-_CAP_DB, neginf=-_CAP_DB), -_CAP_DB, _CAP_DB)

    def _signed(self, f: np.ndarray, j: np.ndarray, mag: np.ndarray) -> np.ndarray:
        # empty (padding) intervals [+inf, -inf] give -inf, so no mask is needed
        lo, hi = self.lo[f, j], self.hi[f, j]  # (..., n_i)
        return np.max(np.minimum(mag[..., None] - lo, hi - mag[..., None]), axis=-1)

    def allowed(self, loop: np.ndarray) -> np.ndarray:
        """Exact check with each bound's own ``allows`` (one call per design frequency)."""
        mag = 20.0 * np.log10(np.abs(loop))
        ph = np.degrees(np.angle(loop))
        ph = np.mod(ph, 360.0) - 360.0  # the bounds' convention: phases in [-360, 0]
        return np.array([bool(np.all(b.allows(p, m))) for b, p, m in zip(self.bounds, ph, mag)])


def _as_bound_list(bounds: Any) -> list[Any]:
    """A BoundSet (its per-specification bounds) or a sequence of Bounds -> list of Bounds."""
    if hasattr(bounds, "per_spec") and hasattr(bounds, "combined"):
        out = [b for row in bounds.per_spec for b in row if b is not None]
        return out if out else list(bounds.combined)
    if isinstance(bounds, (str, bytes)) or not hasattr(bounds, "__iter__"):
        raise TypeError(f"bounds must be a BoundSet or a sequence of Bound, got {bounds!r}")
    return list(bounds)


def _bound_table(bounds: Any) -> _BoundTable:
    bounds = _as_bound_list(bounds)
    if not bounds:
        raise ValueError("bounds must contain at least one Bound")
    for i, b in enumerate(bounds):
        for attr in ("omega", "phases_deg", "intervals", "allows", "intersect"):
            if not hasattr(b, attr):
                raise TypeError(f"bounds[{i}] has no attribute {attr!r}: expected a qft Bound")
        if b.omega is None:
            raise ValueError(
                f"bounds[{i}] ({b.spec}) has no frequency: use Bound.with_omega(omega) or "
                "qft.bounds(...), which labels its bounds"
            )
    omegas = np.array([float(b.omega) for b in bounds])
    if not np.all(np.isfinite(omegas)) or np.any(omegas <= 0):
        raise ValueError(f"bound frequencies must be finite and > 0, got {omegas}")
    order = np.argsort(omegas, kind="stable")
    groups: list[list[Any]] = []
    for i in order:
        if groups and np.isclose(float(groups[-1][0].omega), omegas[i], rtol=1e-9):
            groups[-1].append(bounds[i])
        else:
            groups.append([bounds[i]])
    merged, labels = [], []
    for g in groups:
        b = g[0]
        for other in g[1:]:
            b = b.intersect(other)
        merged.append(b)
        labels.append("+".join(str(x.spec) for x in g))
    phases = np.asarray(merged[0].phases_deg, float)
    for b in merged[1:]:
        if np.asarray(b.phases_deg).shape != phases.shape or not np.allclose(b.phases_deg, phases):
            raise ValueError("all bounds must share one phase grid (phases_deg)")
    n_i = max(np.asarray(b.intervals).shape[1] for b in merged)
    lo = np.full((len(merged), phases.size, n_i), np.inf)
    hi = np.full((len(merged), phases.size, n_i), -np.inf)
    for f, b in enumerate(merged):
        iv = np.asarray(b.intervals, float)
        lo[f, :, : iv.shape[1]] = iv[..., 0]
        hi[f, :, : iv.shape[1]] = iv[..., 1]
    om = np.array([float(b.omega) for b in merged])
    return _BoundTable(om, phases, lo, hi, tuple(merged), tuple(labels),
                       tuple(tuple(g) for g in groups))


def _extend_table(table: _BoundTable, factors: Sequence[float]) -> _BoundTable:
    """Repeat the highest-frequency bound at ``omega_last * factor``: beyond the last design
    frequency the template of a strictly proper family stops changing shape (QFT's
    high-frequency bound), and this keeps the optimiser from hiding gain above the last bound."""
    given = real_array("extend_last", factors).ravel()
    if not np.all(np.isfinite(given)):
        raise ValueError(f"extend_last: expected finite factors of the last design frequency, got {given!r}")
    f = np.sort(given[given > 1.0])
    if f.size == 0:
        return table
    w_new = table.omega[-1] * f
    last = table.bounds[-1]
    rep = lambda a: np.concatenate([a, np.repeat(a[-1:], f.size, axis=0)])  # noqa: E731
    return _BoundTable(
        np.concatenate([table.omega, w_new]), table.phases, rep(table.lo), rep(table.hi),
        table.bounds + tuple(last.with_omega(float(w)) for w in w_new),
        table.labels + tuple(f"{table.labels[-1]} (extended)" for _ in w_new),
        table.components + tuple(table.components[-1] for _ in w_new),
    )


def _nearest_rows(base: _BoundTable, omega: np.ndarray) -> np.ndarray:
    """Row of ``base`` whose frequency is nearest (in log frequency) to each ``omega``; above
    the last design frequency the last row (QFT's high-frequency bound)."""
    lw = np.log(base.omega)
    j = np.clip(np.searchsorted(lw, np.log(omega)), 1, max(lw.size - 1, 1))
    if lw.size == 1:
        return np.zeros(omega.shape, int)
    left = np.log(omega) - lw[j - 1] <= lw[j] - np.log(omega)
    rows = np.where(left, j - 1, j)
    return np.where(omega >= base.omega[-1], lw.size - 1, rows)


def _rows_at(base: _BoundTable, omega: np.ndarray, rows: np.ndarray, tag: str) -> _BoundTable:
    """A table whose row ``i`` is ``base``'s row ``rows[i]`` placed at ``omega[i]``."""
    return _BoundTable(
        omega, base.phases, base.lo[rows], base.hi[rows],
        tuple(base.bounds[r].with_omega(float(w)) for r, w in zip(rows, omega)),
        tuple(f"{base.labels[r]} ({tag})" for r in rows),
        tuple(base.components[r] for r in rows),
    )


def _merge_tables(first: _BoundTable, second: _BoundTable) -> _BoundTable:
    """Rows of both tables, sorted by frequency."""
    order = np.argsort(np.concatenate([first.omega, second.omega]), kind="stable")
    n_i = max(first.lo.shape[2], second.lo.shape[2])

    def pad(a: np.ndarray, fill: float) -> np.ndarray:
        out = np.full(a.shape[:2] + (n_i,), fill)
        out[..., : a.shape[2]] = a
        return out

    lo = np.concatenate([pad(first.lo, np.inf), pad(second.lo, np.inf)])[order]
    hi = np.concatenate([pad(first.hi, -np.inf), pad(second.hi, -np.inf)])[order]
    pick = lambda a, b: tuple((tuple(a) + tuple(b))[i] for i in order)  # noqa: E731
    return _BoundTable(np.concatenate([first.omega, second.omega])[order], first.phases, lo, hi,
                       pick(first.bounds, second.bounds), pick(first.labels, second.labels),
                       pick(first.components, second.components))


#: Points per decade of the dense verification grid of :func:`shape_loop`.
DENSE_PER_DECADE = 200
#: The dense verification grid ends this factor above the highest design frequency.
DENSE_SPAN = 1e6


def _dense_table(base: _BoundTable) -> tuple[_BoundTable, _BoundTable]:
    """The bounds of the dense verification of :func:`shape_loop` above the last design
    frequency, up to ``DENSE_SPAN`` times it: the last bound (all its specifications), QFT's
    high-frequency bound. Two tables on one grid (a frequency passes if the nominal loop
    satisfies either); here both are the same."""
    top = float(base.omega[-1])
    n = int(math.ceil(DENSE_PER_DECADE * math.log10(DENSE_SPAN))) + 1
    w_hi = top * np.geomspace(1.0, DENSE_SPAN, n)[1:]
    table = _rows_at(base, w_hi, np.full(w_hi.shape, base.omega.size - 1), "dense")
    return table, table


def bound_margins(bounds: Sequence[Any], loop_values: Any) -> np.ndarray:
    """Margins in dB of nominal open-loop values against bounds.

    Parameters
    ----------
    bounds : sequence of Bound
        Bounds (several at one frequency are intersected), sorted by frequency internally.
    loop_values : array_like of complex, shape (..., n_frequencies)
        ``L0(j omega_i)`` at the distinct bound frequencies in ascending order.

    Returns
    -------
    numpy.ndarray
        Signed margin per frequency: > 0 allowed (distance to the nearest edge of the allowed
        interval, dB), < 0 forbidden (distance to the nearest allowed interval), clipped to
        +-120 dB. From each bound's ``Bound.margin_db``: exact at any phase for bounds that
        carry their closed form, so the sign agrees with ``Bound.allows``.
    """
    table = _bound_table(bounds)
    lv = complex_array("loop_values", loop_values)
    if not np.all(np.isfinite(lv)):
        raise ValueError("loop_values: contains NaN or inf; a margin cannot be measured there")
    if lv.shape[-1:] != table.omega.shape:
        raise ValueError(
            f"loop_values must end with the {table.omega.size} bound frequencies, got {lv.shape}"
        )
    return table.exact_margins(lv)


# --------------------------------------------------------------------------------------------
# automatic loop shaping
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class LoopShapeResult:
    """Outcome of :func:`shape_loop`.

    Attributes
    ----------
    controller : Controller
        Best controller found (also when infeasible: the least violating one).
    feasible : bool
        Every bound is satisfied (checked with ``Bound.allows``) and the nominal loop is stable.
    stable : bool
        Nominal closed-loop stability of the returned controller.
    omega : numpy.ndarray
        Design frequencies (ascending, distinct).
    margins_db : numpy.ndarray
        Bound margin per design frequency (> 0 satisfied).
    active : tuple of (float, str, float)
        ``(omega, spec, margin_db)`` of the bounds that limit the design (margin below
        ``active_db``).
    blocking : tuple of (float, str, float)
        ``(omega, spec, margin_db)`` of violated bounds (empty when feasible). Frequencies whose
        bound allows nothing at any phase are listed with margin ``-inf``.
    cost : float
        Cost of feedback ``sqrt(int |G(j w)|^2 dw / w_last)`` over ``[w_last, 1e4 w_last]``
        (``w_last`` the highest design frequency): gain and bandwidth beyond the last bound.
    history : tuple of (str, float, float)
        ``(stage, cost, worst margin dB)`` after each stage.
    message : str
        Human-readable summary.
    verified_omega : numpy.ndarray
        Every frequency (rad/s) at which the verdict checked the nominal loop: the design
        frequencies (``Bound.allows``), the dense high-frequency tail (the last bound) and the
        dense grids of the nominal ``specs`` check, sorted and distinct.
    """

    controller: Controller
    feasible: bool
    stable: bool
    omega: np.ndarray
    margins_db: np.ndarray
    active: tuple
    blocking: tuple
    cost: float
    history: tuple
    message: str
    verified_omega: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))


def default_structure(
    omega_min: float,
    omega_max: float,
    *,
    n_poles: int | None = None,
    n_zeros: int | None = None,
    integrator: bool | None = None,
    plant: Any = None,
) -> Controller:
    """A seed controller: gain, optional integrator, real zeros spread over the design band and
    real poles above it, chosen from the plant when it is given.

    Parameters
    ----------
    omega_min, omega_max : float
        Design frequency band (rad/s).
    n_poles, n_zeros : int, optional
        Numbers of real poles (besides the integrator) and real zeros. Default from the plant:
        one lead zero per order of the plant's relative degree beyond one (at least one, at
        most two), one more for an integrator; as many poles as zeros plus one (a strictly
        proper loop rolls off beyond the last bound), plus one when the plant has a lightly
        damped pole (damping < 0.1: gain stabilisation of the mode). Without a plant: 2 and 1.
    integrator : bool, optional
        Include ``1/s``. Default: only when the plant has no pole at the origin (a type-1
        plant already rejects constant disturbances); True without a plant.
    plant : control.LTI or callable, optional
        The nominal plant (or ``omega -> P0(j omega)``): its type and relative degree are read
        from its poles (python-control systems) or from the slope of ``|P0|`` three decades
        outside the design band (callables).

    Returns
    -------
    Controller

    Examples
    --------
    >>> import control
    >>> from trilayer.runtime import qft
    >>> P = control.tf([1.0], [1.0, 1.0, 0.0])  # type 1, relative degree 2
    >>> [type(e).__name__ for e in qft.default_structure(0.1, 10.0, plant=P).elements]
    ['Gain', 'RealZero', 'RealPole', 'RealPole']
    """
    lo = check_real("omega_min", omega_min, positive=True)
    hi = check_real("omega_max", omega_max, positive=True)
    if hi <= lo:
        raise ValueError(f"omega_max must exceed omega_min, got {omega_min!r}, {omega_max!r}")
    kind, rel, light = _plant_shape(plant, lo, hi) if plant is not None else (0, 1, False)
    if integrator is None:
        integrator = kind == 0
    if n_zeros is None:
        n_zeros = min(max(rel - 1, 1), 2) + (1 if integrator and plant is not None else 0)
    if n_poles is None:
        n_poles = (n_zeros + 1 + (1 if light else 0)) if plant is not None else 2
    for name, v in (("n_poles", n_poles), ("n_zeros", n_zeros)):
        if not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"{name} must be an integer >= 0, got {v!r}")
    if n_zeros > n_poles + (1 if integrator else 0):
        raise ValueError("n_zeros must not exceed the number of poles (proper controller)")
    els: list[Element] = [Gain(1.0)]
    if integrator:
        els.append(Integrator(1))
    els += [RealZero(float(w)) for w in np.geomspace(lo, hi, n_zeros + 2)[1:-1]] if n_zeros else []
    els += [RealPole(float(w)) for w in np.geomspace(hi, 10 * hi, n_poles)] if n_poles else []
    return Controller(tuple(els))


def _plant_shape(plant: Any, lo: float, hi: float) -> tuple[int, int, bool]:
    """(type, relative degree, has a lightly damped pole) of a nominal plant."""
    if isinstance(plant, control.LTI):
        z, p, _ = zeros_poles_gain(plant, "plant", proper=False)
        scale = max(1.0, float(np.abs(p).max())) if p.size else 1.0
        at0 = np.abs(p) <= 1e-10 * scale
        kind = int(at0.sum()) - int(np.sum(np.abs(z) <= 1e-10 * scale))
        wn = np.abs(p[~at0])
        light = bool(np.any((wn > 0) & (np.abs(p[~at0].real) < 0.1 * wn)))
        return max(kind, 0), int(p.size - z.size), light
    if not callable(plant):
        raise TypeError(f"plant: expected a python-control system or a callable omega -> P0(j omega), "
                        f"got {type(plant).__name__}")
    w = np.array([lo * 1e-4, lo * 1e-3, hi * 1e3, hi * 1e4])
    mag = np.abs(nominal_response(plant, w))
    slope = np.log10(mag[[1, 3]] / mag[[0, 2]])  # decades of |P| per decade of omega
    return max(int(round(-slope[0])), 0), max(int(round(-slope[1])), 0), False


def feedback_cost(controller: Controller, omega_last: float) -> float:
    """Cost of feedback: gain and bandwidth of the controller beyond the last bound.

    Parameters
    ----------
    controller : Controller
    omega_last : float
        Highest design frequency (rad/s).

    Returns
    -------
    float
        ``sqrt(int |G(j w)|^2 dw / omega_last)`` over ``[omega_last, 1e4 omega_last]``
        (trapezoid rule on 161 log-spaced points): the sensor-noise power the controller passes
        to the plant input beyond the last bound, relative to a band of width ``omega_last``.
    """
    w_l = check_real("omega_last", omega_last, positive=True)
    w = _cost_grid(w_l)
    return _cost_from_values(controller.at_omega(w), w, w_l)


def _cost_grid(omega_last: float) -> np.ndarray:
    """The 161 log-spaced frequencies of :func:`feedback_cost` over ``[w_last, 1e4 w_last]``."""
    return omega_last * np.geomspace(1.0, 1e4, 161)


def _cost_from_values(g: np.ndarray, w: np.ndarray, omega_last: float) -> float:
    """:func:`feedback_cost` from the controller's values ``g`` on ``_cost_grid``."""
    g2 = np.abs(g) ** 2
    return float(math.sqrt(np.sum(0.5 * (g2[1:] + g2[:-1]) * np.diff(w)) / omega_last))


def _closed_loop_poles(ctrl: tuple[np.ndarray, ...], plant: tuple[np.ndarray, ...]) -> np.ndarray:
    a = unity_feedback_matrix(series(ctrl, plant))
    return np.linalg.eigvals(a) if a.size else np.zeros(0, complex)


class _Problem:
    """Bounds, nominal plant and the fixed parts of a design, with fast loop evaluation."""

    def __init__(self, table: _BoundTable, plant: Any, margin_db: float, cost_from: float,
                 p_rhp: int = 0, p_origin: int = 0):
        self.table = table
        self.scores: dict[Controller, tuple[float, float]] = {}  # _score of controllers seen
        self.omega_last = cost_from  # the cost of feedback is measured from here on
        self.plant = plant
        if not (isinstance(plant, control.LTI) or callable(plant)):
            raise TypeError(f"plant: expected a python-control SISO system or a callable omega -> P0(j omega) "
                            f"(loop shaping evaluates P0 beyond the bound frequencies and checks nominal "
                            f"stability), got {type(plant).__name__}")
        self.p0 = nominal_response(plant, table.omega)
        self.margin_db = margin_db
        rational = isinstance(plant, control.LTI)
        self.plant_ss = state_space_arrays(plant, "plant") if rational else None

        self.w_cost = _cost_grid(cost_from)
        self.w_eval = np.concatenate([table.omega, self.w_cost])
        # the barrier's Nyquist count: open-loop poles of the plant in the right half-plane and
        # at the origin (rational plants: from the realisation; callable plants: as given)
        if rational:
            poles = np.linalg.eigvals(self.plant_ss[0]) if self.plant_ss[0].size else np.zeros(0, complex)
            scale = max(1.0, float(np.abs(poles).max())) if poles.size else 1.0
            at0 = np.abs(poles) <= 1e-10 * scale
            self.p_origin = int(at0.sum())
            self.p_rhp = int(np.sum((poles.real > 0) & ~at0))
            zeros = np.atleast_1d(control.zeros(plant)) if poles.size else np.zeros(0, complex)
        else:
            poles = zeros = None
            self.p_rhp, self.p_origin = int(p_rhp), int(p_origin)
        self.w_nyq = nyquist_grid(table.omega, poles, zeros)
        self.zeta_min = damping_floor(poles)
        self.p0_nyq = nominal_response(plant, self.w_nyq)

    def merit_for(self, ctrl: Controller, fixed: Sequence[int]) -> LoopMerit:
        """The vectorised merit of the free parameters of ``ctrl``."""
        param = ParametricController(ctrl, fixed, (float(self.table.omega.min()), float(self.omega_last)),
                                     self.zeta_min)
        w_min = float(self.table.omega.min())

        def exact_unstable(x: np.ndarray) -> float:
            c = param.build(x)
            if self.plant_ss is not None:
                alpha = self.spectral_abscissa(c)
                return 0.0 if alpha < -1e-9 * w_min else max(alpha / w_min, 1e-3)
            try:
                rep = closed_loop_stability(self.plant, c, plant_unstable_poles=self.p_rhp,
                                            plant_origin_poles=self.p_origin)
            except ValueError:  # marginal: the Nyquist plot passes through -1
                return 1e-3
            return float(rep.unstable[0])

        return LoopMerit(param, self.table.margins, lambda loop: self.table.margins(loop, smooth=True), self.p0, self.table.omega, self.w_cost, self.omega_last,
                         self.w_nyq, self.p0_nyq, self.p_rhp + rhp_poles_of(ctrl),
                         self.p_origin + origin_poles_of(ctrl), self.margin_db, exact_unstable)

    def margins(self, ctrl: Controller) -> np.ndarray:
        """Exact margins (each bound's ``margin_db``) of the nominal loop with ``ctrl``."""
        return self.table.exact_margins(self.p0 * ctrl.at_omega(self.table.omega))

    def cost(self, ctrl: Controller) -> float:
        return feedback_cost(ctrl, self.omega_last)

    def margins_and_cost(self, ctrl: Controller) -> tuple[np.ndarray, float]:
        """:meth:`margins` and :meth:`cost` from one evaluation of the controller."""
        g = ctrl.at_omega(self.w_eval)
        n = self.table.omega.size
        return (self.table.margins(self.p0 * g[:n]),
                _cost_from_values(g[n:], self.w_cost, self.omega_last))

    def stable_gains(self, ctrl: Controller, factors: np.ndarray) -> np.ndarray:
        """Nominal stability of ``factor * ctrl`` for many factors at once: batched eigenvalues
        for rational plants, the Nyquist count on the barrier grid for callable plants."""
        if self.plant_ss is None:
            base = self.p0_nyq * ctrl.at_omega(self.w_nyq)
            n_cw, resolved = winding_count(1.0 + factors[:, None] * base[None, :],
                                           self.p_origin + origin_poles_of(ctrl))
            return resolved & (n_cw + self.p_rhp + rhp_poles_of(ctrl) == 0)
        a, b, c, d = series(well_scaled_realisation(ctrl), self.plant_ss)
        den = 1.0 + factors[:, None, None] * d[0, 0]
        acl = a[None] - factors[:, None, None] * (b @ c)[None] / den
        p = np.linalg.eigvals(acl)
        return np.all(p.real < -1e-9 * np.maximum(1.0, np.abs(p)), axis=1) & (den[:, 0, 0] != 0)

    def spectral_abscissa(self, ctrl: Controller) -> float | None:
        """Largest real part of the nominal closed-loop poles (rational plants)."""
        if self.plant_ss is None:
            return None
        try:
            with warnings.catch_warnings():  # an extreme candidate's realisation may overflow
                warnings.simplefilter("ignore", RuntimeWarning)
                p = _closed_loop_poles(well_scaled_realisation(ctrl), self.plant_ss)
        except (ValueError, np.linalg.LinAlgError):
            return math.inf
        if not np.all(np.isfinite(p)):
            return math.inf
        return float(np.max(p.real)) if p.size else -math.inf

    def fast_stable(self, ctrl: Controller) -> bool | None:
        if self.plant_ss is None:
            return None
        try:
            p = _closed_loop_poles(well_scaled_realisation(ctrl), self.plant_ss)
        except (ValueError, np.linalg.LinAlgError):
            return False
        return bool(np.all(p.real < -1e-9 * np.maximum(1.0, np.abs(p))))


def _scan_gain(prob: _Problem, ctrl: Controller) -> Controller:
    """Re-set the Bode gain of a seed that violates its bounds: of 481 gains (1e-8..1e8 times
    the current one), those with the best worst-case margin (margins saturated at 3 dB, so that
    excess margin at low frequency does not drive the gain up; stable gains first for rational
    plants), the one nearest to the current gain. A seed that meets its bounds is kept."""
    if prob.margins(ctrl).min() >= prob.margin_db and prob.fast_stable(ctrl) is not False:
        return ctrl
    base = prob.p0 * ctrl.at_omega(prob.table.omega) / ctrl.bode_gain
    factor = np.geomspace(1e-8, 1e8, 481)
    k = factor * ctrl.bode_gain
    worst = np.minimum(prob.table.margins(k[:, None] * base), 3.0).min(axis=1)
    stable = prob.stable_gains(ctrl, factor)
    score = worst + np.where(stable, 0.0, -1e3)
    ok = np.flatnonzero(score >= prob.margin_db)  # meets every bound with the safety margin
    good = ok if ok.size else np.flatnonzero(score >= score.max() - 1e-9)
    best = k[good[np.argmin(np.abs(np.log(factor[good])))]]
    return _merge_gains(ctrl).replace(0, Gain(float(best)))


def _sector_interval(table: _BoundTable, f: int, centre: float, half: float, mag: float,
                     margin: float) -> tuple[float, float] | None:
    """A magnitude interval (dB) allowed at every grid phase of the sector
    ``centre +- half`` at frequency ``f``, the one nearest to ``mag``."""
    grid = table.phases
    rel = np.mod(grid - (centre - half), 360.0)
    inside = np.flatnonzero(rel <= 2 * half)
    # add the grid neighbours that bracket the sector edges
    edges = [int(np.argmin(np.mod((centre - half) - grid, 360.0))),
             int(np.argmin(np.mod(grid - (centre + half), 360.0)))]
    idx = np.unique(np.concatenate([inside, edges]))
    lo, hi = table.lo[f, idx], table.hi[f, idx]  # (n_s, n_i)
    cands = []
    for a, b in zip(lo[0], hi[0]):
        if a > b:
            continue
        for ls, hs in zip(lo[1:], hi[1:]):
            ov = np.minimum(b, hs) - np.maximum(a, ls)
            ov = np.where(ls <= hs, ov, -np.inf)
            t = int(np.argmax(ov))
            if not ov[t] >= 0:  # no overlap (an infinite overlap is fine)
                a, b = np.inf, -np.inf
                break
            a, b = max(a, ls[t]), min(b, hs[t])
        a, b = a + margin, b - margin
        if a <= b:
            cands.append((a, b))
    if not cands:
        return None
    dist = [0.0 if a <= mag <= b else min(abs(mag - a), abs(mag - b)) for a, b in cands]
    return cands[int(np.argmin(dist))]


def _lp_step(prob: _Problem, ctrl: Controller, half_deg: float,
             penalty: float = 100.0) -> Controller | None:
    """One elastic linear programme: the poles of ``ctrl`` fixed, its numerator re-optimised.

    Variables: the numerator coefficients ``c_k`` of ``N(s) = sum c_k (s/omega_s)**k`` (scaled
    by their current values), upper bounds ``t_q >= |G(j w_q)|`` at 20 cost frequencies from the
    last design frequency on (an outer octagon of each disc), and one slack per design frequency
    on the magnitude constraints (relative to the bound magnitude), so that the LP is always
    feasible and a violating start moves toward the bounds. The objective is the trapezoid sum
    of ``t_q`` over frequency (an L1 proxy of :func:`feedback_cost`) plus a penalty on the
    slacks. The phase-sector constraints are hard (the current numerator satisfies them: it is
    the trust region).
    """
    table = prob.table
    w = table.omega
    # den_part: the fixed poles, DC-normalised (integrators kept as 1/s)
    den_part = Controller(tuple(
        e for e in Controller.from_zpk([], ctrl.poles, 1.0).elements if not isinstance(e, Gain)))
    m = int(ctrl.zeros.size)
    n_f = w.size
    ws = float(np.sqrt(w.min() * w.max()))
    s = 1j * w / ws
    basis = (prob.p0 * den_part.at_omega(w))[:, None] * s[:, None] ** np.arange(m + 1)
    k_num = ctrl.gain / den_part.gain
    c_cur = (k_num * np.atleast_1d(np.poly(ctrl.zeros)).real[::-1]) * ws ** np.arange(m + 1)  # ascending
    sigma = np.maximum(np.abs(c_cur), 1e-3 * np.abs(c_cur).max())
    basis = basis * sigma  # columns scaled: the variables are y_k = c_k / sigma_k
    loop = basis @ (c_cur / sigma)
    mag = 20 * np.log10(np.abs(loop))
    ph = np.degrees(np.angle(loop))
    w_c = prob.omega_last * np.geomspace(1.0, 1e4, 20)
    g_basis = (den_part.at_omega(w_c)[:, None] * (1j * w_c[:, None] / ws) ** np.arange(m + 1)) * sigma
    n_c = w_c.size
    n_var = m + 1 + n_c + n_f  # y (m+1), t (n_c), slacks (n_f)
    rows, rhs = [], []

    def row(f: int, theta_deg: float, part: str, sign: float, scale: float, slack: bool) -> None:
        rot = basis[f] * np.exp(-1j * np.radians(theta_deg))
        r = np.zeros(n_var)
        r[: m + 1] = sign * (rot.imag if part == "im" else rot.real) / scale
        if slack:
            r[m + 1 + n_c + f] = -1.0
        rows.append(r)

    for f in range(n_f):
        iv = _sector_interval(table, f, ph[f], half_deg, mag[f], prob.margin_db)
        a_deg, b_deg = ph[f] - half_deg, ph[f] + half_deg
        cur = abs(loop[f])
        row(f, a_deg, "im", -1.0, cur, False)  # Im(L e^{-j a}) >= 0
        rhs.append(0.0)
        row(f, b_deg, "im", 1.0, cur, False)  # Im(L e^{-j b}) <= 0
        rhs.append(0.0)
        if iv is None:
            continue
        lo, hi = iv
        if np.isfinite(lo):  # chord: Re(L e^{-j c}) >= lo implies |L| >= lo
            row(f, ph[f], "re", -1.0, 10 ** (lo / 20), True)
            rhs.append(-1.0)
        if np.isfinite(hi):  # inscribed chords of the arc |L| = hi
            n_ch = 4
            for q in range(n_ch):
                th = a_deg + (q + 0.5) * 2 * half_deg / n_ch
                row(f, th, "re", 1.0, 10 ** (hi / 20) * math.cos(math.radians(half_deg / n_ch)), True)
                rhs.append(1.0)
    g_now = np.abs(g_basis @ (c_cur / sigma))
    for q in range(n_c):  # t_q >= Re(G e^{-j theta}) for 8 directions: |G| <= t_q / cos(22.5 deg)
        scale = max(g_now[q], 1e-300)
        for theta in np.arange(8) * (np.pi / 4):
            r = np.zeros(n_var)
            r[: m + 1] = (g_basis[q] * np.exp(-1j * theta)).real / scale
            r[m + 1 + q] = -1.0 / scale
            rows.append(r)
            rhs.append(0.0)
    weight = np.zeros(n_c)
    dw = np.diff(w_c)
    weight[:-1] += 0.5 * dw
    weight[1:] += 0.5 * dw
    cost = np.zeros(n_var)
    cost[m + 1: m + 1 + n_c] = weight / max(float(weight @ g_now), 1e-300)
    cost[m + 1 + n_c:] = penalty
    y_max = 1e4 * np.abs(c_cur / sigma).max()
    res = scipy.optimize.linprog(
        cost, A_ub=np.array(rows), b_ub=np.array(rhs),
        bounds=[(-y_max, y_max)] * (m + 1) + [(0, None)] * (n_c + n_f), method="highs",
    )
    if res.status != 0:
        return None
    coef = res.x[: m + 1] * sigma
    desc = np.trim_zeros((coef / ws ** np.arange(m + 1))[::-1], "f")  # descending powers of s
    if desc.size == 0:
        return None
    z = np.roots(desc) if desc.size > 1 else np.zeros(0)
    z = np.where(z.real > 0, -z.real + 1j * z.imag, z)  # reflect right half-plane zeros
    try:
        num = Controller.from_zpk(z, [], desc[0])
    except ValueError:
        return None
    return Controller(num.elements + den_part.elements)


def _merge_gains(ctrl: Controller) -> Controller:
    k = ctrl.bode_gain
    return Controller((Gain(k),) + tuple(e for e in ctrl.elements if not isinstance(e, Gain)))


def _score(prob: _Problem, ctrl: Controller) -> tuple[float, float]:
    """(worst margin relative to the safety margin, log10 cost): feasible designs first.
    Kept per problem (the exact margins are the costly part, and each refinement's end is
    scored twice: for the history and against the incumbent)."""
    if ctrl not in prob.scores:
        m = prob.margins(ctrl).min() - prob.margin_db
        prob.scores[ctrl] = (m, math.log10(max(prob.cost(ctrl), 1e-300)))
    return prob.scores[ctrl]


def _better(a: tuple[float, float], b: tuple[float, float]) -> bool:
    if (a[0] >= 0 and b[0] >= 0) or a[0] == b[0]:
        return a[1] < b[1]
    return a[0] > b[0]


def _merit(prob: _Problem, ctrl: Controller) -> float:
    """log10(cost) plus an exact penalty on margins below the safety margin (both stages)."""
    margins, cost = prob.margins_and_cost(ctrl)
    viol = np.maximum(0.0, prob.margin_db - margins)
    return math.log10(max(cost, 1e-300)) + 10.0 * np.sum(viol) + np.sum(viol**2)


def _lp_first_cut(prob: _Problem, ctrl: Controller, iterations: int, half_deg: float,
                  history: list) -> Controller:
    """Sequential LP with a phase trust region: a step is accepted when it lowers the merit
    function and keeps the nominal loop stable; otherwise the sector is halved."""
    cur, cur_f = ctrl, _merit(prob, ctrl)
    half = half_deg
    for _ in range(iterations):
        new = _lp_step(prob, cur, half)
        new = _merge_gains(new) if new is not None else None
        if new is not None and _merit(prob, new) < cur_f - 1e-9 and prob.fast_stable(new) is not False:
            cur, cur_f = new, _merit(prob, new)
            half = min(1.5 * half, half_deg)
        else:
            half /= 2
            if half < 1.0:
                break
    sc = _score(prob, cur)
    history.append(("lp", float(10 ** sc[1]), float(sc[0] + prob.margin_db)))
    return cur


def _refine(prob: _Problem, ctrl: Controller, fixed: Sequence[int], maxiter: int,
            history: list, stage: str) -> Controller:
    """Local refinement of the free parameters (log coordinates) on the vectorised merit
    (:class:`~trilayer.runtime.qft.merit.LoopMerit`: exact penalty on the bound margins, cost
    of feedback, Nyquist-count barrier on nominal instability for every plant kind): from a
    start that meets its bounds an SQP (SLSQP inside the search box, value and Jacobians from
    one batch of ``n + 1`` candidates), then a Nelder-Mead polish on the exact merit (the
    conservative margins are only piecewise smooth)."""
    merit = prob.merit_for(ctrl, fixed)
    param = merit.param
    if param.n == 0:
        return ctrl
    x0 = param.x0
    best, f_best = x0, merit(x0)
    budget = max(maxiter, 1)
    x_sqp = sqp_refine(merit, best, max(10, budget // (4 * (param.n + 1))))
    f_sqp = merit(x_sqp)
    if f_sqp < f_best:
        best, f_best = x_sqp, f_sqp
    for _ in range(2):  # a Nelder-Mead restart from the best point resets the simplex size
        left = budget - merit.calls
        if left < 2 * param.n + 2:
            break
        res = scipy.optimize.minimize(
            merit, best, method="Nelder-Mead",
            options={"maxiter": left, "maxfev": left, "xatol": 1e-4, "fatol": 1e-6,
                     "adaptive": True, "initial_simplex": _simplex(best, 0.3)},
        )
        gain = f_best - res.fun
        if res.fun < f_best:
            best, f_best = res.x, float(res.fun)
        if gain < 1e-4:  # a restart that no longer improves ends the refinement
            break
    out = param.build(best)
    sc = _score(prob, out)
    history.append((stage, float(10 ** sc[1]), float(sc[0] + prob.margin_db)))
    return out


def _simplex(x: np.ndarray, step: float) -> np.ndarray:
    return np.vstack([x] + [x + step * e for e in np.eye(x.size)])


def shape_loop(
    bounds: Sequence[Any],
    plant: Any,
    structure: Controller | None = None,
    *,
    fixed: Sequence[int] = (),
    margin_db: float = 0.05,
    active_db: float = 0.5,
    lp_iterations: int = 10,
    sector_deg: float = 20.0,
    use_lp: bool = True,
    refine: bool = True,
    maxiter: int = 3000,
    n_starts: int = 4,
    seed: int = 0,
    plant_unstable_poles: int = 0,
    plant_origin_poles: int = 0,
    extend_last: Sequence[float] = (1.5, 2.0, 3.0, 5.0, 10.0, 30.0, 100.0),
    min_damping: float = 1e-3,
    dense_rounds: int = 2,
    specs: Sequence[Any] = (),
) -> LoopShapeResult:
    """Automatic QFT loop shaping: a controller that meets every bound with nominal stability
    and the least high-frequency gain.

    Parameters
    ----------
    bounds : sequence of Bound
        QFT bounds (``qft.bound`` / ``qft.tracking_bound`` results, or their intersections);
        several bounds at one frequency are intersected. All must share one phase grid.
    plant : control.TransferFunction or control.StateSpace or callable
        Nominal plant ``P0``: the one the bounds were computed for. A callable maps ``omega``
        (array, rad/s) to ``P0(j omega)``.
    structure : Controller, optional
        Structure and seed (a hand design, or :func:`default_structure`). Its element types and
        counts are kept by the refinement; the LP first cut keeps its poles and re-optimises its
        numerator (numerator degree = number of zeros). Default:
        ``default_structure(omega_min, omega_max, n_poles=2, n_zeros=1, integrator=True)``.
    fixed : sequence of int
        Indices of elements of ``structure`` that the refinement must not change (only used
        when ``use_lp`` is False, since the LP rebuilds the numerator).
    margin_db : float
        Safety margin (dB) the optimiser aims for inside every bound.
    active_db : float
        Bounds with a margin below this are reported as active.
    lp_iterations, sector_deg : int, float
        Number of sequential LPs and the half-width (deg) of the phase sector (trust region).
    use_lp, refine : bool
        Run the LP first cut / the local refinement.
    maxiter : int
        Nelder-Mead evaluations per refinement round.
    n_starts : int
        Number of refinement starts: the LP result, the seed, and deterministic perturbations
        of the best point (``numpy.random.default_rng(seed)``).
    seed : int
        Seed of the perturbations (the result is deterministic).
    plant_unstable_poles, plant_origin_poles : int
        For callable plants: open right half-plane poles and poles at the origin of ``P0``
        (Nyquist stability check).
    extend_last : sequence of float
        The highest-frequency bound is also enforced at ``omega_last * factor`` for these
        factors (> 1), QFT's high-frequency bound: it stops the optimiser from placing the
        crossover above the last design frequency. Pass ``()`` to disable. These extra
        frequencies appear in the result's ``omega`` and ``margins_db``.
    min_damping : float
        Damping floor in [0, 1): for rational plants ``feasible`` also requires every nominal
        closed-loop pole ``p`` to have ``-Re(p) / |p| >= min_damping`` (a loop that is stable
        only by a hair has a huge closed-loop peak between the design frequencies).
    dense_rounds : int
        Verification rounds. After shaping, the nominal loop is checked on a dense grid
        above the last design frequency (``DENSE_PER_DECADE`` points per decade up to
        ``DENSE_SPAN`` times it) against the last bound (QFT's high-frequency bound, which
        ``extend_last`` samples only at a few factors). Where it fails and rounds are left,
        the failing frequencies and the high-frequency bound at 10 points per decade over the
        whole span join the design frequencies and the loop is reshaped. Between design
        frequencies the bounds themselves change and are not known here: see ``specs``.
    specs : sequence of ClosedLoopSpec
        Closed-loop specifications (e.g. those the bounds were computed for) that the nominal
        loop must meet on a dense grid with local refinement
        (:func:`~trilayer.runtime.qft.checks.check_frequency_specs` on the nominal plant). The
        nominal plant is a member of the family, so this is a necessary condition, exact
        between the design frequencies; a design that fails it is reported infeasible. The
        family itself is checked by ``qft.check_frequency_specs`` /
        ``qft.iterate_loop_shaping``.

    Returns
    -------
    LoopShapeResult
        Never raises for infeasible specifications: ``feasible`` is False and ``blocking`` names
        the frequencies whose bounds are violated. ``feasible`` is True only if every bound
        holds at every design frequency (``Bound.allows``) and on the dense high-frequency
        grid (see ``dense_rounds``), and the
        nominal loop is stable (with the damping floor for rational plants). The returned
        controller is never worse than the (gain-scanned) seed.

    Examples
    --------
    >>> import control, numpy as np
    >>> from trilayer.runtime import qft
    >>> omega = np.array([0.3, 1.0, 3.0])
    >>> plants = [control.tf([k], [1.0, a]) for k in (1.0, 3.0) for a in (1.0, 2.0)]
    >>> points = np.array([[complex(np.squeeze(p(1j * w))) for w in omega] for p in plants])
    >>> specs = [qft.robust_stability(1.3), qft.output_disturbance(0.5, (0.0, 1.0))]
    >>> bset = qft.bounds(points, plants[0], specs, omega, np.arange(-360.0, 0.1, 5.0))
    >>> res = qft.shape_loop(bset.combined, plants[0], n_starts=1, maxiter=300)
    >>> res.feasible, res.stable
    (True, True)
    """
    base = _bound_table(bounds)
    table = _extend_table(base, extend_last)
    margin_db = check_real("margin_db", margin_db)
    if margin_db < 0:
        raise ValueError(f"margin_db must be >= 0, got {margin_db!r}")
    active_db = check_real("active_db", active_db)
    sector_deg = check_real("sector_deg", sector_deg)
    if not 0.0 < sector_deg < 90.0:
        raise ValueError(f"sector_deg must lie in (0, 90), got {sector_deg!r}")
    for name, v, least in (("lp_iterations", lp_iterations, 0), ("maxiter", maxiter, 1),
                           ("n_starts", n_starts, 1), ("plant_unstable_poles", plant_unstable_poles, 0),
                           ("plant_origin_poles", plant_origin_poles, 0), ("dense_rounds", dense_rounds, 0)):
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < least:
            raise ValueError(f"{name} must be an integer >= {least}, got {v!r}")
    for name, v, most in (("n_starts", n_starts, MAX_STARTS), ("maxiter", maxiter, MAX_ITER),
                          ("lp_iterations", lp_iterations, MAX_ITER), ("dense_rounds", dense_rounds, 10)):
        if v > most:
            raise ValueError(f"{name} must be at most {most}, got {v!r}")
    min_damping = check_real("min_damping", min_damping)
    if not 0.0 <= min_damping < 1.0:
        raise ValueError(f"min_damping must lie in [0, 1), got {min_damping!r}")
    if isinstance(plant, control.LTI) and not control.isctime(plant, strict=False):
        raise ValueError(f"plant must be a continuous-time system (dt = 0), got dt = {plant.dt!r}: "
                         "the bounds and the stability check are in s = j omega")
    prob = _Problem(table, plant, margin_db, float(base.omega[-1]), plant_unstable_poles, plant_origin_poles)
    if structure is None:
        w_lo = float(table.omega.min())
        structure = default_structure(w_lo, max(float(table.omega.max()), 10.0 * w_lo), plant=plant)
    if not isinstance(structure, Controller):
        raise TypeError(f"structure must be a Controller, got {structure!r}")
    if any(not -len(structure.elements) <= i < len(structure.elements) for i in fixed):
        raise ValueError(f"fixed indices {tuple(fixed)} out of range")
    fixed = tuple(sorted({i % len(structure.elements) for i in fixed}))
    history: list = []
    seed_ctrl = _merge_gains(structure) if not fixed else structure
    floor = (plant_unstable_poles, plant_origin_poles, min_damping)
    dense_table = _dense_table(base)
    rng = np.random.default_rng(seed)
    best, best_s = None, None
    for round_ in range(dense_rounds + 1):
        best, best_s = _shape_once(prob, seed_ctrl if best is None else best, fixed, use_lp and round_ == 0,
                                   refine, maxiter, n_starts if round_ == 0 else 1, lp_iterations,
                                   sector_deg, rng, history, floor, best, best_s)
        fail = _dense_failures(prob, dense_table, best)
        if not fail.any() or round_ == dense_rounds:
            break
        # the failing dense frequencies join the design frequencies, and the high-frequency
        # bound at 10 points per decade over the whole span (else the optimiser only moves the
        # crossover beyond the added frequencies)
        dw = dense_table[0].omega
        rows = np.flatnonzero(fail)
        n = int(math.ceil(10 * math.log10(DENSE_SPAN))) + 1
        w_hi = base.omega[-1] * np.geomspace(1.0, DENSE_SPAN, n)[1:]
        rows = np.union1d(rows, np.searchsorted(dw, w_hi).clip(0, dw.size - 1))
        rows = rows[~np.isin(dw[rows], prob.table.omega)]
        table = _merge_tables(prob.table, _rows_at(dense_table[0], dw[rows], rows, "dense"))
        prob = _Problem(table, plant, margin_db, float(base.omega[-1]), plant_unstable_poles, plant_origin_poles)
        best_s = _score_stable(prob, best, floor)  # rescored on the larger table
        history.append((f"dense[{round_}]", float(10 ** best_s[1]), float(best_s[0] + margin_db)))
    return _result(prob, best, history, active_db, plant_unstable_poles, plant_origin_poles,
                   min_damping, dense_table, tuple(specs))


#: Most refinement starts and optimiser iterations :func:`shape_loop` accepts.
MAX_STARTS = 64
MAX_ITER = 100_000


def _score_stable(prob: _Problem, ctrl: Controller, floor: tuple[int, int, float]) -> tuple[float, float]:
    """:func:`_score`, with unstable (or under-damped) designs ranked below every stable one."""
    sc = _score(prob, ctrl)
    if not _stable(prob, ctrl, *floor):
        sc = (min(sc[0], -1.0), sc[1])
    return sc


def _shape_once(prob: _Problem, seed_ctrl: Controller, fixed: tuple, use_lp: bool, refine: bool,
                maxiter: int, n_starts: int, lp_iterations: int, sector_deg: float,
                rng: np.random.Generator, history: list, floor: tuple[int, int, float],
                best: Controller | None, best_s: tuple[float, float] | None
                ) -> tuple[Controller, tuple[float, float]]:
    """Seed gain scan, LP first cut, refinement starts; the best of them, the seed itself and
    ``best`` (the incumbent from an earlier round)."""
    if not fixed:
        seed_ctrl = _scan_gain(prob, seed_ctrl)
    sc = _score_stable(prob, seed_ctrl, floor)
    history.append(("seed", float(10 ** sc[1]), float(sc[0] + prob.margin_db)))
    if best is None or _better(sc, best_s):  # never worse than the seed
        best, best_s = seed_ctrl, sc
    starts = [seed_ctrl]
    if use_lp and not fixed:
        starts.insert(0, _lp_first_cut(prob, seed_ctrl, lp_iterations, sector_deg, history))
    if not refine:
        for cand in starts:
            cand_s = _score_stable(prob, cand, floor)
            if _better(cand_s, best_s):
                best, best_s = cand, cand_s
        return best, best_s
    for n in range(max(n_starts, len(starts))):
        start = starts[n] if n < len(starts) else _perturb(best, rng, fixed)
        cand = _refine(prob, start, fixed, maxiter, history, f"refine[{n}]")
        cand_s = _score_stable(prob, cand, floor)
        if _better(cand_s, best_s):
            best, best_s = cand, cand_s
    return best, best_s


def _nominal_checks(plant: Any, ctrl: Controller, specs: tuple) -> tuple:
    """:func:`~trilayer.runtime.qft.checks.check_frequency_specs` of the nominal plant alone."""
    if not specs:
        return ()
    if isinstance(plant, control.LTI):
        return check_frequency_specs([plant], ctrl, specs)
    return check_frequency_specs(lambda w: nominal_response(plant, np.ravel(w)).reshape((1,) + np.shape(w)[-1:]),
                                 ctrl, specs, refine=False)


def _dense_failures(prob: _Problem, dense: _BoundTable, ctrl: Controller) -> np.ndarray:
    """Mask of the dense frequencies where the nominal loop violates both bounds."""
    w = dense[0].omega
    loop = nominal_response(prob.plant, w) * ctrl.at_omega(w)
    last = dense[0].bounds[0]  # every row is the last design frequency's bound
    if hasattr(last, "margin_db") and np.all(np.isfinite(loop)) and np.all(loop != 0):
        m = last.margin_db(np.degrees(np.angle(loop)), 20.0 * np.log10(np.abs(loop)))
        return ~(m >= 0.0)  # exact, as Bound.allows
    return np.maximum(dense[0].margins(loop), dense[1].margins(loop)) < 0.0


def _perturb(ctrl: Controller, rng: np.random.Generator, fixed: Sequence[int]) -> Controller:
    els = list(ctrl.elements)
    for i, e in enumerate(els):
        p = e.to_params()
        if p.size and i not in set(fixed):
            els[i] = e.from_params(p + rng.normal(0.0, 0.5, p.size))
    return Controller(tuple(els))


def _stable(prob: _Problem, ctrl: Controller, p_rhp: int, p_origin: int,
            min_damping: float = 0.0) -> bool:
    """Nominal closed-loop stability; for rational plants every pole also has damping
    ``-Re(p)/|p| >= min_damping``."""
    try:
        rep = closed_loop_stability(prob.plant, ctrl, plant_unstable_poles=p_rhp,
                                    plant_origin_poles=p_origin)
    except ValueError:
        return False
    if not rep.family_stable:
        return False
    if rep.method == "poles" and min_damping > 0 and rep.poles.size:
        p = rep.poles[:, 0]
        return bool(np.all(-p.real >= min_damping * np.abs(p)))
    return True


def _result(prob: _Problem, ctrl: Controller, history: list, active_db: float, p_rhp: int,
            p_origin: int, min_damping: float,
            dense: tuple[_BoundTable, _BoundTable], specs: tuple = ()) -> LoopShapeResult:
    table = prob.table
    loop = prob.p0 * ctrl.at_omega(table.omega)
    margins = table.exact_margins(loop)
    allowed = table.allowed(loop)
    stable = _stable(prob, ctrl, p_rhp, p_origin)
    damped = _stable(prob, ctrl, p_rhp, p_origin, min_damping) if stable else False
    dense_fail = dense[0].omega[_dense_failures(prob, dense, ctrl)]
    nominal = _nominal_checks(prob.plant, ctrl, specs) if stable else ()
    nominal_fail = [c for c in nominal if not c.family_passed]
    verified = np.unique(np.concatenate([table.omega, dense[0].omega] + [np.ravel(c.omega) for c in nominal]))
    empty = np.array([not np.any(table.lo[f] <= table.hi[f]) for f in range(table.omega.size)])
    # per specification: which of the intersected bounds limits (or blocks) at each frequency
    active, blocking = [], []
    for f, (w, comps) in enumerate(zip(table.omega, table.components)):
        if margins[f] >= active_db and allowed[f]:
            continue
        ext = " (extended)" if "(extended)" in table.labels[f] else ""
        if empty[f]:  # the specifications together allow nothing here, whatever the loop
            blocking.append((float(w), table.labels[f], -math.inf))
            continue
        for b in comps:
            one = _bound_table([b.with_omega(float(w))] if hasattr(b, "with_omega") else [b])
            m = float(one.exact_margins(loop[f: f + 1])[0])
            ok = bool(one.allowed(loop[f: f + 1])[0])
            if not ok:
                feasible_b = bool(np.any(one.lo <= one.hi))
                blocking.append((float(w), str(b.spec) + ext, m if feasible_b else -math.inf))
            elif m < active_db:
                active.append((float(w), str(b.spec) + ext, m))
    active, blocking = tuple(active), tuple(blocking)
    feasible = bool(np.all(allowed) and stable and damped and dense_fail.size == 0 and not nominal_fail)
    if feasible:
        msg = (f"feasible: all {table.omega.size} design frequencies and {dense[0].omega.size} dense "
               f"frequencies satisfied, nominal loop stable, verified at {verified.size} frequencies from "
               f"{verified.min():.3g} to {verified.max():.3g} rad/s, cost of feedback {prob.cost(ctrl):.4g} "
               f"(high-frequency gain {ctrl.high_frequency_gain:.4g})")
    else:
        parts = []
        if blocking:
            parts.append("bounds violated at omega = " + ", ".join(
                f"{w:.4g} rad/s ({s}, {m:.2f} dB)" for w, s, m in blocking))
        if np.any(empty):
            parts.append("no loop value satisfies the bound at omega = " + ", ".join(
                f"{w:.4g}" for w in table.omega[empty]))
        if dense_fail.size:
            parts.append(f"the nominal loop violates its dense bounds at {dense_fail.size} of "
                         f"{dense[0].omega.size} dense frequencies ({dense_fail.min():.4g} to "
                         f"{dense_fail.max():.4g} rad/s)")
        for c in nominal_fail:
            parts.append(f"the nominal loop fails {c.label} between the design frequencies "
                         f"(max {float(c.worst_magnitude.max()):.4g} at "
                         f"{float(c.worst_omega[0]):.4g} rad/s)")
        if not stable:
            parts.append("nominal closed loop unstable")
        elif not damped:
            parts.append(f"a nominal closed-loop pole has damping below {min_damping:g}")
        msg = "infeasible for this controller structure: " + "; ".join(parts)
    return LoopShapeResult(
        controller=ctrl, feasible=feasible, stable=stable, omega=table.omega.copy(),
        margins_db=margins, active=active, blocking=blocking, cost=prob.cost(ctrl),
        history=tuple(history), message=msg, verified_omega=verified,
    )
