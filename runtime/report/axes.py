"""Axes shared by the report's figures: the Bode pair of the admittance and plant figures, and
the lean tick rule every report figure ends with."""

from __future__ import annotations

import math
from typing import Any

import matplotlib
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.transforms import Affine2D
from matplotlib.ticker import FuncFormatter, Locator, LogLocator, MaxNLocator, NullLocator

__all__ = ["bode_axes", "lean_ticks", "decade_label", "InViewLocator", "GRID_ALPHA"]

#: Most major ticks on a linear axis of a report figure (each tick is several artists; the
#: ticks are most of a figure's rendering time).
MAX_TICKS = 6
#: Opacity of the report figures' grid lines.
GRID_ALPHA = 0.3


class InViewLocator(Locator):
    """The locations of ``base`` that lie in the view interval.

    Locators return a location beyond each end of the view; matplotlib builds a tick (five
    artists, about 1 ms) for every location and then hides those outside the view.

    Parameters
    ----------
    base : matplotlib.ticker.Locator
        The locator whose in-view locations are kept.
    """

    def __init__(self, base: Locator) -> None:
        self.base = base

    def set_axis(self, axis: Any) -> None:
        super().set_axis(axis)
        self.base.set_axis(axis)

    def tick_values(self, vmin: float, vmax: float) -> np.ndarray:
        """``base``'s locations in ``[vmin, vmax]`` (to a relative 1e-9 of the interval in the
        axis's scale)."""
        locs = np.asarray(self.base.tick_values(vmin, vmax), dtype=float)
        return self._in(locs, vmin, vmax)

    def __call__(self) -> np.ndarray:
        vmin, vmax = self.axis.get_view_interval()
        return self._in(np.asarray(self.base(), dtype=float), vmin, vmax)

    def _in(self, locs: np.ndarray, vmin: float, vmax: float) -> np.ndarray:
        log = self.axis is not None and self.axis.get_scale() == "log"
        f = np.log10 if log else (lambda v: np.asarray(v, dtype=float))
        lo, hi = sorted(f(np.array([vmin, vmax], dtype=float)))
        with np.errstate(divide="ignore", invalid="ignore"):
            t = f(locs)
        tol = 1e-9 * (hi - lo)
        return locs[(t >= lo - tol) & (t <= hi + tol)]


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
    """The report's tick rule, applied once a figure's content and view limits are final.

    At most :data:`MAX_TICKS` major ticks on every linear axis; log axes keep their decades,
    labelled by :func:`decade_label`; only ticks inside the view are built
    (:class:`InViewLocator`). The minor ticks of a log axis (e.g. at 2 and 5 per decade) become
    their grid lines and tick marks as two artists per axes (:func:`_minor_marks`) instead of
    five artists per tick: the same lines, a fifth of the drawing time of a Bode figure.

    Parameters
    ----------
    fig : matplotlib.figure.Figure

    Returns
    -------
    matplotlib.figure.Figure
        ``fig``, for chaining.
    """
    axes = [(ax, axis) for ax in fig.axes for axis in (ax.xaxis, ax.yaxis)]
    minors = [axis.get_minor_locator() for _, axis in axes]  # before any change: shared axes share them
    for (ax, axis), minor in zip(axes, minors):
        if axis.get_scale() == "linear":
            axis.set_major_locator(InViewLocator(MaxNLocator(MAX_TICKS, steps=[1, 2, 2.5, 5, 10])))
        elif axis.get_scale() == "log":
            if not isinstance(axis.get_major_locator(), InViewLocator):  # shared axes: once
                axis.set_major_locator(InViewLocator(axis.get_major_locator()))
            axis.set_major_formatter(FuncFormatter(decade_label))
            if isinstance(minor, LogLocator):
                axis.set_minor_locator(NullLocator())
                _minor_marks(ax, axis, InViewLocator(minor))
    return fig


def _minor_marks(ax: Any, axis: Any, locator: InViewLocator) -> None:
    """Grid lines (as the grid's, :data:`GRID_ALPHA`) and outward tick marks (as matplotlib's
    minor ticks, sized in points) at ``locator``'s in-view locations: two LineCollections."""
    locator.set_axis(axis)
    locs = locator()
    if not locs.size:
        return
    rc = matplotlib.rcParams
    x = axis is ax.xaxis
    trans = ax.get_xaxis_transform() if x else ax.get_yaxis_transform()
    ends = np.stack([np.zeros_like(locs), np.ones_like(locs)], axis=1)  # axes fraction
    segs = np.stack([locs[:, None] * np.ones(2), ends], axis=-1) if x else \
        np.stack([ends, locs[:, None] * np.ones(2)], axis=-1)
    ax.add_collection(LineCollection(segs, colors=rc["grid.color"], linewidths=rc["grid.linewidth"],
                                     linestyles=rc["grid.linestyle"], alpha=GRID_ALPHA, transform=trans,
                                     zorder=axis.get_zorder(), gid="minor_grid"), autolim=False)
    name = "xtick" if x else "ytick"
    size = rc[f"{name}.minor.size"]  # points, outward
    mark = [[(0.0, 0.0), (0.0, -size)]] if x else [[(0.0, 0.0), (-size, 0.0)]]
    offsets = np.column_stack([locs, np.zeros_like(locs)] if x else [np.zeros_like(locs), locs])
    ax.add_collection(LineCollection(mark, colors=rc[f"{name}.color"], linewidths=rc[f"{name}.minor.width"],
                                     offsets=offsets, offset_transform=trans,
                                     transform=Affine2D().scale(1.0 / 72.0) + ax.figure.dpi_scale_trans,
                                     clip_on=False, zorder=axis.get_zorder() + 0.01, gid="minor_ticks"),
                      autolim=False)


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
        ax.grid(True, which="both", alpha=GRID_ALPHA)
    return mag, phase
