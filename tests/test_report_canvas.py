"""The report's canvas draws text where and as matplotlib's Agg canvas draws it.

Reference: matplotlib's own ``FigureCanvasAgg`` on the same figure. The one-pass text is not
pixel-identical to matplotlib 3.11's glyph-by-glyph drawing (whole-pixel placement), so its
strings are compared by their ink: amount, centre and extent. Everything the canvas hands back
to matplotlib (other angles, mathtext, other matplotlib versions) must be pixel-identical.
"""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties

from trilayer.runtime.report import canvas as rc

STRINGS = ("0", "10⁻²", "−50", "gjpq|ÅÉ", "tip displacement y (mm)", "frequency ω (rad/s)")
ALIGNMENTS = (("left", "baseline"), ("center", "center"), ("right", "top"))


def _draw(cls, texts, dpi=110, size=(4.5, 4.5)):
    """RGBA of a figure holding ``texts`` (kwargs of ``Figure.text``, all inside it), drawn by ``cls``."""
    fig = Figure(figsize=size, dpi=dpi)
    for kw in texts:
        fig.text(0.5, 0.5, **kw)
    canvas = cls(fig)
    with matplotlib.rc_context({"text.hinting": "no_hinting"}):
        canvas.draw()
    return np.asarray(canvas.buffer_rgba()).copy()


def _render(fig, cls):
    canvas = cls(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba()).copy()


def _text_figure(s):
    fig = Figure(figsize=(3.0, 1.0), dpi=110)
    fig.text(0.1, 0.5, s)
    return fig


def _ink(rgba):
    return 255.0 - rgba[..., :3].mean(axis=-1)


def _geometry(ink):
    ys, xs = np.nonzero(ink > 0)
    w = ink[ys, xs]
    return w.sum(), (xs * w).sum() / w.sum(), (ys * w).sum() / w.sum(), np.array([xs.min(), xs.max(), ys.min(),
                                                                                  ys.max()])


@pytest.fixture(autouse=True)
def _fresh_caches():
    rc.forget_strings()
    yield


def test_this_matplotlib_draws_plain_text_in_one_pass(monkeypatch):
    """The speed-up is in use on the series the suite runs (else the geometry tests check nothing):
    plain text at quarter turns never reaches matplotlib's drawing, and a repeated string is
    rasterised once."""
    if not rc.one_pass_text():
        pytest.skip(f"matplotlib {matplotlib.__version__}: not the checked series {rc.CHECKED_MATPLOTLIB}")
    handed_back = []
    stock = RendererAgg.draw_text
    monkeypatch.setattr(RendererAgg, "draw_text", lambda self, gc, x, y, s, *a, **k: (handed_back.append(s),
                                                                                      stock(self, gc, x, y, s, *a, **k)))
    _draw(rc.ReportCanvas, [{"s": "abc"}, {"s": "abc", "rotation": 90}, {"s": "$x$"}, {"s": "abc", "rotation": 10}])
    assert handed_back == ["$x$", "abc"]
    assert rc._kept_line.cache_info().misses == 1  # measured and drawn twice, laid out once


@pytest.mark.parametrize("angle", [0, 90, 180, 270, -90, 450])
@pytest.mark.parametrize("s", STRINGS)
def test_one_pass_strings_have_matplotlibs_ink_amount_centre_and_extent(s, angle):
    for ha, va in ALIGNMENTS:
        kw = {"s": s, "rotation": angle, "ha": ha, "va": va, "fontsize": 10}
        ref = _geometry(_ink(_draw(FigureCanvasAgg, [kw])))
        got = _geometry(_ink(_draw(rc.ReportCanvas, [kw])))
        if not rc.one_pass_text():
            assert got[0] == ref[0]
            continue
        assert got[0] == pytest.approx(ref[0], rel=0.01), (s, angle, ha)      # the same ink ...
        assert abs(got[1] - ref[1]) <= 1.05 and abs(got[2] - ref[2]) <= 1.05  # ... centred within a pixel
        assert np.abs(got[3] - ref[3]).max() <= 1, (s, angle, ha, got[3], ref[3])


@pytest.mark.parametrize("antialiased", [True, False])
def test_a_quarter_turn_moves_the_ink_without_changing_it(antialiased):
    """A turned string is its unturned bitmap turned: the same ink, pixel for pixel (matplotlib's
    own rotated monochrome text differs from its unrotated text by some 15 %)."""
    if not rc.one_pass_text():
        pytest.skip(f"matplotlib {matplotlib.__version__}: not the checked series {rc.CHECKED_MATPLOTLIB}")
    inks = [_ink(_draw(rc.ReportCanvas, [{"s": "mono 0.5 gj", "rotation": a, "antialiased": antialiased}]))
            for a in (0, 90, 180, 270)]
    levels = np.unique(inks[0])
    assert levels.size == 2 if not antialiased else levels.size > 2
    flat = [np.sort(i[i > 0]) for i in inks]
    assert all(np.array_equal(flat[0], f) for f in flat[1:])


@pytest.mark.parametrize("dpi", [50, 110, 300])
def test_one_pass_geometry_holds_at_other_sizes_and_resolutions(dpi):
    for fontsize in (6, 14):
        kw = {"s": "tip displacement y (mm)", "rotation": 90, "fontsize": fontsize, "ha": "center"}
        ref = _geometry(_ink(_draw(FigureCanvasAgg, [kw], dpi=dpi)))
        got = _geometry(_ink(_draw(rc.ReportCanvas, [kw], dpi=dpi)))
        assert got[0] == pytest.approx(ref[0], rel=0.01)
        assert np.abs(got[3] - ref[3]).max() <= 1


@pytest.mark.parametrize("kw", [{"s": "tilted", "rotation": 45},  # agg would resample: matplotlib draws
                                {"s": "$x^2 + \\omega$"},          # mathtext
                                {"s": "tilted $\\alpha$", "rotation": 30}])
def test_what_the_canvas_hands_back_is_pixel_identical_to_matplotlib(kw):
    assert np.array_equal(_draw(rc.ReportCanvas, [kw]), _draw(FigureCanvasAgg, [kw]))


def test_on_another_matplotlib_the_canvas_draws_as_matplotlib(monkeypatch):
    monkeypatch.setattr(rc, "one_pass_text", lambda: False)
    texts = [{"s": s, "rotation": a} for s in STRINGS[:3] for a in (0, 90)]
    assert np.array_equal(_draw(rc.ReportCanvas, texts), _draw(FigureCanvasAgg, texts))


def test_a_reused_string_is_drawn_as_a_fresh_one_in_its_own_colour_size_and_font():
    texts = [{"s": "reused 0.5", "color": "red", "fontsize": 10}, {"s": "reused 0.5", "color": "blue",
                                                                    "rotation": 90, "fontsize": 10}]
    first = _draw(rc.ReportCanvas, texts)
    again = _draw(rc.ReportCanvas, texts)  # every string now comes from the kept bitmaps
    assert np.array_equal(first, again)
    rgb = first[..., :3].astype(int)
    assert np.any((rgb[..., 0] > 200) & (rgb[..., 2] < 80)) and np.any((rgb[..., 2] > 200) & (rgb[..., 0] < 80))
    small = _ink(_draw(rc.ReportCanvas, [{"s": "reused 0.5", "fontsize": 6}]))
    assert _geometry(small)[0] < 0.6 * _geometry(_ink(first))[0] / 2
    with matplotlib.rc_context({"font.family": "DejaVu Serif"}):
        serif = _draw(rc.ReportCanvas, [{"s": "reused 0.5", "fontsize": 10}])
        serif_ref = _draw(FigureCanvasAgg, [{"s": "reused 0.5", "fontsize": 10}])
    sans = _draw(rc.ReportCanvas, [{"s": "reused 0.5", "fontsize": 10}])
    assert not np.array_equal(serif, sans)
    assert np.abs(_geometry(_ink(serif))[3] - _geometry(_ink(serif_ref))[3]).max() <= 1


@pytest.mark.parametrize("where", [(0.5, 0.5), (0.3137, 0.6211), (0.4519, 0.2843), (0.7071, 0.5555)])
def test_one_pass_ink_stays_within_a_pixel_and_a_half_at_other_subpixel_positions(where):
    """Whole-pixel placement against matplotlib's subpixel one, away from the figure centre."""
    for angle in (0, 90):
        kw = {"x": where[0], "y": where[1], "s": "tip displacement y (mm)", "rotation": angle, "ha": "center",
              "va": "center", "fontsize": 9}
        fig_ref, fig = Figure(figsize=(4.5, 4.5), dpi=110), Figure(figsize=(4.5, 4.5), dpi=110)
        fig_ref.text(**kw)
        fig.text(**kw)
        ref, got = (_geometry(_ink(_render(f, cls))) for f, cls in ((fig_ref, FigureCanvasAgg), (fig, rc.ReportCanvas)))
        assert got[0] == pytest.approx(ref[0], rel=0.01)
        assert abs(got[1] - ref[1]) <= 1.5 and abs(got[2] - ref[2]) <= 1.5, (where, angle, got[1:3], ref[1:3])


def test_kept_strings_follow_the_hinting_setting():
    """The same string measured and drawn under two hinting settings in one process (no cache
    cleared between them) is matplotlib's under each."""
    prop = FontProperties(size=10)
    ours = rc.ReportRenderer(200, 200, 110)
    seen = set()
    for hinting in ("no_hinting", "default", "no_hinting"):
        with matplotlib.rc_context({"text.hinting": hinting}):
            got = ours.get_text_width_height_descent("Waveform 0.5", prop, False)
            assert got == RendererAgg(200, 200, 110).get_text_width_height_descent("Waveform 0.5", prop, False)
            seen.add(got)
            ink = _ink(_render(_text_figure("Waveform 0.5"), rc.ReportCanvas))
            ref = _ink(_render(_text_figure("Waveform 0.5"), FigureCanvasAgg))
            assert _geometry(ink)[0] == pytest.approx(_geometry(ref)[0], rel=0.01), hinting
    assert len(seen) == 2  # the two settings measure differently: the key must tell them apart


def test_kept_sizes_equal_matplotlibs_measurement():
    fig = Figure(dpi=110)
    ours, theirs = rc.ReportCanvas(fig).get_renderer(), RendererAgg(100, 100, 110)
    for s in STRINGS:
        for size in (6.0, 10.0, 14.4):
            prop = FontProperties(size=size)
            for _ in range(2):  # measured, then kept
                assert ours.get_text_width_height_descent(s, prop, False) == \
                    theirs.get_text_width_height_descent(s, prop, False)
    prop = FontProperties(size=10)
    assert ours.get_text_width_height_descent("$x^2$", prop, True) == \
        theirs.get_text_width_height_descent("$x^2$", prop, True)
    other = rc.ReportRenderer(100, 100, 300)  # another resolution is measured anew
    assert other.get_text_width_height_descent("0", prop, False) == \
        RendererAgg(100, 100, 300).get_text_width_height_descent("0", prop, False)
