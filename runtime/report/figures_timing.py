"""CPU time of rendering every figure of ``trilayer reproduce`` (building + PNG at the report's dpi).

The heavy inputs (plant family, designs, evaluations, the Golubev model, the design bounds) are
computed once by :func:`figure_inputs` and are not timed; :func:`render_figures` then builds
each of the report's 20 figures exactly as :mod:`trilayer.runtime.report.reproduce` does and
writes it to an in-memory PNG the way :meth:`~trilayer.runtime.report.html.Report.figure` does,
timing each with :func:`time.process_time`. A bench case can call::

    inputs = figure_inputs(quick=True)        # minutes, untimed
    seconds = render_figures(inputs)          # {figure name: CPU s}, sum() for the total

Run ``python -m trilayer.runtime.report.figures_timing [--full] [--repeat N]`` for a table.
"""

from __future__ import annotations

import argparse
import gc
import time
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["figure_inputs", "figure_builders", "render_figures", "REPORT_DPI"]

#: Resolution of the report's PNG figures (:meth:`Report.figure`'s default).
REPORT_DPI = 110


def figure_inputs(quick: bool = True, p: Any = None) -> dict[str, Any]:
    """Everything the report's figures need, computed as ``reproduce`` computes it (untimed).

    Parameters
    ----------
    quick : bool
        The ``--quick`` sampling and design effort (else the full run's).
    p : Parameters, optional
        Model parameters (default: the paper's Table 1).

    Returns
    -------
    dict
        ``p``, ``prob``, ``designs``, ``evaluations``, ``golubev``, ``bset`` (the Nichols
        figure's bounds, :func:`~trilayer.runtime.report.figures_control.nichols_bounds`).
    """
    from trilayer.runtime.model import identification
    from trilayer.runtime.model.params import paper as paper_parameters
    from trilayer.runtime.paper import actuator_control as ac
    from trilayer.runtime.report import figures_control as fc
    from trilayer.runtime.report import reproduce as rp

    p = paper_parameters() if p is None else p
    prob = ac.problem(p, n_random=rp.QUICK_N_RANDOM if quick else rp.FULL_N_RANDOM)
    paper = ac.paper_design()
    evaluations = {"paper": ac.evaluate(prob, paper)}
    automatic = ac.automatic_design(prob, progress=lambda line: None)
    evaluations["automatic"] = ac.evaluate(prob, automatic)
    return {"p": p, "prob": prob, "designs": {"paper": paper, "automatic": automatic},
            "evaluations": evaluations, "golubev": identification.golubev(p),
            "bset": fc.nichols_bounds(prob)}


def figure_builders(inputs: Mapping[str, Any]) -> dict[str, Callable[[], Any]]:
    """One zero-argument builder per report figure, named as in ``report/figures/``.

    Parameters
    ----------
    inputs : mapping
        From :func:`figure_inputs`.

    Returns
    -------
    dict of str to callable
        The 5 model figures (``fig04_admittance`` ... ``fig12_tip_masses``), ``control_templates``
        and 7 ``control_<design>_<kind>`` figures per design: 20 for the two designs of a run.
    """
    from trilayer.runtime.paper import actuator_control as ac
    from trilayer.runtime.report import figures_admittance as fa
    from trilayer.runtime.report import figures_control as fc
    from trilayer.runtime.report import figures_mechanics as fm

    p, golubev = inputs["p"], inputs["golubev"]
    prob, designs, evs, bset = inputs["prob"], inputs["designs"], inputs["evaluations"], inputs["bset"]
    out: dict[str, Callable[[], Any]] = {
        "fig04_admittance": lambda: fa.fig4(p),
        "fig05_interval_admittance": lambda: fa.fig5(p, golubev),
        "fig09_mode_shapes": lambda: fm.mode_shapes(p),
        "fig10_voltage_to_tip": lambda: fm.bode_voltage_to_tip(
            p, admittances=fm.fig10_admittances(p, golubev)),
        "fig12_tip_masses": lambda: fm.bode_tip_masses(p),
        "control_templates": lambda: fc.templates_figure(prob),
    }
    for name, ev in evs.items():
        d = designs.get(name, ev.design)
        out |= {
            f"control_{name}_nichols": lambda d=d: fc.nichols_figure(prob, d, bset),
            f"control_{name}_step": lambda ev=ev: fc.step_figure(prob, ev),
            f"control_{name}_tracking_frequency": lambda ev=ev: fc.tracking_frequency_figure(prob, ev),
            f"control_{name}_input_disturbance": lambda ev=ev: fc.disturbance_figure(ev),
            f"control_{name}_disturbance_effort": lambda ev=ev: fc.disturbance_effort_figure(ev),
            f"control_{name}_sines": lambda ev=ev: fc.signal_figure(
                ev, "sines", ac.sine_reference, "R = sin(0.5 pi t) + sin(2 pi t) mm"),
            f"control_{name}_square": lambda ev=ev: fc.signal_figure(
                ev, "square", ac.square_reference, "square wave +-1 mm, period 2 s"),
        }
    return out


def render_figures(inputs: Mapping[str, Any], dpi: int = REPORT_DPI) -> dict[str, float]:
    """CPU seconds (:func:`time.process_time`) to build each figure and write it as PNG.

    The PNG is written as :meth:`Report.figure` writes it (:func:`~trilayer.runtime.report.html.figure_png`)
    into memory, starting with no string kept by the report's canvas
    (:func:`~trilayer.runtime.report.canvas.forget_strings`), as in a ``reproduce`` run
    (matplotlib's own font caches are warm after the first run). The inputs are frozen out of
    the garbage collector's generations while the figures are drawn (``gc.freeze``), as
    ``trilayer reproduce`` freezes the results of its earlier stages at every stage boundary.

    Parameters
    ----------
    inputs : mapping
        From :func:`figure_inputs`.
    dpi : int
        PNG resolution.

    Returns
    -------
    dict of str to float
        Per figure name; ``sum(...)`` is the total.
    """
    from trilayer.runtime.report.canvas import forget_strings
    from trilayer.runtime.report.html import figure_png

    seconds = {}
    forget_strings()
    gc.freeze()
    try:
        for name, build in figure_builders(inputs).items():
            t0 = time.process_time()
            fig = build()
            figure_png(fig, dpi)
            seconds[name] = time.process_time() - t0
    finally:
        gc.unfreeze()
    return seconds


def main(argv: list[str] | None = None) -> int:
    """Print the CPU time per figure and the total."""
    import matplotlib

    matplotlib.use("Agg")
    parser = argparse.ArgumentParser(prog="python -m trilayer.runtime.report.figures_timing")
    parser.add_argument("--full", action="store_true", help="the full run's sampling (default: --quick)")
    parser.add_argument("--repeat", type=int, default=1, help="render this many times, report the best")
    args = parser.parse_args(argv)
    inputs = figure_inputs(quick=not args.full)
    runs = [render_figures(inputs) for _ in range(max(1, args.repeat))]
    best = min(runs, key=lambda r: sum(r.values()))
    for name, s in best.items():
        print(f"{name:40s} {s:7.3f} CPU s")
    print(f"{'total (' + str(len(best)) + ' figures)':40s} {sum(best.values()):7.3f} CPU s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
