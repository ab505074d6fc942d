"""Electrochemical admittance of the trilayer: exact (Eq. 8) and series (Eq. 9-10) models.

Model
-----
With ``z = h sqrt(s/D)`` Eq. (8) reads::

    Y(s) = 1/2 s / (R s + 1/(C T(s))),   T(s) = 1 + (h/delta) tanh(z)/z,

and the series (Eq. 9) truncated after ``N`` terms replaces ``T`` by
``T_N(s) = 1 + K sum_{n<N} 1/(s + p_n)`` with ``K = 2D/(h delta)`` and
``p_n = (2n+1)^2 pi^2 a / 4``, ``a = D/h^2``.

Identifiable groups
-------------------
``T`` depends on ``(D, h, delta)`` only through ``a = D/h^2`` (since ``z^2 = s/a``) and
``h/delta = K/(2a)``; so ``Y`` depends on the four groups ``D/h^2`` [1/s], ``D/(h delta)`` [1/s],
``R`` [ohm] and ``C`` [F], and is invariant under ``(D, h, delta) -> (l^2 D, l h, l delta)``.
The poles of ``Y_N`` are the roots of ``s T_N(s) + 1/(RC)``, its zeros are ``s = 0`` and the roots
of ``T_N``: they depend on ``(D/h^2, D/(h delta), RC)`` only, i.e. they are also invariant under
``(R, C) -> (m R, C/m)``; only the gain ``1/(2R)`` fixes ``R``. Poles and zeros therefore identify
three groups, a frequency response four. :class:`~trilayer.runtime.model.identification.Identification` reports the singular values of
the residual Jacobian with respect to ``log(D, h, delta, R, C)``, which show the 2 (resp. 1)
null directions numerically.

Poles and zeros as symmetric eigenvalues
----------------------------------------
The roots of ``T_N`` are the eigenvalues of ``diag(-p) - K 1 1^T`` (a secular equation), and the
roots of ``s T_N + 1/(RC)`` those of the symmetric arrow matrix
``[[-(1/(RC) + N K), sqrt(K p)^T], [sqrt(K p), diag(-p)]]``. Symmetric eigenvalues are well
conditioned (absolute error ~ machine epsilon times the matrix norm) for any ``N``, unlike the
roots of the expanded polynomials, whose coefficients span many decades; all poles and zeros
are real and negative and interlace.

Fitting these models to data (pole/zero tables, frequency responses) and the interval third-order
model of the "Golubev method" are in :mod:`trilayer.runtime.model.identification`; the paper's
printed Table 2 and Eq. (11) in :mod:`trilayer.runtime.paper.tables`.
"""

from __future__ import annotations

from typing import Any

import control
import numpy
import scipy.linalg
import scipy.special
import threadpoolctl

from trilayer.generated.admittance_series import SERIES_COEFFICIENTS
from trilayer.runtime.model.params import Parameters
from trilayer.runtime.model.validation import (check_laplace, check_n_terms, check_nonnegative,
                                               check_parameters)

__all__ = [
    "exact", "exact_response", "series", "series_zpk", "series_response", "poles_zeros",
    "step_current", "identifiable_groups",
]

# --------------------------------------------------------------------------------------------
# exact admittance, Eq. (8)


def _tanhc(z: numpy.ndarray) -> numpy.ndarray:
    """``tanh(z)/z`` for ``Re z >= 0``, without overflow and exact at and near ``z = 0``.

    numpy's complex ``tanh`` (C99 ``ctanh``) neither overflows for large ``Re z`` (it tends to
    1) nor loses relative accuracy for small ``z``; ``tests/test_admittance.py`` checks it
    against mpmath for ``|z|`` from 1e-300 to 1e300. (An ``expm1`` form was 2.4 times slower.)
    """
    # 1 below |z| = 1e-150, exact to rounding (1 - z^2/3); it keeps subnormal z out of the
    # division, whose |z|^2 underflows to 0. Dividing by |z| near the largest float overflows
    # inside the complex division; the quotient, below the smallest normal float, comes out as 0.
    with numpy.errstate(under="ignore", over="ignore"):
        return numpy.divide(numpy.tanh(z), z, out=numpy.ones_like(z), where=numpy.abs(z) > 1e-150)


def exact(s: Any, p: Parameters) -> numpy.ndarray:
    """Infinite-dimensional trilayer admittance ``Y(s) = I(s)/V(s)``, Eq. (8), in A/V.

    Evaluated as ``1/2 s C T / (1 + R C s T)`` with ``T = 1 + (h/delta) tanh(z)/z``,
    ``z = h sqrt(s/D)`` (principal root, ``Re z >= 0``; ``Y`` is even in ``sqrt(s)``, so the branch
    does not matter). Stable for ``|s|`` from 0 (``Y(0) = 0`` exactly, ``T -> 1 + h/delta``) up
    to the largest finite float (``Y -> 1/(2R)``); finite for every finite ``s``.

    Parameters
    ----------
    s : array_like of complex
        Laplace variable, rad/s; any shape.
    p : Parameters

    Returns
    -------
    numpy.ndarray of complex, same shape as ``s``

    Examples
    --------
    >>> from trilayer.runtime.model import params
    >>> p = params.paper()
    >>> y = exact(1j * numpy.array([0.0, 1.0, 1e9]), p)
    >>> y.shape, bool(y[0] == 0), bool(abs(y[-1] - 1 / (2 * p.R)) < 1e-4 / p.R)
    ((3,), True, True)
    """
    p = check_parameters(p)
    s = check_laplace(s)
    # sqrt(s) / sqrt(D), not sqrt(s / D): s / D overflows for |s| above ~1e298 rad/s
    z = (p.h / numpy.sqrt(p.D)) * numpy.sqrt(s)
    T = 1 + (p.h / p.delta) * _tanhc(z)
    sCT = s * p.C * T
    # 1/2 sCT / (1 + R sCT) overflows (inf/inf) for huge |s|; 1/2 / (R + 1/sCT) is the same
    # value there and exact in the limit 1/(2R)
    large = numpy.abs(sCT) * p.R > 1.0
    with numpy.errstate(over="ignore", divide="ignore", invalid="ignore"):
        out = numpy.where(large, 0.5 / (p.R + 1 / sCT), 0.5 * sCT / (1 + p.R * sCT))
    return out[()]  # a scalar for scalar s, as the plain expression gave


def exact_response(p: Parameters, omega: Any) -> numpy.ndarray:
    """Frequency response ``Y(j omega)`` of Eq. (8), ``exact(1j * omega, p)``.

    Parameters
    ----------
    p : Parameters
    omega : array_like
        angular frequencies, rad/s, real, finite, ``>= 0``; any shape.

    Returns
    -------
    numpy.ndarray of complex, same shape as ``omega``
        A/V.
    """
    return exact(1j * check_nonnegative(omega), p)


# --------------------------------------------------------------------------------------------
# series models, Eq. (9)-(10)


def identifiable_groups(p: Parameters) -> dict[str, float]:
    """The four groups ``Y`` depends on.

    Parameters
    ----------
    p : Parameters

    Returns
    -------
    dict
        ``D/h^2`` [1/s], ``D/(h*delta)`` [1/s], ``R*C`` [s], ``R`` [ohm]. Poles and zeros fix
        the first three, a frequency response all four (module docstring).
    """
    p = check_parameters(p)
    return {"D/h^2": p.D / p.h**2, "D/(h*delta)": p.D / (p.h * p.delta), "R*C": p.R * p.C,
            "R": p.R}


def _series_poles(a: float, n_terms: int) -> numpy.ndarray:
    """Diffusion poles ``p_n = (2n+1)^2 pi^2 a / 4``, ``n < n_terms`` (positive numbers)."""
    return (2 * numpy.arange(n_terms) + 1) ** 2 * numpy.pi**2 * a / 4


def _tail_factor(a: float, K: float, n_terms: int) -> float:
    """``T0 = 1 + K sum_{n>=N} 1/p_n = 1 + K psi'(N + 1/2) / (pi^2 a)``: the static remainder."""
    return 1.0 + K * float(scipy.special.polygamma(1, n_terms + 0.5)) / (numpy.pi**2 * a)


def _zeros(a: float, K: float, n_terms: int) -> numpy.ndarray:
    """Roots of ``T_N = 1 + K sum 1/(s + p_n)``: eigenvalues of ``diag(-p) - K 1 1^T``.

    Returned negative, by ascending magnitude.
    """
    pn = _series_poles(a, n_terms)
    return scipy.linalg.eigvalsh(numpy.diag(-pn) - K, check_finite=False)[::-1].copy()


def _poles(a: float, K: float, tau: float, n_terms: int) -> numpy.ndarray:
    """Roots of ``s T_N(s) + 1/tau``: eigenvalues of the symmetric arrow matrix.

    ``s T_N + 1/tau = s + 1/tau + N K - K sum p_n/(s + p_n)``, the secular equation of
    ``[[-(1/tau + N K), sqrt(K p)^T], [sqrt(K p), diag(-p)]]``. Negative, ascending magnitude.
    A static remainder ``T0`` (see :func:`step_current`) is the same problem with ``K/T0`` and
    ``tau T0``.
    """
    pn = _series_poles(a, n_terms)
    arrow = numpy.diag(numpy.concatenate([[-(1 / tau + n_terms * K)], -pn]))
    arrow[0, 1:] = arrow[1:, 0] = numpy.sqrt(K * pn)
    return scipy.linalg.eigvalsh(arrow, check_finite=False)[::-1].copy()


def _groups_of(p: Parameters) -> tuple[float, float, float]:
    return p.D / p.h**2, 2 * p.D / (p.h * p.delta), p.R * p.C


def poles_zeros(p: Parameters, n_terms: int) -> tuple[numpy.ndarray, numpy.ndarray]:
    """Poles and zeros of the ``n_terms``-term series admittance (Table 2), rad/s.

    Computed as eigenvalues of symmetric matrices (module docstring), for any ``n_terms``.

    Parameters
    ----------
    p : Parameters
    n_terms : int
        number of series terms ``N >= 1``.

    Returns
    -------
    poles : numpy.ndarray, shape (N+1,)
        real, negative, sorted by ascending magnitude (as printed in Table 2).
    zeros : numpy.ndarray, shape (N+1,)
        ``0`` first, then the ``N`` negative zeros by ascending magnitude.
    """
    p = check_parameters(p)
    n_terms = check_n_terms(n_terms)
    a, K, tau = _groups_of(p)
    return _poles(a, K, tau, n_terms), numpy.concatenate([[0.0], _zeros(a, K, n_terms)])


def series_zpk(p: Parameters, n_terms: int) -> tuple[numpy.ndarray, numpy.ndarray, float]:
    """Zeros, poles and gain of ``Y_N(s) = gain prod(s - z_i) / prod(s - p_i)``.

    Parameters
    ----------
    p : Parameters
    n_terms : int
        number of series terms ``N >= 1``.

    Returns
    -------
    zeros : numpy.ndarray, shape (N+1,)
        including the zero at the origin (as :func:`poles_zeros`).
    poles : numpy.ndarray, shape (N+1,)
    gain : float
        ``1/(2R)``, A/V (the high-frequency admittance).
    """
    poles, zeros = poles_zeros(p, n_terms)
    return zeros, poles, 0.5 / p.R


def series(p: Parameters, n_terms: int) -> control.TransferFunction:
    """The truncated series admittance ``Y_N`` as a ``control.TransferFunction`` (Eq. 9-10).

    Built from the generated closed-form coefficients (ascending in ``generated``, reversed to
    python-control's descending order). Use :func:`series_response` (zeros/poles/gain) rather
    than this object to evaluate it: the coefficients span many decades.

    Parameters
    ----------
    p : Parameters
    n_terms : int
        one of the generated orders (1..8).

    Returns
    -------
    control.TransferFunction
        ``Y_N(s)``, A/V, degree ``N + 1`` over ``N + 1``.
    """
    p = check_parameters(p)
    n_terms = check_n_terms(n_terms, SERIES_COEFFICIENTS)
    num, den = SERIES_COEFFICIENTS[n_terms](p.C, p.D, p.R, p.delta, p.h)
    return control.TransferFunction(num[::-1].copy(), den[::-1].copy())


def series_response(p: Parameters, n_terms: int, omega: Any) -> numpy.ndarray:
    """``Y_N(j omega)`` from zeros, poles and gain, vectorised over ``omega``.

    Each zero is paired with a pole so that the product never overflows, even for large
    ``n_terms`` and ``omega``.

    Parameters
    ----------
    p : Parameters
    n_terms : int
        number of series terms (any ``N >= 1``).
    omega : array_like
        rad/s, ``>= 0``; any shape.

    Returns
    -------
    numpy.ndarray of complex, same shape as ``omega``
    """
    w = check_nonnegative(omega)
    zeros, poles, gain = series_zpk(p, n_terms)
    s = 1j * w[..., None]
    # zeros and poles interlace (0 > p_0 > z_1 > p_1 > ...): pairing z_k with p_k keeps every
    # factor of moderate size at all frequencies
    factors = (s - zeros) / (s - poles)
    return gain * numpy.prod(factors, axis=-1)


def step_current(p: Parameters, t: Any, n_terms: int = 200, tail: bool = True) -> numpy.ndarray:
    """Current per volt of a unit voltage step, ``L^{-1}[Y(s)/s](t)``, A/V (the time simulator).

    The series model with ``n_terms`` terms; with ``tail=True`` its remainder is replaced by its
    value at ``s = 0`` (so the low-frequency capacitance ``C (1 + h/delta)/2`` is exact for any
    ``n_terms``; without it the relative error of ``T(0)`` is about ``2/(pi^2 N)``). With 200
    terms the current agrees with a numerical inverse Laplace transform of Eq. (8) to about
    3e-4 of ``i(0+)``, worst at ``t`` ~ 1e-5 s (tested). ``Y(s)/s = 1/(2F(s))`` with
    ``F = R s + 1/(C T)`` has simple real poles ``lambda_k`` and residues ``1/(2 F'(lambda_k))``
    with ``F'(lambda) = R + K R^2 C lambda^2 sum_n (lambda + p_n)^-2`` (using
    ``T(lambda) = -1/(R C lambda)`` at a pole), so ``i(t) = sum_k e^{lambda_k t}/(2F'(lambda_k))``:
    a modal sum, exact for the model at every ``t`` (no time stepping). ``i(0+) = 1/(2R)``.

    Parameters
    ----------
    p : Parameters
    t : array_like
        times ``>= 0``, s; any shape.
    n_terms : int
        series terms (any number; the cost is an ``(N+1)``-square symmetric eigenproblem).
    tail : bool
        replace the remainder by its static value (default) or drop it (the plain ``Y_N``).

    Returns
    -------
    numpy.ndarray, same shape as ``t``
    """
    p = check_parameters(p)
    t = check_nonnegative(t, "t")
    n_terms = check_n_terms(n_terms)
    a, K, tau = _groups_of(p)
    T0 = _tail_factor(a, K, n_terms) if tail else 1.0
    # one BLAS thread: threads multiply the CPU time of a 201-square eigenproblem by ~15
    with threadpoolctl.threadpool_limits(1, user_api="blas"):
        poles = _poles(a, K / T0, tau * T0, n_terms)
    pn = _series_poles(a, n_terms)
    inverse = 1 / (poles[:, None] + pn)
    dF = p.R + K * p.R**2 * p.C * poles**2 * numpy.sum(inverse * inverse, axis=1)
    residues = 0.5 / dF
    with numpy.errstate(under="ignore"):
        return numpy.exp(t[..., None] * poles) @ residues
