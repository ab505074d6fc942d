"""The QFT design iteration: shape the loop, check the family densely, add the failing frequencies.

Bounds hold at the design frequencies only.  A lightly damped plant makes peaks of the closed-loop
functions narrower than any fixed grid, so a loop that meets every bound can still fail between
design frequencies.  :func:`iterate_loop_shaping` is the usual QFT remedy, for any plant family:
shape the loop (:func:`~trilayer.runtime.qft.loopshape.shape_loop`), check every frequency spec on
a dense sampling of the family (:func:`~trilayer.runtime.qft.checks.check_frequency_specs`), add
the frequencies where a member fails to the design frequencies, recompute the bounds and reshape
from the last controller.

The optimiser's path is chaotic (a 1e-12 change of the seed can end on another local optimum), so
a loop that still fails after the last round can be shaped again from a restart next to the seed
(:func:`restart_near`, ``restarts=``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .checks import FrequencyCheck, check_frequency_specs
from .controller import Controller
from .loopshape import LoopShapeResult, default_structure, shape_loop
from .stability import StabilityCheck, closed_loop_stability
from .validation import check_count, check_omega

__all__ = ["ShapingRounds", "iterate_loop_shaping", "restart_near", "RESTART_SCALE"]


@dataclass(frozen=True)
class ShapingRounds:
    """Outcome of :func:`iterate_loop_shaping`.

    Attributes
    ----------
    loop : LoopShapeResult
        The last loop-shaping result (its ``controller`` is the design).
    omega : numpy.ndarray
        The design frequencies of the last round (the initial ones plus those added).
    bounds : Any
        The bounds of the last round (what ``bounds_at(omega)`` returned).
    checks : tuple of FrequencyCheck
        The dense check of the last controller.
    rounds : int
        Number of loop-shaping rounds run.
    stability : StabilityCheck or None
        Closed-loop stability of every member of ``family`` with the last controller (a loop can
        meet its bounds and every frequency spec and still leave members unstable); None when
        ``family`` is a kind :func:`closed_loop_stability` does not take.
    restarts : int
        Restarts (:func:`restart_near`) the result needed; 0 when the first attempt passed.
    """

    loop: LoopShapeResult
    omega: np.ndarray
    bounds: Any
    checks: tuple[FrequencyCheck, ...]
    rounds: int
    stability: StabilityCheck | None
    restarts: int = 0

    @property
    def passed(self) -> bool:
        """Every frequency spec met on ``family`` and every member stable (where checked)."""
        stable = self.stability is None or self.stability.family_stable
        return bool(stable and all(c.family_passed for c in self.checks))

    @property
    def worst(self) -> dict[str, float]:
        """Largest closed-loop magnitude over the family per spec label (last round)."""
        return {c.label: float(c.worst_magnitude.max()) for c in self.checks}


def _combined(bounds: Any) -> Any:
    """The bounds ``shape_loop`` takes: a BoundSet's per-frequency intersections, else as given."""
    return bounds.combined if hasattr(bounds, "combined") else bounds


def iterate_loop_shaping(
    bounds_at: Callable[[np.ndarray], Any],
    nominal: Any,
    family: Any,
    specs: Sequence[Any],
    omega: Any,
    structure: Controller | None = None,
    *,
    initial_bounds: Any = None,
    max_rounds: int = 3,
    fixed: Sequence[int] = (),
    use_lp: bool = True,
    n_starts: int = 4,
    later_starts: int = 2,
    margin_db: float = 0.05,
    maxiter: int = 3000,
    seed: int = 0,
    max_new: int = 12,
    plant_unstable_poles: int = 0,
    plant_origin_poles: int = 0,
    restarts: int = 0,
    accept: Callable[[Controller], bool] | None = None,
    progress: Callable[[str], None] | None = None,
) -> ShapingRounds:
    """Shape the loop, check the family densely, add the failing frequencies, reshape.

    Round ``k`` runs :func:`~trilayer.runtime.qft.loopshape.shape_loop` on ``bounds_at(omega)``
    from the previous controller, then :func:`~trilayer.runtime.qft.checks.check_frequency_specs`
    on ``family``.  If a member fails a spec and rounds are left, the worst frequencies of the
    failing members (distinct to 0.2 %, at most ``max_new``, each with its neighbours at
    -0.5 % and +0.5 %) join the design frequencies.

    Parameters
    ----------
    bounds_at : callable
        ``bounds_at(omega) -> BoundSet`` (or a sequence of bounds) at design frequencies
        ``omega`` (rad/s), e.g. ``lambda w: qft.bounds(templates(w), P0, specs, w, phases)``.
    nominal : control.LTI or callable
        Nominal plant ``P0`` the bounds were computed for (see ``shape_loop``).
    family : plant family
        Members for the dense check (anything ``check_frequency_specs`` accepts); use members
        other than the template points.
    specs : sequence of ClosedLoopSpec or TrackingSpec
        The frequency specs checked densely on ``family``; the closed-loop ones are also passed
        to ``shape_loop`` (its ``specs``: the nominal loop must meet them between the design
        frequencies for a feasible verdict).
    omega : array_like
        Initial design frequencies (rad/s), 1-D.
    structure : Controller, optional
        Structure and seed of the first round (see ``shape_loop``).
    initial_bounds : BoundSet or sequence of bounds, optional
        ``bounds_at(omega)`` when the caller has already computed it.
    max_rounds : int
        Most loop-shaping rounds (>= 1).
    fixed : sequence of int
        Elements the refinement keeps (``shape_loop``'s ``fixed``).
    use_lp : bool
        Run the LP first cut in the first round (later rounds refine only).
    n_starts : int
        Refinement starts of the first round.
    later_starts : int
        Refinement starts of the later rounds.
    margin_db : float
        Margin (dB) the loop shaping keeps inside every bound.
    maxiter : int
        Evaluation budget of each refinement start (``shape_loop``'s ``maxiter``).
    seed : int
        Seed of the refinement starts' perturbations (``shape_loop``'s ``seed``): another seed
        gives other local optima from the same structure.
    max_new : int
        Most failing frequencies added per round.
    plant_unstable_poles, plant_origin_poles : int
        For a callable ``nominal``: its open right half-plane poles and poles at the origin
        (``shape_loop``'s Nyquist count).
    restarts : int
        Most restarts: while the last round's loop is infeasible, fails the dense check or is
        refused by ``accept``, the rounds run again from ``restart_near(structure, seed + k, fixed)``
        with perturbation seed ``seed + k``, ``k = 1, 2, ...`` (from the initial design
        frequencies). 0: no restart.
    accept : callable(Controller) -> bool, optional
        A further test of a loop that passed (time-domain specs, say); None accepts it.
    progress : callable(str), optional
        Receives one line per round and per restart.

    Returns
    -------
    ShapingRounds

    Examples
    --------
    >>> import control, numpy as np
    >>> from trilayer.runtime import qft
    >>> plants = [control.tf([k], [1.0, 1.0]) for k in (1.0, 2.0)]
    >>> specs = [qft.robust_stability(1.3)]
    >>> def bounds_at(w):
    ...     pts = np.array([[complex(np.squeeze(p(1j * x))) for x in w] for p in plants])
    ...     return qft.bounds(pts, plants[0], specs, w, np.arange(-360.0, 0.1, 5.0))
    >>> out = qft.iterate_loop_shaping(bounds_at, plants[0], plants, specs, [0.5, 2.0],
    ...                                max_rounds=2, n_starts=1)  # doctest: +SKIP
    >>> out.loop.controller  # doctest: +SKIP
    """
    say = progress if progress is not None else (lambda line: None)
    w = check_omega(omega)
    max_rounds = check_count("max_rounds", max_rounds, 1)
    max_new = check_count("max_new", max_new, 1)
    restarts = check_count("restarts", restarts, 0)
    if accept is not None and not callable(accept):
        raise TypeError(f"accept must be callable or None, got {type(accept).__name__}")
    bset = bounds_at(w) if initial_bounds is None else initial_bounds

    def attempt(ctrl: Controller | None, seed: int, w: np.ndarray = w, bset: Any = bset) -> ShapingRounds:
        for round_ in range(max_rounds):
            res = shape_loop(_combined(bset), nominal, ctrl, fixed=fixed, use_lp=use_lp and round_ == 0,
                             n_starts=n_starts if round_ == 0 else later_starts, margin_db=margin_db, maxiter=maxiter,
                             seed=seed, specs=tuple(s for s in specs if getattr(s, "kind", "tracking") != "tracking"),
                             plant_unstable_poles=plant_unstable_poles, plant_origin_poles=plant_origin_poles)
            ctrl = res.controller
            checks = check_frequency_specs(family, ctrl, specs)
            stability = _family_stability(family, ctrl, plant_unstable_poles, plant_origin_poles)
            failing = [c for c in checks if not c.family_passed]
            say(f"loop shaping round {round_ + 1}: {res.message}; dense check "
                + ", ".join(f"{c.label} {float(c.worst_magnitude.max()):.4g}" for c in checks)
                + ("" if stability is None or stability.family_stable
                   else f"; {int(np.sum(~np.asarray(stability.stable)))} members unstable"))
            if (not failing and (stability is None or stability.family_stable)) or round_ == max_rounds - 1:
                break
            # an unstable member's Nyquist curve is on the wrong side of -1 near the frequency of
            # its unstable closed-loop poles: design frequencies there give the bounds that forbid it
            new = np.concatenate([c.worst_omega[~c.passed] for c in failing] + [_unstable_frequencies(stability)])
            new = np.unique(np.round(np.log10(new), 3))  # distinct to 0.2 %
            new = 10.0 ** new[np.argsort(new)][:max_new]
            new = np.concatenate([new * f for f in (0.995, 1.0, 1.005)])
            w = np.unique(np.concatenate([w, new]))
            bset = bounds_at(w)
        return ShapingRounds(res, w, bset, tuple(checks), round_ + 1, stability)

    out = attempt(structure, seed)
    for k in range(1, restarts + 1):
        if not out.loop.feasible:
            why = "the shaper calls the loop infeasible"
        elif not out.passed:
            why = "the loop fails its dense check"
        elif accept is not None and not accept(out.loop.controller):
            why = "the loop is not accepted"
        else:
            break
        if structure is None:  # shape_loop's own default, from the same design frequencies
            structure = default_structure(float(w.min()), max(float(w.max()), 10.0 * float(w.min())), plant=nominal)
        say(f"{why}: restart {k} of {restarts}, near the seed (perturbation seed {seed + k})")
        out = replace(attempt(restart_near(structure, seed + k, fixed), seed + k), restarts=k)
    return out


#: Size of a restart's move (:func:`restart_near`), in the refinement's log coordinates.
RESTART_SCALE = 1e-6


def restart_near(ctrl: Controller, seed: int, fixed: Sequence[int] = ()) -> Controller:
    """A loop-shaping start next to ``ctrl``, from which the optimiser takes another path.

    Each free parameter (log gain, log corner frequencies, logit dampings) of the elements not in
    ``fixed`` is moved by :data:`RESTART_SCALE` times a standard normal draw of
    ``numpy.random.default_rng(seed)``.

    Parameters
    ----------
    ctrl : Controller
    seed : int
    fixed : sequence of int
        Elements kept as they are (``shape_loop``'s ``fixed``).

    Returns
    -------
    Controller
        Same structure as ``ctrl``.

    Examples
    --------
    >>> from trilayer.runtime import qft
    >>> G = qft.Controller((qft.Gain(2.0), qft.RealZero(1.0), qft.RealPole(30.0)))
    >>> [round(e.omega, 4) for e in qft.restart_near(G, 1).elements[1:]]
    [1.0, 30.0]
    """
    if not isinstance(ctrl, Controller):
        raise TypeError(f"ctrl must be a Controller, got {type(ctrl).__name__}")
    keep = {i % len(ctrl.elements) for i in fixed}
    rng = np.random.default_rng(seed)
    return Controller(tuple(e if i in keep else
                            e.from_params(e.to_params() + RESTART_SCALE * rng.standard_normal(e.to_params().size))
                            for i, e in enumerate(ctrl.elements)))


def _family_stability(family: Any, ctrl: Controller, p_rhp: Any, p_origin: Any) -> StabilityCheck | None:
    """:func:`closed_loop_stability` of the check family, or None for a family kind it does not
    take (a frequency-response object that is neither callable nor a state-space family: its
    owner checks stability its own way)."""
    try:
        return closed_loop_stability(family, ctrl, plant_unstable_poles=p_rhp, plant_origin_poles=p_origin)
    except TypeError as error:
        if "plant: expected" in str(error):
            return None
        raise


def _unstable_frequencies(stability: StabilityCheck | None) -> np.ndarray:
    """``|Im p|`` of the closed-right-half-plane poles of the unstable members (rad/s, > 0);
    empty for the Nyquist method, which has no poles."""
    if stability is None or stability.method != "poles" or stability.family_stable:
        return np.empty(0)
    p = np.asarray(stability.poles)[:, ~np.asarray(stability.stable)]
    bad = p[p.real >= -stability.tol * np.maximum(1.0, np.abs(p))]
    return np.abs(bad.imag[np.abs(bad.imag) > 0])
