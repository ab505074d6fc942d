"""Designs of the paper's control problem: the paper's Eq. (40)/(41) and the automatic QFT design.

Part of :mod:`trilayer.runtime.paper.actuator_control`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from trilayer.runtime.model import plant as _plant
from trilayer.runtime import qft
from trilayer.runtime.paper.control_problem import STEP_TIME, ControlProblem, stack_families
from trilayer.runtime.paper.tables import (EQ40, EQ41, eq11)
from trilayer.runtime.qft import (ComplexPole, ComplexZero, Controller, Gain, Integrator, RealPole,
                                  RealZero, closed_loop_family, closed_loop_response, design_prefilter, prefilter_band,
                                  simulate_family)

__all__ = ['Design', 'paper_design', 'design_bounds', 'automatic_design', 'DESIGN_OMEGA', 'NOTCH_ZETA', 'NOTCH_POLE_ZETA', 'PREFILTER_TOPS', 'ROLL_OFF', 'RESTARTS', 'prefilter_for']

# --------------------------------------------------------------------------------------------
# designs
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Design:
    """A controller ``G`` (V/mm) and prefilter ``F`` (dimensionless) pair.

    Parameters
    ----------
    name : str
    controller : Controller
    prefilter : Controller
    info : Mapping[str, Any]
        how it was obtained (design time, loop-shaping and prefilter messages, ...).
    """

    name: str
    controller: Controller
    prefilter: Controller
    info: Mapping[str, Any] = dataclasses.field(default_factory=dict, compare=False)


def paper_design() -> Design:
    """The paper's Eq. (40) controller and Eq. (41) prefilter, as printed.

    Returns
    -------
    Design
        ``name = "paper"``.
    """
    return Design("paper", Controller.from_tf(*EQ40), Controller.from_tf(*EQ41),
                  {"source": "Eq. (40) and Eq. (41) as printed"})


#: Design frequencies of the automatic loop shaping, rad/s: the disturbance band, the range of
#: the first mode (24.8..89 rad/s over the tip-mass range, 41 points) and the higher modes
#: (up to 5.5e4 rad/s for the 6-element mesh, with residues that grow with the mode number,
#: 20 points per decade up to 2e5): a sparser grid lets high modes slip between the samples.
DESIGN_OMEGA = np.unique(np.concatenate([np.geomspace(1e-3, 10.0, 13), [2.0 * np.pi],
                                         np.geomspace(10.0, 100.0, 41),
                                         np.geomspace(100.0, 2e5, 67)]))


def design_bounds(prob: ControlProblem, omega: Any = None):
    """QFT bounds of the frequency specs on the design sampling (templates: every Eq. (11)
    vertex at every design tip mass; nominal: :attr:`ControlProblem.nominal`).

    Parameters
    ----------
    prob : ControlProblem
    omega : array_like, optional
        design frequencies, rad/s (default :data:`DESIGN_OMEGA`).

    Returns
    -------
    trilayer.runtime.qft.horowitz.BoundSet
        phase grid -360..0 deg in 2 deg steps.
    """
    w = DESIGN_OMEGA if omega is None else np.atleast_1d(np.asarray(omega, dtype=float))
    templates = prob.design_family.response(w)
    p0 = prob.nominal.response(w)[0]
    return qft.bounds(templates, p0, prob.frequency_specs, w, np.arange(-360.0, 0.1, 2.0))


#: Index of the PI zero in :func:`_seed_structure` (held fixed by the loop shaping).
_PI_ZERO = 2


def _seed_structure(prob: ControlProblem) -> Controller:
    """Seed of the loop shaping: the structure this plant needs (see :func:`automatic_design`).

    * an integrator: the input-disturbance spec ``|P S| <= 0.1`` with ``|P(0)|`` about
      8.5 mm/V needs ``|S| <~ 0.012`` at low frequency;
    * the PI zero that ends it, at ``2.4 / settling_time`` (6 rad/s): a closed-loop pole sits
      next to this zero (``|L|`` is large there) and its slow doublet must have decayed below
      the 2 % band by the settling time (a zero near 0.6 rad/s, where the cost of feedback
      alone puts it, leaves a 2 % creep lasting seconds);
    * a lightly damped complex zero pair at the loaded (30 mg) fundamental that
      phase-stabilises the first mode (its frequency moves from 89 to 24.8 rad/s with the tip
      mass: no gain stabilisation reaches the disturbance band);
    * two lead zeros and lag poles for the crossover region (a few hundred rad/s, between the
      second and third modes), and three fast poles for properness and roll-off.
    """
    f1 = prob.design_family.beam.omega[0]
    w_lo = float(f1.min())
    w_pi = 2.4 / float(prob.step_spec.settling_time)
    return Controller((Gain(1.0), Integrator(1), RealZero(w_pi), ComplexZero(w_lo, 0.12),
                       RealZero(500.0), RealZero(2e4), RealPole(200.0), RealPole(5e3),
                       RealPole(7e5), RealPole(7.5e5), RealPole(8e5)))


def automatic_design(prob: ControlProblem, *, progress: Callable[[str], None] | None = None,
                     structure: Controller | None = None, n_starts: int = 3,
                     margin_db: float = 0.5, max_rounds: int = 3, later_starts: int = 1,
                     maxiter: int = 1500) -> Design:
    """Design ``G`` by automatic QFT loop shaping and ``F`` by automatic prefilter design.

    Steps: templates of :attr:`ControlProblem.design_family` at :data:`DESIGN_OMEGA`; bounds
    of the three frequency specs (:func:`trilayer.runtime.qft.horowitz.bounds`); loop shaping
    (:func:`~trilayer.runtime.qft.loopshape.shape_loop`, which minimises the cost of feedback,
    the controller gain and bandwidth beyond the last bound) from the seed structure of
    :func:`_seed_structure`; then the prefilter
    (:func:`~trilayer.runtime.qft.prefilter.design_prefilter`) against ``B_L``, ``B_U`` on the
    dense family. If the loop fails its dense check or no prefilter candidate meets the step
    specs on the vertex members, the loop is shaped again from a restart next to the seed
    structure (:func:`~trilayer.runtime.qft.iteration.restart_near`), at most :data:`RESTARTS`
    times. Deterministic.

    Parameters
    ----------
    prob : ControlProblem
    progress : callable(str), optional
        receives one line per stage.
    structure : Controller, optional
        seed/structure of the loop shaping (default :func:`_seed_structure`).
    n_starts : int
        refinement starts of the first ``shape_loop`` round: the seed, then perturbations of
        the best design so far. On the paper's problem (measured on an AMD EPYC, after the
        SQP got a quarter of each start's budget) all three end feasible and the third is the
        cheapest (cost of feedback 8.8e8, against 1.4e9 and 1.7e9).
    later_starts : int
        refinement starts of the later rounds (warm-started from the previous controller;
        on the paper's problem the warm start itself wins, so 1, the earlier 2 changed nothing).
    margin_db : float
        margin (dB) the loop shaping keeps inside every bound: a reserve for the members and
        frequencies between the design samples.
    max_rounds : int
        loop-shaping rounds: after each, the dense family is checked and the frequencies where
        a member fails are added to the design frequencies.
    maxiter : int
        evaluation budget of each refinement start. On this problem the Nelder-Mead polish
        spends whatever it is given, and the end point moves with the budget as with any
        change of path. Measured (AMD EPYC, one BLAS thread in the shaper): 1000, 1500, 2000
        and 3000 all meet the seven specs on the dense sampling, with costs of feedback 8.5e8,
        8.8e8, 9.1e8 and 6.2e8 and |T| peaks 1.087-1.098 (limit 1.1); 1000 needs a second
        round. Before the SQP's budget was capped the path was fragile: on the earlier machine 2000
        and 3000 gave designs whose simulated steps diverged (a simulation defect, see
        ``test_step_simulation_of_a_maxiter_2000_design_matches_a_frequency_domain_reference``),
        and on the AMD machine the default 1500 ended unstable.

    Returns
    -------
    Design
        ``name = "automatic"``; ``info`` holds the loop-shaping and prefilter results.
    """
    if not isinstance(prob, ControlProblem):
        raise TypeError(f"prob must be a ControlProblem, got {type(prob).__name__}")
    say = progress if progress is not None else (lambda line: None)
    t0 = time.perf_counter()
    w = DESIGN_OMEGA
    bset = design_bounds(prob, w)
    templates = prob.design_family.response(w[:1])
    say(f"bounds: {len(prob.frequency_specs)} specs at {w.size} frequencies, "
        f"{templates.shape[0]} template points ({time.perf_counter() - t0:.1f} s)")
    if not bset.feasible:
        conflicts = "; ".join(f"{x.omega:.4g} rad/s: {', '.join(x.specs)} ({x.reason})"
                              for x in bset.infeasible)
        say(f"bounds infeasible: {conflicts}")
    # members for the checks between rounds and for the prefilter: the vertices and random
    # members of another seed, so that the final dense check (evaluate) stays independent
    check_family = stack_families([prob.family.subset(np.arange(prob.n_vertices)),
                           _plant.family(prob.params, eq11(), prob.tip_mass_range,
                                         sampling="random", n_samples=200,
                                         seed=prob.seed + 1, units=prob.output_unit)],
                          prob.params, prob.output_unit)
    fixed, use_lp = ((_PI_ZERO,), False) if structure is None else ((), True)
    ctrl = _seed_structure(prob) if structure is None else structure
    # QFT practice: bounds hold at the design frequencies only, so check the dense family and
    # add the frequencies where a member fails (the lightly damped first mode makes peaks
    # narrower than any fixed grid), then re-shape from the last controller
    # The optimiser's path from the seed is chaotic: a 1e-12 change of the seed (as another
    # machine's rounding) ends, in about 1 run of 9, on a loop that passes every frequency check
    # but leaves a slow tail no prefilter removes (the frequency models are sufficient, not
    # necessary, for the step specs), or on a degenerate loop. Such a loop is shaped again from a
    # restart near the seed; a loop that passes its checks must also get a prefilter that meets
    # the step specs on the vertices.
    prefilters: dict[Controller, tuple] = {}

    def step_specs_met(G: Controller) -> bool:
        prefilters[G] = _prefilter(prob, G, check_family)
        if not prefilters[G][3]:
            say("no prefilter candidate meets the step specs on the vertices with this loop")
        return prefilters[G][3]

    rounds = qft.iterate_loop_shaping(lambda omega: design_bounds(prob, omega), prob.nominal.member(0),
                                      check_family, prob.frequency_specs, w, ctrl, initial_bounds=bset,
                                      max_rounds=max_rounds, fixed=fixed, use_lp=use_lp, n_starts=n_starts,
                                      later_starts=later_starts, margin_db=margin_db, maxiter=maxiter,
                                      restarts=RESTARTS, accept=step_specs_met,
                                      progress=lambda line: say(f"{line} ({time.perf_counter() - t0:.1f} s)"))
    G = rounds.loop.controller
    F, pre, pre_band, step_ok = prefilters[G] if G in prefilters else _prefilter(prob, G, check_family)
    say(f"prefilter over {pre_band[0]:.3g}..{pre_band[1]:.3g} rad/s: {pre.message}; step specs "
        f"{'met' if step_ok else 'not met'} on the vertices ({time.perf_counter() - t0:.1f} s)")
    res, w, bset, worst, round_ = rounds.loop, rounds.omega, rounds.bounds, rounds.worst, rounds.rounds - 1
    info = {"design_time_s": time.perf_counter() - t0, "loop_shaping": res.message,
            "loop_feasible": res.feasible, "bounds_feasible": bset.feasible,
            "infeasible_bounds": tuple(bset.infeasible), "prefilter": pre.message,
            "design_omega": w, "loop_rounds": round_ + 1,
            "design_check_frequency": worst, "prefilter_feasible": pre.feasible, "prefilter_band_rad_s": pre_band, "cost_of_feedback": res.cost,
            "history": res.history, "family_passed": rounds.passed, "restarts": rounds.restarts,
            "step_specs_met_on_vertices": step_ok,
            "family_stable": None if rounds.stability is None else bool(rounds.stability.family_stable)}
    if not rounds.passed:  # say so now: the evaluation's simulations of unstable members diverge
        say(f"the automatic design fails its dense check after {round_ + 1} rounds: "
            + ", ".join(f"{k} {v:.4g}" for k, v in worst.items())
            + ("" if rounds.stability is None or rounds.stability.family_stable
               else f"; {rounds.stability.not_applicable}"))
    return Design("automatic", G, F, info)


#: A controller complex zero pair with less damping than this gets a matching prefilter notch.
NOTCH_ZETA = 0.3
#: Damping of the notch's poles: narrow enough to leave the tracking band below it alone.
NOTCH_POLE_ZETA = 0.7


def _notch(G: Controller) -> Controller:
    """``prod (s^2 + 2 z w s + w^2) / (s^2 + 2 * 0.7 w s + w^2)`` over the lightly damped
    complex zero pairs of ``G`` (``z < NOTCH_ZETA``); ``1`` if there are none."""
    els = []
    for e in G.elements:
        if isinstance(e, ComplexZero) and abs(e.zeta) < NOTCH_ZETA:
            els += [ComplexZero(e.omega_n, e.zeta), ComplexPole(e.omega_n, NOTCH_POLE_ZETA)]
    return Controller(tuple(els))


def _prefilter(prob: ControlProblem, G: Controller, members: _plant.PlantFamily):
    """Prefilter for ``G``: notch x automatic prefilter x roll-off, chosen by the step specs.

    A loop that phase-stabilises the first mode has lightly damped closed-loop poles next to
    the controller's lightly damped complex zeros (``|L|`` is large there, for every member).
    A step reference excites them (a slowly decaying ~25 rad/s ripple that breaks the 2 %
    settling band), so the prefilter carries the same zeros over a well-damped pole pair
    (:func:`_notch`, ``N``). :func:`~trilayer.runtime.qft.prefilter.design_prefilter` then
    shapes ``F_1`` with ``B_L <= |F_1 N T_i| <= B_U`` on ``members`` over
    ``[lo, top]``, ``top`` below the notch (where ``|N T_i|`` dips and spreads beyond
    ``B_U/B_L``: no prefilter can follow the models there). Finally a double roll-off pole
    keeps the step's fast content away from ``G``'s large high-frequency gain (without it a
    1 mm step asks for tens of volts).

    The tolerance models are sufficient, not necessary, for the time specs: the candidates
    (``top`` in :data:`PREFILTER_TOPS` times the notch frequency, roll-off in
    :data:`ROLL_OFF`) are judged by simulating the unit step of the vertex members (the box's
    extremes). The one with the least peak control voltage among those with overshoot and
    settling time within 95 % of their limits is returned (else the fastest-settling one).

    Returns
    -------
    (Controller, PrefilterResult, (float, float), bool)
        ``F``, the ``design_prefilter`` result of ``F_1``, the band it was shaped on, and
        whether ``F`` meets the step specs (within 95 %) on the vertices.
    """
    notch = _notch(G)
    zeros = [e.omega_n for e in notch.elements if isinstance(e, ComplexZero)]
    lo, hi = prob.tracking.band
    w_all = np.geomspace(lo, hi, 240)
    T_all = closed_loop_response(members.response(w_all), G, w_all) * notch.at_omega(w_all)[None]
    flo, fhi = prefilter_band(T_all, w_all, prob.tracking.lower, prob.tracking.upper)
    bad = np.flatnonzero(flo > fhi)
    edge = w_all[bad[0] - 1] if bad.size else hi
    tops = sorted({min(edge, f * min(zeros)) for f in PREFILTER_TOPS} if zeros else {edge})
    fam = prob.family.subset(np.arange(prob.n_vertices))
    spec = prob.step_spec
    best, best_key = None, None
    for top in tops:
        keep = w_all <= top
        if keep.sum() < 10:
            continue
        w = w_all[keep]
        pre = design_prefilter(T_all[:, keep], w, prob.tracking.lower, prob.tracking.upper,
                               dc_gain=1.0, max_order=4, margin_db=0.05)
        base = pre.prefilter.elements + notch.elements
        final = None  # the loops' DC gain: the roll-off poles (unit DC gain) leave it alone
        for w_r in ROLL_OFF:
            F = Controller(base + ((RealPole(w_r), RealPole(w_r)) if w_r else ()))
            loops = closed_loop_family(fam, G, F)
            res = simulate_family(loops, STEP_TIME, reference=1.0)
            if not np.all(np.isfinite(res.output)):
                continue
            final = loops.dcgain()[0, 0] if final is None else final
            m = qft.step_metrics(STEP_TIME, res.output, final, 1.0, spec.settling_band)
            ok = (m.overshoot.max() <= 0.95 * spec.overshoot
                  and m.settling_time.max() <= 0.95 * spec.settling_time)
            key = (not ok, float(np.abs(res.control).max()) if ok else float(m.settling_time.max()))
            if best_key is None or key < best_key:
                best, best_key = (F, pre, (float(w[0]), float(w[-1])), bool(ok)), key
    if best is None:
        raise ValueError("no prefilter candidate gives a finite step response (unstable loop?)")
    return best


def prefilter_for(prob: ControlProblem, G: Controller, members: _plant.PlantFamily):
    """The automatic design's prefilter for any controller ``G`` (see :func:`_prefilter`).

    Parameters
    ----------
    prob : ControlProblem
    G : Controller
    members : PlantFamily
        members the tolerance models are checked on.

    Returns
    -------
    (Controller, PrefilterResult, (float, float))
        ``F``, the prefilter design result and the band it was shaped on.
    """
    return _prefilter(prob, G, members)[:3]


#: Most restarts of the loop shaping (:func:`~trilayer.runtime.qft.iteration.iterate_loop_shaping`'s
#: ``restarts``) while the loop fails its checks or no prefilter meets the step specs (see
#: :func:`automatic_design`). Measured on 70 seeds changed by relative 1e-12 or 1e-9: 62 pass
#: without one, 7 need one and 1 two; all 70 then meet every spec on the dense sampling. A
#: restart costs nothing unless it is needed.
RESTARTS = 4

#: Tops of the prefilter's shaping band, as fractions of the notch frequency.
PREFILTER_TOPS = (0.33, 0.5)
#: Candidate corner frequencies (rad/s) of the prefilter's double roll-off pole (0: none).
ROLL_OFF = (60.0, 100.0, 200.0, 0.0)


