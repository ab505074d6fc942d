"""What every QFT spec shares: the spec kinds and their formulas, the band, the weight ``W``.

The spec classes (:mod:`.specs`, :mod:`.general_specs`, :mod:`.tracking_specs`) build on
:class:`Banded` (label and band) and :class:`Weighted` (a weight ``W = limit``).
"""

from __future__ import annotations

import numbers
from typing import Any, Callable, Union

import control
import numpy as np

from .validation import check_omega, magnitude, real_array, short_repr

__all__ = ["SPEC_KINDS", "MAGNITUDE_KINDS", "GENERAL_KINDS", "FORMULA"]


Limit = Union[float, Callable[[np.ndarray], np.ndarray]]


Band = tuple[float, float]


#: The kinds that bound one closed-loop magnitude by a weight ``W`` (:class:`ClosedLoopSpec`).
MAGNITUDE_KINDS: tuple[str, ...] = ("stability", "output_disturbance", "input_disturbance", "control_effort",
                                    "sensor_noise")


#: The kinds of :class:`GeneralSpec` (``|(A + B L)/(C + D L)| <= W``).
GENERAL_KINDS: tuple[str, ...] = ("tracking_error", "reference_control_effort", "general")


#: Every specification kind: the five closed-loop magnitude kinds, ``"tracking"``, the general kinds.
SPEC_KINDS: tuple[str, ...] = MAGNITUDE_KINDS + ("tracking",) + GENERAL_KINDS


#: The closed-loop function each kind constrains.
FORMULA: dict[str, str] = {
    "stability": "|L/(1+L)|",
    "sensor_noise": "|L/(1+L)|",
    "output_disturbance": "|1/(1+L)|",
    "input_disturbance": "|P/(1+L)|",
    "control_effort": "|G/(1+L)|",
    "tracking": "|F L/(1+L)|",
    "tracking_error": "|1 - F L/(1+L)|",
    "reference_control_effort": "|F G/(1+L)|",
    "general": "|(A + B L)/(C + D L)|",
}


def check_band(band: tuple[float, float]) -> tuple[float, float]:
    """``band`` as a pair of floats ``0 <= omega_min <= omega_max``, or a ValueError naming it."""
    pair = real_array("band", band, "rad/s")
    if pair.shape != (2,):
        raise ValueError(f"band must be a pair (omega_min, omega_max), got {short_repr(band)}")
    lo, hi = float(pair[0]), float(pair[1])
    if not (0.0 <= lo <= hi) or np.isnan(hi):
        raise ValueError(f"band must satisfy 0 <= omega_min <= omega_max, got {band!r}")
    return lo, hi


class Banded:
    """What every spec shares: a label and the band ``(omega_min, omega_max)`` it applies on."""

    band: tuple[float, float]
    name: str | None
    kind: str

    @property
    def label(self) -> str:
        """Name used in reports."""
        return self.name or self.kind

    def active(self, omega: np.ndarray) -> np.ndarray:
        """Bool: ``omega`` lies in the band."""
        w = check_omega(omega, one_d=False)
        return (w >= self.band[0]) & (w <= self.band[1])


def check_limit(limit: Any) -> None:
    """A ValueError unless ``limit`` is a number > 0, a callable of omega or an LTI system."""
    if not callable(limit) and not isinstance(limit, control.LTI):
        try:
            if not isinstance(limit, numbers.Real):
                raise TypeError
            v = float(limit)
        except (TypeError, ValueError):
            raise ValueError(
                f"limit must be a number > 0, a callable of omega or an LTI system, got {limit!r}"
            ) from None
        if not np.isfinite(v) or v <= 0:
            raise ValueError(f"limit must be > 0 and finite, got {limit!r}")


class Weighted(Banded):
    """A banded spec bounded by a weight ``W = limit`` (closed-loop and general specs)."""

    limit: Limit

    def weight(self, omega: np.ndarray) -> np.ndarray:
        """``W(omega)``, linear magnitude, same shape as ``omega``.

        Parameters
        ----------
        omega : array_like
            Frequencies (rad/s), any shape.

        Returns
        -------
        numpy.ndarray
        """
        return magnitude(self.limit, omega, "limit")
