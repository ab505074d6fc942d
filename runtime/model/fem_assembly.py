"""Hermite beam elements and their assembly into the global matrices of a chain (Eq. 17-27).

Part of the finite element model :mod:`trilayer.runtime.model.fem` (which re-exports the public
names): the element's shape functions, the O(n) assembly of element matrices and vectors
(dense or LAPACK band form), the exact curvature factor of the element stiffness used by the
eigen-solvers, the checks of the physical parameters and the batch-axis moves.
"""

from __future__ import annotations

import functools
import numbers
from typing import Any

import numpy
from numpy.typing import ArrayLike

from trilayer.generated import beam_element

__all__ = ["hermite_shape_functions", "scatter_matrix", "assemble", "assemble_banded",
           "assemble_vector"]


# --------------------------------------------------------------------------------------------
# input checking
# --------------------------------------------------------------------------------------------

def check_positive(name: str, value: ArrayLike, allow_zero: bool = False) -> numpy.ndarray:
    """Return ``value`` as a float array, raising unless real, finite and > 0 (or >= 0).

    Raises
    ------
    TypeError
        For strings, complex numbers, booleans or other non-real values (which ``float``
        would silently convert or truncate), naming the argument and its value.
    ValueError
        For NaN, infinite, negative (or zero) values, naming the argument and the first one.
    """
    expected = "finite and >= 0" if allow_zero else "finite and > 0"
    array = numpy.asarray(value)
    kind = array.dtype.kind
    if kind == "O":
        real = numpy.frompyfunc(
            lambda v: isinstance(v, numbers.Real) and not isinstance(v, (bool, numpy.bool_)),
            1, 1)(array)
        kind = "f" if numpy.all(real) else "O"
    if kind not in "iuf":
        what = {"c": "complex", "b": "boolean", "U": "string", "S": "bytes"}.get(kind, "non-real")
        raise TypeError(f"{name} must be a real number or array of real numbers ({expected}), "
                        f"got {what} {value!r}")
    array = array.astype(float, copy=False)
    bad = ~numpy.isfinite(array) | ((array < 0) if allow_zero else (array <= 0))
    if numpy.any(bad):
        first = array[bad].flat[0] if array.ndim else array
        raise ValueError(f"{name} must be {expected} everywhere, got {first!r}")
    return array


def check_count(name: str, value: Any, minimum: int = 1) -> int:
    """Return ``value`` as an int, raising a ValueError naming ``name`` unless it is an integer
    (not a bool) >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, numpy.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)



# --------------------------------------------------------------------------------------------
# shape functions and assembly
# --------------------------------------------------------------------------------------------

def hermite_shape_functions(xi: ArrayLike, length: ArrayLike) -> numpy.ndarray:
    """Hermite cubic shape functions of an element, evaluated at local coordinates ``xi``.

    ``N(x)`` with ``x = xi * length``: the cubics whose value and slope at the two element ends
    are the unit vectors of ``[w_i, theta_i, w_i+1, theta_i+1]`` (generated from
    :func:`trilayer.derive.beam.shape_functions`).

    Parameters
    ----------
    xi : array_like
        local coordinate ``x / length`` in ``[0, 1]``.
    length : array_like
        element length, m (broadcast with ``xi``).

    Returns
    -------
    numpy.ndarray, shape (4, *broadcast(xi, length).shape)
    """
    xi = numpy.asarray(xi, dtype=float)
    if numpy.any((xi < 0) | (xi > 1)) or not numpy.all(numpy.isfinite(xi)):
        raise ValueError("xi must lie in [0, 1] (local element coordinate)")
    length = check_positive("length", length)
    return beam_element.shape_functions(length, xi * length)


@functools.lru_cache(maxsize=64)
def scatter_matrix(n_elements: int) -> numpy.ndarray:
    """0/1 matrix mapping element entries to global matrix entries (reference only).

    Row ``16 e + 4 a + b`` (element ``e``, local entry ``(a, b)``) has a single 1 in column
    ``I * N + J`` with ``I = 2 e + a``, ``J = 2 e + b`` and ``N = 2 (n_elements + 1)``, so that
    ``K_global.reshape(N * N) = K_elements.reshape(16 n) @ S``. Its size grows like
    ``n_elements^3`` (4 GB at 200 elements): :func:`assemble` does not use it; it is kept for
    readers and tests of the index map.

    Parameters
    ----------
    n_elements : int

    Returns
    -------
    numpy.ndarray, shape (16 n_elements, N**2), read-only
    """
    n = check_count("n_elements", n_elements)
    N = 2 * (n + 1)
    local = numpy.arange(4)
    rows = 2 * numpy.arange(n)[:, None] + local[None, :]             # (n, 4) global DOF
    flat = (rows[:, :, None] * N + rows[:, None, :]).reshape(-1)     # (16 n,)
    S = numpy.zeros((16 * n, N * N))
    S[numpy.arange(16 * n), flat] = 1.0
    S.flags.writeable = False
    return S


def assemble(elements: ArrayLike) -> numpy.ndarray:
    """Assemble element matrices of a chain of beam elements.

    O(n_elements) work per output entry written: the 16 local entries ``(a, b)`` are added in
    turn to the strided diagonal of the flat output that they occupy (global ``(2 e + a,
    2 e + b)`` for every element ``e`` at once, no two elements hitting the same entry).

    Parameters
    ----------
    elements : array_like, shape (4, 4, n_elements, *batch)
        one 4x4 matrix per element, consecutive elements sharing a node.

    Returns
    -------
    numpy.ndarray, shape (N, N, *batch) with ``N = 2 (n_elements + 1)``
        the global matrix over all nodes, root included.
    """
    elements = numpy.asarray(elements, dtype=float)
    if elements.ndim < 3 or elements.shape[:2] != (4, 4):
        raise ValueError(f"assemble: expected element matrices of shape (4, 4, n, ...), "
                         f"got {elements.shape}")
    return batch_axes_last(assemble_unchecked(numpy.moveaxis(elements, (0, 1, 2), (-2, -1, -3))), 2)


def assemble_unchecked(elements: numpy.ndarray) -> numpy.ndarray:
    """:func:`assemble` with the batch axes first: ``(*batch, n, 4, 4)`` to ``(*batch, N, N)``.

    Entry ``(a, b)`` of element ``e`` goes to flat index ``(2 e + a) N + 2 e + b = e (2 N + 2)
    + a N + b``: a slice of stride ``2 N + 2``, disjoint across elements for fixed ``(a, b)``.
    """
    n = elements.shape[-3]
    N = 2 * (n + 1)
    batch = elements.shape[:-3]
    out = numpy.zeros(batch + (N * N,))
    step = 2 * N + 2
    for a in range(4):
        for b in range(4):
            start = a * N + b
            out[..., start:start + step * (n - 1) + 1:step] += elements[..., :, a, b]
    return out.reshape(batch + (N, N))


def assemble_banded(elements: ArrayLike) -> numpy.ndarray:
    """Assemble symmetric element matrices into the lower band of the global matrix.

    The global matrix of a chain of Hermite elements has half-bandwidth 3; this stores it in
    LAPACK ``'L'`` band form (as :func:`scipy.linalg.eig_banded` and
    :func:`scipy.linalg.solveh_banded` with ``lower=True`` take it): O(n_elements) memory.

    Parameters
    ----------
    elements : array_like, shape (4, 4, n_elements, *batch)
        one symmetric 4x4 matrix per element (only the lower triangle is read).

    Returns
    -------
    numpy.ndarray, shape (4, N, *batch) with ``N = 2 (n_elements + 1)``
        ``band[k, j] = A[j + k, j]``; entries beyond the matrix are zero.
    """
    elements = numpy.asarray(elements, dtype=float)
    if elements.ndim < 3 or elements.shape[:2] != (4, 4):
        raise ValueError(f"assemble_banded: expected element matrices of shape (4, 4, n, ...), "
                         f"got {elements.shape}")
    return batch_axes_last(assemble_banded_unchecked(numpy.moveaxis(elements, (0, 1, 2), (-2, -1, -3))), 2)


def assemble_banded_unchecked(elements: numpy.ndarray) -> numpy.ndarray:
    """:func:`assemble_banded` with the batch axes first: ``(*batch, n, 4, 4)`` to
    ``(*batch, 4, N)``."""
    n = elements.shape[-3]
    N = 2 * (n + 1)
    band = numpy.zeros(elements.shape[:-3] + (4, N))
    e = 2 * numpy.arange(n)
    for a in range(4):
        for b in range(a + 1):
            band[..., a - b, e + b] += elements[..., :, a, b]
    return band


def assemble_vector(elements: ArrayLike) -> numpy.ndarray:
    """Assemble element load vectors of a chain of beam elements.

    Parameters
    ----------
    elements : array_like, shape (4, n_elements, *batch)
        one load vector per element, consecutive elements sharing a node.

    Returns
    -------
    numpy.ndarray, shape (2 (n_elements + 1), *batch)
    """
    elements = numpy.asarray(elements, dtype=float)
    if elements.ndim < 2 or elements.shape[0] != 4:
        raise ValueError(f"assemble_vector: expected element vectors of shape (4, n, ...), "
                         f"got {elements.shape}")
    return batch_axes_last(assemble_vector_unchecked(numpy.moveaxis(elements, (0, 1), (-1, -2))), 1)


def assemble_vector_unchecked(elements: numpy.ndarray) -> numpy.ndarray:
    """:func:`assemble_vector` with the batch axes first: ``(*batch, n, 4)`` to ``(*batch, N)``."""
    n = elements.shape[-2]
    # overlapping nodes: element e contributes its first half to node e, its second to e + 1
    out = numpy.zeros(elements.shape[:-2] + (2 * (n + 1),))
    out[..., :-2] += elements[..., :2].reshape(elements.shape[:-2] + (2 * n,))
    out[..., 2:] += elements[..., 2:].reshape(elements.shape[:-2] + (2 * n,))
    return out


def matrix_axes_last(a: numpy.ndarray, n_lead: int) -> numpy.ndarray:
    """Move the leading ``n_lead`` (matrix) axes of a generated array behind the batch axes."""
    return numpy.moveaxis(a, tuple(range(n_lead)), tuple(range(-n_lead, 0)))


def batch_axes_last(a: numpy.ndarray, n_core: int) -> numpy.ndarray:
    """``(*batch, *core)`` to ``(*core, *batch)``, ``core`` being the last ``n_core`` axes."""
    n_batch = a.ndim - n_core
    return numpy.moveaxis(a, tuple(range(n_batch)), tuple(range(-n_batch, 0))) if n_batch else a



def curvature_factor() -> tuple[numpy.ndarray, numpy.ndarray] | None:
    """``(C, w)`` with ``K_e = C^T diag(w) C`` exactly for the unit element, or None.

    ``C[0]`` is the element's mean curvature ``int N'' dx`` (the moment load), ``C[1]`` the
    remaining rank-one part of the stiffness.
    """
    Ke = beam_element.element_stiffness(1.0, 1.0)
    c0 = beam_element.moment_load(1.0)
    D = Ke - numpy.outer(c0, c0)
    if D[0, 0] <= 0:
        return None
    c1 = D[:, 0] / D[0, 0]
    if not numpy.array_equal(D[0, 0] * numpy.outer(c1, c1), D):
        return None
    return numpy.stack([c0, c1]), numpy.array([1.0, D[0, 0]])

