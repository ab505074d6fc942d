"""Plants with a transport delay: ``P_i(s) = R_i(s) exp(-s tau_i)``, and Pade approximants.

A :class:`DelayFamily` is a rational state-space family ``R`` (batch axes last, as
:class:`~trilayer.runtime.qft.families.StateSpaceFamily`) with one input delay ``tau_i >= 0``
per member. It goes through the whole workflow without a rational approximation:

* frequency responses exactly (:meth:`DelayFamily.response`, shared or member-specific
  frequencies), so templates, bounds and :func:`~trilayer.runtime.qft.checks.check_frequency_specs`
  use the true delay;
* closed-loop stability of every member by the Nyquist criterion, the open-loop right
  half-plane poles counted from the eigenvalues of ``R``
  (:func:`~trilayer.runtime.qft.stability.closed_loop_stability`);
* time simulation with the delay as a delay line on the control samples
  (:func:`~trilayer.runtime.qft.simulation.simulate_delay_family`) and
  :func:`~trilayer.runtime.qft.checks.check_design`.

Pade approximants (:func:`pade`, :meth:`DelayFamily.pade`) are there for tools that need a
rational model. The ``[n/n]`` approximant of ``exp(-x)`` is all-pass (numerator
``den(-x)``), so on ``s = j omega`` its magnitude is exactly 1 and the only error is the phase,
a function of ``x = omega tau`` alone (:func:`pade_phase_error_deg`). Measured with that function
(and checked by the tests), the phase error stays below 1 degree up to

=====  ======  ======  ======  ======  ======  ======  ======  ======
order  1       2       3       4       5       6       8       10
x      0.604   1.722   3.076   4.558   6.120   7.739   11.09   14.55
=====  ======  ======  ======  ======  ======  ======  ======  ======

and grows without bound above (the approximant's phase saturates at ``-n pi`` while the
delay's keeps falling). :func:`pade_order` returns the lowest order meeting a phase tolerance
up to a frequency.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np

from .families import FamilyEvaluator, StateSpaceFamily, as_state_space_family
from .validation import check_count, check_omega, check_real, real_array, short_repr

__all__ = ["DelayFamily", "delay_family", "pade", "pade_phase_error_deg", "pade_order"]

#: Largest Pade order accepted (python-control's coefficients lose accuracy far beyond it).
MAX_PADE_ORDER = 12


def _check_order(order: Any) -> int:
    n = check_count("order", order, 1)
    if n > MAX_PADE_ORDER:
        raise ValueError(f"order must be <= MAX_PADE_ORDER = {MAX_PADE_ORDER}, got {order!r}")
    return n


def pade(delay: float, order: int) -> control.TransferFunction:
    """``[order/order]`` Pade approximant of ``exp(-s delay)`` (python-control's coefficients).

    Parameters
    ----------
    delay : float
        Delay in s, >= 0 (0 gives the constant 1).
    order : int
        Numerator and denominator degree, 1 to :data:`MAX_PADE_ORDER`.

    Returns
    -------
    control.TransferFunction
        All-pass: ``|pade(j omega)| = 1``; phase error :func:`pade_phase_error_deg`.

    Examples
    --------
    >>> from trilayer.runtime import qft
    >>> qft.pade(0.1, 1)
    TransferFunction(array([ -1., 20.]), array([ 1., 20.]))
    """
    tau = check_real("delay", delay)
    if tau < 0:
        raise ValueError(f"delay must be >= 0, got {delay!r}")
    n = _check_order(order)
    if tau == 0:
        return control.tf([1.0], [1.0])
    num, den = control.pade(tau, n)
    return control.tf(num, den)


def pade_phase_error_deg(order: int, omega_delay: Any) -> np.ndarray:
    """``|arg pade(j x) + x|`` in degrees (phase error of the approximant at ``x = omega tau``).

    The phase of the all-pass approximant is ``-2 arg den(j x)``, computed from the roots of the
    denominator of ``pade(1, order)`` (unwrapped: each root contributes a continuous angle).

    Parameters
    ----------
    order : int
        Pade order.
    omega_delay : array_like
        ``x = omega tau >= 0``, any shape.

    Returns
    -------
    numpy.ndarray
        Phase error in degrees, shape of ``omega_delay``.
    """
    n = _check_order(order)
    x = real_array("omega_delay", omega_delay)
    if not np.all(np.isfinite(x)) or np.any(x < 0):
        raise ValueError(f"omega_delay must be finite and >= 0, got {short_repr(omega_delay)}")
    roots = np.roots(control.pade(1.0, n)[1])  # stable poles p_k; den(jx) = prod (jx - p_k)
    ang = np.sum(np.angle(1j * x[..., None] - roots) - np.angle(-roots), axis=-1)
    return np.rad2deg(np.abs(-2.0 * ang + x))


def pade_order(delay: float, omega_max: float, phase_tol_deg: float = 1.0) -> int:
    """Lowest Pade order whose phase error stays below ``phase_tol_deg`` on ``[0, omega_max]``.

    Parameters
    ----------
    delay : float
        Delay in s, >= 0.
    omega_max : float
        Highest frequency in rad/s that must be approximated.
    phase_tol_deg : float
        Allowed phase error in degrees, > 0.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        If no order up to :data:`MAX_PADE_ORDER` is accurate enough.
    """
    tau = check_real("delay", delay)
    w = check_real("omega_max", omega_max, positive=True)
    tol = check_real("phase_tol_deg", phase_tol_deg, positive=True)
    if tau < 0:
        raise ValueError(f"delay must be >= 0, got {delay!r}")
    x = np.linspace(0.0, w * tau, 2001)
    for n in range(1, MAX_PADE_ORDER + 1):
        if np.max(pade_phase_error_deg(n, x)) <= tol:
            return n
    raise ValueError(f"no Pade order <= {MAX_PADE_ORDER} keeps the phase error below {tol} deg up to "
                     f"omega tau = {w * tau:.4g}; use the exact delay (DelayFamily) instead")


def _pade_unit_ss(order: int) -> tuple[np.ndarray, ...]:
    """State space of ``pade(1, order)`` (balanced by python-control's conversion)."""
    ss = control.ss(pade(1.0, order))
    return tuple(np.asarray(x, float) for x in (ss.A, ss.B, ss.C, ss.D))


@dataclass(frozen=True)
class DelayFamily:
    """Plant family ``P_i(s) = R_i(s) exp(-s delay_i)``: a rational family with input delays.

    Attributes
    ----------
    rational : StateSpaceFamily
        ``R`` (batch axes last; output row 0 is controlled, further rows are extra outputs, all
        delayed with the input).
    delay : numpy.ndarray
        Delay per member in s, ``(m,)``, >= 0.
    """

    rational: StateSpaceFamily
    delay: np.ndarray
    _evaluator: FamilyEvaluator = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.rational, StateSpaceFamily):
            raise TypeError(f"rational must be a StateSpaceFamily, got {type(self.rational).__name__}")
        tau = np.array(np.broadcast_to(real_array("delay", self.delay, "s"), (self.rational.n_members,)))
        if not np.all(np.isfinite(tau)) or np.any(tau < 0):
            raise ValueError(f"delay must be finite and >= 0 per member, got {short_repr(self.delay)}")
        tau.setflags(write=False)
        object.__setattr__(self, "delay", tau)
        object.__setattr__(self, "_evaluator", FamilyEvaluator(self.rational))

    @property
    def n_members(self) -> int:
        """Number of plants."""
        return self.rational.n_members

    def response(self, omega: Any) -> np.ndarray:
        """``P_i(j omega)`` with the exact delay.

        Parameters
        ----------
        omega : array_like
            ``(n,)`` shared by all members, or ``(m, k)`` member-specific, rad/s.

        Returns
        -------
        numpy.ndarray
            Complex ``(m, n)`` or ``(m, k)``.
        """
        w = np.asarray(omega, dtype=float)
        w = check_omega(w) if w.ndim == 1 else check_omega(w, one_d=False)
        if w.ndim not in (1, 2) or (w.ndim == 2 and w.shape[0] != self.n_members):
            raise ValueError(f"omega must be (n,) or ({self.n_members}, k), got shape {w.shape}")
        rational = self._evaluator(w)
        wk = w[None, :] if w.ndim == 1 else w
        return rational * np.exp(-1j * wk * self.delay[:, None])

    def __call__(self, omega: Any) -> np.ndarray:
        """Same as :meth:`response` (a callable plant family ``omega -> (m, n)``).

        Parameters
        ----------
        omega : array_like
            Frequencies, see :meth:`response`.

        Returns
        -------
        numpy.ndarray
        """
        return self.response(omega)

    def subset(self, index: Any) -> "DelayFamily":
        """The members ``index`` (an integer array or a boolean mask) as a new family.

        Parameters
        ----------
        index : array_like
            Member indices or a boolean mask of length ``n_members``.

        Returns
        -------
        DelayFamily
        """
        idx = np.arange(self.n_members)[np.asarray(index)]
        r = self.rational
        return DelayFamily(StateSpaceFamily(r.a[..., idx], r.b[..., idx], r.c[..., idx], r.d[..., idx]),
                           self.delay[idx])

    def open_loop_poles(self) -> np.ndarray:
        """Eigenvalues of ``R``'s state matrix per member, ``(n, m)`` (the delay adds none)."""
        return np.linalg.eigvals(np.moveaxis(self.rational.a, -1, 0)).T.astype(complex)

    def pade(self, order: int) -> StateSpaceFamily:
        """Rational approximation: each member's delay by its ``[order/order]`` Pade approximant.

        Parameters
        ----------
        order : int
            Pade order (see the module docstring for its accuracy).

        Returns
        -------
        StateSpaceFamily
            ``n + order`` states per member (the delay's states first). A member with zero delay
            gets stable unobservable states at ``-1`` so that every member has the same size.
        """
        n = _check_order(order)
        ad, bd, cd, dd = _pade_unit_ss(n)
        tau = self.delay
        zero = tau == 0
        scale = np.where(zero, 1.0, 1.0 / np.where(zero, 1.0, tau))  # R(s tau): A/tau, B/tau
        m = self.n_members
        a_d = np.where(zero, -np.eye(n)[..., None], ad[..., None] * scale)
        b_d = np.where(zero, 0.0, bd[..., None] * scale)
        c_d = np.where(zero, 0.0, np.repeat(cd[..., None], m, axis=2))
        d_d = np.where(zero, 1.0, np.repeat(dd[..., None], m, axis=2))
        ap, bp, cp, dp = self.rational.a, self.rational.b, self.rational.c, self.rational.d
        # series: delay first, then R:  x = [x_d; x_p]
        top = np.concatenate([a_d, np.zeros((n, ap.shape[0], m))], axis=1)
        bottom = np.concatenate([bp * c_d, ap], axis=1)
        a = np.concatenate([top, bottom], axis=0)
        b = np.concatenate([b_d, bp * d_d], axis=0)
        c = np.concatenate([dp * c_d, cp], axis=1)
        d = dp * d_d
        return StateSpaceFamily(a, b, c, d)


def delay_family(plant: Any, delay: Any) -> DelayFamily:
    """A :class:`DelayFamily` from any rational family and one delay or a delay per member.

    Parameters
    ----------
    plant : plant family
        Anything :func:`~trilayer.runtime.qft.families.as_state_space_family` accepts (the
        rational part ``R``).
    delay : float or array_like
        Delay in s, a scalar (shared) or one per member.

    Returns
    -------
    DelayFamily

    Examples
    --------
    >>> import control
    >>> from trilayer.runtime import qft
    >>> fam = qft.delay_family([control.tf([1.0], [1.0, 1.0])], 0.5)
    >>> complex(fam.response([0.0])[0, 0])
    (1+0j)
    """
    return DelayFamily(as_state_space_family(plant), np.asarray(delay, dtype=float))
