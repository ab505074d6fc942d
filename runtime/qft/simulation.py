"""Batched time simulation of the closed loops of a plant family, and step-response metrics.

The closed loop of every member (:func:`~trilayer.runtime.qft.families.closed_loop_family`) is
discretised exactly by one batched matrix exponential and propagated for all members together
(a loop over time steps, none over members).  Time signals are ``(m, n_t)``, time last.

Exactness
---------
Between samples the inputs are assumed piecewise linear (``hold="foh"``, what
``control.forced_response`` assumes) or piecewise constant (``hold="zoh"``).  Under that
assumption the discretisation by the matrix exponential of the augmented matrix is exact, so the
result equals ``control.forced_response`` of each member on the same grid up to rounding.  A step
applied at ``t = 0`` is a constant input on the grid: both holds treat it exactly.

Stiffness
---------
Controllers with poles spread over many decades (the paper's Eq. (40) has poles near -56,
-6.3e4 and -2.1e7 and coefficients spanning 1e13) are never realised from raw polynomial
coefficients: :func:`well_scaled_realisation` builds a cascade of first- and second-order
sections from zeros, poles and gain and equilibrates it with a diagonal similarity.

Accuracy floor of a biproper controller with a huge high-frequency gain: in any state-space
form the controller output is ``u = D_G e + C_G x_G`` with ``D_G = G(inf)``, so at low
frequency ``G(0) e`` is the difference of two terms ``|G(inf)/G(0)|`` times larger, and the
closed-loop matrix holds ``A_P - B_P D_G C_P`` in which the plant's own dynamics are rounded at
that scale.  In double precision this costs about ``eps |G(inf)/G(0)|`` relative: 2e-5 for
Eq. (40) (``G(inf) = 3.24e10``, ``G(0) = 0.34``).  The test measures ~1.5e-5 of the step
amplitude against an exact (mpmath) step response; python-control's state-space
interconnection ``control.feedback(control.ss(G) * P, 1)`` with ``forced_response`` sits at the
same level (1.5e-5 on a second-order plant).  Only a closed-loop *transfer function* formed by
polynomial products avoids it (3e-9 there), which is no route for high-order plant families.
The printed coefficients of Eq. (40) have three significant digits, so the floor is far below
the model's own uncertainty.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import math

import numpy as np

from .families import INPUT_NAMES, ClosedLoopFamily
from .specs import StepSpec
from .validation import check_real, complex_array, real_array, short_repr

__all__ = [
    "FamilyTimeResponse",
    "StepMetrics",
    "ResponseMetrics",
    "expm_batched",
    "discretise",
    "simulate_family",
    "simulate_delay_family",
    "step_metrics",
    "step_envelope",
]


Signal = float | np.ndarray | Callable[[np.ndarray], np.ndarray] | None


# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FamilyTimeResponse:
    """Time responses of every member of a closed-loop family.

    Attributes
    ----------
    time : numpy.ndarray
        ``(n_t,)``.
    output : numpy.ndarray
        Plant output ``y`` per member, ``(m, n_t)``.
    control : numpy.ndarray
        Controller output ``u`` per member, ``(m, n_t)``.
    error : numpy.ndarray
        Tracking error ``r - y`` per member, ``(m, n_t)``.
    extra : numpy.ndarray
        The plant's extra outputs, ``(n_extra, m, n_t)``.
    inputs : numpy.ndarray
        The four exogenous input signals on the grid, ``(4, n_t)``, order :data:`INPUT_NAMES`.
    hold : str
        ``"foh"`` or ``"zoh"``: the inter-sample assumption under which the result is exact.
    """

    time: np.ndarray
    output: np.ndarray
    control: np.ndarray
    error: np.ndarray
    extra: np.ndarray
    inputs: np.ndarray
    hold: str


def _real(value: Any, name: str) -> np.ndarray:
    """``value`` as a float array, or a TypeError naming ``name`` (never drops an imaginary part)."""
    return real_array(name, value)


def _signal(value: Signal, t: np.ndarray, name: str) -> np.ndarray:
    """An exogenous signal sampled on the grid: None/0, a step amplitude, samples or a callable."""
    if value is None:
        return np.zeros_like(t)
    if callable(value):
        out = _real(value(t), name)
        if out.shape != t.shape:
            raise ValueError(f"{name}: callable returned shape {out.shape}, expected {t.shape} (one value per time)")
    elif np.ndim(value) == 0:
        out = np.full_like(t, _real(value, name))  # a step applied at the first grid time
    else:
        out = _real(value, name)
        if out.shape != t.shape:
            raise ValueError(f"{name}: expected a scalar step amplitude, a callable or samples of shape "
                             f"{t.shape}, got shape {out.shape}")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name}: contains NaN or inf")
    return out


def _uniform_grid(t: np.ndarray) -> float:
    t = _real(t, "t")
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t: expected a 1-D time grid with at least 2 points, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t: contains NaN or inf")
    dt = (t[-1] - t[0]) / (t.size - 1)
    if not dt > 0 or not np.allclose(np.diff(t), dt, rtol=1e-9, atol=0.0):
        raise ValueError(f"t: expected a uniform, increasing grid, got steps from {np.diff(t).min()} "
                         f"to {np.diff(t).max()}")
    return float(dt)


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


def simulate_family(system: ClosedLoopFamily, t: np.ndarray, reference: Signal = None,
                    input_disturbance: Signal = None, output_disturbance: Signal = None,
                    sensor_noise: Signal = None, hold: str = "foh", block: int = 256) -> FamilyTimeResponse:
    """Simulate every member of a closed-loop family from rest, all members at once.

    Parameters
    ----------
    system : ClosedLoopFamily
        From :func:`closed_loop_family`.
    t : numpy.ndarray
        Uniform time grid ``(n_t,)``; the state is zero at ``t[0]``.
    reference, input_disturbance, output_disturbance, sensor_noise : float, array, callable or None
        Exogenous signals shared by all members: ``None`` (zero), a float (a step of that
        amplitude applied at ``t[0]``), samples of shape ``(n_t,)`` or a callable of ``t``.
    hold : {"foh", "zoh"}
        Inter-sample assumption: ``"foh"`` (linear interpolation, as ``control.forced_response``)
        or ``"zoh"`` (piecewise constant).  The result is exact under the chosen assumption.
    block : int
        Number of time steps whose input terms are formed in one array operation (memory
        ``m * N * block`` floats); does not change the result.

    Returns
    -------
    FamilyTimeResponse

    Examples
    --------
    >>> import control, numpy as np
    >>> from trilayer.runtime import qft
    >>> plants = [control.tf([k], [1.0, 1.0]) for k in (1.0, 2.0)]
    >>> G = qft.Controller((qft.Gain(5.0), qft.Integrator(), qft.RealZero(1.0)))
    >>> loops = qft.closed_loop_family(plants, G)
    >>> res = qft.simulate_family(loops, np.linspace(0.0, 5.0, 501), reference=1.0)
    >>> res.output.shape, bool(abs(res.output[:, -1] - 1.0).max() < 1e-3)
    ((2, 501), True)
    """
    if not isinstance(system, ClosedLoopFamily):
        raise TypeError(f"system: expected a ClosedLoopFamily (see closed_loop_family), got {type(system).__name__}")
    dt = _uniform_grid(t)
    t = _real(t, "t")
    if not (isinstance(block, (int, np.integer)) and block >= 1):
        raise ValueError(f"block: expected a positive integer, got {block!r}")
    w = np.stack([_signal(v, t, name) for v, name in zip(
        (reference, input_disturbance, output_disturbance, sensor_noise), INPUT_NAMES)])
    if hold not in ("foh", "zoh"):
        raise ValueError(f"hold: expected 'foh' or 'zoh', got {hold!r}")
    active = np.flatnonzero(np.any(w != 0.0, axis=1))  # propagate only the inputs that are used
    c, d = np.moveaxis(system.c, -1, 0), np.moveaxis(system.d, -1, 0)
    m, nx, nt = system.n_members, system.a.shape[0], t.size
    z = np.einsum("mqk,kt->qmt", d, w)  # feedthrough part of every output
    if active.size and nx:
        phi, g0, g1 = system.discretised(dt, hold)
        _propagate(z, c, phi, g0[:, :, active], g1[:, :, active] if hold == "foh" else None,
                   w[active], block)
    return FamilyTimeResponse(time=t, output=z[0], control=z[1], error=z[2], extra=z[3:],
                              inputs=w, hold=hold)


#: Floats of one member chunk's step matrix: chunks this small stay in the CPU cache for all
#: time steps (measured on the 2-core machine: 0.57 us per member and step in chunks of 64
#: members of 43 states, 0.94 us with all 628 members at once, which streams 8 MB per step).
_CHUNK_FLOATS = 2**17


def _propagate(z: np.ndarray, c: np.ndarray, phi: np.ndarray, g0: np.ndarray, g1: np.ndarray | None,
               w: np.ndarray, block: int) -> None:
    """Add ``C x`` of the recursion ``x[j+1] = phi x[j] + g0 w[j] (+ g1 w[j+1])``, ``x[0] = 0``,
    to the outputs ``z`` (q, m, n_t), in place.

    One matrix-vector product per step does the whole update: each member's step matrix is
    ``[phi | g0 | g1]`` and its vector ``[x[j]; w[j]; w[j+1]]``, the inputs written into the
    vectors of a whole block of steps beforehand; members go in chunks that stay in cache, time
    steps in blocks whose outputs are one batched matrix product.

    The outputs are ``C x[j+1] = (C [phi | g0 | g1]) [x[j]; w[j]; w[j+1]]``, not ``C`` applied
    to the new state: with a controller of huge high-frequency gain the control row of ``C``
    holds entries of ~1e13 (the paper's Eq. (40)) whose terms cancel to a control voltage near
    1, so ``C x`` is rounded at ``eps |C| |x|`` (~4e-6 V: the voltages fell on a ``2^-18``
    grid and jittered by 1e-5 from step to step). ``C phi`` has moderate entries (the fast
    controller modes are damped out within a step: 2e2 instead of 1.3e13 in the test), so the
    control output is as accurate as the plant output.
    """
    m, nx = phi.shape[:2]
    steps = [phi, g0] + ([] if g1 is None else [g1])
    width = nx + sum(g.shape[2] for g in steps[1:])
    chunk = max(1, _CHUNK_FLOATS // (nx * width))
    nt = w.shape[1]
    for lo in range(0, m, chunk):
        rows = slice(lo, min(lo + chunk, m))
        step = np.concatenate([g[rows] for g in steps], axis=2)  # (mc, nx, width)
        out = np.ascontiguousarray(np.swapaxes(c[rows] @ step, 1, 2))  # (mc, width, q)
        x = np.zeros((step.shape[0], nx, 1))
        for start in range(0, nt - 1, block):
            stop = min(start + block, nt - 1)  # steps start -> start+1, ..., stop-1 -> stop
            v = np.empty((stop - start + 1, step.shape[0], width, 1))
            v[0, :, :nx] = x
            col = nx
            for shift, g in zip((0, 1), steps[1:]):  # w[j] beside x[j], then w[j+1] (foh)
                k = g.shape[2]
                v[:stop - start, :, col:col + k, 0] = w[:, start + shift:stop + shift].T[:, None, :]
                col += k
            for j in range(stop - start):
                np.matmul(step, v[j], out=v[j + 1, :, :nx])
            x = v[-1, :, :nx].copy()
            vectors = np.swapaxes(v[:-1, :, :, 0], 0, 1)       # (mc, steps, width), a view
            z[:, rows, start + 1:stop + 1] += np.moveaxis(np.matmul(vectors, out), 2, 0)
# ---------------------------------------------------------------------------------------------
# Time-domain metrics
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StepMetrics:
    """Step-response metrics per member (``(m,)`` arrays), ``control.step_info`` definitions.

    Overshoot is a fraction of the final value (``step_info`` reports percent).  A metric that
    does not exist on the simulated horizon is ``inf`` (never reached the rise level, left the
    settling band at the last sample, unstable member, zero final value).

    Attributes
    ----------
    final_value, overshoot, undershoot, settling_time, rise_time, peak, peak_time : numpy.ndarray
        Per member.
    steady_state_error : numpy.ndarray
        ``|r - final_value| / |r|`` per member (``inf`` for unstable members).
    peak_control : numpy.ndarray
        ``max |u|`` per member.
    settling_band : float
        The band used.
    """

    final_value: np.ndarray
    overshoot: np.ndarray
    undershoot: np.ndarray
    settling_time: np.ndarray
    rise_time: np.ndarray
    peak: np.ndarray
    peak_time: np.ndarray
    steady_state_error: np.ndarray
    peak_control: np.ndarray
    settling_band: float


def step_metrics(t: np.ndarray, y: np.ndarray, final_value: np.ndarray, reference: float = 1.0,
                 settling_band: float = 0.02, rise_limits: tuple[float, float] = (0.1, 0.9),
                 control_effort: np.ndarray | None = None) -> StepMetrics:
    """Overshoot, settling and rise time, peak and steady-state error of step responses.

    Definitions follow ``control.step_info`` on the samples (no interpolation): rise time from
    the first sample at ``rise_limits[0]`` to the first at ``rise_limits[1]`` of the final value;
    settling time is the first sample after the last one with ``|y/y_final - 1| >= band``.

    Parameters
    ----------
    t : numpy.ndarray
        Time grid ``(n_t,)``.
    y : numpy.ndarray
        Responses ``(m, n_t)``.
    final_value : numpy.ndarray
        ``y(inf)`` per member ``(m,)`` (e.g. the closed-loop static gain times the step); a
        non-finite value marks a member without a final value (unstable).
    reference : float
        Step amplitude, for the steady-state error.
    settling_band : float
        Relative half-width of the settling band.
    rise_limits : (float, float)
        Fractions of the final value that define the rise time.
    control_effort : numpy.ndarray, optional
        Control signals ``(m, n_t)`` for ``peak_control`` (else zeros).

    Returns
    -------
    StepMetrics
    """
    t = real_array("t", t, "s")
    y = np.atleast_2d(real_array("y", y))
    if t.ndim != 1 or y.ndim != 2 or y.shape[1] != t.size:
        raise ValueError(f"y: expected shape (m, {t.size}) matching t, got {y.shape}")
    try:
        yf = np.broadcast_to(real_array("final_value", final_value), y.shape[:1]).copy()
    except ValueError:
        raise ValueError(f"final_value: expected a scalar or one value per member ({y.shape[0]},), "
                         f"got shape {np.shape(final_value)}") from None
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise ValueError(f"t: expected a finite, strictly increasing time grid, got {short_repr(t)}")
    settling_band = check_real("settling_band", settling_band)
    reference = check_real("reference", reference)
    if not np.all(np.isfinite(y)):
        raise ValueError("y: contains NaN or inf")
    if not (0 < settling_band < 1):
        raise ValueError(f"settling_band: expected 0 < band < 1, got {settling_band!r}")
    if not (0 <= rise_limits[0] < rise_limits[1] <= 1):
        raise ValueError(f"rise_limits: expected 0 <= lo < hi <= 1, got {rise_limits!r}")
    if reference == 0 or not math.isfinite(reference):
        raise ValueError(f"reference: expected a finite non-zero step amplitude, got {reference!r}")
    valid = np.isfinite(yf) & (yf != 0)
    safe = np.where(valid, yf, 1.0)[:, None]
    sign = np.sign(safe)
    rows = np.arange(y.shape[0])

    def first_time(mask: np.ndarray) -> np.ndarray:
        hit = mask.any(axis=1)
        return np.where(hit, t[np.argmax(mask, axis=1)], np.inf)

    rise = first_time(sign * (y - rise_limits[1] * safe) >= 0) - first_time(sign * (y - rise_limits[0] * safe) >= 0)
    outside = np.abs(y / safe - 1.0) >= settling_band
    last = y.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1)
    settle = np.where(~outside.any(axis=1), t[0],
                      np.where(last >= y.shape[1] - 1, np.inf, t[np.minimum(last + 1, y.shape[1] - 1)]))
    over = np.maximum((sign * y).max(axis=1) - np.abs(safe[:, 0]), 0.0) / np.abs(safe[:, 0])
    under = np.maximum(-(sign * y).min(axis=1), 0.0) / np.abs(safe[:, 0])
    ipk = np.argmax(np.abs(y), axis=1)
    peak, peak_time = np.abs(y[rows, ipk]), t[ipk]
    sse = np.abs(reference - np.where(np.isfinite(yf), yf, np.inf)) / abs(reference)
    inf = np.full(y.shape[0], np.inf)
    peak_u = np.zeros(y.shape[0]) if control_effort is None else np.max(np.abs(control_effort), axis=1)
    return StepMetrics(
        final_value=yf,
        overshoot=np.where(valid, over, inf),
        undershoot=np.where(valid, under, inf),
        settling_time=np.where(valid, settle, inf),
        rise_time=np.where(valid, np.where(np.isnan(rise), np.inf, rise), inf),
        peak=peak, peak_time=peak_time,
        steady_state_error=np.where(np.isfinite(yf), sse, inf),
        peak_control=peak_u, settling_band=float(settling_band))


def step_envelope(t: np.ndarray, spec: StepSpec, amplitude: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Time-domain tolerance envelope of a step spec, for plots.

    Upper: ``(1 + overshoot) A`` until the settling time, then ``(1 + band) A``; lower: ``-inf``
    until the settling time, then ``(1 - band) A`` (NaN where a side is unconstrained, so that
    matplotlib leaves it blank).

    Parameters
    ----------
    t : numpy.ndarray
        Time grid.
    spec : StepSpec
        The requirements.
    amplitude : float
        Step amplitude ``A``.

    Returns
    -------
    lower, upper : numpy.ndarray
    """
    if not isinstance(spec, StepSpec):
        raise TypeError(f"spec: expected a StepSpec, got {spec!r}")
    t = real_array("t", t, "s")
    band = spec.settling_band
    ts = spec.settling_time if spec.settling_time is not None else np.inf
    top = (1 + spec.overshoot) if spec.overshoot is not None else np.nan
    upper = np.where(t < ts, top, 1 + band) * amplitude
    lower = np.where(t < ts, np.nan, (1 - band) * amplitude)
    return lower, upper


@dataclass(frozen=True)
class ResponseMetrics:
    """Peak values of a family's response to one test signal or disturbance (``(m,)`` arrays).

    Attributes
    ----------
    name : str
        The test (e.g. ``"input_disturbance_step"`` or a signal name).
    peak_output, peak_error, peak_control : numpy.ndarray
        ``max |y|``, ``max |r - y|`` and ``max |u|`` over the horizon.
    rms_error : numpy.ndarray
        Root mean square of ``r - y`` over the horizon.
    final_output : numpy.ndarray
        ``y`` at the last sample.
    peak_extra : numpy.ndarray
        ``max |extra_k|`` per extra plant output, ``(n_extra, m)``.
    """

    name: str
    peak_output: np.ndarray
    peak_error: np.ndarray
    peak_control: np.ndarray
    rms_error: np.ndarray
    final_output: np.ndarray
    peak_extra: np.ndarray


    @classmethod
    def from_response(cls, name: str, res: FamilyTimeResponse) -> "ResponseMetrics":
        """Peak values of one family time response.

        Parameters
        ----------
        name : str
            The test's name.
        res : FamilyTimeResponse
            The simulated responses.

        Returns
        -------
        ResponseMetrics
        """
        return cls(name, np.abs(res.output).max(axis=1), np.abs(res.error).max(axis=1),
                   np.abs(res.control).max(axis=1), np.sqrt(np.mean(res.error ** 2, axis=1)),
                   res.output[:, -1].copy(), np.abs(res.extra).max(axis=2))




# ---------------------------------------------------------------------------------------------
# Delay plants: a delay line on the samples
# ---------------------------------------------------------------------------------------------
def _open_interconnection(plant: Any, controller: Any, prefilter: Any) -> tuple[np.ndarray, ...]:
    """Plant, controller and prefilter with the (delayed) plant input ``v`` as an input.

    States ``[x_P, x_G, x_F]``, inputs ``[v, r, d_o, n]``; output rows ``y``, ``u`` and the extra
    plant outputs. Returns batch-first ``A (m, N, N)``, ``B (m, N, 4)``, ``C (m, q, N)``,
    ``D (m, q, 4)``. There is no feedback inside: ``u`` reaches the plant only through the delay
    line, so no loop equation has to be solved here.
    """
    from .realisation import well_scaled_realisation

    ap, bp, cp, dp = plant.rational.batch_first()  # (m, n, n), (m, n, 1), (m, p, n), (m, p, 1)
    ag, bg, cg, dg = well_scaled_realisation(controller, "controller")
    if prefilter is None:
        af, bf, cf, df = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    else:
        af, bf, cf, df = well_scaled_realisation(prefilter, "prefilter")
    m, n, ng, nf = ap.shape[0], ap.shape[1], ag.shape[0], af.shape[0]
    cp0, dp0 = cp[:, :1, :], dp[:, :1, :]
    zeros = lambda *shape: np.zeros((m,) + shape)  # noqa: E731
    b_ = lambda x: np.broadcast_to(x, (m,) + np.shape(x))  # noqa: E731
    # e = Cf x_F + Df r - Cp0 x_P - Dp0 v - d_o - n
    ex = np.concatenate([-cp0, zeros(1, ng), b_(cf)], axis=2)
    ew = np.concatenate([-dp0, b_(df), -np.ones((m, 1, 1)), -np.ones((m, 1, 1))], axis=2)
    a = np.concatenate([
        np.concatenate([ap, zeros(n, ng + nf)], axis=2),
        np.concatenate([zeros(ng, n), b_(ag), zeros(ng, nf)], axis=2) + bg[None] @ ex,
        np.concatenate([zeros(nf, n + ng), b_(af)], axis=2)], axis=1)
    b = np.concatenate([
        np.concatenate([bp, zeros(n, 3)], axis=2),
        bg[None] @ ew,
        np.concatenate([zeros(nf, 1), b_(bf), zeros(nf, 2)], axis=2)], axis=1)
    cu = np.concatenate([zeros(1, n + ng + nf)], axis=2) + dg[None] @ ex
    cu[:, :, n:n + ng] += cg[None]
    du = dg[None] @ ew
    cy = np.concatenate([cp, zeros(cp.shape[1], ng + nf)], axis=2)
    dy = np.concatenate([dp, zeros(dp.shape[1], 3)], axis=2)
    dy[:, 0, 2] = 1.0  # y = C0 x_P + D0 v + d_o
    c = np.concatenate([cy[:, :1], cu, cy[:, 1:]], axis=1)
    d = np.concatenate([dy[:, :1], du, dy[:, 1:]], axis=1)
    return a, b, c, d


def _delay_line(history: np.ndarray, whole: np.ndarray, frac: np.ndarray, pos: int, n_known: int,
                right: bool) -> tuple[np.ndarray, np.ndarray]:
    """The delayed signal at sample position ``pos - whole - frac`` (``frac`` in [0, 1)), linear
    between samples and zero before the first sample; exactly at the first sample, ``right``
    selects its value (right limit) or the zero before it. Samples ``0 .. n_known - 1`` of
    ``history`` are known. Returns ``(known, gamma)``: the value is ``known + gamma * s`` with
    ``s`` the first unknown sample (``gamma > 0`` only for delays below one step)."""
    rows = np.arange(history.shape[0])
    k_hi = pos - whole  # the later sample of the interpolation: position k_hi - frac
    on_sample = frac == 0.0
    w_hi = np.where(on_sample, 1.0, 1.0 - frac)
    w_lo = np.where(on_sample, 0.0, frac)
    before = (k_hi < 0) | (~on_sample & (k_hi <= 0)) | (on_sample & (k_hi == 0) & (not right) & (whole > 0))
    last = history.shape[1] - 1
    val = np.where(k_hi < n_known, w_hi * history[rows, np.clip(k_hi, 0, last)], 0.0)
    val = val + w_lo * history[rows, np.clip(k_hi - 1, 0, last)]
    gamma = np.where((k_hi == n_known) & ~before, w_hi, 0.0)
    return np.where(before, 0.0, val), np.where(before, 0.0, gamma)


def simulate_delay_family(plant: Any, controller: Any, t: np.ndarray, prefilter: Any = None,
                          reference: Signal = None, input_disturbance: Signal = None,
                          output_disturbance: Signal = None, sensor_noise: Signal = None) -> FamilyTimeResponse:
    """Simulate the closed loops of a delay family from rest, the delay as a delay line.

    The plant input of member ``i`` is ``v_i(t) = (u_i + d_i)(t - tau_i)``, read from the stored
    samples of ``u + d_i`` (zero before ``t[0]``), linear between samples; plant, controller and
    prefilter are discretised exactly for piecewise-linear inputs (first-order hold, one batched
    matrix exponential), so the delay itself is exact (no rational approximation) and the only
    error is the linear interpolation of the control signal between samples: second order in the
    step for a delay that is a multiple of the step, plus a first-order smear of the first jump
    of ``u`` otherwise (measured in the tests against a method-of-steps reference). A delay below
    one step (also zero) makes the newest sample implicit; it is solved exactly (one linear
    equation per member and step); with zero delay the result agrees with
    :func:`simulate_family` (exact for the rational loop) to second order in the step.

    Parameters
    ----------
    plant : DelayFamily
        The plant family with its delays.
    controller, prefilter : control.LTI or Controller
        ``G`` and ``F`` (``F = 1`` when None).
    t : numpy.ndarray
        Uniform time grid ``(n_t,)``.
    reference, input_disturbance, output_disturbance, sensor_noise : float, array, callable or None
        As in :func:`simulate_family` (``input_disturbance`` is delayed with ``u``: it enters at the
        plant input, before the delay).

    Returns
    -------
    FamilyTimeResponse
        ``hold`` is ``"foh"``.

    Examples
    --------
    >>> import control, numpy as np
    >>> from trilayer.runtime import qft
    >>> fam = qft.delay_family([control.tf([1.0], [1.0, 1.0])], 0.5)
    >>> res = qft.simulate_delay_family(fam, qft.Controller((qft.Gain(1.0),)), np.linspace(0, 2, 201), reference=1.0)
    >>> float(res.output[0, 50]), round(float(res.output[0, 100]), 4)  # zero until the delay has passed
    (0.0, 0.3935)
    """
    from .delay import DelayFamily

    if not isinstance(plant, DelayFamily):
        raise TypeError(f"plant: expected a DelayFamily (qft.delay_family), got {type(plant).__name__}")
    dt = _uniform_grid(t)
    t = _real(t, "t")
    w = np.stack([_signal(v, t, name) for v, name in zip(
        (reference, input_disturbance, output_disturbance, sensor_noise), INPUT_NAMES)])
    a, b, c, d = _open_interconnection(plant, controller, prefilter)
    m, nt = plant.n_members, t.size
    phi, g0, g1 = discretise(a, b, dt, "foh")
    ex = w[[0, 2, 3]]  # the inputs r, d_o, n of the interconnection; column 0 is v
    di = w[1]
    ratio = plant.delay / dt
    whole = np.floor(ratio + 1e-9).astype(int)
    frac = np.where(np.abs(ratio - np.round(ratio)) <= 1e-9, 0.0, ratio - whole)
    cu, duv, duw = c[:, 1, :], d[:, 1, 0], d[:, 1, 1:]
    g1v, g0v = g1[:, :, 0], g0[:, :, 0]
    s = np.zeros((m, nt))  # samples of u + d_i, the delay line's input
    v_at = np.zeros((m, nt))  # v at each sample (left limit)
    u = np.zeros((m, nt))
    xs = np.zeros((m, nt, a.shape[1]))
    # t[0]: the state is zero; v_0 is implicit only for a zero delay
    known, gamma = _delay_line(s, whole, frac, 0, 0, right=True)
    u0 = duw @ ex[:, 0]
    u[:, 0] = (u0 + duv * (known + gamma * di[0])) / (1.0 - duv * gamma)  # u_0 = u0 + duv v_0
    v_at[:, 0] = known + gamma * (u[:, 0] + di[0])
    s[:, 0] = u[:, 0] + di[0]
    x = np.zeros((m, a.shape[1]))
    v_start = v_at[:, 0]
    # the first jump of u + d_i (at t[0]) reaches the plant inside step `whole` when the delay is
    # not a multiple of the step: v is 0 before it and linear from s_0 after it, integrated
    # exactly over the remaining part h = (1 - frac) dt (time-scaled discretisation)
    split = np.flatnonzero(frac > 0)
    if split.size:
        r = (1.0 - frac[split])[:, None, None]
        _, g0_h, g1_h = discretise(a[split] * r, b[split, :, :1] * r, dt, "foh")
    for j in range(nt - 1):
        known, gamma = _delay_line(s, whole, frac, j + 1, j + 1, right=False)
        g1v_j, extra = g1v, 0.0
        jump = split[whole[split] == j] if split.size else split
        if jump.size:
            sel = np.searchsorted(split, jump)
            g1v_j = g1v.copy()
            g1v_j[jump] = g1_h[sel, :, 0]
            extra = np.zeros_like(x)
            extra[jump] = g0_h[sel, :, 0] * s[jump, 0][:, None]
        xt = np.einsum("mik,mk->mi", phi, x) + g0v * v_start[:, None] + g0[:, :, 1:] @ ex[:, j] \
            + g1[:, :, 1:] @ ex[:, j + 1] + extra
        a_part = np.einsum("mn,mn->m", cu, xt) + duw @ ex[:, j + 1]
        b_gain = np.einsum("mn,mn->m", cu, g1v_j) + duv
        den = 1.0 - b_gain * gamma
        if np.any(np.abs(den) < 1e-12):
            raise ValueError("controller: the loop is ill-posed at a delay below one time step (1 - D = 0)")
        u[:, j + 1] = (a_part + b_gain * (known + gamma * di[j + 1])) / den
        v_end = known + gamma * (u[:, j + 1] + di[j + 1])
        x = xt + g1v_j * v_end[:, None]
        xs[:, j + 1] = x
        v_at[:, j + 1] = v_end
        s[:, j + 1] = u[:, j + 1] + di[j + 1]
        v_start, _ = _delay_line(s, whole, frac, j + 1, j + 2, right=True)
    outputs = np.einsum("mqn,mtn->qmt", c, xs) + d[:, :, :1].transpose(1, 0, 2) * v_at[None] \
        + np.einsum("mqk,kt->qmt", d[:, :, 1:], ex)
    y = outputs[0]
    return FamilyTimeResponse(time=t, output=y, control=u, error=w[0][None, :] - y, extra=outputs[2:],
                              inputs=w, hold="foh")
