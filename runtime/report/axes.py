"""Axes shared by the report's figures: the Bode pair of the admittance and plant figures, and
the lean tick rule every report figure ends with."""

from __future__ import annotations

import math
from typing import Any

import matplotlib
import numpy as np
from matplotlib.artist import Artist
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.transforms import Affine2D, Bbox
from matplotlib.ticker import FuncFormatter, Locator, LogLocator, MaxNLocator, NullLocator

__all__ = ["bode_axes", "lean_ticks", "decade_label", "InViewLocator", "MajorTicks", "GRID_ALPHA"]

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
    """The report's tick rule, applied once a figure's content, view limits and tick styling
    (``grid``, ``tick_params``, shared-axis label hiding) are final.

    At most :data:`MAX_TICKS` major ticks on every linear axis; log axes keep their decades,
    labelled by :func:`decade_label`; only ticks inside the view are used
    (:class:`InViewLocator`). Each linear or log axis then draws its major ticks through a
    :class:`MajorTicks` artist (grid lines, tick marks and labels as three artists per axis,
    laid out as matplotlib lays out its ticks) instead of one matplotlib ``Tick`` of five
    artists per location. The minor ticks of a log axis (e.g. at 2 and 5 per decade) become
    their grid lines and tick marks as two artists per axes (:func:`_minor_marks`). The axes'
    locators and formatters stay in place (``ax.get_xticks()`` still answers); the axis
    itself builds no tick any more.

    Parameters
    ----------
    fig : matplotlib.figure.Figure

    Returns
    -------
    matplotlib.figure.Figure
        ``fig``, for chaining.
    """
    _locate(fig)
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() in ("linear", "log") and not any(
                    isinstance(a, MajorTicks) and a.axis is axis for a in ax.artists):  # lean_ticks twice: once
                ax.add_artist(MajorTicks(axis))
    return fig


def _locate(fig: Figure) -> None:
    """The locators and formatters of :func:`lean_ticks` and the minor marks of its log axes
    (drawn by matplotlib's own ticks, this is the look :class:`MajorTicks` reproduces)."""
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


class MajorTicks(Artist):
    """The major ticks of one axis as three artists: grid lines, tick marks and labels.

    matplotlib builds a ``Tick`` for every major location (two tick lines, a grid line and two
    labels, about 1 ms to build and copy the style into), and looks the tick labels up again
    for the axis label's position: the axes' ticks were the largest part of the report
    figures' drawing time (a third, about 380 ticks in the 20 figures). This artist takes the
    style of the axis's first ``Tick`` (which holds what ``grid`` and ``tick_params`` set),
    switches the axis's own major ticks off, and at each draw puts
    the axis locator's locations as one :class:`~matplotlib.lines.Line2D` of grid lines
    (NaN-separated), one ``Line2D`` of tick-mark markers per side (the markers matplotlib's
    ticks use) and one :class:`~matplotlib.text.Text` drawn once per label; then it places the
    axis label and the offset text (e.g. ``1e-7``) beyond the labels as matplotlib does (``labelpad``, the
    offset text's 3-point pad). Same pixels (the report's 20 figures render identically),
    a fraction of the cost.

    The style is read once: ``grid`` or ``tick_params`` calls after :func:`lean_ticks` do not
    reach the drawn ticks, and ``axis.get_ticklabels()`` no longer lists the drawn labels (the
    locations stay available from ``axis.get_majorticklocs()``).

    Parameters
    ----------
    axis : matplotlib.axis.XAxis or matplotlib.axis.YAxis
        An axis whose locator, formatter and tick style are final; add the artist to
        ``axis.axes`` (``ax.add_artist``).
    """

    def __init__(self, axis: Any) -> None:
        super().__init__()
        self.axis = axis
        ax = axis.axes
        self._x = axis is ax.xaxis
        fig = ax.get_figure(root=False)
        # What grid() and tick_params() set lives on the axis's first Tick (built with the
        # axes): read it before switching that tick off.
        proto = axis.majorTicks[0]
        self._mark_out = proto.get_tick_padding()  # points of tick mark outside the axes
        self._marks = []
        for side, line in enumerate((proto.tick1line, proto.tick2line)):
            if line.get_visible():
                mark = Line2D([], [], linestyle="none", marker=line.get_marker(), markersize=line.get_markersize(),
                              markeredgewidth=line.get_markeredgewidth(), color=line.get_color(),
                              markeredgecolor=line.get_markeredgecolor(), alpha=line.get_alpha(),
                              transform=line.get_transform())
                self._marks.append((side, mark))
        g = proto.gridline
        self._grid = None
        if g.get_visible():  # all grid lines as one Line2D, NaN-separated (a third of a LineCollection's cost)
            self._grid = Line2D([], [], color=g.get_color(), linewidth=g.get_linewidth(), linestyle=g.get_linestyle(),
                                alpha=g.get_alpha(), marker="", transform=g.get_transform())
            self._grid.set_clip_path(ax.patch)
        self._labels = []
        for side, label in enumerate((proto.label1, proto.label2)):
            if label.get_visible():
                text = Text()
                text.update_from(label)  # font, colour, alignment, rotation, the padded transform
                text.set_rotation_mode(label.get_rotation_mode())
                self._labels.append((side, text))
        self._offset: Text | None = None  # built when the formatter first has an offset
        self._offset_shown = axis.offsetText.get_visible()  # (label_outer hides it on inner axes)
        for artist in [self._grid, *(a for _, a in self._marks + self._labels)]:
            if artist is not None:
                artist.set_figure(fig)
        self.set_zorder(axis.get_zorder())  # before the axis (same zorder, earlier child): the grid under the data
        self.set_clip_on(False)
        # The axis now builds no major Tick and keeps its label where _place puts it.
        axis.set_tick_params(which="major", tick1On=False, tick2On=False, label1On=False, label2On=False,
                             gridOn=False)
        axis.set_label_coords(*axis.label.get_position(), transform=axis.label.get_transform())
        axis.offsetText.set_visible(False)

    def _shown(self) -> bool:
        ax = self.axis.axes
        return self.get_visible() and self.axis.get_visible() and ax.axison

    def _locations(self) -> tuple[np.ndarray, list[str], str]:
        """In-view major locations, their labels and the formatter's offset text."""
        locs = np.asarray(self.axis.get_majorticklocs(), dtype=float)
        formatter = self.axis.get_major_formatter()
        return locs, formatter.format_ticks(locs), formatter.get_offset()

    def _place(self, renderer: Any, draw: bool) -> list[Bbox]:
        """Lay the labels out (and draw them, with the grid and the marks, when ``draw``); put the
        axis label and the offset text beyond them. Returns the bboxes of the labels and of the
        offset text."""
        locs, texts, offset = self._locations()
        x = self._x
        if draw and self._grid is not None:
            along = np.repeat(locs, 3)  # each grid line: (loc, 0), (loc, 1), then a NaN break
            across = np.tile([0.0, 1.0, np.nan], locs.size)
            self._grid.set_data((along, across) if x else (across, along))
            self._grid.draw(renderer)
        if draw:
            for side, mark in self._marks:
                other = np.full_like(locs, float(side))  # the tick line at 0 (bottom/left) or 1
                mark.set_data((locs, other) if x else (other, locs))
                mark.draw(renderer)
        boxes: list[list[Bbox]] = [[], []]
        for side, text in self._labels:
            for loc, s in zip(locs, texts):
                text.set_text(s)
                text.set_position((loc, side) if x else (side, loc))
                boxes[side].append(text.get_window_extent(renderer))
                if draw:
                    text.draw(renderer)
        extra = self._place_offset(renderer, offset, boxes, draw)
        self._place_label(renderer, boxes)
        return boxes[0] + boxes[1] + extra

    def _place_label(self, renderer: Any, boxes: list[list[Bbox]]) -> None:
        """The axis label beyond the tick labels (or the spine and its outward tick marks) of
        its side, ``labelpad`` points away: matplotlib's rule."""
        axis, ax = self.axis, self.axis.axes
        dpi = ax.get_figure(root=True).dpi
        x = self._x
        side = int(axis.get_label_position() in ("top", "right"))
        spine = ax.spines.get(("bottom", "top")[side] if x else ("left", "right")[side], ax)
        bb = spine.get_window_extent(renderer).frozen()
        if any(s == side for s, _ in self._marks):
            out = self._mark_out * dpi / 72
            if x:
                bb = Bbox.from_extents(bb.x0, bb.y0 - out * (side == 0), bb.x1, bb.y1 + out * (side == 1))
            else:
                bb = Bbox.from_extents(bb.x0 - out * (side == 0), bb.y0, bb.x1 + out * (side == 1), bb.y1)
        bb = Bbox.union([*boxes[side], bb])
        pad = axis.labelpad * dpi / 72
        lx, ly = axis.label.get_position()
        if x:
            axis.label.set_position((lx, bb.y0 - pad if side == 0 else bb.y1 + pad))
        else:
            axis.label.set_position((bb.x0 - pad if side == 0 else bb.x1 + pad, ly))

    def _place_offset(self, renderer: Any, offset: str, boxes: list[list[Bbox]], draw: bool) -> list[Bbox]:
        """The formatter's offset text (``1e-7``, ``+1e3``) where matplotlib puts it: below the
        bottom labels (x axis; above the top ones when only those are shown), above the axes
        (y axis)."""
        if not offset or not self._offset_shown:
            return []
        ax = self.axis.axes
        pad = self.axis.OFFSETTEXTPAD * ax.get_figure(root=True).dpi / 72
        if self._offset is None:
            self._offset = Text()
            self._offset.update_from(self.axis.offsetText)  # font, alignment, transform
            self._offset.set_visible(True)  # (the axis's own is hidden)
            self._offset.set_figure(ax.get_figure(root=False))
        text = self._offset
        text.set_text(offset)
        ox, _ = self.axis.offsetText.get_position()
        if not self._x:
            text.set_position((ox, ax.bbox.ymax + pad))
        elif boxes[1] and not boxes[0]:
            text.set_verticalalignment("bottom")
            text.set_position((ox, Bbox.union(boxes[1]).y1 + pad))
        else:
            text.set_position((ox, (Bbox.union(boxes[0]).y0 if boxes[0] else ax.bbox.ymin) - pad))
        if draw:
            text.draw(renderer)
        return [text.get_window_extent(renderer)]

    def draw(self, renderer: Any) -> None:
        """Grid lines, tick marks, labels and offset text at the axis's current locations."""
        if not self._shown():
            return
        renderer.open_group("major_ticks", gid=self.get_gid())
        self._place(renderer, draw=True)
        renderer.close_group("major_ticks")
        self.stale = False

    def get_window_extent(self, renderer: Any = None) -> Bbox:
        """The bbox of the tick labels and the offset text (display units); null when none is
        shown. Also places the axis label, as a draw would."""
        if not self._shown():
            return Bbox.null()
        if renderer is None:
            renderer = self.axis.axes.get_figure(root=True)._get_renderer()
        boxes = self._place(renderer, draw=False)
        return Bbox.union(boxes) if boxes else Bbox.null()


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
