"""The modal model of the clamped-free beam: mode data, tip and deflection responses (Eq. 32-39).

Part of :mod:`trilayer.runtime.model.fem` (which builds :class:`BeamModel` and re-exports these
names). With modal damping ``2 zeta omega_j`` the deflection per unit actuation moment is the
modal sum ``sum_j phi_j(x) Qbar_j / (s^2 + 2 zeta_j omega_j s + omega_j^2)``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy
from numpy.typing import ArrayLike

from trilayer.runtime.model.fem_assembly import batch_axes_last, hermite_shape_functions
from trilayer.runtime.model.validation import check_nonnegative

__all__ = ["BeamModel", "modal_sum", "check_omega"]


def check_omega(omega: ArrayLike) -> numpy.ndarray:
    """Check angular frequencies: real, finite, >= 0, a scalar or 1-D array (rad/s).

    The model room's one rule for frequencies (:func:`trilayer.runtime.model.validation.check_nonnegative`),
    flattened to 1-D.

    Parameters
    ----------
    omega : array_like
        angular frequencies, rad/s.

    Returns
    -------
    numpy.ndarray, shape (n_omega,)

    Raises
    ------
    TypeError
        For complex, string or other non-real input.
    ValueError
        For negative, NaN or infinite values or more than one dimension.
    """
    w = check_nonnegative(omega, "omega")
    if w.ndim > 1:
        raise ValueError(f"omega must be a scalar or 1-D array, got shape {w.shape}")
    return numpy.atleast_1d(w)



@dataclasses.dataclass(frozen=True)
class BeamModel:
    """Modal model of the clamped-free trilayer beam (result of :func:`cantilever`).

    Mode and DOF axes come first, the batch axes (the broadcast shape of the parameters) last.

    Parameters
    ----------
    n_elements : int
        number of Hermite elements.
    EI, rho_a, length, tip_mass : numpy.ndarray, shape batch
        flexural rigidity (N m^2), mass per length (kg/m), beam length (m), tip mass (kg).
    omega : numpy.ndarray, shape (n_modes, *batch)
        natural angular frequencies, rad/s, ascending.
    shapes : numpy.ndarray, shape (2 n_elements, n_modes, *batch)
        mass-normalised mode shapes ``V`` over the free DOFs ``[w_1, theta_1, ..., w_n,
        theta_n]`` (``V^T M V = 1``, Eq. 29-30); the sign of each mode is fixed so that its tip
        deflection is >= 0.
    participation : numpy.ndarray, shape (n_modes, *batch)
        modal participation ``Qbar = V^T F`` of the unit actuation load (Eq. 36-38).
    damping_ratio : numpy.ndarray, shape (n_modes, *batch)
        modal damping ratio of every mode (Eq. 32).
    load : str
        ``"moment"`` (the actuation: a unit bending moment, element loads ``int N'' dx``) or
        ``"tip_force"`` (a unit transverse force on the tip).
    """

    n_elements: int
    EI: numpy.ndarray
    rho_a: numpy.ndarray
    length: numpy.ndarray
    tip_mass: numpy.ndarray
    omega: numpy.ndarray
    shapes: numpy.ndarray
    participation: numpy.ndarray
    damping_ratio: numpy.ndarray
    load: str = "moment"

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """Shape of the parameter batch."""
        return self.omega.shape[1:]

    @property
    def n_modes(self) -> int:
        """Number of modes kept."""
        return self.omega.shape[0]

    @property
    def frequencies(self) -> numpy.ndarray:
        """Natural frequencies in Hz, shape ``(n_modes, *batch)``."""
        return self.omega / (2 * math.pi)

    @property
    def tip_shape(self) -> numpy.ndarray:
        """Tip deflection ``phi_tip,j`` of every mass-normalised mode, ``(n_modes, *batch)``."""
        return self.shapes[-2]

    @property
    def residues(self) -> numpy.ndarray:
        """``phi_tip,j Qbar_j``, numerators of the modal sum of the tip response, 1/(kg m).

        Shape ``(n_modes, *batch)``.
        """
        return self.tip_shape * self.participation

    def tip_response(self, omega: ArrayLike) -> numpy.ndarray:
        """Tip deflection per unit actuation moment, ``y_tip(j omega) / T_a(j omega)``, m/(N m).

        Parameters
        ----------
        omega : array_like, shape (n_omega,)
            angular frequencies, rad/s, finite and >= 0.

        Returns
        -------
        numpy.ndarray of complex, shape (*batch, n_omega)
            frequency last (python-control's ``(..., n_omega)``).

        Raises
        ------
        ValueError
            For negative or non-finite ``omega``, or if an undamped mode is hit exactly.
        """
        w = check_omega(omega)
        return modal_sum(self.omega, self.damping_ratio, self.residues, w)

    def deflection_response(self, x: ArrayLike, omega: ArrayLike) -> numpy.ndarray:
        """Deflection at positions ``x`` per unit actuation moment (Eq. 38-39), m/(N m).

        ``y(x, s) / T_a(s) = sum_j phi_j(x) Qbar_j / (s^2 + 2 zeta_j omega_j s + omega_j^2)``
        with ``phi_j(x)`` interpolated by the Hermite functions (Eq. 39 for the last element).

        Parameters
        ----------
        x : array_like, shape (n_x,)
            positions from the root, m, in ``[0, L]``.
        omega : array_like, shape (n_omega,)
            rad/s, finite and >= 0.

        Returns
        -------
        numpy.ndarray of complex, shape (n_x, *batch, n_omega)
            position first, frequency last.
        """
        w = check_omega(omega)
        residues = numpy.swapaxes(self.shape_at(x), 0, 1) * self.participation[:, None]
        shape = residues.shape                                              # (m, n_x, *batch)
        return modal_sum(numpy.broadcast_to(self.omega[:, None], shape),
                         numpy.broadcast_to(self.damping_ratio[:, None], shape), residues, w)

    def shape_at(self, x: ArrayLike) -> numpy.ndarray:
        """Mode shapes at positions ``x`` along the beam, interpolated with the Hermite functions.

        Parameters
        ----------
        x : array_like, shape (n_x,)
            positions from the clamped root, m, in ``[0, L]`` for every batch member.

        Returns
        -------
        numpy.ndarray, shape (n_x, n_modes, *batch)
            deflection of each mass-normalised mode at ``x``.
        """
        x = numpy.atleast_1d(numpy.asarray(x, dtype=float))
        if x.ndim != 1:
            raise ValueError(f"x must be a 1-D array of positions, got shape {x.shape}")
        n = self.n_elements
        L = self.length[..., None]                                   # batch + (1,)
        shapes = numpy.moveaxis(self.shapes, (0, 1), (-2, -1))       # batch + (2n, n_modes)
        if numpy.any(x < 0) or numpy.any(x > L * (1 + 1e-12)) or not numpy.all(numpy.isfinite(x)):
            raise ValueError("x must lie in [0, L] (positions along the beam from the root)")
        ell = L / n
        u = numpy.clip(x / ell, 0, n)                                # element coordinate
        element = numpy.minimum(numpy.floor(u).astype(int), n - 1)   # batch + (n_x,)
        xi = u - element
        N = hermite_shape_functions(xi, numpy.broadcast_to(ell, xi.shape))  # (4,) + batch + (n_x,)
        # full nodal vectors with the clamped root (zeros) in front: batch + (2n + 2, n_modes)
        full = numpy.concatenate([numpy.zeros(self.batch_shape + (2, self.n_modes)), shapes],
                                 axis=-2)
        dof = 2 * element[..., None] + numpy.arange(4)               # batch + (n_x, 4)
        nodal = numpy.take_along_axis(full[..., None, :, :], dof[..., None], axis=-2)
        return batch_axes_last(numpy.einsum("a...x,...xam->...xm", N, nodal), 2)


def modal_sum(omega_n: numpy.ndarray, zeta: numpy.ndarray, residues: numpy.ndarray,
              omega: numpy.ndarray) -> numpy.ndarray:
    """Evaluate ``sum_j r_j / (omega_j^2 - omega^2 + 2 j zeta_j omega_j omega)``.

    Real arithmetic: with ``a = omega_j^2 - omega^2``, ``b = 2 zeta_j omega_j omega`` and
    ``q = 1 / (a^2 + b^2)``, ``r / (a + jb) = r q (a - jb)``, so
    ``Re = sum (r omega_j^2) q - omega^2 sum r q`` and ``Im = -omega sum (2 zeta_j omega_j r) q``:
    one reciprocal per entry and a batched matrix product for the three sums over modes.

    Parameters
    ----------
    omega_n : numpy.ndarray, shape (n_modes, *batch)
        natural angular frequencies, rad/s.
    zeta : numpy.ndarray, shape (n_modes, *batch)
        modal damping ratios.
    residues : numpy.ndarray, shape (n_modes, *batch)
        modal residues ``r_j``.
    omega : numpy.ndarray, shape (n_omega,)
        checked angular frequencies.

    Returns
    -------
    numpy.ndarray of complex, shape (*batch, n_omega)
        the sum over modes, frequency last.
    """
    omega_n, zeta, residues = (numpy.moveaxis(a, 0, -1) for a in (omega_n, zeta, residues))
    wn = omega_n[..., None, :]
    w2 = (omega * omega)[:, None]
    two_zw = 2.0 * zeta[..., None, :] * wn
    q = wn * wn - w2
    q *= q
    q += two_zw * two_zw * w2
    if numpy.any(q == 0):
        raise ValueError("omega coincides with a natural frequency of an undamped mode "
                         "(damping_ratio = 0): the response is infinite there")
    numpy.reciprocal(q, out=q)
    weights = numpy.stack([residues * omega_n * omega_n, residues,
                           residues * 2.0 * zeta * omega_n], axis=-1)      # batch + (m, 3)
    sums = q @ weights                                                    # batch + (n_omega, 3)
    out = numpy.empty(sums.shape[:-1], dtype=complex)
    out.real = sums[..., 0] - (omega * omega) * sums[..., 1]
    out.imag = -omega * sums[..., 2]
    return out
