"""Eigenpairs of a beam with a point tip mass from its unloaded modes: the secular equation.

A point mass ``r`` on one DOF ``t`` is a rank-one update of the mass matrix, ``M(r) = M0 + r e_t
e_t^T``. In the basis of the unloaded, mass-normalised modes ``V0`` (``K V0 = M0 V0 diag(P)``,
``P`` ascending) the problem is ``diag(P) y = lam (1 + r g g^T) y`` with ``g = V0[t]``, the
modes' tip deflections. Its eigenvectors are known in closed form,
``y_j = g_j / (P_j - lam)`` (tip deflection ``g^T y = 1 / (r lam)``, mass norm ``f'(lam)``), and
its eigenvalues are the roots of the *secular equation*

    f(lam) = -(1/r) / lam + sum_j g_j^2 / (P_j - lam) = 0,

one in each interval between consecutive poles ``0 < P_0 < P_1 < ...`` (the pole at 0 carries
the weight ``1/r``; the roots interlace with the unloaded eigenvalues: a mass lowers every
frequency). Every term is increasing in ``lam``, so each root is bracketed and unique.

The roots are found for all members and modes at once by the iteration of Bunch, Nielsen and
Sorensen (1978) in the form of LAPACK's ``dlaed4``: the origin is moved to the nearer pole of
each interval (``lam = pole + tau``, distances to the poles formed from exact differences, so
``tau`` and every ``P_j - lam`` come out to full *relative* accuracy), and each step solves a
model in which the sums over the poles below and above are each replaced by one pole at the
interval's end matching value and slope (quadratic convergence); a step leaving the bracket is
replaced by bisection. Iteration stops when ``|f|`` is at the rounding level of its terms. The
eigenvalues then carry full relative accuracy, the high modes too (a dense solver resolves them
only to ``eps`` times the largest), and the vectors are orthogonal to rounding.

Array layout inside: ``(mode, pole, member)``, members last (numpy's fast axis).
"""

from __future__ import annotations

import dataclasses

import numpy

__all__ = ["SecularData", "secular_data", "tip_mass_eigen"]

_EPS = float(numpy.finfo(float).eps)


@dataclasses.dataclass(frozen=True)
class SecularData:
    """What the secular solution shares across members (read-only arrays).

    Parameters
    ----------
    poles : numpy.ndarray, shape (N,)
        unloaded eigenvalues ``P``, strictly ascending, > 0.
    weights : numpy.ndarray, shape (N,)
        ``g^2``, squared tip deflections of the unloaded mass-normalised modes, > 0.
    modes : numpy.ndarray, shape (n_dof, N)
        the unloaded mass-normalised modes ``V0``, signed so that ``g = V0[tip_dof] > 0``.
    tip_dof : int
        the DOF carrying the point mass.
    r_small : float
        below this mass the first-order solution is exact to rounding.
    """

    poles: numpy.ndarray
    weights: numpy.ndarray
    modes: numpy.ndarray
    tip_dof: int
    r_small: float


def secular_data(poles: numpy.ndarray, modes: numpy.ndarray, tip_dof: int) -> SecularData | None:
    """Shared data of :func:`tip_mass_eigen`, or None where the secular form does not apply.

    It applies when the unloaded eigenvalues are distinct and positive and every mode moves the
    tip (``g_j != 0``); otherwise a pole would have to be deflated, and None tells the caller
    to use a dense solver.

    Parameters
    ----------
    poles : numpy.ndarray, shape (N,)
        unloaded eigenvalues, ascending.
    modes : numpy.ndarray, shape (n_dof, N)
        unloaded modes, mass-normalised (``V0^T M0 V0 = 1``).
    tip_dof : int
        DOF of the point mass.

    Returns
    -------
    SecularData or None
    """
    P = numpy.array(poles, dtype=float)
    V0 = numpy.array(modes, dtype=float)
    V0 *= numpy.where(V0[tip_dof] < 0, -1.0, 1.0)                  # tip deflections >= 0
    g = V0[tip_dof]
    w = g * g
    scale = numpy.abs(V0).max(axis=0)
    if (P.ndim != 1 or V0.shape[1:] != P.shape or not numpy.all(numpy.isfinite(P))
            or P[0] <= 0 or numpy.any(numpy.diff(P) <= 8 * _EPS * P[1:])
            or numpy.any(numpy.abs(g) <= 1e-8 * scale)):
        return None
    # first-order vector corrections r P_i g_i g_j / (P_j - P_i) stay below rounding for r < r_small
    with numpy.errstate(divide="ignore"):
        coupling = numpy.abs(P[:, None] * g[:, None] * g[None, :] / (P[None, :] - P[:, None]))
    numpy.fill_diagonal(coupling, 0.0)
    r_small = 1e-3 * _EPS / max(float(coupling.max()), float(w.max()))
    for a in (P, w, V0):
        a.flags.writeable = False
    return SecularData(poles=P, weights=w, modes=V0, tip_dof=int(tip_dof), r_small=r_small)


def tip_mass_eigen(data: SecularData, r: numpy.ndarray, n_modes: int
                   ) -> tuple[numpy.ndarray, numpy.ndarray]:
    """Lowest ``n_modes`` eigenpairs of ``K x = lam (M0 + r e_t e_t^T) x`` for every ``r``.

    Parameters
    ----------
    data : SecularData
        the unloaded modes (:func:`secular_data`).
    r : numpy.ndarray, shape (m,)
        point masses, finite and >= 0 (in the units of ``M0``).
    n_modes : int
        number of modes, ``1 <= n_modes <= N``.

    Returns
    -------
    lam : numpy.ndarray, shape (m, n_modes)
        ascending eigenvalues, each to full relative accuracy.
    V : numpy.ndarray, shape (m, n_dof, n_modes)
        mass-normalised modes (``V^T M(r) V = 1``), tip deflection > 0. Checked against
        mpmath up to ``r = 1e100``; beyond ``r ~ 1e300`` the tip-mass mode's eigenvalue leaves
        float64 and the entries come out inf or NaN (the caller checks them).
    """
    r = numpy.asarray(r, dtype=float).reshape(-1)
    P, V0 = data.poles, data.modes
    small = r <= data.r_small
    heavy = r[~small]
    lam_h = numpy.empty((heavy.size, n_modes))
    V_h = numpy.empty((heavy.size, V0.shape[0], n_modes))
    size = max(1, _BLOCK_ENTRIES // (n_modes * max(P.size, V0.shape[0])))
    work = _Work(n_modes, P.size, V0.shape[0], min(heavy.size, size))
    for start in range(0, heavy.size, size):        # blocks that stay in cache, buffers reused
        block = slice(start, start + size)
        with numpy.errstate(over="ignore", divide="ignore", invalid="ignore"):
            lam_b, V_b = _solve(data, heavy[block], n_modes, work)   # (r > ~1e300: inf, NaN)
        lam_h[block] = lam_b.T
        V_h[block] = numpy.transpose(V_b, (2, 1, 0))
    if not numpy.any(small):
        return lam_h, V_h
    lam = numpy.empty((r.size, n_modes))
    V = numpy.empty((r.size, V0.shape[0], n_modes))
    lam[~small], V[~small] = lam_h, V_h
    # y = e_i is exact to rounding; lam is its Rayleigh quotient, the mass norm 1 + r g_i^2
    stretch = 1.0 + r[small, None] * data.weights[:n_modes]
    lam[small] = P[:n_modes] / stretch
    V[small] = V0[None, :, :n_modes] / numpy.sqrt(stretch)[:, None, :]
    return lam, V


#: Entries of a block's (modes, poles, members) arrays: ~1.2 MB each (1024 members of 12 DOFs).
_BLOCK_ENTRIES = 1024 * 144


class _Work:
    """Reused buffers of one block: fresh multi-megabyte arrays cost their page faults."""

    def __init__(self, n_modes: int, n_poles: int, n_dof: int, size: int) -> None:
        self.shape = (n_modes, n_poles, n_dof)
        self.buffers = [numpy.empty(n_modes * max(n_poles, n_dof) * size) for _ in range(4)]

    def get(self, i: int, rows: int, m: int) -> numpy.ndarray:
        """Buffer ``i`` as a contiguous ``(n_modes, rows, m)`` array."""
        return self.buffers[i][:self.shape[0] * rows * m].reshape(self.shape[0], rows, m)


def _model_root(C: numpy.ndarray, s1: numpy.ndarray, s2: numpy.ndarray, q1: numpy.ndarray,
                q2: numpy.ndarray) -> numpy.ndarray:
    """Root in ``(q1, q2)`` of ``C + s1 / (q1 - t) + s2 / (q2 - t)`` (``s1, s2 > 0``, one of
    ``q1, q2`` zero): of the quadratic ``C t^2 - B t + c0``, the form ``2 c0 / (B + sqrt(B^2
    - 4 C c0))`` picks it for either sign of ``C`` without cancellation."""
    B = s1 + s2
    B += C * (q1 + q2)
    c0 = s1 * q2
    c0 += s2 * q1
    disc = B * B
    disc -= 4.0 * C * c0
    numpy.maximum(disc, 0.0, out=disc)
    numpy.sqrt(disc, out=disc)
    disc += B
    c0 *= 2.0
    c0 /= disc
    return c0


def _solve(data: SecularData, r: numpy.ndarray, n_modes: int, work: _Work
           ) -> tuple[numpy.ndarray, numpy.ndarray]:
    """:func:`tip_mass_eigen` of one block, ``r > r_small``: ``lam (n_modes, m)`` and
    ``V (n_modes, n_dof, m)`` (a view of a work buffer)."""
    P, w, N, m = data.poles, data.weights, data.poles.size, r.size
    nr = n_modes
    w0 = 1.0 / r                                                         # pole 0 weight (m,)
    lo = numpy.concatenate([[0.0], P[:nr - 1]])[:, None]                 # interval of root i
    hi = P[:nr, None]
    below = numpy.arange(N)[None, :] < numpy.arange(nr)[:, None]         # poles below root i
    split = numpy.stack([below * w, ~below * w], axis=1)                 # (nr, 2, N)
    # start: one model step from the interval's midpoint, where the pole sums are shared
    mid = 0.5 * (lo + hi)
    terms = w / (P - mid)                                                # (nr, N)
    psi = (terms * below).sum(-1)[:, None] - w0 / mid
    phi = (terms * ~below).sum(-1)[:, None]
    dpsi = (terms / (P - mid) * below).sum(-1)[:, None] + w0 / (mid * mid)
    dphi = (terms / (P - mid) * ~below).sum(-1)[:, None]
    left = (psi + phi) > 0                                               # root below mid
    origin = numpy.where(left, lo, hi)                                   # nearer pole
    q1, q2 = lo - origin, hi - origin                                    # its ends, local
    # bracket of tau: the nearer half, widened past mid by more than the rounding of f(mid)
    half = 0.5 * (hi - lo)
    t_lo = numpy.where(left, 0.0, -(1 + 1e-9) * half)
    t_hi = numpy.where(left, (1 + 1e-9) * half, 0.0)
    tau = _step(psi, phi, dpsi, dphi, q1, q2, mid - origin)
    tau = _bisect_outside(tau, t_lo, t_hi)
    D = numpy.subtract(P[None, :, None], origin[:, None, :], out=work.get(0, N, m))  # exact
    inv, inv2 = work.get(1, N, m), work.get(2, N, m)
    done = numpy.zeros(tau.shape, dtype=bool)
    for _ in range(100):
        numpy.subtract(D, tau[:, None, :], out=inv)
        numpy.divide(1.0, inv, out=inv)
        S = split @ inv                                                  # (nr, 2, m)
        numpy.multiply(inv, inv, out=inv2)
        dS = split @ inv2
        lam = origin + tau
        t0 = w0 / lam
        psi = S[:, 0] - t0
        phi = S[:, 1]
        dpsi = dS[:, 0] + t0 / lam
        dphi = dS[:, 1]
        f = psi + phi
        done |= numpy.abs(f) <= 8 * _EPS * (phi - psi)
        if done.all():
            break
        positive = f > 0
        t_hi = numpy.where(positive, tau, t_hi)                # (exact: no blend arithmetic)
        t_lo = numpy.where(positive, t_lo, tau)
        new = _bisect_outside(_step(psi, phi, dpsi, dphi, q1, q2, tau), t_lo, t_hi)
        step = new - tau
        stalled = numpy.abs(step) <= 2 * _EPS * numpy.abs(tau)     # below rounding: keep tau
        done |= stalled
        step *= ~done
        tau = tau + step
    else:  # pragma: no cover - quadratic steps (a step leaving the bracket bisects it)
        raise numpy.linalg.LinAlgError("the secular equation did not converge")
    # vectors y_j = g_j / (P_j - lam), tip deflection 1 / (r lam), mass norm f'(lam)
    slope = dS[:, 0] + dS[:, 1] + t0 / lam
    norm = 1.0 / numpy.sqrt(slope)                                       # (nr, m)
    V = numpy.matmul(data.modes * data.modes[data.tip_dof], inv,
                     out=work.get(3, data.modes.shape[0], m))              # (nr, n_dof, m)
    V *= norm[:, None, :]
    V[:, data.tip_dof, :] = norm / (r * lam)           # g^T y without its cancellation
    return lam, V


def _step(psi: numpy.ndarray, phi: numpy.ndarray, dpsi: numpy.ndarray, dphi: numpy.ndarray,
          q1: numpy.ndarray, q2: numpy.ndarray, tau: numpy.ndarray) -> numpy.ndarray:
    """Next ``tau``: ``psi`` and ``phi`` each replaced by one pole at the interval's end
    (``q1``, ``q2``) matching value and slope at ``tau``."""
    dlo = q1 - tau
    dhi = q2 - tau
    s1 = dpsi * dlo * dlo
    s2 = dphi * dhi * dhi
    C = psi - dpsi * dlo
    C += phi
    C -= dphi * dhi
    return _model_root(C, s1, s2, q1, q2)


def _bisect_outside(tau: numpy.ndarray, t_lo: numpy.ndarray, t_hi: numpy.ndarray) -> numpy.ndarray:
    """``tau`` where strictly inside ``(t_lo, t_hi)``, else the bracket's midpoint."""
    bad = ~((tau > t_lo) & (tau < t_hi))
    if numpy.any(bad):
        tau[bad] = 0.5 * (t_lo[bad] + t_hi[bad])
    return tau
