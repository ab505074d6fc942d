"""Batched time simulation of the closed loops of a plant family.

The closed loop of every member (:func:`~trilayer.runtime.qft.families.closed_loop_family`) is
discretised exactly by one batched matrix exponential (:mod:`.discretisation`; steps ``2^k``
times a cached one by doubling it) and propagated for all members together by a blocked
recursion (a loop over blocks of time steps, none over members; see :func:`_propagate`).
Time signals are
``(m, n_t)``, time last.  Step metrics are in :mod:`.time_metrics`, delay families are
simulated by :mod:`.delay_simulation`.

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
coefficients.  Inside the loop (:func:`closed_loop_family`) a strictly proper controller with
distinct poles is realised in parallel form
(:func:`~trilayer.runtime.qft.realisation.parallel_realisation`: partial fractions, chains for
clusters of nearby real poles); the others (Eq. (40) is biproper) as the cascade of first- and
second-order sections of :func:`well_scaled_realisation`, equilibrated with a diagonal
similarity.  The realisation decides whether the loop can be simulated in double precision at
all: with a high-gain automatic design of the actuator (zpk gain ~4.5e14) the cascade made the
closed-loop matrix so non-normal (slow eigenvalues with condition numbers 1e10-1e11 after
balancing) that the one-step matrix had spectral radius 1.02 although every pole has
``Re <= -0.9``, and the steps diverged; in parallel form the same loop's steps agree with a
40-digit exponential to 2e-8 of the amplitude (control voltage 9e-5), see the README.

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
the model's own uncertainty.  The *outputs* are not formed as ``C x`` of the new state (the
control row of ``C`` would cancel ~1e10 terms at every sample and round the voltage to a
``2^-18`` grid) but from ``C phi``, ``C gamma0``, ``C gamma1``, in which the fast controller
modes have decayed: the control voltage is then as accurate as the plant output (7e-6 of the
amplitude against the exact response in the test, where ``C x`` gave 2.8e-5 with sample-to-sample
jumps of 6e-5).
"""

from __future__ import annotations

import numpy as np

from .delay_simulation import simulate_delay_family  # noqa: F401 (re-export)
from .discretisation import MAX_EXPM_NORM, discretise, expm_batched  # noqa: F401 (re-export)
from .families import ClosedLoopFamily
from .time_metrics import ResponseMetrics, StepMetrics, step_envelope, step_metrics  # noqa: F401 (re-export)
from .time_signals import FamilyTimeResponse, Signal, sampled_inputs

# the other names of the former simulation module are re-exported from their new modules
__all__ = ["simulate_family"]


# ---------------------------------------------------------------------------------------------


def simulate_family(system: ClosedLoopFamily, t: np.ndarray, reference: Signal = None,
                    input_disturbance: Signal = None, output_disturbance: Signal = None,
                    sensor_noise: Signal = None, hold: str = "foh", block: int = 16) -> FamilyTimeResponse:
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
        Time steps per block of the blocked recursion (the state is carried from block to block
        by ``phi^block``; the outputs inside a block are batched matrix products): changes the
        result only by rounding.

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
    dt, t, w = sampled_inputs(t, reference, input_disturbance, output_disturbance, sensor_noise)
    if not (isinstance(block, (int, np.integer)) and block >= 1):
        raise ValueError(f"block: expected a positive integer, got {block!r}")
    if hold not in ("foh", "zoh"):
        raise ValueError(f"hold: expected 'foh' or 'zoh', got {hold!r}")
    active = np.flatnonzero(np.any(w != 0.0, axis=1))  # propagate only the inputs that are used
    c, d = np.moveaxis(system.c, -1, 0), np.moveaxis(system.d, -1, 0)
    nx = system.a.shape[0]
    z = np.einsum("mqk,kt->qmt", d, w)  # feedthrough part of every output
    if active.size and nx:
        phi, g0, g1 = system.discretised(dt, hold)
        _propagate(z, c, phi, g0[:, :, active], g1[:, :, active] if hold == "foh" else None,
                   w[active], block)
    return FamilyTimeResponse(time=t, output=z[0], control=z[1], error=z[2], extra=z[3:],
                              inputs=w, hold=hold)


#: Members propagated together: their block matrices (``(K q) x N`` and ``N x N``) stay in the
#: CPU cache while the recursion runs over the blocks.
_MEMBER_CHUNK = 64


def _powers(phi: np.ndarray, first: np.ndarray, count: int, left: bool) -> np.ndarray:
    """``first phi^r`` (``left``) or ``phi^r first`` for ``r = 0 .. count-1``, stacked on axis 1."""
    out = [first]
    for _ in range(count - 1):
        out.append(out[-1] @ phi if left else phi @ out[-1])
    return np.stack(out, axis=1)


def _matrix_power(a: np.ndarray, power: int) -> np.ndarray:
    """``a^power`` of a stack ``(m, n, n)`` by repeated squaring, ``power >= 1``."""
    result, base = None, a
    while power:
        if power & 1:
            result = base if result is None else result @ base
        power >>= 1
        if power:
            base = base @ base
    return result


def _propagate(z: np.ndarray, c: np.ndarray, phi: np.ndarray, g0: np.ndarray, g1: np.ndarray | None,
               w: np.ndarray, block: int) -> None:
    """Add ``C x`` of the recursion ``x[j+1] = phi x[j] + g0 w[j] (+ g1 w[j+1])``, ``x[0] = 0``,
    to the outputs ``z`` (q, m, n_t), in place: a blocked recursion of ``K = block`` steps.

    Within a block starting at ``x[j]`` the outputs are
    ``y[j+i] = C phi^i x[j] + sum_l (C phi^(i-1-l) g0 w[j+l] + C phi^(i-1-l) g1 w[j+l+1])``,
    ``i = 1..K``, and the next block starts at ``x[j+K] = phi^K x[j] + R [w[j] .. w[j+K]]``.
    Only the ``n_t / K`` block-start states are computed one after the other (one
    ``phi^K`` product each); the outputs of all blocks are then two batched matrix products,
    ``[C phi; ..; C phi^K] [x[0], x[K], ..]`` and a block-Toeplitz matrix of the Markov
    parameters ``C phi^r g`` times the (shared) input windows.  For ``K`` of about 16 this is
    3-4 times fewer operations than one step at a time.

    ``C`` is never applied to a state: the rows are ``(C phi) phi^(i-1)`` and ``C g0``,
    ``C g1``.  With a controller of huge high-frequency gain the control row of ``C`` holds
    entries of ~1e13 (the paper's Eq. (40)) whose terms cancel to a control voltage near 1, so
    ``C x`` is rounded at ``eps |C| |x|`` (~4e-6 V); ``C phi`` has moderate entries (the fast
    controller modes are damped out within a step), so the control output is as accurate as the
    plant output.
    """
    m, nx = phi.shape[:2]
    k, nt = w.shape
    K = int(block)
    n_blocks = -(-(nt - 1) // K)
    wp = np.zeros((k, n_blocks * K + 1))
    wp[:, :nt] = w
    # windows[b] = [w[bK], .., w[bK+K]] flattened sample-major: (k (K+1), n_blocks)
    idx = np.arange(n_blocks)[None, :] * K + np.arange(K + 1)[:, None]
    windows = np.moveaxis(wp[:, idx], 0, 1).reshape((K + 1) * k, n_blocks)
    for lo in range(0, m, _MEMBER_CHUNK):
        rows = slice(lo, min(lo + _MEMBER_CHUNK, m))
        p, cc = phi[rows], c[rows]
        q = cc.shape[1]
        obs = _powers(p, cc @ p, K, left=True)                     # C phi^i, i=1..K: (mc, K, q, nx)
        gs = [g0[rows]] + ([] if g1 is None else [g1[rows]])
        toeplitz = np.zeros((p.shape[0], K, q, K + 1, k))
        reach = np.zeros((p.shape[0], nx, K + 1, k))
        for shift, g in enumerate(gs):                                 # shift 0: g0 w[l], 1: g1 w[l+1]
            markov = np.concatenate([(cc @ g)[:, None], np.einsum("mrqn,mnk->mrqk", obs[:, :K - 1], g)],
                                    axis=1)                            # C phi^r g, r=0..K-1
            for i in range(1, K + 1):                                  # output y[j+i]
                for l in range(i):                                     # input sample l + shift
                    toeplitz[:, i - 1, :, l + shift] += markov[:, i - 1 - l]
            forward = _powers(p, g, K, left=False)                     # phi^r g, r=0..K-1
            reach[:, :, shift:K + shift] += np.moveaxis(forward[:, ::-1], 1, 2)
        phik = _matrix_power(p, K)
        forced_state = reach.reshape(p.shape[0], nx, (K + 1) * k) @ windows  # (mc, nx, n_blocks)
        starts = np.empty((p.shape[0], nx, n_blocks))
        x = np.zeros((p.shape[0], nx, 1))
        for b in range(n_blocks):
            starts[:, :, b] = x[:, :, 0]
            x = phik @ x + forced_state[:, :, b:b + 1]
        y = obs.reshape(p.shape[0], K * q, nx) @ starts + toeplitz.reshape(p.shape[0], K * q, (K + 1) * k) @ windows
        y = np.moveaxis(y.reshape(p.shape[0], K, q, n_blocks), 2, 0)   # (q, mc, K, n_blocks)
        y = np.swapaxes(y, 2, 3).reshape(q, p.shape[0], n_blocks * K)   # time 1 .. n_blocks K
        z[:, rows, 1:] += y[:, :, :nt - 1]
