"""Finite element model of the trilayer cantilever (paper Sec. 3.3, Eq. 17-39).

The beam is cut into ``n`` equal Hermite cubic elements whose matrices come from
:mod:`trilayer.generated.beam_element`. The global matrices are assembled in O(n) (each local
entry added to the strided diagonal it occupies, dense or banded), the clamped root is removed
(first two DOFs), the tip mass is added to the last deflection DOF (Eq. 20), and the
generalised symmetric eigenproblem ``K V = M V Lambda`` (Eq. 28) is solved for mass-normalised
modes (Eq. 29-30) on the dimensionless mesh (unit elements: an exact integer stiffness shared by
every member; :mod:`~trilayer.runtime.model.fem_eigen`): for the point tip mass from the secular
equation in the basis of the unloaded modes (:mod:`~trilayer.runtime.model.fem_secular`), else
by a batched dense solver, or for large meshes and few modes by subspace iteration on banded
factors in O(n) memory (:mod:`~trilayer.runtime.model.fem_subspace`). With modal damping
``2 zeta omega_j`` (Eq. 32-37) the tip deflection per unit actuation moment is (Eq. 38-39)::

    y_tip(s) / T_a(s) = sum_j  phi_tip,j Qbar_j / (s^2 + 2 zeta_j omega_j s + omega_j^2),

with ``Qbar = V^T F`` the modal participation of the assembled moment load ``F``.

Array conventions: every parameter (``EI``, ``rho_a``, ``length``, ``tip_mass``) broadcasts to
a *batch* shape. Batch axes come last, after the matrix, DOF and mode axes (as scikit-fem's
``(n, n, n_elements)`` and the generated element matrices ``(4, 4, *batch)``), e.g.
:func:`natural_frequencies` returns ``(n_modes, *batch)`` and :func:`system_matrices`
``(2 n, 2 n, *batch)``; a frequency axis is always the very last one (python-control's
``(..., n_omega)``): :meth:`BeamModel.tip_response` returns ``(*batch, n_omega)``. Internally
the batch axes are moved to the front so that :mod:`numpy.linalg` works on stacks of matrices.

Free DOFs after clamping, in order: ``[w_1, theta_1, w_2, theta_2, ..., w_n, theta_n]`` (node 1 is
the first node after the root, node ``n`` the tip); ``theta`` is the slope ``dw/dx``.

Modules: this one (parameters in, :class:`BeamModel` out),
:mod:`~trilayer.runtime.model.fem_assembly` (elements, assembly),
:mod:`~trilayer.runtime.model.fem_modal` (the modal model and its responses) and the three
solver modules above; every public name is importable from here.

The paper's Tables 4 and 5 are compared with this model in
:mod:`trilayer.runtime.paper.mechanics_check`; convergence studies are in
:mod:`trilayer.runtime.model.convergence`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy
from numpy.typing import ArrayLike

from trilayer.generated import beam_element
from trilayer.runtime.model.fem_assembly import (assemble_unchecked, assemble_vector_unchecked, batch_axes_last,
                                                 matrix_axes_last, check_count, check_positive,
                                                 assemble, assemble_banded, assemble_vector,
                                                 hermite_shape_functions, scatter_matrix)
from trilayer.runtime.model.fem_eigen import unit_eigen
from trilayer.runtime.model.fem_modal import BeamModel, check_omega, modal_sum

__all__ = [
    "BeamModel", "cantilever", "from_parameters", "natural_frequencies", "system_matrices",
    "modal_sum", "check_omega", "hermite_shape_functions", "scatter_matrix", "assemble",
    "assemble_banded", "assemble_vector",
]

#: Loads of the modal model: a unit bending moment uniform along the beam (the actuation,
#: element vectors ``int N'' dx``), or a unit transverse force on the tip deflection DOF.
_LOADS = ("moment", "tip_force")


def _batch_shape(**arrays: numpy.ndarray) -> tuple[int, ...]:
    """Broadcast shape of the parameter arrays, or a ValueError naming them and their shapes."""
    try:
        return numpy.broadcast_shapes(*(a.shape for a in arrays.values()))
    except ValueError:
        shapes = ", ".join(f"{name} {a.shape}" for name, a in arrays.items())
        raise ValueError(f"the parameter arrays do not broadcast together: {shapes}") from None


def _eigen(EI: numpy.ndarray, rho_a: numpy.ndarray, length: numpy.ndarray, n: int,
           tip_mass: numpy.ndarray, n_modes: int) -> tuple[numpy.ndarray, numpy.ndarray]:
    """Natural angular frequencies ``(*batch, n_modes)`` and mass-normalised, sign-fixed mode
    shapes ``(*batch, 2 n, n_modes)`` of checked parameters, batch axes first.

    The members differ in the dimensionless problem only by ``r = tip_mass / (rho_a ell)``:
    it is solved once per distinct ``r`` (:func:`~trilayer.runtime.model.fem_eigen.unit_eigen`),
    then scaled.
    """
    ell = length / n
    with numpy.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
        r = numpy.where(tip_mass == 0, 0.0, tip_mass / rho_a / ell)
        omega_scale = numpy.sqrt(EI) / numpy.sqrt(rho_a) / ell / ell     # sqrt(EI/(rho_a ell^4))
        w_scale = 1.0 / (numpy.sqrt(rho_a) * numpy.sqrt(ell))             # 1 / sqrt(rho_a ell)
        theta_scale = w_scale / ell
    _check_scale("tip_mass / (rho_a * length / n_elements)", r, EI, rho_a, length, tip_mass)
    for name, s in (("sqrt(EI / rho_a) / (length / n_elements)**2", omega_scale),
                    ("1 / sqrt(rho_a * length / n_elements)", w_scale),
                    ("1 / sqrt(rho_a * length / n_elements) / (length / n_elements)",
                     theta_scale)):
        _check_scale(name, s, EI, rho_a, length, tip_mass, positive=True)
    flat = r.reshape(-1)
    distinct, inverse = numpy.unique(flat, return_inverse=True)
    if 2 * distinct.size <= flat.size:
        lam, V = unit_eigen(n, distinct, n_modes)
        lam, V = lam[inverse.reshape(-1)], V[inverse.reshape(-1)]
    else:
        lam, V = unit_eigen(n, flat, n_modes)
    lam = lam.reshape(r.shape + lam.shape[1:])
    V = V.reshape(r.shape + V.shape[1:])
    if not numpy.all(lam > 0):                                   # NaN included
        raise ValueError(
            f"an eigenvalue is not positive and finite: the stiffness matrix is not positive "
            f"definite (check EI, rho_a, length) or the tip mass ratio tip_mass / (rho_a * "
            f"length / n_elements) = {float(r.max()):.3g} is beyond what float64 resolves "
            f"(~1e300)")
    with numpy.errstate(over="ignore", invalid="ignore"):
        omega = numpy.sqrt(lam) * omega_scale[..., None]
        dof = numpy.stack([w_scale, theta_scale], axis=-1)                  # (..., 2)
        dof = numpy.broadcast_to(dof[..., None, :], dof.shape[:-1] + (n, 2))
        V *= dof.reshape(dof.shape[:-2] + (2 * n, 1))              # V is fresh: in place
    if not (numpy.all(numpy.isfinite(omega)) and numpy.all(numpy.isfinite(V))):
        raise ValueError(
            f"the natural frequencies or mode shapes overflow float64 (largest dimensionless "
            f"eigenvalue {float(lam.max()):.3g} of {n} element(s)): for EI={_first(EI)!r}, "
            f"rho_a={_first(rho_a)!r}, length={_first(length)!r}, tip_mass={_first(tip_mass)!r} "
            f"the usable range is sqrt(EI / rho_a) / (length / n_elements)**2 < "
            f"{numpy.finfo(float).max / math.sqrt(float(lam.max())):.3g} 1/s")
    return omega, V


def _first(a: numpy.ndarray) -> float:
    """A representative (the largest) value of a parameter array, for messages."""
    return float(numpy.max(a))


def _check_scale(name: str, value: numpy.ndarray, EI: numpy.ndarray, rho_a: numpy.ndarray,
                 length: numpy.ndarray, tip_mass: numpy.ndarray, positive: bool = False) -> None:
    """ValueError naming a derived scale that over- or underflows float64, with the inputs."""
    bad = ~numpy.isfinite(value)
    if positive:
        bad |= value <= 0
    if numpy.any(bad):
        i = numpy.unravel_index(numpy.argmax(bad), bad.shape) if bad.ndim else ()
        pick = lambda a: float(numpy.broadcast_to(a, bad.shape)[i])  # noqa: E731
        raise ValueError(
            f"{name} is not representable in float64 for EI={pick(EI)!r}, rho_a={pick(rho_a)!r}, "
            f"length={pick(length)!r}, tip_mass={pick(tip_mass)!r}: the usable range is "
            f"{numpy.finfo(float).tiny:.3g} < {name} < {numpy.finfo(float).max:.3g}")


def _load_vector(length: numpy.ndarray, n: int, load: str) -> numpy.ndarray:
    """Clamped nodal load ``(*batch_length, 2 n)`` of a unit moment or unit tip force."""
    if load == "moment":
        ell = length / n
        fe = matrix_axes_last(beam_element.moment_load(ell), 1)             # batch + (4,)
        F = assemble_vector_unchecked(numpy.broadcast_to(fe[..., None, :], fe.shape[:-1] + (n, 4)))
    else:                                                                       # "tip_force"
        F = numpy.zeros(2 * (n + 1))
        F[-2] = 1.0
    return F[..., 2:]


def _matrices(EI: numpy.ndarray, rho_a: numpy.ndarray, length: numpy.ndarray, n: int,
              tip_mass: numpy.ndarray, load: str
              ) -> tuple[numpy.ndarray, numpy.ndarray, numpy.ndarray]:
    """Clamped ``M``, ``K``, ``F`` with each its *own* batch shape (checked arguments).

    ``K`` depends on ``EI`` and ``length`` only, ``F`` on ``length`` only: a family that
    varies the tip mass shares one ``K``, so its Cholesky factor is computed once.
    """
    ell = length / n
    Me = matrix_axes_last(beam_element.element_mass(ell, rho_a), 2)         # batch + (4, 4)
    Ke = matrix_axes_last(beam_element.element_stiffness(EI, ell), 2)
    Mt = matrix_axes_last(beam_element.tip_mass_matrix(ell, tip_mass), 2)
    last = (numpy.arange(n) == n - 1)[:, None, None]                             # Eq. (20)
    M = assemble_unchecked(Me[..., None, :, :] + last * Mt[..., None, :, :])[..., 2:, 2:]
    K = assemble_unchecked(numpy.broadcast_to(Ke[..., None, :, :], Ke.shape[:-2] + (n, 4, 4)))
    return M, K[..., 2:, 2:], _load_vector(length, n, load)


def system_matrices(EI: ArrayLike, rho_a: ArrayLike, length: ArrayLike, n_elements: int,
                    tip_mass: ArrayLike = 0.0, load: str = "moment"
                    ) -> tuple[numpy.ndarray, numpy.ndarray, numpy.ndarray]:
    """Assembled, clamped mass and stiffness matrices and load vector (Eq. 26-27).

    Parameters
    ----------
    EI, rho_a, length : array_like
        flexural rigidity (N m^2), mass per length (kg/m), beam length (m), all > 0.
    n_elements : int
        number of equal Hermite elements, >= 1.
    tip_mass : array_like, optional
        point mass at the free end, kg, >= 0.
    load : {"moment", "tip_force"}, optional
        a unit actuation moment (element loads ``int N'' dx``) or a unit transverse tip force.

    Returns
    -------
    M, K : numpy.ndarray, shape (2 n, 2 n, *batch)
        mass (with the tip mass, Eq. 20) and stiffness over the free DOFs
        ``[w_1, theta_1, ..., w_n, theta_n]``.
    F : numpy.ndarray, shape (2 n, *batch)
        nodal load of a unit actuation moment.
    """
    n = check_count("n_elements", n_elements)
    EI = check_positive("EI", EI)
    rho_a = check_positive("rho_a", rho_a)
    length = check_positive("length", length)
    tip_mass = check_positive("tip_mass", tip_mass, allow_zero=True)
    if load not in _LOADS:
        raise ValueError(f"load must be one of {_LOADS}, got {load!r}")
    batch = _batch_shape(EI=EI, rho_a=rho_a, length=length, tip_mass=tip_mass)
    M, K, F = _matrices(EI, rho_a, length, n, tip_mass, load)
    M = batch_axes_last(numpy.broadcast_to(M, batch + M.shape[-2:]), 2)
    K = batch_axes_last(numpy.broadcast_to(K, batch + K.shape[-2:]), 2)
    F = batch_axes_last(numpy.broadcast_to(F, batch + F.shape[-1:]), 1)
    return M, K, F


def cantilever(EI: ArrayLike, rho_a: ArrayLike, length: ArrayLike, n_elements: int,
               tip_mass: ArrayLike = 0.0, damping_ratio: ArrayLike = 0.03,
               n_modes: int | None = None, load: str = "moment") -> BeamModel:
    """Modal model of a uniform clamped-free beam of ``n_elements`` Hermite elements.

    Parameters
    ----------
    EI : array_like
        flexural rigidity, N m^2, > 0.
    rho_a : array_like
        mass per unit length, kg/m, > 0.
    length : array_like
        beam length, m, > 0.
    n_elements : int
        number of equal elements, >= 1.
    tip_mass : array_like, optional
        point mass at the free end, kg, >= 0 (Eq. 20).
    damping_ratio : array_like, optional
        modal damping ratio, >= 0: a scalar for every mode (the paper's 0.03) or an array
        broadcasting to ``(n_modes, *batch)``.
    n_modes : int, optional
        keep the lowest ``n_modes`` of the ``2 n_elements`` modes (default: all).
    load : {"moment", "tip_force"}, optional
        nodal load of the actuation: the derived ``int N'' dx`` (a moment on the tip rotation)
        or a unit transverse force on the tip deflection DOF (what the paper's printed Eq. 24,
        ``int N' dx``, assembles to; :mod:`trilayer.runtime.paper.mechanics_check`).

    Returns
    -------
    BeamModel

    Raises
    ------
    TypeError
        For a parameter that is not real (a string, complex, boolean), naming it.
    ValueError
        For non-positive or non-finite parameters, negative tip mass, ``n_elements < 1``,
        ``n_modes`` outside ``[1, 2 n_elements]`` or an unknown ``load``; or parameters whose
        scales ``sqrt(EI / rho_a) / ell^2``, ``1 / sqrt(rho_a ell)`` or
        ``tip_mass / (rho_a ell)`` (``ell = length / n_elements``), or the resulting
        frequencies, leave float64 (the message names the inputs and the usable range).

    Notes
    -----
    The problem is solved on the dimensionless mesh (unit elements, rotations in units of the
    element length), where the members differ only by ``r = tip_mass / (rho_a ell)``: one
    solution per distinct ``r``, every mode to full relative accuracy (checked against mpmath
    for ``0 <= r <= 1e12``). Meshes of at least 256 DOFs asked for few modes
    (``4 max(2 n_modes, n_modes + 8) <= 2 n_elements``) use subspace iteration on banded
    factors, O(n_elements) memory.
    """
    n = check_count("n_elements", n_elements)
    EI = check_positive("EI", EI)
    rho_a = check_positive("rho_a", rho_a)
    length = check_positive("length", length)
    tip_mass = check_positive("tip_mass", tip_mass, allow_zero=True)
    n_free = 2 * n
    n_modes = n_free if n_modes is None else check_count("n_modes", n_modes)
    if n_modes > n_free:
        raise ValueError(f"n_modes = {n_modes} exceeds the {n_free} DOFs of {n} element(s)")
    if load not in _LOADS:
        raise ValueError(f"load must be one of {_LOADS}, got {load!r}")
    batch = _batch_shape(EI=EI, rho_a=rho_a, length=length, tip_mass=tip_mass)
    omega, V = _eigen(EI, rho_a, length, n, tip_mass, n_modes)        # batch + (...)
    if omega.shape[:-1] != batch:
        omega = numpy.broadcast_to(omega, batch + omega.shape[-1:]).copy()
    if V.shape[:-2] != batch:
        V = numpy.broadcast_to(V, batch + V.shape[-2:]).copy()
    zeta = check_positive("damping_ratio", damping_ratio, allow_zero=True)
    try:
        zeta = numpy.broadcast_to(zeta, (n_modes,) + batch)
    except ValueError:
        raise ValueError(f"damping_ratio of shape {zeta.shape} does not broadcast to "
                         f"(n_modes, *batch) = {(n_modes,) + batch}") from None
    F = _load_vector(length, n, load)
    Qbar = numpy.einsum("...im,...i->...m", V, numpy.broadcast_to(F, batch + F.shape[-1:]))
    EI, rho_a, length, tip_mass = (numpy.broadcast_to(a, batch) for a in (EI, rho_a, length,
                                                                          tip_mass))
    return BeamModel(n_elements=n, EI=EI, rho_a=rho_a, length=length, tip_mass=tip_mass,
                     omega=batch_axes_last(omega, 1), shapes=batch_axes_last(V, 2),
                     participation=batch_axes_last(Qbar, 1), damping_ratio=zeta, load=load)


def from_parameters(p: Any, n_elements: int = 6, tip_mass: ArrayLike = 0.0,
                    n_modes: int | None = None, load: str = "moment") -> BeamModel:
    """:func:`cantilever` with ``EI``, ``rho_a``, ``length`` and ``damping_ratio`` from ``p``.

    Parameters
    ----------
    p : trilayer.runtime.model.params.Parameters
    n_elements : int, optional
        number of elements (the paper's converged choice is 6).
    tip_mass : array_like, optional
        tip mass(es), kg.
    n_modes : int, optional
        modes to keep (default all).
    load : {"moment", "tip_force"}, optional
        see :func:`cantilever`.

    Returns
    -------
    BeamModel
    """
    for field in ("EI", "rho_a", "length", "damping_ratio"):
        if not hasattr(p, field):
            raise TypeError(f"p must be a Parameters (missing {field!r}), got {type(p).__name__}")
    return cantilever(p.EI, p.rho_a, p.length, n_elements, tip_mass=tip_mass,
                      damping_ratio=p.damping_ratio, n_modes=n_modes, load=load)


def natural_frequencies(EI: ArrayLike, rho_a: ArrayLike, length: ArrayLike, n_elements: int,
                        tip_mass: ArrayLike = 0.0, n_modes: int | None = None) -> numpy.ndarray:
    """Natural frequencies of the clamped-free beam, Hz (Eq. 28).

    Parameters
    ----------
    EI : array_like
        flexural rigidity, N m^2, > 0.
    rho_a : array_like
        mass per unit length, kg/m, > 0.
    length : array_like
        beam length, m, > 0.
    n_elements : int
        number of Hermite elements, >= 1.
    tip_mass : array_like, optional
        tip mass, kg, >= 0.
    n_modes : int, optional
        number of modes (default all ``2 n_elements``).

    Returns
    -------
    numpy.ndarray, shape (n_modes, *batch)
        ascending on the first axis; ``batch = broadcast(EI, rho_a, length, tip_mass).shape``.

    Raises
    ------
    TypeError, ValueError
        See :func:`cantilever`.

    Examples
    --------
    >>> natural_frequencies(1.0, 1.0, 1.0, 40, n_modes=1) * 2 * math.pi  # doctest: +ELLIPSIS
    array([3.5160...])
    >>> natural_frequencies(1.0, 1.0, 1.0, 6, tip_mass=[0.0, 0.1, 0.2], n_modes=2).shape
    (2, 3)
    """
    return cantilever(EI, rho_a, length, n_elements, tip_mass=tip_mass, damping_ratio=0.0,
                      n_modes=n_modes).frequencies
