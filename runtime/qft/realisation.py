"""Well-scaled state-space realisations of SISO systems (controllers, prefilters, plants).

A transfer function is realised as a cascade of first- and second-order sections built from its
zeros, poles and gain (complex pairs in real modal form), never from raw polynomial
coefficients, then equilibrated by a diagonal similarity.  This is the one realisation used by
:meth:`~trilayer.runtime.qft.controller.Controller.to_ss`, the closed-loop families and the
stability checks and the loop-shaping barrier of :func:`~trilayer.runtime.qft.loopshape.shape_loop`.
"""

from __future__ import annotations

from typing import Any

import control
import numpy as np
import scipy.linalg

from .validation import check_siso, zeros_poles_gain

__all__ = ["well_scaled_realisation", "parallel_realisation", "series", "unity_feedback_matrix",
           "state_space_arrays"]

#: Relative distance ``|p - q| / max(|p|, |q|)`` from the smallest pole ``q`` of a cluster within
#: which :func:`parallel_realisation` chains real poles instead of giving each a partial-fraction
#: branch (residues of opposite sign, ~1/distance times ``G``, made a closed loop with poles
#: 0.3 % apart unstable in simulation).
PARALLEL_CLUSTER = 0.5

#: Largest factor by which the branches of :func:`parallel_realisation` may cancel at the
#: output (:func:`_cancellation`): ``eps * 1e11 ~ 1e-5`` of ``|G|``, the floor a biproper
#: controller with ``G(inf)/G(0) ~ 1e11`` (Eq. (40)) has in any realisation.  Beyond it (e.g.
#: 30 poles spread densely over four decades: 3e17) the cascade is kept.  The actuator's
#: automatic designs reach 1e9-2e9 (fast branches of ~5e8 each cancel to ``|G|`` of a few
#: near the PI zero).
PARALLEL_MAX_CANCELLATION = 1e11

#: Relative distance below which poles count as repeated: :func:`parallel_realisation` then keeps
#: the cascade (the divided differences of :func:`_chain` would lose more than three digits).
PARALLEL_MIN_SEPARATION = 1e-3


def _split_conjugates(roots: np.ndarray, tol: float = 1e-9) -> tuple[list[float], list[complex]]:
    """Real roots and one representative (imag > 0) of each complex-conjugate pair."""
    scale = np.maximum(np.abs(roots), 1e-300)
    real = [float(r.real) for r, sc in zip(roots, scale) if abs(r.imag) <= tol * sc]
    upper = [complex(r) for r, sc in zip(roots, scale) if r.imag > tol * sc]
    return sorted(real), sorted(upper, key=abs)


def _section(poles: list[complex], zeros: list[complex]) -> tuple[np.ndarray, ...]:
    """Realise prod(s - z)/prod(s - p) for one or two poles (a pair is given by one pole, imag > 0).

    The numerator is monic (or 1), so the feedthrough is 1 or 0 and every entry stays of the
    size of the poles and zeros: nothing like the raw coefficients of the full polynomial.
    """
    if len(poles) == 1 and poles[0].imag == 0.0:
        p = poles[0].real
        if zeros:
            z = zeros[0].real
            return np.array([[p]]), np.array([[1.0]]), np.array([[p - z]]), np.array([[1.0]])
        return np.array([[p]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[0.0]])
    if len(poles) == 1:  # complex pair sigma +- j w
        sigma, w = poles[0].real, poles[0].imag
        den = np.array([1.0, -2.0 * sigma, sigma * sigma + w * w])
    else:  # two real poles
        den = np.array([1.0, -(poles[0].real + poles[1].real), poles[0].real * poles[1].real])
    num = np.real(np.poly(zeros)) if zeros else np.array([1.0])
    num = np.concatenate([np.zeros(3 - num.size), num])
    d = num[0]
    c1, c0 = num[1] - d * den[1], num[2] - d * den[2]  # strictly proper part (c1 s + c0)/den(s)
    if len(poles) == 1:
        a = np.array([[sigma, w], [-w, sigma]])
        b = np.array([[0.0], [1.0]])
        c = np.array([[(c0 + c1 * sigma) / w, c1]])
    elif abs(poles[0].real - poles[1].real) > 1e-3 * max(abs(poles[0]), abs(poles[1])):
        # well separated real poles: parallel (partial-fraction) form, entries of the size of the
        # residues instead of products of poles
        p1, p2 = poles[0].real, poles[1].real
        a = np.diag([p1, p2])
        b = np.ones((2, 1))
        c = np.array([[(c1 * p1 + c0) / (p1 - p2), (c1 * p2 + c0) / (p2 - p1)]])
    else:  # close or repeated real poles: cascade 1/(s - p1) then 1/(s - p2)
        p1, p2 = poles[0].real, poles[1].real
        a = np.array([[p1, 0.0], [1.0, p2]])
        b = np.array([[1.0], [0.0]])
        c = np.array([[c1, c1 * p2 + c0]])
    return a, b, c, np.array([[d]])


def series(first: tuple[np.ndarray, ...], second: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """State space ``(A, B, C, D)`` of ``second * first`` (the output of ``first`` drives ``second``).

    Parameters
    ----------
    first, second : tuple of numpy.ndarray
        ``(A, B, C, D)`` of two SISO systems.

    Returns
    -------
    tuple of numpy.ndarray
        ``(A, B, C, D)`` with the states of ``first`` first.
    """
    a1, b1, c1, d1 = first
    a2, b2, c2, d2 = second
    n1, n2 = a1.shape[0], a2.shape[0]
    a = np.zeros((n1 + n2, n1 + n2))  # preallocated: numpy.block costs more than the products
    a[:n1, :n1] = a1
    a[n1:, :n1] = b2 @ c1
    a[n1:, n1:] = a2
    b = np.empty((n1 + n2, 1))
    b[:n1] = b1
    b[n1:] = b2 @ d1
    c = np.empty((1, n1 + n2))
    c[:, :n1] = d2 @ c1
    c[:, n1:] = c2
    return a, b, c, d2 @ d1


def _equilibrate(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, ...]:
    """Diagonal similarity that balances row and column norms of A (and evens out B and C)."""
    if a.shape[0] == 0:
        return a, b, c, d
    _, (scale, _) = scipy.linalg.matrix_balance(a, permute=False, separate=True)
    a = a * scale[None, :] / scale[:, None]
    b = b / scale[:, None]
    c = c * scale[None, :]
    # a uniform state scaling leaves A unchanged and evens the sizes of B and C
    nb, nc = np.linalg.norm(b), np.linalg.norm(c)
    if nb > 0 and nc > 0:
        k = np.sqrt(nc / nb)
        b, c = b * k, c / k
    return a, b, c, d


def _pair_sections(poles: np.ndarray, zeros: np.ndarray, name: str) -> list[tuple[list[complex], list[complex]]]:
    """Group poles into sections of one real pole or one conjugate pair and give each its zeros.

    Each zero goes to the free section whose pole is nearest in log-magnitude: a section
    ``(s - z)/(s - p)`` with ``|z| << |p|`` gets its low-frequency gain ``z/p`` from a cancellation
    ``1 - (p - z)/p`` and loses ``log10|p/z|`` digits there; pairing like with like avoids that.
    """
    def logmag(x: complex) -> float:
        return float(np.log(max(abs(x), 1e-300)))

    real_p, pair_p = _split_conjugates(poles)
    real_z, pair_z = _split_conjugates(zeros)
    sections: list[tuple[list[complex], list[complex]]] = [([p], []) for p in pair_p]
    free_pairs = list(range(len(sections)))
    for z in pair_z:  # complex zero pairs: a free pole pair, else the two nearest real poles
        if free_pairs:
            i = min(free_pairs, key=lambda k: abs(logmag(sections[k][0][0]) - logmag(z)))
            free_pairs.remove(i)
            sections[i][1].extend([z, np.conj(z)])
        else:
            real_p.sort(key=lambda p: abs(logmag(p) - logmag(z)))
            p1, p2 = real_p.pop(0), real_p.pop(0)
            sections.append(([complex(p1), complex(p2)], [z, np.conj(z)]))
    sections.extend(([complex(p)], []) for p in real_p)

    def capacity(sec: tuple[list[complex], list[complex]]) -> int:
        return (2 if len(sec[0]) == 2 or sec[0][0].imag != 0 else 1) - len(sec[1])

    for z in sorted(real_z, key=abs):
        free = [k for k, sec in enumerate(sections) if capacity(sec) > 0]
        if not free:  # cannot happen for a proper system; guards against a bad root split
            raise ValueError(f"{name}: could not assign the zeros to poles (zeros {zeros}, poles {poles})")
        k = min(free, key=lambda k: abs(logmag(sections[k][0][0]) - logmag(z)))
        sections[k][1].append(complex(z))
    return sections


def well_scaled_realisation(sys: object, name: str = "sys") -> tuple[np.ndarray, ...]:
    """A numerically well-scaled state-space realisation of a SISO LTI object.

    A transfer function is realised as a cascade of first- and second-order sections built from
    its zeros, poles and gain (complex pairs in real modal form, real poles as first-order
    lags), never from the raw polynomial coefficients; a state-space system keeps its own
    realisation.  Both are then equilibrated by a diagonal similarity
    (``scipy.linalg.matrix_balance``).

    Parameters
    ----------
    sys : control.TransferFunction, control.StateSpace or zpk-like object
        Proper, SISO, continuous time (zpk-like: attributes ``zeros``, ``poles``, ``gain``).
    name : str
        Argument name used in error messages.

    Returns
    -------
    a, b, c, d : numpy.ndarray
        Shapes ``(n, n)``, ``(n, 1)``, ``(1, n)``, ``(1, 1)``.
    """
    check_siso(sys, name)
    if isinstance(sys, control.StateSpace):
        mats = tuple(np.array(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
    else:
        zeros, poles, gain = zeros_poles_gain(sys, name)
        if gain == 0.0:
            return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1))
        sections = _pair_sections(poles, zeros, name)
        mats = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1)))
        for poles_, zeros_ in sections:
            mats = series(mats, _section(poles_, zeros_))
        a, b, c, d = mats
        mats = (a, b, c * gain, d * gain)
    for x, part in zip(mats, "ABCD"):
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{name}: realisation has non-finite entries in {part}")
    return _equilibrate(*mats)


def _real_clusters(real: list[float]) -> list[list[float]] | None:
    """Real poles by magnitude, grouped into clusters within :data:`PARALLEL_CLUSTER` (relative)
    of the cluster's smallest pole (so a cluster spans at most a factor of 2: divided
    differences over nodes spread wider grow without bound); ``None`` if two poles are
    (nearly) repeated."""
    clusters: list[list[float]] = []
    for p in sorted(real, key=abs):
        if clusters:
            q = clusters[-1][-1]
            if abs(p - q) <= PARALLEL_MIN_SEPARATION * max(abs(p), abs(q)):
                return None
            first = clusters[-1][0]
            if abs(p - first) <= PARALLEL_CLUSTER * max(abs(p), abs(first)):
                clusters[-1].append(p)
                continue
        clusters.append([p])
    return clusters


def _cancellation(a: np.ndarray, b: np.ndarray, c: np.ndarray, zeros: np.ndarray, poles: np.ndarray,
                  gain: float) -> float:
    """``max sum_i |c_i x_i(j w)| / |G(j w)|`` of a realisation ``(a, b, c)`` of ``G`` over
    frequencies 10 % either side of every pole and zero magnitude: the factor by which the
    rounding errors of the states' contributions to the output exceed ``eps |G|``."""
    corners = np.unique(np.abs(np.concatenate([zeros, poles])))
    corners = corners[corners > 0]
    if corners.size == 0:
        return 1.0
    s = 1j * np.concatenate([0.9 * corners, 1.1 * corners])
    x = np.linalg.solve(s[:, None, None] * np.eye(a.shape[0]) - a, np.broadcast_to(b, (s.size,) + b.shape))
    g = gain * np.prod(s[:, None] - zeros[None, :], axis=1) / np.prod(s[:, None] - poles[None, :], axis=1)
    terms = np.abs(c[0][None, :] * x[:, :, 0]).sum(axis=1)
    ok = np.abs(g) > 0
    return float(np.max(terms[ok] / np.abs(g[ok]), initial=1.0))


def _pairs_isolated(real: list[float], pairs: list[complex]) -> bool:
    """True if every complex pair is farther than :data:`PARALLEL_CLUSTER` (relative) from every
    other pole and from its own conjugate (its branch's residue stays of the size of ``G``)."""
    roots = [complex(r) for r in real] + list(pairs)
    for p in pairs:
        if 2.0 * p.imag <= PARALLEL_CLUSTER * abs(p):
            return False
        if any(x is not p and abs(x - p) <= PARALLEL_CLUSTER * max(abs(x), abs(p)) for x in roots):
            return False
    return True


def _chain(cluster: list[float], h: Any) -> tuple[np.ndarray, ...]:
    """Branch ``N(s) / prod(s - q)`` of a cluster of real poles ``q_1 .. q_m``, the part of
    ``G = H(s) / prod(s - q)`` with the poles ``q`` (``H`` holds the gain, the zeros and the
    other poles), as the chain ``x_1' = q_1 x_1 + e``, ``x_j' = q_j x_j + x_(j-1)``,
    ``u = sum_j c_j x_j``, so ``x_j = e / prod_(i<=j) (s - q_i)``.

    ``N`` interpolates ``H`` at the nodes (``N = H mod prod(s - q)``); in the Newton basis on the
    nodes in reverse order its coefficients are the divided differences
    ``c_j = H[q_m, .., q_j]``.  The nodes are at least :data:`PARALLEL_MIN_SEPARATION` apart
    (relative), so the divided differences lose at most about three digits; the residues of
    partial fractions on the same poles would be ``1 / separation`` times larger than ``G``
    and cancel (a closed loop with two such branches was unstable in simulation)."""
    q = np.asarray(cluster, dtype=float)
    m = q.size
    nodes = q[::-1]
    table = np.array([h(x) for x in nodes], dtype=float)
    coef = [table[0]]
    for k in range(1, m):  # k-th divided differences over nodes[i .. i + k]
        table = (table[1:] - table[:-1]) / (nodes[k:] - nodes[:-k])
        coef.append(table[0])
    a = np.diag(q) + np.diag(np.ones(m - 1), -1)
    b = np.zeros((m, 1))
    b[0, 0] = 1.0
    c = np.array([coef[::-1]])  # c_j = H[q_m, .., q_j]: coef[m - j]
    # a diagonal similarity evens the chain couplings and the sizes of b and c
    _, (scale, _) = scipy.linalg.matrix_balance(a, permute=False, separate=True)
    a, b, c = a * scale[None, :] / scale[:, None], b / scale[:, None], c * scale[None, :]
    k = np.sqrt(np.linalg.norm(c) / np.linalg.norm(b)) if np.linalg.norm(c) > 0 else 1.0
    return a, b * k, c / k


def parallel_realisation(sys: object, name: str = "sys") -> tuple[np.ndarray, ...]:
    """A parallel (partial-fraction, real modal) realisation of a strictly proper SISO system.

    ``G(s) = sum_i r_i / (s - p_i)`` over well separated poles: one first-order branch per real
    pole, one 2 x 2 real modal block per complex pair, and one short chain per cluster of real
    poles within :data:`PARALLEL_CLUSTER` (relative) of its smallest (:func:`_chain`); every
    branch is driven by the input and summed at the output, ``|b| = |c|`` within a branch.
    The residues are products of root differences,
    ``r_i = k prod(p_i - z) / prod_(j != i)(p_i - p_j)``, accurate to a few ulps.

    Why not the cascade of :func:`well_scaled_realisation` inside a feedback loop: in a cascade a
    slow mode of the closed loop is seen (its left eigenvector lives) in other states than those
    it moves (its right eigenvector).  With a high-gain controller (the actuator's automatic
    designs, zpk gain ~4e14, ``|G|`` ~ 1e7 V/mm over decades) the closed-loop matrix is then so
    non-normal that its slow eigenvalues have condition numbers of 1e10-1e11 even after
    balancing, and its double-precision matrix exponential is wrong at the per-cent level or
    unstable.  In the parallel form every branch is driven by the loop error and seen at the
    controller output directly (see the README's "Step simulations of very high-gain loops").

    The others fall back to :func:`well_scaled_realisation`:

    * repeated or nearly repeated poles (closer than :data:`PARALLEL_MIN_SEPARATION`, a double
      integrator) and complex pairs near other poles or near the real axis;
    * branches that cancel at the output by more than :data:`PARALLEL_MAX_CANCELLATION` near
      a pole or zero frequency (many poles spread densely over decades);
    * biproper systems: with a huge feedthrough (the paper's Eq. (40), ``G(inf) = 3.24e10``,
      ``G(0) = 0.34``) the fastest branch must cancel ``D e`` to 1e-11 at low frequency, and
      in a closed loop the simulated control voltage was off by 1.5-6e-2 of its amplitude
      (the cascade: 1.2-2.1e-5, at the ``eps |G(inf)/G(0)|`` floor);
    * state-space input, which keeps its own realisation.

    A roll-off steeper than ``1/s`` is a cancellation among the branches: far above the poles
    the error is about ``eps sum_i |r_i| / omega``, small against the peak of ``|G|`` but not
    against ``|G|`` there (the cascade keeps the roll-off to a few ulps).  The actuator's
    designs roll off as ``1/s``.

    Parameters
    ----------
    sys : control.TransferFunction, control.StateSpace or zpk-like object
        Proper, SISO, continuous time (zpk-like: attributes ``zeros``, ``poles``, ``gain``).
    name : str
        Argument name used in error messages.

    Returns
    -------
    a, b, c, d : numpy.ndarray
        Shapes ``(n, n)``, ``(n, 1)``, ``(1, n)``, ``(1, 1)``; ``a`` is block diagonal.

    Raises
    ------
    TypeError, ValueError
        If ``sys`` is not a SISO system, is improper, or its realisation is not finite (as
        :func:`well_scaled_realisation`).

    Examples
    --------
    >>> import control, numpy as np
    >>> from trilayer.runtime.qft.realisation import parallel_realisation
    >>> a, b, c, d = parallel_realisation(control.tf([1.0, 3.0], [1.0, 11.0, 10.0]))
    >>> np.diag(a).tolist(), (c * b.T).round(12).tolist()     # (s + 3)/((s + 1)(s + 10))
    ([-1.0, -10.0], [[0.222222222222, 0.777777777778]])
    """
    check_siso(sys, name)
    if isinstance(sys, control.StateSpace):
        return well_scaled_realisation(sys, name)
    zeros, poles, gain = zeros_poles_gain(sys, name)
    real, pairs = _split_conjugates(poles)
    clusters = _real_clusters(real)
    if gain == 0.0 or zeros.size >= poles.size or len(real) + 2 * len(pairs) != poles.size \
            or clusters is None or not _pairs_isolated(real, pairs):
        return well_scaled_realisation(sys, name)
    roots = np.asarray([complex(r) for r in real] + pairs + [np.conj(p) for p in pairs])

    def h(x: complex, skip: list[complex]) -> complex:
        """``G(x) prod_(q in skip) (x - q)``: gain, zeros and the poles not in ``skip``."""
        keep = np.ones(roots.size, bool)
        for q in skip:
            keep[np.flatnonzero(roots == q)[0]] = False
        return gain * np.prod(x - zeros) / np.prod(x - roots[keep])

    blocks = []
    for cluster in clusters:
        if len(cluster) == 1:
            r = h(complex(cluster[0]), [complex(cluster[0])]).real
            blocks.append((np.array([[cluster[0]]]), np.array([[np.sqrt(abs(r))]]),
                           np.array([[np.copysign(np.sqrt(abs(r)), r)]])))
        else:
            blocks.append(_chain(cluster, lambda x, cl=cluster: h(complex(x), [complex(q) for q in cl]).real))
    for p in pairs:
        # r/(s-p) + conj = (c1 s + c0)/((s - sigma)^2 + w^2), c1 = 2 Re r, c0 = -2 Re(r conj(p))
        r = h(p, [p])
        sigma, w = p.real, p.imag
        c1, c0 = 2.0 * r.real, -2.0 * (r * np.conj(p)).real
        c = np.array([[(c0 + c1 * sigma) / w, c1]])  # as in _section, input on the second state
        scale = np.sqrt(np.linalg.norm(c))              # even out |b| and |c| of the branch
        blocks.append((np.array([[sigma, w], [-w, sigma]]), np.array([[0.0], [scale]]),
                       c / scale if scale > 0 else c))
    a = scipy.linalg.block_diag(*(blk[0] for blk in blocks))
    b = np.concatenate([blk[1] for blk in blocks], axis=0)
    c = np.concatenate([blk[2] for blk in blocks], axis=1)
    d = np.zeros((1, 1))  # strictly proper
    if not all(np.all(np.isfinite(x)) for x in (a, b, c)) \
            or _cancellation(a, b, c, zeros, poles, gain) > PARALLEL_MAX_CANCELLATION:
        return well_scaled_realisation(sys, name)
    return a, b, c, d


def unity_feedback_matrix(loop: tuple[np.ndarray, ...]) -> np.ndarray:
    """State matrix of the unity negative feedback around a SISO loop ``(A, B, C, D)``.

    Parameters
    ----------
    loop : tuple of numpy.ndarray
        ``(A, B, C, D)`` of the open loop ``L``.

    Returns
    -------
    numpy.ndarray
        ``A - B C / (1 + D)``.

    Raises
    ------
    ValueError
        If ``1 + D = 0`` (the loop is not well posed).
    """
    a, b, c, d = loop
    den = 1.0 + d[0, 0]
    if den == 0:
        raise ValueError("1 + L(inf) = 0: the feedback loop is not well posed")
    return a - (b @ c) / den


def state_space_arrays(sys: Any, name: str = "sys") -> tuple[np.ndarray, ...]:
    """``(A, B, C, D)`` float arrays of a python-control LTI object (its own realisation).

    Parameters
    ----------
    sys : control.LTI
        A rational system (``TransferFunction`` or ``StateSpace``).
    name : str
        Argument name used in error messages.

    Returns
    -------
    tuple of numpy.ndarray
    """
    if not isinstance(sys, (control.TransferFunction, control.StateSpace)):
        raise TypeError(f"{name}: expected a python-control TransferFunction or StateSpace, got {type(sys).__name__}")
    ss = control.ss(sys)
    return tuple(np.asarray(x, float) for x in (ss.A, ss.B, ss.C, ss.D))
