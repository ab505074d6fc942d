"""QFT specifications from hardware limits: noise-driven control effort, sensor noise at the
output, and robust stability against unmodelled dynamics (a multiplicative uncertainty weight).

For any plant: the caller supplies the numbers (an amplifier's voltage limit, a sensor's noise,
the bandwidths and delays the design model leaves out).

* Sensor noise ``n`` (RMS) enters the loop like a reference: the control voltage it causes is
  ``G/(1+L) n`` and the output motion ``L/(1+L) n``. Bounding the peak gains bounds the RMS
  responses (the RMS of a filtered signal is at most the peak gain times the RMS of the input):
  :func:`noise_effort` gives ``|G/(1+L)| <= fraction * voltage_limit / noise_rms``,
  :func:`noise_output` gives ``|L/(1+L)| <= allowed_rms / noise_rms``.
* Unmodelled dynamics as multiplicative uncertainty ``P_true = P (1 + Delta W)``,
  ``|Delta| <= 1``: the loop stays stable for every such plant iff ``|W T| < 1``
  (small-gain theorem), i.e. ``|L/(1+L)| <= 1/|W|`` (:func:`unmodelled_dynamics`). The weight
  is the sum of a model-error weight (:func:`model_error_weight`) and the relative error of
  neglected first-order lags and a pure delay (:func:`lag_error`): the magnitude of a sum of
  relative errors is at most the sum of their magnitudes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .specs import ClosedLoopSpec, control_effort, robust_stability, sensor_noise
from .validation import check_real

__all__ = ["noise_effort", "noise_output", "model_error_weight", "lag_error", "unmodelled_dynamics"]


def _positive(name: str, value: float) -> float:
    return check_real(name, value, positive=True)


def noise_effort(voltage_limit: float, noise_rms: float, fraction: float = 1.0,
                 band: tuple[float, float] = (0.0, np.inf), name: str = "noise_effort") -> ClosedLoopSpec:
    """``|G/(1+L)| <= fraction * voltage_limit / noise_rms``: sensor noise keeps the control
    voltage within a share of the actuator's range.

    Parameters
    ----------
    voltage_limit : float
        largest control signal magnitude (e.g. V), > 0.
    noise_rms : float
        sensor noise RMS in the plant's output unit, > 0.
    fraction : float
        share of ``voltage_limit`` the noise may take, in (0, 1].
    band : (float, float)
        rad/s where the bound applies (default all frequencies; the sensor's bandwidth when
        the noise is band-limited).
    name : str
        label.

    Returns
    -------
    ClosedLoopSpec
        kind ``"control_effort"``, limit in control units per output unit.

    Examples
    --------
    >>> from trilayer.runtime import qft
    >>> qft.noise_effort(2.0, 1e-3, 0.1).weight(1.0)  # 2 V, 1 um in mm, 10 %: 200 V/mm
    array(200.)
    """
    voltage_limit = _positive("voltage_limit", voltage_limit)
    noise_rms = _positive("noise_rms", noise_rms)
    fraction = _positive("fraction", fraction)
    if fraction > 1.0:
        raise ValueError(f"fraction must lie in (0, 1], got {fraction!r}")
    return control_effort(fraction * voltage_limit / noise_rms, band, name)


def noise_output(allowed_rms: float, noise_rms: float, band: tuple[float, float] = (0.0, np.inf),
                 name: str = "noise_output") -> ClosedLoopSpec:
    """``|L/(1+L)| <= allowed_rms / noise_rms``: sensor noise moves the output by at most
    ``allowed_rms``.

    Parameters
    ----------
    allowed_rms : float
        allowed RMS output motion caused by the noise, output unit, > 0.
    noise_rms : float
        sensor noise RMS, output unit, > 0.
    band : (float, float)
        rad/s where the bound applies.
    name : str
        label.

    Returns
    -------
    ClosedLoopSpec
        kind ``"sensor_noise"``.
    """
    return sensor_noise(_positive("allowed_rms", allowed_rms) / _positive("noise_rms", noise_rms),
                        band, name)


def model_error_weight(low: float, high: float, trust_frequency: float) -> Callable[[np.ndarray], np.ndarray]:
    """``|W(j omega)|`` of the first-order weight ``W(s) = low (1 + s/a) / (1 + s/b)``: ``low``
    at low frequency, ``high`` at high frequency, 1 at ``trust_frequency``.

    Parameters
    ----------
    low : float
        relative model error at low frequency, in [0, 1).
    high : float
        relative model error at high frequency, > 1.
    trust_frequency : float
        rad/s where ``|W| = 1``.

    Returns
    -------
    callable
        ``omega -> |W(j omega)|`` (array).

    Examples
    --------
    >>> from trilayer.runtime import qft
    >>> w = qft.model_error_weight(0.1, 2.0, 1e3)
    >>> [round(float(x), 3) for x in w([1e-3, 1e3, 1e9])]
    [0.1, 1.0, 2.0]
    """
    low = check_real("low", low)
    high = check_real("high", high)
    wt = _positive("trust_frequency", trust_frequency)
    if not (0.0 <= low < 1.0 < high):
        raise ValueError(f"expected 0 <= low < 1 < high, got low={low!r}, high={high!r}")
    if low == 0.0:
        # W(s) = high (s/a) / (1 + s/a): |W| = 1 at a / sqrt(high^2 - 1)
        a = wt * np.sqrt(high * high - 1.0)

        def weight0(omega: np.ndarray) -> np.ndarray:
            x = 1j * np.asarray(omega, dtype=float) / a
            return np.abs(high * x / (1.0 + x))
        return weight0
    # |W|^2 = low^2 (1 + w^2/a^2) / (1 + w^2/b^2) with b = a high/low; |W(wt)| = 1 gives a
    r = high / low
    a = wt / np.sqrt((1.0 - low * low) / (low * low - 1.0 / (r * r)))
    b = a * r

    def weight(omega: np.ndarray) -> np.ndarray:
        s = 1j * np.asarray(omega, dtype=float)
        return np.abs(low * (1.0 + s / a) / (1.0 + s / b))
    return weight


def lag_error(bandwidths: Sequence[float] = (), delay: float = 0.0) -> Callable[[np.ndarray], np.ndarray]:
    """Relative error ``|1 - e^{-s delay} / prod (1 + s/b_k)|`` of leaving first-order lags and a
    delay out of the design model.

    Parameters
    ----------
    bandwidths : sequence of float
        rad/s, > 0 (e.g. the amplifier's and the sensor's).
    delay : float
        s, >= 0 (e.g. 1.5 sample periods of a digital controller).

    Returns
    -------
    callable
        ``omega -> |error|`` (array).

    Examples
    --------
    >>> from trilayer.runtime import qft
    >>> round(float(qft.lag_error([1e3])(1e3)), 4)  # |1 - 1/(1 + j)|
    0.7071
    """
    bw = np.array([_positive("bandwidths", b) for b in bandwidths], dtype=float)
    delay = check_real("delay", delay)
    if delay < 0:
        raise ValueError(f"delay must be >= 0 s, got {delay!r}")

    def error(omega: np.ndarray) -> np.ndarray:
        s = 1j * np.asarray(omega, dtype=float)
        lag = np.prod(1.0 + s[..., None] / bw, axis=-1) if bw.size else np.ones_like(s)
        return np.abs(1.0 - np.exp(-s * delay) / lag)
    return error


def unmodelled_dynamics(*weights: Callable[[np.ndarray], np.ndarray], limit: float = np.inf,
                        name: str = "unmodelled_dynamics") -> ClosedLoopSpec:
    """Robust stability against multiplicative uncertainty: ``|L/(1+L)| <= min(limit, 1/sum|W_k|)``.

    Parameters
    ----------
    *weights : callable
        ``omega -> |W_k(j omega)|`` (e.g. :func:`model_error_weight`, :func:`lag_error`); their
        sum bounds the relative error of the design model.
    limit : float
        an additional constant cap (e.g. the robust-stability margin ``M``); default none.
    name : str
        label.

    Returns
    -------
    ClosedLoopSpec
        kind ``"stability"`` with a callable limit.

    Examples
    --------
    >>> import numpy as np
    >>> from trilayer.runtime import qft
    >>> spec = qft.unmodelled_dynamics(qft.model_error_weight(0.1, 2.0, 1e3), limit=1.1)
    >>> [round(float(x), 3) for x in spec.weight(np.array([1e-3, 1e3]))]
    [1.1, 1.0]
    """
    if not weights or not all(callable(w) for w in weights):
        raise TypeError(f"weights must be one or more callables omega -> |W|, got {weights!r}")
    cap = check_real("limit", limit) if np.isfinite(limit) else np.inf
    if cap <= 0:
        raise ValueError(f"limit must be > 0, got {limit!r}")

    def bound(omega: np.ndarray) -> np.ndarray:
        w = np.asarray(omega, dtype=float)
        total = sum(np.asarray(f(w), dtype=float) for f in weights)
        with np.errstate(divide="ignore"):
            inv = np.where(total > 0, 1.0 / np.maximum(total, 1e-300), np.inf)
        return np.minimum(inv, cap)
    return robust_stability(bound, name=name)
