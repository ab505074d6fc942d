"""The control part of the report: summary, problem, designs, verdicts, test signals, figures.

See :mod:`trilayer.runtime.report.reproduce`, which computes :class:`ControlResults`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy

from trilayer.runtime.report.html import Report

__all__ = ["ControlResults", "summary", "control_section"]


@dataclasses.dataclass(frozen=True)
class ControlResults:
    """Everything the control part of the report computed (written by :func:`control_section`).

    Parameters
    ----------
    problem : ControlProblem
        the paper's control problem.
    designs : mapping
        name -> Design.
    evaluations : mapping
        name -> Evaluation.
    distributed : mapping
        name -> DistributedCheck.
    figures : mapping or None
        name -> matplotlib Figure.
    notes : tuple of str
        what could not be included.
    """

    problem: Any
    designs: Mapping[str, Any]
    evaluations: Mapping[str, Any]
    distributed: Mapping[str, Any]
    figures: Mapping[str, Any] | None
    notes: tuple[str, ...]


def _failed(evaluation: Any) -> list[str]:
    return [k for k, v in evaluation.checks.items() if not v["passed"]]


def summary(report: Report, control: ControlResults, findings: Sequence[Mapping[str, str]]) -> None:
    report.heading("At a glance")
    where = list(dict.fromkeys(f["where"].split(",")[0] for f in findings))
    kinds = {k: sum(f["kind"] == k for f in findings) for k in ("symbolic", "numeric")}
    report.text(f"Model: {len(findings)} errata ({kinds['symbolic']} symbolic, {kinds['numeric']} "
                f"numeric) in {', '.join(where)}; each is explained in the Errata section.")
    prob, evs = control.problem, control.evaluations
    parts = []
    for name, ev in evs.items():
        failed = _failed(ev)
        parts.append(f"the {name} design meets all {len(ev.checks)} specs" if not failed else
                     f"the {name} design fails {len(failed)} of {len(ev.checks)} ({', '.join(failed)})")
    cost = {name: ev.cost for name, ev in evs.items()}
    distributed = "; ".join(
        f"{name}: " + ("meets the frequency specs" if all(check.passed.values()) else
                       "misses " + ", ".join(sorted({k for w in check.worst.values() for k, v in w.items()
                                                     if k != "stable" and not v["passed"]})))
        for name, check in control.distributed.items())
    report.text(f"Control: on {prob.family.n_plants} members of the Eq. (11) x FEM family (tip mass "
                f"{1e6 * prob.tip_mass_range[0]:g} to {1e6 * prob.tip_mass_range[1]:g} mg, alpha = "
                f"{prob.alpha:g} m^3/C) " + "; ".join(parts) + ". Controller gain at 1e5 rad/s: "
                + ", ".join(f"{name} {c['G_1e5']:.3g} V/mm" for name, c in cost.items())
                + ". On the infinite-dimensional plant over a physical-parameter box: " + distributed
                + ".")


def control_section(report: Report, control: ControlResults) -> None:
    """Write the control part from its results."""
    from trilayer.runtime.paper import actuator_control as ac

    prob, designs, evaluations = control.problem, control.designs, control.evaluations
    report.heading("Control")
    _problem_text(report, prob, evaluations["paper"])
    _designs_text(report, prob, designs, evaluations)
    columns, rows = ac.comparison_rows(prob, evaluations)
    specs = [r for r in rows if r[0] in ac.SPEC_NAMES]
    costs = [[r[0], r[1]] + [r[3 + 2 * k] for k in range(len(evaluations))] for r in rows
             if r[0] not in ac.SPEC_NAMES]
    report.table("design_comparison", f"What each design achieves on the {prob.family.n_plants} "
                 "members of the dense sampling, spec by spec (worst member)", columns, specs)
    _verdict_text(report, evaluations)
    report.text("The cost of feedback: what a user has to build. High-frequency controller gain, "
                "the worst noise amplification |G/(1+L)| over the family and all frequencies, and "
                "the peak control voltage and actuator current I = Y(s) u of every test signal "
                "(worst member).")
    report.table("cost_of_feedback", "Cost of feedback of each design (worst member)",
                 ["quantity", "meaning", *evaluations], costs)
    cost = {name: ev.cost for name, ev in evaluations.items()}
    report.text("At 1e5 rad/s the automatic controller's gain is "
                f"{cost['automatic']['G_1e5'] / cost['paper']['G_1e5']:.3g} times the paper's "
                f"(|G(j 1e5)| = {cost['automatic']['G_1e5']:.3g} vs {cost['paper']['G_1e5']:.3g} V/mm), "
                "its worst noise amplification "
                f"{cost['automatic']['noise_amplification'] / cost['paper']['noise_amplification']:.3g} "
                "times the paper's.")
    _test_signals(report, evaluations)
    _distributed(report, control.distributed)
    if control.figures is not None:
        from trilayer.runtime.report.figures_control import caption as look_at

        for name in _side_by_side(control.figures, designs):
            caption = _figure_caption(name, control.figures[name])
            design = next((d for d in designs if name.startswith(f"{d}_")), None)
            if design is not None and not caption.startswith(design):
                caption = f"{design}: {caption}"
            caption = " ".join(caption.split())
            report.figure(f"control_{name}", control.figures[name],
                          f"{caption.rstrip('.')}. {look_at(name)}".strip())
    report.json("design", ac.design_json(prob, designs["automatic"], evaluations["automatic"]))
    report.text("design.json holds the automatic design: controller G (V/mm) and prefilter F as "
                "zeros, poles and gain (control.zpk(zeros, poles, gain)), the problem it was designed "
                "for and what it achieves on every spec.")


def _problem_text(report: Report, prob: Any, paper_evaluation: Any) -> None:
    p = prob.params
    lo, hi = prob.tip_mass_range
    band = prob.disturbance_band
    report.heading("The control problem", 3)
    report.text(
        f"Plant: input voltage to tip displacement in {prob.output_unit}. Electrochemistry from the "
        "Eq. (11) interval admittance as printed (the paper's design model), mechanics from the "
        f"6-element FEM with modal damping {p.damping_ratio:g}, tip mass anywhere in "
        f"[{1e6 * lo:g}, {1e6 * hi:g}] mg, strain-to-charge ratio alpha = {prob.alpha:g} m^3/C "
        "(the paper gives no value; it scales the plant gain). Specifications: robust stability "
        f"|L/(1+L)| <= {prob.stability_limit:g} at all frequencies; step tracking with overshoot <= "
        f"{prob.step_spec.overshoot:.0%}, 2 % settling time <= {prob.step_spec.settling_time:g} s and "
        f"steady-state error <= {prob.step_spec.steady_state_error:.0%} for every member; output and "
        f"input disturbance |1/(1+L)| <= {prob.disturbance_limit:g} and |P/(1+L)| <= "
        f"{prob.disturbance_limit:g} over the disturbance band {band[0]:g} to {band[1]:.4g} rad/s "
        "(2 pi rad/s is the fastest component of the sine reference).")
    report.text(
        f"Verification sampling: {prob.family.n_plants} members - all {prob.n_vertices} vertices of "
        f"the coefficient box at {1e6 * lo:g} and {1e6 * hi:g} mg plus {prob.n_random} random interior "
        f"members (seed {prob.seed}). The automatic design uses templates of "
        f"{prob.design_family.n_plants} members (every Eq. (11) vertex at tip masses spaced by "
        "fundamental). Each design is checked for closed-loop stability (eigenvalues), the "
        "frequency specs on dense grids refined at every member's worst point, the unit step, a "
        "1 V step disturbance at the plant input, and tracking of R = sin(0.5 pi t) + sin(2 pi t) "
        "mm and of a square wave, with the control voltage and the actuator current.")
    req = paper_evaluation.design_requirements
    report.table("specifications", "Specifications (required value of the worst member)",
                 ["spec", "quantity", "required"],
                 [[name, quantity, "< 0" if name == "closed_loop_stability" else req[name]]
                  for name, quantity in _spec_names().items()])


def _spec_names() -> Mapping[str, str]:
    from trilayer.runtime.paper.actuator_control import SPEC_NAMES

    return SPEC_NAMES


def _zpk_text(c: Any) -> list[str]:
    def roots(values: Any) -> str:
        return ", ".join(f"{complex(v).real:.5g}" + (f"{complex(v).imag:+.5g}j" if complex(v).imag else "")
                         for v in values) or "none"

    return [roots(c.zeros), roots(c.poles), f"{float(c.gain):.6g}"]


def _designs_text(report: Report, prob: Any, designs: Mapping[str, Any],
                  evaluations: Mapping[str, Any]) -> None:
    report.heading("The designs", 3)
    info = designs["automatic"].info
    report.text(
        "paper: the controller of Eq. (40) and the prefilter of Eq. (41) as printed. automatic: "
        "the package's QFT design - bounds of the three frequency specs on the templates, automatic "
        "loop shaping that minimises the cost of feedback, then an automatic prefilter against the "
        f"tolerance models of the step specs. Loop shaping: {info.get('loop_shaping', 'n/a')}"
        + (f" (after {info['restarts']} restart(s) near the seed: the earlier loops failed their "
           "checks or the step specs)" if info.get("restarts") else "")
        + f". Prefilter: {info.get('prefilter', 'n/a')}. Design time "
        f"{info.get('design_time_s', float('nan')):.1f} s.")
    rows = []
    for name, d in designs.items():
        rows.append([name, "controller G", *_zpk_text(d.controller), "V/mm"])
        rows.append([name, "prefilter F", *_zpk_text(d.prefilter), "-"])
    report.table("designs", "Controllers and prefilters as zeros, poles and gain "
                 "(control.zpk(zeros, poles, gain)); zeros and poles in rad/s (as roots of s)",
                 ["design", "block", "zeros", "poles", "gain", "gain unit"], rows,
                 units={"zeros": "rad/s", "poles": "rad/s"})


def _verdict_text(report: Report, evaluations: Mapping[str, Any]) -> None:
    parts = []
    for name, ev in evaluations.items():
        failed = [k for k, v in ev.checks.items() if not v["passed"]]
        parts.append(f"the {name} design meets every spec on every member" if not failed else
                     f"the {name} design fails {', '.join(failed)}")
    report.text("On the dense sampling " + "; ".join(parts) + ".")


def _test_signals(report: Report, evaluations: Mapping[str, Any]) -> None:
    """Worst-member numbers of the simulated test signals (from the evaluations' responses)."""
    rows = []
    for name, ev in evaluations.items():
        for signal, res in ev.check.responses.items():
            half = res.time >= 0.5 * res.time[-1]
            if signal == "input_disturbance_step":
                quantity = "max |y| (uncontrolled: " \
                    f"{float(numpy.abs(ev.uncontrolled.output).max()):.4g} mm)"
                worst, late = numpy.abs(res.output), numpy.abs(res.output[:, half])
            else:
                quantity = "max |r - y|"
                worst, late = numpy.abs(res.error), numpy.abs(res.error[:, half])
            rows.append([name, signal, quantity, float(worst.max()), float(late.max()),
                         float(numpy.abs(res.control).max()), float(numpy.abs(res.extra[0]).max())])
    report.table("test_signals", "Simulated test signals, worst member: error (or disturbance "
                 "response), its maximum over the second half of the run, peak voltage and current",
                 ["design", "signal", "quantity", "max", "max over the second half", "peak |u|",
                  "peak |I|"], rows, units={"max": "mm", "max over the second half": "mm",
                                            "peak |u|": "V", "peak |I|": "A"})


def _distributed(report: Report, checks: Mapping[str, Any]) -> None:
    rows, text = [], []
    for name, check in checks.items():
        for base, worst in check.worst.items():
            for spec, value in worst.items():
                if spec == "stable":
                    rows.append([name, check.base[base], "closed-loop stability (Nyquist)", "",
                                 value, value])
                else:
                    rows.append([name, check.base[base], spec, value["required"], value["achieved"],
                                 value["passed"]])
        text.append(f"{name}: " + ", ".join(
            f"passes on the {check.base[b]}" if ok else
            f"fails on the {check.base[b]} (" + ", ".join(
                k if k != "stable" else "stability" for k, v in check.worst[b].items()
                if not (v if k == "stable" else v["passed"])) + ")"
            for b, ok in check.passed.items()))
        box = check.box
    report.text(
        "The Eq. (11) family is a rational approximation. The same controllers on the "
        "infinite-dimensional plant (exact tanh admittance, Eq. 8) over a box of physical "
        "parameters (" + ", ".join(f"{k} +-{100 * v:g} %" for k, v in box.items())
        + "), around Table 1 and around the parameters identified from Table 2: "
        + "; ".join(text) + ".")
    report.table("distributed_check", "Designs on the infinite-dimensional plant (worst box member)",
                 ["design", "parameters", "spec", "required", "achieved", "passed"], rows)


def _side_by_side(figures: Mapping[str, Any], designs: Mapping[str, Any]) -> list[str]:
    """Figure names with each design's version of a figure next to the others'."""
    order, seen = [], set()
    for name in figures:
        design = next((d for d in designs if name.startswith(f"{d}_")), None)
        if design is None:
            order.append(name)
            continue
        kind = name[len(design) + 1:]
        if kind not in seen:
            seen.add(kind)
            order += [f"{d}_{kind}" for d in designs if f"{d}_{kind}" in figures]
    return order + [n for n in figures if n not in order]


def _figure_caption(name: str, figure: Any) -> str:
    title = figure._suptitle.get_text() if getattr(figure, "_suptitle", None) is not None else ""
    if not title:
        titles = [ax.get_title() for ax in figure.axes if ax.get_title()]
        title = titles[0] if titles else ""
    return title or name.replace("_", " ")
