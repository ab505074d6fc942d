"""Figures of the actuator's robust-control problem (the paper's Figs. 15-29, for any design).

:func:`figures` returns ``{name: matplotlib.figure.Figure}`` (no pyplot state: save them with
``fig.savefig``). Names: ``templates`` (Fig. 15), then per design ``<design>_nichols``
(Fig. 16), ``<design>_step`` (17), ``<design>_tracking_frequency`` (18),
``<design>_input_disturbance`` (19-20), ``<design>_disturbance_effort`` (21),
``<design>_sines`` (22-25: reference and output, error, voltage, current) and
``<design>_square`` (26-29).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from trilayer.runtime.paper import actuator_control as ac
from trilayer.runtime import qft
from trilayer.runtime.report.axes import lean_ticks

__all__ = ["figures", "caption", "CAPTIONS", "templates_figure", "nichols_bounds", "nichols_figure", "step_figure",
           "tracking_frequency_figure", "disturbance_figure", "disturbance_effort_figure",
           "signal_figure"]

#: Frequencies of the template figure, rad/s.
TEMPLATE_OMEGA = (0.1, 1.0, 2.0 * np.pi, 20.0, 30.0, 60.0, 100.0, 1e3)
#: The Nichols figure shows the bound of every ``NICHOLS_EVERY``-th design frequency (8 of 120).
NICHOLS_EVERY = 15
#: The design frequencies whose bounds the Nichols figure shows, rad/s.
NICHOLS_OMEGA = ac.DESIGN_OMEGA[::NICHOLS_EVERY]
#: Positions (in the shown frequencies) of the loop templates drawn on the Nichols figure.
NICHOLS_TEMPLATES = (1, 3, 5)


#: What to look at in each kind of figure (the report's captions end with it).
CAPTIONS = {
    "templates": "Look at how each template's size and shape change with frequency: the plant "
                 "uncertainty the loop must tolerate there (outline of every member, + the nominal).",
    "nichols": "Look at each coloured square on the nominal loop: it must lie on the allowed side "
               "of the bound of its colour (on or above a solid curve, on or below a dashed one). "
               "The shaded region is where the loops of all members go; the outlined templates show "
               "the family around the nominal at three design frequencies.",
    "step": "Look at whether the shaded range of all members and the worst member (red) stay "
            "inside the dashed tolerance.",
    "tracking_frequency": "Look at whether the shaded range of |F T| over the family stays between "
                          "B_L (dotted) and B_U (dashed); x marks the worst member's worst point.",
    "input_disturbance": "Look at how much smaller the controlled range (left, blue) is than the "
                         "uncontrolled one (orange); the right panel zooms on the controlled response.",
    "disturbance_effort": "Look at the peak control voltage: what the amplifier must deliver to reject "
                          "the disturbance.",
    "sines": "Look at the tracking error (top right), then at the voltage and current the actuator "
             "needs for it (bottom).",
    "square": "Look at the tracking error at each edge of the square wave (top right), then at the "
              "voltage and current peaks at the edges (bottom).",
}


def caption(name: str) -> str:
    """The "what to look at" sentence of a figure named as by :func:`figures`.

    Parameters
    ----------
    name : str
        ``templates`` or ``<design>_<kind>``.

    Returns
    -------
    str
        empty when the kind has none.
    """
    return next((text for kind, text in CAPTIONS.items() if name == kind or name.endswith(f"_{kind}")), "")


def _nichols_xy(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Phase in (-360, 0] deg and magnitude in dB (elementwise)."""
    ph = np.rad2deg(np.angle(values))
    ph = np.where(ph > 0, ph - 360.0, ph)
    return ph, 20 * np.log10(np.abs(values))


def _one_per_cell(x: np.ndarray, y: np.ndarray, span: tuple[float, float],
                  cells: int = 2000) -> np.ndarray:
    """Indices of one point (the first) per cell of a ``cells x cells`` grid over ``span``.

    A cell is 1/2000 of the axis ranges, well below a pixel of the figure: the outline of the
    kept points is the outline of the cloud at the figure's resolution, at a fraction of the
    cost (the design templates hold many near-coincident members).
    """
    ix = np.floor(x / (span[0] / cells)).astype(np.int64)
    iy = np.floor(y / (span[1] / cells)).astype(np.int64)
    _, first = np.unique(ix * (4 * cells + 1) + iy, return_index=True)
    return np.sort(first)


def templates_figure(prob: ac.ControlProblem) -> Figure:
    """Plant templates of the design sampling on the Nichols chart (Fig. 15).

    Each template is its outline (:func:`trilayer.runtime.qft.templates.nichols_boundary` of
    the members, one per sub-pixel cell, :func:`_one_per_cell`) over its rasterized point cloud
    of all members, labelled with its frequency; ``+`` marks the nominal plant.
    """
    fig = Figure(figsize=(8.5, 5.5))
    ax = fig.subplots()
    fig.subplots_adjust(left=0.09, right=0.74, bottom=0.1, top=0.88)
    w = np.asarray(TEMPLATE_OMEGA)
    pts = prob.design_family.response(w)
    nom = prob.nominal.response(w)[0]
    ph, mag = _nichols_xy(pts)
    php, magp = _nichols_xy(nom)
    span = (np.ptp(ph), np.ptp(mag))
    for k, om in enumerate(w):
        color = f"C{k % 10}"
        ax.scatter(ph[:, k], mag[:, k], s=1, color=color, alpha=0.3, lw=0, rasterized=True)
        keep = _one_per_cell(ph[:, k], mag[:, k], span)
        ring = keep[qft.templates.nichols_boundary(ph[keep, k], mag[keep, k])]
        ring = np.r_[ring, ring[:1]]
        ax.plot(ph[ring, k], mag[ring, k], "-", color=color, lw=1.2, label=f"{om:.3g} rad/s")
    ax.plot(php, magp, "k+", ms=8, ls="", label="nominal plant")
    ax.set_xlabel("open-loop phase (deg)")
    ax.set_ylabel("plant magnitude |P| (dB re 1 mm/V)")
    ax.set_title(f"Plant templates: outlines of {prob.design_family.n_plants} members (Eq. 11 "
                 "vertices x tip masses 0..30 mg)\nper frequency; + nominal", fontsize="medium", y=1.0, pad=4)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", title="template at", loc="upper left", bbox_to_anchor=(1.02, 1.0),
              borderaxespad=0.0)
    return lean_ticks(fig)


def nichols_bounds(prob: ac.ControlProblem) -> Any:
    """The design bounds the Nichols figure shows: :func:`ac.design_bounds` at
    :data:`NICHOLS_OMEGA` only (bounds are computed per frequency, so these equal the
    corresponding bounds of the whole design set to rounding, at 1/15 of its cost)."""
    return ac.design_bounds(prob, NICHOLS_OMEGA)


def nichols_figure(prob: ac.ControlProblem, design: ac.Design, bset: Any = None) -> Figure:
    """Bounds, the nominal loop ``G P0``, loop templates and the family's loops (Fig. 16).

    :func:`trilayer.runtime.qft.plot_nichols` with the combined bounds at :data:`NICHOLS_OMEGA`
    (every :data:`NICHOLS_EVERY`-th design frequency; ``bset`` is any BoundSet that holds them,
    default :func:`nichols_bounds`), the design frequencies marked on the loop, the loop
    templates at :data:`NICHOLS_TEMPLATES` and the region swept by the loops of every member of
    the dense sampling.
    """
    bset = nichols_bounds(prob) if bset is None else bset
    fig = Figure(figsize=(9.5, 6.5))
    ax = fig.subplots()
    fig.subplots_adjust(left=0.08, right=0.69, bottom=0.09, top=0.89)
    shown = list(NICHOLS_OMEGA)
    w = np.geomspace(1e-3, 1e6, 1500)
    g = design.controller.at_omega(w)
    loop = prob.nominal.response(w)[0] * g
    tw = np.array([shown[i] for i in NICHOLS_TEMPLATES])
    template = qft.response_template(prob.design_family.response(tw), prob.nominal.response(tw)[0], tw)
    wm = w[::4]  # the family's loops on a coarser grid (densified per raster cell when drawn)
    members = prob.family.response(wm) * g[::4]
    qft.plot_nichols(bset, loop, w, frequencies=shown, template=template, template_omega=tw,
                     members=(members, wm), mag_range_db=(-80.0, 120.0), ax=ax,
                     loop_label=f"nominal loop G P0 ({design.name})")
    ax.set_title(f"{design.name}: bounds at every {NICHOLS_EVERY}th design frequency, the nominal loop "
                 "and the family\n(each coloured square must lie on the allowed side of the bound "
                 "of its colour)", fontsize="medium", y=1.0, pad=4)
    return lean_ticks(fig)


def step_figure(prob: ac.ControlProblem, ev: ac.Evaluation) -> Figure:
    """Unit step responses of the family: range, worst member and tolerance (Fig. 17)."""
    res = ev.check.responses["step"]
    lower, upper = qft.step_envelope(res.time, prob.step_spec)
    return lean_ticks(qft.plot_time_family(res, "output", lower, upper, ylabel="tip displacement y (mm)",
                                title=f"{ev.design.name}: 1 mm step, range of all "
                                      f"{res.output.shape[0]} members against the tolerance",
                                legend_loc=_right_corner(res.output)))


def tracking_frequency_figure(prob: ac.ControlProblem, ev: ac.Evaluation) -> Figure:
    """``|F T|`` of the family against ``B_L`` and ``B_U`` (Fig. 18), with the nominal."""
    w = ev.tracking.omega
    d = ev.design
    loop = prob.nominal.response(w)[0] * d.controller.at_omega(w)
    nominal = np.abs(d.prefilter.at_omega(w) * loop / (1 + loop))
    fig = qft.plot_frequency_check(ev.tracking, nominal=nominal, legend_loc="lower left")
    ax = fig.axes[0]
    ax.set_ylabel("|F L/(1+L)| (dB)")
    ax.set_title(f"{d.name}: closed-loop tracking response with prefilter against B_L and B_U", y=1.0, pad=4)
    ax.set_ylim(-60, 10)
    return lean_ticks(fig)


def _right_corner(data: np.ndarray) -> str:
    """``"lower right"`` when the last quarter of the family's range sits in the upper half of
    the data range, else ``"upper right"``: a fixed rule (two reductions), not a search."""
    lo, hi = data.min(), data.max()
    tail = data[:, -max(1, data.shape[1] // 4):]
    return "lower right" if tail.min() > lo + 0.5 * (hi - lo) else "upper right"


def _band(ax: Any, res: Any, color: str, label: str, style: str = "-") -> None:
    """The member range of ``res.output`` and its edges (member-wise min/max per time)."""
    lo, hi = res.output.min(axis=0), res.output.max(axis=0)
    ax.fill_between(res.time, lo, hi, color=color, alpha=0.25, lw=0, label=label)
    ax.plot(res.time, lo, style, color=color, lw=0.8)
    ax.plot(res.time, hi, style, color=color, lw=0.8)


def disturbance_figure(ev: ac.Evaluation) -> Figure:
    """Output after a 1 V step at the plant input: uncontrolled vs controlled ranges, and the
    controlled response alone (Figs. 19-20)."""
    fig = Figure(figsize=(11, 4.5))
    ax, zoom = fig.subplots(1, 2)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.12, top=0.88, wspace=0.25)
    ctl = ev.check.responses["input_disturbance_step"]
    unc = ev.uncontrolled
    m = ctl.output.shape[0]
    _band(ax, unc, "C1", f"uncontrolled: range of {unc.output.shape[0]} members", "--")
    _band(ax, ctl, "C0", f"controlled ({ev.design.name}): range of {m} members")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("tip displacement y (mm)")
    ax.set_title("1 V step at the plant input: feedback shrinks the deflection", y=1.0, pad=4)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize="small")
    qft.plot_time_family(ctl, "output", ax=zoom, ylabel="tip displacement y (mm)",
                         title=f"controlled ({ev.design.name}), zoomed",
                         legend_loc=_right_corner(ctl.output))
    return lean_ticks(fig)


def disturbance_effort_figure(ev: ac.Evaluation) -> Figure:
    """Control voltage after the input-disturbance step (Fig. 21)."""
    res = ev.check.responses["input_disturbance_step"]
    return lean_ticks(qft.plot_time_family(res, "control",
                                ylabel="control voltage u (V)",
                                title=f"{ev.design.name}: control effort after a 1 V input "
                                      "disturbance step\n(range and largest member)",
                                legend_loc=_right_corner(res.control)))


def signal_figure(ev: ac.Evaluation, name: str, reference: Any, title: str) -> Figure:
    """Tracking of a test signal: output vs reference, error, voltage, current (Figs. 22-29)."""
    res = ev.check.responses[name]
    fig = Figure(figsize=(11, 7.5))
    axes = fig.subplots(2, 2, sharex=True)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.12, top=0.9, wspace=0.25, hspace=0.2)
    t = res.time
    panels = (("output", "output y and reference r", "tip displacement y (mm)"),
              ("error", "tracking error", "error r - y (mm)"),
              ("control", "control voltage", "voltage u (V)"),
              ("extra_1", "actuator current", "current I = Y u (A)"))
    for ax, (signal, text, ylabel) in zip(axes.flat, panels):
        qft.plot_time_family(res, signal, ax=ax, ylabel=ylabel, legend_loc=None)
        worst = next(ln for ln in ax.lines if ln.get_gid() == "worst_member")
        ax.set_title(f"{text}; red: {worst.get_label()}", fontsize="medium", y=1.0, pad=4)
    axes[0, 0].plot(t, reference(t), "k-", lw=1.0, label="reference r")
    axes[0, 0].set_xlabel("")
    axes[0, 1].set_xlabel("")
    fig.legend(handles=[Patch(color="C0", alpha=0.3, label=f"range of {res.output.shape[0]} members"),
                        Line2D([], [], color="C3", label="worst member (largest peak, index in the "
                                                          "panel title)"),
                        Line2D([], [], color="k", label="reference r")],
               loc="lower center", ncol=3, fontsize="small", frameon=False)
    fig.suptitle(f"{ev.design.name}: {title}, range of all {res.output.shape[0]} members")
    return lean_ticks(fig)


def figures(prob: ac.ControlProblem, designs: Mapping[str, ac.Design] | None,
            evaluations: Mapping[str, ac.Evaluation]) -> dict[str, Figure]:
    """All figures of the control problem for the given designs.

    Parameters
    ----------
    prob : ControlProblem
    designs : mapping name -> Design, optional
        (default: the designs of ``evaluations``).
    evaluations : mapping name -> Evaluation

    Returns
    -------
    dict of str to matplotlib.figure.Figure
    """
    if not evaluations:
        raise ValueError("evaluations must name at least one Evaluation")
    designs = {n: e.design for n, e in evaluations.items()} if designs is None else designs
    out = {"templates": templates_figure(prob)}
    bset = nichols_bounds(prob)
    for name, ev in evaluations.items():
        d = designs.get(name, ev.design)
        out[f"{name}_nichols"] = nichols_figure(prob, d, bset)
        out[f"{name}_step"] = step_figure(prob, ev)
        out[f"{name}_tracking_frequency"] = tracking_frequency_figure(prob, ev)
        out[f"{name}_input_disturbance"] = disturbance_figure(ev)
        out[f"{name}_disturbance_effort"] = disturbance_effort_figure(ev)
        out[f"{name}_sines"] = signal_figure(ev, "sines", ac.sine_reference,
                                             "R = sin(0.5 pi t) + sin(2 pi t) mm")
        out[f"{name}_square"] = signal_figure(ev, "square", ac.square_reference,
                                              "square wave +-1 mm, period 2 s")
    return out
