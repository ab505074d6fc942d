"""The exact (distributed-parameter) cantilever: tip response per actuation moment, natural frequencies.

The closed forms come from the boundary-value problem solved by sympy in
:mod:`trilayer.derive.beam_exact` and emitted into :mod:`trilayer.generated.beam_exact`; this
module turns physical parameters into the dimensionless ``lam = beta L`` and back::

    y_tip / T_a     = L^2 / EI* * W(1),     theta_tip / T_a = L / EI* * W'(1),
    lam^4 = q = rho_a omega^2 L^4 / EI*,    EI* = EI (1 + 2 i zeta)  (omega > 0)

``W(1)``, ``W'(1)`` are evaluated by the Taylor polynomials in ``q`` for ``|lam| <= 1`` and by
the exponentially scaled form beyond (no overflow for any ``|lam|``). Structural damping is a
frequency-domain model only (see :mod:`trilayer.derive.beam_exact`): every mode has damping
ratio ``zeta`` at its resonance, at ``omega = 0`` the beam is undamped (static), and below the
first resonance the response lags by ``atan(2 zeta)``.

Arrays: the parameters broadcast to a *batch* shape; ``omega`` is 1-D and its axis comes last,
``(*batch, n_omega)`` (as :meth:`trilayer.runtime.model.fem.BeamModel.tip_response`); modal
arrays are ``(n_modes, *batch)`` (as :func:`trilayer.runtime.model.fem.natural_frequencies`).
"""

from __future__ import annotations

import math

import numpy
from numpy.typing import ArrayLike

from trilayer.generated import beam_exact as _generated
from trilayer.runtime.model.validation import check_nonnegative, check_real_array

__all__ = ["tip_response", "dimensionless_frequency", "frequency_roots", "natural_frequencies",
           "SERIES_RADIUS"]

#: ``|lam|`` up to which the Taylor polynomials are used (the scaled form beyond).
SERIES_RADIUS = 1.0


def _param(name: str, value: ArrayLike, allow_zero: bool = False, unit: str = "") -> numpy.ndarray:
    a = check_real_array(value, name, unit)
    bad = ~numpy.isfinite(a) | ((a < 0) if allow_zero else (a <= 0))
    if bad.any():
        raise ValueError(f"{name} must be finite and {'>= 0' if allow_zero else '> 0'}"
                         f"{' ' + unit if unit else ''}, got {float(a[bad].flat[0])!r}")
    return a


def _omega(omega: ArrayLike) -> numpy.ndarray:
    w = check_nonnegative(omega, "omega")
    if w.ndim != 1:
        raise ValueError(f"omega must be a 1-D array of angular frequencies (rad/s), got shape {w.shape}")
    return w


def _zeta(damping_ratio: ArrayLike) -> numpy.ndarray:
    z = _param("damping_ratio", damping_ratio, allow_zero=True)
    if numpy.any(z >= 1):
        raise ValueError(f"damping_ratio must be < 1, got {float(z.max())!r}")
    return z


def dimensionless_frequency(omega: ArrayLike, EI: ArrayLike, rho_a: ArrayLike, length: ArrayLike,
                            damping_ratio: ArrayLike = 0.03) -> tuple[numpy.ndarray, numpy.ndarray]:
    """``q = lam^4 = rho_a omega^2 L^4 / EI*`` and ``EI* = EI (1 + 2 i zeta)`` (``EI`` at ``omega = 0``).

    Parameters
    ----------
    omega : array_like, shape (n_omega,)
        angular frequencies, rad/s, finite and >= 0.
    EI : array_like
        flexural rigidity, N m^2, > 0.
    rho_a : array_like
        mass per length, kg/m, > 0.
    length : array_like
        beam length, m, > 0.
    damping_ratio : array_like, optional
        structural damping ratio ``zeta`` in ``[0, 1)``.

    Returns
    -------
    q : numpy.ndarray of complex, shape (*batch, n_omega)
    EI_star : numpy.ndarray of complex, shape (*batch, n_omega)
    """
    w = _omega(omega)
    EI, rho_a, length = (_param(n, v)[..., None] for n, v in
                         (("EI", EI), ("rho_a", rho_a), ("length", length)))
    zeta = _zeta(damping_ratio)[..., None]
    factor = 1.0 + 2j * zeta * (w > 0)
    EI_star = EI * factor
    # rho_a L^4 / EI first: omega^2 rho_a L^4 / EI is the (real) undamped lam^4
    q = (w * w) * ((rho_a / EI) * length**4) / factor
    q, EI_star = numpy.broadcast_arrays(q, EI_star)
    return q, EI_star


def _dimensionless_tip(q: numpy.ndarray, mu: numpy.ndarray, j: numpy.ndarray
                       ) -> tuple[numpy.ndarray, numpy.ndarray]:
    """``W(1)``, ``W'(1)`` at ``q`` (``Im q <= 0``), series inside ``SERIES_RADIUS``, scaled outside."""
    q, mu, j = numpy.broadcast_arrays(q, mu, j)
    W = numpy.empty(q.shape, complex)
    T = numpy.empty(q.shape, complex)
    small = numpy.abs(q) <= SERIES_RADIUS**4
    if small.any():
        W[small], T[small] = _generated.tip_response_series(j[small], mu[small], q[small].imag,
                                                            q[small].real)
    big = ~small
    if big.any():
        lam = q[big] ** 0.25            # principal root: 0 >= arg(lam) > -pi/8 for Im q <= 0
        with numpy.errstate(under="ignore"):
            W[big], T[big] = _generated.tip_response_scaled(j[big], numpy.minimum(lam.imag, 0.0),
                                                            lam.real, mu[big])
    return W, T


def tip_response(omega: ArrayLike, EI: ArrayLike, rho_a: ArrayLike, length: ArrayLike,
                 tip_mass: ArrayLike = 0.0, tip_inertia: ArrayLike = 0.0,
                 damping_ratio: ArrayLike = 0.03) -> tuple[numpy.ndarray, numpy.ndarray]:
    """Exact tip deflection and rotation per unit actuation moment of the clamped-free beam.

    Parameters
    ----------
    omega : array_like, shape (n_omega,)
        angular frequencies, rad/s, finite and >= 0.
    EI : array_like
        flexural rigidity, N m^2, > 0.
    rho_a : array_like
        mass per length, kg/m, > 0.
    length : array_like
        beam length, m, > 0.
    tip_mass : array_like, optional
        point mass at the tip, kg, >= 0.
    tip_inertia : array_like, optional
        rotary inertia of the tip mass about the tip, kg m^2, >= 0.
    damping_ratio : array_like, optional
        structural damping ``zeta``: ``EI (1 + 2 i zeta)`` for ``omega > 0``.

    Returns
    -------
    deflection : numpy.ndarray of complex, shape (*batch, n_omega)
        ``y_tip / T_a``, m/(N m).
    rotation : numpy.ndarray of complex, shape (*batch, n_omega)
        ``theta_tip / T_a``, rad/(N m).

    Raises
    ------
    TypeError, ValueError
        For non-real, non-finite or out-of-range arguments (naming them), or batch shapes that do
        not broadcast.

    Examples
    --------
    >>> y, t = tip_response([0.0], 2.0, 1.0, 3.0)   # static: L^2 / (2 EI), L / EI
    >>> complex(y[0]), complex(t[0])
    ((2.25+0j), (1.5+0j))
    """
    q, EI_star = dimensionless_frequency(omega, EI, rho_a, length, damping_ratio)
    rho = _param("rho_a", rho_a)[..., None]
    L = _param("length", length)[..., None]
    mu = _param("tip_mass", tip_mass, allow_zero=True)[..., None] / (rho * L)
    j = _param("tip_inertia", tip_inertia, allow_zero=True)[..., None] / (rho * L**3)
    W, T = _dimensionless_tip(q, mu, j)
    return W * (L * L / EI_star), T * (L / EI_star)


def frequency_roots(mass_ratio: ArrayLike = 0.0, inertia_ratio: ArrayLike = 0.0,
                    n_modes: int = 3) -> numpy.ndarray:
    """The lowest roots ``lam_n`` of the frequency equation with tip mass and rotary inertia.

    Sign changes of the scaled frequency equation on a grid (geometric below 1, steps of 0.02
    above), then 80 vectorised bisection steps: every root to the last bit of its bracket.

    Parameters
    ----------
    mass_ratio : array_like
        ``m / (rho_a L)``, >= 0 and <= 1e9.
    inertia_ratio : array_like
        ``J / (rho_a L^3)``, >= 0 and <= 1e9.
    n_modes : int
        number of roots, 1 .. 200.

    Returns
    -------
    numpy.ndarray, shape (n_modes, *batch)
        ascending roots; ``batch`` the broadcast shape of the ratios.

    Examples
    --------
    >>> frequency_roots(0.0, 0.0, 2).round(6)
    array([1.875104, 4.694091])
    """
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, numpy.integer)) or not 1 <= n_modes <= 200:
        raise ValueError(f"n_modes must be an integer in [1, 200], got {n_modes!r}")
    mu = _param("mass_ratio", mass_ratio, allow_zero=True)
    j = _param("inertia_ratio", inertia_ratio, allow_zero=True)
    for name, v in (("mass_ratio", mu), ("inertia_ratio", j)):
        if numpy.any(v > 1e9):
            raise ValueError(f"{name} must be <= 1e9 (the grid resolves the first root down to "
                             f"lam = 1e-3), got {float(v.max())!r}")
    mu, j = numpy.broadcast_arrays(mu, j)
    grid = numpy.concatenate([numpy.geomspace(1e-3, 1.0, 200, endpoint=False),
                              numpy.arange(1.0, (n_modes + 1) * math.pi + 1.0, 0.02)])
    F = _generated.frequency_equation(j[None], grid.reshape((-1,) + (1,) * mu.ndim), mu[None])
    change = numpy.signbit(F[1:]) != numpy.signbit(F[:-1])           # (n_grid - 1, *batch)
    count = change.sum(axis=0)
    if numpy.any(count < n_modes):
        raise ValueError(f"found only {int(count.min())} roots below lam = {grid[-1]:.4g} for "
                         f"n_modes = {n_modes}")
    rank = numpy.cumsum(change, axis=0)
    lo = numpy.empty((n_modes,) + mu.shape)
    for k in range(n_modes):              # the k-th sign change of every member
        idx = numpy.argmax(change & (rank == k + 1), axis=0)
        lo[k] = grid[idx]
    hi = numpy.take(grid, numpy.searchsorted(grid, lo) + 1)
    f_lo = _generated.frequency_equation(j, lo, mu)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        f_mid = _generated.frequency_equation(j, mid, mu)
        same = numpy.signbit(f_mid) == numpy.signbit(f_lo)
        lo = numpy.where(same, mid, lo)
        f_lo = numpy.where(same, f_mid, f_lo)
        hi = numpy.where(same, hi, mid)
    return 0.5 * (lo + hi)


def natural_frequencies(EI: ArrayLike, rho_a: ArrayLike, length: ArrayLike, tip_mass: ArrayLike = 0.0,
                        tip_inertia: ArrayLike = 0.0, n_modes: int = 3) -> numpy.ndarray:
    """Exact natural frequencies of the clamped-free beam with a tip mass, Hz.

    ``f_n = lam_n^2 / (2 pi) sqrt(EI / (rho_a L^4))`` with ``lam_n`` from :func:`frequency_roots`.

    Parameters
    ----------
    EI : array_like
        flexural rigidity, N m^2, > 0.
    rho_a : array_like
        mass per length, kg/m, > 0.
    length : array_like
        beam length, m, > 0.
    tip_mass : array_like, optional
        kg, >= 0.
    tip_inertia : array_like, optional
        rotary inertia of the tip mass, kg m^2, >= 0.
    n_modes : int, optional
        number of modes.

    Returns
    -------
    numpy.ndarray, shape (n_modes, *batch)
    """
    EI, rho_a, length = _param("EI", EI), _param("rho_a", rho_a), _param("length", length)
    mu = _param("tip_mass", tip_mass, allow_zero=True) / (rho_a * length)
    j = _param("tip_inertia", tip_inertia, allow_zero=True) / (rho_a * length**3)
    lam = frequency_roots(mu, j, n_modes)
    return lam**2 * numpy.sqrt(EI / rho_a) / length**2 / (2 * math.pi)
