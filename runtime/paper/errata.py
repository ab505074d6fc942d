"""The errata list of the paper: symbolic findings of the derivations and numeric findings of the model.

Symbolic errata come from :mod:`trilayer.generated.errata` (printed equations compared with their
sympy derivation when ``trilayer derive`` ran). Numeric errata are computed now by the runtime:
printed tables that the model does not reproduce, or that contradict each other
(:func:`admittance_findings`, :func:`mechanics_findings`, built on
:mod:`trilayer.runtime.paper.admittance_check` and :mod:`trilayer.runtime.paper.mechanics_check`).
Every record has the keys ``key`` (a stable identifier, e.g. ``"eq10.num.s3"`` or
``"table5.zero_mass_row"``: look findings up by it, never by their text), ``where``,
``printed``, ``derived``, ``consequence`` and ``kind`` (``"symbolic"`` or ``"numeric"``), plus
``what`` where the finding concerns one part of an equation.
"""

from __future__ import annotations

import math
from typing import Any

import numpy
import threadpoolctl

from trilayer.generated.errata import ERRATA
from trilayer.runtime.model import fem
from trilayer.runtime.model.admittance import identifiable_groups
from trilayer.runtime.model.identification import GolubevResult, golubev, identify
from trilayer.runtime.model.params import Parameters, paper
from trilayer.runtime.model.validation import check_parameters
from trilayer.runtime.paper.admittance_check import eq11_comparison, table2_comparison
from trilayer.runtime.paper.mechanics_check import (implied_stiffness_scale, load_comparison,
                                                    rayleigh_damping_spread, relative_difference,
                                                    table4, table5, table5_element_count)
from trilayer.runtime.paper.tables import (TABLE2_PRINTED, TABLE4_EXPERIMENTAL, TABLE4_PRINTED,
                                           TABLE5_PRINTED, half_unit, printed_decimals,
                                           table2_printed, table2_resolution)

__all__ = ["symbolic", "numeric", "collect", "by_key", "admittance_findings",
           "mechanics_findings"]

_KEYS = ("key", "where", "what", "printed", "derived", "consequence")


def _record(entry: dict[str, Any], kind: str) -> dict[str, str]:
    record = {key: str(entry[key]) for key in _KEYS if key in entry}
    missing = [key for key in ("key", "where", "printed", "derived", "consequence")
               if key not in record]
    if missing:
        raise ValueError(f"erratum {entry!r} lacks {missing}")
    record["kind"] = kind
    return record


def symbolic() -> list[dict[str, str]]:
    """Printed equations that disagree with their derivation (from ``generated/errata.py``).

    Returns
    -------
    list of dict
        one record per finding, in paper order (module docstring).
    """
    return [_record(entry, "symbolic") for entry in ERRATA]


def numeric(p: Parameters | None = None, **admittance_options: Any) -> list[dict[str, str]]:
    """Printed tables and intervals that the model, run now with ``p``, does not reproduce.

    Parameters
    ----------
    p : Parameters, optional
        parameter set; default :func:`trilayer.runtime.model.params.paper`.
    **admittance_options
        passed to :func:`admittance_findings` (e.g. a precomputed ``golubev_result``).

    Returns
    -------
    list of dict
        one record per finding (module docstring).
    """
    p = paper() if p is None else check_parameters(p)
    # one BLAS thread: the findings' linear algebra is small (FEM eigenproblems of a few dozen
    # unknowns, the identification fits), where threads only add CPU time; process-wide
    with threadpoolctl.threadpool_limits(1, user_api="blas"):
        findings = admittance_findings(p, **admittance_options) + mechanics_findings(p)
    return [_record(entry, "numeric") for entry in findings]


def collect(p: Parameters | None = None, **admittance_options: Any) -> list[dict[str, str]]:
    """The whole errata list, symbolic findings first, each group in paper order.

    Parameters
    ----------
    p : Parameters, optional
        parameter set of the numeric findings; default
        :func:`trilayer.runtime.model.params.paper`.
    **admittance_options
        passed to :func:`admittance_findings`.

    Returns
    -------
    list of dict
        one record per finding (module docstring); keys are unique.
    """
    return symbolic() + numeric(p, **admittance_options)


def by_key(findings: list[dict[str, str]]) -> dict[str, dict[str, str]]:
    """Index findings by their ``key``.

    Parameters
    ----------
    findings : list of dict
        records as returned by :func:`collect`, :func:`symbolic` or :func:`numeric`.

    Returns
    -------
    dict
        ``{key: record}``, in the order of ``findings``.

    Raises
    ------
    ValueError
        If a record has no key or two records share one.
    """
    out: dict[str, dict[str, str]] = {}
    for record in findings:
        key = record.get("key") if isinstance(record, dict) else None
        if not key:
            raise ValueError(f"findings: record {record!r} has no 'key'")
        if key in out:
            raise ValueError(f"findings: key {key!r} occurs twice")
        out[key] = record
    return out


# --------------------------------------------------------------------------------------------
# numeric findings


def admittance_findings(p: Parameters | None = None,
                        golubev_result: GolubevResult | None = None) -> list[dict[str, str]]:
    """Numeric findings of the admittance part: Table 2 and Eq. (11) vs the model, computed now.

    Parameters
    ----------
    p : Parameters, optional
        Table 1 parameters (default :func:`~trilayer.runtime.model.params.paper`).
    golubev_result : GolubevResult, optional
        to reuse a computed :func:`~trilayer.runtime.model.identification.golubev`
        (default: computed from ``p``).

    Returns
    -------
    list of dict
        keys ``key``, ``where``, ``what``, ``printed``, ``derived``, ``consequence`` (strings),
        like :data:`trilayer.generated.errata.ERRATA`.
    """
    p = paper() if p is None else check_parameters(p)
    out = []
    # Table 2 vs Table 1
    rows = table2_comparison(p)
    worst = max(rows, key=lambda r: abs(r["relative_error"]) if r["printed"] != "0" else 0)
    n_ok = sum(r["within_printed_digits"] for r in rows if r["printed"] != "0")
    n_all = sum(r["printed"] != "0" for r in rows)
    fit = identify(table2_printed((3, 4)), p, sigma=table2_resolution((3, 4)))
    g, g1 = fit.groups, identifiable_groups(p)
    out.append({
        "key": "table2.table1", "where": "Table 2", "what": "poles and zeros of the 2-, 3-, 4-term series vs Table 1",
        "printed": f"e.g. {worst['kind']} {worst['index']} of the {worst['n_terms']}-term model: "
                   f"{worst['printed']}",
        "derived": f"{worst['computed']:.4g} with Table 1 ({worst['relative_error']:+.1%}); "
                   f"{n_ok} of {n_all} non-zero entries agree to the printed digits",
        "consequence": "Table 2 was not computed with Table 1. Fitting the 3- and 4-term rows "
                       f"gives D/h^2 = {g['D/h^2']:.5g} 1/s (Table 1: {g1['D/h^2']:.5g}), "
                       f"D/(h delta) = {g['D/(h*delta)']:.5g} 1/s (Table 1: "
                       f"{g1['D/(h*delta)']:.5g}), RC = {g['R*C']:.5g} s (Table 1: "
                       f"{g1['R*C']:.5g}); h/delta = {g['D/h^2'] ** -1 * g['D/(h*delta)']:.5g} "
                       f"(Table 1: {p.h / p.delta:.5g}). With D = {p.D:g} this is "
                       f"h = {math.sqrt(p.D / g['D/h^2']) * 1e6:.4g} um, delta = "
                       f"{p.D / (math.sqrt(p.D / g['D/h^2']) * g['D/(h*delta)']) * 1e9:.4g} nm; "
                       "R and C are not separable from poles and zeros. Max residual "
                       f"{fit.max_abs_residual:.2f} half-units of the last printed digit.",
    })
    # the 2-term row cannot be reproduced by any parameters
    fit2 = identify(table2_printed((2,)), p, sigma=table2_resolution((2,)))
    joint = {r["printed"]: r for r in table2_comparison(p, fit.parameters) if r["n_terms"] == 2}
    off = [f"{text} (predicted {joint[text]['identified']:.4g}, "
           f"{abs(joint[text]['identified'] - float(text)) / half_unit(text):.0f} half-units)"
           for text in TABLE2_PRINTED[2][0] + TABLE2_PRINTED[2][1][1:]
           if not joint[text]["identified_within_printed_digits"]]
    out.append({
        "key": "table2.two_term_row", "where": "Table 2, two-term row",
        "what": "internal consistency of the 2-term poles and zeros",
        "printed": ", ".join(TABLE2_PRINTED[2][0]) + " / " + ", ".join(TABLE2_PRINTED[2][1]),
        "derived": "the best fit of this row alone misses by up to "
                   f"{fit2.max_abs_residual:.1f} half-units of the last printed digit; the "
                   "parameters that reproduce the 3- and 4-term rows predict other values for "
                   + "; ".join(off),
        "consequence": "no parameter set of the model gives this row to its printed digits "
                       "(5 numbers, 3 identifiable groups): the row is not consistent with "
                       "Eq. (9) truncated after two terms, nor with the rows below it.",
    })
    # Eq. (11) vs the Golubev procedure on Table 1
    res = golubev(p) if golubev_result is None else golubev_result
    comp = eq11_comparison(res)
    apart = [r["coefficient"] for r in comp if not r["overlap"]]
    a1 = comp[0]
    R_lo, R_hi = 0.5 / a1["printed_hi"], 0.5 / a1["printed_lo"]
    slope = 0.5 * p.C * (1 + p.h / p.delta)
    slope_lo = comp[2]["printed_lo"] / comp[5]["printed_hi"]
    slope_hi = comp[2]["printed_hi"] / comp[5]["printed_lo"]
    out.append({
        "key": "eq11.table1", "where": "Eq. (11)", "what": "interval third-order admittance vs Table 1",
        "printed": "; ".join(f"{r['coefficient']} in [{r['printed_lo']:g}, {r['printed_hi']:g}]"
                             for r in comp),
        "derived": "; ".join(f"{r['coefficient']} in [{r['computed_lo']:.4g}, "
                             f"{r['computed_hi']:.4g}]" for r in comp)
                   + " (Table 1 +-10 % on D, R, C, delta; sine sweep and step)",
        "consequence": f"coefficients {', '.join(apart) or 'none'} do not overlap. Read as "
                       f"Y(infinity) = 1/(2R), the printed a1 implies R in [{R_lo:.3g}, {R_hi:.3g}] ohm (Table 1: "
                       f"{p.R:g}); the printed low-frequency capacitance a3/b3 in "
                       f"[{slope_lo:.3g}, {slope_hi:.3g}] F vs C (1 + h/delta)/2 = {slope:.3g} F; "
                       f"b1 = sum of the poles <= {comp[3]['printed_hi']:g} 1/s leaves no pole near 1/(RC) = "
                       f"{1 / (p.R * p.C):.4g} 1/s. Eq. (11) is not a reduction of Eq. (8) with "
                       "Table 1 (it comes from ref. [17]).",
    })
    return out


def mechanics_findings(p: Parameters | None = None) -> list[dict[str, str]]:
    """Numeric findings of the mechanics part (Sec. 3.3): Tables 4, 5, Eq. (24), (31)-(32).

    Parameters
    ----------
    p : Parameters, optional
        default :func:`trilayer.runtime.model.params.paper`.

    Returns
    -------
    list of dict
        keys ``key``, ``where``, ``printed``, ``derived``, ``consequence`` (strings), like
        :data:`trilayer.generated.errata.ERRATA`.
    """
    p = paper() if p is None else check_parameters(p)
    errata: list[dict[str, str]] = []

    scale, p_implied = implied_stiffness_scale(p)
    errata.append(dict(
        key="table4.level", where="Table 4, absolute level",
        printed=f"six elements: {TABLE4_PRINTED[6][0]} Hz for the experimental 14.2 Hz",
        derived=(f"rho_a identified from 14.2 Hz with the analytic beam gives "
                 f"{float(fem.from_parameters(p, 6, n_modes=1).frequencies[0]):.4f} Hz; the printed "
                 f"table implies EI/rho_a larger by a factor {scale:.7f}"),
        consequence=("the paper's (unstated) EI/rho_a differs from the identified one by "
                     f"{(scale - 1) * 1e6:.0f} ppm; with it every printed Table 4 value is "
                     "reproduced within one unit of its last digit except the rows named below")))

    # Table 4 entries that the scale-corrected model does not reproduce
    for r in table4(p_implied):
        if r["n_elements"] is not None and r["printed"] is not None \
                and abs(r["last_digit_units"]) > 1:
            errata.append(dict(
                key=f"table4.n{r['n_elements']}.mode{r['mode']}",
                where=f"Table 4, {r['row']}, mode {r['mode']}",
                printed=f"{r['printed']} Hz",
                derived=(f"{r['computed']:.{printed_decimals(r['printed']) + 1}f} Hz with the implied "
                         f"EI/rho_a ({r['last_digit_units']:+.1f} units of the last digit)"),
                consequence=("not a discretisation effect: every other entry of the row and "
                             "column is reproduced; most likely a misprinted digit")))

    # Table 5, 0 mg row vs Table 4, six elements
    t5 = table5_element_count()
    n_best = t5["best"]
    worst = {n: max(abs(r["last_digit_units"]) for r in table5(p_implied, n_elements=n))
             for n in (n_best, 6)}
    errata.append(dict(
        key="table5.zero_mass_row", where="Table 5, 0 mg row",
        printed=f"{TABLE5_PRINTED[0.0]} Hz (Table 4, six elements: {TABLE4_PRINTED[6][0]} Hz)",
        derived=(f"f1(n)/f1(6) of the model equals the printed ratio "
                 f"{t5['printed_ratio']:.7f} for n = {n_best} elements "
                 f"({t5['computed_ratios'][n_best]:.7f}; n = 6 gives 1)"),
        consequence=(f"Table 5 was computed with {n_best} elements, not the six the text says "
                     f"converge: with the implied EI/rho_a, {n_best} elements reproduce all "
                     f"four rows within {worst[n_best]:.2f} units of the last digit, six "
                     f"elements miss the 0 mg row by {worst[6]:.1f} units (the tip-mass rows "
                     f"are insensitive to the mesh)")))

    # experimental row
    f6 = fem.from_parameters(p, 6, n_modes=3).frequencies
    errs = [relative_difference(float(f6[k]), e) for k, e in enumerate(TABLE4_EXPERIMENTAL)]
    errata.append(dict(
        key="table4.experimental", where="Table 4, experimental row",
        printed=", ".join(f"{e} Hz" for e in TABLE4_EXPERIMENTAL),
        derived=("six elements, rho_a from 14.2 Hz: "
                 + ", ".join(f"{float(f):.4f} Hz ({100 * e:+.2f} %)" for f, e in zip(f6, errs))),
        consequence=("mode 1 agrees by construction (rho_a is identified from it; the paper "
                     "gives no density), modes 2 and 3 are predictions within "
                     f"{100 * max(abs(e) for e in errs[1:]):.1f} %")))

    # printed load vector
    lc = load_comparison(p, omega=numpy.array([1.0]))
    errata.append(dict(
        key="eq23_24.load.numeric", where="Eq. (23)-(24), numerically",
        printed=(f"int N' dx: static tip deflection {lc['static_printed']:.4e} m per N m "
                 f"(= L^3/(3 EI) = {lc['analytic_static_printed']:.4e})"),
        derived=(f"int N'' dx: {lc['static_derived']:.4e} m per N m "
                 f"(= L^2/(2 EI) = {lc['analytic_static_derived']:.4e})"),
        consequence=(f"the printed load scales the static gain by {lc['static_ratio']:.4f} "
                     f"(= 2L/3 in metres) and reweights the modes (modal residue ratios "
                     + ", ".join(f"{r:.4f}" for r in lc["peak_ratios"]) + " for modes 1-3)")))

    # Rayleigh damping cannot give constant zeta
    rd = rayleigh_damping_spread(p)
    errata.append(dict(
        key="eq31_32.rayleigh", where="Eq. (31)-(32)",
        printed="alpha M + beta K with alpha + beta omega^2 = 2 zeta omega for every mode",
        derived=(f"fitted to zeta = {p.damping_ratio} on modes 1, 2: zeta_3 = "
                 f"{rd['zeta'][2]:.4f}, zeta_{len(rd['zeta'])} = {rd['zeta'][-1]:.3g}"),
        consequence=("two constants fix zeta on two modes only; the package uses modal damping "
                     "(zeta on every mode), which is what Eq. (35)-(37) actually use")))
    return errata
