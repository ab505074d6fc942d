"""A design rule: no controller zero may cancel a lightly damped plant pole.

A controller zero on (or next to) a lightly damped plant pole removes that mode from the loop
gain but not from the plant: the mode stays in the closed loop, excited by disturbances at the
plant input, with the damping it had in open loop (the input-disturbance response rings), and a
small shift of the pole (another member of the family, a modelling error) turns the cancellation
into a lightly damped pole-zero pair right where ``|L|`` is large. QFT practice (Horowitz;
Yaniv 1999, ch. 6) forbids it; :func:`lightly_damped_cancellations` flags it for any plant.

Rule: a plant pole ``p`` with damping ``-Re(p)/|p| < max_damping`` and a controller zero ``z``
with ``|z - p| <= max_distance * |p|`` form a cancellation.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .controller import Controller
from .validation import check_real, complex_array

__all__ = ["Cancellation", "lightly_damped_cancellations", "damping"]


@dataclasses.dataclass(frozen=True)
class Cancellation:
    """One controller zero next to one lightly damped plant pole.

    Parameters
    ----------
    member : int
        index of the plant member (row of ``plant_poles``).
    pole : complex
        the plant pole, rad/s.
    zero : complex
        the controller zero, rad/s.
    distance : float
        ``|zero - pole| / |pole|``.
    pole_damping : float
        ``-Re(pole) / |pole|``.
    """

    member: int
    pole: complex
    zero: complex
    distance: float
    pole_damping: float

    def describe(self) -> str:
        """One line: ``zero -0.7+24.9j next to the pole -0.74+24.8j (damping 0.03) of member 3``."""
        return (f"zero {self.zero.real:.4g}{self.zero.imag:+.4g}j next to the pole "
                f"{self.pole.real:.4g}{self.pole.imag:+.4g}j (damping {self.pole_damping:.3g}, "
                f"distance {100 * self.distance:.2g} % of |p|) of member {self.member}")


def damping(roots: Any) -> np.ndarray:
    """``-Re(r)/|r|`` of every root (1 for a root at the origin).

    Parameters
    ----------
    roots : array_like
        complex roots, any shape.

    Returns
    -------
    numpy.ndarray
        same shape.
    """
    r = np.asarray(roots, dtype=complex)
    mag = np.abs(r)
    return np.where(mag > 0, -r.real / np.where(mag > 0, mag, 1.0), 1.0)


def lightly_damped_cancellations(plant_poles: Any, controller: Any, *, max_damping: float = 0.1,
                                 max_distance: float = 0.1) -> list[Cancellation]:
    """Every (member, plant pole, controller zero) triple where a zero cancels a lightly damped pole.

    Parameters
    ----------
    plant_poles : array_like
        complex poles, shape ``(n_poles,)`` for one plant or ``(n_members, n_poles)`` for a family
        (NaN pads unequal pole counts).
    controller : Controller or array_like
        a :class:`~trilayer.runtime.qft.controller.Controller` or its zeros (complex, 1-D).
    max_damping : float
        poles with damping below this are lightly damped, in (0, 1].
    max_distance : float
        relative distance ``|z - p| / |p|`` at or below which a zero cancels the pole, > 0.

    Returns
    -------
    list of Cancellation
        empty when the design obeys the rule; ordered by member, then distance.

    Examples
    --------
    >>> from trilayer.runtime import qft
    >>> G = qft.Controller((qft.Gain(1.0), qft.ComplexZero(24.9, 0.028), qft.RealPole(100.0)))
    >>> poles = [[-0.74 + 24.8j, -0.74 - 24.8j], [-2.7 + 89.2j, -2.7 - 89.2j]]
    >>> [c.member for c in qft.lightly_damped_cancellations(poles, G)]
    [0, 0]
    """
    md = check_real("max_damping", max_damping)
    if not 0.0 < md <= 1.0:
        raise ValueError(f"max_damping must lie in (0, 1], got {max_damping!r}")
    dist = check_real("max_distance", max_distance, positive=True)
    zeros = controller.zeros if isinstance(controller, Controller) else controller
    z = np.ravel(complex_array("controller", zeros)) if np.size(zeros) else np.zeros(0, complex)
    p = np.asarray(plant_poles, dtype=complex)
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2:
        raise ValueError(f"plant_poles must be 1-D or 2-D (members, poles), got shape {p.shape}")
    finite = np.isfinite(p)
    light = finite & (damping(np.where(finite, p, 0)) < md) & (np.abs(np.where(finite, p, 0)) > 0)
    if not z.size or not light.any():
        return []
    pp = np.where(light, p, np.nan)
    rel = np.abs(z[None, None, :] - pp[:, :, None]) / np.abs(pp)[:, :, None]  # (m, n_p, n_z)
    hit = np.argwhere(np.nan_to_num(rel, nan=np.inf) <= dist)
    out = [Cancellation(int(i), complex(p[i, j]), complex(z[k]), float(rel[i, j, k]),
                        float(damping(p[i, j]))) for i, j, k in hit]
    return sorted(out, key=lambda c: (c.member, c.distance))
