"""The report's certified-verification section, and the ``"certified"`` entry of design.json.

Certification (:func:`trilayer.runtime.paper.certification.certify_design`) proves each spec for
every member of the Eq. (11) x tip-mass box at every frequency of its band, or finds a checked
counterexample. It costs about 100 CPU-s for the automatic design (measured 96: robust stability
23, output disturbance 38, input disturbance 34, each to a 1e-3 bracket or 2e6 cells) and about
40 for the paper's, more than the ~60 CPU-s a default stage of ``trilayer reproduce`` may take,
so it is opt-in: ``trilayer reproduce --certify``. Without it the section says so and
design.json carries ``"certified": null``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

from trilayer.runtime.report.html import Report

__all__ = ["section", "TIME_LIMIT"]

#: CPU seconds per spec and design.
TIME_LIMIT = 60.0

_SAMPLED = {"closed_loop_stability": "closed_loop_stability", "robust_stability": "robust_stability",
            "output_disturbance": "output_disturbance", "input_disturbance": "input_disturbance"}


def section(report: Report, control: Any, certify: bool = False, *, time_limit: float = TIME_LIMIT,
            say: Callable[[str], None] = lambda line: print(f"    {line}", flush=True)) -> dict[str, Any] | None:
    """Add the section (and design.json's ``"certified"`` entry); certify only when asked.

    Parameters
    ----------
    report : Report
        The report being built (its ``design`` JSON document gains ``"certified"``).
    control : ControlResults
        Problem, designs and evaluations (:mod:`trilayer.runtime.report.control_sections`).
    certify : bool
        Run the certification (opt-in, about 100 CPU-s for the automatic design).
    time_limit : float
        CPU seconds per spec.
    say : callable(str)
        Progress lines.

    Returns
    -------
    dict or None
        ``{design name: {spec: SpecCertificate}}``, None when not run.
    """
    from trilayer.runtime.paper import actuator_control as ac
    from trilayer.runtime.paper.certification import certified_json, certify_design

    prob, designs, evaluations = control.problem, control.designs, control.evaluations
    report.heading("Certified verification")
    results: dict[str, Any] | None = None
    if certify:
        results, seconds = {}, {}
        for name, design in designs.items():
            t0 = time.process_time()
            results[name] = certify_design(prob, design, time_limit=time_limit, progress=lambda line, n=name: say(f"{n}: {line}"))
            seconds[name] = time.process_time() - t0
        _table(report, results, evaluations, seconds)
    else:
        report.text("Not run (opt-in: trilayer reproduce --certify, about 100 CPU-s for the automatic design). Certification "
                    "proves each spec for every member of the Eq. (11) x tip-mass box at every frequency of its "
                    "band by interval branch and bound, or finds a counterexample checked on the plant; the "
                    "values above are sampled (a finite family on a frequency grid).")
    # the document the control section wrote, plus "certified"
    report.update_json("design", {"certified": certified_json(results["automatic"]) if results is not None else None},
                       default=lambda: ac.design_json(prob, designs["automatic"], evaluations["automatic"]))
    return results


def _table(report: Report, results: Mapping[str, Mapping[str, Any]], evaluations: Mapping[str, Any],
           seconds: Mapping[str, float]) -> None:
    report.text("Each spec is certified for every member of the box (the six Eq. (11) coefficients in their "
                "intervals, the tip mass in its range) at every frequency of its band: interval enclosures "
                "of P, G and the closed-loop magnitude over cells (a parameter sub-box times a frequency "
                "interval, the high-frequency tail by a decreasing bound), branch and bound splitting where "
                "the bound is loosest. 'holds' gives a certified upper bound of the worst value; 'fails' a "
                "member and frequency where it is exceeded, recomputed on the package's plant; 'undecided' "
                "means the budget ran out. Closed-loop stability: one member stable and 0 excluded from "
                "1 + L(jw) for every member and frequency (the worst column is then a certified lower bound "
                "of min |1 + L|). CPU time per design: "
                + ", ".join(f"{name} {s:.1f} s" for name, s in seconds.items()) + ".")
    rows = []
    for name, certs in results.items():
        checks = evaluations[name].checks
        for spec, cert in certs.items():
            sampled = checks.get(_SAMPLED.get(spec, spec), {}).get("achieved")
            cx = cert.counterexample
            where = "" if cx is None else (f"omega = {cx['omega']:.6g} rad/s, value {cx['checked']:.6g}; "
                                           if cx.get("omega") is not None else f"max Re(pole) {cx['checked']:.4g}; ") \
                + ", ".join(f"{k} = {v:.5g}" for k, v in cx["parameters"].items())
            rows.append([name, spec, cert.status, cert.worst, sampled, round(cert.cpu_s, 1), where])
    report.table("certified", "Certified vs sampled worst values", ["design", "spec", "status", "certified worst",
                                                                    "sampled worst", "CPU s", "counterexample"], rows)
