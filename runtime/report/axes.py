"""Axes shared by the report's figures: the Bode pair of the admittance and plant figures, and
the lean tick rule every report figure ends with."""

from __future__ import annotations

import math
from typing import Any

from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator

__all__ = ["bode_axes", "lean_ticks", "decade_label"]

#: Most major ticks on a linear axis of a report figure (each tick is several artists; the
#: ticks are most of a figure's rendering time).
MAX_TICKS = 6


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def decade_label(x: float, pos: int | None = None) -> str:
    """Tick label of a logarithmic axis: ``"10⁻²"`` at a power of ten, else ``"%g"``.

    The same text as matplotlib's default ``10^{-2}``, written with Unicode superscripts: plain
    text, where the default's mathtext costs a parse of every label in every figure (about
    25 ms per logarithmic axis).

    Parameters
    ----------
    x : float
        Tick value.
    pos : int, optional
        Tick position (unused; the :class:`~matplotlib.ticker.FuncFormatter` signature).

    Returns
    -------
    str
    """
    if not x > 0:
        return ""
    e = round(math.log10(x))
    return f"10{str(e).translate(_SUPERSCRIPT)}" if math.isclose(x, 10.0 ** e, rel_tol=1e-9) else f"{x:g}"


def lean_ticks(fig: Figure) -> Figure:
    """At most :data:`MAX_TICKS` major ticks on every linear axis of ``fig``; log axes keep
    their decades, labelled by :func:`decade_label`.

    Parameters
    ----------
    fig : matplotlib.figure.Figure

    Returns
    -------
    matplotlib.figure.Figure
        ``fig``, for chaining.
    """
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() == "linear":
                axis.set_major_locator(MaxNLocator(MAX_TICKS, steps=[1, 2, 2.5, 5, 10]))
            elif axis.get_scale() == "log":
                axis.set_major_formatter(FuncFormatter(decade_label))
    return fig


def bode_axes(fig: Figure, magnitude_label: str, phase_label: str) -> tuple[Any, Any]:
    """Magnitude over phase on a shared logarithmic frequency axis (rad/s), fixed margins.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        an empty figure.
    magnitude_label, phase_label : str
        the y-axis labels, units included.

    Returns
    -------
    (magnitude axes, phase axes)
    """
    mag, phase = fig.subplots(2, 1, sharex=True)
    fig.subplots_adjust(left=0.13, right=0.97, bottom=0.09, top=0.89, hspace=0.08)
    mag.set_ylabel(magnitude_label)
    phase.set_ylabel(phase_label)
    phase.set_xlabel("frequency ω (rad/s)")
    for ax in (mag, phase):
        ax.set_xscale("log")
        ax.xaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))  # 2 and 5 per decade: lighter
        ax.grid(True, which="both", alpha=0.3)
    return mag, phase
