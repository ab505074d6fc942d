"""Time grids, exogenous input signals and the result type of the family time simulations.

Shared by :func:`~trilayer.runtime.qft.simulation.simulate_family` and
:func:`~trilayer.runtime.qft.delay_simulation.simulate_delay_family`: a uniform grid, the four
exogenous signals (order :data:`~trilayer.runtime.qft.families.INPUT_NAMES`) sampled on it, and
:class:`FamilyTimeResponse`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .families import INPUT_NAMES
from .validation import real_array

__all__ = ["FamilyTimeResponse", "sampled_inputs"]


Signal = float | np.ndarray | Callable[[np.ndarray], np.ndarray] | None


@dataclass(frozen=True)
class FamilyTimeResponse:
    """Time responses of every member of a closed-loop family.

    Attributes
    ----------
    time : numpy.ndarray
        ``(n_t,)``.
    output : numpy.ndarray
        Plant output ``y`` per member, ``(m, n_t)``.
    control : numpy.ndarray
        Controller output ``u`` per member, ``(m, n_t)``.
    error : numpy.ndarray
        Tracking error ``r - y`` per member, ``(m, n_t)``.
    extra : numpy.ndarray
        The plant's extra outputs, ``(n_extra, m, n_t)``.
    inputs : numpy.ndarray
        The four exogenous input signals on the grid, ``(4, n_t)``, order :data:`INPUT_NAMES`.
    hold : str
        ``"foh"`` or ``"zoh"``: the inter-sample assumption under which the result is exact.
    """

    time: np.ndarray
    output: np.ndarray
    control: np.ndarray
    error: np.ndarray
    extra: np.ndarray
    inputs: np.ndarray
    hold: str


def _real(value: Any, name: str) -> np.ndarray:
    """``value`` as a float array, or a TypeError naming ``name`` (never drops an imaginary part)."""
    return real_array(name, value)


def _signal(value: Signal, t: np.ndarray, name: str) -> np.ndarray:
    """An exogenous signal sampled on the grid: None/0, a step amplitude, samples or a callable."""
    if value is None:
        return np.zeros_like(t)
    if callable(value):
        out = _real(value(t), name)
        if out.shape != t.shape:
            raise ValueError(f"{name}: callable returned shape {out.shape}, expected {t.shape} (one value per time)")
    elif np.ndim(value) == 0:
        out = np.full_like(t, _real(value, name))  # a step applied at the first grid time
    else:
        out = _real(value, name)
        if out.shape != t.shape:
            raise ValueError(f"{name}: expected a scalar step amplitude, a callable or samples of shape "
                             f"{t.shape}, got shape {out.shape}")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name}: contains NaN or inf")
    return out


def _uniform_grid(t: np.ndarray) -> float:
    t = _real(t, "t")
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t: expected a 1-D time grid with at least 2 points, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t: contains NaN or inf")
    dt = (t[-1] - t[0]) / (t.size - 1)
    if not dt > 0 or not np.allclose(np.diff(t), dt, rtol=1e-9, atol=0.0):
        raise ValueError(f"t: expected a uniform, increasing grid, got steps from {np.diff(t).min()} "
                         f"to {np.diff(t).max()}")
    return float(dt)


def sampled_inputs(t: np.ndarray, reference: Signal = None, input_disturbance: Signal = None,
                   output_disturbance: Signal = None,
                   sensor_noise: Signal = None) -> tuple[float, np.ndarray, np.ndarray]:
    """The step of a uniform time grid and the four exogenous signals sampled on it.

    Parameters
    ----------
    t : numpy.ndarray
        Uniform, increasing time grid ``(n_t,)``, at least 2 points.
    reference, input_disturbance, output_disturbance, sensor_noise : float, array, callable or None
        ``None`` (zero), a float (a step of that amplitude applied at ``t[0]``), samples of
        shape ``(n_t,)`` or a callable of ``t``.

    Returns
    -------
    dt : float
        The time step.
    t : numpy.ndarray
        The grid as a float array.
    w : numpy.ndarray
        ``(4, n_t)``, rows in the order :data:`INPUT_NAMES`.

    Raises
    ------
    TypeError
        If ``t`` or a signal is not real.
    ValueError
        If the grid is not uniform and increasing, or a signal has the wrong shape or NaN/inf.
    """
    dt = _uniform_grid(t)
    t = _real(t, "t")
    w = np.stack([_signal(v, t, name) for v, name in zip(
        (reference, input_disturbance, output_disturbance, sensor_noise), INPUT_NAMES)])
    return dt, t, w
