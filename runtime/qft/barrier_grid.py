"""The loop shaper's stability barrier grid: where the nominal loop's Nyquist count is sampled.

:class:`~trilayer.runtime.qft.merit.LoopMerit` counts the encirclements of every candidate's
nominal ``1 + L`` on one fixed grid (vectorised over the batch). :func:`nyquist_grid` builds it
from the design frequencies and the plant's poles and zeros (points across each lightly damped
one); for a plant known only by its frequency response, :func:`loop_resolved_grid` refines it
where the start loop turns or changes fast (its resonances), since it has no poles to place
points at.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .controller import Controller
from .merit import FREQUENCY_SPAN
from .stability import fast_loop_intervals, log_midpoints

# (internal to the loop shaper, as merit.py's grid was: nothing for the qft namespace)
__all__: list[str] = []

#: Largest phase step (rad) of the start loop's ``1 + L`` between neighbours on the barrier grid
#: of a frequency-response-only plant (:func:`loop_resolved_grid`): a third of the 1.5 rad up to
#: which :func:`~trilayer.runtime.qft.merit.winding_count` trusts a step, so that candidates near
#: the start are resolved too.
START_LOOP_STEP = 0.5
#: Halvings of an interval at most (:func:`loop_resolved_grid`).
START_LOOP_HALVINGS = 6


def nyquist_grid(omega: np.ndarray, plant_poles: np.ndarray | None, plant_zeros: np.ndarray | None,
                 per_decade: int = 30) -> np.ndarray:
    """The barrier's fixed grid: log-spaced from a decade below the search box of the corner
    frequencies, ``omega_min / (10 FREQUENCY_SPAN)`` (and two decades below every plant corner),
    to a decade above it (two above every plant corner), plus 25 points across each lightly damped
    plant pole or zero (``|omega - omega_n| <= 6 zeta omega_n``).

    Parameters
    ----------
    omega : numpy.ndarray
        Design frequencies (rad/s).
    plant_poles, plant_zeros : numpy.ndarray or None
        Nominal plant poles and zeros (None for a frequency-response-only plant).
    per_decade : int
        Density of the log grid.

    Returns
    -------
    numpy.ndarray
        Increasing frequencies (rad/s).
    """
    roots = np.concatenate([r for r in (plant_poles, plant_zeros) if r is not None] + [np.zeros(0, complex)])
    mod = np.abs(roots)
    mod = mod[mod > 0]
    lo = min(float(omega.min()) / (10 * FREQUENCY_SPAN), float(mod.min()) / 100 if mod.size else np.inf)
    hi = max(float(omega.max()) * (10 * FREQUENCY_SPAN), float(mod.max()) * 100 if mod.size else 0.0)
    n = int(math.ceil(per_decade * math.log10(hi / lo))) + 1
    parts = [np.geomspace(lo, hi, n), omega]
    for r in roots:
        wn = abs(r)
        zeta = -r.real / wn if wn > 0 else 1.0
        if wn > 0 and abs(zeta) < 0.3:
            span = max(abs(zeta), 1e-4) * 6.0
            parts.append(wn * (1.0 + np.linspace(-span, span, 25)))
    w = np.unique(np.concatenate(parts))
    return w[w > 0]


def loop_resolved_grid(omega: np.ndarray, p0: np.ndarray, plant: Callable[[np.ndarray], np.ndarray],
                       controller: Controller, max_step: float = START_LOOP_STEP,
                       halvings: int = START_LOOP_HALVINGS) -> tuple[np.ndarray, np.ndarray]:
    """The barrier grid of a frequency-response plant, refined where the start loop turns fast.

    :func:`nyquist_grid` puts points across lightly damped plant poles; without poles (a
    distributed-parameter plant's resonances) a candidate whose ``1 + L`` turns by more than
    1.5 rad between two grid points is unresolved and is counted by the exact (adaptive) Nyquist
    test instead, some 2 ms each; a mode narrower than the spacing is not seen at all, and a
    loop it destabilises is counted stable. Intervals are halved (in log omega) where the start
    loop's ``1 + P0 G`` turns by more than ``max_step``, and where ``L`` itself changes much
    faster than around it at a gain that matters
    (:func:`~trilayer.runtime.qft.stability.fast_loop_intervals`); a delay's phase rotation adds
    nothing (its rate varies slowly from interval to interval).

    Parameters
    ----------
    omega, p0 : numpy.ndarray
        The grid (increasing, rad/s) and the plant on it.
    plant : callable
        ``plant(omega) -> P0(j omega)`` for the added points.
    controller : Controller
        The loop's start.
    max_step : float
        Largest phase step kept (rad).
    halvings : int
        Rounds of halving at most.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        The refined grid and the plant on it.
    """
    w, p = omega, p0
    for _ in range(halvings):
        loop = p * controller.at_omega(w)
        with np.errstate(divide="ignore", invalid="ignore"):
            turn = np.abs(np.angle((1.0 + loop[1:]) / (1.0 + loop[:-1]))) > max_step
        turn |= fast_loop_intervals(w, loop)
        mid = log_midpoints(w, turn)
        if not mid.size:
            break
        order = np.argsort(np.concatenate([w, mid]), kind="stable")
        w = np.concatenate([w, mid])[order]
        p = np.concatenate([p, plant(mid)])[order]
    return w, p
