"""Automatic QFT loop shaping on Horowitz bounds.

.bounds.Bound`): at each design frequency the allowed nominal open-loop magnitudes per phase.
It runs

1. a *sequential linear programme* in the spirit of Chait, Chen and Hollot (fixed poles, the
   numerator coefficients as LP variables, ``scipy.optimize.linprog``). Convexification: at each
   design frequency the nominal loop ``L0 = P0 N / D`` (linear in the coefficients of ``N``) is
   kept in a phase sector of +-``sector_deg`` around its current phase (two half-planes through
   the origin), and in one magnitude interval ``[lo, hi]`` allowed at every grid phase of the
   sector (the one nearest the current magnitude). ``|L0| >= lo`` is replaced by the chord
   ``Re(L0 e^{-j phi_c}) >= lo`` and ``|L0| <= hi`` by four inscribed chords of the arc: a
   polygon *inside* the allowed region, so an LP solution without slack satisfies the bound at
   the sampled phases. The magnitude rows carry one slack per frequency (an elastic LP, always
   feasible from a violating start); the objective is an L1 proxy of the cost of feedback
   (``|G(j w)| <= t_q`` by outer octagons at 20 frequencies beyond the last bound, minimising
   ``sum t_q dw``) plus a penalty on the slacks. A step is accepted when it lowers
   the merit function ``log10(cost) + 10 sum(v) + sum(v**2)`` (``v`` the margin shortfalls in
   dB) and keeps the nominal loop stable; otherwise the sector is halved (a trust region).
   Right half-plane zeros of the LP numerator are reflected into the left half-plane;
2. a *local refinement* (from the LP result, the seed and deterministic perturbations) over
   the gain, poles and zeros of the controller in log coordinates (zeta as a logit), inside a
   search box (corner frequencies within a factor 100 of the design band, damping ratios from
   the nominal plant's lightest modal damping (at least 0.005, see
   :func:`~trilayer.runtime.qft.merit.damping_floor`: no controller feature sharper than the
   plant's modes, which the design frequencies would not resolve) to 0.995, the gain within
   e^25 of its start: no degenerate controllers), on the
   vectorised merit of :mod:`~trilayer.runtime.qft.merit` (many candidates per numpy call):
   an SQP with batched finite-difference Jacobians (kept where it lowers the merit), then a
   Nelder-Mead polish of the same merit function, on one BLAS thread (the path does not
   depend on the caller's thread count). The stability barrier works for every plant
   kind: the Nyquist count of the nominal loop on a fixed dense grid, graded by the spectral
   abscissa (rational plants) or the adaptive Nyquist count (callable plants) where the
   count says unstable or cannot resolve the curve;
3. an exact *verification* with ``Bound.allows`` at every design frequency, the last
   (high-frequency) bound on a dense grid above the last design frequency (failures there are
   added to the design frequencies and the loop is reshaped, ``dense_rounds``), the given
   closed-loop ``specs`` on the nominal loop on a dense grid, and nominal closed-loop stability
   (:func:`~trilayer.runtime.qft.stability.closed_loop_stability`) with a damping floor
   (``min_damping``). ``feasible`` means all of these hold; the result is never worse than the
   gain-scanned seed.

Margins between grid phases follow the rule of ``Bound.allows`` (a phase between two grid
phases takes the smaller margin of the two). The highest-frequency bound is also enforced at
multiples of the last design frequency (``extend_last``), QFT's high-frequency bound.

The cost of feedback is ``sqrt(int |G(j w)|^2 dw / w_last)`` over ``[w_last, 1e4 w_last]``
(``w_last`` the highest design frequency): the sensor-noise power the controller passes to the
plant input beyond the last bound, so it charges both high-frequency gain and bandwidth (a
plateau ``g`` up to a pole at ``w_p`` costs about ``g sqrt(2 w_p / w_last)``). The asymptotic
gain ``|lim s**e G(s)|`` alone can be lowered by pushing zeros out to infinity; it is reported
as ``Controller.high_frequency_gain``.

Limits: between the design frequencies the bounds are not known here (only the nominal loop
is checked there, against ``specs``), so a finished design must be checked on a
dense sampling of the family (:mod:`trilayer.runtime.qft.checks`) and design frequencies
added where it fails. ``blocking`` names the bounds the best controller found still violates;
it proves infeasibility only where a bound allows nothing at any phase (margin ``-inf``).
The state-space realisation is exact in its poles; its frequency response carries the
unavoidable cancellation error ``~ eps |G(inf)| / |G(j omega)|`` of a biproper controller
with a large high- to low-frequency gain ratio (the factored :meth:`Controller.at_omega` has
none).

Modules: :mod:`~trilayer.runtime.qft.bound_table` (the bounds as arrays),
:mod:`~trilayer.runtime.qft.shaping_problem` (cost of feedback, gain scan, stability tests),
:mod:`~trilayer.runtime.qft.lp_cut` (the LP first cut), :mod:`~trilayer.runtime.qft.merit`
(the refinement's vectorised merit and SQP), :mod:`~trilayer.runtime.qft.shaping_verdict`
(the verified result); this module runs them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import control
import numpy as np
import scipy.optimize
import threadpoolctl

from .bound_table import BoundTable, bound_margins  # noqa: F401  (importable from here)
from .controller import Controller
from .elements import Element, Gain, Integrator, RealPole, RealZero
from .lp_cut import lp_first_cut
from .merit import ParametricController, sqp_refine
from .shaping_problem import ShapingProblem, feedback_cost, merge_gains  # noqa: F401
from .shaping_verdict import LoopShapeResult, dense_failures, loop_verdict
from .validation import check_real, nominal_response, zeros_poles_gain

__all__ = ["default_structure", "shape_loop"]


def default_structure(
    omega_min: float,
    omega_max: float,
    *,
    n_poles: int | None = None,
    n_zeros: int | None = None,
    integrator: bool | None = None,
    plant: Any = None,
) -> Controller:
    """A seed controller: gain, optional integrator, real zeros spread over the design band and
    real poles above it, chosen from the plant when it is given.

    Parameters
    ----------
    omega_min, omega_max : float
        Design frequency band (rad/s).
    n_poles, n_zeros : int, optional
        Numbers of real poles (besides the integrator) and real zeros. Default from the plant:
        one lead zero per order of the plant's relative degree beyond one (at least one, at
        most two), one more for an integrator; as many poles as zeros plus one (a strictly
        proper loop rolls off beyond the last bound), plus one when the plant has a lightly
        damped pole (damping < 0.1: gain stabilisation of the mode). Without a plant: 2 and 1.
    integrator : bool, optional
        Include ``1/s``. Default: only when the plant has no pole at the origin (a type-1
        plant already rejects constant disturbances); True without a plant.
    plant : control.LTI or callable, optional
        The nominal plant (or ``omega -> P0(j omega)``): its type and relative degree are read
        from its poles (python-control systems) or from the slope of ``|P0|`` three decades
        outside the design band (callables).

    Returns
    -------
    Controller

    Examples
    --------
    >>> import control
    >>> from trilayer.runtime import qft
    >>> P = control.tf([1.0], [1.0, 1.0, 0.0])  # type 1, relative degree 2
    >>> [type(e).__name__ for e in qft.default_structure(0.1, 10.0, plant=P).elements]
    ['Gain', 'RealZero', 'RealPole', 'RealPole']
    """
    lo = check_real("omega_min", omega_min, positive=True)
    hi = check_real("omega_max", omega_max, positive=True)
    if hi <= lo:
        raise ValueError(f"omega_max must exceed omega_min, got {omega_min!r}, {omega_max!r}")
    kind, rel, light = _plant_shape(plant, lo, hi) if plant is not None else (0, 1, False)
    if integrator is None:
        integrator = kind == 0
    if n_zeros is None:
        n_zeros = min(max(rel - 1, 1), 2) + (1 if integrator and plant is not None else 0)
    if n_poles is None:
        n_poles = (n_zeros + 1 + (1 if light else 0)) if plant is not None else 2
    for name, v in (("n_poles", n_poles), ("n_zeros", n_zeros)):
        if not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"{name} must be an integer >= 0, got {v!r}")
    if n_zeros > n_poles + (1 if integrator else 0):
        raise ValueError("n_zeros must not exceed the number of poles (proper controller)")
    els: list[Element] = [Gain(1.0)]
    if integrator:
        els.append(Integrator(1))
    els += [RealZero(float(w)) for w in np.geomspace(lo, hi, n_zeros + 2)[1:-1]] if n_zeros else []
    els += [RealPole(float(w)) for w in np.geomspace(hi, 10 * hi, n_poles)] if n_poles else []
    return Controller(tuple(els))


def _plant_shape(plant: Any, lo: float, hi: float) -> tuple[int, int, bool]:
    """(type, relative degree, has a lightly damped pole) of a nominal plant."""
    if isinstance(plant, control.LTI):
        z, p, _ = zeros_poles_gain(plant, "plant", proper=False)
        scale = max(1.0, float(np.abs(p).max())) if p.size else 1.0
        at0 = np.abs(p) <= 1e-10 * scale
        kind = int(at0.sum()) - int(np.sum(np.abs(z) <= 1e-10 * scale))
        wn = np.abs(p[~at0])
        light = bool(np.any((wn > 0) & (np.abs(p[~at0].real) < 0.1 * wn)))
        return max(kind, 0), int(p.size - z.size), light
    if not callable(plant):
        raise TypeError(f"plant: expected a python-control system or a callable omega -> P0(j omega), "
                        f"got {type(plant).__name__}")
    w = np.array([lo * 1e-4, lo * 1e-3, hi * 1e3, hi * 1e4])
    mag = np.abs(nominal_response(plant, w))
    slope = np.log10(mag[[1, 3]] / mag[[0, 2]])  # decades of |P| per decade of omega
    return max(int(round(-slope[0])), 0), max(int(round(-slope[1])), 0), False

#: Points per decade of the dense verification grid of :func:`shape_loop`.
DENSE_PER_DECADE = 200
#: The dense verification grid ends this factor above the highest design frequency.
DENSE_SPAN = 1e6


def _dense_table(base: BoundTable) -> tuple[BoundTable, BoundTable]:
    """The bounds of the dense verification of :func:`shape_loop` above the last design
    frequency, up to ``DENSE_SPAN`` times it: the last bound (all its specifications), QFT's
    high-frequency bound. Two tables on one grid (a frequency passes if the nominal loop
    satisfies either); here both are the same."""
    top = float(base.omega[-1])
    n = int(math.ceil(DENSE_PER_DECADE * math.log10(DENSE_SPAN))) + 1
    w_hi = top * np.geomspace(1.0, DENSE_SPAN, n)[1:]
    table = base.rows_at(w_hi, np.full(w_hi.shape, base.omega.size - 1), "dense")
    return table, table

def _refine(prob: ShapingProblem, ctrl: Controller, fixed: Sequence[int], maxiter: int,
            history: list, stage: str) -> Controller:
    """Local refinement of the free parameters (log coordinates) on the vectorised merit
    (:class:`~trilayer.runtime.qft.merit.LoopMerit`: exact penalty on the bound margins, cost
    of feedback, Nyquist-count barrier on nominal instability for every plant kind): from a
    start that meets its bounds an SQP (SLSQP inside the search box, value and Jacobians from
    one batch of ``n + 1`` candidates), then a Nelder-Mead polish on the exact merit (the
    conservative margins are only piecewise smooth)."""
    merit = prob.merit_for(ctrl, fixed)
    param = merit.param
    if param.n == 0:
        return ctrl
    x0 = param.x0
    best, f_best = x0, merit(x0)
    budget = max(maxiter, 1)
    # a quarter of the budget at most: the Nelder-Mead polish always gets the rest
    x_sqp = sqp_refine(merit, best, max(10, budget // (4 * (param.n + 1))), max_calls=budget // 4)
    f_sqp = merit(x_sqp)
    if f_sqp < f_best:
        best, f_best = x_sqp, f_sqp
    for _ in range(2):  # a Nelder-Mead restart from the best point resets the simplex size
        left = budget - merit.calls
        if left < 2 * param.n + 2:
            break
        res = scipy.optimize.minimize(
            merit, best, method="Nelder-Mead",
            options={"maxiter": left, "maxfev": left, "xatol": 1e-4, "fatol": 1e-6,
                     "adaptive": True, "initial_simplex": _simplex(best, 0.3)},
        )
        gain = f_best - res.fun
        if res.fun < f_best:
            best, f_best = res.x, float(res.fun)
        if gain < 1e-4:  # a restart that no longer improves ends the refinement
            break
    out = param.build(best)
    sc = prob.score(out)
    history.append((stage, float(10 ** sc[1]), float(sc[0] + prob.margin_db)))
    return out


def _simplex(x: np.ndarray, step: float) -> np.ndarray:
    return np.vstack([x] + [x + step * e for e in np.eye(x.size)])

def shape_loop(
    bounds: Sequence[Any],
    plant: Any,
    structure: Controller | None = None,
    *,
    fixed: Sequence[int] = (),
    margin_db: float = 0.05,
    active_db: float = 0.5,
    lp_iterations: int = 10,
    sector_deg: float = 20.0,
    use_lp: bool = True,
    refine: bool = True,
    maxiter: int = 3000,
    n_starts: int = 4,
    seed: int = 0,
    plant_unstable_poles: int = 0,
    plant_origin_poles: int = 0,
    extend_last: Sequence[float] = (1.5, 2.0, 3.0, 5.0, 10.0, 30.0, 100.0),
    min_damping: float = 1e-3,
    dense_rounds: int = 2,
    specs: Sequence[Any] = (),
) -> LoopShapeResult:
    """Automatic QFT loop shaping: a controller that meets every bound with nominal stability
    and the least high-frequency gain.

    Parameters
    ----------
    bounds : sequence of Bound
        QFT bounds (``qft.bound`` / ``qft.tracking_bound`` results, or their intersections);
        several bounds at one frequency are intersected. All must share one phase grid.
    plant : control.TransferFunction or control.StateSpace or callable
        Nominal plant ``P0``: the one the bounds were computed for. A callable maps ``omega``
        (array, rad/s) to ``P0(j omega)``.
    structure : Controller, optional
        Structure and seed (a hand design, or :func:`default_structure`). Its element types and
        counts are kept by the refinement; the LP first cut keeps its poles and re-optimises its
        numerator (numerator degree = number of zeros). Default:
        ``default_structure(omega_min, omega_max, n_poles=2, n_zeros=1, integrator=True)``.
    fixed : sequence of int
        Indices of elements of ``structure`` that the refinement must not change (only used
        when ``use_lp`` is False, since the LP rebuilds the numerator).
    margin_db : float
        Safety margin (dB) the optimiser aims for inside every bound.
    active_db : float
        Bounds with a margin below this are reported as active.
    lp_iterations, sector_deg : int, float
        Number of sequential LPs and the half-width (deg) of the phase sector (trust region).
    use_lp, refine : bool
        Run the LP first cut / the local refinement.
    maxiter : int
        Nelder-Mead evaluations per refinement round.
    n_starts : int
        Number of refinement starts: the LP result, the seed, and deterministic perturbations
        of the best point (``numpy.random.default_rng(seed)``).
    seed : int
        Seed of the perturbations (the result is deterministic).
    plant_unstable_poles, plant_origin_poles : int
        For callable plants: open right half-plane poles and poles at the origin of ``P0``
        (Nyquist stability check).
    extend_last : sequence of float
        The highest-frequency bound is also enforced at ``omega_last * factor`` for these
        factors (> 1), QFT's high-frequency bound: it stops the optimiser from placing the
        crossover above the last design frequency. Pass ``()`` to disable. These extra
        frequencies appear in the result's ``omega`` and ``margins_db``.
    min_damping : float
        Damping floor in [0, 1): for rational plants ``feasible`` also requires every nominal
        closed-loop pole ``p`` to have ``-Re(p) / |p| >= min_damping`` (a loop that is stable
        only by a hair has a huge closed-loop peak between the design frequencies).
    dense_rounds : int
        Verification rounds. After shaping, the nominal loop is checked on a dense grid
        above the last design frequency (``DENSE_PER_DECADE`` points per decade up to
        ``DENSE_SPAN`` times it) against the last bound (QFT's high-frequency bound, which
        ``extend_last`` samples only at a few factors). Where it fails and rounds are left,
        the failing frequencies and the high-frequency bound at 10 points per decade over the
        whole span join the design frequencies and the loop is reshaped. Between design
        frequencies the bounds themselves change and are not known here: see ``specs``.
    specs : sequence of ClosedLoopSpec
        Closed-loop specifications (e.g. those the bounds were computed for) that the nominal
        loop must meet on a dense grid with local refinement
        (:func:`~trilayer.runtime.qft.checks.check_frequency_specs` on the nominal plant). The
        nominal plant is a member of the family, so this is a necessary condition, exact
        between the design frequencies; a design that fails it is reported infeasible. The
        family itself is checked by ``qft.check_frequency_specs`` /
        ``qft.iterate_loop_shaping``.

    Returns
    -------
    LoopShapeResult
        Never raises for infeasible specifications: ``feasible`` is False and ``blocking`` names
        the frequencies whose bounds are violated. ``feasible`` is True only if every bound
        holds at every design frequency (``Bound.allows``) and on the dense high-frequency
        grid (see ``dense_rounds``), and the
        nominal loop is stable (with the damping floor for rational plants). The returned
        controller is never worse than the (gain-scanned) seed.

    Examples
    --------
    >>> import control, numpy as np
    >>> from trilayer.runtime import qft
    >>> omega = np.array([0.3, 1.0, 3.0])
    >>> plants = [control.tf([k], [1.0, a]) for k in (1.0, 3.0) for a in (1.0, 2.0)]
    >>> points = np.array([[complex(np.squeeze(p(1j * w))) for w in omega] for p in plants])
    >>> specs = [qft.robust_stability(1.3), qft.output_disturbance(0.5, (0.0, 1.0))]
    >>> bset = qft.bounds(points, plants[0], specs, omega, np.arange(-360.0, 0.1, 5.0))
    >>> res = qft.shape_loop(bset.combined, plants[0], n_starts=1, maxiter=300)
    >>> res.feasible, res.stable
    (True, True)
    """
    base = BoundTable.from_bounds(bounds)
    table = base.extended(extend_last)
    margin_db = check_real("margin_db", margin_db)
    if margin_db < 0:
        raise ValueError(f"margin_db must be >= 0, got {margin_db!r}")
    active_db = check_real("active_db", active_db)
    sector_deg = check_real("sector_deg", sector_deg)
    if not 0.0 < sector_deg < 90.0:
        raise ValueError(f"sector_deg must lie in (0, 90), got {sector_deg!r}")
    for name, v, least in (("lp_iterations", lp_iterations, 0), ("maxiter", maxiter, 1),
                           ("n_starts", n_starts, 1), ("plant_unstable_poles", plant_unstable_poles, 0),
                           ("plant_origin_poles", plant_origin_poles, 0), ("dense_rounds", dense_rounds, 0)):
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < least:
            raise ValueError(f"{name} must be an integer >= {least}, got {v!r}")
    for name, v, most in (("n_starts", n_starts, MAX_STARTS), ("maxiter", maxiter, MAX_ITER),
                          ("lp_iterations", lp_iterations, MAX_ITER), ("dense_rounds", dense_rounds, 10)):
        if v > most:
            raise ValueError(f"{name} must be at most {most}, got {v!r}")
    min_damping = check_real("min_damping", min_damping)
    if not 0.0 <= min_damping < 1.0:
        raise ValueError(f"min_damping must lie in [0, 1), got {min_damping!r}")
    if isinstance(plant, control.LTI) and not control.isctime(plant, strict=False):
        raise ValueError(f"plant must be a continuous-time system (dt = 0), got dt = {plant.dt!r}: "
                         "the bounds and the stability check are in s = j omega")
    prob = ShapingProblem(table, plant, margin_db, float(base.omega[-1]), plant_unstable_poles, plant_origin_poles)
    if structure is None:
        w_lo = float(table.omega.min())
        structure = default_structure(w_lo, max(float(table.omega.max()), 10.0 * w_lo), plant=plant)
    if not isinstance(structure, Controller):
        raise TypeError(f"structure must be a Controller, got {structure!r}")
    if any(not -len(structure.elements) <= i < len(structure.elements) for i in fixed):
        raise ValueError(f"fixed indices {tuple(fixed)} out of range")
    fixed = tuple(sorted({i % len(structure.elements) for i in fixed}))
    # one BLAS thread: the shaper's linear algebra is small (closed-loop eigenvalues of one
    # loop, SLSQP's least squares), where threads only add overhead, and its optimiser path
    # must not depend on the caller's thread count (a path change once ended on a design that
    # failed its dense check); process-wide for the duration of the call
    with threadpoolctl.threadpool_limits(1, user_api="blas"):
        history: list = []
        seed_ctrl = merge_gains(structure) if not fixed else structure
        floor = (plant_unstable_poles, plant_origin_poles, min_damping)
        dense_table = _dense_table(base)
        rng = np.random.default_rng(seed)
        best, best_s = None, None
        for round_ in range(dense_rounds + 1):
            best, best_s = _shape_once(prob, seed_ctrl if best is None else best, fixed, use_lp and round_ == 0,
                                       refine, maxiter, n_starts if round_ == 0 else 1, lp_iterations,
                                       sector_deg, rng, history, floor, best, best_s)
            fail = dense_failures(prob, dense_table, best)
            if not fail.any() or round_ == dense_rounds:
                break
            # the failing dense frequencies join the design frequencies, and the high-frequency
            # bound at 10 points per decade over the whole span (else the optimiser only moves the
            # crossover beyond the added frequencies)
            dw = dense_table[0].omega
            rows = np.flatnonzero(fail)
            n = int(math.ceil(10 * math.log10(DENSE_SPAN))) + 1
            w_hi = base.omega[-1] * np.geomspace(1.0, DENSE_SPAN, n)[1:]
            rows = np.union1d(rows, np.searchsorted(dw, w_hi).clip(0, dw.size - 1))
            rows = rows[~np.isin(dw[rows], prob.table.omega)]
            table = prob.table.merged(dense_table[0].rows_at(dw[rows], rows, "dense"))
            prob = ShapingProblem(table, plant, margin_db, float(base.omega[-1]), plant_unstable_poles, plant_origin_poles)
            best_s = _score_stable(prob, best, floor)  # rescored on the larger table
            history.append((f"dense[{round_}]", float(10 ** best_s[1]), float(best_s[0] + margin_db)))
        return loop_verdict(prob, best, history, active_db, plant_unstable_poles, plant_origin_poles,
                                min_damping, dense_table, tuple(specs))


#: Most refinement starts and optimiser iterations :func:`shape_loop` accepts.
MAX_STARTS = 64
MAX_ITER = 100_000

def _score_stable(prob: ShapingProblem, ctrl: Controller, floor: tuple[int, int, float]) -> tuple[float, float]:
    """:func:`_score`, with unstable (or under-damped) designs ranked below every stable one."""
    sc = prob.score(ctrl)
    if not prob.stable(ctrl, *floor):
        sc = (min(sc[0], -1.0), sc[1])
    return sc


def _shape_once(prob: ShapingProblem, seed_ctrl: Controller, fixed: tuple, use_lp: bool, refine: bool,
                maxiter: int, n_starts: int, lp_iterations: int, sector_deg: float,
                rng: np.random.Generator, history: list, floor: tuple[int, int, float],
                best: Controller | None, best_s: tuple[float, float] | None
                ) -> tuple[Controller, tuple[float, float]]:
    """Seed gain scan, LP first cut, refinement starts; the best of them, the seed itself and
    ``best`` (the incumbent from an earlier round)."""
    if not fixed:
        seed_ctrl = prob.scan_gain(seed_ctrl)
    sc = _score_stable(prob, seed_ctrl, floor)
    history.append(("seed", float(10 ** sc[1]), float(sc[0] + prob.margin_db)))
    if best is None or _better(sc, best_s):  # never worse than the seed
        best, best_s = seed_ctrl, sc
    starts = [seed_ctrl]
    if use_lp and not fixed:
        starts.insert(0, lp_first_cut(prob, seed_ctrl, lp_iterations, sector_deg, history))
    if not refine:
        for cand in starts:
            cand_s = _score_stable(prob, cand, floor)
            if _better(cand_s, best_s):
                best, best_s = cand, cand_s
        return best, best_s
    for n in range(max(n_starts, len(starts))):
        start = starts[n] if n < len(starts) else _perturb(prob, best, rng, fixed)
        cand = _refine(prob, start, fixed, maxiter, history, f"refine[{n}]")
        cand_s = _score_stable(prob, cand, floor)
        if _better(cand_s, best_s):
            best, best_s = cand, cand_s
    return best, best_s

def _perturb(prob: ShapingProblem, ctrl: Controller, rng: np.random.Generator, fixed: Sequence[int]) -> Controller:
    """A new start near ``ctrl``: its free parameters plus N(0, 0.5) in log coordinates, the
    damping ratios kept inside the damping box (a start outside the box would widen it: see
    :class:`~trilayer.runtime.qft.merit.ParametricController`)."""
    par = ParametricController(ctrl, fixed, (float(prob.table.omega.min()), float(prob.omega_last)),
                               prob.zeta_min)
    x = par.x0 + rng.normal(0.0, 0.5, par.n)
    z = par.kinds == 2
    x[z] = np.clip(x[z], *par.zeta_box)
    return par.build(x)


def _better(a: tuple[float, float], b: tuple[float, float]) -> bool:
    if (a[0] >= 0 and b[0] >= 0) or a[0] == b[0]:
        return a[1] < b[1]
    return a[0] > b[0]
