"""Certified verification of a finished design over a whole parameter box and every frequency.

A *box plant* (:class:`BoxPlant`) is an uncertain family given as a box of parameters
``x in [lo, hi]`` (interval coefficients, physical parameters, or both) with two paths:

* ``enclose(lo, hi, w_lo, w_hi)`` - a rigorous :class:`~.enclosures.Sector` containing
  ``P(j w; x)`` for every ``x`` in each sub-box and every ``w`` in each frequency interval
  (``w_hi`` may be ``inf``: the high-frequency tail, a modulus bound);
* ``evaluate(x, omega)`` - the value of single members at single frequencies, by an independent
  path (used for lower bounds and to check counterexamples).

:func:`certify_specs` runs a branch and bound per closed-loop spec over *cells* (a parameter sub-box
times a frequency interval). A cell's upper bound comes from the enclosures of ``P``, ``G`` and
the weight: ``|L/(1+L)|`` and ``|1/(1+L)|`` are maximised over the sector of ``L = G P`` in closed
form (:func:`~.enclosures.sup_t`, :func:`~.enclosures.sup_s`), ``|P/(1+L)| <= min(sup|T| / min|G|,
max|P| sup|S|)``, ``|G/(1+L)| <= max|G| sup|S|``. Its lower bound is the value at its centre.
Cells whose bound cannot exceed the best value found (within ``rtol``) or the limit are closed;
the open cell with the largest bound is split in the dimension (parameter or frequency) whose two
halves give the smallest larger bound - where the bound is loosest. Three outcomes:

* ``"holds"`` - every cell closed with a bound <= the limit: the spec holds for every member of
  the box at every frequency of its band (``worst`` is the certified upper bound of the supremum);
* ``"fails"`` - a member and a frequency where the value exceeds the limit (``counterexample``,
  its value recomputed by ``evaluate``);
* ``"undecided"`` - the budget ran out; ``remaining`` lists the open cells.

Robust stability (:func:`certify_stability`) is the zero-exclusion theorem: the characteristic
polynomial has real coefficients continuous in ``x`` over the connected box and a fixed degree
(``L`` proper, each plant's leading denominator coefficient of one sign - :class:`IntervalTFPlant`
checks it - and ``1 + L(inf) != 0``, covered by the tail cell), so if one member is stable and
``0`` is not in the value set of ``1 + L(j w)`` for any ``w in [0, inf]``, no root crosses the
imaginary axis and every member is stable. The exclusion is certified cell by cell (``sup|S|``
finite); a member found unstable (closed-loop poles of ``member(x)``) is the counterexample.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import control
import numpy as np

from .box_plants import BoxPlant, IntervalTFPlant  # noqa: F401 (re-export)
from .enclosures import Interval, Sector, select_sector, sup_s, sup_t, up, zpk_sector, zpk_tail_bound
from .specs import ClosedLoopSpec
from .validation import check_count, check_real, zeros_poles_gain

# BoxPlant and IntervalTFPlant are re-exported from box_plants
__all__ = ["SpecCertificate", "certify_specs", "certify_spec", "certify_stability"]


# --------------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SpecCertificate:
    """Outcome of certifying one spec over the box.

    Attributes
    ----------
    label, kind : str
        The spec's label and kind (``"closed_loop_stability"`` for :func:`certify_stability`).
    status : str
        ``"holds"``, ``"fails"`` or ``"undecided"``.
    worst : float
        Certified upper bound of the supremum of ``|f| / W`` times the constant limit (so, for a
        constant limit, of ``|f|`` itself); for stability the certified lower bound of
        ``min |1 + L(j w)|`` over the box and every frequency (0 unless it holds).
    attained : float
        Largest value found at a member and frequency (a lower bound of the supremum); for
        stability the smallest ``|1 + L|`` found.
    limit : float
        The limit (constant part), 1 for a frequency-dependent weight.
    counterexample : dict or None
        ``{"parameters": {name: value}, "omega": w, "value": v, "limit": W}`` (``omega`` None
        for an unstable member, with ``"max_real_pole"``).
    remaining : tuple
        Open cells when undecided: ``(lo (d,), hi (d,), w_lo, w_hi, bound)`` each.
    n_cells : int
        Cell enclosures evaluated.
    cpu_s : float
        CPU seconds (``time.process_time``).
    """

    label: str
    kind: str
    status: str
    worst: float
    attained: float
    limit: float
    counterexample: dict | None
    remaining: tuple
    n_cells: int
    cpu_s: float

    def to_json(self, max_remaining: int = 10) -> dict[str, Any]:
        """JSON-serialisable summary (``inf`` as the string ``"inf"``).

        Parameters
        ----------
        max_remaining : int
            Open cells listed at most.

        Returns
        -------
        dict
        """
        def num(v: Any) -> Any:
            v = float(v)
            return v if np.isfinite(v) else ("inf" if v > 0 else "-inf")

        return {"status": self.status, "worst": num(self.worst), "attained": num(self.attained),
                "limit": num(self.limit), "counterexample": self.counterexample,
                "remaining": [{"lo": [float(a) for a in c[0]], "hi": [float(a) for a in c[1]],
                               "omega": [num(c[2]), num(c[3])], "bound": num(c[4])}
                              for c in self.remaining[:max_remaining]],
                "n_remaining": len(self.remaining), "n_cells": int(self.n_cells), "cpu_s": float(self.cpu_s)}


# --------------------------------------------------------------------------------------------
# the closed-loop problem over cells
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Loop:
    plant: Any
    zpk: tuple[np.ndarray, np.ndarray, float]
    weight: tuple[np.ndarray, np.ndarray, float] | float
    kind: str

    def g_sector(self, w_lo: np.ndarray, w_hi: np.ndarray) -> Sector:
        tail = ~np.isfinite(w_hi)
        fin = zpk_sector(*self.zpk, w_lo, np.where(tail, w_lo, w_hi))
        if not np.any(tail):
            return fin
        return select_sector(tail, Sector.disc(zpk_tail_bound(*self.zpk, np.maximum(w_lo, 1e-300))), fin)

    def weight_min(self, w_lo: np.ndarray, w_hi: np.ndarray) -> np.ndarray:
        if isinstance(self.weight, float):
            return np.full(np.shape(w_lo), self.weight)
        z, p, k = self.weight
        tail = ~np.isfinite(w_hi)
        low = zpk_sector(z, p, k, w_lo, np.where(tail, w_lo, w_hi)).r.lo
        return np.where(tail, _tail_lower(z, p, k, np.maximum(w_lo, 1e-300)), low)

    def bound(self, lo: np.ndarray, hi: np.ndarray, w_lo: np.ndarray, w_hi: np.ndarray) -> tuple[np.ndarray, Sector]:
        """Upper bound of |f|/W per cell, and the sector of L (for the stability proxy)."""
        P = self.plant.enclose(lo, hi, w_lo, w_hi)
        G = self.g_sector(w_lo, w_hi)
        L = G * P
        if self.kind in ("stability", "sensor_noise"):
            f = sup_t(L)
        elif self.kind == "output_disturbance":
            f = sup_s(L)
        elif self.kind == "input_disturbance":
            with np.errstate(divide="ignore", invalid="ignore"):
                f = np.minimum(np.where(G.r.lo > 0, up(sup_t(L) / G.r.lo), np.inf), _mul_up(P.r.hi, sup_s(L)))
        else:  # control_effort
            f = _mul_up(G.r.hi, sup_s(L))
        with np.errstate(divide="ignore", invalid="ignore"):
            w = self.weight_min(w_lo, w_hi)
            out = np.where(w > 0, up(f / w), np.inf)
        return np.where(np.isnan(out), np.inf, out), L  # a NaN bound never closes a cell

    def value(self, x: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """|f|/W at members x and frequencies w, and |1 + L| there."""
        P = self.plant.evaluate(x, w)
        s = 1j * w
        G = _zpk_value(*self.zpk, s)
        with np.errstate(divide="ignore", invalid="ignore"):
            L = G * P
            f = {"stability": L / (1 + L), "sensor_noise": L / (1 + L), "output_disturbance": 1 / (1 + L),
                 "input_disturbance": P / (1 + L), "control_effort": G / (1 + L)}[self.kind]
            if isinstance(self.weight, float):
                W = self.weight
            else:
                W = np.abs(_zpk_value(*self.weight, s))
            return np.abs(f) / W, np.abs(1 + L)


def _zpk_value(z: np.ndarray, p: np.ndarray, k: float, s: np.ndarray) -> np.ndarray:
    out = np.full(s.shape, complex(k))
    for r in z:
        out = out * (s - r)
    for r in p:
        out = out / (s - r)
    return out


def _mul_up(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return np.where((a == 0) | (b == 0), 0.0, up(a * b))


def _tail_lower(z: np.ndarray, p: np.ndarray, k: float, w_b: np.ndarray) -> np.ndarray:
    """Lower bound of |W(jw)| over w >= w_b: each zero paired with a pole, (w - |z|)/(w + |p|)
    grows with w; an excess pole makes the bound 0 (the weight vanishes at infinity)."""
    za, pa = np.sort(np.abs(z)), np.sort(np.abs(p))
    if pa.size > za.size:
        return np.zeros_like(w_b)
    out = Interval.point(np.full(w_b.shape, abs(k)))
    for i, zi in enumerate(za):
        num = Interval.point(w_b) - float(zi)
        out = out * (num / (Interval.point(w_b) + float(pa[i])) if i < pa.size else num)
    return np.where(w_b > (za.max() if za.size else 0.0), np.maximum(out.lo, 0.0), 0.0)


def _weight(spec: ClosedLoopSpec) -> tuple[np.ndarray, np.ndarray, float] | float:
    if isinstance(spec.limit, control.LTI):
        return zeros_poles_gain(spec.limit, "spec.limit", proper=False)
    if callable(spec.limit):
        raise TypeError(f"spec {spec.label!r}: a callable limit cannot be bounded over a frequency interval; "
                        "give a constant or an LTI weight")
    return float(spec.limit)


# --------------------------------------------------------------------------------------------
# cells and their splitting
# --------------------------------------------------------------------------------------------

def _grid(band: tuple[float, float], corners: Sequence[float], n_omega: int) -> tuple[np.ndarray, np.ndarray]:
    """Initial frequency cells covering the band (a geometric grid around the corner frequencies,
    ``[0, w_0]`` if the band starts at 0 and ``[w_N, inf]`` if it is unbounded)."""
    lo, hi = band
    c = np.abs(np.asarray([x for x in corners if np.isfinite(x) and x > 0] or [1.0]))
    a = max(lo, 1e-3 * c.min()) if lo > 0 else 1e-3 * c.min()
    b = min(hi, 1e2 * c.max())
    a = min(a, b)
    edges = np.geomspace(a, b, n_omega + 1) if b > a else np.array([a, b])
    edges = np.unique(np.concatenate([[lo] if lo < a else [], edges, [hi] if hi > b else []]))
    if edges.size == 1:
        return edges, edges
    return edges[:-1], edges[1:]


def _split_frequency(w_lo: np.ndarray, w_hi: np.ndarray) -> np.ndarray:
    return np.where(~np.isfinite(w_hi), 4.0 * np.maximum(w_lo, 1e-300),
                    np.where(w_lo > 0, np.sqrt(w_lo * w_hi), 0.5 * w_hi))


def _centre_frequency(w_lo: np.ndarray, w_hi: np.ndarray) -> np.ndarray:
    return np.where(~np.isfinite(w_hi), w_lo, np.where(w_lo > 0, np.sqrt(w_lo * w_hi), 0.5 * w_hi))


@dataclass
class _Cells:
    lo: np.ndarray
    hi: np.ndarray
    w_lo: np.ndarray
    w_hi: np.ndarray
    ub: np.ndarray
    key: np.ndarray  # the ordering of the open cells (the bound, or a proxy for stability)

    def take(self, idx: np.ndarray) -> "_Cells":
        return _Cells(self.lo[idx], self.hi[idx], self.w_lo[idx], self.w_hi[idx], self.ub[idx], self.key[idx])

    @staticmethod
    def cat(parts: Sequence["_Cells"]) -> "_Cells":
        return _Cells(*(np.concatenate([getattr(p, f) for p in parts]) for f in ("lo", "hi", "w_lo", "w_hi", "ub", "key")))


def _children(c: _Cells) -> tuple[np.ndarray, ...]:
    """Both halves of every cell along every splittable dimension: arrays ``(n, n_dims, 2, ...)``."""
    n, d = c.lo.shape
    dims = d + 1
    lo = np.broadcast_to(c.lo[:, None, None, :], (n, dims, 2, d)).copy()
    hi = np.broadcast_to(c.hi[:, None, None, :], (n, dims, 2, d)).copy()
    wl = np.broadcast_to(c.w_lo[:, None, None], (n, dims, 2)).copy()
    wh = np.broadcast_to(c.w_hi[:, None, None], (n, dims, 2)).copy()
    mid = 0.5 * (c.lo + c.hi)
    for j in range(d):
        hi[:, j, 0, j] = mid[:, j]
        lo[:, j, 1, j] = mid[:, j]
    wm = _split_frequency(c.w_lo, c.w_hi)
    wh[:, d, 0] = wm
    wl[:, d, 1] = wm
    can = np.concatenate([c.hi > c.lo, (c.w_hi > c.w_lo)[:, None]], axis=1)  # (n, dims)
    return lo, hi, wl, wh, can


# --------------------------------------------------------------------------------------------
# branch and bound
# --------------------------------------------------------------------------------------------

def _budget(max_cells: int, time_limit: float | None) -> Callable[[int], bool]:
    t0 = time.process_time()
    return lambda used: used >= max_cells or (time_limit is not None and time.process_time() - t0 >= time_limit)


def _counterexample(loop: _Loop, names: Sequence[str], x: np.ndarray, w: float, limit: float) -> dict:
    value, _ = loop.value(x[None, :], np.array([w]))
    return {"parameters": {n: float(v) for n, v in zip(names, x)}, "omega": float(w),
            "value": float(value[0] * limit), "limit": float(limit)}


def certify_spec(plant: BoxPlant, controller: Any, spec: ClosedLoopSpec, *, rtol: float = 1e-3,
                 max_cells: int = 2_000_000, time_limit: float | None = None, batch: int = 1024,
                 n_omega: int = 200) -> SpecCertificate:
    """Certify one closed-loop magnitude spec over the whole box and its band.

    Parameters
    ----------
    plant : BoxPlant
        The uncertain family.
    controller : control.LTI or zpk-like
        ``G``, proper.
    spec : ClosedLoopSpec
        Constant or LTI limit (a callable limit raises ``TypeError``).
    rtol : float
        Relative tolerance of the bracket ``[attained, worst]`` of the supremum.
    max_cells : int
        Budget: cell enclosures evaluated at most.
    time_limit : float, optional
        Budget in CPU seconds.
    batch : int
        Cells split per step (vectorised).
    n_omega : int
        Initial frequency cells.

    Returns
    -------
    SpecCertificate
    """
    if not isinstance(spec, ClosedLoopSpec):
        raise TypeError(f"spec must be a ClosedLoopSpec, got {type(spec).__name__}")
    rtol = check_real("rtol", rtol, positive=True)
    t0 = time.process_time()
    zpk = zeros_poles_gain(controller, "controller")
    weight = _weight(spec)
    limit = weight if isinstance(weight, float) else 1.0
    loop = _Loop(plant, zpk, weight, spec.kind)
    target = 1.0  # the bound is on |f| / W
    corners = list(np.abs(np.concatenate([zpk[0], zpk[1]]))) + list(getattr(plant, "corner_frequencies", lambda: [])())
    state = _start(plant, loop, spec.band, corners, check_count("n_omega", n_omega, 1), limit)
    out_of_budget = _budget(check_count("max_cells", max_cells, 1), time_limit)
    cells, best, used = state
    closed_max = -np.inf
    while True:
        tau = best[0] * (1 + rtol) if best[0] > target else min(target, best[0] * (1 + rtol))
        keep = cells.ub > tau
        if np.any(~keep):
            closed_max = max(closed_max, float(cells.ub[~keep].max()))
        cells = cells.take(np.flatnonzero(keep))
        if cells.ub.size == 0 or out_of_budget(used):
            break
        cells, best, n = _step(loop, cells, best, batch)
        used += n
    open_max = float(cells.ub.max()) if cells.ub.size else -np.inf
    worst = max(closed_max, open_max, best[0])
    if best[0] > target:
        status = "fails"
    elif open_max > target:
        status = "undecided"
    else:
        status = "holds"
    cx = _counterexample(loop, plant.names, best[1], best[2], limit) if status == "fails" else None
    remaining = tuple((cells.lo[i], cells.hi[i], float(cells.w_lo[i]), float(cells.w_hi[i]), float(cells.ub[i] * limit))
                      for i in np.argsort(-cells.ub)) if status == "undecided" else ()
    return SpecCertificate(spec.label, spec.kind, status, worst * limit, best[0] * limit, limit, cx, remaining,
                           used, time.process_time() - t0)


def _start(plant: BoxPlant, loop: _Loop, band: tuple[float, float], corners: Sequence[float], n_omega: int,
           limit: float) -> tuple[_Cells, tuple[float, np.ndarray, float], int]:
    w_lo, w_hi = _grid(band, corners, n_omega)
    n = w_lo.size
    lo = np.broadcast_to(np.asarray(plant.lo, float), (n, len(plant.names))).copy()
    hi = np.broadcast_to(np.asarray(plant.hi, float), (n, len(plant.names))).copy()
    ub, _ = loop.bound(lo, hi, w_lo, w_hi)
    cells = _Cells(lo, hi, w_lo, w_hi, ub, ub)
    best = _improve((-np.inf, lo[0], float(w_lo[0])), loop, cells)
    return cells, best, n


def _improve(best: tuple[float, np.ndarray, float], loop: _Loop, cells: _Cells) -> tuple[float, np.ndarray, float]:
    x = 0.5 * (cells.lo + cells.hi)
    w = _centre_frequency(cells.w_lo, cells.w_hi)
    v, _ = loop.value(x, w)
    v = np.where(np.isnan(v), -np.inf, v)
    i = int(np.argmax(v))
    return (float(v[i]), x[i].copy(), float(w[i])) if v[i] > best[0] else best


def _step(loop: _Loop, cells: _Cells, best: tuple[float, np.ndarray, float], batch: int
          ) -> tuple[_Cells, tuple[float, np.ndarray, float], int]:
    order = np.argsort(-cells.key, kind="stable")
    pick, rest = order[:batch], order[batch:]
    parent = cells.take(pick)
    lo, hi, wl, wh, can = _children(parent)
    n, dims, _, d = lo.shape
    ub, L = loop.bound(lo.reshape(-1, d), hi.reshape(-1, d), wl.ravel(), wh.ravel())
    ub = np.minimum(ub.reshape(n, dims, 2), parent.ub[:, None, None])  # a child is inside its parent
    # where a bound is infinite (the sector of L may hold -1) its size decides instead
    proxy = np.where(np.isfinite(ub), ub, 1e300 * (1 + np.tanh(_looseness(L).reshape(n, dims, 2))))
    score = np.where(can, proxy.max(axis=2) + 1e-3 * proxy.min(axis=2), np.inf)  # ties: the other half
    j = np.argmin(score, axis=1)
    rows = np.arange(n)
    kids = _Cells(lo[rows, j].reshape(-1, d), hi[rows, j].reshape(-1, d), wl[rows, j].ravel(), wh[rows, j].ravel(),
                  ub[rows, j].ravel(), ub[rows, j].ravel())
    best = _improve(best, loop, kids)
    return _Cells.cat([cells.take(rest), kids]), best, n * dims * 2


def certify_specs(plant: BoxPlant, controller: Any, specs: Sequence[ClosedLoopSpec], *, stability: bool = True,
            **options: Any) -> dict[str, SpecCertificate]:
    """Certify every spec (and, by default, robust stability) of a finished design over the box.

    Parameters
    ----------
    plant : BoxPlant
        The uncertain family.
    controller : control.LTI or zpk-like
        ``G``.
    specs : sequence of ClosedLoopSpec
        The closed-loop magnitude specs (tracking specs are not certified here).
    stability : bool
        Also certify closed-loop stability of every member (:func:`certify_stability`), under the
        key ``"closed_loop_stability"``.
    **options
        Passed to :func:`certify_spec` and :func:`certify_stability` (``max_cells``,
        ``time_limit``, ``batch``, ``n_omega``; ``rtol`` for the specs only).

    Returns
    -------
    dict
        ``{label: SpecCertificate}``.
    """
    out: dict[str, SpecCertificate] = {}
    if stability:
        out["closed_loop_stability"] = certify_stability(
            plant, controller, **{k: v for k, v in options.items() if k != "rtol"})
    for spec in specs:
        out[spec.label] = certify_spec(plant, controller, spec, **options)
    return out


def certify_stability(plant: BoxPlant, controller: Any, *, max_cells: int = 2_000_000,
                      time_limit: float | None = None, batch: int = 1024, n_omega: int = 200,
                      tol: float = 1e-9) -> SpecCertificate:
    """Certify closed-loop stability of every member (one member stable + zero exclusion).

    Parameters
    ----------
    plant : BoxPlant
        The uncertain family (``member`` is used for the closed-loop poles of single members).
    controller : control.LTI or zpk-like
        ``G``, proper.
    max_cells : int
        Budget: cell enclosures evaluated at most.
    time_limit : float, optional
        Budget in CPU seconds.
    batch : int
        Cells split per step.
    n_omega : int
        Initial frequency cells over ``[0, inf]``.
    tol : float
        Relative margin of the pole test of single members
        (:func:`~.stability.closed_loop_stability`).

    Returns
    -------
    SpecCertificate
        ``worst``: certified lower bound of ``min |1 + L(j w)|`` (0 unless it holds);
        ``attained``: the smallest ``|1 + L|`` found at a member.
    """
    from .stability import closed_loop_stability

    t0 = time.process_time()
    zpk = zeros_poles_gain(controller, "controller")
    loop = _Loop(plant, zpk, 1.0, "output_disturbance")  # sup |S| finite <=> -1 excluded
    names = plant.names

    def unstable(x: np.ndarray) -> float | None:
        check = closed_loop_stability(plant.member(x), controller, tol=tol)
        return None if check.family_stable else float(check.max_real_part.max())

    centre = 0.5 * (np.asarray(plant.lo, float) + np.asarray(plant.hi, float))
    bad = unstable(centre)
    if bad is not None:
        cx = {"parameters": {n: float(v) for n, v in zip(names, centre)}, "omega": None, "max_real_pole": bad}
        return SpecCertificate("closed_loop_stability", "closed_loop_stability", "fails", 0.0, 0.0, 0.0, cx, (), 0,
                               time.process_time() - t0)
    corners = list(np.abs(np.concatenate([zpk[0], zpk[1]]))) + list(getattr(plant, "corner_frequencies", lambda: [])())
    w_lo, w_hi = _grid((0.0, np.inf), corners, check_count("n_omega", n_omega, 1))
    d = len(names)
    lo = np.broadcast_to(np.asarray(plant.lo, float), (w_lo.size, d)).copy()
    hi = np.broadcast_to(np.asarray(plant.hi, float), (w_lo.size, d)).copy()
    ub, L = loop.bound(lo, hi, w_lo, w_hi)
    cells = _Cells(lo, hi, w_lo, w_hi, ub, _looseness(L))
    used, closed_max, step = w_lo.size, 0.0, 0
    _, dist = loop.value(0.5 * (lo + hi), _centre_frequency(w_lo, w_hi))
    smallest = float(np.nanmin(dist))
    out_of_budget = _budget(check_count("max_cells", max_cells, 1), time_limit)
    cx = None
    while True:
        done = np.isfinite(cells.ub)
        if np.any(done):
            closed_max = max(closed_max, float(cells.ub[done].max()))
        cells = cells.take(np.flatnonzero(~done))
        if cells.ub.size == 0 or out_of_budget(used):
            break
        cells, n, near = _exclusion_step(loop, cells, batch)
        used += n
        smallest = min(smallest, float(near[0]))
        step += 1
        if step % 4 == 0:  # look for an unstable member among the worst open cells
            for x in near[1][:4]:
                bad = unstable(x)
                if bad is not None:
                    cx = {"parameters": {k: float(v) for k, v in zip(names, x)}, "omega": None, "max_real_pole": bad}
                    break
            if cx is not None:
                break
    status = "fails" if cx is not None else ("holds" if cells.ub.size == 0 else "undecided")
    worst = 1.0 / closed_max if status == "holds" and closed_max > 0 else 0.0
    remaining = tuple((cells.lo[i], cells.hi[i], float(cells.w_lo[i]), float(cells.w_hi[i]), float("inf"))
                      for i in range(cells.ub.size)) if status == "undecided" else ()
    return SpecCertificate("closed_loop_stability", "closed_loop_stability", status, float(np.nextafter(worst, 0)),
                           smallest, 0.0, cx, remaining, used, time.process_time() - t0)


def _looseness(L: Sector) -> np.ndarray:
    """Size of a sector of L (log modulus spread plus phase spread): what splitting must shrink."""
    with np.errstate(divide="ignore", invalid="ignore"):
        spread = np.log(L.r.hi / L.r.lo)
    return np.where(np.isfinite(spread), spread, 1e3) + np.minimum(L.t.hi - L.t.lo, 1e3)


def _exclusion_step(loop: _Loop, cells: _Cells, batch: int) -> tuple[_Cells, int, tuple[float, np.ndarray]]:
    order = np.argsort(-cells.key, kind="stable")
    pick, rest = order[:batch], order[batch:]
    parent = cells.take(pick)
    lo, hi, wl, wh, can = _children(parent)
    n, dims, _, d = lo.shape
    ub, L = loop.bound(lo.reshape(-1, d), hi.reshape(-1, d), wl.ravel(), wh.ravel())
    loose = np.where(np.isfinite(ub), 0.0, _looseness(L)).reshape(n, dims, 2)
    score = np.where(can, loose.max(axis=2), np.inf)
    j = np.argmin(score, axis=1)
    rows = np.arange(n)
    kids = _Cells(lo[rows, j].reshape(-1, d), hi[rows, j].reshape(-1, d), wl[rows, j].ravel(), wh[rows, j].ravel(),
                  ub.reshape(n, dims, 2)[rows, j].ravel(), loose[rows, j].ravel())
    x = 0.5 * (kids.lo + kids.hi)
    _, dist = loop.value(x, _centre_frequency(kids.w_lo, kids.w_hi))
    dist = np.where(np.isnan(dist), np.inf, dist)
    order = np.argsort(dist)
    return _Cells.cat([cells.take(rest), kids]), n * dims * 2, (float(dist[order[0]]), x[order])
