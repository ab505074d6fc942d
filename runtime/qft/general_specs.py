"""General closed-loop specs ``|(A + B L)/(C + D L)| <= W`` (the QFT toolbox's ``genbnds`` form).

:class:`GeneralSpec` with constant coefficients, functions of omega or of omega and the plant
value; :func:`tracking_error` and :func:`reference_control_effort` are the two with a prefilter,
:func:`general_spec` takes any coefficients. Their bounds are exact, closed form
(:func:`~trilayer.runtime.qft.general_bounds.general_intervals`).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any, Callable, Union

import control
import numpy as np

from .spec_base import GENERAL_KINDS, Band, Limit, Weighted, check_band, check_limit
from .validation import ArgumentTypeError, check_omega, lti_frequency_response, short_repr

__all__ = ["GeneralSpec", "tracking_error", "reference_control_effort", "general_spec"]


Coefficient = Union[complex, Callable[..., np.ndarray], control.LTI]


def _coefficient(value: Any, omega: np.ndarray, plant: np.ndarray, name: str) -> np.ndarray:
    """A coefficient at ``omega`` for plant values ``plant`` (broadcast to their shape)."""
    if isinstance(value, control.LTI):
        out = lti_frequency_response(value, omega, name, proper=False)
    elif callable(value):
        try:
            out = value(omega, plant)
        except TypeError:
            out = value(omega)
    elif isinstance(value, numbers.Number) and not isinstance(value, bool):
        out = complex(value)
    else:
        raise ArgumentTypeError(f"{name} must be a number, a callable (omega[, plant]) or an LTI system, "
                                f"got {short_repr(value)}")
    out = np.asarray(out, dtype=complex)
    try:
        out = np.broadcast_to(out, np.broadcast_shapes(np.shape(plant), np.shape(omega)))
    except ValueError:
        raise ValueError(f"{name} returned shape {out.shape}, which does not broadcast with the plant values "
                         f"{np.shape(plant)}") from None
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} is not finite at some frequency")
    return out


@dataclass(frozen=True)
class GeneralSpec(Weighted):
    """``|(A + B L)/(C + D L)| <= W(omega)`` over a band, ``L = G P`` the member's loop.

    The QFT toolbox's general form (``genbnds``, written there with ``G``: its ``B G`` is
    ``(B / P) L`` here, i.e. pass a coefficient that is a function of the plant).

    Parameters
    ----------
    kind : str
        One of :data:`GENERAL_KINDS`.
    limit : float, callable or control.LTI
        ``W`` (linear magnitude).
    a, b, c, d : complex, callable or control.LTI
        Coefficients: a constant, an LTI system (its value at ``j omega``), a callable
        ``f(omega)`` or ``f(omega, plant)`` returning complex values broadcast with the plant
        values ``P_i(j omega)``.
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s (inclusive).
    name : str, optional
        Label (default: ``kind``).
    """

    kind: str
    limit: Limit
    a: Coefficient = 0.0
    b: Coefficient = 1.0
    c: Coefficient = 1.0
    d: Coefficient = 1.0
    band: tuple[float, float] = (0.0, np.inf)
    name: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in GENERAL_KINDS:
            raise ValueError(f"kind must be one of {GENERAL_KINDS}, got {self.kind!r}")
        object.__setattr__(self, "band", check_band(self.band))
        check_limit(self.limit)
        for name in "abcd":
            value = getattr(self, name)
            if not (callable(value) or isinstance(value, control.LTI) or
                    (isinstance(value, numbers.Number) and not isinstance(value, bool))):
                raise ArgumentTypeError(f"{name} must be a number, a callable or an LTI system, got "
                                        f"{short_repr(value)}")

    def coefficients(self, omega: Any, plant: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, C, D)`` at ``omega`` for the plant values ``plant`` (broadcast together).

        Parameters
        ----------
        omega : array_like
            Frequencies (rad/s).
        plant : array_like
            Complex plant values ``P_i(j omega)``, broadcast with ``omega``.

        Returns
        -------
        tuple of numpy.ndarray
        """
        w = check_omega(omega, one_d=False)
        p = np.asarray(plant, dtype=complex)
        return tuple(_coefficient(getattr(self, k), w, p, k.upper()) for k in "abcd")

    def value(self, omega: Any, plant: Any, loop: Any) -> np.ndarray:
        """``|(A + B L)/(C + D L)|`` for plant values and loops ``L`` (broadcast; ``inf`` at a pole).

        Parameters
        ----------
        omega : array_like
            Frequencies (rad/s).
        plant, loop : array_like
            ``P`` and ``L = G P`` at those frequencies.

        Returns
        -------
        numpy.ndarray
        """
        a, b, c, d = self.coefficients(omega, plant)
        l = np.asarray(loop, dtype=complex)
        with np.errstate(divide="ignore", invalid="ignore"):
            mag = np.abs((a + b * l) / (c + d * l))
        return np.where(np.isnan(mag), np.inf, mag)


def _prefilter_value(prefilter: Any, omega: np.ndarray) -> np.ndarray:
    if prefilter is None:
        return np.ones(np.shape(omega), complex)
    if isinstance(prefilter, control.LTI) or (hasattr(prefilter, "zeros") and hasattr(prefilter, "poles")):
        return lti_frequency_response(prefilter, omega, "prefilter")
    if callable(prefilter):
        return np.asarray(prefilter(omega), dtype=complex)
    return np.full(np.shape(omega), complex(prefilter))


def tracking_error(limit: Limit, band: Band = (0.0, np.inf), prefilter: Any = None,
                   name: str | None = None) -> GeneralSpec:
    """Tracking error ``|1 - F L/(1+L)| = |(1 + (1 - F) L)/(1 + L)| <= W`` (``e = r - y`` per unit ``r``).

    Parameters
    ----------
    limit : float, callable or control.LTI
        ``W`` (linear magnitude).
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s.
    prefilter : control.LTI, Controller, callable or number, optional
        The ``F`` assumed by the bounds (default 1: ``|1/(1+L)|``, the weighted sensitivity on
        the reference path). :func:`~trilayer.runtime.qft.checks.check_design` uses the real one.
    name : str, optional
        Label (default: the kind).

    Returns
    -------
    GeneralSpec
    """
    one_minus_f = lambda w: 1.0 - _prefilter_value(prefilter, w)  # noqa: E731
    return GeneralSpec("tracking_error", limit, 1.0, one_minus_f, 1.0, 1.0, band, name)


def reference_control_effort(limit: Limit, band: Band = (0.0, np.inf), prefilter: Any = None,
                             name: str | None = None) -> GeneralSpec:
    """Control effort due to the reference through the prefilter: ``|F G/(1+L)| <= W``.

    With ``G = L / P``: ``A = 0``, ``B = F / P``, ``C = D = 1``.

    Parameters
    ----------
    limit : float, callable or control.LTI
        ``W`` (linear magnitude).
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s.
    prefilter : control.LTI, Controller, callable or number, optional
        The ``F`` assumed by the bounds (default 1, then the spec equals ``control_effort``).
    name : str, optional
        Label (default: the kind).

    Returns
    -------
    GeneralSpec
    """
    f_over_p = lambda w, p: _prefilter_value(prefilter, w) / p  # noqa: E731
    return GeneralSpec("reference_control_effort", limit, 0.0, f_over_p, 1.0, 1.0, band, name)


def general_spec(limit: Limit, a: Coefficient, b: Coefficient, c: Coefficient, d: Coefficient,
                 band: Band = (0.0, np.inf), name: str | None = None) -> GeneralSpec:
    """``|(A + B L)/(C + D L)| <= W`` with any coefficients (see :class:`GeneralSpec`).

    Parameters
    ----------
    limit : float, callable or control.LTI
        ``W`` (linear magnitude).
    a, b, c, d : complex, callable or control.LTI
        The coefficients (functions of ``omega`` or of ``omega`` and the plant value allowed).
    band : (float, float)
        ``(omega_min, omega_max)`` in rad/s.
    name : str, optional
        Label (default ``"general"``).

    Returns
    -------
    GeneralSpec
    """
    return GeneralSpec("general", limit, a, b, c, d, band, name)
