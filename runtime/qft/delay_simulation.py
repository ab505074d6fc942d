"""Time simulation of the closed loops of a delay family, the delay as a delay line on the samples.

Plant, controller and prefilter are discretised exactly for piecewise-linear inputs
(:func:`~trilayer.runtime.qft.discretisation.discretise`); the delayed plant input is read from
the stored samples of the control signal, so the delay itself needs no rational approximation.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .delay import DelayFamily
from .discretisation import discretise
from .realisation import well_scaled_realisation
from .time_signals import FamilyTimeResponse, Signal, sampled_inputs

__all__ = ["simulate_delay_family"]


def _open_interconnection(plant: Any, controller: Any, prefilter: Any) -> tuple[np.ndarray, ...]:
    """Plant, controller and prefilter with the (delayed) plant input ``v`` as an input.

    States ``[x_P, x_G, x_F]``, inputs ``[v, r, d_o, n]``; output rows ``y``, ``u`` and the extra
    plant outputs. Returns batch-first ``A (m, N, N)``, ``B (m, N, 4)``, ``C (m, q, N)``,
    ``D (m, q, 4)``. There is no feedback inside: ``u`` reaches the plant only through the delay
    line, so no loop equation has to be solved here.
    """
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
    if not isinstance(plant, DelayFamily):
        raise TypeError(f"plant: expected a DelayFamily (qft.delay_family), got {type(plant).__name__}")
    dt, t, w = sampled_inputs(t, reference, input_disturbance, output_disturbance, sensor_noise)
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
