"""Family checks of :mod:`trilayer.runtime.qft.plots`: time responses and frequency checks of every
member as envelopes (the band between the member-wise minimum and maximum, one ``fill_between``)
plus the worst member, never one line per member.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import LogLocator

from .checks import FrequencyCheck
from .simulation import FamilyTimeResponse

__all__ = ["plot_time_family", "plot_frequency_check", "worst_time_member"]

def _new_axes(ax: Any, figsize: tuple[float, float]) -> tuple[Figure, Axes]:
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize)
    ax = fig.subplots()
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.13, top=0.86)
    return fig, ax


def worst_time_member(data: np.ndarray, lower: np.ndarray | None = None,
                      upper: np.ndarray | None = None) -> tuple[int, str]:
    """The member that comes closest to (or goes furthest beyond) the tolerance, else the largest.

    Parameters
    ----------
    data : numpy.ndarray
        ``(m, n_t)``.
    lower, upper : numpy.ndarray, optional
        Tolerance on the time grid (NaN where a side is open).

    Returns
    -------
    index : int
    criterion : str
        What "worst" meant, for the legend.
    """
    if lower is None and upper is None:
        return int(np.argmax(np.max(np.abs(data), axis=1))), "largest peak"
    up = np.full(data.shape[1], np.nan) if upper is None else np.asarray(upper, dtype=float)
    lo = np.full(data.shape[1], np.nan) if lower is None else np.asarray(lower, dtype=float)
    excess = np.fmax(data - up, lo - data)  # > 0 outside the tolerance
    excess = np.where(np.isnan(excess), -np.inf, excess).max(axis=1)
    k = int(np.argmax(excess))
    return k, "furthest outside the tolerance" if excess[k] > 0 else "closest to the tolerance"


def plot_time_family(response: FamilyTimeResponse, signal: str = "output", lower: np.ndarray | None = None,
                     upper: np.ndarray | None = None, ax: Any = None, title: str | None = None,
                     ylabel: str | None = None, max_members: int | None = None,
                     nominal: np.ndarray | None = None, legend_loc: str | None = "upper right") -> Figure:
    """Time responses of the family as an envelope, the worst member and a tolerance.

    Draws the range over the members at every time (``fill_between`` of the member-wise minimum
    and maximum), the worst member (:func:`worst_time_member`: closest to the tolerance when one
    is given, else the largest peak), the nominal response when given, and the tolerance.

    Parameters
    ----------
    response : FamilyTimeResponse
        From :func:`~trilayer.runtime.qft.simulation.simulate_family` or ``DesignCheck.responses``.
    signal : str
        ``"output"``, ``"control"``, ``"error"`` or ``"extra_k"`` (k >= 1).
    lower, upper : numpy.ndarray, optional
        Envelope on the time grid (see :func:`step_envelope`).
    ax : matplotlib.axes.Axes, optional
        Axes to draw into (default: a new figure).
    title, ylabel : str, optional
        Labels; give the unit in ``ylabel`` in parentheses, e.g. ``"tip displacement (mm)"``.
    max_members : int, optional
        Ignored (kept for callers of the one-line-per-member version): the envelope covers
        every member.
    nominal : numpy.ndarray, optional
        The nominal member's response on the time grid, ``(n_t,)``.
    legend_loc : str or None
        Fixed legend position (a matplotlib location other than ``"best"``), or None for none.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if signal.startswith("extra_"):
        k = int(signal.split("_")[1]) - 1
        if not (0 <= k < response.extra.shape[0]):
            raise ValueError(f"signal: the response has {response.extra.shape[0]} extra outputs, got {signal!r}")
        data = response.extra[k]
    elif signal in ("output", "control", "error"):
        data = getattr(response, signal)
    else:
        raise ValueError(f"signal: expected 'output', 'control', 'error' or 'extra_k', got {signal!r}")
    if legend_loc == "best":
        raise ValueError("legend_loc: 'best' searches every vertex at draw time; give a fixed location")
    fig, ax = _new_axes(ax, (7, 4))
    t = response.time
    m = data.shape[0]
    ax.fill_between(t, data.min(axis=0), data.max(axis=0), color="C0", alpha=0.3, lw=0,
                    label=f"range of {m} members", gid="family_range")
    worst, why = worst_time_member(data, lower, upper)
    ax.plot(t, data[worst], color="C3", lw=1.0, label=f"worst member {worst} ({why})", gid="worst_member")
    if nominal is not None:
        ax.plot(t, np.asarray(nominal, dtype=float), color="k", lw=1.0, label="nominal", gid="nominal")
    if upper is not None:
        ax.plot(t, upper, "k--", lw=1.2, label="tolerance")
    if lower is not None:
        ax.plot(t, lower, "k--", lw=1.2, label=None if upper is not None else "tolerance")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(ylabel or f"{signal} (plant units)")
    if title:
        ax.set_title(title, y=1.0, pad=4)
    ax.grid(True, alpha=0.3)
    if legend_loc is not None:
        ax.legend(loc=legend_loc, fontsize="small")
    return fig


def _db(x: np.ndarray) -> np.ndarray:
    return 20 * np.log10(np.maximum(x, 1e-300))


def plot_frequency_check(check: FrequencyCheck, ax: Any = None, max_members: int | None = None,
                         nominal: np.ndarray | None = None, legend_loc: str | None = "lower left") -> Figure:
    """Closed-loop magnitude of the family (dB) as an envelope against the spec over its band.

    Draws the range over the members at every frequency, the worst member (largest ratio to
    the spec, :attr:`FrequencyCheck.worst_member`) with its worst point marked, the nominal
    when given, and the spec (``W``, or ``B_L`` and ``B_U``).

    Parameters
    ----------
    check : FrequencyCheck
        From :func:`check_frequency_specs` or ``DesignCheck.frequency``.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into (default: a new figure).
    max_members : int, optional
        Ignored (the envelope covers every member).
    nominal : numpy.ndarray, optional
        ``|T|`` of the nominal on ``check.omega`` (absolute, not dB).
    legend_loc : str or None
        Fixed legend position (not ``"best"``), or None for none.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if legend_loc == "best":
        raise ValueError("legend_loc: 'best' searches every vertex at draw time; give a fixed location")
    fig, ax = _new_axes(ax, (7, 4))
    mag = _db(check.magnitude)
    m = mag.shape[0]
    ax.fill_between(check.omega, mag.min(axis=0), mag.max(axis=0), color="C0", alpha=0.3, lw=0,
                    label=f"range of {m} members", gid="family_range")
    i = check.worst_member
    ax.plot(check.omega, mag[i], color="C3", lw=1.0, gid="worst_member",
            label=f"worst member {i} (ratio {check.worst_ratio[i]:.3g}, "
                  f"{'pass' if check.family_passed else 'FAIL'})")
    ax.plot(check.worst_omega[i], _db(check.worst_magnitude[i]), "x", color="C3", ms=8)
    if nominal is not None:
        ax.plot(check.omega, _db(np.asarray(nominal, dtype=float)), color="k", lw=1.0, label="nominal",
                gid="nominal")
    names = [("lower tolerance B_L", "k:"), ("upper tolerance B_U", "k--")] if check.kind == "tracking" \
        else [("weight W", "k--")]
    for row, (name, style) in zip(check.bound, names):
        if np.all(np.isfinite(row)):
            ax.plot(check.omega, _db(row), style, lw=1.5, label=name)
    ax.set_xscale("log")
    ax.xaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))  # 2 and 5 per decade: lighter
    ax.set_xlabel("frequency ω (rad/s)")
    ax.set_ylabel(f"{check.formula} (dB)")
    ax.set_title(check.label, y=1.0, pad=4)
    ax.grid(True, which="both", alpha=0.3)
    if legend_loc is not None:
        ax.legend(loc=legend_loc, fontsize="small")
    return fig

