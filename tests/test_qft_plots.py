"""Nichols charts build, carry the expected artists, and draw what the bounds say."""

import control
import matplotlib
import matplotlib.collections

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from trilayer.runtime.qft import plots as nc  # noqa: E402
from trilayer.runtime.qft import specs as sp  # noqa: E402
from trilayer.runtime.qft import templates as tp  # noqa: E402
from trilayer.runtime.qft import bound, bounds  # noqa: E402

OMEGA = np.array([0.5, 2.0, 10.0, 50.0])
PHASES = np.linspace(-360, 0, 181)


def example1(p, w):
    s = 1j * w[None, :]
    return p["k"][:, None] / ((s + p["a"][:, None]) * (s + p["b"][:, None]))


@pytest.fixture(scope="module")
def template():
    return tp.random_template(example1, dict(k=(1, 10), a=(1, 5), b=(20, 30)), 300, OMEGA)


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def _assert_no_label_overlap(ax):
    """No two labels written by the package on ``ax`` overlap (measured by the renderer)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(ax.figure).draw()
    renderer = ax.figure.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in ax.texts
             if t.get_gid() in ("bound_label", "m_label", "loop_mark")]
    assert boxes
    for i, a in enumerate(boxes):
        for b in boxes[:i]:
            assert not a.overlaps(b), (a, b)


def _unit(label):
    """The unit in parentheses at the end of an axis label, or None."""
    return label[label.rindex("(") + 1:-1] if label.endswith(")") and "(" in label else None


def test_plot_templates(template):
    fig, ax = nc.plot_templates(template, indices=[0, 2])
    assert isinstance(fig, matplotlib.figure.Figure) and isinstance(ax, matplotlib.axes.Axes)
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts == ["ω = 0.5 rad/s", "ω = 10 rad/s", f"{template.n_points} plant values each", "nominal plant"]
    assert ax.get_legend()._loc != 0  # a fixed position, never "best"
    phase, mag = template.nichols()
    # the points: one rasterized scatter per frequency, exactly the template's Nichols points
    clouds = [c for c in ax.collections if isinstance(c, matplotlib.collections.PathCollection)]
    assert len(clouds) == 2 and all(c.get_rasterized() for c in clouds)
    for c, k in zip(clouds, [0, 2]):
        np.testing.assert_allclose(c.get_offsets(), np.column_stack([phase[:, k], mag[:, k]]))
    # the outline: closed, through the boundary points the package computes, labelled
    for k, label in zip([0, 2], texts[:2]):
        ring = next(ln for ln in ax.lines if ln.get_label() == label)
        idx = template.boundary_indices(k)
        np.testing.assert_allclose(ring.get_xdata(), phase[np.r_[idx, idx[:1]], k])
        np.testing.assert_allclose(ring.get_ydata(), mag[np.r_[idx, idx[:1]], k])
    p0, m0 = template.nominal_nichols()
    assert any(np.allclose(ln.get_xydata(), [[p0[k], m0[k]]]) for ln in ax.lines for k in (0, 2))
    assert _unit(ax.get_xlabel()) == "deg" and _unit(ax.get_ylabel()) == "dB"
    # the grid: M-contours labelled once each, and the critical point
    assert sum(ln.get_gid() == "m_contour" for ln in ax.lines) == len(nc.M_CONTOURS_DB)
    labels = [t.get_text() for t in ax.texts if t.get_gid() == "m_label"]
    assert len(labels) == len(set(labels)) and all(t.endswith(" dB") for t in labels)
    crit = next(ln for ln in ax.lines if ln.get_gid() == "critical_point")
    np.testing.assert_array_equal(crit.get_xydata(), [[-180.0, 0.0]])
    with pytest.raises(ValueError, match="indices"):
        nc.plot_templates(template, indices=[7])


def test_m_contours_are_closed_loop_magnitudes():
    fig, ax = nc.nichols_axes()
    ax.set_xlim(-400, 40)
    ax.set_ylim(-30, 30)
    nc.add_nichols_grid(ax, m_db=[3.0, -6.0])
    assert ax.get_xlim() == (-400, 40) and ax.get_ylim() == (-30, 30)
    for line, m in zip([ln for ln in ax.lines if ln.get_gid() == "m_contour"], [3.0, -6.0]):
        x, y = line.get_xdata(), line.get_ydata()
        ok = np.isfinite(x)
        loop = 10 ** (y[ok] / 20) * np.exp(1j * np.deg2rad(x[ok]))
        np.testing.assert_allclose(20 * np.log10(np.abs(loop / (1 + loop))), m, atol=1e-9)
        assert x[ok].min() < -360 and x[ok].max() > 0  # copies cover the whole view


def _pairs(coll):
    """The two-point segments of a collection's polylines, ``(n, 2, 2)``."""
    return np.concatenate([np.stack([p[:-1], p[1:]], axis=1) for p in coll.get_segments()])


def test_plot_bounds_draws_the_bound_edges(template):
    b = bound(template.points[:, 2], template.nominal[2], "stability", 1.2, PHASES).with_omega(10.0)
    fig, ax = nc.plot_bounds(b, mag_range_db=(-30, 30), grid=False)
    handles = ax.get_legend().legend_handles
    # the legend explains the line styles only: the frequency is written at the curve
    assert [h.get_label() for h in handles] == ["solid: loop on or above", "dashed: loop on or below"]
    assert ax.get_legend()._loc != 0
    # the label is written at the curve, with its unit
    assert [t.get_text() for t in ax.texts if t.get_gid() == "bound_label"] == ["ω = 10 rad/s"]
    # solid segments join the lower ends of allowed intervals, dashed ones the upper ends, at
    # neighbouring grid phases: every drawn vertex is an exact interval end of the bound
    above = next(c for c in ax.collections if c.get_gid() == "bound_above")
    below = next(c for c in ax.collections if c.get_gid() == "bound_below")
    assert above.get_linestyle()[0][1] is None and below.get_linestyle()[0][1] is not None
    for coll, side in ((above, 0), (below, 1)):
        segs = _pairs(coll)
        assert segs.shape[0] > 50 and len(coll.get_segments()) < segs.shape[0] / 10  # few long curves
        for x, y in segs.reshape(-1, 2):
            k = int(np.argmin(np.abs(PHASES - x)))
            assert PHASES[k] == pytest.approx(x, abs=1e-9)
            ends = b.intervals[k, :, side]
            assert np.min(np.abs(ends[np.isfinite(ends)] - y)) <= 1e-9
    # and every finite end at a phase whose neighbour has as many finite ends is drawn
    lo = b.intervals[..., 0]
    n_fin = np.isfinite(lo).sum(axis=1)
    expected = int(np.sum(np.minimum(n_fin[:-1], n_fin[1:]) * (n_fin[:-1] == n_fin[1:])))
    assert _pairs(above).shape[0] == expected
    np.testing.assert_array_equal(np.unique(_pairs(above).reshape(-1, 4), axis=0),
                                  np.unique(nc.bound_segments(b)[0].reshape(-1, 4), axis=0))
    # a BoundSet draws its combined bounds, each labelled at its curve, never one legend entry each
    bs = bounds(template, template.nominal, [sp.robust_stability(1.2), sp.output_disturbance(0.5, band=(0, 5))], OMEGA, PHASES)
    fig, ax = nc.plot_bounds(bs)
    assert len(ax.get_legend().legend_handles) == 2
    assert sorted(t.get_text() for t in ax.texts if t.get_gid() == "bound_label") == \
        sorted(f"ω = {w:.3g} rad/s" for w in OMEGA)
    _assert_no_label_overlap(ax)
    assert sum(c.get_gid() == "bound_above" for c in ax.collections) == OMEGA.size
    with pytest.raises(TypeError):
        nc.plot_bounds([1, 2])
    with pytest.raises(ValueError, match="labels"):
        nc.plot_bounds(b, labels=["a", "b"])


def test_plot_loop_with_marks_on_bounds(template):
    loop = control.tf([300.0, 600.0], [1.0, 30.0, 0.0]) * control.tf(5.5, [1, 28, 75])
    w = np.logspace(-2, 3, 500)
    b = bound(template.points[:, 1], template.nominal[1], "stability", 1.2, PHASES).with_omega(2.0)
    fig, ax = nc.plot_bounds(b, grid=False)
    fig, ax2 = nc.plot_loop(loop, w, ax=ax, marks=OMEGA)
    assert ax2 is ax
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["solid: loop on or above", "dashed: loop on or below",
                      "nominal loop L0", "marked frequencies", "critical point (-180 deg, 0 dB)"]
    assert ax.get_legend()._loc != 0
    curve = next(ln for ln in ax.lines if ln.get_label() == "nominal loop L0")
    resp = np.asarray(loop(1j * w)).ravel()
    np.testing.assert_allclose(curve.get_ydata(), 20 * np.log10(np.abs(resp)))
    np.testing.assert_allclose(np.exp(1j * np.deg2rad(curve.get_xdata())), resp / np.abs(resp), atol=1e-9)
    assert -360 < curve.get_xdata()[0] <= 0
    marks = sorted(t.get_text() for t in ax.texts if t.get_gid() == "loop_mark")
    assert marks == sorted(["0.5 rad/s", "2 rad/s", "10 rad/s", "50 rad/s"])
    # the visible loop is never clipped by the phase view
    x, y = curve.get_xdata(), curve.get_ydata()
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    seen = (y >= y0) & (y <= y1)
    assert x0 <= x[seen].min() and x[seen].max() <= x1
    # the same from a response array
    fig, ax3 = nc.plot_loop(resp, w)
    with pytest.raises(ValueError, match="mark"):
        nc.plot_loop(resp, w, marks=[1e4])
    with pytest.raises(ValueError, match="omega"):
        nc.plot_loop(resp, w[::-1])


def test_plot_loop_widens_the_phase_view_past_zero():
    w = np.logspace(-2, 2, 400)
    resp = 2.0 * np.exp(1j * np.deg2rad(np.linspace(-30.0, 40.0, w.size)))  # crosses 0 deg
    fig, ax = nc.plot_bounds(bound(np.array([1.0 + 0j, 1.2 + 0j]), 1.0 + 0j, "stability", 1.2, PHASES),
                             grid=False)
    above = next(c for c in ax.collections if c.get_gid() == "bound_above")
    before = _pairs(above)
    nc.plot_loop(resp, w, ax=ax, grid=False)
    assert ax.get_xlim()[1] >= 40.0
    # the bound is periodic in phase: its curves repeat every 360 deg, unchanged in dB, and a
    # copy reaches past the loop's largest phase
    after = _pairs(above).reshape(-1, *before.shape)
    offset = after - before[None]
    np.testing.assert_allclose(offset[..., 1], 0.0)
    shift = offset[:, 0, 0, 0]
    np.testing.assert_allclose(offset[..., 0], np.broadcast_to(shift[:, None, None], offset.shape[:-1]))
    np.testing.assert_allclose(shift / 360.0, np.round(shift / 360.0))
    assert 0.0 in shift and (after[..., 0].max() >= 40.0)


def _design_example(template):
    loop = control.tf([300.0, 600.0], [1.0, 30.0, 0.0]) * control.tf(5.5, [1, 28, 75])
    specs = [sp.robust_stability(1.2), sp.output_disturbance(0.5, band=(0, 5))]
    return loop, bounds(template, template.nominal, specs, OMEGA, PHASES)


def test_plot_nichols_design_chart(template):
    loop, bs = _design_example(template)
    w = np.logspace(-2, 3, 400)
    p0 = np.squeeze(control.tf(1.0, 1.0)(1j * w))
    members = np.asarray(loop(1j * w)).ravel()[None, :] * np.array([0.5, 1.0, 2.0])[:, None]
    fig, ax = nc.plot_nichols(bs, loop, w, frequencies=[2.0, 10.0], template=template,
                              template_omega=[2.0], members=members)
    # the chosen bounds only, each labelled at its curve, in its own colour
    assert sorted(t.get_text() for t in ax.texts if t.get_gid() == "bound_label") == \
        ["ω = 10 rad/s", "ω = 2 rad/s"]
    above = [c for c in ax.collections if c.get_gid() == "bound_above"]
    assert len(above) == 2
    # the marks on the loop are the chosen frequencies, coloured like their bound, with units
    marks = next(c for c in ax.collections if c.get_gid() == "loop_marks")
    np.testing.assert_allclose(marks.get_facecolors(), [c.get_edgecolor()[0] for c in above])
    resp = np.asarray(loop(1j * np.array([2.0, 10.0]))).ravel()
    np.testing.assert_allclose(marks.get_offsets()[:, 1], 20 * np.log10(np.abs(resp)), rtol=1e-3)
    assert {t.get_text() for t in ax.texts if t.get_gid() == "loop_mark"} <= {"2 rad/s", "10 rad/s"}
    # the loop template at 2 rad/s: the template's outline moved onto the loop point
    (tpl,) = [p for p in ax.patches if p.get_gid() == "loop_template"]
    k = 1
    xy = tpl.get_xy()
    l0 = complex(np.asarray(loop(2j)).ravel()[0])
    phase0 = np.interp(np.log(2.0), np.log(w), next(
        ln for ln in ax.lines if ln.get_label() == "nominal loop L0").get_xdata())
    # every outline vertex is a member: L0 P_i / P0 at 2 rad/s in Nichols coordinates
    rel = template.points[:, k] / template.nominal[k]
    pts = np.column_stack([phase0 + template.relative_phase_deg[:, k], 20 * np.log10(np.abs(l0 * rel))])
    d = np.min(np.abs(xy[:, None, :] - pts[None, :, :]).sum(-1), axis=1)
    assert d.max() < 1e-3
    # the members: one image of the region their loops sweep, and the symbols-only legend
    assert sum(i.get_gid() == "member_envelope" for i in ax.images) == 1
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "loops of 3 members" in labels and len(labels) <= 9
    assert not any(lab.startswith("ω =") for lab in labels)
    # the loop is not clipped, the critical point is marked, the labels do not overlap
    curve = next(ln for ln in ax.lines if ln.get_label() == "nominal loop L0")
    seen = (curve.get_ydata() >= ax.get_ylim()[0]) & (curve.get_ydata() <= ax.get_ylim()[1])
    assert ax.get_xlim()[0] <= curve.get_xdata()[seen].min() and curve.get_xdata()[seen].max() <= ax.get_xlim()[1]
    assert any(ln.get_gid() == "critical_point" for ln in ax.lines)
    _assert_no_label_overlap(ax)
    with pytest.raises(ValueError, match="frequencies"):
        nc.plot_nichols(bs, loop, w, frequencies=[3.0])
    with pytest.raises(ValueError, match="template_omega"):
        nc.plot_nichols(bs, loop, w, template=template, template_omega=[3.0])
    with pytest.raises(TypeError, match="template"):
        nc.plot_nichols(bs, loop, w, template="t", template_omega=[2.0])
    del p0


def test_member_loops_region_is_the_cells_the_loops_cross():
    fig, ax = nc.nichols_axes()
    ax.set_xlim(-200, 0)
    ax.set_ylim(-20, 20)
    w = np.logspace(-1, 1, 50)
    # two straight Nichols paths: constant phase -90 deg, magnitude from 20 dB to -20 dB
    z = np.vstack([10 ** (np.linspace(1, -1, 50)) * np.exp(-0.5j * np.pi),
                   10 ** (np.linspace(1, -1, 50)) * np.exp(-1j * np.deg2rad(150))])
    img = nc.plot_member_loops(z, w, ax, cells=(200, 40))
    alpha = img.get_array()[..., 3] > 0
    cols = np.flatnonzero(alpha.any(axis=0))
    # phase -90 deg is column 110 of 200 over (-200, 0); -150 deg is column 50 (grown by one cell)
    assert set(cols) == {49, 50, 51, 109, 110, 111}
    assert alpha[:, 110].all()  # densified: no gap along the 40-dB path
    lines = nc.plot_member_loops(z, w, ax, style="lines")
    assert lines.get_rasterized() and len(lines.get_segments()) == 2
    with pytest.raises(ValueError, match="members"):
        nc.plot_member_loops(z[:, :3], w, ax)
    with pytest.raises(ValueError, match="style"):
        nc.plot_member_loops(z, w, ax, style="dots")


def test_place_label_never_overlaps_and_skips_when_full():
    fig, ax = nc.nichols_axes()
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    spot = np.array([[0.5, 0.5]])
    assert nc.place_label(ax, spot, "first label", gid="t")
    placed = [nc.place_label(ax, spot, "same spot", gid="t") for _ in range(4)]
    assert placed == [True, True, True, False]  # the four corners, then no room
    assert nc.place_label(ax, spot, "forced", gid="t", force=True)
    texts = [t for t in ax.texts if t.get_gid() == "t"]
    assert len(texts) == 5
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()
    r = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(r) for t in texts[:4]]
    assert not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[:i])
