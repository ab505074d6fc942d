"""The result of a design check: :class:`DesignCheck`, its report rows and its JSON form.

Built by :func:`~trilayer.runtime.qft.checks.check_design`: the frequency checks, the stability
check and the time-domain metrics of every member, a report table (:class:`ReportRow`) and the
``{"required": ..., "achieved": ...}`` mapping of ``design.json`` (:func:`jsonable` values).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .frequency_checks import FrequencyCheck
from .stability import StabilityCheck
from .time_metrics import ResponseMetrics, StepMetrics
from .time_signals import FamilyTimeResponse
from .tracking_specs import StepSpec

__all__ = ["DesignCheck", "ReportRow", "jsonable"]


@dataclass(frozen=True)
class ReportRow:
    """One line of the report table.

    Attributes
    ----------
    name : str
        Key in ``design.json`` (e.g. ``"stability"``, ``"step_overshoot"``).
    quantity : str
        What ``achieved`` measures, in words.
    required : float, str or None
        The requirement (None: informative row).
    achieved : float
        Worst value over the family.
    passed : bool or None
        Verdict (None: informative row).
    worst_member : int
        Index of the member that attains ``achieved``.
    where : str
        Where it happens (frequency), if meaningful.
    applicable : bool
        False when the verdict does not apply: every row after ``closed_loop_stability`` of a
        design with an unstable member (its frequency responses and time responses describe no
        steady behaviour), whose ``passed`` is then None.
    """

    name: str
    quantity: str
    required: float | str | None
    achieved: float
    passed: bool | None
    worst_member: int
    where: str
    applicable: bool = True


def jsonable(x: Any) -> Any:
    """A number as JSON data: floats (``inf``/``-inf`` as the strings ``"inf"``/``"-inf"``),
    ints and bools as themselves; anything else unchanged.

    Parameters
    ----------
    x : Any
        The value.

    Returns
    -------
    float, int, bool, str or the input

    Raises
    ------
    ValueError
        If ``x`` is NaN (a check that evaluated to NaN is a bug, not a result).
    """
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if math.isnan(x):
            raise ValueError("a check evaluated to NaN")
        return x if math.isfinite(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, (np.integer,)):
        return int(x)
    return x


@dataclass(frozen=True)
class DesignCheck:
    """Everything :func:`check_design` found.

    Attributes
    ----------
    stability : StabilityCheck
    frequency : tuple of FrequencyCheck
    step : StepMetrics or None
        Metrics of the step-reference responses.
    step_spec : StepSpec or None
    disturbances : dict of str to ResponseMetrics
        ``"input_disturbance_step"`` / ``"output_disturbance_step"`` when simulated.
    signals : dict of str to ResponseMetrics
        One per given reference signal.
    responses : dict of str to FamilyTimeResponse
        The simulated responses (``"step"``, the disturbance names and the signal names).
    """

    stability: StabilityCheck
    frequency: tuple[FrequencyCheck, ...]
    step: StepMetrics | None
    step_spec: StepSpec | None
    disturbances: dict[str, ResponseMetrics] = field(default_factory=dict)
    signals: dict[str, ResponseMetrics] = field(default_factory=dict)
    responses: dict[str, FamilyTimeResponse] = field(default_factory=dict)

    def rows(self) -> list[ReportRow]:
        """The report table: one row per checked requirement, then informative rows.

        With an unstable member every row after ``closed_loop_stability`` is "not applicable"
        (``passed`` None, ``applicable`` False, printed ``n/a``): never a "yes" next to an
        unstable loop.
        """
        st = self.stability
        if st.method == "nyquist":
            first = ReportRow("closed_loop_stability", "closed-loop RHP poles (Nyquist count)", "0",
                              float(st.unstable.max()), st.family_stable, st.worst_member, "")
        else:
            first = ReportRow("closed_loop_stability", "max Re(closed-loop pole)",
                              f"< {-st.tol:g}" if st.tol else "< 0", float(st.max_real_part.max()),
                              st.family_stable, st.worst_member, "")
        out = [first]
        for fc in self.frequency:
            i = fc.worst_member
            band = f"{fc.band[0]:g}..{fc.band[1]:g} rad/s"
            if fc.weight is not None:
                out.append(ReportRow(fc.label, f"max {fc.formula} over {band}", fc.weight,
                               float(fc.worst_magnitude[i]), fc.family_passed, i,
                               f"omega={fc.worst_omega[i]:.4g}"))
            else:
                bound = "B_L, B_U" if fc.kind == "tracking" else "W(omega)"
                out.append(ReportRow(fc.label, f"max {fc.formula}/{bound} over {band}", 1.0,
                               float(fc.worst_ratio[i]), fc.family_passed, i, f"omega={fc.worst_omega[i]:.4g}"))
        if self.step is not None:
            spec = self.step_spec or StepSpec()
            band = f"{100 * self.step.settling_band:g}%"
            for name, quantity, required in (
                    ("overshoot", "max overshoot (fraction of final value)", spec.overshoot),
                    ("settling_time", f"max settling time ({band} band), s", spec.settling_time),
                    ("rise_time", "max 10-90% rise time, s", spec.rise_time),
                    ("steady_state_error", "max |r - y(inf)|/|r|", spec.steady_state_error)):
                values = getattr(self.step, name)
                i = int(np.argmax(values))
                # the steady-state error comes from the static gain: allow its rounding (1e-9)
                slack = 1e-9 if name == "steady_state_error" else 0.0
                passed = None if required is None else bool(np.all(values <= required + slack))
                out.append(ReportRow(f"step_{name}" if name != "steady_state_error" else name, quantity, required,
                               float(values[i]), passed, i, ""))
            i = int(np.argmax(self.step.peak_control))
            out.append(ReportRow("step_peak_control", "max |u| for the step reference", None,
                           float(self.step.peak_control[i]), None, i, ""))
        for group in (self.disturbances, self.signals):
            for name, met in group.items():
                i = int(np.argmax(met.peak_output if "disturbance" in name else met.peak_error))
                if "disturbance" in name:
                    out.append(ReportRow(f"{name}_peak_output", f"max |y| for {name}", None,
                                   float(met.peak_output[i]), None, i, ""))
                else:
                    out.append(ReportRow(f"{name}_peak_error", f"max |r - y| for {name}", None,
                                   float(met.peak_error[i]), None, i, ""))
                j = int(np.argmax(met.peak_control))
                out.append(ReportRow(f"{name}_peak_control", f"max |u| for {name}", None,
                               float(met.peak_control[j]), None, j, ""))
                for k in range(met.peak_extra.shape[0]):
                    j = int(np.argmax(met.peak_extra[k]))
                    out.append(ReportRow(f"{name}_peak_extra_{k + 1}", f"max |extra output {k + 1}| for {name}", None,
                                   float(met.peak_extra[k, j]), None, j, ""))
        if not st.family_stable:  # no verdict downstream of an unstable loop
            out = [out[0]] + [dataclasses.replace(r, passed=None, applicable=False) for r in out[1:]]
            out[0] = dataclasses.replace(out[0], where=st.not_applicable)
        return out

    @property
    def passed(self) -> bool:
        """True when every checked requirement holds for every member."""
        return all(r.passed for r in self.rows() if r.passed is not None)

    def summary(self) -> str:
        """Plain-text table: spec, required, achieved (worst over the family), pass, member."""
        head = ("spec", "required", "achieved", "pass", "member", "where")
        lines = [head]
        for r in self.rows():
            req = "-" if r.required is None else (f"{r.required:.4g}" if isinstance(r.required, float) else str(r.required))
            ok = "n/a" if not r.applicable else "-" if r.passed is None else ("yes" if r.passed else "NO")
            lines.append((r.name, req, f"{r.achieved:.4g}", ok, str(r.worst_member), r.where))
        widths = [max(len(line[k]) for line in lines) for k in range(len(head))]
        fmt = lambda line: "  ".join(c.ljust(w) for c, w in zip(line, widths)).rstrip()
        return "\n".join([fmt(lines[0]), fmt(tuple("-" * w for w in widths))] + [fmt(x) for x in lines[1:]])

    def checks(self) -> dict[str, dict[str, Any]]:
        """The ``design.json`` ``"checks"`` mapping ``{name: {"required", "achieved", ...}}``.

        ``achieved`` is the worst value over the family; non-finite numbers are written as the
        strings ``"inf"``/``"-inf"`` (JSON has no infinity); ``required`` is ``None`` for
        informative rows.  ``passed``, ``quantity``, ``worst_member`` and ``applicable`` are added
        for readers (``passed`` is None and ``applicable`` False for every verdict downstream of
        an unstable closed loop).
        """
        out = {}
        for r in self.rows():
            out[r.name] = {"required": jsonable(r.required), "achieved": jsonable(r.achieved),
                           "passed": r.passed, "quantity": r.quantity, "worst_member": r.worst_member,
                           "applicable": r.applicable}
        json.dumps(out, allow_nan=False)  # guard: the mapping must be strict JSON
        return out
