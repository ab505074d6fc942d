"""Identification of the admittance models from data, and the interval third-order model.

* :func:`identify` fits the physical parameters to a table of series poles and zeros,
  :func:`identify_frequency_response` to frequency-response data of the exact admittance; the
  result's singular values show the directions the data cannot see (see
  :mod:`trilayer.runtime.model.admittance` for the identifiable groups).
* :func:`golubev` builds an uncertain third-order admittance ``(a1 s^3 + a2 s^2 + a3 s) /
  (s^3 + b1 s^2 + b2 s + b3)`` (the structure of the paper's Eq. 11) from the
  infinite-dimensional model: fits of that structure to sine-sweep and step responses over a
  parameter box (:func:`fit_third_order_response`, :func:`fit_third_order_step`), then the
  coefficient-wise hull.
"""

from __future__ import annotations

import dataclasses
import itertools
import types
from typing import Any, Mapping, Sequence

import numpy
import scipy.linalg
import scipy.optimize
import threadpoolctl

from trilayer.runtime.model.admittance import (exact_response, identifiable_groups, poles_zeros,
                                               step_current)
from trilayer.runtime.model.params import Parameters, paper
from trilayer.runtime.model.validation import (check_n_terms, check_nonnegative, check_parameters,
                                               check_samples)
from trilayer.runtime.qft.interval import IntervalTF

__all__ = [
    "Identification", "identify", "identify_frequency_response", "GolubevResult", "golubev",
    "fit_third_order_response", "fit_third_order_step", "COEFFICIENT_NAMES",
    "interval_coefficients", "GOLUBEV_BOX", "GOLUBEV_OMEGA", "GOLUBEV_TIME",
]

@dataclasses.dataclass(frozen=True)
class Identification:
    """Result of :func:`identify` or :func:`identify_frequency_response`.

    Parameters
    ----------
    parameters : Parameters
        fitted parameters; the directions the data cannot see are held at ``p0`` (``h`` and,
        for poles/zeros, ``R``), only ``D``, ``delta``, ``C`` (and ``R``) are fitted.
    groups : Mapping[str, float]
        the identifiable groups at the fit (``D/h^2``, ``D/(h*delta)``, ``R*C``; plus ``R`` and
        ``C`` for a frequency response), SI units.
    residual : numpy.ndarray
        the residual vector at the solution (see the fitting function for its definition).
    max_abs_residual : float
    singular_values : numpy.ndarray
        singular values of d residual / d log(D, h, delta, R, C) at the fit, descending,
        divided by the largest: the near-zero ones are the unidentifiable directions.
    """

    parameters: Parameters
    groups: Mapping[str, float]
    residual: numpy.ndarray
    max_abs_residual: float
    singular_values: numpy.ndarray


_LOG_NAMES = ("D", "h", "delta", "R", "C")


def _with_logs(p0: Parameters, names: Sequence[str], x: numpy.ndarray) -> Parameters:
    """``p0`` with ``names`` set to ``exp(x)``, *not* range-checked.

    A least-squares iteration may step outside the usable ranges of
    :class:`~trilayer.runtime.model.params.Parameters` on its way (the model formulas are
    still defined there); only the fitted result is validated (:func:`_validated`).
    """
    p = object.__new__(Parameters)
    values = p0.as_dict() | {n: float(numpy.exp(v)) for n, v in zip(names, x)}
    for name, value in values.items():
        object.__setattr__(p, name, value)
    return p


def _validated(p: Parameters) -> Parameters:
    """The fitted parameters, range-checked: a fit outside the usable ranges raises."""
    try:
        return Parameters(**p.as_dict())
    except ValueError as error:
        raise ValueError(f"the fit converged outside the usable parameter ranges: {error}"
                         ) from None


def _fit(residual_of, p0: Parameters, free: Sequence[str], group_names: Sequence[str]
         ) -> Identification:
    """Least squares over ``log`` of the ``free`` parameters, then the full-rank diagnosis."""
    x0 = numpy.log([getattr(p0, n) for n in free])
    sol = scipy.optimize.least_squares(lambda x: residual_of(_with_logs(p0, free, x)), x0,
                                       method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                                       max_nfev=2000)
    fitted = _with_logs(p0, free, sol.x)
    r = residual_of(fitted)
    # Jacobian in all five log-parameters by central differences: exposes the null directions
    xall = numpy.log([getattr(fitted, n) for n in _LOG_NAMES])
    step = 1e-6
    columns = [(residual_of(_with_logs(fitted, _LOG_NAMES, xall + step * e))
                - residual_of(_with_logs(fitted, _LOG_NAMES, xall - step * e))) / (2 * step)
               for e in numpy.eye(len(_LOG_NAMES))]
    sv = numpy.linalg.svd(numpy.stack(columns, axis=1), compute_uv=False)
    allg = identifiable_groups(fitted) | {"C": fitted.C}
    return Identification(parameters=_validated(fitted),
                          groups=types.MappingProxyType({g: allg[g] for g in group_names}),
                          residual=r, max_abs_residual=float(numpy.max(numpy.abs(r))),
                          singular_values=sv / sv[0])


def _check_table(table: Any, name: str) -> dict[int, tuple[numpy.ndarray, numpy.ndarray]]:
    if not isinstance(table, Mapping) or not table:
        raise ValueError(f"{name} must be a non-empty mapping {{n_terms: (poles, zeros)}}")
    out = {}
    for n, entry in table.items():
        check_n_terms(n)
        try:
            poles, zeros = (numpy.asarray(c, dtype=float) for c in entry)
        except (TypeError, ValueError):
            raise ValueError(f"{name}[{n}] must be a pair (poles, zeros) of real arrays, "
                             f"got {entry!r}") from None
        if poles.shape != (n + 1,) or not (numpy.isfinite(poles).all() and (poles < 0).all()):
            raise ValueError(f"{name}[{n}] poles must be {n + 1} finite negative numbers, "
                             f"got {poles!r}")
        nonzero = zeros[zeros != 0]
        if zeros.ndim != 1 or nonzero.shape != (n,) or zeros.size > n + 1 or \
                not (numpy.isfinite(nonzero).all() and (nonzero < 0).all()):
            raise ValueError(f"{name}[{n}] zeros must be {n} finite negative numbers (plus "
                             f"optionally the zero at the origin), got {zeros!r}")
        out[n] = (poles, zeros)
    return out


def identify(table: Mapping[int, tuple[Any, Any]], p0: Parameters | None = None,
             sigma: Mapping[int, tuple[Any, Any]] | None = None) -> Identification:
    """Fit the physical parameters to a table of series poles and zeros (such as Table 2).

    The residual of each entry is ``log(|computed| / |given|)`` (relative error), or, if
    ``sigma`` is given, ``(|computed| - |given|) / sigma`` (e.g. the printed rounding,
    :func:`trilayer.runtime.paper.tables.table2_resolution`:
    then ``|residual| <= 1`` means the entry is reproduced to its printed digits). Entries are
    matched in order of ascending magnitude; the zero at the origin is structural and skipped.

    Poles and zeros depend on ``D/h^2``, ``D/(h*delta)`` and ``R*C`` only (:mod:`~trilayer.runtime.model.admittance`), so
    ``D``, ``delta`` and ``C`` are fitted with ``h`` and ``R`` held at ``p0``; the result's
    ``singular_values`` show the two null directions.

    Parameters
    ----------
    table : mapping ``{n_terms: (poles, zeros)}``
        negative real poles (``n_terms + 1``) and zeros (``n_terms`` non-zero ones).
    p0 : Parameters, optional
        start and the fixed ``h``, ``R``; default :func:`trilayer.runtime.model.params.paper`.
    sigma : mapping, optional
        absolute uncertainty of every entry, same layout as ``table``.

    Returns
    -------
    Identification
        with ``groups`` ``{"D/h^2", "D/(h*delta)", "R*C"}``.
    """
    table = _check_table(table, "table")
    p0 = paper() if p0 is None else check_parameters(p0)
    if sigma is not None and (not isinstance(sigma, Mapping) or set(sigma) != set(table)):
        raise ValueError(f"sigma must be a mapping with the keys of table {sorted(table)}, "
                         f"got {sigma!r}")
    given, scale = [], []
    for n, (poles, zeros) in table.items():
        order_p, order_z = numpy.argsort(-poles), numpy.argsort(-zeros[zeros != 0])
        given.append((n, -poles[order_p], -zeros[zeros != 0][order_z]))
        if sigma is not None:
            sp_, sz_ = (numpy.asarray(c, dtype=float) for c in sigma[n])
            sz_ = sz_[zeros != 0] if sz_.shape == zeros.shape else sz_
            if sp_.shape != poles.shape or sz_.shape != (n,) or (sp_ <= 0).any() or (sz_ <= 0).any():
                raise ValueError(f"sigma[{n}] must match table[{n}] with positive entries")
            scale.append((sp_[order_p], sz_[order_z]))

    def residual_of(p: Parameters) -> numpy.ndarray:
        out = []
        for k, (n, poles, zeros) in enumerate(given):
            computed_poles, computed_zeros = poles_zeros(p, n)
            cp, cz = -computed_poles, -computed_zeros[1:]
            if sigma is None:
                out += [numpy.log(cp / poles), numpy.log(cz / zeros)]
            else:
                out += [(cp - poles) / scale[k][0], (cz - zeros) / scale[k][1]]
        return numpy.concatenate(out)

    return _fit(residual_of, p0, ("D", "delta", "C"), ("D/h^2", "D/(h*delta)", "R*C"))


def identify_frequency_response(omega: Any, response: Any, p0: Parameters | None = None
                                ) -> Identification:
    """Fit the physical parameters to frequency-response data of the exact admittance.

    The residual is ``log(Y_model / Y_data)`` split into real part (log-magnitude error) and
    imaginary part (phase error, rad), at every frequency: a relative, frequency-weighted fit.
    ``D``, ``delta``, ``R``, ``C`` are fitted with ``h`` held at ``p0`` (``Y`` depends on
    ``D/h^2``, ``D/(h*delta)``, ``R``, ``C`` only).

    Parameters
    ----------
    omega : array_like, shape (n,)
        frequencies, rad/s, > 0.
    response : array_like of complex, shape (n,)
        measured ``Y(j omega)``, A/V, non-zero.
    p0 : Parameters, optional
        start and the fixed ``h``; default :func:`trilayer.runtime.model.params.paper`.

    Returns
    -------
    Identification
        with ``groups`` ``{"D/h^2", "D/(h*delta)", "R*C", "R", "C"}``.
    """
    w = check_nonnegative(omega, positive=True)
    y = numpy.asarray(response)
    if y.dtype.kind not in "iufc":
        raise TypeError(f"response must be complex, got dtype {y.dtype}")
    y = y.astype(complex)
    if w.ndim != 1 or y.shape != w.shape or w.size < 4:
        raise ValueError(f"omega and response must be 1-D of the same length >= 4, got shapes "
                         f"{w.shape} and {y.shape}")
    if not (numpy.isfinite(y).all() and (y != 0).all()):
        raise ValueError("response must be finite and non-zero at every frequency")
    p0 = paper() if p0 is None else check_parameters(p0)

    def residual_of(p: Parameters) -> numpy.ndarray:
        e = numpy.log(exact_response(p, w) / y)
        return numpy.concatenate([e.real, e.imag])

    return _fit(residual_of, p0, ("D", "delta", "R", "C"),
                ("D/h^2", "D/(h*delta)", "R*C", "R", "C"))



#: Default uncertainty box of the Golubev procedure: relative half-widths.
GOLUBEV_BOX: Mapping[str, float] = types.MappingProxyType(
    {"D": 0.1, "R": 0.1, "C": 0.1, "delta": 0.1})
#: Default sine-sweep frequencies, rad/s: the electrochemical poles (~0.5 rad/s) up to beyond
#: the ``1/(RC)`` pole and the third mechanical mode (~1.6e3 rad/s).
GOLUBEV_OMEGA = numpy.logspace(-2, 4, 241)
#: Default step-response sample times, s: from well below ``RC`` (~7e-4 s) to the settling of
#: the slowest diffusion mode (``1/0.58`` s).
GOLUBEV_TIME = numpy.logspace(-5, numpy.log10(30.0), 241)


def _coefficients(q: numpy.ndarray, c: numpy.ndarray) -> numpy.ndarray:
    """``(a1, a2, a3, b1, b2, b3)`` of ``sum_k c_k s/(s + q_k)``."""
    den = numpy.poly(-q)  # [1, b1, b2, b3]
    num = sum(ck * numpy.poly(-numpy.delete(q, k)) for k, ck in enumerate(c))  # [a1, a2, a3]
    return numpy.concatenate([num, den[1:]])


def _check_q0(q0: Any) -> numpy.ndarray:
    try:
        q = numpy.asarray(q0, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"q0 must be 3 initial pole magnitudes (rad/s), got {q0!r}") from None
    if q.shape != (3,) or not numpy.all(numpy.isfinite(q)) or numpy.any(q <= 0):
        raise ValueError(f"q0 must be 3 finite positive pole magnitudes (rad/s), got {q0!r}")
    return q


def _projection(M: numpy.ndarray, dM: numpy.ndarray, y: numpy.ndarray
                ) -> tuple[numpy.ndarray, numpy.ndarray, numpy.ndarray]:
    """Variable-projection residual ``r = M c - y`` (``c = M^+ y``) and its exact Jacobian.

    ``dM[:, k]`` is the derivative of column ``k`` of ``M`` with respect to the ``k``-th
    nonlinear parameter (each column depends on its own parameter only). With ``M = Q R`` and
    ``P = 1 - Q Q^T`` (Golub and Pereyra 1973, column-wise):
    ``dr/dx_k = c_k P dM_k - Q R^{-T} e_k (dM_k . r)``; the first term alone is Kaufman's
    approximation, the second vanishes at a zero-residual fit.

    Returns ``(r, c, J)``.
    """
    Q, R = numpy.linalg.qr(M)
    R_inv = scipy.linalg.solve_triangular(R, numpy.eye(R.shape[0]), check_finite=False)
    c = R_inv @ (Q.T @ y)
    r = M @ c - y
    Pd = dM - Q @ (Q.T @ dM)
    G = Q @ (R_inv.T * numpy.sum(dM * r[:, None], axis=0))  # column k: Q R^-T e_k (dM_k . r)
    return r, c, Pd * c - G


def _varpro(basis, target: numpy.ndarray, weight: numpy.ndarray, q0: numpy.ndarray
            ) -> tuple[numpy.ndarray, numpy.ndarray, float]:
    """Variable projection: ``min_q min_c ||weight (basis(q) c - target)||`` over ``log q``.

    ``basis(q)`` returns the (n_samples, 3) real matrix and its column-wise derivative with
    respect to ``log q``; the residues ``c`` enter linearly and are solved exactly for every
    ``q``, the Jacobian is analytic (:func:`_projection`). Returns ``(q, c, max weighted error)``.
    """
    y = target * weight
    last: dict = {}

    def inner(x):
        if "x" not in last or not numpy.array_equal(last["x"], x):  # fun, then jac at one x
            B, dB = basis(numpy.exp(x))
            last["x"], last["out"] = x.copy(), _projection(B * weight[:, None],
                                                           dB * weight[:, None], y)
        return last["out"]

    sol = scipy.optimize.least_squares(lambda x: inner(x)[0], numpy.log(q0),
                                       jac=lambda x: inner(x)[2], method="lm",
                                       xtol=1e-12, ftol=1e-12, max_nfev=4000)
    r, c, _ = inner(sol.x)
    q = numpy.exp(sol.x)
    order = numpy.argsort(q)
    return q[order], c[order], float(numpy.max(numpy.abs(r)))


def _sweep_basis(omega: numpy.ndarray, q: numpy.ndarray) -> tuple[numpy.ndarray, numpy.ndarray]:
    """``s/(s + q_k)`` at ``s = j omega`` (real parts stacked over imaginary parts), and its
    derivative with respect to ``log q_k``, ``-q_k s/(s + q_k)^2``; both (2 n, 3)."""
    s = 1j * omega[:, None]
    B = s / (s + q)
    dB = -B * q / (s + q)
    return numpy.concatenate([B.real, B.imag]), numpy.concatenate([dB.real, dB.imag])


def _step_basis(t: numpy.ndarray, q: numpy.ndarray) -> tuple[numpy.ndarray, numpy.ndarray]:
    """``exp(-q_k t)`` and its derivative with respect to ``log q_k``; both (n, 3)."""
    E = numpy.exp(-t[:, None] * q)
    return E, -t[:, None] * q * E


def fit_third_order_response(omega: Any, response: Any, q0: Any) -> tuple[numpy.ndarray, float]:
    """Fit ``sum_k c_k s/(s + q_k)`` (Eq. 11's structure, real poles) to ``Y(j omega)`` (sine sweep).

    Relative, frequency-weighted least squares: the error ``(Y_3 - Y)/|Y|`` at log-spaced
    frequencies, real and imaginary parts, by variable projection (poles by Levenberg-Marquardt
    on ``log q`` with the exact Golub-Pereyra Jacobian, residues linear): the nonlinear problem that Levy / Sanathanan-Koerner
    iterations with weight ``1/|Y|`` approximate, solved directly and without their
    ill-conditioned monomial basis. Real poles are assumed, as for every truncation of Eq. (9).

    Parameters
    ----------
    omega : array_like, shape (n,)
        rad/s, > 0.
    response : array_like of complex, shape (n,)
    q0 : array_like, shape (3,)
        initial pole magnitudes, rad/s (e.g. of the 2-term series model).

    Returns
    -------
    coefficients : numpy.ndarray, shape (6,)
        ``(a1, a2, a3, b1, b2, b3)``.
    max_relative_error : float
    """
    w = check_nonnegative(omega, "omega", positive=True)
    if w.ndim != 1 or w.size < 3:
        raise ValueError(f"omega must be a 1-D array of at least 3 frequencies (3 poles and 3 "
                         f"residues from 2 real residuals per frequency), got shape {w.shape}")
    y = check_samples(response, "response", w.shape, complex_ok=True, unit="A/V")
    if numpy.any(y == 0):
        raise ValueError("response must be nonzero at every frequency (the fit is relative, "
                         "weighted by 1/|response|)")
    weight = numpy.tile(1 / numpy.abs(y), 2)
    q, c, err = _varpro(lambda q: _sweep_basis(w, q), numpy.concatenate([y.real, y.imag]),
                        weight, _check_q0(q0))
    return _coefficients(q, c), err


def fit_third_order_step(t: Any, current: Any, q0: Any) -> tuple[numpy.ndarray, float]:
    """Fit the step response ``sum_k c_k exp(-q_k t)`` of Eq. (11)'s structure to sampled current.

    Time-domain least squares at log-spaced times, error normalised by ``max |i|``; same variable
    projection as :func:`fit_third_order_response`. ``Y_3(s) = sum_k c_k s/(s + q_k)`` has exactly
    this unit-step response.

    Parameters
    ----------
    t : array_like, shape (n,)
        sample times, s, ``>= 0``.
    current : array_like, shape (n,)
        the step response (current per volt), A/V.
    q0 : array_like, shape (3,)
        initial pole magnitudes, rad/s.

    Returns
    -------
    coefficients : numpy.ndarray, shape (6,)
        ``(a1, a2, a3, b1, b2, b3)``.
    max_error : float
        relative to ``max |i|``.
    """
    t = check_nonnegative(t, "t")
    if t.ndim != 1 or t.size < 6:
        raise ValueError(f"t must be a 1-D array of at least 6 sample times (3 poles and 3 "
                         f"residues), got shape {t.shape}")
    i = check_samples(current, "current", t.shape, unit="A/V")
    if not numpy.any(i != 0):
        raise ValueError("current must not be zero at every sample time")
    weight = numpy.full(t.size, 1 / numpy.max(numpy.abs(i)))
    q, c, err = _varpro(lambda q: _step_basis(t, q), i, weight, _check_q0(q0))
    return _coefficients(q, c), err


@dataclasses.dataclass(frozen=True)
class GolubevResult:
    """Result of :func:`golubev`.

    Parameters
    ----------
    interval : IntervalTF
        coefficient-wise hull of all fits, descending powers (Eq. 11's structure).
    coefficients : numpy.ndarray, shape (n_fits, 6)
        ``(a1, a2, a3, b1, b2, b3)`` of every fit.
    signals : tuple of str
        "sine sweep" or "step", per fit.
    members : tuple of Parameters
        the parameter vertex of every fit.
    errors : numpy.ndarray, shape (n_fits,)
        max weighted fit error of every fit (relative; see the two fitting functions).
    """

    interval: IntervalTF
    coefficients: numpy.ndarray
    signals: tuple[str, ...]
    members: tuple[Parameters, ...]
    errors: numpy.ndarray


def _box_members(p: Parameters, box: Mapping[str, float]) -> list[Parameters]:
    for name, r in box.items():
        if name not in ("D", "h", "delta", "R", "C") or not (0 <= r < 1):
            raise ValueError(f"box entry {name!r}: {r!r}; expected an electrochemical parameter "
                             "(D, h, delta, R, C) and a relative half-width in [0, 1)")
    names = list(box)
    members = [p]
    for signs in itertools.product((-1.0, 1.0), repeat=len(names)):
        members.append(p.with_(**{n: getattr(p, n) * (1 + sg * box[n])
                                  for n, sg in zip(names, signs)}))
    return members


def golubev(p: Parameters | None = None, box: Mapping[str, float] | None = None,
            omega: Any = None, t: Any = None, n_terms_time: int = 200,
            signals: Sequence[str] = ("sine sweep", "step")) -> GolubevResult:
    """Build the uncertain third-order admittance (Eq. 11) from the infinite-dimensional model.

    The "Golubev method" as described in Section 3.1: identify the infinite-dimensional model
    with a fixed low-order structure from its response to several input signals, over the
    parameter uncertainty, and keep the coefficient ranges. Here, precisely:

    1. members: the nominal ``p`` and every vertex of the box ``p_i (1 +- box[i])``
       (default :data:`GOLUBEV_BOX`, +-10 % on ``D``, ``R``, ``C``, ``delta``: 17 members);
    2. signals, for each member: a sine sweep (the exact ``Y(j omega)`` on ``omega``, default
       :data:`GOLUBEV_OMEGA`, fitted by :func:`fit_third_order_response`) and a voltage step
       (the current from :func:`step_current` with ``n_terms_time`` terms on ``t``, default
       :data:`GOLUBEV_TIME`, fitted by :func:`fit_third_order_step`), each started from the
       member's 2-term series poles (a third-order model of the same structure);
    3. intervals: the coefficient-wise minimum and maximum over all fits.

    Parameters
    ----------
    p : Parameters, optional
        nominal parameters (default :func:`paper`).
    box : mapping, optional
        relative half-widths of the parameter box.
    omega, t : array_like, optional
        sweep frequencies (rad/s) and step sample times (s).
    n_terms_time : int
        series terms of the time simulator.
    signals : sequence of str
        a non-empty subset of ``("sine sweep", "step")``.

    Returns
    -------
    GolubevResult

    Notes
    -----
    The coefficient-wise hull over-bounds the fitted models a lot: the coefficients of one fit
    are strongly correlated (``b3`` is the product of the three poles, each moving +-10-20 %
    over the box), and the sweep and step fits place the two fast poles differently (about
    9 and 120 rad/s vs 13 and 290 rad/s for Table 1). :func:`trilayer.runtime.report.figures_admittance.fig5`
    shows both the hull and the fitted members.

    The fits run on one BLAS thread (process-wide for the call): their linear algebra is small,
    and the coefficients are then the same whatever the caller's thread count.
    """
    p = paper() if p is None else check_parameters(p)
    signals = tuple(signals)
    if not signals or not set(signals) <= {"sine sweep", "step"}:
        raise ValueError(f"signals must be a non-empty subset of ('sine sweep', 'step'), "
                         f"got {signals!r}")
    members = _box_members(p, GOLUBEV_BOX if box is None else box)
    w = GOLUBEV_OMEGA if omega is None else check_nonnegative(omega, positive=True)
    tt = GOLUBEV_TIME if t is None else check_nonnegative(t, "t")
    fitters = {
        "sine sweep": lambda m, q0: fit_third_order_response(w, exact_response(m, w), q0),
        "step": lambda m, q0: fit_third_order_step(tt, step_current(m, tt, n_terms_time), q0),
    }
    coefficients, kinds, owners, errors = [], [], [], []
    # one BLAS thread: the fits' linear algebra is small (QR of (482, 3) matrices, 201-square
    # eigenproblems), where OpenBLAS threads cost ~4x the CPU time of the work, and the fitted
    # coefficients must not depend on the caller's thread count; process-wide for the call
    with threadpoolctl.threadpool_limits(1, user_api="blas"):
        for m in members:
            q0 = -poles_zeros(m, 2)[0]
            for signal in signals:
                coef, err = fitters[signal](m, q0)
                coefficients.append(coef)
                kinds.append(signal)
                owners.append(m)
                errors.append(err)
    coefficients = numpy.array(coefficients)
    lo, hi = coefficients.min(axis=0), coefficients.max(axis=0)
    interval = IntervalTF.from_intervals(
        num=[(lo[0], hi[0]), (lo[1], hi[1]), (lo[2], hi[2]), (0.0, 0.0)],
        den=[(1.0, 1.0), (lo[3], hi[3]), (lo[4], hi[4]), (lo[5], hi[5])])
    return GolubevResult(interval=interval, coefficients=coefficients, signals=tuple(kinds),
                         members=tuple(owners), errors=numpy.array(errors))




#: Names of the third-order coefficients, in the order of :func:`golubev`'s ``coefficients``.
COEFFICIENT_NAMES: tuple[str, ...] = ("a1", "a2", "a3", "b1", "b2", "b3")


def interval_coefficients(iv: IntervalTF) -> dict[str, tuple[float, float]]:
    """The named coefficient intervals of a third-order interval admittance.

    Parameters
    ----------
    iv : IntervalTF
        ``(a1 s^3 + a2 s^2 + a3 s) / (s^3 + b1 s^2 + b2 s + b3)`` with interval coefficients,
        descending powers (as built by :func:`golubev`).

    Returns
    -------
    dict
        ``{name: (lo, hi)}`` for the names of :data:`COEFFICIENT_NAMES`.

    Raises
    ------
    TypeError
        If ``iv`` is not an :class:`~trilayer.runtime.qft.interval.IntervalTF`.
    ValueError
        If it does not have the third-order structure (4 numerator, 4 denominator coefficients).
    """
    if not isinstance(iv, IntervalTF):
        raise TypeError(f"iv must be an IntervalTF, got {type(iv).__name__}")
    if iv.num_lo.shape != (4,) or iv.den_lo.shape != (4,):
        raise ValueError(f"iv must be third order (4 numerator and 4 denominator coefficients), "
                         f"got {iv.num_lo.shape[0]} and {iv.den_lo.shape[0]}")
    lo = numpy.concatenate([iv.num_lo[:3], iv.den_lo[1:]])
    hi = numpy.concatenate([iv.num_hi[:3], iv.den_hi[1:]])
    return {k: (float(a), float(b)) for k, a, b in zip(COEFFICIENT_NAMES, lo, hi)}
