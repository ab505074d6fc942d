"""QFT on the distributed-parameter actuator: templates from a physical-parameter box, a design, checks.

The plant family is :mod:`trilayer.runtime.model.distributed` (tanh admittance x moment gain x
exact beam, frequency responses only) over :data:`DPS_BOX` (+-10 % on ``D, h, delta, R, C``,
both moduli and the density, tip mass 0..30 mg). The workflow is the package's generic one:

1. templates: every vertex of the factor box at :data:`N_DESIGN_MASSES` tip masses whose
   exact fundamentals are geometrically spaced (the resonance sweeps through the interior of
   the tip-mass interval, so its ends alone are not enough), and :data:`N_TEMPLATE_RANDOM`
   random interior members (another seed than the verification's);
2. bounds of the paper's frequency specs (robust stability 1.1, output and input disturbance 0.1
   over the disturbance band) on the nominal plant (centre, 0 mg), by ``qft.bounds``;
3. loop shaping by ``qft.iterate_loop_shaping`` (``qft.shape_loop`` on frequency-response
   templates, a callable nominal plant: :func:`tabulated_nominal`), warm-started from a given
   controller (the Eq. (11) automatic design), with a dense check on members other than the
   templates;
4. a prefilter by ``qft.design_prefilter`` against the tolerance models ``B_L, B_U`` of the step
   spec, on the closed loops of the check members, with the notch of
   :func:`trilayer.runtime.paper.designs._notch` (the lightly damped zeros of ``G``);
5. verification (:func:`verify`) on the check sampling: ``qft.check_frequency_specs`` (with
   member-wise refinement of each worst frequency) and closed-loop stability of every member by
   a vectorised Nyquist count (:func:`nyquist_stable`).

The time-domain step specs are not checked on this family: the structural damping of the exact
beam is a frequency-domain model without a causal impulse response; the tracking tolerance
``B_L <= |F T| <= B_U`` is checked instead (its frequency-domain translation).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from trilayer.runtime import qft
from trilayer.runtime.model import beam_exact
from trilayer.runtime.model import distributed as dps
from trilayer.runtime.model import params as _params
from trilayer.runtime.paper import designs as _designs
from trilayer.runtime.paper.designs import Design
from trilayer.runtime.paper.tables import DISTURBANCE_BAND, TIP_MASS_RANGE
from trilayer.runtime.qft import Controller, ComplexZero, Gain, Integrator, RealZero

__all__ = ["DPS_BOX", "N_DESIGN_MASSES", "N_TEMPLATE_RANDOM", "DESIGN_OMEGA", "DpsProblem", "dps_problem",
           "nyquist_stable", "verify", "Verification", "design", "design_json", "step_responses",
           "step_metrics", "step_checks", "STEP_OMEGA", "STEP_T", "STEP_CHUNK", "PREFILTER_TOPS", "ROLL_OFF", "tabulated_nominal", "TABLE_PER_DECADE", "TABLE_SPAN"]

#: Relative half-widths of the physical-parameter box (every name of ``distributed.BOX_NAMES``).
DPS_BOX: Mapping[str, float] = {name: 0.1 for name in dps.BOX_NAMES}
#: Tip masses of the template sampling.
N_DESIGN_MASSES = 6
#: Random interior members added to the templates.
N_TEMPLATE_RANDOM = 512
#: Design frequencies, rad/s: the disturbance band, the first-mode range (it reaches below the
#: Eq. (11) problem's 24.8 rad/s: lower stiffness, higher density), the higher modes.
DESIGN_OMEGA = np.unique(np.concatenate([np.geomspace(1e-3, 10.0, 13), [2.0 * np.pi],
                                         np.geomspace(15.0, 120.0, 41),
                                         np.geomspace(120.0, 2e5, 97)]))


@dataclasses.dataclass(frozen=True)
class DpsProblem:
    """The paper's control problem on the distributed-parameter family.

    Parameters
    ----------
    box : ParameterBox
    templates : DistributedFamily
        vertices x design tip masses, and :data:`N_TEMPLATE_RANDOM` random members.
    check : DistributedFamily
        the verification sampling: ``n_random`` uniform members and the vertices at both tip-mass ends.
    nominal : DistributedFamily
        the centre at the lowest tip mass (one member).
    specs : tuple of ClosedLoopSpec
        robust stability, output and input disturbance (the paper's).
    tracking : TrackingSpec
        ``B_L, B_U`` of the step spec (overshoot 5 %, settling 0.4 s).
    step_spec : qft.StepSpec
    """

    box: dps.ParameterBox
    templates: dps.DistributedFamily
    check: dps.DistributedFamily
    nominal: dps.DistributedFamily
    specs: tuple
    tracking: Any
    step_spec: Any

    def nominal_response(self, omega: np.ndarray) -> np.ndarray:
        """``P0(j omega)`` of the nominal member, ``(n_omega,)``.

        Parameters
        ----------
        omega : numpy.ndarray, shape (n_omega,)
            rad/s.
        """
        return self.nominal.response(omega)[0]


def _masses_by_fundamental(p: _params.Parameters, lo: float, hi: float, n: int) -> np.ndarray:
    grid = np.linspace(lo, hi, 201)
    f1 = beam_exact.natural_frequencies(p.EI, p.rho_a, p.length, grid, n_modes=1)[0]
    target = np.geomspace(f1[0], f1[-1], n)
    masses = np.interp(target, f1[::-1], grid[::-1])
    masses[0], masses[-1] = lo, hi
    return masses


def dps_problem(p: _params.Parameters | None = None, *, n_random: int = 500, seed: int = 0,
                box: Mapping[str, float] | None = None,
                tip_mass_range: tuple[float, float] = TIP_MASS_RANGE) -> DpsProblem:
    """Build the distributed-parameter control problem.

    Parameters
    ----------
    p : Parameters, optional
        centre of the box (default the paper's).
    n_random : int
        uniform random members of the check sampling (>= 0); with the 2 x 256 vertices the
        check has ``n_random + 512`` members.
    seed : int
        seed of the random members.
    box : mapping, optional
        relative half-widths (default :data:`DPS_BOX`).
    tip_mass_range : (float, float)
        kg.

    Returns
    -------
    DpsProblem
    """
    p = _params.paper() if p is None else p
    if not isinstance(p, _params.Parameters):
        raise TypeError(f"p must be a Parameters, got {type(p).__name__}")
    n_random = qft.check_count("n_random", n_random, 0)
    seed = qft.check_count("seed", seed, 0)
    pbox = dps.ParameterBox(p, dict(DPS_BOX if box is None else box), tip_mass_range)
    lo, hi = pbox.tip_mass
    masses = _masses_by_fundamental(p, lo, hi, N_DESIGN_MASSES) if hi > lo else np.array([lo])
    # vertices x tip masses, and random interior members: the high modes' resonances sweep
    # through the template continuously, and a vertex sampling misses the interior peaks
    inner = [dps.sample(pbox, sampling="vertices", tip_masses=masses),
             dps.sample(pbox, sampling="random", n_samples=N_TEMPLATE_RANDOM, seed=seed + 7)]
    templates = dps.DistributedFamily({k: np.concatenate([f.values[k] for f in inner]) for k in inner[0].values})
    parts = [dps.sample(pbox, sampling="vertices")]
    if n_random:
        parts.append(dps.sample(pbox, sampling="random", n_samples=n_random, seed=seed))
    check = dps.DistributedFamily({k: np.concatenate([f.values[k] for f in parts]) for k in parts[0].values})
    nominal = dps.sample(pbox, sampling="centre", tip_masses=[lo])
    specs = (qft.robust_stability(1.1, name="robust_stability"),
             qft.output_disturbance(0.1, DISTURBANCE_BAND, name="output_disturbance"),
             qft.input_disturbance(0.1, DISTURBANCE_BAND, name="input_disturbance"))
    step = qft.StepSpec(overshoot=0.05, settling_time=0.4, settling_band=0.02, steady_state_error=0.02)
    tracking = qft.TrackingSpec.from_step_spec(step, band=(1e-2, 60.0), name="tracking")
    return DpsProblem(pbox, templates, check, nominal, specs, tracking, step)


def nyquist_stable(family: dps.DistributedFamily, controller: Controller,
                   omega_range: tuple[float, float] = (1e-4, 1e7)) -> np.ndarray:
    """Closed-loop stability of every member by the Nyquist criterion, vectorised over members.

    ``1 + G P_i`` on one grid shared by all members, refined (midpoints) wherever some member's
    phase step exceeds 0.3 rad; clockwise encirclements of the origin from the unwrapped phase
    (both halves of the ``j omega`` axis, the indentation around the integrators of ``G``); the
    plant has no poles in the closed right half-plane (``Y/s`` is finite at 0, the beam is damped).

    Parameters
    ----------
    family : DistributedFamily
    controller : Controller
    omega_range : (float, float)
        rad/s, traced band; ``|L|`` must be far below 1 at its top.

    Returns
    -------
    numpy.ndarray of bool, shape (n_members,)
    """
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a Controller, got {type(controller).__name__}")
    w = np.geomspace(omega_range[0], omega_range[1], 1100)

    def one_plus_loop(x: np.ndarray) -> np.ndarray:
        return 1.0 + controller.at_omega(x)[None, :] * family.response(x)

    f = one_plus_loop(w)
    for _ in range(14):
        step = np.abs(np.angle(f[:, 1:] / f[:, :-1]))
        big = np.any(step > 0.3, axis=0)
        if not big.any():
            break
        new = np.sqrt(w[:-1][big] * w[1:][big])       # only the new points are evaluated
        order = np.argsort(np.concatenate([w, new]), kind="stable")
        w = np.concatenate([w, new])[order]
        f = np.concatenate([f, one_plus_loop(new)], axis=1)[:, order]
    else:
        raise ValueError("nyquist_stable: the phase of 1 + L could not be resolved (a member passes "
                         "through -1: marginal stability)")
    dphase = np.sum(np.angle(f[:, 1:] / f[:, :-1]), axis=1)
    k_origin = sum(e.count for e in controller.elements if isinstance(e, Integrator))
    n_cw = np.rint(-(2.0 * dphase - k_origin * math.pi) / (2 * math.pi)).astype(int)
    unstable_poles = int(np.sum(controller.poles.real > 0))
    return (n_cw + unstable_poles == 0) & (np.abs(f).min(axis=1) > 1e-9)


@dataclasses.dataclass(frozen=True)
class Verification:
    """A design on the check sampling of a :class:`DpsProblem`.

    Parameters
    ----------
    checks : Mapping[str, Mapping[str, Any]]
        ``{spec: {"required", "achieved", "passed", "worst_omega_rad_s", "n_failing"}}`` for the
        three frequency specs, the tracking tolerance (worst ratio to ``B_L, B_U``; required 1)
        and ``"closed_loop_stability"`` (``achieved``: number of unstable members).
    n_members : int
    cpu_seconds : float
    """

    checks: Mapping[str, Mapping[str, Any]]
    n_members: int
    cpu_seconds: float

    @property
    def passed(self) -> bool:
        """Every check passed."""
        return all(c["passed"] for c in self.checks.values())


def verify(prob: DpsProblem, controller: Controller, prefilter: Controller | None = None) -> Verification:
    """Check a design on every member of ``prob.check`` (see the module docstring).

    Parameters
    ----------
    prob : DpsProblem
    controller : Controller
        ``G``, V/mm.
    prefilter : Controller, optional
        ``F``; the tracking check is skipped without it.

    Returns
    -------
    Verification
    """
    t0 = time.process_time()
    fam = prob.check
    checks: dict[str, dict[str, Any]] = {}
    specs = list(prob.specs) + ([prob.tracking] if prefilter is not None else [])
    results = qft.check_frequency_specs(fam, controller, specs, prefilter=prefilter)
    for spec, res in zip(specs, results):
        k = int(np.argmax(res.worst_ratio))
        if spec.kind == "tracking":
            required, achieved = 1.0, float(res.worst_ratio[k])
        else:
            required = float(res.weight) if res.weight is not None else 1.0
            achieved = float(res.worst_magnitude[k]) if res.weight is not None else float(res.worst_ratio[k])
        checks[res.label] = {"required": required, "achieved": achieved,
                             "passed": bool(np.all(res.passed)),
                             "worst_omega_rad_s": float(res.worst_omega[k]),
                             "n_failing": int(np.sum(~res.passed))}
    stable = nyquist_stable(fam, controller)
    checks["closed_loop_stability"] = {"required": 0, "achieved": int(np.sum(~stable)),
                                       "passed": bool(stable.all()), "worst_omega_rad_s": None,
                                       "n_failing": int(np.sum(~stable))}
    return Verification(checks, fam.n_members, time.process_time() - t0)


def _structure(prob: DpsProblem, warm: Controller) -> Controller:
    """The warm start adapted to the box: its phase-stabilising complex zero moved to the box's
    lowest fundamental, and its gain raised until every template has ``|L| >= 1.2 / 0.1 - 1``
    (output disturbance with 20 % reserve) at the top of the disturbance band."""
    v = prob.templates.values
    f1 = beam_exact.natural_frequencies(prob.templates.EI, v["rho_a"], v["length"], v["tip_mass"], n_modes=1)[0]
    w_lo = float(2 * math.pi * f1.min())
    els = tuple(ComplexZero(w_lo, e.zeta) if isinstance(e, ComplexZero) and abs(e.zeta) < 0.3 else e
                for e in warm.elements)
    seed = Controller(els)
    w_top = np.array([DISTURBANCE_BAND[1]])
    loop = np.abs(seed.at_omega(w_top)[None, :] * prob.templates.response(w_top)).min()
    need = 1.2 / 0.1 - 1.0
    return Controller(els + (Gain(max(1.0, need / float(loop))),)) if loop < need else seed


#: Seed of the random members of the checks between loop-shaping rounds.
prob_seed_offset = 12345


#: Knots per decade of the tabulated nominal plant the loop shaping uses, and its span (log10 rad/s).
TABLE_PER_DECADE = 1000
TABLE_SPAN = (-8.0, 13.0)


def tabulated_nominal(prob: DpsProblem) -> tuple[Callable[[np.ndarray], np.ndarray], float]:
    """The nominal plant as a cubic spline in ``log10 omega`` (real and imaginary parts), and its error.

    ``qft.shape_loop`` checks the nominal loop's stability (Nyquist) at every optimiser step, at
    frequencies that move with the controller: thousands of evaluations of the exact plant. The
    spline through :data:`TABLE_PER_DECADE` knots per decade is evaluated instead (outside
    :data:`TABLE_SPAN` the exact plant); the bounds and every verification use the exact plant.

    Parameters
    ----------
    prob : DpsProblem

    Returns
    -------
    (callable, float)
        ``P0(omega)`` and the largest relative error ``|P_spline / P0 - 1|`` at the midpoints
        between the knots (measured, not assumed).
    """
    from scipy.interpolate import CubicSpline

    lo, hi = TABLE_SPAN
    x = np.linspace(lo, hi, int(round((hi - lo) * TABLE_PER_DECADE)) + 1)
    P = prob.nominal_response(10.0 ** x)
    spline = CubicSpline(x, np.column_stack([P.real, P.imag]))
    mid = 0.5 * (x[1:] + x[:-1])
    exact = prob.nominal_response(10.0 ** mid)
    approx = spline(mid)
    error = float(np.max(np.abs((approx[:, 0] + 1j * approx[:, 1]) / exact - 1)))

    def nominal(omega: np.ndarray) -> np.ndarray:
        w = np.asarray(omega, dtype=float)
        xs = np.log10(np.maximum(w, 10.0 ** lo))
        inside = (w >= 10.0 ** lo) & (w <= 10.0 ** hi)
        v = spline(np.clip(xs, lo, hi))
        out = v[..., 0] + 1j * v[..., 1]
        if not inside.all():
            out[~inside] = prob.nominal_response(w[~inside])
        return out

    return nominal, error


def design(prob: DpsProblem, warm_start: Controller, *, max_rounds: int = 4, margin_db: float = 0.5,
           n_starts: int = 2,
           progress: Callable[[str], None] | None = None) -> Design:
    """Automatic QFT design on the distributed-parameter templates (see the module docstring).

    Parameters
    ----------
    prob : DpsProblem
    warm_start : Controller
        structure and seed of the loop shaping (e.g. the Eq. (11) automatic design's ``G``).
    max_rounds : int
        loop-shaping rounds of ``qft.iterate_loop_shaping``.
    margin_db : float
        margin kept inside every bound.
    n_starts : int
        refinement starts of the first round.
    progress : callable(str), optional

    Returns
    -------
    Design
        ``name = "distributed"``; ``info`` holds the CPU time and the shaping/prefilter messages.
    """
    say = progress if progress is not None else (lambda line: None)
    t0 = time.process_time()
    phases = np.arange(-360.0, 0.1, 2.0)

    def bounds_at(w: np.ndarray):
        return qft.bounds(prob.templates.response(w), prob.nominal_response(w)[None, :][0], prob.specs, w, phases)

    w = DESIGN_OMEGA
    bset = bounds_at(w)
    say(f"DPS bounds: {prob.templates.n_members} template points at {w.size} frequencies "
        f"({time.process_time() - t0:.1f} CPU-s); feasible: {bset.feasible}")
    # dense check between rounds: the vertices at both tip-mass ends and random members of
    # another seed than the verification's
    parts = [dps.sample(prob.box, sampling="vertices"),
             dps.sample(prob.box, sampling="random", n_samples=200, seed=prob_seed_offset)]
    check_members = dps.DistributedFamily({k: np.concatenate([f.values[k] for f in parts]) for k in parts[0].values})
    seed = _structure(prob, warm_start)
    # the PI zero (the first real zero after the integrator) stays where the settling time put it
    fixed = tuple(i for i, e in enumerate(seed.elements) if isinstance(e, RealZero))[:1]
    nominal, table_error = tabulated_nominal(prob)
    # a failed loop is shaped again from a restart next to the warm start, as in the Eq. (11)
    # design (warm-started from 18 of that design's outcomes, one loop was unstable for every
    # member; the dense check has no stability verdict for a distributed family, the shaper's
    # verdict on the nominal loop is the one that sees it)
    rounds = qft.iterate_loop_shaping(bounds_at, nominal, check_members, prob.specs, w,
                                      seed, initial_bounds=bset, fixed=fixed,
                                      max_rounds=max_rounds, use_lp=False, n_starts=n_starts, later_starts=1,
                                      margin_db=margin_db, restarts=_designs.RESTARTS, progress=say)
    G = rounds.loop.controller
    F, pre = _prefilter(prob, G, check_members)
    say(f"DPS prefilter: {pre.message} ({time.process_time() - t0:.1f} CPU-s)")
    info = {"cpu_seconds": time.process_time() - t0, "loop_shaping": rounds.loop.message,
            "loop_feasible": bool(rounds.loop.feasible), "bounds_feasible": bool(rounds.bounds.feasible),
            "infeasible_bounds": tuple(rounds.bounds.infeasible), "rounds": rounds.rounds,
            "prefilter": pre.message, "prefilter_feasible": bool(pre.feasible),
            "nominal_table_error": table_error, "restarts": rounds.restarts,
            "family_passed": rounds.passed}
    return Design("distributed", G, F, info)


#: Candidate tops of the prefilter's shaping band (fractions of the notch frequency) and corner
#: frequencies of its double roll-off pole (0: none), judged by the step (see :func:`_prefilter`).
PREFILTER_TOPS = (0.2, 0.33, 0.5)
ROLL_OFF = (60.0, 100.0, 200.0, 0.0)


def _prefilter(prob: DpsProblem, G: Controller, members: dps.DistributedFamily):
    """Notch (the lightly damped zeros of ``G``) x ``design_prefilter`` below the notch x roll-off.

    As :func:`trilayer.runtime.paper.designs._prefilter`: every candidate (band top x roll-off
    corner) is judged by the unit step (:func:`step_responses`) of every vertex of the box at
    both tip-mass ends (the slowest members are vertices at 0 mg); the fastest-settling one with overshoot within 95 % of
    its limit wins. (Choosing the least peak voltage among those that settle in time on the
    judging members, as the Eq. (11) design does, picked a slower candidate whose settling time
    reached 0.46 s on members it was not judged on.)
    """
    notch = _designs._notch(G)
    zeros = [e.omega_n for e in notch.elements if isinstance(e, ComplexZero)]
    lo, hi = prob.tracking.band
    judge = dps.sample(prob.box, sampling="vertices")   # every vertex at both tip-mass ends
    P = np.concatenate([judge.subset(np.arange(lo, min(lo + STEP_CHUNK, judge.n_members))).response(STEP_OMEGA)
                        for lo in range(0, judge.n_members, STEP_CHUNK)])  # chunks: see STEP_CHUNK
    g = G.at_omega(STEP_OMEGA)[None]
    T_step = P * g / (1 + P * g)
    spec = prob.step_spec
    best, best_key = None, None
    for top_f in PREFILTER_TOPS:
        top = min([hi] + [top_f * z for z in zeros])
        w = np.geomspace(lo, top, 160)
        T = qft.closed_loop_response(members.response(w), G, w) * notch.at_omega(w)[None]
        pre = qft.design_prefilter(T, w, prob.tracking.lower, prob.tracking.upper, dc_gain=1.0,
                                   max_order=4, margin_db=0.05)
        for w_r in ROLL_OFF:
            F = Controller(pre.prefilter.elements + notch.elements
                           + ((qft.RealPole(w_r), qft.RealPole(w_r)) if w_r else ()))
            f = F.at_omega(STEP_OMEGA)[None]
            over, settle = step_metrics(T_step * f, spec.settling_band)
            key = (bool(over.max() > 0.95 * spec.overshoot), float(settle.max()))
            if best_key is None or key < best_key:
                best, best_key = (F, pre), key
    return best


def design_json(prob: DpsProblem, design_: Design, verification: Verification) -> dict[str, Any]:
    """The ``design.json`` ``"distributed"`` entry.

    Parameters
    ----------
    prob : DpsProblem
    design_ : Design
    verification : Verification

    Returns
    -------
    dict
        ``{"parameter_box", "controller", "prefilter", "checks", "n_members", "output_unit"}``;
        controller and prefilter as ``control.zpk(zeros, poles, gain)``.
    """
    return {"parameter_box": prob.box.as_json(), "output_unit": "mm",
            "controller": design_.controller.zpk_dict(), "prefilter": design_.prefilter.zpk_dict(),
            "n_members": verification.n_members,
            "checks": {k: {kk: vv for kk, vv in v.items()} for k, v in verification.checks.items()}}


#: Frequency grid of :func:`step_responses`, rad/s: 0.05 rad/s steps to 200 rad/s (the
#: lightly damped closed-loop poles near the first mode are ~0.5 rad/s wide), 1 rad/s to 1e3,
#: 4 rad/s to 4e3. Against a grid twice as fine in every piece and extended to 2e4 rad/s the step
#: responses of the DPS design differ by 1.1e-4 (of a unit step; the settling band is 0.02).
STEP_OMEGA = np.concatenate([np.arange(0.025, 200.0, 0.05), np.arange(200.5, 1000.0, 1.0),
                             np.arange(1002.0, 4000.0, 4.0)])
#: Members per chunk of :func:`step_checks`: the exact beam at the 5550 frequencies of
#: :data:`STEP_OMEGA` builds some 30 temporaries of ``members x 5550`` complex numbers (3 GB for
#: all 1012 check members at once, 50 MB per chunk of 64).
STEP_CHUNK = 64
#: Times of :func:`step_responses`, s.
STEP_T = np.linspace(0.0, 1.2, 401)


def step_responses(closed_loop: np.ndarray, t: np.ndarray = STEP_T, omega: np.ndarray = STEP_OMEGA) -> np.ndarray:
    """Unit-step responses from the frequency response ``F T(j omega)`` (no state space exists).

    ``y(t) = (2 / pi) int_0^inf Re[F T(j omega)] sin(omega t) / omega d omega``, the
    sine-transform inversion of a causal response, by the midpoint rule on ``omega`` (a matrix
    product over members). With structural damping the beam is not causal, so this is the step
    response of the causal system with the same real part.

    Parameters
    ----------
    closed_loop : numpy.ndarray of complex, shape (n_members, n_omega)
        ``F T`` at ``omega``.
    t : numpy.ndarray
        times, s.
    omega : numpy.ndarray
        the midpoints of the quadrature, rad/s (default :data:`STEP_OMEGA`).

    Returns
    -------
    numpy.ndarray, shape (n_members, n_t)
    """
    edges = np.concatenate([[0.0], 0.5 * (omega[1:] + omega[:-1]), [omega[-1] + 0.5 * (omega[-1] - omega[-2])]])
    kernel = np.sin(np.outer(omega, t)) * (np.diff(edges) / omega)[:, None] * (2.0 / math.pi)
    return closed_loop.real @ kernel


def step_metrics(closed_loop: np.ndarray, band: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """Overshoot and settling time (into ``band``) of :func:`step_responses` on :data:`STEP_T`.

    Parameters
    ----------
    closed_loop : numpy.ndarray of complex, shape (n_members, len(STEP_OMEGA))
        ``F T`` at :data:`STEP_OMEGA`.
    band : float
        settling band (fraction of the final value 1).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        overshoot (fraction) and settling time (s) per member; ``STEP_T[-1]`` if never settled.
    """
    y = step_responses(closed_loop)
    outside = np.abs(y - 1.0) > band
    k = STEP_T.size - np.argmax(outside[:, ::-1], axis=1)      # first index after the last excursion
    settle = np.where(outside.any(axis=1), STEP_T[np.minimum(k, STEP_T.size - 1)], 0.0)
    return y.max(axis=1) - 1.0, settle


def step_checks(prob: DpsProblem, controller: Controller, prefilter: Controller, n_members: int | None = None,
                seed: int = 3) -> dict[str, dict[str, Any]]:
    """Overshoot and 2 % settling time of the unit step on ``n_members`` of the check sampling.

    Parameters
    ----------
    prob : DpsProblem
    controller, prefilter : Controller
    n_members : int, optional
        members drawn (without replacement, seeded) from ``prob.check`` (default: all of them).
    seed : int

    Returns
    -------
    dict
        ``{"step_overshoot": {...}, "step_settling_time": {...}}`` as in :class:`Verification`,
        with ``"n_members"`` and ``"truncation"`` (largest ``|F T|`` at the top of the grid).
    """
    rng = np.random.default_rng(seed)
    n = prob.check.n_members if n_members is None else min(qft.check_count("n_members", n_members, 1),
                                                           prob.check.n_members)
    fam = prob.check.subset(np.sort(rng.choice(prob.check.n_members, n, replace=False)))
    f = prefilter.at_omega(STEP_OMEGA)[None]
    over, settle, top = np.empty(n), np.empty(n), 0.0
    for lo in range(0, n, STEP_CHUNK):  # member chunks: the exact beam's temporaries stay small
        part = np.arange(lo, min(lo + STEP_CHUNK, n))
        H = qft.closed_loop_response(fam.subset(part).response(STEP_OMEGA), controller, STEP_OMEGA) * f
        over[part], settle[part] = step_metrics(H, prob.step_spec.settling_band)
        top = max(top, float(np.abs(H[:, -1]).max()))
    out = {}
    for name, value, req in (("step_overshoot", over, prob.step_spec.overshoot),
                             ("step_settling_time", settle, prob.step_spec.settling_time)):
        out[name] = {"required": float(req), "achieved": float(value.max()), "passed": bool(np.all(value <= req)),
                     "worst_omega_rad_s": None, "n_failing": int(np.sum(value > req)), "n_members": n,
                     "truncation": top}
    return out
