"""Large static deflection of the actuator under its moment: the circular arc and the elastica.

The actuation moment ``T_a`` is uniform along the beam (Eq. 15), so without inertia and
gravity the curvature ``kappa = T_a / EI`` is uniform and the centreline is a circular arc
(exact for any amplitude, inextensible Euler-Bernoulli beam). With tip rotation
``phi = kappa L``::

    transverse tip displacement   y = L (1 - cos phi) / phi,   linear model  y_lin = L phi / 2
    axial tip displacement        x = L sin(phi) / phi

so the linear model overestimates the displacement by ``y_lin / y - 1 = phi^2 / 12 + ...``.

With the weight ``P = m g`` of a tip mass the centreline is an elastica:
``EI theta'' = P (sin(gamma) cos(theta) + cos(gamma) sin(theta))`` (``theta`` the slope angle
along the arc length, ``gamma`` the angle of the weight to the undeformed axis: 0 for an actuator
hanging tip-down, the weight pulling along its axis; 90 deg for a horizontal actuator bending in
the vertical plane), ``theta(0) = 0``, ``EI theta'(L) = T_a``; solved by
``scipy.integrate.solve_bvp``. The linear model of the same load is the tension-stiffened beam
(``gamma = 0``: ``y = T_a / P (1 - sech(k L))``, ``k^2 = P / EI``) or the superposition of the
moment and the tip force (``gamma = 90 deg``).
"""

from __future__ import annotations

import math

import numpy
import scipy.integrate
import scipy.optimize
from numpy.typing import ArrayLike

from trilayer.runtime.model.validation import check_nonnegative

__all__ = ["arc_tip", "linear_error", "amplitude_at_error", "elastica_tip", "G_STANDARD"]

#: Standard gravity, m/s^2.
G_STANDARD = 9.80665


def arc_tip(phi: ArrayLike, length: float) -> tuple[numpy.ndarray, numpy.ndarray]:
    """Tip of the circular arc with tip rotation ``phi``: transverse and axial position, m.

    Parameters
    ----------
    phi : array_like
        tip rotation ``T_a L / EI``, rad, >= 0.
    length : float
        beam length, m, > 0.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``y = L (1 - cos phi) / phi`` and ``x = L sin(phi) / phi`` (``0`` and ``L`` at ``phi = 0``).
    """
    phi = check_nonnegative(phi, "phi", unit="rad")
    length = float(check_nonnegative(length, "length", positive=True, unit="m"))
    small = phi < 1e-4
    safe = numpy.where(small, 1.0, phi)
    y = numpy.where(small, length * (phi / 2 - phi**3 / 24), length * (1 - numpy.cos(safe)) / safe)
    x = numpy.where(small, length * (1 - phi**2 / 6), length * numpy.sin(safe) / safe)
    return y, x


def linear_error(phi: ArrayLike) -> numpy.ndarray:
    """``y_lin / y_arc - 1 = (phi^2 / 2) / (1 - cos phi) - 1`` (``phi^2/12`` for small ``phi``).

    Parameters
    ----------
    phi : array_like
        tip rotation, rad, in ``[0, 2 pi)``.

    Returns
    -------
    numpy.ndarray
    """
    phi = check_nonnegative(phi, "phi", unit="rad")
    small = phi < 1e-3
    safe = numpy.where(small, 1.0, phi)
    # 1 - cos = 2 sin^2(phi/2), no cancellation
    exact = (safe * safe / 2) / (2 * numpy.sin(safe / 2) ** 2) - 1
    return numpy.where(small, phi**2 / 12 + phi**4 / 240, exact)


def amplitude_at_error(error: float, length: float) -> tuple[float, float]:
    """Tip rotation and true (arc) tip displacement at which the linear model errs by ``error``.

    Parameters
    ----------
    error : float
        relative error ``y_lin / y_arc - 1``, in ``(0, 1)``.
    length : float
        m.

    Returns
    -------
    (float, float)
        ``phi`` (rad) and ``y_arc`` (m).
    """
    if not (isinstance(error, (int, float)) and 0 < error < 1):
        raise ValueError(f"error must be a number in (0, 1), got {error!r}")
    phi = scipy.optimize.brentq(lambda p: float(linear_error(p)) - error, 1e-6, 3.0, xtol=1e-15)
    return phi, float(arc_tip(phi, length)[0])


def elastica_tip(moment: ArrayLike, EI: float, length: float, tip_force: float,
                 gamma: float = 0.0) -> numpy.ndarray:
    """Transverse tip displacement of the elastica under a tip moment and a dead tip force, m.

    Parameters
    ----------
    moment : array_like, shape (n,)
        tip moments ``T_a``, N m, >= 0 (solved in ascending order, each from the previous one).
    EI : float
        N m^2.
    length : float
        m.
    tip_force : float
        magnitude ``P`` of the dead load (the tip mass's weight), N, >= 0.
    gamma : float
        angle of the load to the undeformed axis, rad (0: along it, away from the root;
        ``pi/2``: transverse, against the bending direction).

    Returns
    -------
    numpy.ndarray, shape (n,)
        displacement of the tip perpendicular to the undeformed axis, m.
    """
    M = check_nonnegative(moment, "moment", unit="N m").ravel()
    EI = float(check_nonnegative(EI, "EI", positive=True, unit="N m^2"))
    L = float(check_nonnegative(length, "length", positive=True, unit="m"))
    P = float(check_nonnegative(tip_force, "tip_force", unit="N"))
    # dimensionless: arc length in units of L, moment M L / EI, load P L^2 / EI
    s = numpy.linspace(0.0, 1.0, 101)
    sg, cg = math.sin(gamma), math.cos(gamma)
    p = P * L * L / EI

    def rhs(_, y):                     # y = [theta, theta', x / L, w / L]
        th = y[0]
        return numpy.vstack([y[1], p * (sg * numpy.cos(th) + cg * numpy.sin(th)),
                             numpy.cos(th), numpy.sin(th)])

    order = numpy.argsort(M)
    out = numpy.empty(M.size)
    guess = numpy.vstack([numpy.zeros_like(s), numpy.zeros_like(s), s, numpy.zeros_like(s)])
    for k in order:                    # continuation in the load: each solution seeds the next
        m = M[k] * L / EI

        def bc(ya, yb, m=m):
            return numpy.array([ya[0], yb[1] - m, ya[2], ya[3]])

        sol = scipy.integrate.solve_bvp(rhs, bc, s, guess, tol=1e-8, max_nodes=20000)
        if not sol.success:
            raise ValueError(f"elastica_tip: no solution at moment {M[k]!r} N m ({sol.message})")
        guess = sol.sol(s)
        out[k] = L * float(sol.sol(1.0)[3])
    return out
