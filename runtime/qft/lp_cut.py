"""The loop shaper's first cut: a sequential linear programme over the controller numerator.

In the spirit of Chait, Chen and Hollot: the poles fixed, the numerator coefficients as LP
variables (``scipy.optimize.linprog``); at each design frequency the nominal loop is kept in a
phase sector (a trust region) and in one magnitude interval allowed at every grid phase of the
sector, ``|L0| >= lo`` replaced by a chord and ``|L0| <= hi`` by inscribed chords (a polygon
inside the allowed region). See :mod:`~trilayer.runtime.qft.loopshape` for the whole method.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.optimize

from .bound_table import BoundTable
from .controller import Controller
from .elements import Gain
from .shaping_problem import ShapingProblem, merge_gains

__all__ = ["lp_first_cut"]


def _sector_interval(table: BoundTable, f: int, centre: float, half: float, mag: float,
                     margin: float) -> tuple[float, float] | None:
    """A magnitude interval (dB) allowed at every grid phase of the sector
    ``centre +- half`` at frequency ``f``, the one nearest to ``mag``."""
    grid = table.phases
    rel = np.mod(grid - (centre - half), 360.0)
    inside = np.flatnonzero(rel <= 2 * half)
    # add the grid neighbours that bracket the sector edges
    edges = [int(np.argmin(np.mod((centre - half) - grid, 360.0))),
             int(np.argmin(np.mod(grid - (centre + half), 360.0)))]
    idx = np.unique(np.concatenate([inside, edges]))
    lo, hi = table.lo[f, idx], table.hi[f, idx]  # (n_s, n_i)
    cands = []
    for a, b in zip(lo[0], hi[0]):
        if a > b:
            continue
        for ls, hs in zip(lo[1:], hi[1:]):
            ov = np.minimum(b, hs) - np.maximum(a, ls)
            ov = np.where(ls <= hs, ov, -np.inf)
            t = int(np.argmax(ov))
            if not ov[t] >= 0:  # no overlap (an infinite overlap is fine)
                a, b = np.inf, -np.inf
                break
            a, b = max(a, ls[t]), min(b, hs[t])
        a, b = a + margin, b - margin
        if a <= b:
            cands.append((a, b))
    if not cands:
        return None
    dist = [0.0 if a <= mag <= b else min(abs(mag - a), abs(mag - b)) for a, b in cands]
    return cands[int(np.argmin(dist))]


def _lp_step(prob: ShapingProblem, ctrl: Controller, half_deg: float,
             penalty: float = 100.0) -> Controller | None:
    """One elastic linear programme: the poles of ``ctrl`` fixed, its numerator re-optimised.

    Variables: the numerator coefficients ``c_k`` of ``N(s) = sum c_k (s/omega_s)**k`` (scaled
    by their current values), upper bounds ``t_q >= |G(j w_q)|`` at 20 cost frequencies from the
    last design frequency on (an outer octagon of each disc), and one slack per design frequency
    on the magnitude constraints (relative to the bound magnitude), so that the LP is always
    feasible and a violating start moves toward the bounds. The objective is the trapezoid sum
    of ``t_q`` over frequency (an L1 proxy of :func:`feedback_cost`) plus a penalty on the
    slacks. The phase-sector constraints are hard (the current numerator satisfies them: it is
    the trust region).
    """
    table = prob.table
    w = table.omega
    # den_part: the fixed poles, DC-normalised (integrators kept as 1/s)
    den_part = Controller(tuple(
        e for e in Controller.from_zpk([], ctrl.poles, 1.0).elements if not isinstance(e, Gain)))
    m = int(ctrl.zeros.size)
    n_f = w.size
    ws = float(np.sqrt(w.min() * w.max()))
    s = 1j * w / ws
    basis = (prob.p0 * den_part.at_omega(w))[:, None] * s[:, None] ** np.arange(m + 1)
    k_num = ctrl.gain / den_part.gain
    c_cur = (k_num * np.atleast_1d(np.poly(ctrl.zeros)).real[::-1]) * ws ** np.arange(m + 1)  # ascending
    sigma = np.maximum(np.abs(c_cur), 1e-3 * np.abs(c_cur).max())
    basis = basis * sigma  # columns scaled: the variables are y_k = c_k / sigma_k
    loop = basis @ (c_cur / sigma)
    mag = 20 * np.log10(np.abs(loop))
    ph = np.degrees(np.angle(loop))
    w_c = prob.omega_last * np.geomspace(1.0, 1e4, 20)
    g_basis = (den_part.at_omega(w_c)[:, None] * (1j * w_c[:, None] / ws) ** np.arange(m + 1)) * sigma
    n_c = w_c.size
    n_var = m + 1 + n_c + n_f  # y (m+1), t (n_c), slacks (n_f)
    rows, rhs = [], []

    def row(f: int, theta_deg: float, part: str, sign: float, scale: float, slack: bool) -> None:
        rot = basis[f] * np.exp(-1j * np.radians(theta_deg))
        r = np.zeros(n_var)
        r[: m + 1] = sign * (rot.imag if part == "im" else rot.real) / scale
        if slack:
            r[m + 1 + n_c + f] = -1.0
        rows.append(r)

    for f in range(n_f):
        iv = _sector_interval(table, f, ph[f], half_deg, mag[f], prob.margin_db)
        a_deg, b_deg = ph[f] - half_deg, ph[f] + half_deg
        cur = abs(loop[f])
        row(f, a_deg, "im", -1.0, cur, False)  # Im(L e^{-j a}) >= 0
        rhs.append(0.0)
        row(f, b_deg, "im", 1.0, cur, False)  # Im(L e^{-j b}) <= 0
        rhs.append(0.0)
        if iv is None:
            continue
        lo, hi = iv
        if np.isfinite(lo):  # chord: Re(L e^{-j c}) >= lo implies |L| >= lo
            row(f, ph[f], "re", -1.0, 10 ** (lo / 20), True)
            rhs.append(-1.0)
        if np.isfinite(hi):  # inscribed chords of the arc |L| = hi
            n_ch = 4
            for q in range(n_ch):
                th = a_deg + (q + 0.5) * 2 * half_deg / n_ch
                row(f, th, "re", 1.0, 10 ** (hi / 20) * math.cos(math.radians(half_deg / n_ch)), True)
                rhs.append(1.0)
    g_now = np.abs(g_basis @ (c_cur / sigma))
    for q in range(n_c):  # t_q >= Re(G e^{-j theta}) for 8 directions: |G| <= t_q / cos(22.5 deg)
        scale = max(g_now[q], 1e-300)
        for theta in np.arange(8) * (np.pi / 4):
            r = np.zeros(n_var)
            r[: m + 1] = (g_basis[q] * np.exp(-1j * theta)).real / scale
            r[m + 1 + q] = -1.0 / scale
            rows.append(r)
            rhs.append(0.0)
    weight = np.zeros(n_c)
    dw = np.diff(w_c)
    weight[:-1] += 0.5 * dw
    weight[1:] += 0.5 * dw
    cost = np.zeros(n_var)
    cost[m + 1: m + 1 + n_c] = weight / max(float(weight @ g_now), 1e-300)
    cost[m + 1 + n_c:] = penalty
    y_max = 1e4 * np.abs(c_cur / sigma).max()
    res = scipy.optimize.linprog(
        cost, A_ub=np.array(rows), b_ub=np.array(rhs),
        bounds=[(-y_max, y_max)] * (m + 1) + [(0, None)] * (n_c + n_f), method="highs",
    )
    if res.status != 0:
        return None
    coef = res.x[: m + 1] * sigma
    desc = np.trim_zeros((coef / ws ** np.arange(m + 1))[::-1], "f")  # descending powers of s
    if desc.size == 0:
        return None
    z = np.roots(desc) if desc.size > 1 else np.zeros(0)
    z = np.where(z.real > 0, -z.real + 1j * z.imag, z)  # reflect right half-plane zeros
    try:
        num = Controller.from_zpk(z, [], desc[0])
    except ValueError:
        return None
    return Controller(num.elements + den_part.elements)



def lp_first_cut(prob: ShapingProblem, ctrl: Controller, iterations: int, half_deg: float,
                 history: list) -> Controller:
    """Sequential LP with a phase trust region: a step is accepted when it lowers the merit
    function (:meth:`ShapingProblem.merit`) and keeps the nominal loop stable; otherwise the
    sector is halved.

    Parameters
    ----------
    prob : ShapingProblem
    ctrl : Controller
        Start: its poles are kept, its numerator re-optimised.
    iterations : int
        Most linear programmes.
    half_deg : float
        Half-width (deg) of the phase sector (the trust region) at the start.
    history : list
        Receives ``("lp", cost, worst margin dB)``.

    Returns
    -------
    Controller
    """
    cur, cur_f = ctrl, prob.merit(ctrl)
    half = half_deg
    for _ in range(iterations):
        new = _lp_step(prob, cur, half)
        new = merge_gains(new) if new is not None else None
        if new is not None and prob.merit(new) < cur_f - 1e-9 and prob.fast_stable(new) is not False:
            cur, cur_f = new, prob.merit(new)
            half = min(1.5 * half, half_deg)
        else:
            half /= 2
            if half < 1.0:
                break
    sc = prob.score(cur)
    history.append(("lp", float(10 ** sc[1]), float(sc[0] + prob.margin_db)))
    return cur
