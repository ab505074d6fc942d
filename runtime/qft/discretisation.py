"""Batched matrix exponentials and the exact discretisation of batched linear systems.

:func:`expm_batched` is scaling and squaring with the degree-13 Pade approximant on a stack of
matrices, each scaled by its own power of two; :func:`discretise` is the exact discretisation of
``x' = A x + B w`` for piecewise-linear (``"foh"``) or piecewise-constant (``"zoh"``) inputs by
the exponential of an augmented matrix, as ``control.forced_response`` does one system at a time.
"""

from __future__ import annotations

import math

import numpy as np

from .validation import check_real, complex_array, real_array

__all__ = ["expm_batched", "discretise", "double_step"]


# Pade(13) coefficients and the norm bound theta_13 of Higham (2005), "The scaling and squaring
# method for the matrix exponential revisited", SIAM J. Matrix Anal. Appl. 26(4).
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152


# |c_27| of the leading term of the Pade(13) error, (13!)^2 / (26! 27!), and the unit roundoff
_PADE13_ERROR = math.factorial(13) ** 2 / (math.factorial(26) * math.factorial(27))
_UNIT_ROUNDOFF = 2.0 ** -53


def _extra_squarings(a: np.ndarray) -> np.ndarray:
    """Extra squarings ``ell`` of Al-Mohy & Higham (2009), Eq. (5.1), per member of ``(m, n, n)``.

    The backward error of the Pade(13) approximant is bounded by its leading term
    ``|c_27| || |A|^27 ||_1 / ||A||_1``; for a strongly non-normal matrix this is far above the
    bound from ``||A^k||^(1/k)`` alone (cancellations in ``A^k`` that ``|A|^k`` does not have).
    ``ell`` halves ``A`` until that term is below the unit roundoff.  ``|| |A|^27 ||_1`` of a
    non-negative matrix is the largest entry of ``1^T |A|^27``: 27 vector-matrix products.
    """
    absa = np.abs(a)
    norm = absa.sum(axis=1).max(axis=1)
    row = np.ones((a.shape[0], 1, a.shape[1]))
    for _ in range(27):
        row = row @ absa
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        alpha = _PADE13_ERROR * row.max(axis=(1, 2)) / norm
        ell = np.ceil(np.log2(alpha / _UNIT_ROUNDOFF) / 26.0)
    ell = np.where(np.isfinite(ell), ell, 0.0)
    return np.maximum(0, ell).astype(int)


def expm_batched(a: np.ndarray) -> np.ndarray:
    """Matrix exponentials of a stack ``(m, n, n)`` in one set of array operations.

    Scaling and squaring with the degree-13 Pade approximant, each matrix scaled by its own power
    of two and squared back only as often as it needs: the squaring count from the
    ``||A^k||^(1/k)`` estimates plus the extra squarings of the ``|A|^27`` Pade error bound
    (Al-Mohy & Higham 2009, Algorithm 5.1; :func:`_extra_squarings`).  ``scipy.linalg.expm``
    (same algorithm, one matrix at a time in compiled code) was 2-8x slower on 500 x 9 x 9 and
    on the actuator's 228 x 49 x 49 stacks in our measurements, and on stiff closed loops this
    one is as accurate or better (3e-12 against a 40-digit exponential where scipy is at 6e-11,
    see the tests).

    Parameters
    ----------
    a : numpy.ndarray
        Real or complex, ``(m, n, n)``.

    Returns
    -------
    numpy.ndarray
        ``exp(a[i])`` for every ``i``, finite.

    Raises
    ------
    TypeError
        If ``a`` is not numeric.
    ValueError
        If ``a`` is not a finite ``(m, n, n)`` stack, or an exponential overflows the float range
        (rather than returning inf or NaN).
    """
    a = complex_array("a", a) if np.iscomplexobj(a) else real_array("a", a)
    if a.ndim != 3 or a.shape[1] != a.shape[2]:
        raise ValueError(f"a: expected a stack of square matrices (m, n, n), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("a: contains NaN or inf")
    if a.shape[1] == 0 or a.shape[0] == 0:
        return a.copy()
    with np.errstate(over="ignore", invalid="ignore"):
        r = _expm_finite(a)
    if not np.all(np.isfinite(r)):
        bad = int(np.flatnonzero(~np.isfinite(r).all(axis=(1, 2)))[0])
        raise ValueError(f"a: exp(a[{bad}]) overflows the float range (1-norm of a[{bad}] = "
                         f"{np.abs(a[bad]).sum(axis=0).max():.3g}; exp overflows beyond ~709)")
    return r


#: Largest 1-norm :func:`expm_batched` accepts. Above it the powers ``A^2 .. A^10`` of the
#: scaling estimate overflow, and scaling by ``2^-s`` with ``s > 100`` squarings loses every digit
#: of the slow modes of a stiff matrix; no closed loop on a sensible time step comes near it.
MAX_EXPM_NORM = 1e30


def _expm_finite(a: np.ndarray) -> np.ndarray:
    """:func:`expm_batched` for a finite ``(m, n, n)`` stack, ``n >= 1`` (may return inf)."""
    norm = np.abs(a).sum(axis=1).max(axis=1)
    if np.any(norm > MAX_EXPM_NORM):
        bad = int(np.flatnonzero(norm > MAX_EXPM_NORM)[0])
        raise ValueError(f"a: the 1-norm of a[{bad}] is {norm[bad]:.3g}, above MAX_EXPM_NORM = "
                         f"{MAX_EXPM_NORM:g}; its exponential cannot be computed accurately (use "
                         "a smaller time step)")
    return _expm_scaled(a)


def _expm_scaled(a: np.ndarray) -> np.ndarray:
    """The Pade(13) scaling-and-squaring core of :func:`expm_batched`."""
    def norm1(x: np.ndarray) -> np.ndarray:
        return np.abs(x).sum(axis=1).max(axis=1)

    # scaling from d_k = ||A^k||^(1/k) (Al-Mohy & Higham 2009): for non-normal matrices such as
    # a stiff closed loop this is far below ||A||, and every squaring saved is accuracy kept.
    # Alone it can under-scale (the Pade error is bounded through |A|, not A): that is what the
    # correction _extra_squarings adds back, as in Al-Mohy & Higham's Algorithm 5.1.
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a4 @ a2
    d6, d8, d10 = (norm1(x) ** (1.0 / k) for x, k in ((a6, 6), (a4 @ a4, 8), (a4 @ a6, 10)))
    eta = np.minimum(np.maximum(d6, d8), np.maximum(d8, d10))
    eta = np.where(np.isfinite(eta), eta, norm1(a))  # powers overflowed: fall back to ||A||
    with np.errstate(divide="ignore"):
        squarings = np.maximum(0, np.ceil(np.log2(np.where(eta > 0, eta, 1.0) / _THETA13))).astype(int)
    squarings = squarings + _extra_squarings(a * (2.0 ** -squarings)[:, None, None])
    scale = (2.0 ** -squarings)[:, None, None]
    a, a2, a4, a6 = a * scale, a2 * scale ** 2, a4 * scale ** 4, a6 * scale ** 6
    b = _PADE13
    eye = np.eye(a.shape[1])
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2) + b[7] * a6 + b[5] * a4 + b[3] * a2 + b[1] * eye)
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 + b[0] * eye
    r = np.linalg.solve(v - u, v + u)
    for j in range(int(squarings.max(initial=0))):
        idx = np.flatnonzero(squarings > j)
        r[idx] = r[idx] @ r[idx]
    return r


def discretise(a: np.ndarray, b: np.ndarray, dt: float, hold: str = "foh") -> tuple[np.ndarray, ...]:
    """Exact discretisation of batched ``x' = A x + B w`` for piecewise-linear or -constant ``w``.

    Parameters
    ----------
    a : numpy.ndarray
        ``(m, N, N)`` (batch first: the internal layout).
    b : numpy.ndarray
        ``(m, N, k)``.
    dt : float
        Time step, finite and > 0.
    hold : {"foh", "zoh"}
        Inter-sample assumption.

    Returns
    -------
    phi, gamma0, gamma1 : numpy.ndarray
        ``x[j+1] = phi x[j] + gamma0 w[j] + gamma1 w[j+1]`` (``gamma1 = 0`` for ``"zoh"``).

    Raises
    ------
    TypeError
        If ``a``, ``b`` or ``dt`` is not real.
    ValueError
        On mismatched shapes, non-finite entries, ``dt <= 0`` or NaN, or an exponential that
        overflows.
    """
    a = real_array("a", a)
    b = real_array("b", b)
    if b.ndim != 3 or a.ndim != 3 or a.shape != (b.shape[0], b.shape[1], b.shape[1]):
        raise ValueError(f"a, b: expected shapes (m, N, N) and (m, N, k), got {a.shape} and {b.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError("a, b: contain NaN or inf")
    dt = check_real("dt", dt, positive=True)
    m, nx, k = b.shape
    if hold == "zoh":
        blk = np.zeros((m, nx + k, nx + k))
        blk[:, :nx, :nx], blk[:, :nx, nx:] = a * dt, b * dt
        e = expm_batched(blk)
        return e[:, :nx, :nx], e[:, :nx, nx:], np.zeros_like(b)
    if hold != "foh":
        raise ValueError(f"hold: expected 'foh' or 'zoh', got {hold!r}")
    # [[A dt, B dt, 0], [0, 0, I], [0, 0, 0]]: the last block carries the input slope
    blk = np.zeros((m, nx + 2 * k, nx + 2 * k))
    blk[:, :nx, :nx], blk[:, :nx, nx:nx + k] = a * dt, b * dt
    blk[:, nx:nx + k, nx + k:] = np.eye(k)
    e = expm_batched(blk)
    gamma1 = e[:, :nx, nx + k:]
    return e[:, :nx, :nx], e[:, :nx, nx:nx + k] - gamma1, gamma1


def double_step(phi: np.ndarray, gamma0: np.ndarray, gamma1: np.ndarray, hold: str = "foh",
                doublings: int = 1) -> tuple[np.ndarray, ...]:
    """The exact discretisation on the step ``2^doublings dt`` from the one on ``dt``.

    Two steps of ``dt`` with a linear input over ``[0, 2 dt]`` (its midpoint sample
    ``w_m = (w_0 + w_2) / 2``) are one step of ``2 dt``:
    ``x_2 = phi^2 x_0 + (phi g0 + h) w_0 + (g1 + h) w_2`` with ``h = (phi g1 + g0) / 2``
    (``"foh"``); ``x_2 = phi^2 x_0 + (phi g0 + g0) w_0`` for a constant input (``"zoh"``).
    This is what scaling and squaring does inside :func:`expm_batched` (the exponential on
    ``2 dt`` is the square of the one on ``dt``), so one matrix exponential serves every step
    ``dt, 2 dt, 4 dt, ...`` for about the cost of one matrix product per doubling instead of a
    whole exponential each.

    Parameters
    ----------
    phi, gamma0, gamma1 : numpy.ndarray
        :func:`discretise` on ``dt``: ``(m, N, N)``, ``(m, N, k)``, ``(m, N, k)``.
    hold : {"foh", "zoh"}
        The hold ``gamma0, gamma1`` were computed for.
    doublings : int
        Number of doublings (>= 0).

    Returns
    -------
    phi, gamma0, gamma1 : numpy.ndarray
        :func:`discretise` on ``2^doublings dt`` up to rounding.

    Raises
    ------
    ValueError
        On a bad ``hold`` or ``doublings``, or mismatched shapes.
    """
    if hold not in ("foh", "zoh"):
        raise ValueError(f"hold: expected 'foh' or 'zoh', got {hold!r}")
    if not (isinstance(doublings, (int, np.integer)) and doublings >= 0):
        raise ValueError(f"doublings: expected an integer >= 0, got {doublings!r}")
    phi, g0, g1 = (real_array(n, x) for n, x in (("phi", phi), ("gamma0", gamma0), ("gamma1", gamma1)))
    if not (phi.ndim == 3 and phi.shape[1] == phi.shape[2] and g0.shape == g1.shape
            and g0.shape[:2] == phi.shape[:2]):
        raise ValueError(f"phi, gamma0, gamma1: expected shapes (m, N, N), (m, N, k), (m, N, k), got "
                         f"{phi.shape}, {g0.shape}, {g1.shape}")
    for _ in range(int(doublings)):
        if hold == "foh":
            h = 0.5 * (phi @ g1 + g0)
            g0, g1 = phi @ g0 + h, g1 + h
        else:
            g0 = phi @ g0 + g0
        phi = phi @ phi
    return phi, g0, g1
