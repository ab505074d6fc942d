"""Admittance figures: the equivalents of the paper's Fig. 4 and Fig. 5 (matplotlib, Agg).

Every function returns a :class:`matplotlib.figure.Figure` built with the object-oriented API
(no pyplot state, no display needed); :func:`save_png` writes one to disk.
"""

from __future__ import annotations

import os
import pathlib
from typing import Any, Sequence

import numpy
from matplotlib.figure import Figure

from trilayer.runtime.report.axes import bode_axes, lean_ticks
from trilayer.runtime.model import admittance, identification
from trilayer.runtime.model.params import Parameters, paper
from trilayer.runtime.paper.tables import eq11
from trilayer.runtime.qft.interval import IntervalTF

__all__ = ["fig4", "fig5", "interval_envelope", "save_png", "DEFAULT_OMEGA"]

#: Frequencies of both figures, rad/s.
DEFAULT_OMEGA = numpy.logspace(-2, 4, 301)


def _db(y: numpy.ndarray) -> numpy.ndarray:
    return 20 * numpy.log10(numpy.abs(y))


def fig4(p: Parameters | None = None, n_terms: Sequence[int] = (2, 3, 4),
         omega: Any = None) -> Figure:
    """Fig. 4: Bode plot of the exact admittance, Eq. (8), and its series truncations, Eq. (9).

    Parameters
    ----------
    p : Parameters, optional
        default Table 1 (:func:`trilayer.runtime.model.params.paper`).
    n_terms : sequence of int
        truncation orders to draw.
    omega : array_like, optional
        frequencies, rad/s (default :data:`DEFAULT_OMEGA`).

    Returns
    -------
    matplotlib.figure.Figure
        two axes (magnitude, phase), each with ``1 + len(n_terms)`` lines.
    """
    p = paper() if p is None else p
    w = DEFAULT_OMEGA if omega is None else numpy.asarray(omega, dtype=float)
    fig = Figure(figsize=(7, 6))
    mag, phase = bode_axes(fig, "|Y| (dB re 1 A/V)", "phase of Y (deg)")
    curves = [("infinite-dimensional, Eq. (8)", admittance.exact_response(p, w), "k-")]
    curves += [(f"{n} terms, Eq. (9)", admittance.series_response(p, n, w), "--")
               for n in n_terms]
    for label, y, style in curves:
        mag.plot(w, _db(y), style, label=label)
        phase.plot(w, numpy.degrees(numpy.angle(y)), style, label=label)
    mag.legend(loc="upper left", fontsize="small")
    fig.suptitle("Admittance: infinite-dimensional model vs series truncations (Fig. 4);\n"
                 "the truncations part from it at high frequency", fontsize="medium")
    return lean_ticks(fig)


def _rectangle_ranges(corners: numpy.ndarray) -> tuple[numpy.ndarray, ...]:
    """Modulus and argument ranges of axis-parallel rectangles (corners (4, n)) that do not
    contain the origin: min |z| (distance to the rectangle), max |z| (a corner), and the
    argument range (radians) as the corners' arguments around the centre's."""
    re_lo, re_hi = corners[0].real, corners[2].real
    im_lo, im_hi = corners[0].imag, corners[2].imag
    near = numpy.hypot(numpy.clip(0.0, re_lo, re_hi), numpy.clip(0.0, im_lo, im_hi))
    far = numpy.abs(corners).max(axis=0)
    centre = corners.mean(axis=0)
    rel = numpy.angle(corners / centre)
    mid = numpy.angle(centre)
    return near, far, mid + rel.min(axis=0), mid + rel.max(axis=0)


def interval_envelope(interval: IntervalTF, omega: Any) -> dict[str, numpy.ndarray]:
    """Exact Bode envelope of an interval transfer function.

    Numerator and denominator take their values independently in their Kharitonov rectangles
    ``R_N``, ``R_D`` (:meth:`IntervalTF.rectangles`), so at each frequency ``|N/D|`` ranges over
    ``[min|R_N| / max|R_D|, max|R_N| / min|R_D|]`` and ``arg(N/D)`` over
    ``[min arg R_N - max arg R_D, max arg R_N - min arg R_D]``; the extremes of a rectangle are
    its distance to the origin, a corner's modulus, and its corners' arguments.

    Parameters
    ----------
    interval : IntervalTF
    omega : array_like, shape (n_omega,)
        rad/s, ``>= 0``.

    Returns
    -------
    dict
        ``mag_lo``, ``mag_hi`` (A/V) and ``phase_lo``, ``phase_hi`` (deg), shape (n_omega,).

    Raises
    ------
    ValueError
        Where a rectangle contains the origin (the numerator can vanish: no phase envelope;
        the denominator can vanish: members with poles on the imaginary axis).
    """
    num, den = interval.rectangles(numpy.asarray(omega, dtype=float))
    n_near, n_far, n_lo, n_hi = _rectangle_ranges(num)
    d_near, d_far, d_lo, d_hi = _rectangle_ranges(den)
    if numpy.any(n_near == 0) or numpy.any(d_near == 0):
        raise ValueError("interval: a numerator or denominator value set contains 0 at some omega; "
                         "its Bode envelope is unbounded there")
    phase_lo, phase_hi = numpy.degrees(n_lo - d_hi), numpy.degrees(n_hi - d_lo)
    shift = 360.0 * numpy.round((phase_lo + phase_hi) / 720.0)  # the midpoint in [-180, 180]
    return {"mag_lo": n_near / d_far, "mag_hi": n_far / d_near,
            "phase_lo": phase_lo - shift, "phase_hi": phase_hi - shift}


def fig5(p: Parameters | None = None, result: identification.GolubevResult | None = None,
         omega: Any = None) -> Figure:
    """Fig. 5: Bode envelope of the interval third-order admittance vs the exact model.

    Draws the envelope of the computed interval family (:func:`identification.golubev`), the
    envelope of Eq. (11) as printed, the range of the individual fitted third-order models
    (showing how much the coefficient-wise hull over-bounds them), the exact admittance at the
    nominal parameters and its extremes over the parameter box (the members of ``result``).

    Parameters
    ----------
    p : Parameters, optional
        nominal parameters (default Table 1).
    result : GolubevResult, optional
        a computed Golubev model (default ``identification.golubev(p)``).
    omega : array_like, optional
        frequencies, rad/s (default :data:`DEFAULT_OMEGA`).

    Returns
    -------
    matplotlib.figure.Figure
        two axes (magnitude, phase), each with the computed interval model's edges (two
        dash-dotted lines), two filled bands (Eq. 11 as printed, the fitted models) and three
        lines (exact nominal, exact box minimum and maximum).
    """
    p = paper() if p is None else p
    result = identification.golubev(p) if result is None else result
    w = DEFAULT_OMEGA if omega is None else numpy.asarray(omega, dtype=float)
    fig = Figure(figsize=(7, 6))
    mag, phase = bode_axes(fig, "|Y| (dB re 1 A/V)", "phase of Y (deg)")
    # the computed interval model's envelope is wide: its edges only (a fill would hide the
    # curves inside it); Eq. (11) as printed is a light band
    env = interval_envelope(result.interval, w)
    for ax, lo, hi in ((mag, _db(env["mag_lo"]), _db(env["mag_hi"])), (phase, env["phase_lo"], env["phase_hi"])):
        ax.plot(w, lo, "-.", color="tab:blue", lw=1.2, label="computed interval model (Golubev procedure): edges")
        ax.plot(w, hi, "-.", color="tab:blue", lw=1.2)
    env = interval_envelope(eq11(), w)
    mag.fill_between(w, _db(env["mag_lo"]), _db(env["mag_hi"]), color="tab:orange", alpha=0.3, lw=0,
                     label="Eq. (11) as printed")
    phase.fill_between(w, env["phase_lo"], env["phase_hi"], color="tab:orange", alpha=0.3, lw=0,
                       label="Eq. (11) as printed")
    # the fitted third-order models themselves: the hull above contains them and much more
    fitted = IntervalTF.response(w, numpy.concatenate([result.coefficients[:, :3],
                                                       numpy.zeros((len(result.signals), 1))], 1),
                                 numpy.concatenate([numpy.ones((len(result.signals), 1)),
                                                    result.coefficients[:, 3:]], 1))
    mag.fill_between(w, _db(numpy.abs(fitted).min(axis=0)), _db(numpy.abs(fitted).max(axis=0)),
                     color="tab:green", alpha=0.45, label="the fitted third-order models")
    angles = numpy.degrees(numpy.angle(fitted))
    phase.fill_between(w, angles.min(axis=0), angles.max(axis=0), color="tab:green", alpha=0.45,
                       label="the fitted third-order models")
    members = numpy.stack([admittance.exact_response(m, w) for m in result.members])
    nominal = admittance.exact_response(p, w)
    for ax, f in ((mag, lambda y: _db(y)), (phase, lambda y: numpy.degrees(numpy.angle(y)))):
        values = f(members)
        ax.plot(w, f(nominal), "k-", label="Eq. (8), nominal")
        ax.plot(w, values.min(axis=0), "k:", label="Eq. (8), parameter box")
        ax.plot(w, values.max(axis=0), "k:")
    mag.legend(loc="lower right", fontsize="small")
    fig.suptitle("Interval third-order admittance vs the infinite-dimensional model (Fig. 5):\n"
                 "an interval model is right where its band covers the dotted box range", fontsize="medium")
    return lean_ticks(fig)


def save_png(fig: Figure, path: str | os.PathLike, dpi: int = 150) -> pathlib.Path:
    """Write ``fig`` as PNG.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or os.PathLike
        destination; missing folders are created.
    dpi : int
        resolution.

    Returns
    -------
    pathlib.Path
    """
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png", dpi=dpi)
    return path
