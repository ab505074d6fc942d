"""The Nichols chart of :mod:`trilayer.runtime.qft.plots`: axes, M-contours, the critical point,
labels placed where they overlap nothing, the colours of a frequency set and legend proxies.

Axes are open-loop phase in degrees (x) and magnitude in dB (y). The Nichols grid is a few
closed-loop magnitude contours (M-contours, :func:`add_nichols_grid`), each labelled once at a
fixed spot (its right-most visible point), and the critical point (-180 deg, 0 dB).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D


__all__ = ["nichols_axes", "add_nichols_grid", "mark_critical_point", "place_label", "legend_proxy"]

#: Closed-loop magnitudes |L/(1+L)| of the M-contours of :func:`add_nichols_grid`, dB.
M_CONTOURS_DB = (6.0, 3.0, 1.0, 0.0, -1.0, -3.0, -6.0, -12.0, -20.0)

def nichols_axes(ax: Axes | None = None) -> tuple[Figure, Axes]:
    """The given axes (and their figure), or a new figure, with Nichols axis labels.

    Parameters
    ----------
    ax : matplotlib.axes.Axes, optional
        Axes to label (default: a new figure without pyplot state).

    Returns
    -------
    fig : matplotlib.figure.Figure
    ax : matplotlib.axes.Axes
    """
    if ax is None:
        fig = Figure(figsize=(8.5, 5.5))
        ax = fig.subplots()
        fig.subplots_adjust(left=0.09, right=0.69, bottom=0.1, top=0.92)
    else:
        fig = ax.figure
    ax.set_xlabel("open-loop phase (deg)")
    ax.set_ylabel("open-loop magnitude (dB)")
    return fig, ax


def _m_contour(m_db: float, n: int = 720) -> tuple[np.ndarray, np.ndarray]:
    """One M-contour in Nichols coordinates, phase in (-360, 0], NaN where the phase wraps."""
    theta = np.linspace(-np.pi, np.pi, n, endpoint=False) + np.pi / n  # never theta = 0
    t = 10.0 ** (m_db / 20.0) * np.exp(1j * theta)
    loop = t / (1.0 - t)  # L with L / (1 + L) = T
    phase = np.rad2deg(np.angle(loop))
    phase = np.where(phase > 0.0, phase - 360.0, phase)
    mag = 20.0 * np.log10(np.abs(loop))
    jump = np.abs(np.diff(phase)) > 180.0
    phase = np.insert(phase, np.flatnonzero(jump) + 1, np.nan)
    mag = np.insert(mag, np.flatnonzero(jump) + 1, np.nan)
    return phase, mag


def add_nichols_grid(ax: Axes, m_db: Sequence[float] = M_CONTOURS_DB) -> None:
    """Closed-loop magnitude contours sized to the current view, each labelled once, and the
    critical point.

    Each contour ``|L / (1 + L)| = M`` is repeated every 360 deg across the view and labelled
    ``"M dB"`` at its right-most visible point of the (-360, 0] copy, so labels sit at fixed
    spots that do not depend on the data drawn. The view limits are kept.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Axes with Nichols coordinates (deg, dB).
    m_db : sequence of float
        Closed-loop magnitudes of the contours, dB.
    """
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    shifts = 360.0 * np.arange(np.floor(x0 / 360.0), np.ceil(x1 / 360.0) + 1.0)
    mark_critical_point(ax)
    for m in m_db:
        phase, mag = _m_contour(float(m))
        xs = np.concatenate([np.append(phase + s, np.nan) for s in shifts])
        ys = np.tile(np.append(mag, np.nan), shifts.size)
        ax.add_artist(Line2D(xs, ys, color="0.6", lw=0.6, zorder=0.5, gid="m_contour"))  # no autoscale
        # label candidates: the visible points, the right-most of the (-360, 0] copy first,
        # then the rest of that copy, then the other copies (skipped where labels would collide)
        order = np.argsort(-np.where(np.isfinite(phase), phase, -np.inf))
        cand = np.concatenate([np.column_stack([phase[order] + s, mag[order]])
                               for s in sorted(shifts, key=abs)])
        seen = (cand[:, 0] >= x0) & (cand[:, 0] <= x1) & (cand[:, 1] >= y0) & (cand[:, 1] <= y1)
        place_label(ax, cand[seen][::8], f"{m:g} dB", color="0.35", gid="m_label")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)


def mark_critical_point(ax: Axes) -> None:
    """Mark the critical point (-180 deg, 0 dB) once per axes (a red plus).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Axes with Nichols coordinates (deg, dB).
    """
    if any(ln.get_gid() == "critical_point" for ln in ax.lines):
        return
    ax.plot([-180.0], [0.0], "+", color="red", ms=10, mew=2, zorder=5, gid="critical_point",
            label="critical point (-180 deg, 0 dB)")
    _reserve(ax, -180.0, 0.0, 12.0)


#: Font size of the labels written on Nichols charts (bounds, marks, M-contours), points.
LABEL_FONTSIZE = 7.0


def _label_boxes(ax: Axes) -> list:
    """The labels already placed on ``ax``: (x, y data anchor, box in points relative to it)."""
    boxes = getattr(ax, "_trilayer_label_boxes", None)
    if boxes is None:
        boxes = []
        ax._trilayer_label_boxes = boxes
    return boxes


def _to_points(ax: Axes, xy: np.ndarray) -> np.ndarray:
    """Data coordinates to display points (1/72 inch), shape (n, 2)."""
    return ax.transData.transform(np.asarray(xy, dtype=float).reshape(-1, 2)) * (72.0 / ax.figure.dpi)


#: Label positions tried around each candidate point: offset (points), alignment.
_OFFSETS = (((3, 3), "left", "bottom"), ((-3, 3), "right", "bottom"),
            ((3, -3), "left", "top"), ((-3, -3), "right", "top"))


def place_label(ax: Axes, candidates: np.ndarray, text: str, *, color: object = "k", gid: str | None = None,
                force: bool = False, fontsize: float = LABEL_FONTSIZE) -> bool:
    """Write ``text`` at the first candidate point where it overlaps no earlier label.

    A greedy, fixed rule (no search at draw time): the candidates are tried in order, each with
    four offsets (upper right, upper left, lower right, lower left); the text's box is estimated
    from its length and font size and must lie inside the axes and clear of every label placed
    by this function on ``ax`` before (boxes are kept per axes, in data anchors, so they stay
    valid when the view changes). Used for bound labels, frequency marks and M-contour labels,
    so the labels of one chart never pile up.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    candidates : array_like
        ``(n, 2)`` data points, in order of preference.
    text : str
    color : matplotlib color
    gid : str, optional
        The ``gid`` of the written annotation.
    force : bool
        When no candidate is free, write it at the first one anyway (else skip it).
    fontsize : float
        Points.

    Returns
    -------
    bool
        Whether the label was written.
    """
    cand = np.asarray(candidates, dtype=float).reshape(-1, 2)
    cand = cand[np.all(np.isfinite(cand), axis=1)]
    if not cand.size:
        return False
    w, h = 0.58 * fontsize * len(text) + 2.0, 1.3 * fontsize
    boxes = _label_boxes(ax)
    bbox = ax.bbox
    k = 72.0 / ax.figure.dpi
    x0, y0, x1, y1 = bbox.x0 * k, bbox.y0 * k, bbox.x1 * k, bbox.y1 * k
    if boxes:
        anchors = _to_points(ax, [b[:2] for b in boxes])
        taken = anchors[:, [0, 1, 0, 1]] + np.array([b[2] for b in boxes])  # (n, 4) x0 y0 x1 y1
    else:
        taken = np.empty((0, 4))
    pts = _to_points(ax, cand)
    for (dx, dy), ha, va in _OFFSETS:
        bx0 = pts[:, 0] + (dx if ha == "left" else dx - w)
        by0 = pts[:, 1] + (dy if va == "bottom" else dy - h)
        box = np.stack([bx0, by0, bx0 + w, by0 + h], axis=1)
        ok = (box[:, 0] >= x0) & (box[:, 2] <= x1) & (box[:, 1] >= y0) & (box[:, 3] <= y1)
        if taken.size:
            overlap = ((box[:, None, 0] < taken[None, :, 2]) & (box[:, None, 2] > taken[None, :, 0])
                       & (box[:, None, 1] < taken[None, :, 3]) & (box[:, None, 3] > taken[None, :, 1]))
            ok &= ~overlap.any(axis=1)
        if ok.any():
            i = int(np.argmax(ok))
            break
    else:
        if not force:
            return False
        i, ((dx, dy), ha, va) = 0, _OFFSETS[0]
    rel = (dx if ha == "left" else dx - w, dy if va == "bottom" else dy - h)
    boxes.append((cand[i, 0], cand[i, 1], (rel[0], rel[1], rel[0] + w, rel[1] + h)))
    ax.annotate(text, tuple(cand[i]), xytext=(dx, dy), textcoords="offset points", ha=ha, va=va,
                fontsize=fontsize, color=color, gid=gid, annotation_clip=False,
                bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.75})
    return True


def _reserve(ax: Axes, x: float, y: float, size: float = 8.0) -> None:
    """Keep labels off a marker (e.g. the critical point): a ``size`` x ``size`` point box."""
    _label_boxes(ax).append((x, y, (-size / 2, -size / 2, size / 2, size / 2)))


def legend_proxy(color: object, label: str) -> Line2D:
    """A legend entry (line) for custom overlays.

    Parameters
    ----------
    color : matplotlib color
    label : str

    Returns
    -------
    matplotlib.lines.Line2D
    """
    return Line2D([], [], color=color, label=label)

