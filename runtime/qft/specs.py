"""QFT performance specifications: the spec kinds and the closed-loop magnitude specs.

With ``L = G P`` the loop and ``F`` the prefilter:

============================  ==============================  ===========================
spec (``kind``)               closed-loop function             requirement
============================  ==============================  ===========================
``stability``                 ``L/(1+L)``                      ``|.| <= W`` (robust margins)
``output_disturbance``        ``1/(1+L)``                      ``|.| <= W``
``input_disturbance``         ``P/(1+L)``                      ``|.| <= W``
``control_effort``            ``G/(1+L)``                      ``|.| <= W``
``sensor_noise``              ``L/(1+L)``                      ``|.| <= W``
``tracking``                  ``F L/(1+L)``                    ``B_L <= |.| <= B_U``
``tracking_error``            ``1 - F L/(1+L)``                ``|.| <= W``
``reference_control_effort``  ``F G/(1+L)``                    ``|.| <= W``
``general``                   ``(A + B L)/(C + D L)``          ``|.| <= W``
============================  ==============================  ===========================

The last three are :class:`GeneralSpec` objects (the QFT toolbox's ``genbnds`` form, with
``A, B, C, D`` constants, functions of omega, or functions of omega and the plant value): their
bounds are exact, closed form (:func:`~trilayer.runtime.qft.horowitz.general_intervals`). The
prefilter ``F`` of ``tracking_error`` and ``reference_control_effort`` is not known when the
bounds are computed: the spec carries the ``F`` to assume (default 1, the one-degree-of-freedom
loop; e.g. a first guess of the prefilter), and :func:`~trilayer.runtime.qft.checks.check_design`
checks the real one.

``W`` is a constant or a callable of ``omega``; each spec applies over its own band
``(omega_min, omega_max)`` (inclusive). Tracking enters the bounds as the allowed spread
``delta_db = 20 log10(B_U / B_L)``; the prefilter then places the response between the models.

The tracking spec and its tolerance models from time-domain specs are in
:mod:`.tracking_specs`, the general specs in :mod:`.general_specs`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .general_specs import (Coefficient, GeneralSpec, general_spec, reference_control_effort,  # noqa: F401
                            tracking_error)
from .spec_base import (FORMULA, GENERAL_KINDS, MAGNITUDE_KINDS, SPEC_KINDS, Band, Limit,  # noqa: F401
                        Weighted, check_band, check_limit)
from .tracking_specs import (StepSpec, ToleranceCheck, TrackingSpec, check_tolerance_models,  # noqa: F401
                             tolerance_models)

# the kinds, the general and the tracking specs are re-exported from their modules (above)
__all__ = [
    "ClosedLoopSpec",
    "robust_stability",
    "output_disturbance",
    "input_disturbance",
    "control_effort",
    "sensor_noise",
    "margins_from_m",
]


@dataclass(frozen=True)
class ClosedLoopSpec(Weighted):
    """A closed-loop magnitude specification ``|f(L)| <= W(omega)`` over a frequency band.

    Parameters
    ----------
    kind : str
        One of ``"stability"``, ``"output_disturbance"``, ``"input_disturbance"``,
        ``"control_effort"``, ``"sensor_noise"``.
    limit : float, callable or control.LTI
        ``W``: a constant, a callable ``limit(omega) -> array`` (magnitude, linear) or an LTI
        system whose magnitude is used.
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s where the spec applies (inclusive).
    name : str, optional
        Label used in bound sets and reports (default: ``kind``).
    """

    kind: str
    limit: Limit
    band: tuple[float, float] = (0.0, np.inf)
    name: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in MAGNITUDE_KINDS:
            raise ValueError(f"kind must be one of {MAGNITUDE_KINDS}, got {self.kind!r}")
        object.__setattr__(self, "band", check_band(self.band))
        check_limit(self.limit)


_CONSTRUCTOR_DOC = """

    Parameters
    ----------
    limit : float, callable or control.LTI
        ``W`` (linear magnitude): a constant, a callable of ``omega`` or an LTI system.
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s where the spec applies (inclusive).
    name : str, optional
        Label (default: the kind).

    Returns
    -------
    ClosedLoopSpec
    """


def _constructor(function: str, kind: str, summary: str) -> Callable[..., ClosedLoopSpec]:
    """The public constructor ``function`` of the closed-loop spec ``kind``, ``summary`` its first line."""
    def make(limit: Limit, band: Band = (0.0, np.inf), name: str | None = None) -> ClosedLoopSpec:
        return ClosedLoopSpec(kind, limit, band, name)

    make.__name__ = make.__qualname__ = function
    make.__doc__ = summary + _CONSTRUCTOR_DOC
    return make


robust_stability = _constructor("robust_stability", "stability",
                                "``|L/(1+L)| <= W`` (see :func:`margins_from_m` for the implied margins).")
output_disturbance = _constructor("output_disturbance", "output_disturbance",
                                  "Disturbance at the plant output: ``|1/(1+L)| <= W``.")
input_disturbance = _constructor("input_disturbance", "input_disturbance",
                                 "Disturbance at the plant input: ``|P/(1+L)| <= W``.")
control_effort = _constructor("control_effort", "control_effort",
                              "Control effort due to reference or output disturbance: ``|G/(1+L)| <= W``.")
sensor_noise = _constructor("sensor_noise", "sensor_noise", "Sensor noise to output: ``|L/(1+L)| <= W``.")


def margins_from_m(m: float) -> tuple[float, float]:
    """Gain and phase margins guaranteed by ``|L/(1+L)| <= M``.

    Parameters
    ----------
    m : float
        The M-circle level, > 1 for the usual margins.

    Returns
    -------
    gain_margin_db, phase_margin_deg : float
        ``20 log10(1 + 1/M)`` and ``2 arcsin(1/(2M))`` in degrees (for ``M >= 0.5``).
    """
    m = float(m)
    if not np.isfinite(m) or m < 0.5:
        raise ValueError(f"m must be finite and >= 0.5, got {m!r}")
    return 20.0 * np.log10(1.0 + 1.0 / m), float(np.rad2deg(2.0 * np.arcsin(1.0 / (2.0 * m))))
