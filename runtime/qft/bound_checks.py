"""Argument checks shared by the Horowitz bound computations: phase grid, template, weights.

Internal to the bound modules (:mod:`.horowitz`, :mod:`.bound_type`, :mod:`.closed_loop_bounds`,
:mod:`.general_bounds`, :mod:`.tracking_bounds`): no public names.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .validation import ArgumentTypeError, complex_array, real_array, short_repr

__all__: list[str] = []


def check_phases(phases_deg: Any) -> np.ndarray:
    p = real_array("phases_deg", phases_deg, "degrees")
    if p.ndim != 1 or p.size == 0:
        raise ValueError(f"phases_deg must be a non-empty 1-D array, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("phases_deg must be finite")
    if p.min() < -360.0 or p.max() > 0.0:
        raise ValueError(f"phases_deg must lie within [-360, 0], got [{p.min()}, {p.max()}]")
    if p.size > 1 and np.any(np.diff(p) <= 0):
        raise ValueError("phases_deg must be strictly ascending")
    p = p.copy()
    p.setflags(write=False)
    return p


#: Largest template (points at one frequency) :func:`bound` accepts: the closed-form intervals
#: cost ``n_points x n_phases`` work and memory (1e5 points on 361 phases: about 2 s, 0.3 GB).
#: Reduce a larger family to its Nichols boundary first (``Template.boundaries``): the bounds of
#: magnitude specifications depend on the boundary only.
MAX_TEMPLATE_POINTS = 100_000


def check_template(template: Any, nominal: Any) -> tuple[np.ndarray, complex]:
    t = complex_array("template", template)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"template must be a non-empty 1-D array of complex plant values, got shape {t.shape}")
    if t.size > MAX_TEMPLATE_POINTS:
        raise ValueError(f"template has {t.size} points, more than MAX_TEMPLATE_POINTS = "
                         f"{MAX_TEMPLATE_POINTS}; reduce it to its Nichols boundary "
                         "(Template.boundaries) first")
    if not np.all(np.isfinite(t)):
        raise ValueError("template contains NaN or infinite values")
    if np.any(t == 0):
        raise ValueError(f"template[{int(np.argmax(t == 0))}] is 0; plant values must be nonzero")
    n = complex_array("nominal", nominal)
    if n.ndim != 0:
        raise ValueError(f"nominal must be a complex scalar, got shape {n.shape}")
    n = complex(n)
    if not np.isfinite(n) or n == 0:
        raise ValueError(f"nominal must be a finite nonzero complex value, got {n!r}")
    return t, n


def check_positive(name: str, value: Any) -> float:
    if isinstance(value, (str, bytes, bool, np.bool_)) or np.iscomplexobj(value):
        raise ArgumentTypeError(f"{name} must be a real finite scalar > 0, got {short_repr(value)} "
                                f"({type(value).__name__})")
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentTypeError(f"{name} must be a real finite scalar > 0, got {short_repr(value)}") from None
    if v.ndim != 0 or not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a finite scalar > 0, got {short_repr(value)}")
    return float(v)


def check_radius(disk_radius: Any) -> float:
    rho = float(np.asarray(disk_radius, dtype=float)) if not isinstance(disk_radius, (str, bytes)) else np.nan
    if not (0.0 <= rho < 1.0):
        raise ValueError(f"disk_radius must lie in [0, 1) (a multiplicative disk), got {short_repr(disk_radius)}")
    return rho
