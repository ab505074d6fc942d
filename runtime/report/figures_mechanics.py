"""Figures of the mechanical model (paper Fig. 9, 10 and 12) as matplotlib Figures.

Every function builds a :class:`matplotlib.figure.Figure` without pyplot (no global state, no
display needed), so callers save it with ``fig.savefig(path)``.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy
from matplotlib.figure import Figure

from trilayer.runtime.report.axes import bode_axes, lean_ticks
from trilayer.runtime.model import fem, plant
from trilayer.runtime.model.params import Parameters

__all__ = ["mode_shapes", "bode_voltage_to_tip", "bode_tip_masses", "fig10_admittances"]

_DEFAULT_OMEGA = numpy.logspace(-2, 4.5, 600)


def _plot_bode(mag: Any, phase: Any, omega: numpy.ndarray, response: numpy.ndarray,
               label: str) -> None:
    mag.plot(omega, 20 * numpy.log10(numpy.abs(response)), label=label)
    phase.plot(omega, numpy.degrees(numpy.unwrap(numpy.angle(response))), label=label)


def mode_shapes(p: Parameters, n_modes: int = 5, n_elements: int = 6,
                points_per_element: int = 40) -> Figure:
    """Fig. 9: the lowest mode shapes, interpolated inside the elements with the Hermite functions.

    Parameters
    ----------
    p : Parameters
    n_modes : int, optional
        modes to draw (the paper shows five).
    n_elements : int, optional
        FEM elements (six in the paper).
    points_per_element : int, optional
        evaluation points per element.

    Returns
    -------
    matplotlib.figure.Figure
        each mode scaled to a maximum deflection of 1; the legend gives its frequency.
    """
    model = fem.from_parameters(p, n_elements=n_elements, n_modes=n_modes)
    x = numpy.linspace(0.0, p.length, n_elements * points_per_element + 1)
    phi = model.shape_at(x)                                   # (n_x, n_modes)
    phi = phi / numpy.max(numpy.abs(phi), axis=0)
    fig = Figure(figsize=(8.0, 4.0))
    ax = fig.subplots()
    fig.subplots_adjust(left=0.1, right=0.7, bottom=0.13, top=0.9)
    for j in range(n_modes):
        ax.plot(1e3 * x, phi[:, j], label=f"mode {j + 1}: {model.frequencies[j]:.4g} Hz")
    nodes = numpy.linspace(0.0, p.length, n_elements + 1)
    ax.plot(1e3 * nodes, numpy.zeros_like(nodes), "k|", markersize=10, label="nodes")
    ax.axhline(0.0, color="k", linewidth=0.5)
    ax.set_xlabel("position along the actuator x (mm)")
    ax.set_ylabel("deflection / its maximum (-)")
    ax.set_title(f"First {n_modes} mode shapes ({n_elements} Hermite elements): mode j has j - 1 "
                 "nodes", fontsize="medium", y=1.0, pad=4)
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    return lean_ticks(fig)


def fig10_admittances(p: Parameters, golubev: Any) -> tuple[tuple[str, Any], ...]:
    """The admittances Fig. 10 compares, with their legend entries.

    Parameters
    ----------
    p : Parameters
    golubev : GolubevResult
        the computed interval model (:func:`trilayer.runtime.model.identification.golubev`).

    Returns
    -------
    tuple of (label, admittance)
        the exact Eq. (8), the 3-term series Eq. (10) and the midpoint of the computed interval
        third-order model.
    """
    from trilayer.runtime.model import admittance

    return (("exact admittance, Eq. (8)", "exact"),
            ("3-term series, Eq. (10)", admittance.series(p, 3)),
            ("third-order interval model (computed), midpoint", golubev.interval.nominal()))


def bode_voltage_to_tip(p: Parameters, omega: Sequence[float] | None = None,
                        admittances: Sequence[Any] = ("exact",), tip_mass: float = 0.0,
                        n_elements: int = 6) -> Figure:
    """Fig. 10: Bode plot of input voltage to tip displacement (mm/V).

    Parameters
    ----------
    p : Parameters
    omega : array_like, optional
        rad/s (default 1e-2 .. 10^4.5).
    admittances : sequence, optional
        admittances to compare: ``"exact"`` and/or ``control.TransferFunction`` objects, each
        optionally as a ``(label, admittance)`` pair (the legend entry).
    tip_mass : float, optional
        kg.
    n_elements : int, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    w = _DEFAULT_OMEGA if omega is None else numpy.asarray(omega, dtype=float)
    fig = Figure(figsize=(6.4, 5.6))
    mag, phase = bode_axes(fig, "|tip displacement / V| (dB re 1 mm/V)", "phase (deg)")
    for k, item in enumerate(admittances):
        label, Y = item if isinstance(item, tuple) else (None, item)
        act = plant.actuator(p, tip_mass=tip_mass, admittance=Y, n_elements=n_elements,
                             units="mm")
        if label is None:
            label = ("exact admittance (Eq. 8)" if isinstance(Y, str)
                     else f"rational admittance of order {len(Y.den[0][0]) - 1}")
        _plot_bode(mag, phase, w, act.response(w), label)
    mag.set_title(f"Voltage to tip displacement (tip mass {1e6 * tip_mass:g} mg):\nthe models agree "
                  "up to the first resonance", fontsize="medium", y=1.0, pad=4)
    mag.legend(loc="lower left", fontsize="small")
    return lean_ticks(fig)


def bode_tip_masses(p: Parameters, tip_masses: Sequence[float] = (0.0, 10e-6, 30e-6, 40e-6),
                    omega: Sequence[float] | None = None, admittance: Any = "exact",
                    n_elements: int = 6) -> Figure:
    """Fig. 12: Bode plots of voltage to tip displacement for several tip masses.

    Parameters
    ----------
    p : Parameters
    tip_masses : sequence of float, optional
        kg (the paper: 0, 10, 30, 40 mg).
    omega : array_like, optional
        rad/s.
    admittance : "exact" or control.TransferFunction, optional
    n_elements : int, optional

    Returns
    -------
    matplotlib.figure.Figure
        the legend gives each fundamental frequency.
    """
    w = _DEFAULT_OMEGA if omega is None else numpy.asarray(omega, dtype=float)
    masses = numpy.asarray(tip_masses, dtype=float)
    fam = plant.family(p, admittance, masses, n_elements, units="mm")
    R = fam.response(w)
    fig = Figure(figsize=(6.4, 5.6))
    mag, phase = bode_axes(fig, "|tip displacement / V| (dB re 1 mm/V)", "phase (deg)")
    for i, m in enumerate(masses):
        f1 = fam.beam.frequencies[0, i]
        _plot_bode(mag, phase, w, R[i], f"{1e6 * m:g} mg (f1 = {f1:.4g} Hz)")
    mag.set_title("Voltage to tip displacement for several tip masses: the resonance moves down",
                  fontsize="medium", y=1.0, pad=4)
    mag.legend(loc="lower left", fontsize="small")
    return lean_ticks(fig)
