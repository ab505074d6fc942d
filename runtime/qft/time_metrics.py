"""Step-response metrics, step-spec envelopes and peak values of simulated family responses.

Definitions follow ``control.step_info``; every metric is an ``(m,)`` array over the members.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .time_signals import FamilyTimeResponse
from .tracking_specs import StepSpec
from .validation import check_real, real_array, short_repr

__all__ = ["StepMetrics", "ResponseMetrics", "step_metrics", "step_envelope"]


@dataclass(frozen=True)
class StepMetrics:
    """Step-response metrics per member (``(m,)`` arrays), ``control.step_info`` definitions.

    Overshoot is a fraction of the final value (``step_info`` reports percent).  A metric that
    does not exist on the simulated horizon is ``inf`` (never reached the rise level, left the
    settling band at the last sample, unstable member, zero final value).

    Attributes
    ----------
    final_value, overshoot, undershoot, settling_time, rise_time, peak, peak_time : numpy.ndarray
        Per member.
    steady_state_error : numpy.ndarray
        ``|r - final_value| / |r|`` per member (``inf`` for unstable members).
    peak_control : numpy.ndarray
        ``max |u|`` per member.
    settling_band : float
        The band used.
    """

    final_value: np.ndarray
    overshoot: np.ndarray
    undershoot: np.ndarray
    settling_time: np.ndarray
    rise_time: np.ndarray
    peak: np.ndarray
    peak_time: np.ndarray
    steady_state_error: np.ndarray
    peak_control: np.ndarray
    settling_band: float


def step_metrics(t: np.ndarray, y: np.ndarray, final_value: np.ndarray, reference: float = 1.0,
                 settling_band: float = 0.02, rise_limits: tuple[float, float] = (0.1, 0.9),
                 control_effort: np.ndarray | None = None) -> StepMetrics:
    """Overshoot, settling and rise time, peak and steady-state error of step responses.

    Definitions follow ``control.step_info`` on the samples (no interpolation): rise time from
    the first sample at ``rise_limits[0]`` to the first at ``rise_limits[1]`` of the final value;
    settling time is the first sample after the last one with ``|y/y_final - 1| >= band``.

    Parameters
    ----------
    t : numpy.ndarray
        Time grid ``(n_t,)``.
    y : numpy.ndarray
        Responses ``(m, n_t)``.
    final_value : numpy.ndarray
        ``y(inf)`` per member ``(m,)`` (e.g. the closed-loop static gain times the step); a
        non-finite value marks a member without a final value (unstable).
    reference : float
        Step amplitude, for the steady-state error.
    settling_band : float
        Relative half-width of the settling band.
    rise_limits : (float, float)
        Fractions of the final value that define the rise time.
    control_effort : numpy.ndarray, optional
        Control signals ``(m, n_t)`` for ``peak_control`` (else zeros).

    Returns
    -------
    StepMetrics
    """
    t = real_array("t", t, "s")
    y = np.atleast_2d(real_array("y", y))
    if t.ndim != 1 or y.ndim != 2 or y.shape[1] != t.size:
        raise ValueError(f"y: expected shape (m, {t.size}) matching t, got {y.shape}")
    try:
        yf = np.broadcast_to(real_array("final_value", final_value), y.shape[:1]).copy()
    except ValueError:
        raise ValueError(f"final_value: expected a scalar or one value per member ({y.shape[0]},), "
                         f"got shape {np.shape(final_value)}") from None
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise ValueError(f"t: expected a finite, strictly increasing time grid, got {short_repr(t)}")
    settling_band = check_real("settling_band", settling_band)
    reference = check_real("reference", reference)
    if not np.all(np.isfinite(y)):
        raise ValueError("y: contains NaN or inf")
    if not (0 < settling_band < 1):
        raise ValueError(f"settling_band: expected 0 < band < 1, got {settling_band!r}")
    if not (0 <= rise_limits[0] < rise_limits[1] <= 1):
        raise ValueError(f"rise_limits: expected 0 <= lo < hi <= 1, got {rise_limits!r}")
    if reference == 0 or not math.isfinite(reference):
        raise ValueError(f"reference: expected a finite non-zero step amplitude, got {reference!r}")
    valid = np.isfinite(yf) & (yf != 0)
    safe = np.where(valid, yf, 1.0)[:, None]
    sign = np.sign(safe)
    rows = np.arange(y.shape[0])

    def first_time(mask: np.ndarray) -> np.ndarray:
        hit = mask.any(axis=1)
        return np.where(hit, t[np.argmax(mask, axis=1)], np.inf)

    rise = first_time(sign * (y - rise_limits[1] * safe) >= 0) - first_time(sign * (y - rise_limits[0] * safe) >= 0)
    outside = np.abs(y / safe - 1.0) >= settling_band
    last = y.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1)
    settle = np.where(~outside.any(axis=1), t[0],
                      np.where(last >= y.shape[1] - 1, np.inf, t[np.minimum(last + 1, y.shape[1] - 1)]))
    over = np.maximum((sign * y).max(axis=1) - np.abs(safe[:, 0]), 0.0) / np.abs(safe[:, 0])
    under = np.maximum(-(sign * y).min(axis=1), 0.0) / np.abs(safe[:, 0])
    ipk = np.argmax(np.abs(y), axis=1)
    peak, peak_time = np.abs(y[rows, ipk]), t[ipk]
    sse = np.abs(reference - np.where(np.isfinite(yf), yf, np.inf)) / abs(reference)
    inf = np.full(y.shape[0], np.inf)
    peak_u = np.zeros(y.shape[0]) if control_effort is None else np.max(np.abs(control_effort), axis=1)
    return StepMetrics(
        final_value=yf,
        overshoot=np.where(valid, over, inf),
        undershoot=np.where(valid, under, inf),
        settling_time=np.where(valid, settle, inf),
        rise_time=np.where(valid, np.where(np.isnan(rise), np.inf, rise), inf),
        peak=peak, peak_time=peak_time,
        steady_state_error=np.where(np.isfinite(yf), sse, inf),
        peak_control=peak_u, settling_band=float(settling_band))


def step_envelope(t: np.ndarray, spec: StepSpec, amplitude: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Time-domain tolerance envelope of a step spec, for plots.

    Upper: ``(1 + overshoot) A`` until the settling time, then ``(1 + band) A``; lower: ``-inf``
    until the settling time, then ``(1 - band) A`` (NaN where a side is unconstrained, so that
    matplotlib leaves it blank).

    Parameters
    ----------
    t : numpy.ndarray
        Time grid.
    spec : StepSpec
        The requirements.
    amplitude : float
        Step amplitude ``A``.

    Returns
    -------
    lower, upper : numpy.ndarray
    """
    if not isinstance(spec, StepSpec):
        raise TypeError(f"spec: expected a StepSpec, got {spec!r}")
    t = real_array("t", t, "s")
    band = spec.settling_band
    ts = spec.settling_time if spec.settling_time is not None else np.inf
    top = (1 + spec.overshoot) if spec.overshoot is not None else np.nan
    upper = np.where(t < ts, top, 1 + band) * amplitude
    lower = np.where(t < ts, np.nan, (1 - band) * amplitude)
    return lower, upper


@dataclass(frozen=True)
class ResponseMetrics:
    """Peak values of a family's response to one test signal or disturbance (``(m,)`` arrays).

    Attributes
    ----------
    name : str
        The test (e.g. ``"input_disturbance_step"`` or a signal name).
    peak_output, peak_error, peak_control : numpy.ndarray
        ``max |y|``, ``max |r - y|`` and ``max |u|`` over the horizon.
    rms_error : numpy.ndarray
        Root mean square of ``r - y`` over the horizon.
    final_output : numpy.ndarray
        ``y`` at the last sample.
    peak_extra : numpy.ndarray
        ``max |extra_k|`` per extra plant output, ``(n_extra, m)``.
    """

    name: str
    peak_output: np.ndarray
    peak_error: np.ndarray
    peak_control: np.ndarray
    rms_error: np.ndarray
    final_output: np.ndarray
    peak_extra: np.ndarray


    @classmethod
    def from_response(cls, name: str, res: FamilyTimeResponse) -> "ResponseMetrics":
        """Peak values of one family time response.

        Parameters
        ----------
        name : str
            The test's name.
        res : FamilyTimeResponse
            The simulated responses.

        Returns
        -------
        ResponseMetrics
        """
        return cls(name, np.abs(res.output).max(axis=1), np.abs(res.error).max(axis=1),
                   np.abs(res.control).max(axis=1), np.sqrt(np.mean(res.error ** 2, axis=1)),
                   res.output[:, -1].copy(), np.abs(res.extra).max(axis=2))
