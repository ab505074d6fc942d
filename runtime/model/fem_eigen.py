"""The dense eigen-solver of the beam FEM, on the dimensionless mesh (paper Eq. 28-30).

Part of :mod:`trilayer.runtime.model.fem`: :func:`unit_eigen` solves ``K_hat v = lam M_hat(r) v``
of the ``n``-element clamped mesh with unit elements for every tip-mass ratio ``r`` at once.
For the point tip mass the eigenpairs come from the secular equation in the basis of the
unloaded modes (:mod:`trilayer.runtime.model.fem_secular`); otherwise from a batched ``eigh``
refined to full relative accuracy (:func:`_refine`). Large meshes asked for few modes go to
subspace iteration (:mod:`trilayer.runtime.model.fem_subspace`).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy

from trilayer.generated import beam_element
from trilayer.runtime.model import fem_secular, fem_subspace
from trilayer.runtime.model.fem_assembly import assemble_unchecked, curvature_factor

__all__ = ["unit_eigen"]


# With unit elements (EI = rho_a = ell = 1) and the rotation DOFs scaled by the element length
# (theta_hat = ell theta), K = EI / ell^3 D K_hat D and M = rho_a ell D M_hat(r) D,
# D = diag(1, 1/ell, 1, 1/ell, ...), r = tip_mass / (rho_a ell). K_hat is an integer matrix
# that depends on n only, shared by every member; the members differ by the scalar r alone
# and lambda = EI / (rho_a ell^4) lambda_hat. No product of the physical parameters is ever
# formed (EI = 1e300, rho_a = 1e-300 is fine) and the element matrices are exact.
#
# Flexibility form: K_hat = G^T W G with G the (square, clamped) element-curvature matrix
# (rows: mean curvature and curvature slope of each element, integer entries, lower triangular
# after ordering the DOFs (theta, w) per node) and W = diag(1, w_1, ...). H = G^-1 W^-1/2 is
# computed exactly (dyadic rationals) by forward substitution, so the flexibility matrix
# K_hat^-1 = H H^T carries no cancellation and the standard matrix B(r) = H^T M_hat(r) H =
# B0 + r h h^T has the low modes as its largest eigenvalues. Its eigenvectors at r = 0, refined
# on the pencil (K_hat, M0), are the unloaded modes of the secular form.


@dataclasses.dataclass(frozen=True)
class _Unit:
    """Dimensionless data of an ``n``-element clamped mesh shared by all members (read-only)."""

    n: int
    M0: numpy.ndarray          # (N, N) consistent mass, no tip mass
    H: numpy.ndarray           # (N, N) with H^T K_hat H = I
    T: numpy.ndarray           # (N, N) tip mass per unit r (Eq. 20): M_hat(r) = M0 + r T
    B0: numpy.ndarray          # (N, N) H^T M0 H
    B1: numpy.ndarray          # (N, N) H^T T H (rank one for a point mass)
    tip_dof: int | None        # T = e_j e_j^T (a point mass on DOF j), or None
    K: numpy.ndarray           # (N, N) K_hat (integer entries)
    Hinv: numpy.ndarray        # (N, N) H^-1 = W^1/2 G (or R^T)
    secular: fem_secular.SecularData | None = None   # unloaded modes, for a point tip mass


def _curvature_matrix(n: int) -> tuple[numpy.ndarray, numpy.ndarray, numpy.ndarray] | None:
    """Clamped curvature matrix ``G`` (2n, 2n), weights ``w`` (2n,) and the order ``perm``
    (``(theta, w)`` per node) in which ``G[:, perm]`` is lower triangular; None if the element
    stiffness has no exact curvature factor.
    """
    factor = curvature_factor()
    if factor is None:
        return None
    C, w = factor
    N = 2 * n + 2
    G = numpy.zeros((2 * n, N))
    rows = 2 * numpy.arange(n)
    for k in range(2):
        for a in range(4):
            G[rows + k, rows + a] = C[k, a]
    G = G[:, 2:]
    perm = numpy.arange(2 * n).reshape(n, 2)[:, ::-1].reshape(-1)
    if numpy.any(numpy.triu(G[:, perm], 1)) or not numpy.all(numpy.diagonal(G[:, perm])):
        return None
    return G, numpy.tile(w, n), perm


@functools.lru_cache(maxsize=16)
def _unit(n: int) -> _Unit:
    """The dense dimensionless data of an ``n``-element mesh (cached, read-only)."""
    import scipy.linalg

    Me = numpy.broadcast_to(beam_element.element_mass(1.0, 1.0), (4, 4))
    M0 = assemble_unchecked(numpy.broadcast_to(Me, (n, 4, 4)))[2:, 2:]
    Te = numpy.broadcast_to(beam_element.tip_mass_matrix(1.0, 1.0), (4, 4))
    T = assemble_unchecked((numpy.arange(n) == n - 1)[:, None, None] * Te)[2:, 2:]
    curvature = _curvature_matrix(n)
    if curvature is not None:
        G, w, perm = curvature
        Ginv = numpy.empty_like(G)
        Ginv[perm] = scipy.linalg.solve_triangular(G[:, perm], numpy.eye(2 * n), lower=True)
        H = Ginv / numpy.sqrt(w)
        Hinv = G * numpy.sqrt(w)[:, None]
        K = G.T @ (G * w[:, None])
    else:  # generic element: the Cholesky factor of the assembled stiffness
        Ke = numpy.broadcast_to(beam_element.element_stiffness(1.0, 1.0), (4, 4))
        K = assemble_unchecked(numpy.broadcast_to(Ke, (n, 4, 4)))[2:, 2:]
        R = numpy.linalg.cholesky(K)
        H = scipy.linalg.solve_triangular(R, numpy.eye(2 * n), lower=True).T
        Hinv = R.T
    B0, B1 = H.T @ M0 @ H, H.T @ T @ H
    B0, B1 = 0.5 * (B0 + B0.T), 0.5 * (B1 + B1.T)
    nonzero = numpy.argwhere(T)
    tip_dof = (int(nonzero[0, 0]) if len(nonzero) == 1 and nonzero[0, 0] == nonzero[0, 1]
               and T[tuple(nonzero[0])] == 1.0 else None)
    for a in (M0, H, T, B0, B1, K, Hinv):
        a.flags.writeable = False
    u = _Unit(n=n, M0=M0, H=H, T=T, B0=B0, B1=B1, tip_dof=tip_dof, K=K, Hinv=Hinv)
    if tip_dof is None:
        return u
    # the unloaded modes: x = H Q0 z with z the unit vectors (B0 = Q0 diag(d) Q0^T, descending
    # d: ascending lam), refined on the pencil (K_hat, M0)
    _, Q0 = numpy.linalg.eigh(B0)
    zero = numpy.zeros(1)
    lam0, V0, _ = _refine(u, H @ Q0, numpy.eye(2 * n)[None, :, ::-1], zero, 2 * n, max_passes=4)
    return dataclasses.replace(u, secular=fem_secular.secular_data(lam0[0], V0[0], tip_dof))


def unit_eigen(n: int, r: numpy.ndarray, n_modes: int) -> tuple[numpy.ndarray, numpy.ndarray]:
    """Lowest eigenpairs of the dimensionless clamped mesh, ``K_hat v = lam M_hat(r) v``.

    For a point tip mass (the generated element's) the eigenpairs come from the secular
    equation in the basis of the unloaded modes
    (:func:`trilayer.runtime.model.fem_secular.tip_mass_eigen`). Otherwise, in the flexibility
    form ``B(r) y = mu y`` (``B(r) = B0 + r B1``, the low modes its largest eigenvalues), a
    batched ``eigh`` whose vectors are refined by :func:`_refine` (Rayleigh quotients and
    first-order Ritz steps), or for a tip mass that dwarfs the beam the direct form. Either way
    every mode comes out to full relative accuracy, the high ones too (the eigenvalues of ``B``
    resolve them only to ``eps`` times its largest), and mass orthonormality holds to rounding.
    Meshes of at least :data:`~trilayer.runtime.model.fem_subspace.ITERATIVE_MIN_DOFS` DOFs
    asked for few modes go to subspace iteration.

    Parameters
    ----------
    n : int
        number of unit elements, >= 1.
    r : numpy.ndarray, shape (m,)
        tip-mass ratios ``tip_mass / (rho_a ell)``, finite and >= 0.
    n_modes : int
        number of modes, ``1 <= n_modes <= 2 n``.

    Returns
    -------
    lam : numpy.ndarray, shape (m, n_modes)
        ascending eigenvalues.
    V : numpy.ndarray, shape (m, 2 n, n_modes)
        ``V^T M_hat(r) V = 1``, the tip deflection of every mode >= 0.
    """
    if (2 * n >= fem_subspace.ITERATIVE_MIN_DOFS
            and 4 * max(2 * n_modes, n_modes + 8) <= 2 * n):
        banded = fem_subspace.banded_unit(n)
        if banded is not None:
            return fem_subspace.subspace_eigen(banded, r, n_modes)
    u = _unit(n)
    if u.tip_dof is not None and u.secular is not None:
        return fem_secular.tip_mass_eigen(u.secular, r, n_modes)
    lam, V, quality = _refine(u, u.H, _vectors_eigh(u, r), r, n_modes, max_passes=4)
    poor = ~(quality <= _REPAIR_LIMIT)
    if numpy.any(poor):      # a tip mass that dwarfs the beam: the direct form resolves it
        lam[poor], V[poor], _ = _refine(u, u.H, _vectors_direct(u, r[poor]), r[poor],
                                        n_modes, max_passes=4)
    return lam, V


#: Largest first-order repair accepted as final: the second-order rest is ``1e-16``.
_REPAIR_LIMIT = 1e-8


def _vectors_eigh(u: _Unit, r: numpy.ndarray) -> numpy.ndarray:
    """Coordinates ``y`` (descending ``mu``) of ``x = H y`` from a batched ``eigh`` of B(r)."""
    B = numpy.multiply(r[:, None, None], u.B1)
    B += u.B0
    return numpy.linalg.eigh(B)[1][:, :, ::-1]               # descending mu: ascending lam


def _vectors_direct(u: _Unit, r: numpy.ndarray) -> numpy.ndarray:
    """Coordinates ``H^-1 x`` of the eigenvectors of the direct form ``K_hat x = lam M_hat x``
    (batched ``eigh`` after the Cholesky reduction by ``M_hat(r)``), ascending ``lam``: the
    vectors are accurate where the flexibility form is not, for a tip mass far above the
    beam's (``eigh`` of ``B(r)`` then resolves the beam modes only to ``eps r``)."""
    M = numpy.multiply(r[:, None, None], u.T)
    M += u.M0
    d = 1.0 / numpy.sqrt(numpy.diagonal(M, axis1=-2, axis2=-1))          # Jacobi scaling
    Linv = numpy.linalg.inv(numpy.linalg.cholesky(M * d[:, :, None] * d[:, None, :]))
    S = Linv @ (u.K * d[:, :, None] * d[:, None, :]) @ numpy.swapaxes(Linv, -1, -2)
    _, Q = numpy.linalg.eigh(0.5 * (S + numpy.swapaxes(S, -1, -2)))
    return u.Hinv @ ((numpy.swapaxes(Linv, -1, -2) @ Q) * d[:, :, None])


def _refine(u: _Unit, basis: numpy.ndarray, Z: numpy.ndarray, r: numpy.ndarray, n_modes: int,
            max_passes: int
            ) -> tuple[numpy.ndarray, numpy.ndarray, numpy.ndarray]:
    """Rayleigh-Ritz refinement of approximate eigenvectors ``X = basis Z`` (m, N, N).

    ``basis`` has ``basis^T K_hat basis = 1`` (``H`` or ``H Q0``), so ``X^T K_hat X = Z^T Z``
    without any product with ``K_hat`` (whose quadratic form cancels for smooth vectors). In the basis ``X`` the pencil ``(A = Z^T Z, G = X^T M_hat X)``
    is diagonal up to small off-diagonal terms; with ``a = diag A``, ``b = diag G`` and
    ``lam = a / b`` the first-order correction ``Z (1 + C)``, ``C_jk = (A_jk - lam_k G_jk) /
    (b_j (lam_k - lam_j))`` (``j != k``), leaves errors of second order in the scaled size
    ``delta = max |C_jk| sqrt(b_j / b_k)``; the eigenvalues are the Rayleigh quotients of the
    corrected vectors (the mass norm changes by ``O(delta^2)`` only). Passes repeat (the error
    squares each time) until ``delta <= 1e-8`` or ``max_passes``. Returns ``lam``
    (m, n_modes), mass-normalised ``V`` (m, N, n_modes) with tip deflections >= 0, and
    ``delta`` of the last pass per member (NaN if the vectors were not finite).
    """
    N = Z.shape[-1]
    idx = numpy.arange(N)
    diagonal = (slice(None), idx, idx)
    for step in range(max_passes):
        last = step == max_passes - 1
        k = n_modes if last else N
        X = basis @ Z
        MX = u.M0 @ X                      # of the computed X: its Rayleigh quotients exactly
        if u.tip_dof is not None:
            MX[:, u.tip_dof, :] += r[:, None] * X[:, u.tip_dof, :]
        else:
            MX += r[:, None, None] * (u.T @ X)
        A = numpy.swapaxes(Z, -1, -2) @ Z
        G = numpy.swapaxes(X, -1, -2) @ MX[:, :, :k]          # (m, N, k)
        b = numpy.einsum("mik,mik->mk", X, MX)
        a = A[diagonal]
        lam = a / b
        cols = (slice(None), idx[:k], idx[:k])
        # (few large temporaries: each fresh 10^4 x 12 x 12 array costs its page faults)
        denominator = numpy.multiply(b[:, :, None], lam[:, None, :k])   # b_j lam_k - a_j
        denominator -= a[:, :, None]
        denominator[cols] = 1.0
        P = G
        P *= -lam[:, None, :k]
        P += A[:, :, :k]
        P /= denominator
        P[cols] = 0.0
        sb = numpy.sqrt(b)
        scaled = numpy.abs(P, out=denominator)
        scaled *= sb[:, :, None]
        scaled /= sb[:, None, :k]
        quality = scaled.max(axis=(1, 2))
        P[cols] = 1.0                                          # (1 + C)[:, :k]
        AP = A @ P
        AP *= P
        lam = AP.sum(axis=1) / b[:, :k]
        if last or not numpy.any(quality > _REPAIR_LIMIT):
            break
        Z = (Z @ P) / sb[:, None, :k]
    # V from the computed X, whose mass products G and b were formed: mass orthonormal to
    # rounding (recomputing basis @ (Z P) would add rounding inconsistent with them)
    V = X @ P[:, :, :n_modes]
    V *= (numpy.where(V[:, -2, :] < 0, -1.0, 1.0) / sb[:, :n_modes])[:, None, :]
    return lam[:, :n_modes], V, quality


# --------------------------------------------------------------------------------------------
# large meshes, few modes: subspace iteration with banded factors (O(n) memory)
