"""Batched time simulation of the closed loops of a plant family.

The closed loop of every member (:func:`~trilayer.runtime.qft.families.closed_loop_family`) is
discretised exactly by one batched matrix exponential (:mod:`.discretisation`) and propagated
for all members together (a loop over time steps, none over members).  Time signals are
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
the model's own uncertainty.  The *outputs* are not formed as ``C x`` of the new state (the
control row of ``C`` would cancel ~1e10 terms at every sample and round the voltage to a
``2^-18`` grid) but from the step vector, ``C [phi | g0 | g1]``, in which the fast controller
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
