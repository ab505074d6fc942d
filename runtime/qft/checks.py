# Over 600 lines because: the frequency checks and the design check share the report rows.
"""Checks of a finished QFT design over a whole uncertain SISO plant family.

A design is a feedback controller ``G`` and a prefilter ``F`` around a family of plants ``P``
(loop ``L = G P``, two-degree-of-freedom structure, see :mod:`.families`, :mod:`.simulation`).  This module checks
it on a dense sampling of the family, not only on the template points the design used:

* every frequency-domain specification on dense frequency grids with local refinement of each
  member's worst point (:func:`check_frequency_specs`);
* closed-loop stability of every member from the eigenvalues of its closed-loop state matrix
  (:func:`closed_loop_stability`), i.e. internal stability, not only bounds;
* time responses of every member (batched, :mod:`.families`, :mod:`.simulation`) to a step reference, step
  disturbances at the plant input and output and any given reference signal, with per-member
  overshoot, settling time, rise time, steady-state error and peak control effort
  (:func:`step_metrics`, :func:`check_design`);
* a structured result with a report table and the ``{"required": ..., "achieved": ...}``
  mapping of ``design.json`` (:class:`DesignCheck`), and plot helpers.

Specifications
--------------
A spec is a :class:`~trilayer.runtime.qft.specs.ClosedLoopSpec` or
:class:`~trilayer.runtime.qft.tracking_specs.TrackingSpec` (the same objects the bounds use); its
``kind`` is one of :data:`~trilayer.runtime.qft.specs.SPEC_KINDS`:

============================  =========================================
kind                          closed-loop magnitude checked
============================  =========================================
``stability``                 ``|L/(1+L)| <= W``
``sensor_noise``              ``|L/(1+L)| <= W``
``output_disturbance``        ``|1/(1+L)| <= W``
``input_disturbance``         ``|P/(1+L)| <= W``
``control_effort``            ``|G/(1+L)| <= W``
``tracking``                  ``B_L <= |F L/(1+L)| <= B_U``
``tracking_error``            ``|1 - F L/(1+L)| <= W`` (the real ``F``)
``reference_control_effort``  ``|F G/(1+L)| <= W`` (the real ``F``)
``general``                   ``|(A + B L)/(C + D L)| <= W``
============================  =========================================

Weights and tolerance bounds are linear magnitudes (not dB): a positive float, a vectorised
callable of ``omega`` (rad/s), or a python-control LTI object whose ``|B(j omega)|`` is used
(the usual tracking tolerance models).  Each spec holds over its own band ``[lo, hi]``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np

from .families import (ClosedLoopFamily, FamilyEvaluator, StateSpaceFamily, as_state_space_family,
                       closed_loop_family, closed_loop_magnitude)
from .delay import DelayFamily
from .delay_simulation import simulate_delay_family
from .simulation import simulate_family
from .time_signals import FamilyTimeResponse
from .time_metrics import ResponseMetrics, StepMetrics, step_metrics
from .general_specs import GeneralSpec
from .specs import FORMULA, ClosedLoopSpec
from .tracking_specs import StepSpec, TrackingSpec
from .stability import StabilityCheck, closed_loop_stability
from .validation import check_omega, lti_frequency_response, zeros_poles_gain

__all__ = [
    "FrequencyCheck",
    "DesignCheck",
    "ReportRow",
    "check_frequency_specs",
    "check_design",
    "jsonable",
]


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


# ---------------------------------------------------------------------------------------------
# Frequency-domain checks
# ---------------------------------------------------------------------------------------------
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


# ---------------------------------------------------------------------------------------------
# The whole check
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReportRow:
    """One line of the report table.

    Attributes
    ----------
    name : str
        Key in ``design.json`` (e.g. ``"stability"``, ``"step_overshoot"``).
    quantity : str
        What ``achieved`` measures, in words.
    required : float, str or None
        The requirement (None: informative row).
    achieved : float
        Worst value over the family.
    passed : bool or None
        Verdict (None: informative row).
    worst_member : int
        Index of the member that attains ``achieved``.
    where : str
        Where it happens (frequency), if meaningful.
    applicable : bool
        False when the verdict does not apply: every row after ``closed_loop_stability`` of a
        design with an unstable member (its frequency responses and time responses describe no
        steady behaviour), whose ``passed`` is then None.
    """

    name: str
    quantity: str
    required: float | str | None
    achieved: float
    passed: bool | None
    worst_member: int
    where: str
    applicable: bool = True


def jsonable(x: Any) -> Any:
    """A number as JSON data: floats (``inf``/``-inf`` as the strings ``"inf"``/``"-inf"``),
    ints and bools as themselves; anything else unchanged.

    Parameters
    ----------
    x : Any
        The value.

    Returns
    -------
    float, int, bool, str or the input

    Raises
    ------
    ValueError
        If ``x`` is NaN (a check that evaluated to NaN is a bug, not a result).
    """
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if math.isnan(x):
            raise ValueError("a check evaluated to NaN")
        return x if math.isfinite(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, (np.integer,)):
        return int(x)
    return x


@dataclass(frozen=True)
class DesignCheck:
    """Everything :func:`check_design` found.

    Attributes
    ----------
    stability : StabilityCheck
    frequency : tuple of FrequencyCheck
    step : StepMetrics or None
        Metrics of the step-reference responses.
    step_spec : StepSpec or None
    disturbances : dict of str to ResponseMetrics
        ``"input_disturbance_step"`` / ``"output_disturbance_step"`` when simulated.
    signals : dict of str to ResponseMetrics
        One per given reference signal.
    responses : dict of str to FamilyTimeResponse
        The simulated responses (``"step"``, the disturbance names and the signal names).
    """

    stability: StabilityCheck
    frequency: tuple[FrequencyCheck, ...]
    step: StepMetrics | None
    step_spec: StepSpec | None
    disturbances: dict[str, ResponseMetrics] = field(default_factory=dict)
    signals: dict[str, ResponseMetrics] = field(default_factory=dict)
    responses: dict[str, FamilyTimeResponse] = field(default_factory=dict)

    def rows(self) -> list[ReportRow]:
        """The report table: one row per checked requirement, then informative rows.

        With an unstable member every row after ``closed_loop_stability`` is "not applicable"
        (``passed`` None, ``applicable`` False, printed ``n/a``): never a "yes" next to an
        unstable loop.
        """
        st = self.stability
        if st.method == "nyquist":
            first = ReportRow("closed_loop_stability", "closed-loop RHP poles (Nyquist count)", "0",
                              float(st.unstable.max()), st.family_stable, st.worst_member, "")
        else:
            first = ReportRow("closed_loop_stability", "max Re(closed-loop pole)",
                              f"< {-st.tol:g}" if st.tol else "< 0", float(st.max_real_part.max()),
                              st.family_stable, st.worst_member, "")
        out = [first]
        for fc in self.frequency:
            i = fc.worst_member
            band = f"{fc.band[0]:g}..{fc.band[1]:g} rad/s"
            if fc.weight is not None:
                out.append(ReportRow(fc.label, f"max {fc.formula} over {band}", fc.weight,
                               float(fc.worst_magnitude[i]), fc.family_passed, i,
                               f"omega={fc.worst_omega[i]:.4g}"))
            else:
                bound = "B_L, B_U" if fc.kind == "tracking" else "W(omega)"
                out.append(ReportRow(fc.label, f"max {fc.formula}/{bound} over {band}", 1.0,
                               float(fc.worst_ratio[i]), fc.family_passed, i, f"omega={fc.worst_omega[i]:.4g}"))
        if self.step is not None:
            spec = self.step_spec or StepSpec()
            band = f"{100 * self.step.settling_band:g}%"
            for name, quantity, required in (
                    ("overshoot", "max overshoot (fraction of final value)", spec.overshoot),
                    ("settling_time", f"max settling time ({band} band), s", spec.settling_time),
                    ("rise_time", "max 10-90% rise time, s", spec.rise_time),
                    ("steady_state_error", "max |r - y(inf)|/|r|", spec.steady_state_error)):
                values = getattr(self.step, name)
                i = int(np.argmax(values))
                # the steady-state error comes from the static gain: allow its rounding (1e-9)
                slack = 1e-9 if name == "steady_state_error" else 0.0
                passed = None if required is None else bool(np.all(values <= required + slack))
                out.append(ReportRow(f"step_{name}" if name != "steady_state_error" else name, quantity, required,
                               float(values[i]), passed, i, ""))
            i = int(np.argmax(self.step.peak_control))
            out.append(ReportRow("step_peak_control", "max |u| for the step reference", None,
                           float(self.step.peak_control[i]), None, i, ""))
        for group in (self.disturbances, self.signals):
            for name, met in group.items():
                i = int(np.argmax(met.peak_output if "disturbance" in name else met.peak_error))
                if "disturbance" in name:
                    out.append(ReportRow(f"{name}_peak_output", f"max |y| for {name}", None,
                                   float(met.peak_output[i]), None, i, ""))
                else:
                    out.append(ReportRow(f"{name}_peak_error", f"max |r - y| for {name}", None,
                                   float(met.peak_error[i]), None, i, ""))
                j = int(np.argmax(met.peak_control))
                out.append(ReportRow(f"{name}_peak_control", f"max |u| for {name}", None,
                               float(met.peak_control[j]), None, j, ""))
                for k in range(met.peak_extra.shape[0]):
                    j = int(np.argmax(met.peak_extra[k]))
                    out.append(ReportRow(f"{name}_peak_extra_{k + 1}", f"max |extra output {k + 1}| for {name}", None,
                                   float(met.peak_extra[k, j]), None, j, ""))
        if not st.family_stable:  # no verdict downstream of an unstable loop
            out = [out[0]] + [dataclasses.replace(r, passed=None, applicable=False) for r in out[1:]]
            out[0] = dataclasses.replace(out[0], where=st.not_applicable)
        return out

    @property
    def passed(self) -> bool:
        """True when every checked requirement holds for every member."""
        return all(r.passed for r in self.rows() if r.passed is not None)

    def summary(self) -> str:
        """Plain-text table: spec, required, achieved (worst over the family), pass, member."""
        head = ("spec", "required", "achieved", "pass", "member", "where")
        lines = [head]
        for r in self.rows():
            req = "-" if r.required is None else (f"{r.required:.4g}" if isinstance(r.required, float) else str(r.required))
            ok = "n/a" if not r.applicable else "-" if r.passed is None else ("yes" if r.passed else "NO")
            lines.append((r.name, req, f"{r.achieved:.4g}", ok, str(r.worst_member), r.where))
        widths = [max(len(line[k]) for line in lines) for k in range(len(head))]
        fmt = lambda line: "  ".join(c.ljust(w) for c, w in zip(line, widths)).rstrip()
        return "\n".join([fmt(lines[0]), fmt(tuple("-" * w for w in widths))] + [fmt(x) for x in lines[1:]])

    def checks(self) -> dict[str, dict[str, Any]]:
        """The ``design.json`` ``"checks"`` mapping ``{name: {"required", "achieved", ...}}``.

        ``achieved`` is the worst value over the family; non-finite numbers are written as the
        strings ``"inf"``/``"-inf"`` (JSON has no infinity); ``required`` is ``None`` for
        informative rows.  ``passed``, ``quantity``, ``worst_member`` and ``applicable`` are added
        for readers (``passed`` is None and ``applicable`` False for every verdict downstream of
        an unstable closed loop).
        """
        out = {}
        for r in self.rows():
            out[r.name] = {"required": jsonable(r.required), "achieved": jsonable(r.achieved),
                           "passed": r.passed, "quantity": r.quantity, "worst_member": r.worst_member,
                           "applicable": r.applicable}
        json.dumps(out, allow_nan=False)  # guard: the mapping must be strict JSON
        return out


def _default_time(poles: np.ndarray, stability: StabilityCheck, spec: StepSpec | None, delay: float) -> np.ndarray:
    """3001 points over three settling times of ``spec``, else over ten time constants of the
    slowest stable closed-loop pole (of the rational loop for a delay family) plus 20 delays."""
    if spec is not None and spec.settling_time:
        end = 3.0 * spec.settling_time
    else:
        re = -np.asarray(poles).real
        slow = re[re > 0].min() if np.any(re > 0) else 1.0
        end = min(10.0 / slow + 20.0 * delay, 1e4)
    return np.linspace(0.0, end, 3001)


def check_design(plant: Any, controller: Any, prefilter: Any = None, specs: Sequence[Any] = (),
                 step_spec: StepSpec | None = None, t: np.ndarray | None = None, step_amplitude: float = 1.0,
                 input_disturbance: float | None = 1.0, output_disturbance: float | None = 1.0,
                 signals: Mapping[str, Any] | None = None, signal_t: np.ndarray | None = None,
                 omega: np.ndarray | None = None, stability_tol: float = 0.0,
                 plant_unstable_poles: int | np.ndarray = 0, plant_origin_poles: int | np.ndarray = 0) -> DesignCheck:
    """Check a finished design on every member of a plant family.

    Parameters
    ----------
    plant : plant family, DelayFamily or callable
        * accepted by :func:`~trilayer.runtime.qft.families.as_state_space_family` (batch axes
          last; output row 0 is controlled, further rows are extra outputs such as a current):
          pole test and exact simulations;
        * a :class:`~trilayer.runtime.qft.delay.DelayFamily`: Nyquist test per member, exact
          frequency responses, delay-line simulations
          (:func:`~trilayer.runtime.qft.delay_simulation.simulate_delay_family`);
        * a callable ``plant(omega) -> (n_members, n_omega)`` (frequency responses only): Nyquist
          test per member with ``plant_unstable_poles`` / ``plant_origin_poles``, and the
          frequency checks; no time simulation (``step`` is None).
    controller, prefilter : control.LTI or zpk-like object
        ``G`` and ``F`` (``F = 1`` when None).
    specs : sequence of ClosedLoopSpec, TrackingSpec or GeneralSpec
        Frequency-domain specs (see :func:`check_frequency_specs`).
    step_spec : StepSpec, optional
        Time-domain step requirements; the step reference is simulated in any case.
    t : array_like, optional
        Uniform time grid of the step and disturbance simulations.  Default: 3001 points over
        three settling times of ``step_spec``, else over 10 time constants of the slowest pole.
    step_amplitude : float
        Amplitude of the reference step.
    input_disturbance, output_disturbance : float or None
        Step amplitudes at the plant input / output (None: not simulated).
    signals : mapping of str to array or callable, optional
        Reference signals (samples on ``signal_t`` or callables of time), e.g.
        ``{"sines": lambda t: np.sin(0.5 * np.pi * t) + np.sin(2 * np.pi * t)}``.
    signal_t : array_like, optional
        Time grid of the signal simulations (default ``t``).
    omega : array_like, optional
        Frequency grid for the frequency checks (default: per spec, see there).
    stability_tol : float
        Real-part margin of the pole test.
    plant_unstable_poles, plant_origin_poles : int or array_like of int
        Callable plants only: open-loop right half-plane and origin poles (one for all members
        or one per member).

    Returns
    -------
    DesignCheck
        With an unstable member every downstream verdict is "not applicable" (see
        :meth:`DesignCheck.rows`).

    Examples
    --------
    >>> import control, numpy as np
    >>> from trilayer.runtime import qft
    >>> plants = [control.tf([k], [1.0, 1.0]) for k in (1.0, 2.0)]
    >>> G = qft.Controller((qft.Gain(5.0), qft.Integrator(), qft.RealZero(1.0)))
    >>> result = qft.check_design(plants, G, specs=[qft.robust_stability(1.5)],
    ...                           step_spec=qft.StepSpec(overshoot=0.2, settling_time=2.0))
    >>> result.stability.family_stable
    True
    """
    if not (math.isfinite(step_amplitude) and step_amplitude != 0):
        raise ValueError(f"step_amplitude: expected a finite non-zero value, got {step_amplitude!r}")
    if step_spec is not None and not isinstance(step_spec, StepSpec):
        raise TypeError(f"step_spec: expected a StepSpec or None, got {step_spec!r}")
    spec = step_spec
    if isinstance(plant, DelayFamily):
        return _check_delay_design(plant, controller, prefilter, specs, spec, t, step_amplitude,
                                   input_disturbance, output_disturbance, signals, signal_t, omega)
    if _is_response_family(plant):  # frequency responses only: Nyquist and the frequency checks
        stability = closed_loop_stability(plant, controller, plant_unstable_poles=plant_unstable_poles,
                                          plant_origin_poles=plant_origin_poles)
        frequency = check_frequency_specs(plant, controller, specs, prefilter, omega=omega)
        return DesignCheck(stability, frequency, None, spec)
    family = as_state_space_family(plant)
    loops = closed_loop_family(family, controller, prefilter)
    stability = closed_loop_stability(loops, tol=stability_tol)
    frequency = check_frequency_specs(family, controller, specs, prefilter, omega=omega)
    t = _default_time(loops.poles(), stability, spec, 0.0) if t is None else np.asarray(t, dtype=float)
    simulate = lambda tt, **kw: simulate_family(loops, tt, **kw)  # noqa: E731
    return _time_checks(simulate, _final_values(loops, stability.stable), stability, frequency, spec, t,
                        step_amplitude, input_disturbance, output_disturbance, signals, signal_t)


def _is_response_family(plant: Any) -> bool:
    """A callable ``plant(omega) -> (m, n)`` without a state-space form (not LTI, no arrays)."""
    if isinstance(plant, (control.LTI, StateSpaceFamily, tuple, list, np.ndarray)):
        return False
    if callable(getattr(plant, "to_statespace_arrays", None)):
        return False
    return callable(plant)


def _final_values(loops: ClosedLoopFamily, stable: np.ndarray) -> np.ndarray:
    """Closed-loop static gain from the reference per member (inf where not stable)."""
    final = np.full(loops.n_members, np.inf)
    if np.any(stable):
        good = np.flatnonzero(stable)
        sub = ClosedLoopFamily(*(x[..., good] for x in (loops.a, loops.b, loops.c, loops.d)),
                               output_names=loops.output_names)
        final[good] = sub.dcgain()[0, 0]
    return final


def _check_delay_design(plant: DelayFamily, controller: Any, prefilter: Any, specs: Sequence[Any],
                        spec: StepSpec | None, t: np.ndarray | None, step_amplitude: float,
                        input_disturbance: float | None, output_disturbance: float | None,
                        signals: Mapping[str, Any] | None, signal_t: np.ndarray | None,
                        omega: np.ndarray | None) -> DesignCheck:
    """:func:`check_design` of a delay family: Nyquist per member, exact frequency responses,
    delay-line simulations; final values from the rational loop (the delay is 1 at DC)."""
    stability = closed_loop_stability(plant, controller)
    frequency = check_frequency_specs(plant, controller, specs, prefilter, omega=omega)
    rational = closed_loop_family(plant.rational, controller, prefilter)
    if t is None:
        t = _default_time(rational.poles(), stability, spec, float(plant.delay.max()))
    simulate = lambda tt, **kw: simulate_delay_family(plant, controller, tt, prefilter, **kw)  # noqa: E731
    return _time_checks(simulate, _final_values(rational, stability.stable), stability, frequency, spec,
                        np.asarray(t, dtype=float), step_amplitude, input_disturbance, output_disturbance,
                        signals, signal_t)


def _time_checks(simulate: Any, final: np.ndarray, stability: StabilityCheck, frequency: tuple, spec: StepSpec | None,
                 t: np.ndarray, step_amplitude: float, input_disturbance: float | None,
                 output_disturbance: float | None, signals: Mapping[str, Any] | None,
                 signal_t: np.ndarray | None) -> DesignCheck:
    """The step, disturbance and signal simulations of :func:`check_design` and their metrics."""
    responses: dict[str, FamilyTimeResponse] = {}
    responses["step"] = simulate(t, reference=step_amplitude)
    step = step_metrics(t, responses["step"].output, final * step_amplitude, step_amplitude,
                        spec.settling_band if spec else 0.02, control_effort=responses["step"].control)
    disturbances = {}
    for name, amp in (("input_disturbance", input_disturbance), ("output_disturbance", output_disturbance)):
        if amp is not None:
            res = simulate(t, **{name: float(amp)})
            responses[f"{name}_step"] = res
            disturbances[f"{name}_step"] = ResponseMetrics.from_response(f"{name}_step", res)
    signal_results = {}
    if signals:
        ts = t if signal_t is None else np.asarray(signal_t, dtype=float)
        for name, sig in signals.items():
            if name in responses:
                raise ValueError(f"signals: name {name!r} clashes with a built-in test")
            res = simulate(ts, reference=sig)
            responses[name] = res
            signal_results[name] = ResponseMetrics.from_response(name, res)
    return DesignCheck(stability, frequency, step, spec, disturbances, signal_results, responses)
