"""The distributed-parameter part of the report: exact beam vs FEM, QFT on the DPS family, large deflection.

Registered in :func:`trilayer.runtime.report.reproduce.build` after the control section; it adds
the ``"distributed"`` entry to ``design.json``. Its CPU time is measured and stated.
"""

from __future__ import annotations

import math
import re
import time
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from trilayer.runtime import progress
from trilayer.runtime.model import beam_exact, fem, large_deflection
from trilayer.runtime.model import distributed as dps
from trilayer.runtime.model.params import Parameters
from trilayer.runtime.paper import distributed_design as dd
from trilayer.runtime.paper.tables import TABLE4_EXPERIMENTAL, TABLE4_PRINTED
from trilayer.runtime.report.html import Report

__all__ = ["section", "FEM_OMEGA", "ELEMENT_COUNTS", "STEP_MEMBERS_OTHERS"]

#: Frequencies of the FEM-error table, rad/s (control band, modes 1-3, beyond).
FEM_OMEGA = np.geomspace(1.0, 1e5, 121)
#: Members of the step check for the paper's and the Eq. (11) design (the DPS design: all).
STEP_MEMBERS_OTHERS = 200
#: Meshes of the FEM-error table.
ELEMENT_COUNTS = (1, 2, 3, 4, 6, 8, 12, 16, 24)


def section(report: Report, p: Parameters, control: Any) -> None:
    """Add the distributed-parameter section and ``design.json["distributed"]``.

    Parameters
    ----------
    report : Report
    p : Parameters
    control : ControlResults
        the control part (its ``designs`` ``"paper"`` and ``"automatic"``).
    """
    t0 = time.process_time()
    report.heading("The actuator as a distributed-parameter system")
    report.text(
        "The beam without discretisation: the Euler-Bernoulli cantilever clamped at the root, driven "
        "by the actuation moment (uniform along the beam, so by virtual work a moment at the tip), "
        "with the tip mass; the boundary-value problem is solved by sympy (derive/beam_exact.py) and "
        "the closed forms are emitted into generated/beam_exact.py (Taylor polynomials in "
        "(beta L)^4 for |beta L| <= 1, exponentially scaled hyperbolic-trigonometric forms beyond). "
        "Damping is structural, EI (1 + 2 i zeta) with zeta = 0.03: every mode has damping ratio "
        "0.03 at its resonance, but the model is frequency-domain only (non-causal, no state space) "
        "and adds a constant phase lag atan(2 zeta) = 3.4 deg below the first mode.")
    # how far the stage is, for its heartbeat (fractions: the parts' shares of a measured run)
    progress.report(0.0, "exact modes")
    _modes(report, p)
    progress.report(0.0, "FEM vs exact beam")
    _fem(report, p)
    _design(report, p, control)
    progress.report(0.99, "large deflection")
    _large_deflection(report, p)
    report.text(f"This section took {time.process_time() - t0:.1f} CPU-s.")


def _modes(report: Report, p: Parameters) -> None:
    f = beam_exact.natural_frequencies(p.EI, p.rho_a, p.length, 0.0, n_modes=3)
    rows = []
    for k in range(3):
        rows.append({"mode": k + 1, "exact_hz": float(f[k]), "experimental_hz": TABLE4_EXPERIMENTAL[k],
                     "exact_vs_experiment": float(f[k]) / TABLE4_EXPERIMENTAL[k] - 1,
                     "six_elements_printed_hz": TABLE4_PRINTED[6][k],
                     "six_elements_printed_vs_exact": TABLE4_PRINTED[6][k] / float(f[k]) - 1,
                     "six_elements_computed_hz": float(fem.natural_frequencies(p.EI, p.rho_a, p.length, 6, n_modes=3)[k])})
    report.rows("dps_modes", "Exact natural frequencies (roots of 1 + cos cosh = 0) vs Table 4", rows)
    masses = np.array([0.0, 10e-6, 30e-6, 40e-6])
    tab = dps.modal_table(p, 3, masses)
    report.rows("dps_modes_tip_mass", "Exact natural frequencies with tip mass (roots of the derived frequency "
                "equation), Hz", [{"tip_mass_mg": m * 1e6, **{f"mode_{k + 1}_hz": float(tab["frequency_hz"][k, i])
                                                              for k in range(3)}} for i, m in enumerate(masses)])
    report.text(
        f"rho_a is identified from 14.2 Hz, so mode 1 matches by construction; the exact modes 2 and 3 are "
        f"{rows[1]['exact_hz']:.4g} and {rows[2]['exact_hz']:.4g} Hz against the experimental 89.5 and 252.1 Hz "
        f"({rows[1]['exact_vs_experiment']:+.2%}, {rows[2]['exact_vs_experiment']:+.2%}); the printed six-element "
        f"values lie {rows[1]['six_elements_printed_vs_exact']:+.3%} and {rows[2]['six_elements_printed_vs_exact']:+.3%} "
        "above the exact ones (the FEM converges from above).")


def _fem(report: Report, p: Parameters) -> None:
    err = dps.fem_error(p, FEM_OMEGA, ELEMENT_COUNTS, (0.0, 30e-6))        # (counts, masses, omega)
    bands = {"control band 1-100 rad/s": FEM_OMEGA <= 100, "to 1e3 rad/s (modes 1-2)": FEM_OMEGA <= 1e3,
             "to 1e4 rad/s (modes 1-4)": FEM_OMEGA <= 1e4, "to 1e5 rad/s": FEM_OMEGA <= 1e5}
    rows = [{"n_elements": n, **{k: float(err[i][:, m].max()) for k, m in bands.items()}}
            for i, n in enumerate(ELEMENT_COUNTS)]
    report.rows("dps_fem_error", "FEM beam vs exact beam (same structural damping): max |H_fem/H_exact - 1| "
                "over 0 and 30 mg tip mass", rows)
    fig = Figure(figsize=(7.5, 4.2))
    ax = fig.subplots()
    for i, n in enumerate(ELEMENT_COUNTS):
        ax.loglog(FEM_OMEGA, err[i].max(axis=0), label=f"{n}")
    ax.set_xlabel("angular frequency, rad/s")
    ax.set_ylabel("max |H_fem / H_exact - 1| (0, 30 mg)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(title="elements", ncol=3, fontsize=8)
    report.figure("dps_fem_error", fig, "FEM beam against the exact beam per number of elements (same damping)")
    need = {}
    for k, m in bands.items():
        ok = [n for i, n in enumerate(ELEMENT_COUNTS) if err[i][:, m].max() <= 0.01]
        need[k] = ok[0] if ok else None
    report.text("Elements needed for a 1 % plant error (the admittance and the gain are common to both "
                "plants, so the plant error is the beam's): " + "; ".join(
                    f"{k}: {v if v is not None else f'more than {ELEMENT_COUNTS[-1]}'}" for k, v in need.items())
                + ". The error falls as h^4 (Hermite cubics; tests/test_beam_exact.py checks the rate). "
                "Against the package's FEM plant (viscous modal damping) the exact plant differs mostly "
                "below the first mode, by the structural damping's 3.4 deg lag (6 % of |P|).")


def _design(report: Report, p: Parameters, control: Any) -> None:
    t0 = time.process_time()
    progress.report(0.01, "QFT design: templates")
    prob = dd.dps_problem(p)
    warm = control.designs["automatic"].controller
    progress.report(0.02, "QFT design: bounds")
    new = dd.design(prob, warm, progress=_design_progress)
    designs = {"paper": control.designs["paper"], "eq11_automatic": control.designs["automatic"], "distributed": new}
    results = {}
    for k, (name, d) in enumerate(designs.items()):
        progress.report((0.69, 0.77, 0.83)[k], f"checking the {name} design on {prob.check.n_members} members")
        v = dd.verify(prob, d.controller)
        checks = dict(v.checks)
        # the step on every check member for the new design, on 200 of them for the others
        n_step = prob.check.n_members if name == "distributed" else STEP_MEMBERS_OTHERS
        checks.update(dd.step_checks(prob, d.controller, d.prefilter, n_members=n_step))
        results[name] = checks
    names = list(results["distributed"])
    report.text(
        f"QFT on the distributed-parameter family: +-10 % on D, h, delta, R, C, E_PPy, E_PVDF and the density, "
        f"tip mass 0-30 mg. Templates: the {2 ** len(dps.BOX_NAMES)} vertices at {dd.N_DESIGN_MASSES} tip masses and "
        f"{dd.N_TEMPLATE_RANDOM} random members ({prob.templates.n_members} points); bounds, loop shaping warm-started "
        "from the Eq. (11) automatic design (its phase-stabilising zero moved to the box's lowest fundamental, the "
        "gain raised for the output-disturbance spec), prefilter against B_L, B_U. Verification on "
        f"{prob.check.n_members} members (every vertex at 0 and 30 mg and 500 uniform random ones; not the "
        "templates): frequency specs with member-wise refinement, closed-loop stability by a vectorised Nyquist "
        "count, the step specs (overshoot, 2 % settling) by sine-transform inversion of F T (no state space "
        f"exists) on all of them for the DPS design and on {STEP_MEMBERS_OTHERS} for the others. "
        f"Design {new.info['cpu_seconds']:.1f} CPU-s (the loop shaping's nominal plant tabulated as a spline, "
        f"max relative error {new.info['nominal_table_error']:.1e}; bounds and checks on the exact plant): "
        f"{new.info['loop_shaping']}"
        + (f" (after {new.info['restarts']} restart(s) near the warm start: the earlier loops failed "
           "their checks)" if new.info.get("restarts") else "")
        + f"; prefilter: {new.info['prefilter']}.")
    rows = []
    for spec in names:
        row = {"spec": spec, "required": results["distributed"][spec]["required"]}
        for name in designs:
            c = results[name][spec]
            row[f"{name}_achieved"] = c["achieved"]
            row[f"{name}_failing_members"] = c["n_failing"]
        rows.append(row)
    report.rows("dps_design_comparison", "The paper's design, the Eq. (11) automatic design and the DPS design on "
                "the distributed-parameter family (achieved = worst member)", rows)
    fails = [s for s in names if not results["distributed"][s]["passed"]]
    auto = results["eq11_automatic"]
    report.text(
        "What the Eq. (11) approximation costs: on the DPS family the Eq. (11) automatic design has "
        f"{auto['closed_loop_stability']['achieved']} unstable members (its phase-stabilising zero sits at the Eq. (11) "
        "problem's lowest fundamental, above the box's), robust stability "
        f"{auto['robust_stability']['achieved']:.3g} and output disturbance {auto['output_disturbance']['achieved']:.3g} "
        "(the tanh admittance's gain is about 2.5 times below Eq. (11)'s); its step rows include the unstable "
        "members, where the sine inversion has no meaning. "
        + ("The DPS design meets every spec checked." if not fails else
           "The DPS design does not meet: " + "; ".join(
               f"{s} ({results['distributed'][s]['achieved']:.4g} vs {results['distributed'][s]['required']:.4g}, "
               f"{results['distributed'][s]['n_failing']} members)" for s in fails)
           + "."))
    G = new.controller
    report.text(f"DPS controller (V/mm): zpk gain {G.gain:.6g}, zeros "
                + ", ".join(f"{z:.4g}" for z in G.zeros) + "; poles " + ", ".join(f"{q:.4g}" for q in G.poles)
                + f". Stage total {time.process_time() - t0:.1f} CPU-s.")
    doc = dd.design_json(prob, new, dd.Verification(results["distributed"], prob.check.n_members, 0.0))
    doc["comparison"] = {name: {k: {"achieved": v["achieved"], "passed": v["passed"]} for k, v in r.items()}
                         for name, r in results.items()}
    report.update_json("design", {"distributed": doc})


def _design_progress(line: str) -> None:
    """A line of :func:`distributed_design.design` (``"DPS bounds: ..."``, ``"loop shaping round
    k: ..."``, ``"DPS prefilter: ..."``, each when that part is done) as the stage's progress: the
    part's name and the stage's fraction (the design spans 2-69 % of a measured stage)."""
    part = line.split(":")[0]
    rounds = re.match(r"loop shaping round (\d+)", part)
    fraction = (0.25 if part.startswith("DPS bounds") else min(0.25 + 0.1 * int(rounds[1]), 0.6) if rounds
                else 0.69 if "prefilter" in part else None)
    progress.report(fraction, f"QFT design: {part} done")


def _large_deflection(report: Report, p: Parameters) -> None:
    L, EI = p.length, p.EI
    rows = []
    for err in (0.01, 0.05):
        phi, y = large_deflection.amplitude_at_error(err, L)
        rows.append({"linear_model_error": err, "tip_rotation_rad": phi, "tip_displacement_mm": y * 1e3,
                     "moment_N_m": phi * EI / L})
    for y_ref in (1e-3, 2e-3):
        phi = 2 * y_ref / L
        rows.append({"linear_model_error": float(large_deflection.linear_error(phi)), "tip_rotation_rad": phi,
                     "tip_displacement_mm": y_ref * 1e3, "moment_N_m": phi * EI / L,
                     "note": f"the paper's {y_ref * 1e3:g} mm reference"})
    report.rows("dps_large_deflection", "Circular arc under the actuation moment: where the linear model "
                "(y = T_a L^2 / 2EI) overestimates the tip displacement by 1 % and 5 %", rows)
    phi = np.linspace(1e-3, 1.0, 300)
    fig = Figure(figsize=(7.5, 4.2))
    ax = fig.subplots()
    ax.plot(large_deflection.arc_tip(phi, L)[0] * 1e3, 100 * large_deflection.linear_error(phi))
    for y_ref in (1.0, 2.0):
        ax.axvline(y_ref, color="k", ls=":", lw=1)
    for err in (1.0, 5.0):
        ax.axhline(err, color="grey", ls="--", lw=1)
    ax.set_xlabel("true (arc) tip displacement, mm")
    ax.set_ylabel("linear model error, %")
    ax.grid(True, alpha=0.3)
    report.figure("dps_large_deflection", fig, "Large deflection: the linear model's error against the circular "
                  "arc; dotted: the paper's 1 mm step and 2 mm sines, dashed: 1 % and 5 %")
    M = np.linspace(0.0, 2e-3, 5) * 2 * EI / L**2          # linear tip displacement 0..2 mm
    weight = 30e-6 * large_deflection.G_STANDARD
    hanging = large_deflection.elastica_tip(M, EI, L, weight, 0.0)
    k = math.sqrt(weight / EI)
    tension_linear = M / weight * (1 - 1 / math.cosh(k * L))
    sideways = large_deflection.elastica_tip(M, EI, L, weight, math.pi / 2)
    rows = [{"moment_N_m": float(m), "linear_mm": float(m * L**2 / (2 * EI)) * 1e3,
             "arc_mm": float(large_deflection.arc_tip(m * L / EI, L)[0]) * 1e3,
             "hanging_30mg_elastica_mm": float(h) * 1e3, "hanging_30mg_linear_mm": float(t) * 1e3,
             "horizontal_30mg_elastica_mm": float(s) * 1e3}
            for m, h, t, s in zip(M, hanging, tension_linear, sideways)]
    report.rows("dps_elastica", "Elastica with the 30 mg tip mass's weight: hanging tip-down (weight along the "
                "axis) and horizontal (weight across the bending plane)", rows)
    report.text(
        f"The paper's references sit far below the 1 % point: a 1 mm step needs a tip rotation of "
        f"{2e-3 / L:.3g} rad and the linear model errs there by "
        f"{float(large_deflection.linear_error(2e-3 / L)):.2%}, 2 mm sines by "
        f"{float(large_deflection.linear_error(4e-3 / L)):.2%}; 1 % is reached at "
        f"{large_deflection.amplitude_at_error(0.01, L)[1] * 1e3:.3g} mm, 5 % at "
        f"{large_deflection.amplitude_at_error(0.05, L)[1] * 1e3:.3g} mm. The tip mass's weight matters much more: "
        f"hanging, 30 mg stretch the beam (k L = {k * L:.3g}) and lower its static gain by "
        f"{1 - tension_linear[1] / (M[1] * L**2 / (2 * EI)):.0%} (the linear tension-stiffened model agrees with the "
        f"elastica to {abs(hanging[1] / tension_linear[1] - 1):.1%} at 1 mm); horizontal, the weight alone bends the tip "
        f"{-sideways[0] * 1e3:.3g} mm ({-sideways[0] / L:.0%} of L, the linear beam says "
        f"{weight * L**3 / (3 * EI) * 1e3:.3g} mm): the paper's linear, gravity-free model does not hold there. "
        "The paper does not state the orientation.")
