# Over 600 lines because: the tolerance models are derived from the step spec they implement.
"""QFT performance specifications and time-domain tracking tolerance models.

With ``L = G P`` the loop and ``F`` the prefilter:

============================  ==============================  ===========================
spec (``kind``)               closed-loop function             requirement
============================  ==============================  ===========================
``stability``                 ``L/(1+L)``                      ``|.| <= W`` (robust margins)
``output_disturbance``        ``1/(1+L)``                      ``|.| <= W``
``input_disturbance``         ``P/(1+L)``                      ``|.| <= W``
``control_effort``            ``G/(1+L)``                      ``|.| <= W``
``sensor_noise``              ``L/(1+L)``                      ``|.| <= W``
``tracking``                  ``F L/(1+L)``                    ``B_L <= |.| <= B_U``
``tracking_error``            ``1 - F L/(1+L)``                ``|.| <= W``
``reference_control_effort``  ``F G/(1+L)``                    ``|.| <= W``
``general``                   ``(A + B L)/(C + D L)``          ``|.| <= W``
============================  ==============================  ===========================

The last three are :class:`GeneralSpec` objects (the QFT toolbox's ``genbnds`` form, with
``A, B, C, D`` constants, functions of omega, or functions of omega and the plant value): their
bounds are exact, closed form (:func:`~trilayer.runtime.qft.horowitz.general_intervals`). The
prefilter ``F`` of ``tracking_error`` and ``reference_control_effort`` is not known when the
bounds are computed: the spec carries the ``F`` to assume (default 1, the one-degree-of-freedom
loop; e.g. a first guess of the prefilter), and :func:`~trilayer.runtime.qft.checks.check_design`
checks the real one.

``W`` is a constant or a callable of ``omega``; each spec applies over its own band
``(omega_min, omega_max)`` (inclusive). Tracking enters the bounds as the allowed spread
``delta_db = 20 log10(B_U / B_L)``; the prefilter then places the response between the models.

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
from typing import Any, Callable, Union

import control
import numpy as np
import scipy.linalg
import scipy.optimize

from .validation import ArgumentTypeError, check_omega, magnitude, real_array, short_repr

__all__ = [
    "SPEC_KINDS",
    "MAGNITUDE_KINDS",
    "FORMULA",
    "GENERAL_KINDS",
    "ClosedLoopSpec",
    "TrackingSpec",
    "GeneralSpec",
    "tracking_error",
    "reference_control_effort",
    "general_spec",
    "StepSpec",
    "ToleranceCheck",
    "robust_stability",
    "output_disturbance",
    "input_disturbance",
    "control_effort",
    "sensor_noise",
    "margins_from_m",
    "tolerance_models",
    "check_tolerance_models",
]

Limit = Union[float, Callable[[np.ndarray], np.ndarray]]
Band = tuple[float, float]
_MIN_SPREAD_DB = 0.0  # strict ordering |B_U| > |B_L| on the check grid
_WN_MARGIN = 1.01  # after bisection: 1 % faster, so tangencies between grid points are cleared
#: The kinds that bound one closed-loop magnitude by a weight ``W`` (:class:`ClosedLoopSpec`).
MAGNITUDE_KINDS: tuple[str, ...] = ("stability", "output_disturbance", "input_disturbance", "control_effort",
                                    "sensor_noise")
#: The kinds of :class:`GeneralSpec` (``|(A + B L)/(C + D L)| <= W``).
GENERAL_KINDS: tuple[str, ...] = ("tracking_error", "reference_control_effort", "general")
#: Every specification kind: the five closed-loop magnitude kinds, ``"tracking"``, the general kinds.
SPEC_KINDS: tuple[str, ...] = MAGNITUDE_KINDS + ("tracking",) + GENERAL_KINDS
#: The closed-loop function each kind constrains.
FORMULA: dict[str, str] = {
    "stability": "|L/(1+L)|",
    "sensor_noise": "|L/(1+L)|",
    "output_disturbance": "|1/(1+L)|",
    "input_disturbance": "|P/(1+L)|",
    "control_effort": "|G/(1+L)|",
    "tracking": "|F L/(1+L)|",
    "tracking_error": "|1 - F L/(1+L)|",
    "reference_control_effort": "|F G/(1+L)|",
    "general": "|(A + B L)/(C + D L)|",
}


def _check_band(band: tuple[float, float]) -> tuple[float, float]:
    pair = real_array("band", band, "rad/s")
    if pair.shape != (2,):
        raise ValueError(f"band must be a pair (omega_min, omega_max), got {short_repr(band)}")
    lo, hi = float(pair[0]), float(pair[1])
    if not (0.0 <= lo <= hi) or np.isnan(hi):
        raise ValueError(f"band must satisfy 0 <= omega_min <= omega_max, got {band!r}")
    return lo, hi


class _Banded:
    """What every spec shares: a label and the band ``(omega_min, omega_max)`` it applies on."""

    band: tuple[float, float]
    name: str | None
    kind: str

    @property
    def label(self) -> str:
        """Name used in reports."""
        return self.name or self.kind

    def active(self, omega: np.ndarray) -> np.ndarray:
        """Bool: ``omega`` lies in the band."""
        w = check_omega(omega, one_d=False)
        return (w >= self.band[0]) & (w <= self.band[1])


@dataclass(frozen=True)
class ClosedLoopSpec(_Banded):
    """A closed-loop magnitude specification ``|f(L)| <= W(omega)`` over a frequency band.

    Parameters
    ----------
    kind : str
        One of ``"stability"``, ``"output_disturbance"``, ``"input_disturbance"``,
        ``"control_effort"``, ``"sensor_noise"``.
    limit : float, callable or control.LTI
        ``W``: a constant, a callable ``limit(omega) -> array`` (magnitude, linear) or an LTI
        system whose magnitude is used.
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s where the spec applies (inclusive).
    name : str, optional
        Label used in bound sets and reports (default: ``kind``).
    """

    kind: str
    limit: Limit
    band: tuple[float, float] = (0.0, np.inf)
    name: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in MAGNITUDE_KINDS:
            raise ValueError(f"kind must be one of {MAGNITUDE_KINDS}, got {self.kind!r}")
        object.__setattr__(self, "band", _check_band(self.band))
        self._check_limit(self.limit)

    @staticmethod
    def _check_limit(limit: Any) -> None:
        if not callable(limit) and not isinstance(limit, control.LTI):
            try:
                if not isinstance(limit, numbers.Real):
                    raise TypeError
                v = float(limit)
            except (TypeError, ValueError):
                raise ValueError(
                    f"limit must be a number > 0, a callable of omega or an LTI system, got {limit!r}"
                ) from None
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"limit must be > 0 and finite, got {limit!r}")

    def weight(self, omega: np.ndarray) -> np.ndarray:
        """``W(omega)``, linear magnitude, same shape as ``omega``.

        Parameters
        ----------
        omega : array_like
            Frequencies (rad/s), any shape.

        Returns
        -------
        numpy.ndarray
        """
        return magnitude(self.limit, omega, "limit")


def robust_stability(limit: Limit, band: Band = (0.0, np.inf), name: str | None = None) -> ClosedLoopSpec:
    """``|L/(1+L)| <= W`` (see :func:`margins_from_m` for the implied margins).

    Parameters
    ----------
    limit : float, callable or control.LTI
        ``W`` (linear magnitude): a constant, a callable of ``omega`` or an LTI system.
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s where the spec applies (inclusive).
    name : str, optional
        Label (default: the kind).

    Returns
    -------
    ClosedLoopSpec
    """
    return ClosedLoopSpec("stability", limit, band, name)


def output_disturbance(limit: Limit, band: Band = (0.0, np.inf), name: str | None = None) -> ClosedLoopSpec:
    """Disturbance at the plant output: ``|1/(1+L)| <= W``.

    Parameters
    ----------
    limit : float, callable or control.LTI
        ``W`` (linear magnitude): a constant, a callable of ``omega`` or an LTI system.
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s where the spec applies (inclusive).
    name : str, optional
        Label (default: the kind).

    Returns
    -------
    ClosedLoopSpec
    """
    return ClosedLoopSpec("output_disturbance", limit, band, name)


def input_disturbance(limit: Limit, band: Band = (0.0, np.inf), name: str | None = None) -> ClosedLoopSpec:
    """Disturbance at the plant input: ``|P/(1+L)| <= W``.

    Parameters
    ----------
    limit : float, callable or control.LTI
        ``W`` (linear magnitude): a constant, a callable of ``omega`` or an LTI system.
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s where the spec applies (inclusive).
    name : str, optional
        Label (default: the kind).

    Returns
    -------
    ClosedLoopSpec
    """
    return ClosedLoopSpec("input_disturbance", limit, band, name)


def control_effort(limit: Limit, band: Band = (0.0, np.inf), name: str | None = None) -> ClosedLoopSpec:
    """Control effort due to reference or output disturbance: ``|G/(1+L)| <= W``.

    Parameters
    ----------
    limit : float, callable or control.LTI
        ``W`` (linear magnitude): a constant, a callable of ``omega`` or an LTI system.
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s where the spec applies (inclusive).
    name : str, optional
        Label (default: the kind).

    Returns
    -------
    ClosedLoopSpec
    """
    return ClosedLoopSpec("control_effort", limit, band, name)


def sensor_noise(limit: Limit, band: Band = (0.0, np.inf), name: str | None = None) -> ClosedLoopSpec:
    """Sensor noise to output: ``|L/(1+L)| <= W``.

    Parameters
    ----------
    limit : float, callable or control.LTI
        ``W`` (linear magnitude): a constant, a callable of ``omega`` or an LTI system.
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s where the spec applies (inclusive).
    name : str, optional
        Label (default: the kind).

    Returns
    -------
    ClosedLoopSpec
    """
    return ClosedLoopSpec("sensor_noise", limit, band, name)


Coefficient = Union[complex, Callable[..., np.ndarray], control.LTI]


def _coefficient(value: Any, omega: np.ndarray, plant: np.ndarray, name: str) -> np.ndarray:
    """A coefficient at ``omega`` for plant values ``plant`` (broadcast to their shape)."""
    if isinstance(value, control.LTI):
        from .validation import lti_frequency_response

        out = lti_frequency_response(value, omega, name, proper=False)
    elif callable(value):
        try:
            out = value(omega, plant)
        except TypeError:
            out = value(omega)
    elif isinstance(value, numbers.Number) and not isinstance(value, bool):
        out = complex(value)
    else:
        raise ArgumentTypeError(f"{name} must be a number, a callable (omega[, plant]) or an LTI system, "
                                f"got {short_repr(value)}")
    out = np.asarray(out, dtype=complex)
    try:
        out = np.broadcast_to(out, np.broadcast_shapes(np.shape(plant), np.shape(omega)))
    except ValueError:
        raise ValueError(f"{name} returned shape {out.shape}, which does not broadcast with the plant values "
                         f"{np.shape(plant)}") from None
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} is not finite at some frequency")
    return out


@dataclass(frozen=True)
class GeneralSpec(_Banded):
    """``|(A + B L)/(C + D L)| <= W(omega)`` over a band, ``L = G P`` the member's loop.

    The QFT toolbox's general form (``genbnds``, written there with ``G``: its ``B G`` is
    ``(B / P) L`` here, i.e. pass a coefficient that is a function of the plant).

    Parameters
    ----------
    kind : str
        One of :data:`GENERAL_KINDS`.
    limit : float, callable or control.LTI
        ``W`` (linear magnitude).
    a, b, c, d : complex, callable or control.LTI
        Coefficients: a constant, an LTI system (its value at ``j omega``), a callable
        ``f(omega)`` or ``f(omega, plant)`` returning complex values broadcast with the plant
        values ``P_i(j omega)``.
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s (inclusive).
    name : str, optional
        Label (default: ``kind``).
    """

    kind: str
    limit: Limit
    a: Coefficient = 0.0
    b: Coefficient = 1.0
    c: Coefficient = 1.0
    d: Coefficient = 1.0
    band: tuple[float, float] = (0.0, np.inf)
    name: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in GENERAL_KINDS:
            raise ValueError(f"kind must be one of {GENERAL_KINDS}, got {self.kind!r}")
        object.__setattr__(self, "band", _check_band(self.band))
        ClosedLoopSpec._check_limit(self.limit)
        for name in "abcd":
            value = getattr(self, name)
            if not (callable(value) or isinstance(value, control.LTI) or
                    (isinstance(value, numbers.Number) and not isinstance(value, bool))):
                raise ArgumentTypeError(f"{name} must be a number, a callable or an LTI system, got "
                                        f"{short_repr(value)}")

    def weight(self, omega: np.ndarray) -> np.ndarray:
        """``W(omega)``, linear magnitude, same shape as ``omega``.

        Parameters
        ----------
        omega : array_like
            Frequencies (rad/s), any shape.

        Returns
        -------
        numpy.ndarray
        """
        return magnitude(self.limit, omega, "limit")

    def coefficients(self, omega: Any, plant: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C, D)`` at ``omega`` for the plant values ``plant`` (broadcast together).

        Parameters
        ----------
        omega : array_like
            Frequencies (rad/s).
        plant : array_like
            Complex plant values ``P_i(j omega)``, broadcast with ``omega``.

        Returns
        -------
        tuple of numpy.ndarray
        """
        w = check_omega(omega, one_d=False)
        p = np.asarray(plant, dtype=complex)
        return tuple(_coefficient(getattr(self, k), w, p, k.upper()) for k in "abcd")

    def value(self, omega: Any, plant: Any, loop: Any) -> np.ndarray:
        """``|(A + B L)/(C + D L)|`` for plant values and loops ``L`` (broadcast; ``inf`` at a pole).

        Parameters
        ----------
        omega : array_like
            Frequencies (rad/s).
        plant, loop : array_like
            ``P`` and ``L = G P`` at those frequencies.

        Returns
        -------
        numpy.ndarray
        """
        a, b, c, d = self.coefficients(omega, plant)
        l = np.asarray(loop, dtype=complex)
        with np.errstate(divide="ignore", invalid="ignore"):
            mag = np.abs((a + b * l) / (c + d * l))
        return np.where(np.isnan(mag), np.inf, mag)


def _prefilter_value(prefilter: Any, omega: np.ndarray) -> np.ndarray:
    if prefilter is None:
        return np.ones(np.shape(omega), complex)
    if isinstance(prefilter, control.LTI) or (hasattr(prefilter, "zeros") and hasattr(prefilter, "poles")):
        from .validation import lti_frequency_response

        return lti_frequency_response(prefilter, omega, "prefilter")
    if callable(prefilter):
        return np.asarray(prefilter(omega), dtype=complex)
    return np.full(np.shape(omega), complex(prefilter))


def tracking_error(limit: Limit, band: Band = (0.0, np.inf), prefilter: Any = None,
                   name: str | None = None) -> GeneralSpec:
    """Tracking error ``|1 - F L/(1+L)| = |(1 + (1 - F) L)/(1 + L)| <= W`` (``e = r - y`` per unit ``r``).

    Parameters
    ----------
    limit : float, callable or control.LTI
        ``W`` (linear magnitude).
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s.
    prefilter : control.LTI, Controller, callable or number, optional
        The ``F`` assumed by the bounds (default 1: ``|1/(1+L)|``, the weighted sensitivity on
        the reference path). :func:`~trilayer.runtime.qft.checks.check_design` uses the real one.
    name : str, optional
        Label (default: the kind).

    Returns
    -------
    GeneralSpec
    """
    one_minus_f = lambda w: 1.0 - _prefilter_value(prefilter, w)  # noqa: E731
    return GeneralSpec("tracking_error", limit, 1.0, one_minus_f, 1.0, 1.0, band, name)


def reference_control_effort(limit: Limit, band: Band = (0.0, np.inf), prefilter: Any = None,
                             name: str | None = None) -> GeneralSpec:
    """Control effort due to the reference through the prefilter: ``|F G/(1+L)| <= W``.

    With ``G = L / P``: ``A = 0``, ``B = F / P``, ``C = D = 1``.

    Parameters
    ----------
    limit : float, callable or control.LTI
        ``W`` (linear magnitude).
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s.
    prefilter : control.LTI, Controller, callable or number, optional
        The ``F`` assumed by the bounds (default 1, then the spec equals ``control_effort``).
    name : str, optional
        Label (default: the kind).

    Returns
    -------
    GeneralSpec
    """
    f_over_p = lambda w, p: _prefilter_value(prefilter, w) / p  # noqa: E731
    return GeneralSpec("reference_control_effort", limit, 0.0, f_over_p, 1.0, 1.0, band, name)


def general_spec(limit: Limit, a: Coefficient, b: Coefficient, c: Coefficient, d: Coefficient,
                 band: Band = (0.0, np.inf), name: str | None = None) -> GeneralSpec:
    """``|(A + B L)/(C + D L)| <= W`` with any coefficients (see :class:`GeneralSpec`).

    Parameters
    ----------
    limit : float, callable or control.LTI
        ``W`` (linear magnitude).
    a, b, c, d : complex, callable or control.LTI
        The coefficients (functions of ``omega`` or of ``omega`` and the plant value allowed).
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s.
    name : str, optional
        Label (default ``"general"``).

    Returns
    -------
    GeneralSpec
    """
    return GeneralSpec("general", limit, a, b, c, d, band, name)


def margins_from_m(m: float) -> tuple[float, float]:
    """Gain and phase margins guaranteed by ``|L/(1+L)| <= M``.

    Parameters
    ----------
    m : float
        The M-circle level, > 1 for the usual margins.

    Returns
    -------
    gain_margin_db, phase_margin_deg : float
        ``20 log10(1 + 1/M)`` and ``2 arcsin(1/(2M))`` in degrees (for ``M >= 0.5``).
    """
    m = float(m)
    if not np.isfinite(m) or m < 0.5:
        raise ValueError(f"m must be finite and >= 0.5, got {m!r}")
    return 20.0 * np.log10(1.0 + 1.0 / m), float(np.rad2deg(2.0 * np.arcsin(1.0 / (2.0 * m))))


@dataclass(frozen=True)
class TrackingSpec(_Banded):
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
        object.__setattr__(self, "band", _check_band(self.band))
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


# --------------------------------------------------------------------------------------------
# time-domain specs -> tolerance models
# --------------------------------------------------------------------------------------------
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
