"""The loop shaper's problem: bounds, nominal plant, cost of feedback and the stability tests.

:class:`ShapingProblem` holds what every stage of
:func:`~trilayer.runtime.qft.loopshape.shape_loop` works on (the :class:`BoundTable`, the
nominal plant on the design, cost and Nyquist-barrier grids, its state-space realisation) and
the evaluations they share: exact and grid margins, the cost of feedback
(:func:`feedback_cost`), the seed gain scan, the vectorised merit of a structure
(:class:`~trilayer.runtime.qft.merit.LoopMerit`) and nominal stability.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import control
import numpy as np

from .bound_table import BoundTable
from .controller import Controller
from .elements import Gain
from .barrier_grid import loop_resolved_grid, nyquist_grid
from .merit import LoopMerit, ParametricController, damping_floor, origin_poles_of, rhp_poles_of, winding_count
from .realisation import series, state_space_arrays, unity_feedback_matrix, well_scaled_realisation
from .stability import closed_loop_stability
from .validation import check_real, nominal_response

__all__ = ["ShapingProblem", "feedback_cost", "merge_gains"]


def feedback_cost(controller: Controller, omega_last: float) -> float:
    """Cost of feedback: gain and bandwidth of the controller beyond the last bound.

    Parameters
    ----------
    controller : Controller
    omega_last : float
        Highest design frequency (rad/s).

    Returns
    -------
    float
        ``sqrt(int |G(j w)|^2 dw / omega_last)`` over ``[omega_last, 1e4 omega_last]``
        (trapezoid rule on 161 log-spaced points): the sensor-noise power the controller passes
        to the plant input beyond the last bound, relative to a band of width ``omega_last``.
    """
    w_l = check_real("omega_last", omega_last, positive=True)
    w = _cost_grid(w_l)
    return _cost_from_values(controller.at_omega(w), w, w_l)


def _cost_grid(omega_last: float) -> np.ndarray:
    """The 161 log-spaced frequencies of :func:`feedback_cost` over ``[w_last, 1e4 w_last]``."""
    return omega_last * np.geomspace(1.0, 1e4, 161)


def _cost_from_values(g: np.ndarray, w: np.ndarray, omega_last: float) -> float:
    """:func:`feedback_cost` from the controller's values ``g`` on ``_cost_grid``."""
    g2 = np.abs(g) ** 2
    return float(math.sqrt(np.sum(0.5 * (g2[1:] + g2[:-1]) * np.diff(w)) / omega_last))


def merge_gains(ctrl: Controller) -> Controller:
    """``ctrl`` with all its gain elements merged into one leading :class:`Gain` (its Bode gain).

    Parameters
    ----------
    ctrl : Controller

    Returns
    -------
    Controller
    """
    k = ctrl.bode_gain
    return Controller((Gain(k),) + tuple(e for e in ctrl.elements if not isinstance(e, Gain)))


def _closed_loop_poles(ctrl: tuple[np.ndarray, ...], plant: tuple[np.ndarray, ...]) -> np.ndarray:
    a = unity_feedback_matrix(series(ctrl, plant))
    return np.linalg.eigvals(a) if a.size else np.zeros(0, complex)


class ShapingProblem:
    """Bounds, nominal plant and the fixed parts of a design, with fast loop evaluation: what
    every stage of :func:`~trilayer.runtime.qft.loopshape.shape_loop` works on.

    Parameters
    ----------
    table : BoundTable
        The bounds (design frequencies and the high-frequency extension).
    plant : control.LTI or callable
        Nominal plant ``P0`` (a callable maps ``omega`` to ``P0(j omega)``).
    margin_db : float
        Safety margin (dB) inside every bound.
    cost_from : float
        Lower end (rad/s) of the cost of feedback (the highest design frequency).
    p_rhp, p_origin : int
        For callable plants: open right half-plane poles and poles at the origin of ``P0``.
    """

    def __init__(self, table: BoundTable, plant: Any, margin_db: float, cost_from: float,
                 p_rhp: int = 0, p_origin: int = 0):
        self.table = table
        self.scores: dict[Controller, tuple[float, float]] = {}  # score() of controllers seen
        self._margins: dict[Controller, np.ndarray] = {}  # margins() of controllers seen
        self._nominal: dict[bytes, np.ndarray] = {}  # nominal_at() per frequency grid
        self.omega_last = cost_from  # the cost of feedback is measured from here on
        self.plant = plant
        if not (isinstance(plant, control.LTI) or callable(plant)):
            raise TypeError(f"plant: expected a python-control SISO system or a callable omega -> P0(j omega) "
                            f"(loop shaping evaluates P0 beyond the bound frequencies and checks nominal "
                            f"stability), got {type(plant).__name__}")
        self.p0 = nominal_response(plant, table.omega)
        self.margin_db = margin_db
        rational = isinstance(plant, control.LTI)
        self.plant_ss = state_space_arrays(plant, "plant") if rational else None

        self.w_cost = _cost_grid(cost_from)
        self.w_eval = np.concatenate([table.omega, self.w_cost])
        # the barrier's Nyquist count: open-loop poles of the plant in the right half-plane and
        # at the origin (rational plants: from the realisation; callable plants: as given)
        if rational:
            poles = np.linalg.eigvals(self.plant_ss[0]) if self.plant_ss[0].size else np.zeros(0, complex)
            scale = max(1.0, float(np.abs(poles).max())) if poles.size else 1.0
            at0 = np.abs(poles) <= 1e-10 * scale
            self.p_origin = int(at0.sum())
            self.p_rhp = int(np.sum((poles.real > 0) & ~at0))
            zeros = np.atleast_1d(control.zeros(plant)) if poles.size else np.zeros(0, complex)
        else:
            poles = zeros = None
            self.p_rhp, self.p_origin = int(p_rhp), int(p_origin)
        self.w_nyq = nyquist_grid(table.omega, poles, zeros)
        self.zeta_min = damping_floor(poles)
        self.p0_nyq = nominal_response(plant, self.w_nyq)

    def merit_for(self, ctrl: Controller, fixed: Sequence[int]) -> LoopMerit:
        """The vectorised merit of the free parameters of ``ctrl``.

        Parameters
        ----------
        ctrl : Controller
            Structure and start.
        fixed : sequence of int
            Elements kept as they are.

        Returns
        -------
        LoopMerit
        """
        param = ParametricController(ctrl, fixed, (float(self.table.omega.min()), float(self.omega_last)),
                                     self.zeta_min)
        w_min = float(self.table.omega.min())

        def exact_unstable(x: np.ndarray) -> float:
            c = param.build(x)
            if self.plant_ss is not None:
                alpha = self.spectral_abscissa(c)
                return 0.0 if alpha < -1e-9 * w_min else max(alpha / w_min, 1e-3)
            try:
                rep = closed_loop_stability(self.plant, c, plant_unstable_poles=self.p_rhp,
                                            plant_origin_poles=self.p_origin)
            except ValueError:  # marginal (the Nyquist plot passes through -1) or unresolved
                return 1e-3
            return float(rep.unstable[0])

        w_nyq, p0_nyq = self.w_nyq, self.p0_nyq
        if self.plant_ss is None:  # no plant poles to put points at: where the start loop turns
            w_nyq, p0_nyq = loop_resolved_grid(w_nyq, p0_nyq, lambda w: nominal_response(self.plant, w), ctrl)
        return LoopMerit(param, self.table.margins, lambda loop: self.table.margins(loop, smooth=True), self.p0, self.table.omega, self.w_cost, self.omega_last,
                         w_nyq, p0_nyq, self.p_rhp + rhp_poles_of(ctrl),
                         self.p_origin + origin_poles_of(ctrl), self.margin_db, exact_unstable)

    def margins(self, ctrl: Controller) -> np.ndarray:
        """Exact margins (each bound's ``margin_db``) of the nominal loop with ``ctrl``.

        Parameters
        ----------
        ctrl : Controller

        Returns
        -------
        numpy.ndarray
            dB per design frequency.
        """
        if ctrl not in self._margins:  # kept: the scores and the verdict ask again
            self._margins[ctrl] = self.table.exact_margins(self.p0 * ctrl.at_omega(self.table.omega))
            self._margins[ctrl].setflags(write=False)
        return self._margins[ctrl]

    def nominal_at(self, omega: np.ndarray) -> np.ndarray:
        """The nominal plant at ``omega`` (kept per grid: the dense verification grid is
        evaluated after every round and again by the verdict).

        Parameters
        ----------
        omega : numpy.ndarray
            Frequencies (rad/s), 1-D.

        Returns
        -------
        numpy.ndarray
            ``P0(j omega)``, read-only.
        """
        key = np.asarray(omega, float).tobytes()
        if key not in self._nominal:
            self._nominal[key] = nominal_response(self.plant, omega)
            self._nominal[key].setflags(write=False)
        return self._nominal[key]

    def cost(self, ctrl: Controller) -> float:
        """:func:`feedback_cost` of ``ctrl`` from the highest design frequency on.

        Parameters
        ----------
        ctrl : Controller

        Returns
        -------
        float
        """
        return feedback_cost(ctrl, self.omega_last)

    def margins_and_cost(self, ctrl: Controller) -> tuple[np.ndarray, float]:
        """Grid margins (:meth:`BoundTable.margins`) and :meth:`cost` from one evaluation of
        the controller.

        Parameters
        ----------
        ctrl : Controller

        Returns
        -------
        (numpy.ndarray, float)
        """
        g = ctrl.at_omega(self.w_eval)
        n = self.table.omega.size
        return (self.table.margins(self.p0 * g[:n]),
                _cost_from_values(g[n:], self.w_cost, self.omega_last))

    def stable_gains(self, ctrl: Controller, factors: np.ndarray) -> np.ndarray:
        """Nominal stability of ``factor * ctrl`` for many factors at once: batched eigenvalues
        for rational plants, the Nyquist count on the barrier grid for callable plants.

        Parameters
        ----------
        ctrl : Controller
        factors : numpy.ndarray
            Gain factors ``(n,)``.

        Returns
        -------
        numpy.ndarray of bool
            ``(n,)``.
        """
        if self.plant_ss is None:
            base = self.p0_nyq * ctrl.at_omega(self.w_nyq)
            n_cw, resolved = winding_count(1.0 + factors[:, None] * base[None, :],
                                           self.p_origin + origin_poles_of(ctrl))
            return resolved & (n_cw + self.p_rhp + rhp_poles_of(ctrl) == 0)
        a, b, c, d = series(well_scaled_realisation(ctrl), self.plant_ss)
        den = 1.0 + factors[:, None, None] * d[0, 0]
        acl = a[None] - factors[:, None, None] * (b @ c)[None] / den
        p = np.linalg.eigvals(acl)
        return np.all(p.real < -1e-9 * np.maximum(1.0, np.abs(p)), axis=1) & (den[:, 0, 0] != 0)

    def spectral_abscissa(self, ctrl: Controller) -> float | None:
        """Largest real part of the nominal closed-loop poles (rational plants).

        Parameters
        ----------
        ctrl : Controller

        Returns
        -------
        float or None
            None for a callable plant; ``inf`` where the realisation fails.
        """
        if self.plant_ss is None:
            return None
        try:
            with warnings.catch_warnings():  # an extreme candidate's realisation may overflow
                warnings.simplefilter("ignore", RuntimeWarning)
                p = _closed_loop_poles(well_scaled_realisation(ctrl), self.plant_ss)
        except (ValueError, np.linalg.LinAlgError):
            return math.inf
        if not np.all(np.isfinite(p)):
            return math.inf
        return float(np.max(p.real)) if p.size else -math.inf

    def fast_stable(self, ctrl: Controller) -> bool | None:
        """Nominal closed-loop stability from the poles (rational plants; no damping floor).

        Parameters
        ----------
        ctrl : Controller

        Returns
        -------
        bool or None
            None for a callable plant.
        """
        if self.plant_ss is None:
            return None
        try:
            p = _closed_loop_poles(well_scaled_realisation(ctrl), self.plant_ss)
        except (ValueError, np.linalg.LinAlgError):
            return False
        return bool(np.all(p.real < -1e-9 * np.maximum(1.0, np.abs(p))))

    def scan_gain(self, ctrl: Controller) -> Controller:
        """Re-set the Bode gain of a seed that violates its bounds: of 481 gains (1e-8..1e8 times
        the current one), those with the best worst-case margin (margins saturated at 3 dB, so that
        excess margin at low frequency does not drive the gain up; stable gains first for rational
        plants), the one nearest to the current gain. A seed that meets its bounds is kept.

        Parameters
        ----------
        ctrl : Controller

        Returns
        -------
        Controller
        """
        if self.margins(ctrl).min() >= self.margin_db and self.fast_stable(ctrl) is not False:
            return ctrl
        base = self.p0 * ctrl.at_omega(self.table.omega) / ctrl.bode_gain
        factor = np.geomspace(1e-8, 1e8, 481)
        k = factor * ctrl.bode_gain
        worst = np.minimum(self.table.margins(k[:, None] * base), 3.0).min(axis=1)
        stable = self.stable_gains(ctrl, factor)
        score = worst + np.where(stable, 0.0, -1e3)
        ok = np.flatnonzero(score >= self.margin_db)  # meets every bound with the safety margin
        good = ok if ok.size else np.flatnonzero(score >= score.max() - 1e-9)
        best = k[good[np.argmin(np.abs(np.log(factor[good])))]]
        return merge_gains(ctrl).replace(0, Gain(float(best)))

    def score(self, ctrl: Controller) -> tuple[float, float]:
        """(worst margin relative to the safety margin, log10 cost): feasible designs first.
        Kept per problem (the exact margins are the costly part, and each refinement's end is
        scored twice: for the history and against the incumbent).

        Parameters
        ----------
        ctrl : Controller

        Returns
        -------
        (float, float)
        """
        if ctrl not in self.scores:
            m = self.margins(ctrl).min() - self.margin_db
            self.scores[ctrl] = (m, math.log10(max(self.cost(ctrl), 1e-300)))
        return self.scores[ctrl]

    def merit(self, ctrl: Controller) -> float:
        """log10(cost) plus an exact penalty on grid margins below the safety margin (the LP
        first cut's acceptance test).

        Parameters
        ----------
        ctrl : Controller

        Returns
        -------
        float
        """
        margins, cost = self.margins_and_cost(ctrl)
        viol = np.maximum(0.0, self.margin_db - margins)
        return math.log10(max(cost, 1e-300)) + 10.0 * np.sum(viol) + np.sum(viol**2)

    def stable(self, ctrl: Controller, p_rhp: int, p_origin: int, min_damping: float = 0.0) -> bool:
        """Nominal closed-loop stability; for rational plants every pole also has damping
        ``-Re(p)/|p| >= min_damping``.

        Parameters
        ----------
        ctrl : Controller
        p_rhp, p_origin : int
            Open right half-plane poles and poles at the origin of a callable plant.
        min_damping : float
            Damping floor of the closed-loop poles (rational plants).

        Returns
        -------
        bool
        """
        try:
            rep = closed_loop_stability(self.plant, ctrl, plant_unstable_poles=p_rhp,
                                        plant_origin_poles=p_origin)
        except ValueError:
            return False
        if not rep.family_stable:
            return False
        if rep.method == "poles" and min_damping > 0 and rep.poles.size:
            p = rep.poles[:, 0]
            return bool(np.all(-p.real >= min_damping * np.abs(p)))
        return True
