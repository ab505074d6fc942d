"""The model part of the report: admittance, Table 2, Eq. (10)/(11), FEM Tables 4/5, errata.

Every section is computed from the package's own modules; see :mod:`trilayer.runtime.report.reproduce`.
"""

from __future__ import annotations

from typing import Any

from trilayer.runtime.model import admittance, fem, identification
from trilayer.runtime.model.convergence import fem_convergence, series_convergence
from trilayer.runtime.model.params import Parameters
from trilayer.runtime.paper import admittance_check, errata, mechanics_check, tables
from trilayer.runtime.report.formula import Formula
from trilayer.runtime.report.html import Report

__all__ = ["admittance_section", "fem_section", "errata_section"]


def admittance_section(report: Report, p: Parameters, golubev: identification.GolubevResult) -> None:
    from trilayer.runtime.report import figures_admittance

    report.heading("Model")
    report.heading("Electrochemical admittance", 3)
    groups = admittance.identifiable_groups(p)
    omega = figures_admittance.DEFAULT_OMEGA
    conv = series_convergence(p, omega)
    report.text(
        "The admittance Y(s) = I(s)/V(s) of Eq. (8) is infinite-dimensional (tanh of the diffusion "
        "depth); Eq. (9) expands it into N-term rational models. With these parameters the "
        f"slowest diffusion pole is at {conv[0]['slowest_pole_rad_s']:.4g} rad/s and 1/(RC) = "
        f"{1 / (p.R * p.C):.4g} rad/s. Y depends on D, h, delta only through D/h^2 = "
        f"{groups['D/h^2']:.5g} 1/s and D/(h delta) = {groups['D/(h*delta)']:.5g} 1/s (plus R and C). "
        f"Over {omega[0]:g} to {omega[-1]:g} rad/s the 3-term model (Eq. 10) is within "
        f"{conv[2]['max_relative_error']:.2%} of Eq. (8), the 8-term model within "
        f"{conv[-1]['max_relative_error']:.2%}.")
    report.rows("series_convergence",
              "N-term series admittance (Eq. 9) vs the exact Eq. (8): max relative error", conv,
              units={"at_omega_rad_s": "rad/s", "slowest_pole_rad_s": "rad/s"},
              labels={"n_terms": "terms N", "max_relative_error": "max |Y_N/Y - 1|",
                      "at_omega_rad_s": "at ω", "n_poles": "poles", "slowest_pole_rad_s": "slowest pole"})
    report.figure("fig04_admittance", figures_admittance.fig4(p),
                  "Fig. 4 equivalent: Bode plot of the exact admittance and its 2-, 3-, 4-term series. "
                  "Look at the frequency where each truncation leaves the exact curve: the more "
                  "terms, the higher.")

    # Table 2 and identification
    fit = identification.identify(tables.table2_printed((3, 4)), p,
                                  sigma=tables.table2_resolution((3, 4)))
    rows = admittance_check.table2_comparison(p, fit.parameters)
    nonzero = [r for r in rows if r["printed"] != "0"]
    ok1 = sum(r["within_printed_digits"] for r in nonzero)
    ok2 = {n: (sum(r["identified_within_printed_digits"] for r in nonzero if r["n_terms"] == n),
               sum(r["n_terms"] == n for r in nonzero)) for n in (2, 3, 4)}
    report.text(
        f"Table 2 lists the poles and zeros of the 2-, 3- and 4-term models. Computed with these "
        f"parameters only {ok1} of the {len(nonzero)} non-zero entries agree to the printed digits. "
        "The poles and zeros identify three groups (D/h^2, D/(h delta), RC); fitted to the 3- and "
        f"4-term rows they reproduce {ok2[3][0]} of {ok2[3][1]} and {ok2[4][0]} of {ok2[4][1]} "
        f"entries of those rows to every printed digit (max residual {fit.max_abs_residual:.2f} "
        "half-units of the last digit), but only "
        f"{ok2[2][0]} of {ok2[2][1]} of the 2-term row, which no parameter set reproduces (Errata). "
        "Normalised singular values of the fit Jacobian in log(D, h, delta, R, C): "
        + ", ".join(f"{s:.2g}" for s in fit.singular_values)
        + " - the two near-zero ones are the directions that poles and zeros cannot see.")
    report.rows("table2", "Table 2: poles and zeros as printed, computed with the parameters, "
              "and computed with the parameters identified from the 3- and 4-term rows", rows,
              units={k: "rad/s" for k in ("printed", "computed", "identified")},
              labels={"n_terms": "terms N", "relative_error": "computed / printed - 1",
                      "identified_relative_error": "identified / printed - 1"})
    g_fit = fit.groups
    report.table("table2_identification", "Identified groups (3- and 4-term rows of Table 2) vs "
                 "the parameter set", ["group", "unit", "parameter set", "identified from Table 2",
                                       "identified / parameter set"],
                 [[k, u, groups[k], g_fit[k], g_fit[k] / groups[k]] for k, u in
                  (("D/h^2", "1/s"), ("D/(h*delta)", "1/s"), ("R*C", "s"))])

    # Eq. (10)
    eq10 = admittance_check.eq10_comparison(p)
    bad = [r for r in eq10 if r["status"] == "erratum"]
    template = [e for e in errata.symbolic() if e["key"] == "eq10.num.template"]
    report.text(
        "Eq. (10) is the 3-term model written out. Its coefficients were derived symbolically "
        "(trilayer derive) and compared with the printed ones: "
        f"{sum(r['status'] == 'agrees' for r in eq10)} of {len(eq10)} agree exactly; "
        + "; ".join(f"the {r['polynomial']}(s) coefficient of s^{r['power']} is misprinted (printed/derived "
                    f"= {r['printed_over_derived']:.4g} at these parameters)" for r in bad)
        + (". The numerator template itself is misprinted too: " + template[0]["consequence"]
           if template else "."))
    report.rows("eq10", "Eq. (10): printed vs derived coefficients (ascending powers), at "
              "the parameter set's values", eq10,
              ["polynomial", "power", "status", "printed_value", "derived_value",
               "printed_over_derived", "printed_expression", "derived_expression"],
              units={"printed_value": "SI", "derived_value": "SI"},
              labels={"power": "power of s", "printed_over_derived": "printed / derived"})

    # Eq. (11)
    comparison = admittance_check.eq11_comparison(golubev)
    apart = [r["coefficient"] for r in comparison if not r["overlap"]]
    report.text(
        "Eq. (11) is an interval third-order admittance obtained with the 'Golubev method'. The "
        f"package repeats the procedure: {len(golubev.members)} parameter-box members (nominal and "
        f"the vertices of +-{_box_text()}), each identified with the third-order structure from a sine "
        f"sweep and a step response ({len(golubev.signals)} fits, max relative fit error "
        f"{golubev.errors.max():.2g}), coefficient-wise hull. "
        + (f"The printed intervals of {', '.join(apart)} do not even overlap the computed ones: "
           "Eq. (11) is not a reduction of Eq. (8) with Table 1 (Errata)." if apart else
           "Every printed interval overlaps the computed one."))
    report.rows("eq11", "Eq. (11): printed coefficient intervals vs the package's Golubev "
              "intervals (SI units of each coefficient)", comparison,
              labels={"printed_lo": "printed low", "printed_hi": "printed high",
                      "computed_lo": "computed low", "computed_hi": "computed high",
                      "overlap": "intervals overlap"})
    report.figure("fig05_interval_admittance", figures_admittance.fig5(p, golubev),
                  "Fig. 5 equivalent: Bode envelope of the computed interval model (dash-dotted edges) "
                  "and of Eq. (11) as printed (orange band) vs the exact admittance over the "
                  "parameter box (dotted). Look at whether each band covers the dotted range: "
                  "where it does not, the interval model misses members of the real plant.")


def _box_text() -> str:
    return ", ".join(f"{100 * v:g} % on {k}" for k, v in identification.GOLUBEV_BOX.items())


def fem_section(report: Report, p: Parameters, golubev: identification.GolubevResult) -> None:
    from trilayer.runtime.report import figures_mechanics

    report.heading("Mechanics: finite elements", 3)
    scale, p_implied = mechanics_check.implied_stiffness_scale(p)
    t4, t4i = mechanics_check.table4(p), mechanics_check.table4(p_implied)
    rows = []
    for r, ri in zip(t4, t4i):
        row = dict(r)
        if r["n_elements"] is not None:
            row |= {"computed_with_implied_EI_over_rho_a": ri["computed"],
                    "implied_last_digit_units": ri["last_digit_units"]}
        rows.append(row)
    misses = [r for r in t4i if r["n_elements"] is not None and r["printed"] is not None
              and abs(r["last_digit_units"]) > 1]
    f6 = fem.from_parameters(p, 6, n_modes=3).frequencies
    report.text(
        "The cantilever is modelled with cubic Hermite beam elements of the composite section "
        f"(EI = {p.EI:.4g} N m^2). The paper gives no density: rho_a = {p.rho_a:.4g} kg/m "
        "is identified from the measured 14.2 Hz fundamental with the analytic beam, so six "
        "elements give " + ", ".join(f"{f:.4f}" for f in f6) + " Hz for the first three modes "
        "(measured 14.2, 89.5, 252.1 Hz). The printed Table 4 implies an EI/rho_a larger by a factor "
        f"{scale:.7f}; with it every printed entry is reproduced within one unit of its last digit"
        + (" except " + ", ".join(f"{r['row'].lower()} mode {r['mode']} (printed {r['printed']}, "
                                  f"computed {r['computed']:.5f})" for r in misses) if misses else "")
        + ".")
    report.rows("table4", "Table 4: natural frequencies as printed vs computed with the "
              "identified rho_a and with the EI/rho_a the printed table implies", rows,
              units={"printed": "Hz", "computed": "Hz", "computed_with_implied_EI_over_rho_a": "Hz",
                     "last_digit_units": "last printed digit", "implied_last_digit_units":
                     "last printed digit"},
              labels={"n_elements": "elements", "relative_difference": "computed / printed - 1",
                      "last_digit_units": "computed - printed",
                      "computed_with_implied_EI_over_rho_a": "computed with the implied EI/rho_a",
                      "implied_last_digit_units": "implied - printed"})
    report.rows("table4_pattern", "Table 4, scale-free: frequencies over the 7-element "
              "fundamental, printed vs computed (independent of the unknown density; ratios)",
              mechanics_check.table4_pattern(),
              labels={"n_elements": "elements", "relative_difference": "computed / printed - 1",
                      "resolution": "printed resolution of the ratio"})
    conv = fem_convergence(p)
    report.text("Convergence to the analytic clamped-free Euler-Bernoulli beam: with six elements "
                + ", ".join(f"mode {r['mode']} is off by {r['relative_error']:.2e}"
                            for r in conv if r["n_elements"] == 6)
                + " (the error of a Hermite cubic element falls as h^4).")
    report.rows("fem_convergence", "FEM natural frequencies vs the analytic cantilever", conv,
                units={"fem_hz": "Hz", "analytic_hz": "Hz"},
                labels={"n_elements": "elements", "fem_hz": "FEM", "analytic_hz": "analytic",
                        "relative_error": "FEM / analytic - 1"})

    t5 = mechanics_check.table5_element_count()
    best = t5["best"]
    rows5 = []
    for r6, r6i, rbi in zip(mechanics_check.table5(p), mechanics_check.table5(p_implied), mechanics_check.table5(p_implied, best)):
        rows5.append({"tip_mass_mg": 1e6 * r6["tip_mass"], "printed": r6["printed"],
                      "computed_6_elements": r6["computed"],
                      "relative_difference": r6["relative_difference"],
                      "computed_6_elements_implied": r6i["computed"],
                      "implied_6_last_digit_units": r6i["last_digit_units"],
                      f"computed_{best}_elements_implied": rbi["computed"],
                      f"implied_{best}_last_digit_units": rbi["last_digit_units"]})
    report.text(
        "Table 5 gives the fundamental for tip masses of 0 to 40 mg. Its 0 mg row "
        f"({tables.TABLE5_PRINTED[0.0]} Hz) is not Table 4's six-element value ({tables.TABLE4_PRINTED[6][0]} Hz): "
        f"the printed ratio {t5['printed_ratio']:.7f} is the model's f1(n)/f1(6) for n = {best} "
        "elements, so Table 5 was computed with that mesh (Errata).")
    report.rows("table5", "Table 5: fundamental vs tip mass, printed vs computed", rows5,
                units={"tip_mass_mg": "mg", "printed": "Hz", "computed_6_elements": "Hz",
                       "computed_6_elements_implied": "Hz", f"computed_{best}_elements_implied": "Hz",
                       "implied_6_last_digit_units": "last printed digit",
                       f"implied_{best}_last_digit_units": "last printed digit"},
                labels={"tip_mass_mg": "tip mass", "relative_difference": "computed / printed - 1",
                        "computed_6_elements": "6 elements",
                        "computed_6_elements_implied": "6 elements, implied EI/rho_a",
                        "implied_6_last_digit_units": "6 elements, implied - printed",
                        f"computed_{best}_elements_implied": f"{best} elements, implied EI/rho_a",
                        f"implied_{best}_last_digit_units": f"{best} elements, implied - printed"})

    report.figure("fig09_mode_shapes", figures_mechanics.mode_shapes(p),
                  "Fig. 9 equivalent: the first five mode shapes (six Hermite elements). Look at the "
                  "nodes (zero crossings): mode j has j - 1 of them.")
    report.figure("fig10_voltage_to_tip", figures_mechanics.bode_voltage_to_tip(
        p, admittances=figures_mechanics.fig10_admittances(p, golubev)),
        "Fig. 10 equivalent: voltage to tip displacement (mm/V) with the exact admittance, the "
        "3-term series and the midpoint of the computed interval model. Look at where the curves "
        "part: the rational admittances follow the exact one up to the first resonance peak.")
    report.figure("fig12_tip_masses", figures_mechanics.bode_tip_masses(p),
                  "Fig. 12 equivalent: voltage to tip displacement for tip masses 0, 10, 30, 40 mg. "
                  "Look at the first resonance peak: it moves to lower frequency as the tip mass "
                  "grows (the legend gives each fundamental).")


def errata_section(report: Report, findings: list[dict[str, str]]) -> None:
    report.heading("Errata")
    kinds = {k: sum(f["kind"] == k for f in findings) for k in ("symbolic", "numeric")}
    report.text(
        f"{len(findings)} findings: {kinds['symbolic']} symbolic (a printed equation differs from "
        f"its sympy derivation; recorded by trilayer derive in generated/errata.py) and "
        f"{kinds['numeric']} numeric (a printed table or interval that the model, run now, does not "
        "reproduce). Each row says what is printed, what is derived or computed, and what follows "
        "for a reader who uses the printed form. The same list is errata.json.")
    def shown(f: dict[str, str], key: str) -> Any:
        # a symbolic erratum's printed and derived forms are sympy expressions: MathML in the
        # page, readable plain text (^, ·, Greek letters) in the CSV
        return Formula(f[key]) if f["kind"] == "symbolic" else f[key]

    report.table("errata", "Errata of the paper", ["where", "what", "kind", "printed", "derived",
                                                   "consequence"],
                 [[f["where"], f.get("what", ""), f["kind"], shown(f, "printed"), shown(f, "derived"),
                   f["consequence"]] for f in findings])
    report.json("errata", findings)
