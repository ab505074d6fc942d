"""Dense frequency-domain checks of a finished design over a whole plant family.

Every spec of :mod:`.checks` (closed-loop, tracking, general) on a dense frequency grid, with
local refinement of each member's worst point (:func:`check_frequency_specs`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import control
import numpy as np

from .delay import DelayFamily
from .families import FamilyEvaluator, StateSpaceFamily, as_state_space_family, closed_loop_magnitude
from .general_specs import GeneralSpec
from .specs import FORMULA, ClosedLoopSpec
from .tracking_specs import TrackingSpec
from .validation import check_omega, lti_frequency_response, zeros_poles_gain

__all__ = ["FrequencyCheck", "check_frequency_specs"]


def _check_spec(spec: Any, index: int) -> ClosedLoopSpec | TrackingSpec | GeneralSpec:
    if not isinstance(spec, (ClosedLoopSpec, TrackingSpec, GeneralSpec)):
        raise TypeError(f"specs[{index}]: expected a ClosedLoopSpec, TrackingSpec or GeneralSpec "
                        f"(qft.robust_stability, qft.TrackingSpec, qft.tracking_error, ...), got {spec!r}")
    return spec


def _magnitude(view: Any, omega: np.ndarray, p: np.ndarray, g: np.ndarray, f: np.ndarray | None) -> np.ndarray:
    """The closed-loop magnitude a spec constrains; the general kinds with the real prefilter."""
    if not isinstance(view, GeneralSpec):
        return closed_loop_magnitude(view.kind, p, g, f)
    ff = np.ones(1, complex) if f is None else f
    loop = g * p
    with np.errstate(divide="ignore", invalid="ignore"):
        if view.kind == "tracking_error":
            mag = np.abs(1.0 - ff * loop / (1.0 + loop))
        elif view.kind == "reference_control_effort":
            mag = np.abs(ff * g / (1.0 + loop))
        else:
            return view.value(omega, p, loop)
    return np.where(np.isnan(mag), np.inf, mag)


def _tolerances(spec: TrackingSpec, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return spec.lower_magnitude(omega), spec.upper_magnitude(omega)


def _constant_weight(spec: ClosedLoopSpec | TrackingSpec) -> float | None:
    """The weight as a number when it is one (for the report), else None."""
    value = getattr(spec, "limit", None)
    if isinstance(value, (int, float, np.floating)) and not isinstance(value, bool):
        return float(value)
    return None


@dataclass(frozen=True)
class FrequencyCheck:
    """Result of one frequency-domain spec over the family.

    ``ratio`` is ``|T|/W`` for magnitude specs and ``max(|T|/B_U, B_L/|T|)`` for tracking; the
    spec holds where it is ``<= 1``.

    Attributes
    ----------
    label, kind, formula : str
        Spec name, kind and the closed-loop function checked.
    omega : numpy.ndarray
        Dense grid inside the band, ``(n_omega,)``.
    magnitude : numpy.ndarray
        ``|T|`` of every member on the grid, ``(m, n_omega)``.
    bound : numpy.ndarray
        ``W`` on the grid ``(1, n_omega)``, or ``[B_L, B_U]`` for tracking ``(2, n_omega)``
        (NaN rows for a missing side are never used in a verdict).
    worst_ratio, worst_omega, worst_magnitude : numpy.ndarray
        Per member, ``(m,)``: largest ratio (after local refinement), where, and ``|T|`` there.
    passed : numpy.ndarray
        Per member, ``(m,)``.
    weight : float or None
        The weight when it is a constant (for reports).
    band : (float, float)
        The spec's band.
    """

    label: str
    kind: str
    formula: str
    omega: np.ndarray
    magnitude: np.ndarray
    bound: np.ndarray
    worst_ratio: np.ndarray
    worst_omega: np.ndarray
    worst_magnitude: np.ndarray
    passed: np.ndarray
    weight: float | None
    band: tuple[float, float]

    @property
    def worst_member(self) -> int:
        """Index of the member with the largest ratio."""
        return int(np.argmax(self.worst_ratio))

    @property
    def family_passed(self) -> bool:
        """True when every member meets the spec."""
        return bool(np.all(self.passed))


def _default_grid(band: tuple[float, float], corners: np.ndarray, points_per_decade: int) -> np.ndarray:
    """Log grid over the band; open ends extend two decades beyond the corner frequencies."""
    lo_c, hi_c = (corners.min() * 1e-2, corners.max() * 1e2) if corners.size else (1e-3, 1e3)
    lo = band[0] if band[0] > 0 else min(lo_c, band[1] * 1e-3 if math.isfinite(band[1]) else lo_c)
    hi = band[1] if math.isfinite(band[1]) else max(hi_c, lo * 1e3)
    n = max(2, int(math.ceil(points_per_decade * math.log10(hi / lo))) + 1)
    return np.logspace(math.log10(lo), math.log10(hi), n)


def _corner_frequencies(evaluator: FamilyEvaluator | None, systems: Sequence[Any]) -> np.ndarray:
    mags = []
    if evaluator is not None:
        mags.append(np.abs(evaluator.lam).ravel())
    for k, sys in enumerate(systems):
        if sys is not None:
            z, p, _ = zeros_poles_gain(sys, "controller" if k == 0 else "prefilter")
            mags.append(np.abs(np.concatenate([z, p])))
    mags = np.concatenate(mags) if mags else np.zeros(0)
    return mags[np.isfinite(mags) & (mags > 0)]


def _ratio(view: ClosedLoopSpec | TrackingSpec, mag: np.ndarray, omega: np.ndarray) -> np.ndarray:
    if view.kind != "tracking":
        return mag / view.weight(omega)
    lower, upper = _tolerances(view, omega)
    ratio = np.zeros(np.broadcast_shapes(mag.shape, np.shape(omega)))
    with np.errstate(divide="ignore"):
        if upper is not None:
            ratio = np.maximum(ratio, mag / upper)
        if lower is not None:
            ratio = np.maximum(ratio, np.where(mag > 0, lower / mag, np.inf))
    return ratio


class _PlantSource:
    """The plant family as the frequency checks see it: a state-space family (evaluated
    anywhere, member-specific points allowed), frequency responses on a fixed grid, or a
    callable ``plant(omega)`` (member-specific points if it accepts ``(m, k)`` arrays)."""

    def __init__(self, plant: Any, omega: np.ndarray | None) -> None:
        self.fixed = None
        self.evaluator = None
        self.function = None
        if isinstance(plant, np.ndarray):  # frequency responses; families come as tuples/objects
            if omega is None:
                raise ValueError("omega: required when plant is given as frequency responses")
            self.fixed = np.asarray(plant, dtype=complex)
            if self.fixed.ndim != 2 or self.fixed.shape[1] != omega.size:
                raise ValueError(f"plant: expected frequency responses (n_members, {omega.size}), got shape "
                                 f"{self.fixed.shape}")
            self.grid = omega
        elif callable(getattr(plant, "to_statespace_arrays", None)) and self._try_state_space(plant):
            pass  # a PlantFamily with a rational admittance: state space allows refinement
        elif callable(plant) and not isinstance(plant, (tuple, list, control.LTI, StateSpaceFamily)) or (
                hasattr(plant, "response") and callable(plant.response)):
            self.function = plant if callable(plant) and not hasattr(plant, "response") else plant.response
            probe = np.asarray(self.function(np.array([1.0, 2.0])))
            if probe.ndim != 2 or probe.shape[1] != 2:
                raise ValueError(f"plant: a callable plant must map omega (n,) to responses (n_members, n), "
                                 f"got shape {probe.shape} for n = 2")
            self.n_members = probe.shape[0]
        else:
            self.evaluator = as_state_space_family(plant).evaluator()

    def _try_state_space(self, plant: Any) -> bool:
        try:
            self.evaluator = as_state_space_family(plant).evaluator()
        except TypeError:  # e.g. the exact (infinite-dimensional) admittance: use .response
            return False
        return True

    def shared(self, omega: np.ndarray) -> np.ndarray:
        """Responses ``(m, n)`` at a shared grid."""
        if self.fixed is not None:
            idx = np.searchsorted(self.grid, omega)
            return self.fixed[:, idx]
        if self.function is not None:
            out = np.asarray(self.function(omega), dtype=complex)
            if out.shape != (self.n_members, omega.size):
                raise ValueError(f"plant: callable returned shape {out.shape}, expected "
                                 f"{(self.n_members, omega.size)}")
            return out
        return self.evaluator(omega)

    def local(self, omega: np.ndarray) -> np.ndarray | None:
        """Responses at member-specific points ``(m, k)``, or None if the source cannot."""
        if self.evaluator is not None:
            return self.evaluator(omega)
        if self.function is not None:
            try:
                out = np.asarray(self.function(omega), dtype=complex)
            except Exception:  # noqa: BLE001 - a callable that only takes 1-D grids
                return None
            return out if out.shape == omega.shape else None
        return None


def check_frequency_specs(plant: Any, controller: Any, specs: Sequence[Any], prefilter: Any = None,
                          omega: np.ndarray | None = None, points_per_decade: int = 100,
                          refine: bool = True) -> tuple[FrequencyCheck, ...]:
    """Check frequency-domain specs on every member of a plant family, vectorised.

    Parameters
    ----------
    plant : plant family, complex array or callable
        * a family accepted by :func:`~trilayer.runtime.qft.families.as_state_space_family`;
        * frequency responses ``(n_members, n_omega)`` at the frequencies ``omega`` (no
          refinement between grid points is possible);
        * a callable ``plant(omega) -> (n_members, n_omega)``, or an object with such a
          ``response`` method (e.g. an irrational plant such as the exact tanh admittance
          family).  Refinement is used when it also maps member-specific frequencies
          ``(n_members, k)`` to ``(n_members, k)``.
    controller : control.LTI or zpk-like object
        Feedback controller ``G``.
    specs : sequence of ClosedLoopSpec, TrackingSpec or GeneralSpec
        The specifications (see the module docstring).
    prefilter : control.LTI or zpk-like object, optional
        Prefilter ``F`` (tracking specs only; default 1).
    omega : array_like, optional
        Frequency grid (rad/s). Default: per spec, ``points_per_decade`` log-spaced points over
        its band, open ends two decades beyond all corner frequencies (plant poles for a
        state-space family, controller and prefilter zeros and poles; only the latter for a
        callable plant).  Required when ``plant`` is an array of
        responses.  The plant is evaluated once on the union of the spec grids.
    points_per_decade : int
        Density of the default grid.
    refine : bool
        Refine each member's worst grid point by six rounds of a 21-point log grid, starting
        between its neighbours (when the plant can be evaluated at member-specific points).
        A peak narrower than the grid can otherwise be missed; with refinement the reported
        worst value is the local maximum to about 1e-8 relative.

    Returns
    -------
    tuple of FrequencyCheck
        One per spec, in order.
    """
    views = [_check_spec(s, i) for i, s in enumerate(specs)]
    if not (isinstance(points_per_decade, (int, np.integer)) and points_per_decade >= 2):
        raise ValueError(f"points_per_decade: expected an integer >= 2, got {points_per_decade!r}")
    grid = None if omega is None else check_omega(omega)
    if grid is not None and np.any(np.diff(grid) <= 0):
        raise ValueError("omega: expected strictly increasing frequencies")
    source = _PlantSource(plant, grid)
    if grid is None:
        corners = _corner_frequencies(source.evaluator, (controller, prefilter))
        if isinstance(plant, DelayFamily):  # the rational part's poles and the delays' 1/tau
            extra = np.concatenate([np.abs(plant.open_loop_poles()).ravel(), 1.0 / plant.delay[plant.delay > 0]])
            corners = np.concatenate([corners, extra[np.isfinite(extra) & (extra > 0)]])
    grids = []
    for view in views:
        w = grid if grid is not None else _default_grid(view.band, corners, points_per_decade)
        keep = np.asarray(view.active(w), dtype=bool)
        if not np.any(keep):
            raise ValueError(f"specs: {view.label!r} has no frequency of the grid inside its band {view.band}")
        grids.append(w[keep])
    union = np.unique(np.concatenate(grids)) if grids else np.zeros(0)
    p_all = source.shared(union) if union.size else None
    g_all = lti_frequency_response(controller, union, "controller")
    f_all = lti_frequency_response(prefilter, union, "prefilter") if prefilter is not None else None
    out = []
    for view, w in zip(views, grids):
        at = np.searchsorted(union, w)
        mag = _magnitude(view, w, p_all[:, at], g_all[at], None if f_all is None else f_all[at])
        ratio = _ratio(view, mag, w)
        k = np.argmax(ratio, axis=1)
        rows = np.arange(ratio.shape[0])
        worst_ratio, worst_omega, worst_mag = ratio[rows, k], w[k], mag[rows, k]
        if refine and w.size > 1:
            worst_ratio, worst_omega, worst_mag = _refine(view, source, controller, prefilter, w, k,
                                                          worst_ratio, worst_omega, worst_mag)
        if view.kind == "tracking":
            lower, upper = _tolerances(view, w)
            bound = np.vstack([np.full(w.shape, np.nan) if lower is None else lower,
                               np.full(w.shape, np.nan) if upper is None else upper])
        else:
            bound = view.weight(w)[None, :]
        out.append(FrequencyCheck(view.label, view.kind, FORMULA[view.kind], w, mag, bound, worst_ratio,
                                  worst_omega, worst_mag, worst_ratio <= 1.0, _constant_weight(view),
                                  view.band))
    return tuple(out)


def _refine(view: ClosedLoopSpec | TrackingSpec, source: _PlantSource, controller: Any, prefilter: Any, w: np.ndarray,
            k: np.ndarray, ratio: np.ndarray, omega: np.ndarray, mag: np.ndarray) -> tuple[np.ndarray, ...]:
    """Six rounds of a 21-point log grid, starting between the neighbours of each member's worst
    point and narrowing tenfold around the best point so far each round (no-op if the plant
    cannot be evaluated at member-specific frequencies)."""
    lo = np.log(w[np.maximum(k - 1, 0)])
    hi = np.log(w[np.minimum(k + 1, w.size - 1)])
    steps = np.linspace(0.0, 1.0, 21)
    for _ in range(6):  # each round narrows the bracket tenfold
        local = np.exp(lo[:, None] + (hi - lo)[:, None] * steps)  # (m, 21), member-specific
        local = np.clip(local, view.band[0], view.band[1])
        p = source.local(local)
        if p is None:
            break
        g = lti_frequency_response(controller, local, "controller")
        f = lti_frequency_response(prefilter, local, "prefilter") if prefilter is not None else None
        m_loc = _magnitude(view, local, p, g, f)
        r_loc = _ratio(view, m_loc, local)
        j = np.argmax(r_loc, axis=1)
        rows = np.arange(local.shape[0])
        better = r_loc[rows, j] > ratio
        ratio = np.where(better, r_loc[rows, j], ratio)
        omega = np.where(better, local[rows, j], omega)
        mag = np.where(better, m_loc[rows, j], mag)
        width = (hi - lo) / 20.0
        centre = np.log(omega)
        lo, hi = centre - width, centre + width
    return ratio, omega, mag
