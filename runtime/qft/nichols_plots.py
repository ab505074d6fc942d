"""What :mod:`trilayer.runtime.qft.plots` draws on a Nichols chart: templates, bounds, the nominal
loop, the loops of a family as an envelope, and the whole design chart (:func:`plot_nichols`).

Bounds are drawn as curves from their interval ends (:attr:`~trilayer.runtime.qft.horowitz.Bound.intervals`),
exact at every grid phase: solid where the nominal loop must lie on or above the curve (the
lower end of an allowed interval), dashed where it must lie on or below it (the upper end), one
colour per frequency with the frequency written at the curve. Multi-valued bounds (several
allowed intervals per phase) give several curves of the same colour.
"""

from __future__ import annotations

from typing import Any, Sequence

import control
import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon

from .horowitz import Bound, BoundSet
from .templates import Template, nichols_boundary
from .nichols_chart import add_nichols_grid, mark_critical_point, nichols_axes, place_label

__all__ = ["plot_templates", "plot_bounds", "plot_loop", "plot_member_loops", "plot_nichols", "bound_segments"]

#: Legend placement of the Nichols charts: outside the axes, right of them (never over data).
_OUTSIDE = {"loc": "upper left", "bbox_to_anchor": (1.02, 1.0), "borderaxespad": 0.0}


def _colors(n: int) -> list:
    cmap = matplotlib.colormaps["viridis" if n > 10 else "tab10"]
    return [cmap(i / max(n - 1, 1)) if n > 10 else cmap(i) for i in range(n)]


def _label(omega: float | None) -> str:
    return "bound" if omega is None else f"ω = {omega:.3g} rad/s"


def plot_templates(
    template: Template, indices: Sequence[int] | None = None, ax: Axes | None = None,
    boundary: bool = True, grid: bool = True,
) -> tuple[Figure, Axes]:
    """Templates at chosen frequencies in Nichols coordinates: outline, points, nominal.

    Parameters
    ----------
    template : Template
    indices : sequence of int, optional
        Frequency indices to draw (default: all).
    ax : matplotlib.axes.Axes, optional
    boundary : bool
        Draw the template's outline (:meth:`Template.boundary_indices`, the alpha-shape
        boundary) as a closed line; the points are always drawn (rasterized).
    grid : bool
        Add the Nichols grid.

    Returns
    -------
    fig : matplotlib.figure.Figure
    ax : matplotlib.axes.Axes
    """
    if not isinstance(template, Template):
        raise TypeError(f"template must be a Template, got {type(template).__name__}")
    ks = list(range(template.omega.size)) if indices is None else [int(k) for k in indices]
    for k in ks:
        if not 0 <= k < template.omega.size:
            raise ValueError(f"indices must lie in [0, {template.omega.size}), got {k}")
    fig, ax = nichols_axes(ax)
    phase, mag = template.nichols()
    p0, m0 = template.nominal_nichols()
    for k, color in zip(ks, _colors(len(ks))):
        ax.scatter(phase[:, k], mag[:, k], s=2, color=color, alpha=0.5, lw=0, rasterized=True)
        if boundary:
            idx = template.boundary_indices(k)
            ring = np.r_[idx, idx[:1]]
            ax.plot(phase[ring, k], mag[ring, k], "-", lw=1.2, color=color, label=_label(template.omega[k]))
        else:
            ax.plot([], [], ".", color=color, label=_label(template.omega[k]))
        ax.plot(p0[k], m0[k], "o", mfc="white", mec=color, ms=6)
    handles, _ = ax.get_legend_handles_labels()
    handles += [Line2D([], [], ls="", marker=".", color="0.4", label=f"{template.n_points} plant values each"),
                Line2D([], [], ls="", marker="o", mfc="white", mec="0.4", label="nominal plant")]
    ax.legend(handles=handles, fontsize="small", title="templates (outline)", **_OUTSIDE)
    if grid:
        add_nichols_grid(ax)
    return fig, ax


def _as_bounds(bounds: Bound | Sequence[Bound] | BoundSet) -> list[Bound]:
    if isinstance(bounds, Bound):
        return [bounds]
    if isinstance(bounds, BoundSet):
        return list(bounds.combined)
    out = list(bounds)
    if not out or not all(isinstance(b, Bound) for b in out):
        raise TypeError("bounds must be a Bound, a non-empty sequence of Bounds, or a BoundSet")
    return out


def bound_segments(b: Bound) -> tuple[np.ndarray, np.ndarray]:
    """Line segments of a bound's curves, from its interval ends at neighbouring grid phases.

    The j-th finite lower end of the allowed intervals at one phase is joined to the j-th at
    the next phase when both phases have the same number of finite lower ends (likewise the
    upper ends), so curves never jump between branches of a multi-valued bound.

    Parameters
    ----------
    b : Bound

    Returns
    -------
    lower_ends, upper_ends : numpy.ndarray
        Segments ``(n_segments, 2, 2)`` of (phase deg, magnitude dB) points: the lower ends
        (the loop must lie on or above them, drawn solid) and the upper ends (on or below,
        dashed).
    """
    x = b.phases_deg
    out = []
    for side in (0, 1):
        ends, ok = _bound_ends(b, side)
        i, j = np.nonzero(ok)
        seg = np.empty((i.size, 2, 2))
        seg[:, 0, 0], seg[:, 1, 0] = x[i], x[i + 1]
        seg[:, 0, 1], seg[:, 1, 1] = ends[i, j], ends[i + 1, j]
        out.append(seg)
    return out[0], out[1]


def _bound_ends(b: Bound, side: int) -> tuple[np.ndarray, np.ndarray]:
    """The finite ends of one side (0 lower, 1 upper) per phase, sorted (NaN last), and which
    (phase i, branch j) are joined to (i + 1, j): ``(n_phase, n_branch)``, ``(n_phase - 1, n_branch)``."""
    ends = b.intervals[..., side]
    ends = np.sort(np.where(np.isfinite(ends), ends, np.nan), axis=1)  # NaN last
    count = np.sum(np.isfinite(ends), axis=1)
    ok = np.isfinite(ends[:-1]) & np.isfinite(ends[1:]) & (count[:-1] == count[1:])[:, None]
    return ends, ok


def _bound_polylines(b: Bound) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The segments of :func:`bound_segments` joined into polylines, one per unbroken run of a
    branch: a curve is one path (dashes run on along it, and a few paths draw at a fraction of
    the cost of thousands of two-point ones). Lower ends first, then upper ends."""
    x = b.phases_deg
    out = []
    for side in (0, 1):
        ends, ok = _bound_ends(b, side)
        lines = []
        for j in range(ok.shape[1]):
            step = np.diff(np.r_[0, ok[:, j].astype(np.int8), 0])
            for i0, i1 in zip(np.flatnonzero(step == 1), np.flatnonzero(step == -1)):  # segments i0..i1-1
                lines.append(np.column_stack([x[i0:i1 + 1], ends[i0:i1 + 1, j]]))
        out.append(lines)
    return out[0], out[1]


def plot_bounds(
    bounds: Bound | Sequence[Bound] | BoundSet, ax: Axes | None = None,
    mag_range_db: tuple[float, float] = (-60.0, 60.0), n_mag: int = 400, shade: bool = False,
    grid: bool = True, labels: Sequence[str] | None = None, colors: Sequence[Any] | None = None,
    legend: bool = True,
) -> tuple[Figure, Axes]:
    """Bounds on the nominal open loop as labelled curves, one colour per bound.

    Solid curves: the loop must lie on or above them; dashed: on or below (see
    :func:`bound_segments`). Each bound's label (its frequency in rad/s, else its spec) is
    written at its curve (:func:`place_label`, clear of the other labels); the legend only
    explains the two line styles, so many bounds never make a long legend.

    Parameters
    ----------
    bounds : Bound, sequence of Bound, or BoundSet
        A BoundSet draws its per-frequency combined bounds.
    ax : matplotlib.axes.Axes, optional
    mag_range_db : (float, float)
        Magnitude range of the view (and of the shading raster).
    n_mag : int
        Raster rows of the shading.
    shade : bool
        Also shade the forbidden regions (translucent, from a raster; slower).
    grid : bool
        Add the Nichols grid.
    labels : sequence of str, optional
        Labels (default: the frequency of each bound, else its spec).
    colors : sequence of matplotlib colors, optional
        One colour per bound (default: tab10, or viridis beyond 10 bounds).
    legend : bool
        Add the legend of the two line styles (a caller that writes its own legend, such as
        :func:`plot_nichols`, skips building one it would replace).

    Returns
    -------
    fig : matplotlib.figure.Figure
    ax : matplotlib.axes.Axes
    """
    items = _as_bounds(bounds)
    if labels is not None and len(labels) != len(items):
        raise ValueError(f"labels must have {len(items)} entries, got {len(labels)}")
    lo, hi = (float(v) for v in mag_range_db)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"mag_range_db must be finite (lo, hi) with lo < hi, got {mag_range_db!r}")
    fig, ax = nichols_axes(ax)
    mags = np.linspace(lo, hi, int(n_mag))
    n = len(items)
    colors = _colors(n) if colors is None else list(colors)
    if len(colors) != n:
        raise ValueError(f"colors must have {n} entries, got {len(colors)}")
    texts = []
    for i, (b, color) in enumerate(zip(items, colors)):
        if shade and b.phases_deg.size >= 2:
            forbidden = ~b.allows_on_grid(mags[:, None])  # (n_mag, n_phase), exact at grid phases
            ax.contourf(b.phases_deg, mags, forbidden.astype(float), levels=[0.5, 1.5], colors=[color], alpha=0.15)
        text = labels[i] if labels is not None else (_label(b.omega) if b.omega is not None else b.spec)
        texts.append(text)
        above, below = _bound_polylines(b)
        ax.add_collection(LineCollection(above, colors=[color], linewidths=1.5, linestyles="solid",
                                         label=text, gid="bound_above"), autolim=False)
        ax.add_collection(LineCollection(below, colors=[color], linewidths=1.5, linestyles="dashed",
                                         gid="bound_below"), autolim=False)
        if b.phases_deg.size < 2:  # one phase: its allowed ends as ticks
            ends = b.intervals[0][np.isfinite(b.intervals[0])]
            ax.plot(np.full(ends.size, b.phases_deg[0]), ends, "_", color=color, ms=10)
    ax.set_xlim(min(b.phases_deg[0] for b in items), max(b.phases_deg[-1] for b in items))
    ax.set_ylim(lo, hi)
    for i, (b, color, text) in enumerate(zip(items, colors, texts)):
        _label_bound(ax, b, text, color, (0.1 + 0.8 * (i / max(n - 1, 1))), (lo, hi))
    if grid:
        add_nichols_grid(ax)
    if legend:
        handles = [Line2D([], [], color="0.3", ls="-", label="solid: loop on or above"),
                   Line2D([], [], color="0.3", ls="--", label="dashed: loop on or below")]
        ax.legend(handles=handles, fontsize="small", title="bounds labelled at the curve", **_OUTSIDE)
    return fig, ax


def _label_bound(ax: Axes, b: Bound, text: str, color: object, where: float,
                 mag_range: tuple[float, float]) -> None:
    """The bound's label at its curve: candidates along the curve, nearest to the phase at
    fraction ``where`` of the bound's phase span first (so labels of many bounds spread)."""
    above, below = bound_segments(b)
    seg = np.concatenate([above, below]) if above.size or below.size else np.empty((0, 2, 2))
    if b.phases_deg.size < 2:
        ends = b.intervals[0][np.isfinite(b.intervals[0])]
        mid = np.column_stack([np.full(ends.size, b.phases_deg[0]), ends])
    else:
        mid = seg.mean(axis=1)
    mid = mid[(mid[:, 1] >= mag_range[0]) & (mid[:, 1] <= mag_range[1])]
    if not mid.size:
        return
    target = b.phases_deg[0] + where * np.ptp(b.phases_deg)
    order = np.argsort(np.abs(mid[:, 0] - target), kind="stable")
    place_label(ax, mid[order][::2], text, color=color, gid="bound_label", force=True)


def _repeat_bounds(ax: Axes) -> None:
    """Repeat the drawn bound curves every 360 deg across the phase view (bounds are periodic)."""
    x0, x1 = ax.get_xlim()
    for coll in ax.collections:
        if coll.get_gid() not in ("bound_above", "bound_below") or not len(coll.get_segments()):
            continue
        base = getattr(coll, "_base_segments", None) or coll.get_segments()
        coll._base_segments = base
        lo = min(p[:, 0].min() for p in base)
        hi = max(p[:, 0].max() for p in base)
        shifts = 360.0 * np.arange(np.floor((x0 - hi) / 360.0), np.ceil((x1 - lo) / 360.0) + 1.0)
        coll.set_segments([p + (shift, 0.0) for shift in shifts for p in base])


def _loop_nichols(loop: Any, omega: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``omega``, the loop response, its phase (unwrapped, starting in (-360, 0] deg) and dB."""
    w = np.asarray(omega, dtype=float).ravel()
    if w.size < 2 or np.any(np.diff(w) <= 0) or np.any(w <= 0):
        raise ValueError("omega must be ascending, positive, with at least 2 values")
    if isinstance(loop, control.LTI):
        resp = np.asarray(loop(1j * w)).ravel()
    else:
        resp = np.asarray(loop, dtype=complex).ravel()
        if resp.size != w.size:
            raise ValueError(f"loop response must have {w.size} values, got {resp.size}")
    if np.any(resp == 0) or not np.all(np.isfinite(resp)):
        raise ValueError("loop response must be finite and nonzero")
    phase = np.rad2deg(np.unwrap(np.angle(resp)))
    phase -= 360.0 * np.ceil(phase[0] / 360.0)  # start in (-360, 0]
    return w, resp, phase, 20.0 * np.log10(np.abs(resp))


def plot_loop(
    loop: control.LTI | np.ndarray, omega: np.ndarray, ax: Axes | None = None,
    marks: Sequence[float] | None = None, grid: bool = True, label: str = "nominal loop L0",
    mark_colors: Sequence[Any] | None = None, legend: bool = True,
) -> tuple[Figure, Axes]:
    """The nominal open loop on the Nichols chart with marked frequencies and the critical point.

    The phase view is widened to the loop's visible part (within the magnitude view), so the
    loop is never clipped at 0 deg or -360 deg; bound curves already drawn by
    :func:`plot_bounds` are repeated every 360 deg across the widened view (bounds are periodic
    in phase).

    Parameters
    ----------
    loop : control.LTI or array_like
        ``L0 = G P0`` as an LTI system, or its complex response at ``omega``.
    omega : array_like
        Frequencies in rad/s (ascending) of the curve.
    ax : matplotlib.axes.Axes, optional
    marks : sequence of float, optional
        Frequencies to mark (e.g. the design frequencies), rad/s; interpolated on the curve and
        labelled with their value and unit where the label finds room (:func:`place_label`).
    grid : bool
        Add the Nichols grid (when no other grid is on the axes).
    label : str
        Legend entry of the loop.
    mark_colors : sequence of matplotlib colors, optional
        One colour per mark (e.g. the colour of the bound at that frequency); default black.
    legend : bool
        Add the loop, the marks and the critical point to the axes' legend (a caller that
        writes its own legend, such as :func:`plot_nichols`, skips building one it would
        replace).

    Returns
    -------
    fig : matplotlib.figure.Figure
    ax : matplotlib.axes.Axes
    """
    w, _, phase, mag = _loop_nichols(loop, omega)
    fresh = ax is None or not (ax.lines or ax.collections)
    fig, ax = nichols_axes(ax)
    (line,) = ax.plot(phase, mag, "-", color="k", lw=1.5, label=label, zorder=4)
    handles = [line]
    if marks is not None:
        wm = np.asarray(marks, dtype=float).ravel()
        bad = (wm < w[0]) | (wm > w[-1])
        if bad.any():
            raise ValueError(f"mark {wm[bad][0]} lies outside omega [{w[0]}, {w[-1]}]")
        pm = np.interp(np.log(wm), np.log(w), phase)
        mm = np.interp(np.log(wm), np.log(w), mag)
        mc = ["k"] * wm.size if mark_colors is None else list(mark_colors)
        if len(mc) != wm.size:
            raise ValueError(f"mark_colors must have {wm.size} entries (one per mark), got {len(mc)}")
        ax.scatter(pm, mm, s=22, c=[matplotlib.colors.to_rgba(c) for c in mc], marker="s",
                   edgecolors="k", linewidths=0.6, zorder=4.5, gid="loop_marks")
        handles.append(Line2D([], [], ls="", marker="s", mfc="0.6", mec="k", ms=5,
                              label="marked frequencies" if mark_colors is None
                              else "design frequencies (colour of their bound)"))
        pending = [(f"{f:.3g} rad/s", x, y, c) for f, x, y, c in zip(wm, pm, mm, mc)]
    else:
        pending = []
    if fresh:
        ax.relim()
        ax.autoscale_view()
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    seen = (mag >= y0) & (mag <= y1)
    if seen.any():
        ax.set_xlim(min(x0, phase[seen].min() - 10.0), max(x1, phase[seen].max() + 10.0))
        _repeat_bounds(ax)
    mark_critical_point(ax)
    for text, x, y, c in pending:  # at the mark, in a free corner; skipped where none is free
        place_label(ax, [(x, y)], text, color=c, gid="loop_mark")
    handles.append(next(ln for ln in ax.lines if ln.get_gid() == "critical_point"))
    if legend:
        old = ax.get_legend()
        before = list(old.legend_handles) if old is not None else []
        title = old.get_title().get_text() if old is not None else None
        ax.legend(handles=before + handles, fontsize="small", title=title or None, **_OUTSIDE)
    if grid and not any(ln.get_gid() == "m_contour" for ln in ax.lines):
        add_nichols_grid(ax)
    return fig, ax


def plot_member_loops(members: np.ndarray, omega: np.ndarray, ax: Axes, style: str = "envelope",
                      reference_phase: float | None = None, color: object = "C0",
                      cells: tuple[int, int] = (320, 240)) -> Any:
    """The open loops ``L_i(j omega)`` of every family member on a Nichols chart, rasterised.

    ``style="lines"`` draws every member's loop (one rasterised ``LineCollection``);
    ``style="envelope"`` draws the region the members' loops sweep: the Nichols cells of a
    ``cells`` raster over the current view that some member's loop passes through (its curves
    densified linearly between frequency points), grown by one cell so that neighbouring
    members' loops close up, as one image. Each member's phase is unwrapped
    along frequency and shifted by a multiple of 360 deg to start nearest ``reference_phase``
    (the nominal loop's first phase), so the members lie on the same sheet as the nominal loop.
    Set the view limits before calling.

    Parameters
    ----------
    members : array_like
        Complex ``(n_members, n_omega)``: every member's open loop on ``omega``.
    omega : array_like
        Frequencies, rad/s, ascending (``n_omega``).
    ax : matplotlib.axes.Axes
    style : {"envelope", "lines"}
    reference_phase : float, optional
        Degrees (default: the members' median first phase).
    color : matplotlib color
    cells : (int, int)
        Raster columns and rows of the envelope.

    Returns
    -------
    matplotlib.image.AxesImage or matplotlib.collections.LineCollection
    """
    z = np.asarray(members, dtype=complex)
    w = np.asarray(omega, dtype=float).ravel()
    if z.ndim != 2 or z.shape[1] != w.size or z.shape[0] < 1:
        raise ValueError(f"members must be (n_members, n_omega={w.size}), got {z.shape}")
    if np.any(z == 0) or not np.all(np.isfinite(z)):
        raise ValueError("members must be finite and nonzero (Nichols coordinates)")
    if style not in ("envelope", "lines"):
        raise ValueError(f"style must be 'envelope' or 'lines', got {style!r}")
    phase = np.rad2deg(np.unwrap(np.angle(z), axis=1))
    ref = float(np.median(phase[:, 0])) if reference_phase is None else float(reference_phase)
    phase -= 360.0 * np.round((phase[:, :1] - ref) / 360.0)
    mag = 20.0 * np.log10(np.abs(z))
    if style == "lines":
        coll = LineCollection(np.stack([phase, mag], axis=-1), colors=[color], linewidths=0.4,
                              alpha=0.25, rasterized=True, zorder=1, gid="member_loops")
        ax.add_collection(coll, autolim=False)
        return coll
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    nx, ny = (int(c) for c in cells)
    gx, gy = (phase - x0) * (nx / (x1 - x0)), (mag - y0) * (ny / (y1 - y0))  # in cells
    hit = _swept_cells(gx, gy, nx, ny)
    grown = hit.copy()  # grown by one cell: neighbouring members' loops close up into one region
    grown[1:] |= hit[:-1]
    grown[:-1] |= hit[1:]
    grown[:, 1:] |= hit[:, :-1]
    grown[:, :-1] |= hit[:, 1:]
    rgba = np.zeros((ny, nx, 4), dtype=np.uint8)  # 8-bit: no float conversion when drawn
    rgba[..., :3] = np.round(255 * np.array(matplotlib.colors.to_rgb(color)))
    rgba[..., 3] = np.where(grown, round(0.35 * 255), 0)
    return ax.imshow(rgba, extent=(x0, x1, y0, y1), origin="lower", aspect="auto",
                     interpolation="nearest", zorder=1, gid="member_envelope")


def _swept_cells(gx: np.ndarray, gy: np.ndarray, nx: int, ny: int) -> np.ndarray:
    """``(ny, nx)`` mask of the raster cells the polylines (rows of ``gx``, ``gy``, in cell units)
    pass through: each segment densified to about one point per cell it crosses (at most 64),
    so the swept region has no gaps where the loops move fast (resonances). Densified points
    beyond the raster are clipped onto a one-cell border that is cut off (no masking pass);
    float32 (a cell is far above its rounding)."""
    gx, gy = gx.astype(np.float32), gy.astype(np.float32)
    dx, dy = np.diff(gx, axis=1).ravel(), np.diff(gy, axis=1).ravel()
    n_sub = np.clip(np.ceil(np.maximum(np.abs(dx), np.abs(dy))), 1, 64).astype(np.intp)
    first = np.cumsum(n_sub) - n_sub
    k = (np.arange(first[-1] + n_sub[-1]) - np.repeat(first, n_sub)).astype(np.float32)
    inv = (1.0 / n_sub).astype(np.float32)
    fx = np.repeat(gx[:, :-1].ravel(), n_sub) + np.repeat(dx * inv, n_sub) * k
    fy = np.repeat(gy[:, :-1].ravel(), n_sub) + np.repeat(dy * inv, n_sub) * k
    np.clip(fx, -1.0, nx, out=fx)
    np.clip(fy, -1.0, ny, out=fy)
    hit = np.zeros((ny + 2) * (nx + 2), dtype=bool)  # cells -1 .. n, as indices 0 .. n + 1
    hit[(fy + 1.0).astype(np.intp) * (nx + 2) + (fx + 1.0).astype(np.intp)] = True
    return hit.reshape(ny + 2, nx + 2)[1:-1, 1:-1]


def _nearest_index(values: np.ndarray, target: float, what: str) -> int:
    k = int(np.argmin(np.abs(np.log(values / target))))
    if not np.isclose(values[k], target, rtol=1e-6):
        raise ValueError(f"{what}: {target:g} rad/s is not one of the frequencies "
                         f"{np.array2string(values, precision=4, threshold=8)}")
    return k


def plot_nichols(
    bounds: Bound | Sequence[Bound] | BoundSet, loop: control.LTI | np.ndarray, omega: np.ndarray, *,
    frequencies: Sequence[float] | None = None, marks: Sequence[float] | None = None,
    template: Template | None = None, template_omega: Sequence[float] = (),
    members: np.ndarray | tuple[np.ndarray, np.ndarray] | None = None, members_style: str = "envelope",
    mag_range_db: tuple[float, float] = (-60.0, 60.0), ax: Axes | None = None,
    loop_label: str = "nominal loop L0",
) -> tuple[Figure, Axes]:
    """The QFT design chart: bounds, the nominal loop, templates on it and the family's loops.

    Every Nichols chart of a design in the package is this one figure: the bounds at the chosen
    frequencies as labelled curves (solid: the loop must lie on or above, dashed: on or below;
    one colour per frequency, :func:`plot_bounds`), the nominal loop with the design
    frequencies marked on it in the colour of their bound and labelled in rad/s
    (:func:`plot_loop`, never clipped in phase), the loop templates ``L0(j omega) P/P0`` at
    ``template_omega`` outlined around their nominal point on the loop, the loops of every
    family member or the region they sweep (:func:`plot_member_loops`), the critical point and
    labelled M-contours (:func:`add_nichols_grid`). The legend, outside the axes, explains the
    symbols only (never one entry per frequency).

    Parameters
    ----------
    bounds : Bound, sequence of Bound, or BoundSet
        A BoundSet draws its per-frequency combined bounds.
    loop : control.LTI or array_like
        The nominal open loop ``L0 = G P0``, or its complex response on ``omega``.
    omega : array_like
        Frequencies of the loop curve, rad/s, ascending.
    frequencies : sequence of float, optional
        Draw only the bounds at these frequencies (rad/s; each must be a bound's frequency);
        default every bound.
    marks : sequence of float, optional
        Frequencies marked on the loop, rad/s (default: those of the drawn bounds inside
        ``omega``).
    template : Template, optional
        Plant template; its columns at ``template_omega`` are drawn as loop templates.
    template_omega : sequence of float
        Frequencies (rad/s, each one of ``template.omega``) of the drawn templates.
    members : array_like or (array_like, array_like), optional
        Complex ``(n_members, len(omega))``: every member's open loop ``G P_i`` on ``omega``; or
        a pair ``(loops, member_omega)`` on its own ascending frequencies (rad/s).
    members_style : {"envelope", "lines"}
        The region the members' loops sweep, or one line per member (both rasterised).
    mag_range_db : (float, float)
        Magnitude view, dB.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into (default: a new figure with room for the legend).
    loop_label : str
        Legend entry of the nominal loop.

    Returns
    -------
    fig : matplotlib.figure.Figure
    ax : matplotlib.axes.Axes
    """
    items = _as_bounds(bounds)
    if frequencies is not None:
        if any(b.omega is None for b in items):
            raise ValueError("frequencies: every bound needs its omega (Bound.with_omega) to be chosen by it")
        have = np.array([b.omega for b in items], dtype=float)
        items = [items[_nearest_index(have, float(f), "frequencies")] for f in frequencies]
    if template is not None and not isinstance(template, Template):
        raise TypeError(f"template must be a Template, got {type(template).__name__}")
    if len(template_omega) and template is None:
        raise ValueError("template_omega needs a template")
    colors = _colors(len(items))
    fig, ax = nichols_axes(ax)
    plot_bounds(items, ax=ax, mag_range_db=mag_range_db, grid=False, colors=colors, legend=False)
    w, resp, phase, mag = _loop_nichols(loop, omega)
    color_of = {b.omega: c for b, c in zip(items, colors) if b.omega is not None}
    if marks is None:
        marks = [f for f in color_of if w[0] <= f <= w[-1]]
    marks = sorted(float(f) for f in marks)
    mark_colors = [next((c for f0, c in color_of.items() if np.isclose(f, f0, rtol=1e-6)), "k")
                   for f in marks]
    plot_loop(resp, w, ax=ax, marks=marks, grid=False, label=loop_label, mark_colors=mark_colors,
              legend=False)  # this function's legend below replaces theirs
    handles = [Line2D([], [], color="0.3", ls="-", label="solid: loop on or above"),
               Line2D([], [], color="0.3", ls="--", label="dashed: loop on or below"),
               Line2D([], [], color="k", lw=1.5, label=loop_label),
               Line2D([], [], ls="", marker="s", mfc="0.6", mec="k", ms=5,
                      label="design ω on the loop")]
    if members is not None:
        z, wz = members if isinstance(members, tuple) else (members, w)
        z = np.asarray(z, dtype=complex)
        plot_member_loops(z, wz, ax, members_style, reference_phase=float(np.interp(
            np.log(np.asarray(wz, dtype=float).ravel()[0]), np.log(w), phase)), color="C0")
        handles.append(Patch(color="C0", alpha=0.35, label=f"loops of {z.shape[0]} members"))
    for f in template_omega:
        k = _nearest_index(template.omega, float(f), "template_omega")
        _loop_template(ax, template, k, w, phase, mag,
                       next((c for f0, c in color_of.items() if np.isclose(f, f0, rtol=1e-6)), "0.2"))
    if len(template_omega):
        handles.append(Patch(fc="0.85", ec="0.2", label="templates of L at ω"))
    add_nichols_grid(ax)
    handles += [next(ln for ln in ax.lines if ln.get_gid() == "critical_point"),
                Line2D([], [], color="0.6", lw=0.6, label="M-contours |T| (dB)")]
    ax.legend(handles=handles, fontsize="small", title="bounds labelled at the curve", **_OUTSIDE)
    return fig, ax


def _one_per_cell(ax: Axes, x: np.ndarray, y: np.ndarray, cells: int = 2000) -> np.ndarray:
    """Indices of one point (the first) per cell of a grid 1/``cells`` of the view wide and high:
    far below a pixel, so the outline of the kept points is the outline of all at the figure's
    resolution (a dense template's near-coincident members cost the alpha shape nothing)."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    ix = np.floor(x * (cells / (x1 - x0))).astype(np.int64)
    iy = np.floor(y * (cells / (y1 - y0))).astype(np.int64)
    _, first = np.unique(ix * (8 * cells + 1) + iy, return_index=True)
    return np.sort(first)


def _loop_template(ax: Axes, template: Template, k: int, w: np.ndarray, phase: np.ndarray,
                   mag: np.ndarray, color: object) -> None:
    """The template of ``L = L0 P / P0`` at ``template.omega[k]``: outlined, filled lightly,
    around its nominal point on the loop curve (the loop's Nichols point at that frequency)."""
    f = template.omega[k]
    if not w[0] <= f <= w[-1]:
        raise ValueError(f"template_omega: {f:g} rad/s lies outside the loop's omega [{w[0]:g}, {w[-1]:g}]")
    p0 = float(np.interp(np.log(f), np.log(w), phase))
    m0 = float(np.interp(np.log(f), np.log(w), mag))
    rel_mag = 20.0 * np.log10(np.abs(template.points[:, k] / template.nominal[k]))
    rel_phase = template.relative_phase_deg[:, k]
    keep = _one_per_cell(ax, rel_phase, rel_mag)
    ring = keep[nichols_boundary(rel_phase[keep], rel_mag[keep])]
    ring = np.r_[ring, ring[:1]]
    x, y = p0 + rel_phase[ring], m0 + rel_mag[ring]
    ax.add_artist(Polygon(np.column_stack([x, y]), closed=True, fc=matplotlib.colors.to_rgba(color, 0.18),
                          ec=color, lw=1.2, zorder=3, gid="loop_template"))  # the view is set: no autoscale
    ax.plot([p0], [m0], "o", mfc="white", mec=color, ms=5, zorder=4.6, gid="template_nominal")


