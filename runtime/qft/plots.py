"""Plots of QFT designs: Nichols charts (templates, bounds, the nominal loop) and family checks.

Every Nichols function draws on a given ``ax`` (or a new figure) and returns ``(fig, ax)``. Axes
are open-loop phase in degrees (x) and magnitude in dB (y). The Nichols grid is a few
closed-loop magnitude contours (M-contours, :func:`add_nichols_grid`), each labelled once at a
fixed spot (its right-most visible point), and the critical point (-180 deg, 0 dB).

Bounds are drawn as curves from their interval ends (:attr:`~trilayer.runtime.qft.horowitz.Bound.intervals`),
exact at every grid phase: solid where the nominal loop must lie on or above the curve (the
lower end of an allowed interval), dashed where it must lie on or below it (the upper end), one
colour per frequency with the frequency written at the curve. Multi-valued bounds (several
allowed intervals per phase) give several curves of the same colour.

Families are drawn as envelopes: the band between the member-wise minimum and maximum at each
time or frequency point (one ``fill_between``), plus a few highlighted members (the worst member
for the spec at hand, the nominal when given), never one line per member. Legends sit at fixed
positions (never matplotlib's "best" location, whose search over thousands of vertices dominated the rendering
time).

The functions live in three modules, re-exported here: :mod:`~trilayer.runtime.qft.nichols_chart`
(axes, grid, critical point, label placement, legend proxies),
:mod:`~trilayer.runtime.qft.nichols_plots` (templates, bounds, loops, the design chart) and
:mod:`~trilayer.runtime.qft.family_plots` (time responses and frequency checks of a family).
"""

from __future__ import annotations

from .family_plots import plot_frequency_check, plot_time_family, worst_time_member  # noqa: F401
from .nichols_chart import LABEL_FONTSIZE, M_CONTOURS_DB  # noqa: F401  (the chart constants, as before)
from .nichols_chart import add_nichols_grid, legend_proxy, mark_critical_point, nichols_axes, place_label  # noqa: F401
from .nichols_plots import (bound_segments, plot_bounds, plot_loop, plot_member_loops, plot_nichols,  # noqa: F401
                            plot_templates)

#: Nothing of its own: the names are exported by the three modules above (``qft.MODULES``); this
#: module keeps ``trilayer.runtime.qft.plots.<name>`` working as before the split.
__all__: list[str] = []
