"""Large meshes, few modes: subspace iteration on banded factors, O(n_elements) memory.

Part of :mod:`trilayer.runtime.model.fem` (the dense solver
:func:`trilayer.runtime.model.fem_eigen.unit_eigen` dispatches here), on the same
dimensionless mesh: the flexibility ``K_hat^-1`` applied by two banded triangular solves with
the exact curvature factor, the mass matrix in band form.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy

from trilayer.generated import beam_element
from trilayer.runtime.model.fem_assembly import assemble_banded_unchecked, curvature_factor

__all__ = ["banded_unit", "subspace_eigen", "ITERATIVE_MIN_DOFS"]


#: Below this many DOFs (or when many modes are asked for) the dense solver is used.
ITERATIVE_MIN_DOFS = 256


@dataclasses.dataclass(frozen=True)
class _BandedUnit:
    """Banded dimensionless data of an ``n``-element clamped mesh (read-only)."""

    n: int
    G_band: numpy.ndarray      # (4, N) LAPACK lower band of G[:, perm] (lower triangular)
    perm: numpy.ndarray        # (N,) DOF order (theta, w) per node
    w: numpy.ndarray           # (N,) row weights, K_hat = G^T diag(w) G
    M_band: numpy.ndarray      # (4, N) lower band of M0
    tip_dof: int


@functools.lru_cache(maxsize=16)
def banded_unit(n: int) -> _BandedUnit | None:
    """The banded data of an ``n``-element mesh (cached, read-only), or None.

    None if the element has no exact curvature factor or the tip mass is not a point mass on
    one DOF (the dense solver then handles every mesh).

    Parameters
    ----------
    n : int
        number of unit elements.

    Returns
    -------
    _BandedUnit or None
    """
    factor = curvature_factor()
    T = beam_element.tip_mass_matrix(1.0, 1.0)
    if factor is None or numpy.count_nonzero(T) != 1 or T[2, 2] != 1.0:
        return None
    C, w = factor
    N = 2 * n
    e = numpy.arange(n)
    G_band = numpy.zeros((4, N))
    for k in range(2):
        for a in range(4):
            if C[k, a] == 0:
                continue
            old = 2 * e - 2 + a                       # clamped DOF (w, theta order)
            new = old + 1 - 2 * (old % 2)             # (theta, w) order
            offset = 2 * e + k - new
            keep = old >= 0
            if numpy.any((offset[keep] < 0) | (offset[keep] > 3)):
                return None
            G_band[offset[keep], new[keep]] = C[k, a]
    if not numpy.all(G_band[0]):
        return None
    Me = numpy.broadcast_to(beam_element.element_mass(1.0, 1.0), (n, 4, 4))
    M_band = assemble_banded_unchecked(Me)[:, 2:]
    perm = numpy.arange(N).reshape(n, 2)[:, ::-1].reshape(-1)
    weights = numpy.tile(w, n)
    for a in (G_band, perm, weights, M_band):
        a.flags.writeable = False
    return _BandedUnit(n=n, G_band=G_band, perm=perm, w=weights, M_band=M_band,
                       tip_dof=N - 2)


def _banded_mass(u: _BandedUnit, r: numpy.ndarray, X: numpy.ndarray) -> numpy.ndarray:
    """``M_hat(r) X`` for ``X`` of shape (N, m, p), ``r`` (m,)."""
    band = u.M_band[:, :, None, None]
    Y = band[0] * X
    for k in range(1, 4):
        Y[k:] += band[k, :-k] * X[:-k]
        Y[:-k] += band[k, :-k] * X[k:]
    Y[u.tip_dof] += r[:, None] * X[u.tip_dof]
    return Y


def _banded_flexibility(u: _BandedUnit, B: numpy.ndarray) -> numpy.ndarray:
    """``K_hat^-1 B = G^-1 W^-1 G^-T B`` for ``B`` of shape (N, K): two banded triangular
    solves (the factor is exact; no cancellation)."""
    import scipy.linalg.lapack

    t, info = scipy.linalg.lapack.dtbtrs(u.G_band, B[u.perm], uplo="L", trans="T")
    t /= u.w[:, None]
    y, info2 = scipy.linalg.lapack.dtbtrs(u.G_band, t, uplo="L", trans="N")
    if info or info2:
        raise numpy.linalg.LinAlgError("singular curvature matrix")  # pragma: no cover
    x = numpy.empty_like(y)
    x[u.perm] = y
    return x


def subspace_eigen(u: _BandedUnit, r: numpy.ndarray, n_modes: int
                   ) -> tuple[numpy.ndarray, numpy.ndarray]:
    """Lowest ``n_modes`` eigenpairs by subspace iteration, all members at once.

    ``Y = K_hat^-1 M_hat(r) X`` on a block of ``p = max(2 n_modes, n_modes + 8)`` vectors,
    then Rayleigh-Ritz with ``Y^T K_hat Y = Y^T M_hat X`` (no product with ``K_hat``, whose
    quadratic form cancels for smooth vectors) and ``Y^T M_hat Y``. The error of mode ``k``
    falls by ``lam_k / lam_(p+1)`` per step; the iteration runs until the eigenvalues settle
    to rounding, then as many steps again (the vectors converge at half the rate).

    Parameters
    ----------
    u : _BandedUnit
        the mesh's banded data (:func:`banded_unit`).
    r : numpy.ndarray, shape (m,)
        tip-mass ratios, >= 0.
    n_modes : int
        number of modes.

    Returns
    -------
    lam : numpy.ndarray, shape (m, n_modes)
        ascending eigenvalues.
    V : numpy.ndarray, shape (m, 2 n, n_modes)
        mass-normalised modes, tip deflection >= 0.
    """
    N, m = 2 * u.n, r.size
    p = min(N, max(2 * n_modes, n_modes + 8))
    xi = numpy.arange(1, u.n + 1) / u.n
    a = (numpy.arange(1, p + 1) - 0.5) * math.pi
    X = numpy.empty((N, m, p))
    X[0::2] = (1.0 - numpy.cos(xi[:, None] * a))[:, None, :]
    X[1::2] = (a * numpy.sin(xi[:, None] * a) / u.n)[:, None, :]
    previous, settled, step, max_steps = None, None, 0, 200
    while True:
        step += 1
        MX = _banded_mass(u, r, X)
        Y = _banded_flexibility(u, MX.reshape(N, m * p)).reshape(N, m, p)
        MY = _banded_mass(u, r, Y)
        A = numpy.einsum("imp,imq->mpq", Y, MX)
        B = numpy.einsum("imp,imq->mpq", Y, MY)
        A = 0.5 * (A + numpy.swapaxes(A, -1, -2))
        s = 1.0 / numpy.sqrt(numpy.diagonal(B, axis1=-2, axis2=-1))     # Jacobi scaling
        A *= s[:, :, None] * s[:, None, :]
        B *= s[:, :, None] * s[:, None, :]
        Linv = numpy.linalg.inv(numpy.linalg.cholesky(B))
        S = Linv @ A @ numpy.swapaxes(Linv, -1, -2)
        _, Q = numpy.linalg.eigh(0.5 * (S + numpy.swapaxes(S, -1, -2)))
        Zs = numpy.swapaxes(Linv, -1, -2) @ Q
        # eigenvalues as Rayleigh quotients of the Ritz vectors: eigh resolves the small
        # ones only to eps times the largest of the block
        lam = (numpy.einsum("mpk,mpk->mk", Zs, A @ Zs)
               / numpy.einsum("mpk,mpk->mk", Zs, B @ Zs))
        Z = Zs * s[:, :, None]
        X = numpy.einsum("imp,mpq->imq", Y, Z)
        if previous is not None and settled is None and numpy.all(
                numpy.abs(lam[:, :n_modes] - previous) <= 8 * numpy.finfo(float).eps
                * lam[:, :n_modes]):
            settled = step
        if settled is not None and step >= 2 * settled:
            break
        if step >= max_steps:
            raise numpy.linalg.LinAlgError(  # pragma: no cover
                f"subspace iteration did not converge in {max_steps} steps")
        previous = lam[:, :n_modes]
    V = numpy.moveaxis(X[:, :, :n_modes], 0, 1)                          # (m, N, n_modes)
    V *= numpy.where(V[:, -2:-1, :] < 0, -1.0, 1.0)
    return lam[:, :n_modes], V
