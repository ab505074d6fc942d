"""The 2-DOF tracking spec and the time-domain tolerance models it is built from.

Tolerance models from time-domain specs (:func:`tolerance_models`), in the spirit of
Horowitz and of Yaniv (*Quantitative Feedback Design of Linear and Nonlinear Control Systems*,
1999): the admissible step responses lie between the responses of a fast underdamped upper model
and a slow overdamped lower model.

* Upper: ``B_U(s) = (1 + e) wn**2 / (s**2 + 2 zeta wn s + wn**2)``; ``zeta`` gives exactly the
  allowed overshoot ``Mp = exp(-pi zeta / sqrt(1 - zeta**2))`` (relative to the final value);
  ``wn`` is the smallest value making its settling time (band ``beta`` around the final value)
  ``<= t_s`` and its 10-90 % rise time ``<= t_r``.
* Lower: ``B_L(s) = (1 - e) sigma**2 p / ((s + sigma)**2 (s + p))`` with ``p = pole_ratio *
  sigma`` (third order: its magnitude falls faster than ``B_U`` above the bandwidth, so the
  allowed spread grows with frequency, as in Horowitz's construction); ``sigma`` is the
  smallest value making its settling time ``<= t_s`` and its rise time ``<= t_r``.
* ``e`` is the allowed steady-state error (DC gains ``1 + e`` and ``1 - e``).
* If ``|B_U| <= |B_L|`` anywhere (the time envelopes do not order the magnitudes), ``wn`` is
  raised (bisection, then 1 % more) until ``|B_U| > |B_L|`` on a dense log grid over six decades around the
  models' poles: a faster upper model still meets every time spec, and the tracking spread
  ``20 log10(|B_U|/|B_L|)`` must be positive for the bounds.

Both models scale with a single frequency (``wn`` or ``sigma``), so each time scales as
``1/wn``: the normalised times are found once on the exact step response (matrix exponential,
root-bracketed) and the frequency follows in closed form. :func:`check_tolerance_models`
verifies the models independently with :func:`control.step_info`.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg
import scipy.optimize

from .spec_base import Banded, check_band
from .validation import ArgumentTypeError, magnitude, short_repr

__all__ = ["TrackingSpec", "StepSpec", "ToleranceCheck", "tolerance_models", "check_tolerance_models"]

_MIN_SPREAD_DB = 0.0  # strict ordering |B_U| > |B_L| on the check grid
_WN_MARGIN = 1.01  # after bisection: 1 % faster, so tangencies between grid points are cleared


@dataclass(frozen=True)
class TrackingSpec(Banded):
    """2-DOF tracking ``B_L(omega) <= |F L/(1+L)| <= B_U(omega)`` over a band.

    Parameters
    ----------
    upper, lower : control.LTI, callable or float
        Tolerance models ``B_U`` and ``B_L`` (LTI systems, callables of omega returning
        magnitudes, or constant magnitudes > 0); ``B_U > B_L`` wherever the spec is active.
    band : (float, float)
        Band in rad/s where the spec applies.
    name : str, optional
        Label used in bound sets and reports (default: ``"tracking"``).
    kind : str
        Always ``"tracking"``.
    """

    upper: object
    lower: object
    band: tuple[float, float] = (0.0, np.inf)
    name: str | None = None
    kind: str = "tracking"

    def __post_init__(self) -> None:
        object.__setattr__(self, "band", check_band(self.band))
        if self.kind != "tracking":
            raise ValueError(f"kind of a TrackingSpec is 'tracking', got {self.kind!r}")
        for name in ("upper", "lower"):
            value = getattr(self, name)
            if callable(value) or isinstance(value, control.LTI):
                continue
            if isinstance(value, (str, bytes, bool)) or not isinstance(value, numbers.Real):
                raise ArgumentTypeError(f"{name} must be an LTI system, a callable of omega or a number "
                                        f"> 0, got {short_repr(value)} ({type(value).__name__})")
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite magnitude > 0, got {short_repr(value)}")
        if isinstance(self.upper, numbers.Real) and isinstance(self.lower, numbers.Real) \
                and not self.upper > self.lower:
            raise ValueError(f"upper must exceed lower, got upper={self.upper!r}, lower={self.lower!r}")

    def upper_magnitude(self, omega: np.ndarray) -> np.ndarray:
        """``|B_U(j omega)|``.

        Parameters
        ----------
        omega : array_like
            Frequencies (rad/s), any shape.

        Returns
        -------
        numpy.ndarray
        """
        return magnitude(self.upper, omega, "upper")

    def lower_magnitude(self, omega: np.ndarray) -> np.ndarray:
        """``|B_L(j omega)|``.

        Parameters
        ----------
        omega : array_like
            Frequencies (rad/s), any shape.

        Returns
        -------
        numpy.ndarray
        """
        return magnitude(self.lower, omega, "lower")

    def delta_db(self, omega: np.ndarray) -> np.ndarray:
        """Allowed spread ``20 log10(|B_U| / |B_L|)`` in dB (> 0 required).

        Parameters
        ----------
        omega : array_like
            Frequencies (rad/s), any shape.

        Returns
        -------
        numpy.ndarray
        """
        d = 20.0 * np.log10(self.upper_magnitude(omega) / self.lower_magnitude(omega))
        if np.any(d <= 0):
            w = np.broadcast_to(np.asarray(omega, float), d.shape)
            raise ValueError(f"upper must exceed lower; |B_U/B_L| <= 1 at omega={w[d <= 0].ravel()[0]!r}")
        return d

    @classmethod
    def from_step_spec(
        cls, spec: "StepSpec", band: tuple[float, float] = (0.0, np.inf), name: str | None = None
    ) -> "TrackingSpec":
        """Tracking spec whose models come from :func:`tolerance_models`.

        Parameters
        ----------
        spec : StepSpec
            Step-response requirements (``overshoot`` and ``settling_time`` needed).
        band : (float, float)
            Band in rad/s where the tracking spec applies.
        name : str, optional
            Label (default ``"tracking"``).

        Returns
        -------
        TrackingSpec
        """
        upper, lower = tolerance_models(spec)
        return cls(upper, lower, band, name)


@dataclass(frozen=True)
class StepSpec:
    """Step-response requirements of the tracking loop: tolerance models and time-domain checks.

    Every field but ``settling_band`` and ``pole_ratio`` may be ``None`` (not constrained).
    :func:`tolerance_models` needs ``overshoot`` and ``settling_time``; the design check
    (:func:`~trilayer.runtime.qft.checks.check_design`) checks each field that is set.

    Parameters
    ----------
    overshoot : float or None
        Allowed overshoot as a fraction of the final value (0.1 = 10 %), in [0, 1).
    settling_time : float or None
        Time in s after which the response stays within ``settling_band`` of its final value.
    settling_band : float
        Relative settling band (0.02 = 2 %), in (0, 0.5).
    rise_time : float or None
        Maximum 10-90 % rise time in s (None: only the settling time constrains the speed).
    steady_state_error : float or None
        Allowed steady-state error ``|r - y(inf)| / |r|``, in [0, 0.5) (None: not checked, and
        0 for the tolerance models).
    pole_ratio : float
        Ratio of the far pole of the lower tolerance model to its double pole (> 1).
    """

    overshoot: float | None = None
    settling_time: float | None = None
    settling_band: float = 0.02
    rise_time: float | None = None
    steady_state_error: float | None = None
    pole_ratio: float = 10.0

    def __post_init__(self) -> None:
        optional = ("overshoot", "settling_time", "rise_time", "steady_state_error")
        for name in ("overshoot", "settling_time", "settling_band", "steady_state_error", "pole_ratio", "rise_time"):
            value = getattr(self, name)
            if value is None and name in optional:
                continue
            if not isinstance(value, numbers.Real) or isinstance(value, bool):  # also rejects strings such as "1"
                raise ArgumentTypeError(f"{name} must be a real number, got {short_repr(value)}")
            object.__setattr__(self, name, float(value))
        checks = [
            ("overshoot", self.overshoot, lambda v: 0.0 <= v < 1.0, "[0, 1)"),
            ("settling_time", self.settling_time, lambda v: 0.0 < v < np.inf, "> 0"),
            ("settling_band", self.settling_band, lambda v: 0.0 < v < 0.5, "(0, 0.5)"),
            ("steady_state_error", self.steady_state_error, lambda v: 0.0 <= v < 0.5, "[0, 0.5)"),
            ("pole_ratio", self.pole_ratio, lambda v: 1.0 < v < np.inf, "> 1"),
            ("rise_time", self.rise_time, lambda v: 0.0 < v < np.inf, "> 0"),
        ]
        for name, value, ok, expected in checks:
            if value is not None and not ok(value):
                raise ValueError(f"{name} = {value!r} is out of range; expected {expected}")

    def _require(self, *names: str) -> None:
        for name in names:
            if getattr(self, name) is None:
                raise ValueError(f"spec.{name}: required for the tolerance models, got None")


def _step(sys: control.StateSpace, t: float) -> float:
    """Exact step response of a (stable) state-space model at time t (matrix exponential)."""
    a, b, c, d = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
    n = a.shape[0]
    # augmented exponential: [[A, B], [0, 0]] gives the integral of e^{A tau} B
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n], aug[:n, n:] = a, b
    x = scipy.linalg.expm(aug * t)[:n, n:]
    return float((c @ x + d)[0, 0])


def _normalised_times(sys: control.StateSpace, band: float, horizon: float) -> tuple[float, float]:
    """(settling time, 10-90 % rise time) of the unit-DC-gain model ``sys`` (exact crossings)."""
    t = np.linspace(0.0, horizon, 4001)
    y = np.ravel(control.step_response(sys, T=t).outputs)  # grid to bracket, exact refinement below
    final = float(np.asarray(control.dcgain(sys)))
    out = np.abs(y - final) > band * final
    last = np.flatnonzero(out)
    if last.size == 0 or last[-1] == t.size - 1:
        raise RuntimeError("the step response does not settle within the horizon")  # pragma: no cover
    k = last[-1]
    f_settle = lambda s: abs(_step(sys, s) - final) - band * final  # noqa: E731
    t_settle = scipy.optimize.brentq(f_settle, t[k], t[k + 1], xtol=1e-13 * horizon)

    def crossing(level: float) -> float:
        j = int(np.argmax(y >= level * final))
        return scipy.optimize.brentq(lambda s: _step(sys, s) - level * final, t[j - 1], t[j], xtol=1e-13 * horizon)

    return t_settle, crossing(0.9) - crossing(0.1)


def _upper_model(zeta: float, wn: float, gain: float) -> control.TransferFunction:
    return control.tf([gain * wn * wn], [1.0, 2.0 * zeta * wn, wn * wn])


def _lower_model(sigma: float, ratio: float, gain: float) -> control.TransferFunction:
    p = ratio * sigma
    return control.tf([gain * sigma * sigma * p], np.polymul([1.0, 2.0 * sigma, sigma * sigma], [1.0, p]))


def tolerance_models(spec: StepSpec) -> tuple[control.TransferFunction, control.TransferFunction]:
    """Upper and lower tracking tolerance models meeting time-domain specs.

    Parameters
    ----------
    spec : StepSpec

    Returns
    -------
    upper, lower : control.TransferFunction
        ``B_U`` (second order, overshoot exactly ``spec.overshoot``) and ``B_L`` (third
        order, overdamped); see the module docstring for the construction.
    """
    if not isinstance(spec, StepSpec):
        raise TypeError(f"spec must be a StepSpec, got {type(spec).__name__}")
    spec._require("overshoot", "settling_time")
    mp, e = spec.overshoot, spec.steady_state_error or 0.0
    if mp > 0:
        log_mp = np.log(mp)
        zeta = float(-log_mp / np.sqrt(np.pi**2 + log_mp**2))
    else:
        zeta = 1.0
    unit_u = control.ss(_upper_model(zeta, 1.0, 1.0))
    ts_u, tr_u = _normalised_times(unit_u, spec.settling_band, 60.0 / zeta)
    unit_l = control.ss(_lower_model(1.0, spec.pole_ratio, 1.0))
    ts_l, tr_l = _normalised_times(unit_l, spec.settling_band, 60.0)
    # each time scales as 1/frequency: the smallest frequency meeting every requested time
    wn = ts_u / spec.settling_time
    sigma = ts_l / spec.settling_time
    if spec.rise_time is not None:
        wn = max(wn, tr_u / spec.rise_time)
        sigma = max(sigma, tr_l / spec.rise_time)
    lower = _lower_model(sigma, spec.pole_ratio, 1.0 - e)
    # a faster upper model still meets every time spec; raise wn until |B_U| > |B_L| everywhere
    if _min_spread_db(_upper_model(zeta, wn, 1.0 + e), lower, sigma) <= _MIN_SPREAD_DB:
        lo, hi = np.log(wn), np.log(wn) + np.log(2.0)
        while _min_spread_db(_upper_model(zeta, np.exp(hi), 1.0 + e), lower, sigma) <= _MIN_SPREAD_DB:
            lo, hi = hi, hi + np.log(2.0)
        for _ in range(40):  # bisection on log(wn)
            mid = 0.5 * (lo + hi)
            ok = _min_spread_db(_upper_model(zeta, np.exp(mid), 1.0 + e), lower, sigma) > _MIN_SPREAD_DB
            lo, hi = (lo, mid) if ok else (mid, hi)
        wn = float(np.exp(hi)) * _WN_MARGIN
    return _upper_model(zeta, wn, 1.0 + e), lower


def _spread_grid(scale: float) -> np.ndarray:
    return scale * np.logspace(-3, 3, 2001)


def _min_spread_db(upper: control.LTI, lower: control.LTI, scale: float) -> float:
    """min over a dense log grid (around ``scale``) of 20 log10 |B_U / B_L|."""
    w = _spread_grid(scale)
    return float(np.min(20 * np.log10(np.abs(upper(1j * w)) / np.abs(lower(1j * w)))))


@dataclass(frozen=True)
class ToleranceCheck:
    """Step-response figures of the tolerance models and whether they meet the spec.

    Attributes
    ----------
    upper_overshoot, upper_settling_time, upper_rise_time : float
        Of ``B_U`` (overshoot as a fraction).
    lower_overshoot, lower_settling_time, lower_rise_time : float
        Of ``B_L``.
    upper_final, lower_final : float
        Steady-state values (DC gains).
    ok : bool
        Every spec met (within ``rtol`` of the time grid used by :func:`control.step_info`).
    failures : tuple of str
        Human-readable list of the spec that are not met.
    """

    upper_overshoot: float
    upper_settling_time: float
    upper_rise_time: float
    lower_overshoot: float
    lower_settling_time: float
    lower_rise_time: float
    upper_final: float
    lower_final: float
    ok: bool
    failures: tuple[str, ...]


def check_tolerance_models(
    upper: control.LTI, lower: control.LTI, spec: StepSpec, rtol: float = 2e-3
) -> ToleranceCheck:
    """Check that the tolerance models themselves meet the time-domain specs.

    Uses :func:`control.step_info` on a dense time grid (independent of the construction).

    Parameters
    ----------
    upper, lower : control.LTI
        Tolerance models ``B_U`` and ``B_L``.
    spec : StepSpec
    rtol : float
        Relative slack for grid resolution on the times and overshoot.

    Returns
    -------
    ToleranceCheck
    """
    if not isinstance(spec, StepSpec):
        raise TypeError(f"spec must be a StepSpec, got {type(spec).__name__}")
    spec._require("overshoot", "settling_time")
    for name, sys in (("upper", upper), ("lower", lower)):
        if not isinstance(sys, control.LTI):
            raise TypeError(f"{name} must be a python-control LTI system, got {type(sys).__name__}")
    poles = np.concatenate([np.ravel(control.poles(upper)), np.ravel(control.poles(lower))])
    slowest = 1.0 / np.min(np.abs(poles.real))
    t = np.linspace(0.0, max(4.0 * spec.settling_time, 15.0 * slowest), 40001)
    info = {}
    for key, sys in (("upper", upper), ("lower", lower)):
        info[key] = control.step_info(
            sys, T=t, SettlingTimeThreshold=spec.settling_band, RiseTimeLimits=(0.1, 0.9)
        )
    fails = []
    u, lo = info["upper"], info["lower"]
    if u["Overshoot"] / 100.0 > spec.overshoot * (1 + rtol) + 1e-9:
        fails.append(f"upper overshoot {u['Overshoot'] / 100:.4g} > {spec.overshoot}")
    if lo["Overshoot"] / 100.0 > spec.overshoot * (1 + rtol) + 1e-9:
        fails.append(f"lower overshoot {lo['Overshoot'] / 100:.4g} > {spec.overshoot}")
    for key, name in (("upper", "upper"), ("lower", "lower")):
        if info[key]["SettlingTime"] > spec.settling_time * (1 + rtol):
            fails.append(f"{name} settling time {info[key]['SettlingTime']:.4g} > {spec.settling_time}")
        if spec.rise_time is not None and info[key]["RiseTime"] > spec.rise_time * (1 + rtol):
            fails.append(f"{name} rise time {info[key]['RiseTime']:.4g} > {spec.rise_time}")
    scale = float(np.max(np.abs(np.concatenate([np.ravel(control.poles(upper)), np.ravel(control.poles(lower))]))))
    spread = _min_spread_db(upper, lower, scale)
    if spread <= 0:
        fails.append(f"|B_U| <= |B_L| somewhere (min spread {spread:.3g} dB)")
    e = spec.steady_state_error or 0.0
    for key in ("upper", "lower"):
        if abs(info[key]["SteadyStateValue"] - 1.0) > e + 1e-9:
            fails.append(f"{key} steady-state error {abs(info[key]['SteadyStateValue'] - 1):.4g} > {e}")
    return ToleranceCheck(
        float(u["Overshoot"]) / 100.0, float(u["SettlingTime"]), float(u["RiseTime"]),
        float(lo["Overshoot"]) / 100.0, float(lo["SettlingTime"]), float(lo["RiseTime"]),
        float(u["SteadyStateValue"]), float(lo["SteadyStateValue"]), not fails, tuple(fails),
    )
