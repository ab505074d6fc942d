"""Evaluation of a design on the paper's control problem: dense checks, cost, the distributed check.

Part of :mod:`trilayer.runtime.paper.actuator_control`.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from trilayer.runtime.model import admittance as _admittance
from trilayer.runtime.model import identification as _identification
from trilayer.runtime.model import params as _params
from trilayer.runtime.model import plant as _plant
from trilayer.runtime import progress, qft
from trilayer.runtime.paper.control_problem import (SIGNAL_TIME, SPEC_NAMES, STEP_TIME, DISTURBANCE_TIME,
                                                   ControlProblem, sine_reference, square_reference)
from trilayer.runtime.paper.designs import Design
from trilayer.runtime.paper.tables import (DISTURBANCE_BAND, TIP_MASS_RANGE, table2_printed)
from trilayer.runtime.qft import (ClosedLoopFamily, Controller, FamilyTimeResponse, StateSpaceFamily, closed_loop_family, simulate_family)

__all__ = ['current_family', 'open_loop', 'Evaluation', 'evaluate', 'design_json', 'load_design', 'comparison_rows', 'DistributedCheck', 'distributed_check', 'DISTRIBUTED_BOX']

# --------------------------------------------------------------------------------------------
# evaluation
# --------------------------------------------------------------------------------------------

def current_family(fam: _plant.PlantFamily) -> StateSpaceFamily:
    """The plant family with a second output, the actuator current ``I = Y(s) u`` (A).

    States: the plant's modal states, then a controllable-canonical realisation of ``Y_i(s)``
    (third order, coefficients of order 1..100: well conditioned) driven by the same input.
    The extra states are not observable in the displacement, so the displacement and the
    closed-loop poles of the loop are unchanged (the closed loop gains the stable admittance
    poles).

    Parameters
    ----------
    fam : PlantFamily
        rational admittance.

    Returns
    -------
    StateSpaceFamily
        batch last, outputs ``(displacement, current)``.
    """
    A, B, C, D = (np.moveaxis(x, -1, 0) for x in fam.to_statespace_arrays())  # batch first here
    num, den = np.asarray(fam.num, float), np.asarray(fam.den, float)
    num = np.concatenate([np.zeros((num.shape[0], den.shape[1] - num.shape[1])), num], axis=1)
    lead = den[:, :1]
    num, den = num / lead, den / lead
    d = num[:, 0]                                       # Y(inf)
    r = num[:, 1:] - d[:, None] * den[:, 1:]            # strictly proper remainder, descending
    m, k = num.shape[0], den.shape[1] - 1
    Ay = np.zeros((m, k, k))
    Ay[:, 0, :] = -den[:, 1:]
    Ay[:, np.arange(1, k), np.arange(k - 1)] = 1.0
    By = np.zeros((m, k, 1))
    By[:, 0, 0] = 1.0
    n = A.shape[1]
    Aa = np.zeros((m, n + k, n + k))
    Aa[:, :n, :n] = A
    Aa[:, n:, n:] = Ay
    Ba = np.concatenate([B, By], axis=1)
    Ca = np.zeros((m, 2, n + k))
    Ca[:, 0, :n] = C[:, 0, :]
    Ca[:, 1, n:] = r
    Da = np.zeros((m, 2, 1))
    Da[:, 0, 0] = D[:, 0, 0]
    Da[:, 1, 0] = d
    return StateSpaceFamily(*(np.moveaxis(x, 0, -1) for x in (Aa, Ba, Ca, Da)))


def open_loop(fam: StateSpaceFamily) -> ClosedLoopFamily:
    """The uncontrolled plant as a 'closed loop' with ``u = 0`` (for the input-disturbance figure).

    Parameters
    ----------
    fam : StateSpaceFamily
        the plant family (e.g. from :func:`current_family`).

    Returns
    -------
    ClosedLoopFamily
        inputs (reference, input disturbance, output disturbance, noise), outputs as those of
        :func:`trilayer.runtime.qft.closed_loop_family`.
    """
    a, b, c, d = fam.a, fam.b, fam.c, fam.d
    n, m = a.shape[0], a.shape[2]
    bb = np.zeros((n, 4, m))
    bb[:, 1:2, :] = b
    zero_row = np.zeros((1, n, m))
    cc = np.concatenate([c[:1], zero_row, -c[:1], c[1:]], axis=0)
    dd = np.zeros((cc.shape[0], 4, m))
    dd[0, 1], dd[0, 2] = d[0, 0], 1.0
    dd[2, 0], dd[2, 1], dd[2, 2] = 1.0, -d[0, 0], -1.0
    dd[3:, 1] = d[1:, 0]
    names = ("output", "control", "error") + tuple(f"extra_{j}" for j in range(1, c.shape[0]))
    return ClosedLoopFamily(a, bb, cc, dd, output_names=names)


#: Time grids of the simulations, s.


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """A design checked on the dense sampling (result of :func:`evaluate`).

    Parameters
    ----------
    design : Design
    check : qft.DesignCheck
        everything the QFT analysis found (stability, frequency checks, step metrics, the
        simulated responses ``"step"``, ``"input_disturbance_step"``, ``"sines"``,
        ``"square"``; extra output 1 of every response is the current in A).
    uncontrolled : FamilyTimeResponse
        the open-loop plant's response to the 1 V input-disturbance step.
    cost : Mapping[str, float]
        cost of feedback: ``G_1e4`` = ``|G(j 1e4)|``, ``G_1e5``, ``noise_amplification``
        (peak over the family and all frequencies of ``|G/(1+L)|``, V/mm) and its frequency,
        per test signal the peak control voltage ``peak_voltage_<test>`` (V) and current
        ``peak_current_<test>`` (A); and for the 1 V input-disturbance step the peak output
        (mm), the largest output over the last quarter of the 4 s run
        (``late_output_...``, the ringing of the lightly damped closed-loop poles) and the
        uncontrolled peak.
    tracking : qft.FrequencyCheck
        ``B_L <= |F T| <= B_U`` over the tracking band (informative, for the figure).
    time_s : float
        evaluation time.
    """

    design: Design
    check: qft.DesignCheck
    uncontrolled: FamilyTimeResponse
    cost: Mapping[str, float]
    tracking: qft.FrequencyCheck
    time_s: float

    @property
    def checks(self) -> dict[str, dict[str, Any]]:
        """``{spec: {"required", "achieved", "passed"}}``, JSON-serialisable (no NaN/inf:
        infinite values are the strings ``"inf"``/``"-inf"``)."""
        c = self.check
        fc = {f.label: f for f in c.frequency}
        st = c.stability
        step = c.step
        req = self.design_requirements
        achieved = {
            "closed_loop_stability": float(st.max_real_part.max()),
            "robust_stability": float(fc["robust_stability"].worst_magnitude.max()),
            "output_disturbance": float(fc["output_disturbance"].worst_magnitude.max()),
            "input_disturbance": float(fc["input_disturbance"].worst_magnitude.max()),
            "step_overshoot": float(step.overshoot.max()),
            "step_settling_time": float(step.settling_time.max()),
            "steady_state_error": float(step.steady_state_error.max()),
        }
        out = {}
        for name in SPEC_NAMES:
            a = achieved[name]
            r = req[name]
            passed = (a < 0.0) if name == "closed_loop_stability" else (a <= r + (
                1e-9 if name == "steady_state_error" else 0.0))
            out[name] = {"required": qft.jsonable(r), "achieved": qft.jsonable(a),
                         "passed": bool(passed)}
        return out

    @property
    def design_requirements(self) -> dict[str, float]:
        """The required value of every spec (stability: the largest real part must be < 0)."""
        s = self.check.step_spec
        fc = {f.label: f for f in self.check.frequency}
        return {"closed_loop_stability": 0.0,
                "robust_stability": float(fc["robust_stability"].weight),
                "output_disturbance": float(fc["output_disturbance"].weight),
                "input_disturbance": float(fc["input_disturbance"].weight),
                "step_overshoot": float(s.overshoot), "step_settling_time": float(s.settling_time),
                "steady_state_error": float(s.steady_state_error)}

    @property
    def passed(self) -> bool:
        """Every required spec holds for every member."""
        return all(v["passed"] for v in self.checks.values())


def evaluate(prob: ControlProblem, design: Design) -> Evaluation:
    """Check a design on the dense sampling of the problem.

    Closed-loop stability of every member (eigenvalues), the three frequency specs on dense
    grids with local refinement of every member's worst point, the unit step (overshoot,
    settling, steady-state error per member), a 1 V step disturbance at the plant input (and
    the uncontrolled plant's response to it), tracking of :func:`sine_reference` (8 s) and
    :func:`square_reference` (8 s), each with the control voltage and the current
    ``I = Y(s) u``; and the cost of feedback.

    Parameters
    ----------
    prob : ControlProblem
    design : Design

    Returns
    -------
    Evaluation
    """
    if not isinstance(prob, ControlProblem):
        raise TypeError(f"prob must be a ControlProblem, got {type(prob).__name__}")
    if not isinstance(design, Design):
        raise TypeError(f"design must be a Design, got {type(design).__name__}")
    t0 = time.perf_counter()
    G, F = design.controller, design.prefilter
    fam = prob.cached("current_family", lambda: current_family(prob.family))
    loops = closed_loop_family(fam, G, F)
    progress.report(0.0, f"{design.name}: closed-loop stability")
    stability = qft.closed_loop_stability(prob.family, G, F)
    progress.report(0.1, f"{design.name}: frequency specs")
    effort_spec = qft.control_effort(1.0, name="noise_amplification")
    checks = qft.check_frequency_specs(
        fam, G, list(prob.frequency_specs) + [effort_spec, prob.tracking], prefilter=F)
    frequency, (effort, track) = checks[:3], checks[3:]
    runs = {"step": (STEP_TIME, {"reference": 1.0}),
            "input_disturbance_step": (DISTURBANCE_TIME, {"input_disturbance": 1.0}),
            "sines": (SIGNAL_TIME, {"reference": sine_reference}),
            "square": (SIGNAL_TIME, {"reference": square_reference})}
    responses = {}
    for k, (name, (t, inputs)) in enumerate(runs.items()):
        progress.report(0.4 + 0.15 * k, f"{design.name}: {name} simulation")
        responses[name] = simulate_family(loops, t, **inputs)
    final = np.full(loops.n_members, np.inf)
    good = np.flatnonzero(stability.stable)
    if good.size:
        sub = ClosedLoopFamily(*(x[..., good] for x in (loops.a, loops.b, loops.c, loops.d)),
                               output_names=loops.output_names)
        final[good] = sub.dcgain()[0, 0]
    for name, res in responses.items():
        if not np.all(np.isfinite(res.output)):
            raise ValueError(f"the {name} simulation of design {design.name!r} is not finite "
                             "(unstable members?)")
    step = qft.step_metrics(STEP_TIME, responses["step"].output, final, 1.0,
                                 prob.step_spec.settling_band,
                                 control_effort=responses["step"].control)
    check = qft.DesignCheck(stability, tuple(frequency), step, prob.step_spec, {}, {},
                                 responses)
    uncontrolled = prob.cached("uncontrolled_input_disturbance_step", lambda: simulate_family(
        open_loop(fam), DISTURBANCE_TIME, input_disturbance=1.0))  # the same for every design
    i = effort.worst_member
    cost = {"G_1e4": float(abs(G.at_omega(1e4))), "G_1e5": float(abs(G.at_omega(1e5))),
            "noise_amplification": float(effort.worst_magnitude[i]),
            "noise_amplification_omega": float(effort.worst_omega[i])}
    dist = responses["input_disturbance_step"].output
    cost["peak_output_input_disturbance_step"] = float(np.abs(dist).max())
    cost["late_output_input_disturbance_step"] = float(
        np.abs(dist[:, DISTURBANCE_TIME >= 0.75 * DISTURBANCE_TIME[-1]]).max())
    cost["uncontrolled_peak_output_input_disturbance_step"] = float(np.abs(uncontrolled.output).max())
    for name, res in responses.items():
        cost[f"peak_voltage_{name}"] = float(np.abs(res.control).max())
        cost[f"peak_current_{name}"] = float(np.abs(res.extra[0]).max())
    return Evaluation(design, check, uncontrolled, cost, track, time.perf_counter() - t0)


def design_json(prob: ControlProblem, design: Design, evaluation: Evaluation) -> dict[str, Any]:
    """The ``design.json`` mapping of issue 6.

    Parameters
    ----------
    prob : ControlProblem
        the problem the design was checked on.
    design : Design
        the controller and prefilter.
    evaluation : Evaluation
        ``evaluate(prob, design)``.

    Returns
    -------
    dict
        ``{"output_unit", "alpha", "tip_mass_range_kg", "disturbance_band_rad_s",
        "controller": {"zeros": [[re, im], ...], "poles": [...], "gain": k}, "prefilter": {...},
        "checks": {spec: {"required", "achieved"}}}``; ``gain`` as in
        ``control.zpk(zeros, poles, gain)``.
    """
    for name, value, kind in (("prob", prob, ControlProblem), ("design", design, Design),
                              ("evaluation", evaluation, Evaluation)):
        if not isinstance(value, kind):
            raise TypeError(f"{name} must be a {kind.__name__}, got {type(value).__name__}")

    return {"output_unit": prob.output_unit, "alpha": prob.alpha,
            "tip_mass_range_kg": [float(x) for x in prob.tip_mass_range],
            "disturbance_band_rad_s": [float(x) for x in prob.disturbance_band],
            "controller": design.controller.zpk_dict(), "prefilter": design.prefilter.zpk_dict(),
            "checks": {k: {"required": v["required"], "achieved": v["achieved"]}
                       for k, v in evaluation.checks.items()}}


def load_design(path: Any, name: str = "automatic") -> Design:
    """The design written to a ``design.json`` (:func:`design_json`) or to any JSON file with
    its ``"controller"`` and ``"prefilter"`` entries, rebuilt with ``Controller.from_zpk``.

    Parameters
    ----------
    path : str or os.PathLike
        the JSON file.
    name : str
        name of the returned design.

    Returns
    -------
    Design
        ``info`` says where it was read from.

    Raises
    ------
    ValueError
        if the file has no valid ``controller`` / ``prefilter`` zpk entries (the message names
        the file).
    """
    import json
    import pathlib

    path = pathlib.Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        G, F = (Controller.from_zpk([complex(*z) for z in data[k]["zeros"]],
                                    [complex(*p) for p in data[k]["poles"]], data[k]["gain"])
                for k in ("controller", "prefilter"))
    except (OSError, KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path}: not a design file with controller and prefilter zeros, poles "
                         f"and gain ({type(error).__name__}: {error})") from None
    return Design(name, G, F, {"loaded_from": str(path)})


_COST_ROWS = (("G_1e4", "|G(j 1e4)|, V/mm"), ("G_1e5", "|G(j 1e5)|, V/mm"),
              ("noise_amplification", "max |G/(1+L)|, V/mm"))


def comparison_rows(prob: ControlProblem, evaluations: Mapping[str, Evaluation]
                    ) -> tuple[list[str], list[list[Any]]]:
    """Side-by-side table of what each design achieves, spec by spec, then the cost of feedback.

    Parameters
    ----------
    prob : ControlProblem
    evaluations : mapping name -> Evaluation

    Returns
    -------
    columns : list of str
        ``["spec", "quantity", "required", <name>, <name> passed, ...]``.
    rows : list of list
        one per spec, then one per cost-of-feedback figure (``required`` and ``passed`` empty).
    """
    if not evaluations:
        raise ValueError("evaluations must name at least one Evaluation")
    names = list(evaluations)
    columns = ["spec", "quantity", "required"]
    for n in names:
        columns += [n, f"{n} passed"]
    rows = []
    for spec, quantity in SPEC_NAMES.items():
        first = evaluations[names[0]].checks[spec]
        required = ("< 0" if spec == "closed_loop_stability" else first["required"])
        row = [spec, quantity, required]
        for n in names:
            c = evaluations[n].checks[spec]
            row += [c["achieved"], c["passed"]]
        rows.append(row)
    keys = [k for k in evaluations[names[0]].cost
            if k.startswith(("peak_", "late_", "uncontrolled_"))]
    labels = dict(_COST_ROWS)
    labels.update({"peak_output_input_disturbance_step": "peak |y|, 1 V input disturbance, mm",
                   "late_output_input_disturbance_step":
                       "max |y| over 3..4 s, 1 V input disturbance, mm",
                   "uncontrolled_peak_output_input_disturbance_step":
                       "peak |y| uncontrolled, 1 V input disturbance, mm"})
    for k in [k for k, _ in _COST_ROWS] + keys:
        if k.startswith("peak_voltage_"):
            labels[k] = f"peak control voltage, {k[len('peak_voltage_'):]}, V"
        elif k.startswith("peak_current_"):
            labels[k] = f"peak current, {k[len('peak_current_'):]}, A"
        row = [k, labels[k], ""]
        for n in names:
            row += [qft.jsonable(evaluations[n].cost[k]), ""]
        rows.append(row)
    return columns, rows


# --------------------------------------------------------------------------------------------
# the distributed-parameter check
# --------------------------------------------------------------------------------------------

#: Default physical-parameter box of :func:`distributed_check`: relative half-widths.
DISTRIBUTED_BOX: Mapping[str, float] = {"D": 0.1, "R": 0.1, "C": 0.1, "delta": 0.1}


@dataclasses.dataclass(frozen=True)
class DistributedCheck:
    """A design on the infinite-dimensional plant (exact tanh admittance, Eq. 8).

    Parameters
    ----------
    base : Mapping[str, str]
        name -> description of the parameter sets the box is centred on.
    members : tuple of dict
        one per member: ``base``, the parameter values of the box corner, ``tip_mass``,
        ``stable`` (Nyquist), ``encirclements``, ``stable_series`` (eigenvalues of an
        ``n_terms``-term series stand-in), and the worst ``robust_stability``,
        ``output_disturbance``, ``input_disturbance`` values.
    worst : Mapping[str, Mapping[str, Any]]
        per base: ``{"stable": all stable, spec: {"required", "achieved", "passed"}}``.
    box : Mapping[str, float]
    n_terms : int
    """

    base: Mapping[str, str]
    members: tuple[dict[str, Any], ...]
    worst: Mapping[str, Mapping[str, Any]]
    box: Mapping[str, float]
    n_terms: int

    @property
    def passed(self) -> dict[str, bool]:
        """Per base parameter set: every member stable and every frequency spec met."""
        return {b: bool(w["stable"] and all(v["passed"] for k, v in w.items() if k != "stable"))
                for b, w in self.worst.items()}


def _box_corners(p: _params.Parameters, box: Mapping[str, float]) -> list[_params.Parameters]:
    names = sorted(box)
    out = [p]
    for signs in itertools.product((-1.0, 1.0), repeat=len(names)):
        out.append(p.with_(**{n: getattr(p, n) * (1.0 + s * box[n]) for n, s in zip(names, signs)}))
    return out


def distributed_check(design: Design, p: _params.Parameters | None = None,
                      box: Mapping[str, float] | None = None, n_terms: int = 8, *,
                      tip_masses: Sequence[float] = TIP_MASS_RANGE,
                      disturbance_band: tuple[float, float] = DISTURBANCE_BAND,
                      include_identified: bool = True) -> DistributedCheck:
    """Check a design on the exact (distributed-parameter) plant over a physical-parameter box.

    The electrochemistry is Eq. (8), ``Y(s)`` with the ``tanh`` of the diffusion layer, for
    every corner of ``box`` (relative half-widths around each base set) and its centre, at
    each tip mass. Base sets: ``p`` (default Table 1, :func:`trilayer.runtime.model.params.paper`)
    and, if ``include_identified``, the parameters identified from Table 2's printed poles and
    zeros (:func:`trilayer.runtime.model.admittance.identify`). Closed-loop stability of each
    (irrational) member by the Nyquist criterion
    (:func:`~trilayer.runtime.qft.stability.closed_loop_stability` with the member's response as a
    callable), cross-checked by the eigenvalues of the ``n_terms``-term series stand-in
    (:func:`trilayer.runtime.model.admittance.series`) in the equilibrated closed-loop realisation of
    :func:`trilayer.runtime.qft.stability.closed_loop_stability` (the same routine on a
    rational plant realises the loop without equilibration and, for these stiff loops, returns
    spurious right-half-plane poles: +5.9 and +3.8 rad/s for the 3- and 8-term stand-ins at
    0 mg with the automatic design, where the equilibrated loop has max Re -4.5 and -4.0 and a
    4 s step simulation converges); the frequency specs on a dense grid (4001 points, 1e-3 to
    1e7 rad/s).

    Parameters
    ----------
    design : Design
    p : Parameters, optional
    box : mapping name -> relative half-width, optional
        default :data:`DISTRIBUTED_BOX` (``D, R, C, delta`` +-10 %).
    n_terms : int
        terms of the series stand-in (1..8).
    tip_masses : sequence of float
        kg.
    disturbance_band : (float, float)
        rad/s.
    include_identified : bool

    Returns
    -------
    DistributedCheck
    """
    if not isinstance(design, Design):
        raise TypeError(f"design must be a Design, got {type(design).__name__}")
    p = _params.paper() if p is None else p
    if not isinstance(p, _params.Parameters):
        raise TypeError(f"p must be a Parameters, got {type(p).__name__}")
    box = dict(DISTRIBUTED_BOX if box is None else box)
    for k, v in box.items():
        if not hasattr(p, k) or not (isinstance(v, (int, float)) and 0 <= v < 1):
            raise ValueError(f"box[{k!r}] = {v!r}: expected a Parameters field and a relative "
                             "half-width in [0, 1)")
    n_terms = qft.check_count("n_terms", n_terms, 1)
    bases = {"table1": ("Table 1 parameters", p)}
    if include_identified:
        ident = _identification.identify(table2_printed(), p0=p).parameters
        bases["table2_identified"] = ("parameters identified from Table 2 (admittance.identify)",
                                      ident)
    G = design.controller
    lo, hi = disturbance_band
    w_all = np.geomspace(1e-3, 1e7, 4001)
    band = (w_all >= lo) & (w_all <= hi)
    g = G.at_omega(w_all)
    members, worst = [], {}
    for key, (_, base) in bases.items():
        agg = {"stable": True, "robust_stability": 0.0, "output_disturbance": 0.0,
               "input_disturbance": 0.0}
        for q in _box_corners(base, box):
            fam = _plant.family(q, "exact", np.asarray(tip_masses, float), units="mm")
            P = fam.response(w_all)
            ser = _plant.family(q, _admittance.series(q, n_terms), np.asarray(tip_masses, float),
                                units="mm")
            L = P * g[None, :]
            S = 1.0 / (1.0 + L)
            for i, m in enumerate(tip_masses):
                one = fam.subset(np.array([i]))
                rep = qft.closed_loop_stability(lambda w, one=one: one.response(w)[0], G)
                eig = bool(qft.closed_loop_stability(ser.subset(np.array([i])), G)
                           .family_stable)
                rs = float(np.abs(L[i] * S[i]).max())
                od = float(np.abs(S[i, band]).max())
                idist = float(np.abs(P[i, band] * S[i, band]).max())
                members.append({"base": key, **{n: float(getattr(q, n)) for n in sorted(box)},
                                "tip_mass": float(m), "stable": rep.family_stable,
                                "encirclements": int(rep.encirclements[0]),
                                "stable_series": bool(eig), "robust_stability": rs,
                                "output_disturbance": od, "input_disturbance": idist})
                agg["stable"] = agg["stable"] and rep.family_stable
                agg["robust_stability"] = max(agg["robust_stability"], rs)
                agg["output_disturbance"] = max(agg["output_disturbance"], od)
                agg["input_disturbance"] = max(agg["input_disturbance"], idist)
        worst[key] = {"stable": agg["stable"]}
        for spec, req in (("robust_stability", 1.1), ("output_disturbance", 0.1),
                          ("input_disturbance", 0.1)):
            worst[key][spec] = {"required": req, "achieved": agg[spec],
                                "passed": bool(agg[spec] <= req)}
    return DistributedCheck({k: v[0] for k, v in bases.items()}, tuple(members), worst, box,
                            n_terms)
