"""The report's "A controller one could build" part: hardware, the three designs side by side,
the cost-of-feedback frontier, and the honest lines of "At a glance".

:func:`compute` runs the stage (:mod:`trilayer.runtime.paper.buildable`), :func:`glance` adds
the absolute figures and verdicts to "At a glance", :func:`section` writes the section and the
``"buildable"`` and ``"frontier"`` entries of ``design.json``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from trilayer.runtime.model import hardware as _hardware
from trilayer.runtime.report.html import Report

__all__ = ["BuildableResults", "load_hardware", "compute", "glance", "section", "frontier_figure",
           "frontier_main"]


@dataclasses.dataclass(frozen=True)
class BuildableResults:
    """What the stage computed.

    Parameters
    ----------
    hardware : Hardware
    hardware_source : str
        where the limits came from.
    design : Design
        the buildable design.
    evaluations : Mapping[str, Evaluation]
        ``paper``, ``automatic`` (from the control stage) and ``buildable``.
    checks : Mapping[str, BuildableCheck]
        the hardware checks of each design.
    frontier : Frontier
    time_s : float
        CPU seconds of the stage.
    """

    hardware: Any
    hardware_source: str
    design: Any
    evaluations: Mapping[str, Any]
    checks: Mapping[str, Any]
    frontier: Any
    time_s: float


def load_hardware(params_file: str | os.PathLike | None) -> tuple[_hardware.Hardware, str]:
    """The hardware of a run: the ``[hardware]`` table of the parameter file, else the defaults.

    Parameters
    ----------
    params_file : str or os.PathLike or None

    Returns
    -------
    (Hardware, str)
        the limits and where they came from.
    """
    if params_file is None:
        return _hardware.default(), "the documented defaults (trilayer.runtime.model.hardware)"
    return _hardware.load(params_file), f"the [hardware] table of {params_file} (defaults for missing keys)"


def compute(control: Any, hw: _hardware.Hardware, source: str = "") -> BuildableResults:
    """The buildable design, the frontier and the hardware checks of all three designs.

    Parameters
    ----------
    control : ControlResults
        the control stage (problem, designs, evaluations).
    hw : Hardware
    source : str
        where ``hw`` came from.

    Returns
    -------
    BuildableResults
    """
    from trilayer.runtime.paper import actuator_control as ac
    from trilayer.runtime.paper import buildable as bd

    t0 = time.process_time()
    prob = control.problem
    found = bd.search(prob, hw)
    front = bd.frontier(prob, hw, found)
    design = bd.buildable_design(prob, hw, found)
    evaluations = dict(control.evaluations)
    evaluations["buildable"] = ac.evaluate(prob, design)
    designs = dict(control.designs)
    designs["buildable"] = design
    checks = {name: bd.check_buildable(prob, hw, designs[name], ev) for name, ev in evaluations.items()}
    return BuildableResults(hw, source, design, evaluations, checks, front, time.process_time() - t0)


def _failed(ev: Any) -> list[str]:
    return [k for k, v in ev.checks.items() if not v["passed"]]


def _glance_line(name: str, ev: Any, check: Any, unit: str) -> str:
    c = ev.cost
    peak_v = max(v for k, v in c.items() if k.startswith("peak_voltage_"))
    peak_i = max(v for k, v in c.items() if k.startswith("peak_current_"))
    failed = [k for k, v in check.checks.items() if not v["passed"]]
    verdict = "buildable" if check.passed else "NOT BUILDABLE (" + ", ".join(failed) + ")"
    return (f"{name}: |G(j1e4)| = {c['G_1e4']:.3g} and |G(j1e5)| = {c['G_1e5']:.3g} V/{unit}; noise "
            f"amplification max |G/(1+L)| = {c['noise_amplification']:.3g} V/{unit} = "
            f"{c['noise_amplification'] * (1e-3 if unit == 'mm' else 1e-6):.3g} V per um of sensor noise; peak voltage {peak_v:.3g} V "
            f"and current {peak_i:.3g} A over the test signals; {verdict}")


def _fail_markers(evaluations: Mapping[str, Any], checks: Mapping[str, Any]) -> list[str]:
    """One sentence per figure that carries a FAIL marker (the tracking-frequency figures)."""
    out = []
    for name, ev in evaluations.items():
        tr = ev.tracking
        if tr.family_passed:
            continue
        i = tr.worst_member
        out.append(
            f"The {name} tracking-frequency figure marks worst member {i} FAIL (ratio "
            f"{tr.worst_ratio[i]:.3g}): |F T| of that "
            f"member leaves the tolerance band [B_L, B_U] by {20 * math.log10(tr.worst_ratio[i]):.3g} dB "
            f"at {tr.worst_omega[i]:.4g} rad/s. B_L and B_U are sufficient (not necessary) "
            "frequency-domain models of the step specs, used to shape the prefilter; the step specs "
            "themselves are checked in the time domain and the verdict of each is in the table above"
            + (" (here a notch: the controller's zeros cancel a lightly damped beam mode, see the "
               "cancellation check)" if checks[name].cancellations else
               " (here the loop's bandwidth: |F T| falls below B_L above the loop's crossover)")
            + ".")
    return out


def glance(report: Report, control: Any, results: BuildableResults) -> None:
    """The absolute figures and verdicts of every design, for "At a glance".

    Parameters
    ----------
    report : Report
    control : ControlResults
    results : BuildableResults
    """
    unit = control.problem.output_unit
    report.text("What each design costs in hardware (worst member of the dense sampling; limits: "
                f"{results.hardware.voltage_limit:g} V, {results.hardware.current_limit:g} A, sensor noise "
                f"{1e6 * results.hardware.sensor_noise_rms:g} um RMS; see 'A controller one could build'): "
                + "; ".join(_glance_line(n, ev, results.checks[n], unit)
                            for n, ev in results.evaluations.items()) + ".")
    ev = results.evaluations["buildable"]
    failed = _failed(ev)
    req = ev.checks
    report.text("The buildable design meets the hardware and gives up "
                + (", ".join(f"{k} ({req[k]['achieved']:.3g} instead of <= {req[k]['required']:.3g})"
                             if isinstance(req[k]["achieved"], float) else f"{k} ({req[k]['achieved']})"
                             for k in failed) if failed else "none of the paper's specs")
                + f"; its worst 2 % settling time over a 60 s simulation is "
                f"{results.checks['buildable'].settling_time_s:.3g} s (the evaluation's 1.2 s horizon "
                "reports inf beyond it)"
                + f"; it meets the paper's disturbance rejection of {control.problem.disturbance_limit:g} up "
                f"to {results.design.info['band_edge_rad_s']:.3g} rad/s instead of "
                f"{control.problem.disturbance_band[1]:.4g} rad/s.")
    for line in _fail_markers(results.evaluations, results.checks):
        report.text(line)


def frontier_figure(results: BuildableResults, unit: str = "mm") -> Figure:
    """Least noise amplification against the disturbance band's upper edge, per rejection level,
    with the noise budget and the three designs marked.

    Parameters
    ----------
    results : BuildableResults
    unit : str
        the plant's output unit.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(7.0, 4.6))
    front = results.frontier
    levels = sorted({p.rejection for p in front.points})
    none = {lvl: [p.band_rad_s[1] for p in front.points if p.rejection == lvl and not p.feasible]
            for lvl in levels}
    # demands without any design have no noise amplification: they get their own strip below
    # the frontier (one row per rejection level) instead of a place on its noise axis
    ax, strip = fig.subplots(2, 1, sharex=True, height_ratios=(5.0, 1.0)) if any(none.values()) else \
        (fig.add_subplot(), None)
    fig.subplots_adjust(left=0.11, right=0.97, bottom=0.11, top=0.92, hspace=0.08)
    for row, level in enumerate(levels):
        ok = [p for p in front.points if p.rejection == level and p.feasible]
        line, = ax.loglog([p.band_rad_s[1] for p in ok], [p.noise_amplification for p in ok], "o-",
                          label=f"least noise amplification, rejection {level:g}")
        if strip is not None and none[level]:
            strip.plot(none[level], [row] * len(none[level]), "x", color=line.get_color(), ms=8,
                       label=f"rejection {level:g}")
    ax.axhline(front.noise_limit, color="k", ls="--", label=f"noise budget {front.noise_limit:.3g} V/{unit}")
    for name, marker in (("paper", "s"), ("automatic", "D"), ("buildable", "*")):
        ev = results.evaluations[name]
        edge = (results.design.info["band_edge_rad_s"] if name == "buildable"
                else ev.check.frequency[1].band[1])
        ax.plot([edge], [ev.cost["noise_amplification"]], marker, ms=10,
                label=f"{name} design" + ("" if name == "buildable" else " (outside the hardware)"))
    ax.set_ylabel(f"max |G/(1+L)| (V/{unit})")
    ax.set_title("Cost of feedback: least noise amplification per demand")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="center left", framealpha=0.9)
    bottom = ax
    if strip is not None:
        strip.set_yticks(range(len(levels)), [f"{lvl:g}" for lvl in levels], fontsize=7)
        strip.set_ylim(-0.7, len(levels) - 0.3)
        strip.set_ylabel("rejection", fontsize=7)
        strip.grid(True, axis="x", which="both", alpha=0.3)
        strip.text(0.01, 0.5, "x: no design within the hardware", transform=strip.transAxes, fontsize=7,
                   va="center", ha="left")
        bottom = strip
    bottom.set_xlabel("upper edge of the disturbance band (rad/s)")
    return fig


def _hardware_rows(hw: _hardware.Hardware) -> list[list[Any]]:
    return [[name, getattr(hw, name), info["unit"], info["doc"], info["source"]]
            for name, info in _hardware.HARDWARE_INFO.items()]


def section(report: Report, control: Any, results: BuildableResults) -> None:
    """Write the section and add ``"buildable"`` and ``"frontier"`` to ``design.json``.

    Parameters
    ----------
    report : Report
    control : ControlResults
    results : BuildableResults
    """
    from trilayer.runtime.paper import actuator_control as ac
    from trilayer.runtime.paper import buildable as bd
    from trilayer.runtime.paper import buildable_json as bj

    prob, hw = control.problem, results.hardware
    report.heading("A controller one could build")
    report.text(f"Hardware limits from {results.hardware_source}. None is in the paper; where each "
                "default comes from is documented in trilayer.runtime.model.hardware: 2 V is the upper "
                "end of the 0.5..2 V at which PPy trilayers are driven (beyond it the polymer "
                "over-oxidises), 0.1 A a 100 mA-class amplifier stage, 1 um RMS a laser-triangulation "
                "displacement sensor at full bandwidth, 10 kHz sampling, and a model error of 10 % at low "
                "frequency reaching 100 % at 1e3 rad/s (between the second and third beam modes).")
    report.table("hardware", "Hardware limits of this run (SI units) and where each default comes from",
                 ["name", "value", "unit", "meaning", "source of the default"],
                 _hardware_rows(hw))
    spec_limit = hw.noise_amplification_limit * (1e-3 if prob.output_unit == "mm" else 1.0)
    report.text(
        "As QFT specs (trilayer.runtime.qft.hardware_specs, for any plant): the noise budget "
        f"|G/(1+L)| <= {hw.noise_voltage_fraction:g} x {hw.voltage_limit:g} V / "
        f"{1e6 * hw.sensor_noise_rms:g} um = {spec_limit:.3g} V/{prob.output_unit}; robust stability "
        "against unmodelled dynamics |T| <= min(1.1, 1/|W|), W the model-error weight plus the relative "
        "error of the amplifier and sensor lags and 1.5 sample periods of delay (small-gain theorem); "
        "and the rule that no controller zero lies within 10 % of a plant pole with damping below 0.1 "
        "(trilayer.runtime.qft.cancellation). Each design is also checked on the 20-element FEM model "
        "(the Eq. (11) vertices at both tip-mass ends) and for peak voltage and current on every test signal.")
    names = list(results.evaluations)
    rows = []
    keys = list(next(iter(results.checks.values())).checks)
    for k in keys:
        first = results.checks[names[0]].checks[k]
        row = [k, first["unit"], first["required"]]
        for n in names:
            c = results.checks[n].checks[k]
            row += [c["achieved"], c["passed"]]
        rows.append(row)
    cols = ["check", "unit", "required"] + [x for n in names for x in (n, f"{n} passed")]
    report.table("hardware_checks", "Hardware checks of the three designs (worst member)", cols, rows)
    for n in names:
        if results.checks[n].cancellations:
            report.text(f"{n}: lightly damped cancellations flagged, e.g. "
                        + "; ".join(results.checks[n].cancellations[:2]) + ".")
    columns, spec_rows = ac.comparison_rows(prob, results.evaluations)
    step = prob.step_spec
    for key, quantity, required, attr in (
            ("step_overshoot_60s", "max overshoot of the unit step over 60 s (vertex members)",
             step.overshoot, "overshoot"),
            ("step_settling_time_60s", "max 2 % settling time of the unit step over 60 s (vertex "
             "members), s", step.settling_time, "settling_time_s")):
        row = [key, quantity, required]
        for n in results.evaluations:
            value = getattr(results.checks[n], attr)
            row += [value if math.isfinite(value) else "inf", bool(value <= required)]
        spec_rows.insert(next(i for i, r in enumerate(spec_rows) if r[0] == "steady_state_error"), row)
    report.table("three_designs", "The paper's, the unconstrained automatic and the buildable design "
                 "side by side: the paper's seven specs and the cost of feedback (worst member)",
                 columns, spec_rows)
    d = results.design
    info = d.info
    report.text(
        f"The buildable design: G(s) = {bd.STRUCTURE} with " + ", ".join(
            f"{k} = {v:.4g}" for k, v in info["parameters"].items())
        + f" (V/{prob.output_unit}, rad/s), chosen among {info['search_candidates']} candidates "
        f"(search {info['search_time_s']:.1f} CPU-s) as the one whose band of disturbance rejection at "
        f"{prob.disturbance_limit:g} reaches highest ({info['band_edge_rad_s']:.3g} rad/s) while meeting the "
        "hardware. Prefilter: the automatic design's procedure (" + str(info["prefilter"]) + ") gives a "
        "step settling in " + f"{info['step_60s']['prefilter']['settling_time_s']:.3g} s, no prefilter "
        f"{info['step_60s']['none']['settling_time_s']:.3g} s (worst vertex member, 60 s simulation); "
        + ("the prefilter is kept" if info["prefilter_kept"] else "so the design has none (F = 1)")
        + ". A "
        "direct search of the structure's four parameters rather than the loop shaper: deterministic, "
        "one candidate set for every demand of the frontier (see trilayer.runtime.paper.buildable for "
        "how the loop shaper compares).")
    front = results.frontier
    frows = [[p.rejection, p.band_rad_s[1], p.noise_amplification, p.hf_gain, p.feasible, p.buildable]
             for p in front.points]
    report.table("frontier", "Cost-of-feedback frontier: least max |G/(1+L)| (V/" + prob.output_unit
                 + ") of a stable design meeting the band, robust stability and the unmodelled margin",
                 ["rejection", "band upper edge, rad/s", "noise amplification", "|G(j1e4)|", "feasible",
                  "within the noise budget"], frows)
    report.figure("buildable_frontier", frontier_figure(results, prob.output_unit),
                  "Cost-of-feedback frontier with the hardware's noise budget and the three designs "
                  "(paper and automatic at the paper's band edge 2 pi rad/s)")
    reach = {lvl: max((p.band_rad_s[1] for p in front.points if p.rejection == lvl and p.feasible),
                      default=None) for lvl in sorted({p.rejection for p in front.points})}
    report.text(
        "What the paper's specs cost: within this hardware the disturbance band reaches "
        + ", ".join(f"{v:.3g} rad/s at rejection {k:g}" if v is not None else f"nothing at rejection {k:g}"
                    for k, v in reach.items())
        + f", against the paper's {prob.disturbance_band[1]:.4g} rad/s at {prob.disturbance_limit:g}; "
        "the automatic design reaches the paper's band only by phase-stabilising beam modes far above "
        "the model's trust frequency, at a noise amplification of "
        f"{results.evaluations['automatic'].cost['noise_amplification']:.3g} V/{prob.output_unit}. The "
        f"frontier took {front.time_s:.1f} CPU-s ({front.n_candidates} candidates) and the whole stage "
        f"{results.time_s:.1f} CPU-s. Along each rejection level the least noise amplification is "
        "non-decreasing in the band edge by construction (one candidate set for all edges); it is an "
        "upper bound on what a richer controller structure could reach.")
    _buildable_figures(report, prob, results.evaluations["buildable"])
    _merge_design_json(report, {"buildable": bj.buildable_json(d, results.evaluations["buildable"],
                                                               results.checks["buildable"]),
                                "frontier": bj.frontier_json(front),
                                "hardware_verdicts": {n: c.passed for n, c in results.checks.items()}})


def _buildable_figures(report: Report, prob: Any, ev: Any) -> None:
    """The buildable design's versions of the control figures (step, tracking, disturbance, sines)."""
    try:
        from trilayer.runtime.paper import actuator_control as ac
        from trilayer.runtime.report import figures_control as fc
    except ModuleNotFoundError as error:  # matplotlib-free installs: the tables say it all
        report.text(f"Not included: the buildable design's figures ({error}).")
        return
    for name, fig in (("step", fc.step_figure(prob, ev)),
                      ("tracking_frequency", fc.tracking_frequency_figure(prob, ev)),
                      ("input_disturbance", fc.disturbance_figure(ev)),
                      ("sines", fc.signal_figure(ev, "sines", ac.sine_reference,
                                                 "R = sin(0.5 pi t) + sin(2 pi t) mm"))):
        report.figure(f"buildable_{name}", fig, f"buildable: {name.replace('_', ' ')} (the control "
                      "section's figure for the buildable design)")


def _merge_design_json(report: Report, entries: Mapping[str, Any]) -> None:
    """Add ``entries`` to the ``design`` JSON document the control section wrote."""
    report.update_json("design", {k: _plain(v) for k, v in entries.items()})


def _plain(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else None)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def frontier_main(args: Any) -> int:
    """Handler of ``trilayer frontier``: the cost-of-feedback frontier for a parameter file's
    plant and hardware, printed as a table (and written as JSON with ``--json``).

    Cheaper than ``trilayer reproduce``: only the control problem, the direct search and the
    frontier (no automatic design, no report). Exit status 0, or 2 for a bad parameter file or
    ``--json`` target (one line on stderr, before any work).

    Parameters
    ----------
    args : argparse.Namespace
        ``params`` (path or None) and ``json`` (path or None).

    Returns
    -------
    int
    """
    import json
    import sys

    from trilayer.runtime import atomic
    from trilayer.runtime.paper import actuator_control as ac
    from trilayer.runtime.paper import buildable as bd
    from trilayer.runtime.paper import buildable_json as bj
    from trilayer.runtime.report import reproduce

    try:
        p = reproduce.load_parameters(args.params)
        hw, source = load_hardware(args.params)
        if args.json is not None:
            atomic.check_file_target(args.json)
    except (reproduce.ReproduceError, ValueError, TypeError) as error:
        print(f"trilayer frontier: error: {' '.join(str(error).split())}", file=sys.stderr, flush=True)
        return 2
    t0 = time.process_time()
    prob = ac.problem(p, n_random=0)
    front = bd.frontier(prob, hw)
    unit = prob.output_unit
    print(f"trilayer frontier: hardware from {source}; noise budget {front.noise_limit:.4g} V/{unit}; "
          f"{front.n_candidates} candidates of {bd.STRUCTURE}")
    print(f"{'rejection':>9} {'band edge rad/s':>15} {'max|G/(1+L)| V/' + unit:>18} {'|G(j1e4)|':>10} "
          f"{'feasible':>8} {'buildable':>9}")
    for pt in front.points:
        na = "-" if pt.noise_amplification is None else f"{pt.noise_amplification:.4g}"
        hf = "-" if pt.hf_gain is None else f"{pt.hf_gain:.3g}"
        print(f"{pt.rejection:>9g} {pt.band_rad_s[1]:>15.4g} {na:>18} {hf:>10} {str(pt.feasible):>8} "
              f"{str(pt.buildable):>9}")
    print(f"trilayer frontier: {time.process_time() - t0:.1f} CPU-s", flush=True)
    if args.json is not None:
        atomic.write_text(args.json, json.dumps({"hardware": hw.as_dict(), "noise_limit": front.noise_limit,
                                                 "frontier": _plain(bj.frontier_json(front))},
                                                allow_nan=False, indent=1) + "\n")
    return 0
