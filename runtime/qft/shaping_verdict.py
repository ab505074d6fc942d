"""The loop shaper's verdict: :class:`LoopShapeResult` and the exact checks behind it.

A design is ``feasible`` when every bound holds at every design frequency (``Bound.allows``)
and on a dense grid above the last one (QFT's high-frequency bound), the nominal loop meets
the given closed-loop specs between the design frequencies, and the nominal closed loop is
stable with a damping floor. Part of :mod:`~trilayer.runtime.qft.loopshape`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import control
import numpy as np

from .bound_table import BoundTable
from .checks import check_frequency_specs
from .controller import Controller
from .shaping_problem import ShapingProblem
from .validation import nominal_response

__all__ = ["LoopShapeResult", "loop_verdict", "dense_failures"]


@dataclasses.dataclass(frozen=True)
class LoopShapeResult:
    """Outcome of :func:`shape_loop`.

    Attributes
    ----------
    controller : Controller
        Best controller found (also when infeasible: the least violating one).
    feasible : bool
        Every bound is satisfied (checked with ``Bound.allows``) and the nominal loop is stable.
    stable : bool
        Nominal closed-loop stability of the returned controller.
    omega : numpy.ndarray
        Design frequencies (ascending, distinct).
    margins_db : numpy.ndarray
        Bound margin per design frequency (> 0 satisfied).
    active : tuple of (float, str, float)
        ``(omega, spec, margin_db)`` of the bounds that limit the design (margin below
        ``active_db``).
    blocking : tuple of (float, str, float)
        ``(omega, spec, margin_db)`` of violated bounds (empty when feasible). Frequencies whose
        bound allows nothing at any phase are listed with margin ``-inf``.
    cost : float
        Cost of feedback ``sqrt(int |G(j w)|^2 dw / w_last)`` over ``[w_last, 1e4 w_last]``
        (``w_last`` the highest design frequency): gain and bandwidth beyond the last bound.
    history : tuple of (str, float, float)
        ``(stage, cost, worst margin dB)`` after each stage.
    message : str
        Human-readable summary.
    verified_omega : numpy.ndarray
        Every frequency (rad/s) at which the verdict checked the nominal loop: the design
        frequencies (``Bound.allows``), the dense high-frequency tail (the last bound) and the
        dense grids of the nominal ``specs`` check, sorted and distinct.
    """

    controller: Controller
    feasible: bool
    stable: bool
    omega: np.ndarray
    margins_db: np.ndarray
    active: tuple
    blocking: tuple
    cost: float
    history: tuple
    message: str
    verified_omega: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))


def _nominal_checks(plant: Any, ctrl: Controller, specs: tuple) -> tuple:
    """:func:`~trilayer.runtime.qft.checks.check_frequency_specs` of the nominal plant alone."""
    if not specs:
        return ()
    if isinstance(plant, control.LTI):
        return check_frequency_specs([plant], ctrl, specs)
    return check_frequency_specs(lambda w: nominal_response(plant, np.ravel(w)).reshape((1,) + np.shape(w)[-1:]),
                                 ctrl, specs, refine=False)


def dense_failures(prob: ShapingProblem, dense: tuple[BoundTable, BoundTable], ctrl: Controller) -> np.ndarray:
    """Mask of the dense frequencies where the nominal loop violates both bounds.

    Parameters
    ----------
    prob : ShapingProblem
    dense : (BoundTable, BoundTable)
        Two tables on one dense grid (a frequency passes if the loop satisfies either).
    ctrl : Controller

    Returns
    -------
    numpy.ndarray of bool
    """
    w = dense[0].omega
    loop = prob.nominal_at(w) * ctrl.at_omega(w)
    last = dense[0].bounds[0]  # every row is the last design frequency's bound
    if hasattr(last, "margin_db") and np.all(np.isfinite(loop)) and np.all(loop != 0):
        m = last.margin_db(np.degrees(np.angle(loop)), 20.0 * np.log10(np.abs(loop)))
        return ~(m >= 0.0)  # exact, as Bound.allows
    return np.maximum(dense[0].margins(loop), dense[1].margins(loop)) < 0.0


def loop_verdict(prob: ShapingProblem, ctrl: Controller, history: list, active_db: float, p_rhp: int,
                 p_origin: int, min_damping: float,
                 dense: tuple[BoundTable, BoundTable], specs: tuple = ()) -> LoopShapeResult:
    """The verified outcome of a loop shaping: every bound with ``Bound.allows``, the dense
    high-frequency grid, the nominal ``specs`` between the design frequencies, nominal
    stability with the damping floor; active and blocking bounds per specification.

    Parameters
    ----------
    prob : ShapingProblem
    ctrl : Controller
        The design.
    history : list
        ``(stage, cost, worst margin dB)`` of the stages run.
    active_db : float
        Bounds with a margin below this are reported as active.
    p_rhp, p_origin : int
        Open right half-plane poles and poles at the origin of a callable plant.
    min_damping : float
        Damping floor of the nominal closed-loop poles (rational plants).
    dense : (BoundTable, BoundTable)
        The dense verification tables (see :func:`dense_failures`).
    specs : tuple of ClosedLoopSpec
        Checked on the nominal loop on a dense grid.

    Returns
    -------
    LoopShapeResult
    """
    table = prob.table
    loop = prob.p0 * ctrl.at_omega(table.omega)
    margins = prob.margins(ctrl).copy()
    allowed = table.allowed(loop)
    stable = prob.stable(ctrl, p_rhp, p_origin)
    damped = prob.stable(ctrl, p_rhp, p_origin, min_damping) if stable else False
    dense_fail = dense[0].omega[dense_failures(prob, dense, ctrl)]
    nominal = _nominal_checks(prob.plant, ctrl, specs) if stable else ()
    nominal_fail = [c for c in nominal if not c.family_passed]
    verified = np.unique(np.concatenate([table.omega, dense[0].omega] + [np.ravel(c.omega) for c in nominal]))
    empty = np.array([not np.any(table.lo[f] <= table.hi[f]) for f in range(table.omega.size)])
    # per specification: which of the intersected bounds limits (or blocks) at each frequency
    active, blocking = [], []
    for f, (w, comps) in enumerate(zip(table.omega, table.components)):
        if margins[f] >= active_db and allowed[f]:
            continue
        ext = " (extended)" if "(extended)" in table.labels[f] else ""
        if empty[f]:  # the specifications together allow nothing here, whatever the loop
            blocking.append((float(w), table.labels[f], -math.inf))
            continue
        for b in comps:
            one = BoundTable.from_bounds([b.with_omega(float(w))] if hasattr(b, "with_omega") else [b])
            m = float(one.exact_margins(loop[f: f + 1])[0])
            ok = bool(one.allowed(loop[f: f + 1])[0])
            if not ok:
                feasible_b = bool(np.any(one.lo <= one.hi))
                blocking.append((float(w), str(b.spec) + ext, m if feasible_b else -math.inf))
            elif m < active_db:
                active.append((float(w), str(b.spec) + ext, m))
    active, blocking = tuple(active), tuple(blocking)
    feasible = bool(np.all(allowed) and stable and damped and dense_fail.size == 0 and not nominal_fail)
    if feasible:
        msg = (f"feasible: all {table.omega.size} design frequencies and {dense[0].omega.size} dense "
               f"frequencies satisfied, nominal loop stable, verified at {verified.size} frequencies from "
               f"{verified.min():.3g} to {verified.max():.3g} rad/s, cost of feedback {prob.cost(ctrl):.4g} "
               f"(high-frequency gain {ctrl.high_frequency_gain:.4g})")
    else:
        parts = []
        if blocking:
            parts.append("bounds violated at omega = " + ", ".join(
                f"{w:.4g} rad/s ({s}, {m:.2f} dB)" for w, s, m in blocking))
        if np.any(empty):
            parts.append("no loop value satisfies the bound at omega = " + ", ".join(
                f"{w:.4g}" for w in table.omega[empty]))
        if dense_fail.size:
            parts.append(f"the nominal loop violates its dense bounds at {dense_fail.size} of "
                         f"{dense[0].omega.size} dense frequencies ({dense_fail.min():.4g} to "
                         f"{dense_fail.max():.4g} rad/s)")
        for c in nominal_fail:
            parts.append(f"the nominal loop fails {c.label} between the design frequencies "
                         f"(max {float(c.worst_magnitude.max()):.4g} at "
                         f"{float(c.worst_omega[0]):.4g} rad/s)")
        if not stable:
            parts.append("nominal closed loop unstable")
        elif not damped:
            parts.append(f"a nominal closed-loop pole has damping below {min_damping:g}")
        msg = "infeasible for this controller structure: " + "; ".join(parts)
    return LoopShapeResult(
        controller=ctrl, feasible=feasible, stable=stable, omega=table.omega.copy(),
        margins_db=margins, active=active, blocking=blocking, cost=prob.cost(ctrl),
        history=tuple(history), message=msg, verified_omega=verified,
    )
