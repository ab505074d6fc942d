"""Closed-loop (internal) stability of a plant family, or of a nominal plant, with a controller.

One routine, :func:`closed_loop_stability` (plant first, then controller):

* a rational plant family (anything :func:`~trilayer.runtime.qft.families.as_state_space_family`
  accepts, including one python-control system) uses the eigenvalues of every member's
  closed-loop state matrix (``G`` realised as in :func:`closed_loop_family`), so a cancelled
  unstable mode counts as unstable; with a prefilter its own poles are added (the loop is block
  triangular);
* a callable ``plant(omega) -> P0(j omega)`` (e.g. an irrational nominal plant) uses the Nyquist
  criterion on an adaptive grid;
* a frequency-response-only family, a callable ``plant(omega) -> (m, n)`` with the open-loop
  right half-plane and origin pole counts given (one for all or one per member), or a
  :class:`~trilayer.runtime.qft.delay.DelayFamily` whose counts come from the eigenvalues of its
  rational part (a hidden unstable mode is counted, so it makes the member unstable), uses the
  Nyquist criterion for every member on one shared adaptive grid (vectorised over members). The
  count needs ``|L| < 0.5`` at the top of the grid (a loop that does not roll off raises).

A pole ``p`` counts as stable when ``Re(p) < -tol * max(1, |p|)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import control
import numpy as np

from .controller import Controller
from .delay import DelayFamily
from .families import ClosedLoopFamily, as_state_space_family, closed_loop_family
from .realisation import state_space_arrays, well_scaled_realisation
from .validation import check_real, check_siso, lti_frequency_response, nominal_response, short_repr, zeros_poles_gain

__all__ = ["StabilityCheck", "closed_loop_stability"]

#: times the default Nyquist grid's top is raised x1e3 when the loop has not rolled off there
ROLL_OFF_WIDENINGS = 6

_CHUNK = 64  # members per Nyquist block

#: A lightly damped mode narrower than the Nyquist grid's spacing shows only as samples on its
#: skirts, where ``1 + L`` barely turns, and a peak between them that encircles -1 goes uncounted.
#: So the grid is also refined in an interval where the loop changes by more than this fraction,
#: ``|L[k+1] - L[k]| > LOOP_STEP max(|L[k]|, |L[k+1]|)`` (a phase step above about 29 degrees at
#: equal gain, or a gain ratio above 2), ...
LOOP_STEP = 0.5
#: ... while ``|L| > LOOP_FLOOR`` at either end (a mode whose skirts stay below it at the grid
#: spacing can still be missed), ...
LOOP_FLOOR = 1e-2
#: ... and faster, per unit of log frequency, than this many times in the slower of its two
#: neighbours: a local feature. A delay's phase rotation or a roll-off changes at a rate that varies
#: slowly from interval to interval and adds no points.
LOOP_JUMP = 3.0
#: The refinement of :data:`LOOP_STEP` stops when the grid has this many times its starting points
#: (the refinement where ``1 + L`` turns goes on as before).
LOOP_GROWTH = 8


@dataclass(frozen=True)
class StabilityCheck:
    """Closed-loop (internal) stability of every member (a nominal plant is a family of one).

    Attributes
    ----------
    poles : numpy.ndarray
        Closed-loop poles (plant, controller and prefilter states), ``(N, m)``; ``(0, 1)`` for
        the Nyquist method.
    max_real_part : numpy.ndarray
        Largest real part per member, ``(m,)`` (NaN for the Nyquist method).
    stable : numpy.ndarray
        Per member, ``(m,)``: every pole has ``Re(p) < -tol * max(1, |p|)`` (Nyquist: ``Z = 0``).
    unstable : numpy.ndarray
        Closed-loop poles in the closed right half-plane per member, ``(m,)`` (Nyquist:
        ``Z = N + P``).
    encirclements : numpy.ndarray
        Clockwise encirclements of -1 per member, ``(m,)`` (0 for the pole method).
    method : str
        ``"poles"`` or ``"nyquist"``.
    tol : float
        The relative margin used.
    """

    poles: np.ndarray
    max_real_part: np.ndarray
    stable: np.ndarray
    unstable: np.ndarray
    encirclements: np.ndarray
    method: str
    tol: float

    @property
    def worst_member(self) -> int:
        """Member with the largest real part (the first unstable one for Nyquist)."""
        if self.method == "nyquist":
            return int(np.argmax(self.unstable))
        return int(np.argmax(self.max_real_part))

    @property
    def family_stable(self) -> bool:
        """True when every member is stable."""
        return bool(np.all(self.stable))

    @property
    def not_applicable(self) -> str | None:
        """None when every member is stable; else why downstream verdicts (frequency specs,
        time responses, a prefilter) do not apply, naming the unstable members."""
        if self.family_stable:
            return None
        bad = np.flatnonzero(~np.asarray(self.stable))
        more = f" and {bad.size - 10} more" if bad.size > 10 else ""
        return (f"not applicable: the closed loop is unstable for {bad.size} of {self.stable.size} members "
                f"({bad[:10].tolist()}{more}; {self.method})")


def closed_loop_stability(plant: Any, controller: Any = None, prefilter: Any = None, *, tol: float = 1e-9,
                          plant_unstable_poles: int = 0, plant_origin_poles: int = 0,
                          omega_range: tuple[float, float] | None = None) -> StabilityCheck:
    """Closed-loop stability of every member of a plant family (or of a nominal plant).

    Parameters
    ----------
    plant : plant family, control.LTI, ClosedLoopFamily, DelayFamily or callable
        A family accepted by :func:`~trilayer.runtime.qft.families.as_state_space_family` (one
        python-control system is a family of one), an assembled :class:`ClosedLoopFamily`, a
        :class:`~trilayer.runtime.qft.delay.DelayFamily` (Nyquist per member), or a callable
        ``plant(omega)`` returning ``P0(j omega)`` of shape ``(n,)`` (one plant) or ``(m, n)``
        (a family; Nyquist per member).
    controller : control.LTI or Controller
        Feedback controller ``G``; required unless ``plant`` is a ``ClosedLoopFamily``.
    prefilter : control.LTI or Controller, optional
        Prefilter ``F``: its own poles are added (pole method only).
    tol : float
        Relative margin: a pole ``p`` is stable when ``Re(p) < -tol * max(1, |p|)``.
    plant_unstable_poles : int or array_like of int
        Callable plants only: number of open right half-plane poles of ``P0`` (one per member
        allowed for a callable family).
    plant_origin_poles : int or array_like of int
        Callable plants only: number of poles of ``P0`` at ``s = 0`` (likewise). Other poles on
        the imaginary axis are not supported.
    omega_range : (float, float), optional
        Callable plants only: band over which the loop is traced (default: six decades beyond the
        controller's corner frequencies on each side).

    Returns
    -------
    StabilityCheck

    Examples
    --------
    >>> import control
    >>> from trilayer.runtime import qft
    >>> G = qft.Controller((qft.Gain(2.0), qft.Integrator()))
    >>> qft.closed_loop_stability(control.tf([1.0], [1.0, 1.0]), G).family_stable
    True
    """
    tol = check_real("tol", tol)
    if tol < 0:
        raise ValueError(f"tol: expected a finite value >= 0, got {tol!r}")
    if isinstance(plant, DelayFamily):
        return _delay_family_stability(plant, controller, tol, omega_range)
    if callable(plant) and not isinstance(plant, (control.LTI, ClosedLoopFamily)) \
            and not callable(getattr(plant, "to_statespace_arrays", None)):
        if controller is None:
            raise ValueError("controller: required for a callable plant")
        check_siso(controller, "controller")
        probe = np.asarray(plant(np.array([1.0, 2.0])))
        if probe.ndim == 2:  # a family: plant(omega) -> (m, n)
            m = probe.shape[0]
            p_rhp = _per_member("plant_unstable_poles", plant_unstable_poles, m)
            p_origin = _per_member("plant_origin_poles", plant_origin_poles, m)
            z, n_cw, marginal = _nyquist_family(controller, plant, p_rhp, p_origin, _corners(controller),
                                                omega_range)
            return _nyquist_check(z, n_cw, marginal, tol)
        if not isinstance(controller, Controller) and not isinstance(controller, control.LTI):
            raise TypeError(f"controller must be a Controller or an LTI system for a callable plant, "
                            f"got {controller!r}")
        z, n_cw = _nyquist(controller, plant, plant_unstable_poles, plant_origin_poles, omega_range)
        return _nyquist_check(np.array([z]), np.array([n_cw]), np.zeros(1, bool), tol)
    if isinstance(plant, ClosedLoopFamily):
        loops = plant
    else:
        if controller is None:
            raise ValueError("controller: required when plant is a plant family, not a ClosedLoopFamily")
        if isinstance(plant, control.LTI):
            if plant.ninputs != 1 or plant.noutputs != 1:
                raise ValueError(f"plant must be SISO, got {plant.noutputs}x{plant.ninputs}")
            plant = state_space_arrays(plant, "plant")
        elif not isinstance(plant, (tuple, list)) and not callable(getattr(plant, "to_statespace_arrays", None)) \
                and not hasattr(plant, "a"):
            raise TypeError(f"plant: expected a plant family, a python-control system or a callable, "
                            f"got {type(plant).__name__}")
        # the loop is assembled from G's zpk data, plant states first (parallel form, else the
        # equilibrated cascade: see closed_loop_family): a Bode-gain realisation has entries up
        # to 1e20 for a phase-stabilising actuator controller, and its eigenvalues put slow
        # poles in the right half-plane
        loops = closed_loop_family(as_state_space_family(plant), controller)
    poles = loops.poles()
    if prefilter is not None and not isinstance(plant, ClosedLoopFamily):
        # the prefilter states exactly as closed_loop_family realises them (none for F = 0)
        own = np.linalg.eigvals(well_scaled_realisation(prefilter, "prefilter")[0])
        poles = np.concatenate([poles, np.broadcast_to(own[:, None], (own.size, loops.n_members))])
    if poles.shape[0] == 0:
        max_re = np.full(loops.n_members, -np.inf)
        bad = np.zeros(loops.n_members, int)
    else:
        max_re = poles.real.max(axis=0)
        bad = np.sum(poles.real >= -tol * np.maximum(1.0, np.abs(poles)), axis=0)
    return StabilityCheck(poles, max_re, bad == 0, bad, np.zeros(loops.n_members, int), "poles", tol)


def _nyquist_check(z: np.ndarray, n_cw: np.ndarray, marginal: np.ndarray, tol: float) -> StabilityCheck:
    m = z.size
    unstable = np.where(marginal, np.maximum(z, 1), z).astype(int)
    return StabilityCheck(np.zeros((0, m), complex), np.full(m, np.nan), unstable == 0, unstable,
                          n_cw.astype(int), "nyquist", tol)


def _per_member(name: str, value: Any, m: int) -> np.ndarray:
    v = np.asarray(value)
    if not np.issubdtype(v.dtype, np.integer) or v.ndim > 1 or (v.ndim == 1 and v.size != m) or np.any(v < 0):
        raise ValueError(f"{name} must be an integer >= 0 or one per member ({m},), got {short_repr(value)}")
    return np.broadcast_to(v, (m,)).astype(int)


def _delay_family_stability(plant: DelayFamily, controller: Any, tol: float,
                            omega_range: tuple[float, float] | None) -> StabilityCheck:
    """Nyquist count of every member of a delay family; open-loop poles from ``R``'s eigenvalues."""
    if controller is None:
        raise ValueError("controller: required for a DelayFamily")
    check_siso(controller, "controller")
    poles = plant.open_loop_poles()  # (n, m)
    counts = np.array([_origin_and_rhp(poles[:, i]) for i in range(plant.n_members)]).reshape(-1, 2)
    corners = np.abs(poles[np.abs(poles) > 0])
    tau = plant.delay[plant.delay > 0]
    corners = np.concatenate([corners, _corners(controller), 1.0 / tau])
    out = [[], [], []]
    for start in range(0, plant.n_members, _CHUNK):  # members in chunks: memory (chunk, n_grid)
        idx = np.arange(start, min(start + _CHUNK, plant.n_members))
        sub = plant.subset(idx)
        res = _nyquist_family(controller, sub.response, counts[idx, 1], counts[idx, 0], corners, omega_range)
        for k in range(3):
            out[k].append(res[k])
    return _nyquist_check(*(np.concatenate(x) for x in out), tol)


def _corners(controller: Any) -> np.ndarray:
    z, p, _ = zeros_poles_gain(controller, "controller")
    c = np.abs(np.concatenate([z, p]))
    return c[c > 0]


def _origin_and_rhp(roots: np.ndarray) -> tuple[int, int]:
    """(poles at s = 0, poles with Re > 0) of one set of roots; other imaginary-axis roots raise."""
    scale = max(1.0, float(np.max(np.abs(roots), initial=0.0)))
    at_zero = np.abs(roots) <= 1e-10 * scale
    on_axis = (np.abs(roots.real) <= 1e-12 * scale) & ~at_zero
    if np.any(on_axis):
        raise ValueError(f"a pole on the imaginary axis at {roots[on_axis][0]:.6g} (other than s = 0) is not "
                         "supported by the Nyquist test")
    return int(np.sum(at_zero)), int(np.sum((roots.real > 0) & ~at_zero))


def fast_loop_intervals(omega: np.ndarray, loop: np.ndarray) -> np.ndarray:
    """The intervals of a frequency grid in which the loop changes fast, and faster than around them.

    See :data:`LOOP_STEP`, :data:`LOOP_FLOOR` and :data:`LOOP_JUMP`.

    Parameters
    ----------
    omega : numpy.ndarray
        Increasing frequencies ``(n,)`` (rad/s, > 0).
    loop : numpy.ndarray
        ``L(j omega)``, ``(..., n)``.

    Returns
    -------
    numpy.ndarray of bool
        ``(..., n - 1)``.
    """
    gain = np.abs(loop)
    m = np.maximum(gain[..., 1:], gain[..., :-1])
    # the chord, not |log(L[k+1] / L[k])|: the same test to first order, a tenth of the cost
    chord = np.abs(np.diff(loop, axis=-1))
    span = np.log(omega[1:] / omega[:-1])
    # (an interval between two equal or adjacent floats cannot be halved: rate 0)
    rate = np.divide(chord, span, out=np.zeros(chord.shape), where=span > 0)
    edge = np.full(rate.shape[:-1] + (1,), np.inf)
    slower = np.minimum(np.concatenate([edge, rate[..., :-1]], axis=-1), np.concatenate([rate[..., 1:], edge], axis=-1))
    return (chord > LOOP_STEP * m) & (m > LOOP_FLOOR) & (rate > LOOP_JUMP * slower)


def log_midpoints(omega: np.ndarray, flagged: np.ndarray) -> np.ndarray:
    """The log-midpoints ``sqrt(omega[k] omega[k+1])`` of the flagged intervals of a grid, leaving
    out those that round onto an end (an interval between adjacent floats cannot be halved).

    Parameters
    ----------
    omega : numpy.ndarray
        Increasing frequencies ``(n,)``.
    flagged : numpy.ndarray of bool
        ``(n - 1,)``.

    Returns
    -------
    numpy.ndarray
        Increasing new points, strictly inside their intervals.
    """
    lo, hi = omega[:-1][flagged], omega[1:][flagged]
    mid = np.sqrt(lo * hi)
    return mid[(mid > lo) & (mid < hi)]


def _nyquist(
    controller: Any,
    plant: Callable[[np.ndarray], np.ndarray],
    p_rhp: int,
    p_origin: int,
    omega_range: tuple[float, float] | None,
) -> tuple[int, int]:
    """Closed-loop right half-plane poles ``Z = N + P`` and clockwise encirclements ``N`` of one
    callable nominal plant (a family of one, see :func:`_nyquist_family`)."""
    corners = _corners(controller)
    z, n_cw, marginal = _nyquist_family(controller, lambda w: nominal_response(plant, w)[None, :],
                                        np.array([p_rhp]), np.array([p_origin]), corners, omega_range,
                                        check_tail=False)
    if marginal[0]:
        raise ValueError("Nyquist plot passes through -1 (marginal stability) or could not be resolved in 16 "
                         "halvings of its grid (a mode sharper than the grid can follow)")
    return int(z[0]), int(n_cw[0])


def _check_origin_poles(w: np.ndarray, loop: np.ndarray, expected: np.ndarray) -> None:
    """Raise when a member's loop grows towards omega -> 0 faster than its declared poles at the
    origin say (|L| ~ omega^-n): the Nyquist count closes the contour around the declared ones
    only, so an undeclared integrator gives a wrong count, not an error."""
    mag = np.abs(loop[:, :2])
    with np.errstate(divide="ignore"):
        slope = -np.diff(np.log(mag), axis=1)[:, 0] / np.log(w[1] / w[0])
    bad = (mag[:, 0] > 10.0) & (np.rint(slope) > expected)
    if np.any(bad):
        m = int(np.flatnonzero(bad)[0])
        raise ValueError(f"plant_origin_poles: member {m}'s loop grows as omega^-{int(np.rint(slope[m]))} "
                         f"towards omega = 0 (|L(j {w[0]:.3g})| = {mag[m, 0]:.3g}), but "
                         f"{int(expected[m])} pole(s) at the origin are declared for plant and controller; "
                         "give the plant's poles at the origin in plant_origin_poles")


def _nyquist_family(
    controller: Any,
    plant: Callable[[np.ndarray], np.ndarray],
    p_rhp: np.ndarray,
    p_origin: np.ndarray,
    corners: np.ndarray,
    omega_range: tuple[float, float] | None,
    check_tail: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Z, N, marginal)`` per member of a family given by ``plant(omega) -> (m, n)``.

    One adaptive grid shared by the members: intervals are halved (in log omega, all at once, at
    most 16 times) until every member's phase step of ``1 + L`` is below 0.3 rad, so the unwrapped
    phase follows every curve (a delay's fast phase rotation is refined only where ``|L|`` is
    large enough for ``1 + L`` to turn), and, until the grid has grown :data:`LOOP_GROWTH`-fold,
    also where ``L`` changes much faster than around it (:func:`fast_loop_intervals`: a sharp
    mode seen on its skirts). ``marginal``: the curve passes within 1e-12 of -1 or could not be
    resolved (members counted unstable).
    """
    lo_c, hi_c = (corners.min(), corners.max()) if corners.size else (1.0, 1.0)
    w_lo, w_hi = omega_range if omega_range is not None else (lo_c * 1e-6, hi_c * 1e6)
    if not 0 < w_lo < w_hi:
        raise ValueError(f"omega_range must satisfy 0 < lo < hi, got {omega_range!r}")
    zc, pc, _ = zeros_poles_gain(controller, "controller")
    g_origin, g_rhp = _origin_and_rhp(pc)
    g_origin -= int(np.sum(np.abs(zc) <= 1e-10 * max(1.0, float(np.max(np.abs(zc), initial=0.0)))))

    def one_plus_loop(w: np.ndarray) -> np.ndarray:
        values = np.asarray(plant(w), dtype=complex)
        if values.ndim != 2 or values.shape[1] != w.size:
            raise ValueError(f"plant(omega) must return (n_members, {w.size}), got shape {values.shape}")
        if not np.all(np.isfinite(values)):
            raise ValueError("plant: frequency response is not finite on the Nyquist grid")
        g = controller.at_omega(w) if isinstance(controller, Controller) else \
            lti_frequency_response(controller, w, "controller")
        return 1.0 + g[None, :] * values

    w = np.geomspace(w_lo, w_hi, 2000)
    f = one_plus_loop(w)
    tail = np.abs(f[:, -1] - 1.0)
    # the default top (the controller's corners x 1e6) says nothing of the loop's gain: a loop of
    # high gain crosses over above it, so widen the default grid before calling it unrolled
    for _ in range(ROLL_OFF_WIDENINGS if omega_range is None and check_tail else 0):
        if not np.any(tail >= 0.5):
            break
        w_hi *= 1e3
        w = np.geomspace(w_lo, w_hi, 2000)
        f = one_plus_loop(w)
        tail = np.abs(f[:, -1] - 1.0)
    _check_origin_poles(w, f - 1.0, p_origin + g_origin)
    if check_tail and np.any(tail >= 0.5):
        worst = int(np.argmax(tail))
        raise ValueError(f"the loop does not roll off: |L(j {w[-1]:.3g})| = {tail[worst]:.3g} for member {worst}; "
                         "the Nyquist count needs |L| < 0.5 at the top of the grid (raise omega_range)")
    n_start = w.size
    for _ in range(16):
        step = np.abs(np.angle(f[:, 1:] / f[:, :-1]))
        big = np.any(step > 0.3, axis=0)
        if w.size < LOOP_GROWTH * n_start:  # and where L itself moves fast (a sharp mode's skirts)
            big |= np.any(fast_loop_intervals(w, f - 1.0), axis=0)
        mids = log_midpoints(w, big)
        if not mids.size:
            break
        f_mid = one_plus_loop(mids)
        order = np.argsort(np.concatenate([w, mids]), kind="stable")
        w = np.concatenate([w, mids])[order]
        f = np.concatenate([f, f_mid], axis=1)[:, order]
    step = np.angle(f[:, 1:] / f[:, :-1])
    marginal = (np.min(np.abs(f), axis=1) < 1e-12) | (np.max(np.abs(step), axis=1) > 0.3)
    dphase = np.sum(step, axis=1)
    k_origin = np.maximum(p_origin + g_origin, 0)
    # D-contour (clockwise): both halves of the j-axis give 2*dphase (conjugate symmetry), the
    # indentation around poles at the origin adds -k*pi, the infinite arc adds 0 (|L| -> small).
    total = 2.0 * dphase - k_origin * math.pi
    n_cw = np.round(-total / (2 * math.pi)).astype(int)
    z = n_cw + p_rhp + g_rhp
    return z, n_cw, marginal
