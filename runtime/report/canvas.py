"""The Agg canvas the report draws its figures on: each string rasterised once, in one FreeType pass.

matplotlib 3.11 draws text glyph by glyph in Python (a transform, a rasterisation and a
composite per glyph) and measures every string again for every new renderer, i.e. for every
figure. In the report's 20 figures that was the largest part of their drawing time, while the
same few hundred strings (tick labels, axis labels, legend entries) recur from figure to figure.
:class:`ReportCanvas` draws a string as matplotlib did up to 3.10: the whole line laid out and
rasterised by FreeType in one call, the bitmap placed at a whole pixel; text turned by a
multiple of 90 degrees (the y-axis labels) is that bitmap turned, pixel for pixel. It keeps the
bitmaps and the measured sizes of the strings it has met (by font object, size, resolution and
hinting), so a string recurring in a later figure costs one composite. In the report's figures
this takes 41 % off the drawing time (median of 10 interleaved cold runs).

The result looks the same as matplotlib's own drawing, with each string's ink in the same
amount, centred within about a pixel of where matplotlib centres it (whole-pixel placement:
up to 1.05 px in the tests, 1.4 px at worst at other subpixel positions); it is not
pixel-identical, since 3.11 places each glyph at a subpixel position. The measured sizes are matplotlib's, exactly.
This relies on matplotlib's private ``RendererAgg._prepare_font`` and
``_renderer.draw_text_image``, so it is used only on the matplotlib series it was checked
against (:data:`CHECKED_MATPLOTLIB`, compared with matplotlib's drawing in
``tests/test_report_canvas.py``). On any other version :class:`ReportCanvas` draws and measures
as :class:`~matplotlib.backends.backend_agg.FigureCanvasAgg` does; so it does, on every version,
for mathtext, TeX, text with font features or a language set, and text at angles other than
multiples of 90 degrees (agg would resample the turned bitmap).
"""

from __future__ import annotations

import functools
import os
from typing import Any

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg, get_hinting_flag

__all__ = ["ReportCanvas", "ReportRenderer", "CHECKED_MATPLOTLIB", "one_pass_text", "forget_strings"]

#: The matplotlib series (major, minor) whose private text API the one-pass drawing was checked on.
CHECKED_MATPLOTLIB = (3, 11)
#: How many strings (bitmap and size) are kept: a report's figures have a few hundred.
KEPT_STRINGS = 4096


def one_pass_text() -> bool:
    """Whether :class:`ReportRenderer` draws plain text in one FreeType pass with this
    matplotlib (the checked series, :data:`CHECKED_MATPLOTLIB`)."""
    return tuple(matplotlib.__version_info__[:2]) == CHECKED_MATPLOTLIB


def forget_strings() -> None:
    """Drop the kept strings (a timed run then lays out every string again; matplotlib's own
    font caches stay as they are)."""
    _kept_line.cache_clear()


@functools.lru_cache(maxsize=KEPT_STRINGS)
def _kept_line(font: Any, s: str, size: float, dpi: float, flags: Any, antialiased: bool) -> tuple[np.ndarray, ...]:
    """One line of text laid out and rasterised by FreeType in one call (its layout is most of
    the cost, so measuring and drawing share it).

    Returns the coverage bitmap (rows top down), then in pixels the width, height and descent
    (as ``RendererAgg`` measures them) and the bitmap's offset from the origin.
    """
    font.clear()
    font.set_size(size, dpi)
    font.set_text(s, 0.0, flags=flags)
    w, h = font.get_width_height()
    font.draw_glyphs_to_bitmap(antialiased=antialiased)
    # A copy: the font's buffer is reused by its next string. (Left writeable: draw_text_image
    # refuses read-only arrays; nothing writes to it.)
    image = np.array(font.get_image())
    xo, yo = font.get_bitmap_offset()
    return image, w / 64.0, h / 64.0, font.get_descent() / 64.0, xo / 64.0, yo / 64.0


# A forked child gets new font objects from matplotlib: the kept strings would never match again.
os.register_at_fork(after_in_child=forget_strings)

#: (cos, sin) of 0, 1, 2 and 3 quarter turns.
_QUARTER_TURNS = ((1, 0), (0, 1), (-1, 0), (0, -1))


def _quarter_turns(angle: float) -> int | None:
    """``angle`` (degrees) as a whole number of quarter turns in 0..3, or None."""
    turns = float(angle) / 90.0
    return int(round(turns)) % 4 if turns == round(turns) else None


def _plain(mtext: Any) -> bool:
    """Text without OpenType features or a language (what the one-pass layout supports)."""
    return mtext is None or all(getattr(mtext, name, lambda: None)() is None
                                for name in ("get_fontfeatures", "get_language"))


class ReportRenderer(RendererAgg):
    """``RendererAgg`` drawing and measuring plain text one whole string at a time, reusing
    strings across renderers (see the module text)."""

    def draw_text(self, gc: Any, x: float, y: float, s: str, prop: Any, angle: float,
                  ismath: bool | str = False, mtext: Any = None) -> None:
        """Draw ``s`` at ``(x, y)`` (pixels, y down, the baseline's start), rotated by ``angle``
        degrees, as matplotlib's ``RendererAgg.draw_text`` up to 3.10."""
        if ismath or not one_pass_text() or not _plain(mtext):
            return super().draw_text(gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)
        turns = _quarter_turns(angle)
        if turns is None:  # agg would resample the turned bitmap: matplotlib's drawing is sharper
            return super().draw_text(gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)
        image, _, _, descent, xo, yo = self._line(s, prop, bool(gc.get_antialiased()))
        # The unturned bitmap spans u in [xo, xo + w] along the baseline and v in [v0, v0 + h]
        # across it (matplotlib <= 3.10's placement at angle 0). Turned about the text's origin,
        # a corner (u, v) lands at (x + u cos - v sin, y - u sin - v cos) (pixels, y down); the
        # turned bitmap is drawn from the lower left of the four.
        h, w = image.shape
        cos, sin = _QUARTER_TURNS[turns]
        v0 = yo - descent - 1.0
        corners = [(u, v) for u in (xo, xo + w) for v in (v0, v0 + h)]
        left = min(x + u * cos - v * sin for u, v in corners)
        bottom = max(y - u * sin - v * cos for u, v in corners)
        turned = np.ascontiguousarray(np.rot90(image, turns))
        self._renderer.draw_text_image(turned, round(left), round(bottom), 0.0, gc)

    def get_text_width_height_descent(self, s: str, prop: Any, ismath: bool | str) -> tuple[float, float, float]:
        """Width, height and descent of ``s`` (pixels), as ``RendererAgg`` measures them."""
        if ismath or not one_pass_text():
            return super().get_text_width_height_descent(s, prop, ismath)
        return self._line(s, prop, bool(matplotlib.rcParams["text.antialiased"]))[1:4]

    def _line(self, s: str, prop: Any, antialiased: bool) -> tuple[np.ndarray, ...]:
        """:func:`_kept_line` of ``s`` in the font (and fallback fonts) ``prop`` selects, at this dpi."""
        return _kept_line(self._prepare_font(prop), s, prop.get_size_in_points(), self.dpi, get_hinting_flag(), antialiased)


class ReportCanvas(FigureCanvasAgg):
    """``FigureCanvasAgg`` whose renderer is a :class:`ReportRenderer`.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        The figure to draw (it becomes the figure's canvas, as with any canvas).
    """

    def get_renderer(self) -> ReportRenderer:
        """The canvas's renderer, rebuilt when the figure's pixel size or dpi changes."""
        w, h = self.get_width_height(physical=True)
        key = w, h, self.figure.dpi
        if self._lastKey != key:
            self.renderer = ReportRenderer(w, h, self.figure.dpi)
            self._lastKey = key
        return self.renderer
