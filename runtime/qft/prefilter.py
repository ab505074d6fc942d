"""Automatic prefilter design for 2-DOF QFT tracking.

With the loop closed, every member ``i`` of the family has ``T_i = L_i / (1 + L_i)``; the
tracking specification ``B_L(w) <= |F(jw) T_i(jw)| <= B_U(w)`` for all members is a band on the
prefilter magnitude alone::

    lo_F(w) = B_L(w) / min_i |T_i(jw)|   <=   |F(jw)|   <=   hi_F(w) = B_U(w) / max_i |T_i(jw)|

A frequency with ``lo_F > hi_F`` cannot be fixed by any prefilter (the loop leaves too much
spread: the tracking bounds were not met). Otherwise :func:`design_prefilter` searches for the
lowest order ``n = 1, 2, ...`` of a DC-normalised ``F`` (``n`` poles, real or one complex pair
per two, and fewer zeros) whose magnitude stays inside the band with the largest worst-case
margin (dB), by deterministic multi-start Nelder-Mead over log corner frequencies and damping
logits; the first order whose margin reaches ``margin_db`` is returned.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.optimize

from .controller import Controller
from .elements import ComplexPole, Gain, RealPole, RealZero
from .validation import check_omega, magnitude, check_real

__all__ = ["PrefilterResult", "prefilter_band", "design_prefilter"]


@dataclasses.dataclass(frozen=True)
class PrefilterResult:
    """Outcome of :func:`design_prefilter`.

    Attributes
    ----------
    prefilter : Controller
        The prefilter ``F`` (best found, also when infeasible).
    feasible : bool
        Every member meets ``B_L <= |F T_i| <= B_U`` at every given frequency with the
        requested margin.
    order : int
        Number of poles of ``F``.
    omega : numpy.ndarray
        Frequencies of the check (rad/s).
    lower_margin_db, upper_margin_db : numpy.ndarray
        ``min_i 20 log10(|F T_i| / B_L)`` and ``min_i 20 log10(B_U / |F T_i|)`` per frequency
        (``+inf`` where that side of the specification is absent).
    margin_db : float
        Worst of both margins over all frequencies.
    blocking : tuple of float
        Frequencies where no prefilter can meet the specification (``lo_F > hi_F``).
    dc_gain : float
        ``F(0)``.
    message : str
    """

    prefilter: Controller
    feasible: bool
    order: int
    omega: np.ndarray
    lower_margin_db: np.ndarray
    upper_margin_db: np.ndarray
    margin_db: float
    blocking: tuple
    dc_gain: float
    message: str


def _magnitude(spec: Any, omega: np.ndarray, name: str) -> np.ndarray:
    """|B(j omega)| of a tolerance bound (see :func:`~trilayer.runtime.qft.validation.magnitude`), or
    NaN everywhere for None (no bound)."""
    return np.full(omega.shape, np.nan) if spec is None else magnitude(spec, omega, name)


def prefilter_band(closed_loop: Any, omega: Any, lower: Any, upper: Any) -> tuple[np.ndarray, np.ndarray]:
    """Allowed prefilter magnitude band ``(lo_F, hi_F)`` in dB per frequency.

    Parameters
    ----------
    closed_loop : array_like, complex, shape (n_members, n_omega)
        ``T_i(j omega)`` of the family members (e.g. from :func:`~trilayer.runtime.qft.families.closed_loop_response`).
    omega : array_like, shape (n_omega,)
    lower, upper : callable, array_like, python-control LTI or None
        ``B_L`` and ``B_U`` (magnitudes; ``None`` drops that side).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        ``lo_F`` (``-inf`` where there is no lower bound) and ``hi_F`` (``+inf`` without upper).
    """
    w = check_omega(omega)
    t = np.abs(np.asarray(closed_loop, dtype=complex))
    if t.ndim != 2 or t.shape[1] != w.size or t.shape[0] == 0:
        raise ValueError(f"closed_loop must have shape (n_members, {w.size}), got {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(t == 0):
        raise ValueError("closed_loop must be finite and nonzero")
    if lower is None and upper is None:
        raise ValueError("at least one of lower and upper must be given")
    bl, bu = _magnitude(lower, w, "lower"), _magnitude(upper, w, "upper")
    with np.errstate(divide="ignore"):
        lo = np.where(np.isnan(bl), -np.inf, 20 * np.log10(bl) - 20 * np.log10(t.min(axis=0)))
        hi = np.where(np.isnan(bu), np.inf, 20 * np.log10(bu) - 20 * np.log10(t.max(axis=0)))
    return lo, hi


def _structures(order: int) -> list[tuple[int, int, int]]:
    """(n_real_poles, n_complex_pairs, n_real_zeros) with ``order`` poles, fewest zeros first."""
    out = []
    for pairs in range(order // 2 + 1):
        for zeros in range(order):
            out.append((order - 2 * pairs, pairs, zeros))
    return sorted(out, key=lambda s: (s[2], -s[1]))


def _build(x: np.ndarray, shape: tuple[int, int, int], gain: float) -> Controller:
    n_real, n_pairs, n_zeros = shape
    els: list = [Gain(gain)]
    pos = 0
    for _ in range(n_real):
        els.append(RealPole(math.exp(x[pos])))
        pos += 1
    for _ in range(n_pairs):
        # the logit is clipped first (exp overflows beyond ~709; sigmoid(+-30) is clipped anyway)
        zeta = float(np.clip(1.0 / (1.0 + math.exp(-min(max(x[pos + 1], -30.0), 30.0))), 0.05, 0.9999))
        els.append(ComplexPole(math.exp(x[pos]), zeta))
        pos += 2
    for _ in range(n_zeros):
        els.append(RealZero(math.exp(x[pos])))
        pos += 1
    return Controller(tuple(els))


def design_prefilter(
    closed_loop: Any,
    omega: Any,
    lower: Any,
    upper: Any,
    *,
    dc_gain: float | None = 1.0,
    max_order: int = 4,
    margin_db: float = 0.0,
    maxiter: int = 2000,
    stability: Any = None,
) -> PrefilterResult:
    """Lowest-order prefilter with ``B_L <= |F T_i| <= B_U`` for every member.

    Parameters
    ----------
    closed_loop : array_like, complex, shape (n_members, n_omega)
        ``T_i(j omega)`` of the members to be checked (use many members and a dense grid:
        the design is only as good as this sample).
    omega : array_like, shape (n_omega,)
        Frequencies (rad/s) where the specification applies.
    lower, upper : callable, array_like, python-control LTI or None
        Tolerance models ``B_L``, ``B_U`` (magnitudes per omega).
    dc_gain : float or None
        ``F(0)``; ``None`` lets the optimiser choose the gain as well.
    max_order : int
        Highest number of prefilter poles tried, in [1, 12].
    margin_db : float
        Required worst-case margin in dB.
    maxiter : int
        Nelder-Mead evaluations per start, in [1, 100000].
    stability : StabilityCheck, optional
        :func:`~trilayer.runtime.qft.closed_loop_stability` of the loop whose ``closed_loop`` is
        given (the values alone cannot show an unstable member). When it finds an unstable
        member the result is never feasible: its message says the prefilter is not applicable
        and names the unstable members.

    Returns
    -------
    PrefilterResult
        ``feasible`` False with ``blocking`` frequencies when the band is empty somewhere, or
        with the best (least violating) prefilter when no order up to ``max_order`` works.

    Examples
    --------
    >>> import numpy as np
    >>> from trilayer.runtime import qft
    >>> omega = np.logspace(-1, 1, 30)
    >>> T = 1.0 / (1.0 + 1j * omega[None, :] / np.array([[2.0], [3.0]]))  # two members
    >>> res = qft.design_prefilter(T, omega, lower=0.5 / (1 + (omega / 1.0) ** 2), upper=1.2)
    >>> res.feasible
    True
    """
    w = np.asarray(omega, dtype=float)
    if stability is not None and not hasattr(stability, "not_applicable"):
        raise TypeError(f"stability must be a StabilityCheck (qft.closed_loop_stability), got {type(stability).__name__}")
    lo, hi = prefilter_band(closed_loop, w, lower, upper)
    if dc_gain is not None:
        dc_gain = check_real("dc_gain", dc_gain, nonzero=True)
    if isinstance(max_order, bool) or not isinstance(max_order, (int, np.integer)) or not 1 <= max_order <= 12:
        raise ValueError(f"max_order must be an integer in [1, 12], got {max_order!r}")
    if isinstance(maxiter, bool) or not isinstance(maxiter, (int, np.integer)) or not 1 <= maxiter <= 100_000:
        raise ValueError(f"maxiter must be an integer in [1, 100000], got {maxiter!r}")
    if isinstance(margin_db, bool) or not isinstance(margin_db, (int, float, np.number)) \
            or not math.isfinite(margin_db):
        raise ValueError(f"margin_db must be a finite number of dB, got {margin_db!r}")
    t = np.abs(np.asarray(closed_loop, dtype=complex))
    blocking = tuple(float(x) for x in w[lo > hi])
    pos = w[w > 0]
    w_lo, w_hi = (pos.min(), pos.max()) if pos.size else (1.0, 10.0)
    if w_hi <= w_lo:
        w_lo, w_hi = w_lo / 10, w_hi * 10

    def margins(f: Controller) -> tuple[np.ndarray, np.ndarray]:
        mag = 20 * np.log10(np.abs(f.at_omega(w)))
        return mag - lo, hi - mag

    def worst(f: Controller) -> float:
        a, b = margins(f)
        return float(min(a.min(), b.min()))

    best, best_m, best_order = Controller((Gain(dc_gain if dc_gain is not None else 1.0),)), -math.inf, 0
    if not blocking:
        lim = (math.log(w_lo) - math.log(1e3), math.log(w_hi) + math.log(1e3))
        w2 = w * w
        finite_lo, finite_hi = np.isfinite(lo), np.isfinite(hi)

        def worst_x(x: np.ndarray, shape: tuple[int, int, int], gain: float) -> float:
            # the worst margin of _build(x, shape, gain), straight from the parameters: one
            # numpy expression over all frequencies, no Controller per evaluation
            mag = np.full(w.shape, 20.0 * math.log10(abs(gain)))
            n_real, n_pairs, n_zeros = shape
            if n_real:
                mag -= 10.0 * np.log10(1.0 + w2[None, :] * np.exp(-2.0 * x[:n_real])[:, None]).sum(axis=0)
            if n_pairs:
                q = x[n_real: n_real + 2 * n_pairs].reshape(n_pairs, 2)
                zeta = np.clip(1.0 / (1.0 + np.exp(-np.clip(q[:, 1], -30.0, 30.0))), 0.05, 0.9999)[:, None]
                u2 = w2[None, :] * np.exp(-2.0 * q[:, 0])[:, None]
                mag -= 10.0 * np.log10((1.0 - u2) ** 2 + 4.0 * zeta * zeta * u2).sum(axis=0)
            if n_zeros:
                z = x[n_real + 2 * n_pairs: n_real + 2 * n_pairs + n_zeros]
                mag += 10.0 * np.log10(1.0 + w2[None, :] * np.exp(-2.0 * z)[:, None]).sum(axis=0)
            a = np.where(finite_lo, mag - lo, np.inf)
            b = np.where(finite_hi, hi - mag, np.inf)
            return float(min(a.min(), b.min()))

        for order in range(1, max_order + 1):
            f, m = _best_of_order(order, worst_x, w_lo, w_hi, lim, dc_gain, maxiter)
            if m > best_m:
                best, best_m, best_order = f, m, order
            if m >= margin_db:
                break
    a, b = margins(best)
    # per-frequency margins of the members themselves (not only the band), for the report
    fmag = np.abs(best.at_omega(w))[None, :] * t
    bl, bu = _magnitude(lower, w, "lower"), _magnitude(upper, w, "upper")
    with np.errstate(divide="ignore", invalid="ignore"):
        lower_m = np.where(np.isnan(bl), np.inf, (20 * np.log10(fmag / bl)).min(axis=0))
        upper_m = np.where(np.isnan(bu), np.inf, (20 * np.log10(bu / fmag)).min(axis=0))
    total = float(min(lower_m.min(), upper_m.min()))
    feasible = not blocking and total >= margin_db
    if blocking:
        msg = ("infeasible: no prefilter can meet the tracking specification at omega = "
               + ", ".join(f"{x:.4g}" for x in blocking)
               + " rad/s (the spread of |T| over the family exceeds B_U/B_L there: "
               "the loop does not meet its tracking bounds)")
    elif feasible:
        msg = f"feasible: order {best_order}, worst margin {total:.3g} dB"
    else:
        msg = (f"infeasible up to order {max_order}: best worst-case margin {total:.3g} dB "
               f"(required {margin_db:.3g} dB) at omega = {w[np.argmin(np.minimum(lower_m, upper_m))]:.4g} rad/s")
    unstable = None if stability is None else stability.not_applicable
    if unstable is not None:  # |F T_i| of an unstable loop says nothing about its response
        feasible, msg = False, f"{unstable}; best prefilter on the given values: {msg}"
    dc = float(np.real(best(0.0)))
    return PrefilterResult(best, feasible, best_order, w.copy(), lower_m, upper_m, total, blocking, dc, msg)


def _best_of_order(
    order: int,
    worst: Callable[[np.ndarray, tuple[int, int, int], float], float],
    w_lo: float,
    w_hi: float,
    lim: tuple[float, float],
    dc_gain: float | None,
    maxiter: int,
) -> tuple[Controller, float]:
    """Best prefilter with ``order`` poles over the structures and deterministic starts."""
    best, best_m = None, -math.inf
    grid = np.log(np.geomspace(w_lo, w_hi, 5))
    for shape in _structures(order):
        n_real, n_pairs, n_zeros = shape
        n_freq = n_real + n_pairs + n_zeros

        def objective(x: np.ndarray) -> float:
            freqs = np.concatenate([x[:n_real], x[n_real: n_real + 2 * n_pairs: 2], x[n_real + 2 * n_pairs: n_real + 2 * n_pairs + n_zeros]])
            out = np.sum(np.maximum(0, freqs - lim[1]) + np.maximum(0, lim[0] - freqs))
            if out > 0:
                return 1e3 + out
            gain = math.exp(x[-1]) if dc_gain is None else dc_gain
            return -worst(x, shape, gain)

        # starts: corner frequencies on a coarse log grid (all poles together), zeros above
        for g in grid[::2] if n_freq > 1 else grid:
            x0 = np.concatenate([
                np.full(n_real, g),
                np.ravel([[g, 0.5] for _ in range(n_pairs)]) if n_pairs else np.zeros(0),
                np.full(n_zeros, g + 1.0),
                np.zeros(1 if dc_gain is None else 0),
            ])
            x0 = x0 + 0.05 * np.arange(x0.size)  # break symmetry deterministically
            res = scipy.optimize.minimize(
                objective, x0, method="Nelder-Mead",
                options={"maxiter": maxiter, "maxfev": maxiter, "xatol": 1e-5, "fatol": 1e-7,
                         "adaptive": True},
            )
            m = -res.fun
            if m > best_m:
                gain = math.exp(res.x[-1]) if dc_gain is None else dc_gain
                best, best_m = _build(res.x, shape, gain), m
    return best, best_m


