"""Checks of a finished QFT design over a whole uncertain SISO plant family.

A design is a feedback controller ``G`` and a prefilter ``F`` around a family of plants ``P``
(loop ``L = G P``, two-degree-of-freedom structure, see :mod:`.families`, :mod:`.simulation`).  This module checks
it on a dense sampling of the family, not only on the template points the design used:

* every frequency-domain specification on dense frequency grids with local refinement of each
  member's worst point (:func:`check_frequency_specs`);
* closed-loop stability of every member from the eigenvalues of its closed-loop state matrix
  (:func:`closed_loop_stability`), i.e. internal stability, not only bounds;
* time responses of every member (batched, :mod:`.families`, :mod:`.simulation`) to a step reference, step
  disturbances at the plant input and output and any given reference signal, with per-member
  overshoot, settling time, rise time, steady-state error and peak control effort
  (:func:`step_metrics`, :func:`check_design`);
* a structured result with a report table and the ``{"required": ..., "achieved": ...}``
  mapping of ``design.json`` (:class:`DesignCheck`), and plot helpers.

Specifications
--------------
A spec is a :class:`~trilayer.runtime.qft.specs.ClosedLoopSpec` or
:class:`~trilayer.runtime.qft.tracking_specs.TrackingSpec` (the same objects the bounds use); its
``kind`` is one of :data:`~trilayer.runtime.qft.specs.SPEC_KINDS`:

============================  =========================================
kind                          closed-loop magnitude checked
============================  =========================================
``stability``                 ``|L/(1+L)| <= W``
``sensor_noise``              ``|L/(1+L)| <= W``
``output_disturbance``        ``|1/(1+L)| <= W``
``input_disturbance``         ``|P/(1+L)| <= W``
``control_effort``            ``|G/(1+L)| <= W``
``tracking``                  ``B_L <= |F L/(1+L)| <= B_U``
``tracking_error``            ``|1 - F L/(1+L)| <= W`` (the real ``F``)
``reference_control_effort``  ``|F G/(1+L)| <= W`` (the real ``F``)
``general``                   ``|(A + B L)/(C + D L)| <= W``
============================  =========================================

Weights and tolerance bounds are linear magnitudes (not dB): a positive float, a vectorised
callable of ``omega`` (rad/s), or a python-control LTI object whose ``|B(j omega)|`` is used
(the usual tracking tolerance models).  Each spec holds over its own band ``[lo, hi]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import control
import numpy as np

from .delay import DelayFamily
from .delay_simulation import simulate_delay_family
from .design_check import DesignCheck, ReportRow, jsonable  # noqa: F401 (re-export)
from .families import ClosedLoopFamily, StateSpaceFamily, as_state_space_family, closed_loop_family
from .frequency_checks import FrequencyCheck, check_frequency_specs  # noqa: F401 (re-export)
from .simulation import simulate_family
from .stability import StabilityCheck, closed_loop_stability
from .time_metrics import ResponseMetrics, step_metrics
from .time_signals import FamilyTimeResponse
from .tracking_specs import StepSpec

# FrequencyCheck, check_frequency_specs, DesignCheck, ReportRow and jsonable are re-exported
__all__ = [
    "check_design",
]


# ---------------------------------------------------------------------------------------------
# The whole check
# ---------------------------------------------------------------------------------------------


def _default_time(poles: np.ndarray, stability: StabilityCheck, spec: StepSpec | None, delay: float) -> np.ndarray:
    """3001 points over three settling times of ``spec``, else over ten time constants of the
    slowest stable closed-loop pole (of the rational loop for a delay family) plus 20 delays."""
    if spec is not None and spec.settling_time:
        end = 3.0 * spec.settling_time
    else:
        re = -np.asarray(poles).real
        slow = re[re > 0].min() if np.any(re > 0) else 1.0
        end = min(10.0 / slow + 20.0 * delay, 1e4)
    return np.linspace(0.0, end, 3001)


def check_design(plant: Any, controller: Any, prefilter: Any = None, specs: Sequence[Any] = (),
                 step_spec: StepSpec | None = None, t: np.ndarray | None = None, step_amplitude: float = 1.0,
                 input_disturbance: float | None = 1.0, output_disturbance: float | None = 1.0,
                 signals: Mapping[str, Any] | None = None, signal_t: np.ndarray | None = None,
                 omega: np.ndarray | None = None, stability_tol: float = 0.0,
                 plant_unstable_poles: int | np.ndarray = 0, plant_origin_poles: int | np.ndarray = 0) -> DesignCheck:
    """Check a finished design on every member of a plant family.

    Parameters
    ----------
    plant : plant family, DelayFamily or callable
        * accepted by :func:`~trilayer.runtime.qft.families.as_state_space_family` (batch axes
          last; output row 0 is controlled, further rows are extra outputs such as a current):
          pole test and exact simulations;
        * a :class:`~trilayer.runtime.qft.delay.DelayFamily`: Nyquist test per member, exact
          frequency responses, delay-line simulations
          (:func:`~trilayer.runtime.qft.delay_simulation.simulate_delay_family`);
        * a callable ``plant(omega) -> (n_members, n_omega)`` (frequency responses only): Nyquist
          test per member with ``plant_unstable_poles`` / ``plant_origin_poles``, and the
          frequency checks; no time simulation (``step`` is None).
    controller, prefilter : control.LTI or zpk-like object
        ``G`` and ``F`` (``F = 1`` when None).
    specs : sequence of ClosedLoopSpec, TrackingSpec or GeneralSpec
        Frequency-domain specs (see :func:`check_frequency_specs`).
    step_spec : StepSpec, optional
        Time-domain step requirements; the step reference is simulated in any case.
    t : array_like, optional
        Uniform time grid of the step and disturbance simulations.  Default: 3001 points over
        three settling times of ``step_spec``, else over 10 time constants of the slowest pole.
    step_amplitude : float
        Amplitude of the reference step.
    input_disturbance, output_disturbance : float or None
        Step amplitudes at the plant input / output (None: not simulated).
    signals : mapping of str to array or callable, optional
        Reference signals (samples on ``signal_t`` or callables of time), e.g.
        ``{"sines": lambda t: np.sin(0.5 * np.pi * t) + np.sin(2 * np.pi * t)}``.
    signal_t : array_like, optional
        Time grid of the signal simulations (default ``t``).
    omega : array_like, optional
        Frequency grid for the frequency checks (default: per spec, see there).
    stability_tol : float
        Real-part margin of the pole test.
    plant_unstable_poles, plant_origin_poles : int or array_like of int
        Callable plants only: open-loop right half-plane and origin poles (one for all members
        or one per member).

    Returns
    -------
    DesignCheck
        With an unstable member every downstream verdict is "not applicable" (see
        :meth:`DesignCheck.rows`).

    Examples
    --------
    >>> import control, numpy as np
    >>> from trilayer.runtime import qft
    >>> plants = [control.tf([k], [1.0, 1.0]) for k in (1.0, 2.0)]
    >>> G = qft.Controller((qft.Gain(5.0), qft.Integrator(), qft.RealZero(1.0)))
    >>> result = qft.check_design(plants, G, specs=[qft.robust_stability(1.5)],
    ...                           step_spec=qft.StepSpec(overshoot=0.2, settling_time=2.0))
    >>> result.stability.family_stable
    True
    """
    if not (math.isfinite(step_amplitude) and step_amplitude != 0):
        raise ValueError(f"step_amplitude: expected a finite non-zero value, got {step_amplitude!r}")
    if step_spec is not None and not isinstance(step_spec, StepSpec):
        raise TypeError(f"step_spec: expected a StepSpec or None, got {step_spec!r}")
    spec = step_spec
    if isinstance(plant, DelayFamily):
        return _check_delay_design(plant, controller, prefilter, specs, spec, t, step_amplitude,
                                   input_disturbance, output_disturbance, signals, signal_t, omega)
    if _is_response_family(plant):  # frequency responses only: Nyquist and the frequency checks
        stability = closed_loop_stability(plant, controller, plant_unstable_poles=plant_unstable_poles,
                                          plant_origin_poles=plant_origin_poles)
        frequency = check_frequency_specs(plant, controller, specs, prefilter, omega=omega)
        return DesignCheck(stability, frequency, None, spec)
    family = as_state_space_family(plant)
    loops = closed_loop_family(family, controller, prefilter)
    stability = closed_loop_stability(loops, tol=stability_tol)
    frequency = check_frequency_specs(family, controller, specs, prefilter, omega=omega)
    t = _default_time(loops.poles(), stability, spec, 0.0) if t is None else np.asarray(t, dtype=float)
    simulate = lambda tt, **kw: simulate_family(loops, tt, **kw)  # noqa: E731
    return _time_checks(simulate, _final_values(loops, stability.stable), stability, frequency, spec, t,
                        step_amplitude, input_disturbance, output_disturbance, signals, signal_t)


def _is_response_family(plant: Any) -> bool:
    """A callable ``plant(omega) -> (m, n)`` without a state-space form (not LTI, no arrays)."""
    if isinstance(plant, (control.LTI, StateSpaceFamily, tuple, list, np.ndarray)):
        return False
    if callable(getattr(plant, "to_statespace_arrays", None)):
        return False
    return callable(plant)


def _final_values(loops: ClosedLoopFamily, stable: np.ndarray) -> np.ndarray:
    """Closed-loop static gain from the reference per member (inf where not stable)."""
    final = np.full(loops.n_members, np.inf)
    if np.any(stable):
        good = np.flatnonzero(stable)
        sub = ClosedLoopFamily(*(x[..., good] for x in (loops.a, loops.b, loops.c, loops.d)),
                               output_names=loops.output_names)
        final[good] = sub.dcgain()[0, 0]
    return final


def _check_delay_design(plant: DelayFamily, controller: Any, prefilter: Any, specs: Sequence[Any],
                        spec: StepSpec | None, t: np.ndarray | None, step_amplitude: float,
                        input_disturbance: float | None, output_disturbance: float | None,
                        signals: Mapping[str, Any] | None, signal_t: np.ndarray | None,
                        omega: np.ndarray | None) -> DesignCheck:
    """:func:`check_design` of a delay family: Nyquist per member, exact frequency responses,
    delay-line simulations; final values from the rational loop (the delay is 1 at DC)."""
    stability = closed_loop_stability(plant, controller)
    frequency = check_frequency_specs(plant, controller, specs, prefilter, omega=omega)
    rational = closed_loop_family(plant.rational, controller, prefilter)
    if t is None:
        t = _default_time(rational.poles(), stability, spec, float(plant.delay.max()))
    simulate = lambda tt, **kw: simulate_delay_family(plant, controller, tt, prefilter, **kw)  # noqa: E731
    return _time_checks(simulate, _final_values(rational, stability.stable), stability, frequency, spec,
                        np.asarray(t, dtype=float), step_amplitude, input_disturbance, output_disturbance,
                        signals, signal_t)


def _time_checks(simulate: Any, final: np.ndarray, stability: StabilityCheck, frequency: tuple, spec: StepSpec | None,
                 t: np.ndarray, step_amplitude: float, input_disturbance: float | None,
                 output_disturbance: float | None, signals: Mapping[str, Any] | None,
                 signal_t: np.ndarray | None) -> DesignCheck:
    """The step, disturbance and signal simulations of :func:`check_design` and their metrics."""
    responses: dict[str, FamilyTimeResponse] = {}
    responses["step"] = simulate(t, reference=step_amplitude)
    step = step_metrics(t, responses["step"].output, final * step_amplitude, step_amplitude,
                        spec.settling_band if spec else 0.02, control_effort=responses["step"].control)
    disturbances = {}
    for name, amp in (("input_disturbance", input_disturbance), ("output_disturbance", output_disturbance)):
        if amp is not None:
            res = simulate(t, **{name: float(amp)})
            responses[f"{name}_step"] = res
            disturbances[f"{name}_step"] = ResponseMetrics.from_response(f"{name}_step", res)
    signal_results = {}
    if signals:
        ts = t if signal_t is None else np.asarray(signal_t, dtype=float)
        for name, sig in signals.items():
            if name in responses:
                raise ValueError(f"signals: name {name!r} clashes with a built-in test")
            res = simulate(ts, reference=sig)
            responses[name] = res
            signal_results[name] = ResponseMetrics.from_response(name, res)
    return DesignCheck(stability, frequency, step, spec, disturbances, signal_results, responses)
