"""The loop shaper's merit function, vectorised over candidate controllers.

:func:`~trilayer.runtime.qft.loopshape.shape_loop` refines the free parameters of a controller
structure (log gain, log corner frequencies, zeta logits; see
:meth:`~trilayer.runtime.qft.elements.Element.to_params`). This module evaluates many such
parameter vectors at once, without building element objects:

* :class:`ParametricController` maps a batch ``X`` of parameter vectors ``(batch, n)`` to the
  controller values ``G(j omega)`` ``(batch, n_omega)`` (element by element, in Bode form), and
  holds the search box: every free corner frequency within ``[omega_min / 100, omega_max * 100]``
  of the design frequencies, every free damping ratio within ``[zeta_min, 1 - ZETA_MIN]``
  (``zeta_min`` from :func:`damping_floor`: the plant's lightest modal damping, at least
  :data:`ZETA_MIN`);
* :class:`LoopMerit` is the merit ``log10(cost) + 10 sum(v) + sum(v**2)`` (``v`` the bound
  shortfalls in dB below the safety margin) of each candidate, plus a stability barrier that
  works for every plant kind: the Nyquist count ``Z = N + P`` of the nominal loop on a fixed
  dense grid (:mod:`~trilayer.runtime.qft.barrier_grid`; vectorised over the batch). Candidates
  whose count is unresolved on that grid (a phase step of ``1 + L0`` above ``1.5`` rad) are
  decided by an exact callback (closed-loop eigenvalues or the adaptive Nyquist test).

Its gradient (:meth:`LoopMerit.value_and_gradient`) is a forward difference in the log
parameters, evaluated as one batch of ``n + 1`` candidates.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
import numpy as np
import scipy.optimize

from .controller import Controller
from .elements import ComplexPole, ComplexZero, Differentiator, Element, Gain, Integrator, Notch, SecondOrder

__all__ = ["ParametricController", "LoopMerit", "ZETA_MIN", "FREQUENCY_SPAN", "winding_count", "sqp_refine",
           "damping_floor"]

#: Smallest damping ratio of a free complex element during refinement (and 1 - it the largest).
ZETA_MIN = 0.005
#: Plant poles with less damping than this are "lightly damped" (:func:`damping_floor`).
LIGHT_DAMPING = 0.3
#: Free corner frequencies stay within [omega_min / FREQUENCY_SPAN, omega_max * FREQUENCY_SPAN].
FREQUENCY_SPAN = 100.0
#: Free log gains stay within this (natural log) of their start.
GAIN_SPAN = 25.0
#: Merit added to a candidate whose nominal closed loop is unstable.
UNSTABLE_PENALTY = 1e3


def _kinds(element: Element, n: int) -> np.ndarray:
    """Per parameter: 0 log gain, 1 log frequency, 2 zeta logit."""
    if n == 0:
        return np.zeros(0, int)
    if isinstance(element, Gain):
        return np.array([0])
    if isinstance(element, (ComplexZero, ComplexPole)):
        return np.array([1, 2])
    if isinstance(element, SecondOrder):
        return np.array([1, 2, 1, 2])
    if isinstance(element, Notch):
        return np.array([1, 2, 2])
    return np.ones(n, int)


class ParametricController:
    """A controller structure with some elements free: batched values from parameter vectors.

    Parameters
    ----------
    controller : Controller
        Structure and starting point.
    fixed : sequence of int
        Indices of elements kept as they are.
    omega_band : (float, float)
        Lowest and highest design frequency (rad/s): the search box of the corner frequencies.
    zeta_min : float
        Smallest damping ratio of a free complex element (default :data:`ZETA_MIN`; see
        :func:`damping_floor`), in ``[ZETA_MIN, 0.5]``.
    """

    def __init__(self, controller: Controller, fixed: Sequence[int], omega_band: tuple[float, float],
                 zeta_min: float = ZETA_MIN):
        if not ZETA_MIN <= zeta_min <= 0.5:
            raise ValueError(f"zeta_min must lie in [{ZETA_MIN}, 0.5], got {zeta_min!r}")
        self.controller = controller
        fixed_set = set(int(i) for i in fixed)
        self.free = [i for i, e in enumerate(controller.elements) if i not in fixed_set and e.to_params().size]
        self.sizes = [controller.elements[i].to_params().size for i in self.free]
        self.x0 = np.concatenate([controller.elements[i].to_params() for i in self.free] + [np.zeros(0)])
        kinds = np.concatenate([_kinds(controller.elements[i], n) for i, n in zip(self.free, self.sizes)]
                               + [np.zeros(0, int)])
        lo_w, hi_w = math.log(omega_band[0] / FREQUENCY_SPAN), math.log(omega_band[1] * FREQUENCY_SPAN)
        q_lo, q_hi = math.log(zeta_min / (1.0 - zeta_min)), -math.log(ZETA_MIN / (1.0 - ZETA_MIN))
        # the gain within GAIN_SPAN (natural log) of its start: the gain scan has already put it
        # near the bounds, and an unbounded gain lets a quasi-Newton step run to 0 or infinity
        self.kinds = kinds
        #: the damping box in logit coordinates (before any widening to the start)
        self.zeta_box = (q_lo, q_hi)
        self.lower = np.select([kinds == 1, kinds == 2], [lo_w, q_lo], self.x0 - GAIN_SPAN)
        self.upper = np.select([kinds == 1, kinds == 2], [hi_w, q_hi], self.x0 + GAIN_SPAN)
        # a start outside the box widens the box to include it (the seed is a legal design)
        self.lower = np.minimum(self.lower, self.x0)
        self.upper = np.maximum(self.upper, self.x0)
        self._s: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of free parameters."""
        return int(self.x0.size)

    def prepare(self, omega: np.ndarray) -> None:
        """Fix the evaluation frequencies (the fixed elements are evaluated once here).

        Parameters
        ----------
        omega : numpy.ndarray
            Frequencies (rad/s), 1-D.
        """
        self._s = 1j * np.asarray(omega, float)
        free = set(self.free)
        const = np.ones(self._s.shape, complex)
        for i, e in enumerate(self.controller.elements):
            if i not in free:
                const = const * e.response(self._s)
        self._const = const

    def response(self, x: np.ndarray) -> np.ndarray:
        """``G(j omega)`` of each parameter vector on the prepared frequencies.

        Parameters
        ----------
        x : numpy.ndarray
            Parameter vectors, ``(batch, n)``.

        Returns
        -------
        numpy.ndarray
            ``(batch, n_omega)`` complex.
        """
        if self._s is None:
            raise ValueError("ParametricController.prepare(omega) must be called first")
        out = np.broadcast_to(self._const, (x.shape[0],) + self._s.shape).copy()
        pos = 0
        for i, n in zip(self.free, self.sizes):
            out *= self.controller.elements[i].params_response(x[:, pos: pos + n], self._s)
            pos += n
        return out

    def build(self, x: np.ndarray) -> Controller:
        """The controller of one parameter vector (clipped into the search box).

        Parameters
        ----------
        x : numpy.ndarray
            ``(n,)``.

        Returns
        -------
        Controller
        """
        x = np.clip(x, self.lower, self.upper)
        els = list(self.controller.elements)
        pos = 0
        for i, n in zip(self.free, self.sizes):
            els[i] = self.controller.elements[i].from_params(x[pos: pos + n])
            pos += n
        return Controller(tuple(els))


def damping_floor(plant_poles: np.ndarray | None) -> float:
    """Smallest damping ratio the refinement gives a free complex controller element: the
    lightest damping among the nominal plant's lightly damped poles (``zeta < LIGHT_DAMPING``),
    at least :data:`ZETA_MIN`; :data:`ZETA_MIN` without such poles (or without poles: a
    frequency-response plant).

    A controller resonance or anti-resonance narrower than the plant's own modes is a feature
    the design frequencies do not resolve: the bounds hold at the samples only, and a complex
    zero pair at damping 0.005 sitting on a mode that moves with the uncertain parameters
    passes every sampled bound while members between the samples go unstable (found on the
    actuator, where the optimiser's path, and so whether it ends there, depended on the BLAS
    thread count). Matching the plant's damping keeps the controller's sharpest feature as
    wide as the modes it shapes.

    Parameters
    ----------
    plant_poles : numpy.ndarray or None
        Poles of the nominal plant.

    Returns
    -------
    float
        In ``[ZETA_MIN, LIGHT_DAMPING)``.

    Examples
    --------
    >>> import numpy as np
    >>> wn, z = 89.0, 0.03
    >>> p = wn * (-z + 1j * np.sqrt(1 - z * z))
    >>> round(damping_floor(np.array([p, np.conj(p), -1.0])), 6)
    0.03
    """
    if plant_poles is None:
        return ZETA_MIN
    p = np.asarray(plant_poles, complex).ravel()
    p = p[(np.abs(p) > 0) & (np.abs(p.imag) > 0)]
    zeta = -p.real / np.abs(p) if p.size else np.zeros(0)
    light = zeta[(zeta > 0) & (zeta < LIGHT_DAMPING)]
    return float(max(ZETA_MIN, light.min())) if light.size else ZETA_MIN


def winding_count(f: np.ndarray, origin_poles: int) -> tuple[np.ndarray, np.ndarray]:
    """Clockwise encirclements of the origin by ``f = 1 + L`` on ``[0+, inf)`` (mirrored), per row.

    Parameters
    ----------
    f : numpy.ndarray
        ``1 + L(j omega)`` on an increasing grid, ``(batch, n_omega)``, from well below the
        lowest to well above the highest corner frequency.
    origin_poles : int
        Poles of ``L`` at ``s = 0`` (the indentation adds ``-origin_poles * pi``).

    Returns
    -------
    n_cw : numpy.ndarray of int
        ``(batch,)``.
    resolved : numpy.ndarray of bool
        ``(batch,)``: every phase step below 1.5 rad and ``f`` away from 0.
    """
    step = np.angle(f[:, 1:] / f[:, :-1])
    total = 2.0 * step.sum(axis=1) - max(origin_poles, 0) * math.pi
    n_cw = np.rint(-total / (2.0 * math.pi)).astype(int)
    resolved = (np.abs(step).max(axis=1) < 1.5) & (np.abs(f).min(axis=1) > 1e-9)
    return n_cw, resolved


class LoopMerit:
    """Merit and stability barrier of a batch of candidates on one problem.

    Parameters
    ----------
    param : ParametricController
        The structure being refined.
    margins, smooth_margins : callable
        ``margins(loop) -> (batch, n_f)`` bound margins (dB) of nominal loop values ``(batch, n_f)``:
        the conservative ones (the merit) and continuous ones (the SQP constraints).
    p0 : numpy.ndarray
        Nominal plant at the design frequencies ``(n_f,)``.
    omega : numpy.ndarray
        Design frequencies ``(n_f,)``.
    cost_omega, cost_from : numpy.ndarray, float
        The grid and lower end of the cost of feedback.
    nyquist_omega, p0_nyquist : numpy.ndarray
        The barrier's dense grid and the nominal plant on it.
    open_loop_rhp, origin_poles : int
        Open right half-plane poles and poles at the origin of ``P0 G`` (a structure keeps them).
    margin_db : float
        Safety margin inside every bound (dB).
    exact_unstable : callable
        ``exact_unstable(x) -> float``: 0 for a stable candidate, > 0 graded instability (used
        where the dense Nyquist count is unresolved, and to grade unstable candidates).
    """

    def __init__(self, param: ParametricController, margins: Callable[[np.ndarray], np.ndarray],
                 smooth_margins: Callable[[np.ndarray], np.ndarray], p0: np.ndarray, omega: np.ndarray, cost_omega: np.ndarray, cost_from: float,
                 nyquist_omega: np.ndarray, p0_nyquist: np.ndarray, open_loop_rhp: int, origin_poles: int,
                 margin_db: float, exact_unstable: Callable[[np.ndarray], float]):
        self.param = param
        self.margins = margins
        self.smooth_margins = smooth_margins
        self.p0 = p0
        self.n_f, self.n_c = omega.size, cost_omega.size
        self.cost_omega, self.cost_from = cost_omega, cost_from
        self.dw = np.diff(cost_omega)
        self.w_nyq, self.p0_nyq = nyquist_omega, p0_nyquist
        self.rhp, self.origin = open_loop_rhp, origin_poles
        self.margin_db = margin_db
        self.exact_unstable = exact_unstable
        param.prepare(np.concatenate([omega, cost_omega, nyquist_omega]))
        self.calls = 0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Merit of each candidate.

        Parameters
        ----------
        x : numpy.ndarray
            ``(batch, n)`` parameter vectors (or one ``(n,)``).

        Returns
        -------
        numpy.ndarray
            ``(batch,)`` (a float for one vector).
        """
        one = x.ndim == 1
        x = np.atleast_2d(x)
        self.calls += x.shape[0]
        box = (np.sum(np.maximum(0.0, x - self.param.upper) + np.maximum(0.0, self.param.lower - x), axis=1))
        xc = np.clip(x, self.param.lower, self.param.upper)
        g = self.param.response(xc)
        n_f, n_c = self.n_f, self.n_c
        with np.errstate(over="ignore", invalid="ignore"):
            m = self.margins(self.p0 * g[:, :n_f])
            g2 = np.abs(g[:, n_f: n_f + n_c]) ** 2
            cost = np.sqrt(np.sum(0.5 * (g2[:, 1:] + g2[:, :-1]) * self.dw, axis=1) / self.cost_from)
        viol = np.maximum(0.0, self.margin_db - m)
        val = np.log10(np.clip(cost, 1e-300, 1e300)) + 10.0 * viol.sum(axis=1) + (viol**2).sum(axis=1)
        val = val + 100.0 * box
        f = 1.0 + self.p0_nyq * g[:, n_f + n_c:]
        n_cw, resolved = winding_count(f, self.origin)
        grade = np.where(n_cw + self.rhp != 0, 1.0, 0.0)
        for b in np.flatnonzero(~resolved | (grade > 0)):
            grade[b] = self.exact_unstable(xc[b])
        val = np.where(grade > 0, val + UNSTABLE_PENALTY + 10.0 * np.minimum(grade, 100.0), val)
        val = np.where(np.isfinite(val), val, 1e300)
        return float(val[0]) if one else val

    def parts(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The smooth pieces of the merit, for the SQP: log10 cost, continuous margins, and
        ``log10 min |1 + L0|`` on the barrier grid (distance of the Nyquist plot to -1).

        Parameters
        ----------
        x : numpy.ndarray
            ``(batch, n)``.

        Returns
        -------
        log_cost : numpy.ndarray
            ``(batch,)``.
        margins : numpy.ndarray
            ``(batch, n_f)`` dB.
        distance : numpy.ndarray
            ``(batch,)``.
        """
        self.calls += x.shape[0]
        g = self.param.response(np.clip(x, self.param.lower, self.param.upper))
        n_f, n_c = self.n_f, self.n_c
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            m = self.smooth_margins(self.p0 * g[:, :n_f])
            g2 = np.abs(g[:, n_f: n_f + n_c]) ** 2
            cost = np.sqrt(np.sum(0.5 * (g2[:, 1:] + g2[:, :-1]) * self.dw, axis=1) / self.cost_from)
            f = 1.0 + self.p0_nyq * g[:, n_f + n_c:]
            dist = np.log10(np.abs(f).min(axis=1))
        n_cw, resolved = winding_count(f, self.origin)
        # an unstable (or unresolved) candidate is far outside the distance constraint: the
        # SQP's line search steps back across the jump
        dist = np.where((n_cw + self.rhp == 0) & resolved, dist, -30.0)
        return (np.nan_to_num(np.log10(np.clip(cost, 1e-300, 1e300)), nan=300.0),
                np.nan_to_num(m, nan=-120.0), np.nan_to_num(dist, nan=-300.0))

    def smooth(self, x: np.ndarray, tau: float = 0.1) -> np.ndarray:
        """A smooth version of the merit for quasi-Newton steps: continuous margins and a
        softplus penalty ``10 tau log(1 + exp(v / tau)) + max(v, 0)**2`` (``tau`` dB), the
        barrier as a jump of ``UNSTABLE_PENALTY``.

        Parameters
        ----------
        x : numpy.ndarray
            ``(batch, n)``.
        tau : float
            Smoothing width (dB).

        Returns
        -------
        numpy.ndarray
            ``(batch,)``.
        """
        c, m, d = self.parts(x)
        v = self.margin_db - m
        pen = 10.0 * tau * np.logaddexp(0.0, v / tau) + np.maximum(v, 0.0) ** 2
        return c + pen.sum(axis=1) + np.where(d <= -29.0, UNSTABLE_PENALTY, 0.0)

    def smooth_value_and_gradient(self, x: np.ndarray, step: float = 1e-6) -> tuple[float, np.ndarray]:
        """:meth:`smooth` and its forward-difference gradient (one batch of ``n + 1``).

        Parameters
        ----------
        x : numpy.ndarray
            ``(n,)``.
        step : float
            Difference step.

        Returns
        -------
        value : float
        gradient : numpy.ndarray
        """
        v = self.smooth(np.vstack([x, x[None, :] + step * np.eye(x.size)]))
        return float(v[0]), (v[1:] - v[0]) / step

    def value_and_gradient(self, x: np.ndarray, step: float = 1e-6) -> tuple[float, np.ndarray]:
        """Merit and its forward-difference gradient, one batch of ``n + 1`` candidates.

        Parameters
        ----------
        x : numpy.ndarray
            ``(n,)``.
        step : float
            Difference step in the log parameters.

        Returns
        -------
        value : float
        gradient : numpy.ndarray
            ``(n,)``.
        """
        pts = np.vstack([x, x[None, :] + step * np.eye(x.size)])
        v = self(pts)
        return float(v[0]), (v[1:] - v[0]) / step


def origin_poles_of(controller: Controller) -> int:
    """Net poles of the controller at ``s = 0`` (integrators minus differentiators).

    Parameters
    ----------
    controller : Controller

    Returns
    -------
    int
    """
    k = sum(e.count for e in controller.elements if isinstance(e, Integrator))
    return k - sum(e.count for e in controller.elements if isinstance(e, Differentiator))


def rhp_poles_of(controller: Controller) -> int:
    """Open right half-plane poles of the controller.

    Parameters
    ----------
    controller : Controller

    Returns
    -------
    int
    """
    return int(np.sum(controller.poles.real > 0))



class _OutOfCalls(Exception):
    """Raised inside SLSQP's callbacks when :func:`sqp_refine` has spent its evaluations."""


def sqp_refine(merit: LoopMerit, x0: np.ndarray, maxiter: int, step: float = 1e-6,
               active_db: float = math.inf, trust: float = math.inf,
               max_calls: int | None = None) -> np.ndarray:
    """Minimise the log cost of feedback subject to every (continuous) bound margin >= the
    safety margin and the Nyquist plot's distance to -1 above half its start value (at most
    0.1): SLSQP inside the search box, each iterate's value and Jacobians from one batch of
    ``n + 1`` candidates (forward differences in the log parameters).

    Parameters
    ----------
    merit : LoopMerit
    x0 : numpy.ndarray
        Start, ``(n,)``.
    maxiter : int
        SLSQP iterations.
    step : float
        Difference step.
    active_db : float
        Only bounds whose margin at ``x0`` is below ``margin_db + active_db`` are constraints.
    trust : float
        Half-width of the box around ``x0`` (log parameters) the step stays in.
    max_calls : int, optional
        Most merit evaluations (candidates, ``merit.calls``) the SQP may spend. SLSQP's line
        searches cost ``n + 1`` candidates per trial point, so ``maxiter`` alone does not bound
        them: from a start far outside its bounds one SQP once spent a whole refinement budget
        on a worse point, leaving nothing to the Nelder-Mead polish that would have succeeded.
        When the budget runs out the last completed iterate is returned.

    Returns
    -------
    numpy.ndarray
        The end point (the caller compares its merit with the start's).
    """
    n = x0.size
    eye = step * np.eye(n)
    memo: dict[bytes, tuple[np.ndarray, ...]] = {}
    last_call = math.inf if max_calls is None else merit.calls + max_calls
    iterates = [np.asarray(x0, float)]
    if max_calls is not None and max_calls < 2 * (n + 1):  # not even one step
        return iterates[0]

    def at(x: np.ndarray) -> tuple[np.ndarray, ...]:
        key = np.asarray(x, float).tobytes()
        if key not in memo:
            if merit.calls + n + 1 > last_call:
                raise _OutOfCalls
            memo.clear()
            c, m, d = merit.parts(np.vstack([x, x[None, :] + eye]))
            memo[key] = (c, m, d)
        return memo[key]

    _, m0, d0 = at(x0)
    floor = min(float(d0[0]) + math.log10(0.5), -1.0)
    # the QP carries only the bounds within active_db of the safety margin at the start (the
    # others are far inside their allowed region; the caller's merit still sees every bound)
    rows = np.flatnonzero(m0[0] < merit.margin_db + active_db)

    def con(x: np.ndarray) -> np.ndarray:
        _, m, d = at(x)
        return np.concatenate([m[0, rows] - merit.margin_db, [d[0] - floor]])

    def con_jac(x: np.ndarray) -> np.ndarray:
        _, m, d = at(x)
        return np.vstack([((m[1:, rows] - m[0, rows]) / step).T, ((d[1:] - d[0]) / step)[None, :]])

    # a trust box around the start (SLSQP from an infeasible start otherwise takes steps that
    # leave every bound behind)
    lo_b = np.maximum(merit.param.lower, x0 - trust)
    hi_b = np.minimum(merit.param.upper, x0 + trust)
    box = list(zip(lo_b, hi_b))
    try:
        res = scipy.optimize.minimize(lambda x: float(at(x)[0][0]), x0, method="SLSQP",
                                      jac=lambda x: (at(x)[0][1:] - at(x)[0][0]) / step, bounds=box,
                                      constraints=[{"type": "ineq", "fun": con, "jac": con_jac}],
                                      callback=lambda xk: iterates.append(np.array(xk, float)),
                                      options={"maxiter": int(maxiter), "ftol": 1e-7})
        x = np.asarray(res.x, float)
    except _OutOfCalls:
        x = iterates[-1]
    x = np.clip(x, merit.param.lower, merit.param.upper)
    return x if np.all(np.isfinite(x)) else x0
