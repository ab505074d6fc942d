"""The report figures' tick rule (:func:`trilayer.runtime.report.axes.lean_ticks`): the major
ticks drawn by :class:`~trilayer.runtime.report.axes.MajorTicks` look exactly as matplotlib's own
ticks at the same locations would, without matplotlib building a tick per location."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from trilayer.runtime.report import axes as report_axes


def _bode() -> Figure:
    """Shared logarithmic x (labels hidden on the top panel), minor decade marks, grid, legend."""
    fig = Figure(figsize=(5, 4))
    mag, phase = report_axes.bode_axes(fig, "|Y| (dB)", "phase (deg)")
    w = np.logspace(-2, 4, 200)
    mag.plot(w, -20 * np.log10(1 + w), label="first order")
    phase.plot(w, -np.degrees(np.arctan(w)))
    mag.legend(loc="lower left")
    return fig


def _styled() -> Figure:
    """Offset texts on both axes, ticks inside and on the right with right labels, larger label
    font, a label on the top panel of a shared x whose tick labels are hidden."""
    fig = Figure(figsize=(5, 4))
    top, bottom = fig.subplots(2, 1, sharex=True)
    fig.subplots_adjust(right=0.98)  # the right tick labels reach past the figure
    t = np.linspace(1e5, 1e5 + 1.0, 50)
    top.plot(t, 1e-7 * np.sin(t))
    top.set_xlabel("hidden-label axis (s)")
    top.set_ylabel("tiny (m)")
    bottom.plot(t, np.cos(t))
    bottom.tick_params(direction="in", right=True, labelright=True, labelsize=12)
    bottom.grid(True, alpha=0.3)
    bottom.set_xlabel("time (s)")
    bottom.set_ylabel("value (1)")
    return fig


def _pixels(fig: Figure, dpi: int = 60) -> np.ndarray:
    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba()).copy()


@pytest.mark.parametrize("build", [_bode, _styled])
def test_major_ticks_draw_the_pixels_of_matplotlibs_ticks(build):
    lean = report_axes.lean_ticks(build())
    reference = build()
    report_axes._locate(reference)  # the same locators and formatters, matplotlib's own ticks
    assert any(isinstance(a, report_axes.MajorTicks) for ax in lean.axes for a in ax.artists)
    assert not any(isinstance(a, report_axes.MajorTicks) for ax in reference.axes for a in ax.artists)
    assert np.array_equal(_pixels(lean), _pixels(reference))
    # at a second resolution too (the pads and the label positions are in points)
    assert np.array_equal(_pixels(lean, 110), _pixels(reference, 110))


def test_offset_texts_and_axis_labels_sit_where_matplotlib_puts_them():
    lean = report_axes.lean_ticks(_styled())
    reference = _styled()
    report_axes._locate(reference)
    _pixels(lean)
    _pixels(reference)
    renderer = lean.canvas.get_renderer()
    for ax_l, ax_r in zip(lean.axes, reference.axes):
        for axis_l, axis_r in ((ax_l.xaxis, ax_r.xaxis), (ax_l.yaxis, ax_r.yaxis)):
            bb_l = axis_l.label.get_window_extent(renderer)
            bb_r = axis_r.label.get_window_extent(reference.canvas.get_renderer())
            np.testing.assert_allclose(bb_l.bounds, bb_r.bounds, atol=1e-6)
    # the offsets are drawn (by MajorTicks), with matplotlib's text
    top, bottom = reference.axes
    assert top.yaxis.offsetText.get_text() == "1e−8" and bottom.xaxis.offsetText.get_text() == "+1e5"
    assert not top.xaxis.offsetText.get_visible()  # hidden with the tick labels of the inner axes
    drawn = [(ax.xaxis is a.axis, a._offset.get_text()) for ax in lean.axes for a in ax.artists
             if isinstance(a, report_axes.MajorTicks) and a._offset is not None and a._offset_shown]
    assert sorted(drawn) == [(False, "1e−8"), (True, "+1e5")]


def test_lean_ticks_builds_no_tick_per_location():
    fig = report_axes.lean_ticks(_bode())
    _pixels(fig)
    for ax in fig.axes:
        majors = [a for a in ax.artists if isinstance(a, report_axes.MajorTicks)]
        assert {a.axis for a in majors} == {ax.xaxis, ax.yaxis}
        for axis in (ax.xaxis, ax.yaxis):
            assert len(axis.majorTicks) <= 1  # only the one matplotlib builds with the axes
            lo, hi = sorted(axis.get_view_interval())
            locs = axis.get_majorticklocs()  # the locator stays in place
            assert locs.size >= 2 and np.all((locs >= lo * (1 - 1e-9)) & (locs <= hi * (1 + 1e-9)))
    # a second call adds nothing
    report_axes.lean_ticks(fig)
    assert sum(isinstance(a, report_axes.MajorTicks) for ax in fig.axes for a in ax.artists) == 4


def test_tight_bbox_holds_the_tick_labels():
    lean = report_axes.lean_ticks(_styled())
    reference = _styled()
    report_axes._locate(reference)
    _pixels(lean)
    _pixels(reference)
    tight_l = lean.get_tightbbox(lean.canvas.get_renderer())
    tight_r = reference.get_tightbbox(reference.canvas.get_renderer())
    np.testing.assert_allclose(tight_l.bounds, tight_r.bounds, atol=1e-6)
    assert tight_l.x1 > lean.bbox_inches.x1  # the right labels reach past the figure: it counts them
