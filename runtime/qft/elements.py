"""Controller elements: the factors of a :class:`~trilayer.runtime.qft.controller.Controller`.

A :class:`Controller` is a product of elements in Bode (DC-normalised) form:

==================  =====================================================  ==================
element             factor                                                 parameters
==================  =====================================================  ==================
``Gain``            ``k``                                                  ``k`` (any sign)
``Integrator``      ``s**-count``                                          ``count`` >= 1
``Differentiator``  ``s**count``                                           ``count`` >= 1
``RealZero``        ``1 + s/omega``   (zero at ``-omega``)                 ``omega != 0``
``RealPole``        ``1 / (1 + s/omega)``                                  ``omega != 0``
``ComplexZero``     ``1 + 2 zeta s/omega_n + (s/omega_n)**2``              ``|zeta| < 1``
``ComplexPole``     the reciprocal                                         ``|zeta| < 1``
``LeadLag``         ``(1 + s/omega_zero) / (1 + s/omega_pole)``            both ``> 0``
``Notch``           ``(s^2 + 2 zeta_zero w s + w^2)/(s^2 + 2 zeta_pole w s + w^2)``
``SecondOrder``     second over second, DC-normalised (four parameters)
==================  =====================================================  ==================
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .element_base import Element
from .validation import check_real

__all__ = [  # and Element, from element_base
    "Gain",
    "Integrator",
    "Differentiator",
    "RealZero",
    "RealPole",
    "ComplexZero",
    "ComplexPole",
    "LeadLag",
    "Notch",
    "SecondOrder",
]

# --------------------------------------------------------------------------------------------
# elements
# --------------------------------------------------------------------------------------------
def _check_zeta(name: str, value: Any) -> float:
    v = check_real(name, value)
    if not -1.0 < v < 1.0:
        raise ValueError(
            f"{name} must lie in (-1, 1) for a complex pair, got {value!r} "
            "(use two real factors for zeta >= 1)"
        )
    return v


def _first(omega: float) -> tuple[np.ndarray, ...]:
    """The monic factor ``s + omega`` (descending coefficients)."""
    return (np.array([1.0, omega]),)


def _second(omega_n: float, zeta: float) -> tuple[np.ndarray, ...]:
    """The monic factor ``s**2 + 2 zeta omega_n s + omega_n**2``."""
    return (np.array([1.0, 2.0 * zeta * omega_n, omega_n**2]),)


def _first_response(s: np.ndarray, omega: float) -> np.ndarray:
    return 1.0 + s / omega


def _second_response(s: np.ndarray, omega_n: float, zeta: float) -> np.ndarray:
    x = s / omega_n
    return 1.0 + 2.0 * zeta * x + x * x


def _pair_roots(omega_n: float, zeta: float) -> np.ndarray:
    re = -zeta * omega_n
    im = omega_n * math.sqrt(1.0 - zeta * zeta)
    return np.array([re + 1j * im, re - 1j * im])


@dataclasses.dataclass(frozen=True)
class Gain(Element):
    """Constant gain ``k`` (any nonzero real).

    Parameters
    ----------
    k : float
        The gain (nonzero, any sign).
    """

    k: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "k", check_real("Gain.k", self.k, nonzero=True))

    def response(self, s: np.ndarray) -> np.ndarray:
        return np.full(s.shape, self.k, complex)

    def zpk_gain(self) -> float:
        return self.k

    def to_params(self) -> np.ndarray:
        return np.array([math.log(abs(self.k))])

    def from_params(self, p: np.ndarray) -> "Gain":
        return Gain(math.copysign(math.exp(p[0]), self.k))

    def params_response(self, p: np.ndarray, s: np.ndarray) -> np.ndarray:
        return np.broadcast_to(math.copysign(1.0, self.k) * np.exp(p[:, :1]), (p.shape[0],) + s.shape) + 0j


@dataclasses.dataclass(frozen=True)
class Integrator(Element):
    """``1 / s**count``.

    Parameters
    ----------
    count : int
        Number of poles at the origin (>= 1).
    """

    count: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.count, (int, np.integer)) or self.count < 1:
            raise ValueError(f"Integrator.count must be an integer >= 1, got {self.count!r}")

    def response(self, s: np.ndarray) -> np.ndarray:
        return 1.0 / s**self.count

    def poles(self) -> np.ndarray:
        return np.zeros(self.count, complex)

    def den_factors(self) -> tuple[np.ndarray, ...]:
        return tuple(np.array([1.0, 0.0]) for _ in range(self.count))


@dataclasses.dataclass(frozen=True)
class Differentiator(Element):
    """``s**count``.

    Parameters
    ----------
    count : int
        Number of zeros at the origin (>= 1).
    """

    count: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.count, (int, np.integer)) or self.count < 1:
            raise ValueError(f"Differentiator.count must be an integer >= 1, got {self.count!r}")

    def response(self, s: np.ndarray) -> np.ndarray:
        return s**self.count

    def zeros(self) -> np.ndarray:
        return np.zeros(self.count, complex)

    def num_factors(self) -> tuple[np.ndarray, ...]:
        return tuple(np.array([1.0, 0.0]) for _ in range(self.count))


@dataclasses.dataclass(frozen=True)
class RealZero(Element):
    """``1 + s/omega``: a zero at ``s = -omega`` (``omega < 0``: right half-plane zero).

    Parameters
    ----------
    omega : float
        Corner frequency (rad/s), nonzero.
    """

    omega: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "omega", check_real("RealZero.omega", self.omega, nonzero=True))

    def response(self, s: np.ndarray) -> np.ndarray:
        return _first_response(s, self.omega)

    def zeros(self) -> np.ndarray:
        return np.array([-self.omega], complex)

    def zpk_gain(self) -> float:
        return 1.0 / self.omega

    def num_factors(self) -> tuple[np.ndarray, ...]:
        return _first(self.omega)

    def to_params(self) -> np.ndarray:
        return np.array([math.log(self.omega)]) if self.omega > 0 else np.zeros(0)

    def from_params(self, p: np.ndarray) -> "RealZero":
        return RealZero(math.exp(p[0])) if self.omega > 0 else self

    def params_response(self, p: np.ndarray, s: np.ndarray) -> np.ndarray:
        if self.omega < 0:
            return super().params_response(p, s)
        return 1.0 + s[None, :] * np.exp(-p[:, :1])


@dataclasses.dataclass(frozen=True)
class RealPole(Element):
    """``1 / (1 + s/omega)``: a pole at ``s = -omega`` (``omega < 0``: unstable pole).

    Parameters
    ----------
    omega : float
        Corner frequency (rad/s), nonzero.
    """

    omega: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "omega", check_real("RealPole.omega", self.omega, nonzero=True))

    def response(self, s: np.ndarray) -> np.ndarray:
        return 1.0 / _first_response(s, self.omega)

    def poles(self) -> np.ndarray:
        return np.array([-self.omega], complex)

    def zpk_gain(self) -> float:
        return self.omega

    def den_factors(self) -> tuple[np.ndarray, ...]:
        return _first(self.omega)

    def to_params(self) -> np.ndarray:
        return np.array([math.log(self.omega)]) if self.omega > 0 else np.zeros(0)

    def from_params(self, p: np.ndarray) -> "RealPole":
        return RealPole(math.exp(p[0])) if self.omega > 0 else self

    def params_response(self, p: np.ndarray, s: np.ndarray) -> np.ndarray:
        if self.omega < 0:
            return super().params_response(p, s)
        return 1.0 / (1.0 + s[None, :] * np.exp(-p[:, :1]))


def _second_batch(s: np.ndarray, log_omega: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``1 + 2 zeta x + x**2``, ``x = s / omega_n``, for a batch of (log omega_n, zeta logit)."""
    x = s[None, :] * np.exp(-log_omega)[:, None]
    zeta = np.clip(1.0 / (1.0 + np.exp(-q)), 1e-4, 1.0 - 1e-4)
    return 1.0 + 2.0 * zeta[:, None] * x + x * x


def _zeta_to_param(zeta: float) -> float:
    return math.log(zeta / (1.0 - zeta))


def _param_to_zeta(q: float) -> float:
    # logistic map keeps 0 < zeta < 1 during refinement; clipped away from the ends
    return float(np.clip(1.0 / (1.0 + math.exp(-q)), 1e-4, 1.0 - 1e-4))


@dataclasses.dataclass(frozen=True)
class ComplexZero(Element):
    """``1 + 2 zeta s/omega_n + (s/omega_n)**2`` (``zeta < 0``: right half-plane pair).

    Parameters
    ----------
    omega_n : float
        Natural frequency (rad/s), > 0.
    zeta : float
        Damping ratio in (-1, 1).
    """

    omega_n: float
    zeta: float

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "omega_n", check_real("ComplexZero.omega_n", self.omega_n, positive=True)
        )
        object.__setattr__(self, "zeta", _check_zeta("ComplexZero.zeta", self.zeta))

    def response(self, s: np.ndarray) -> np.ndarray:
        return _second_response(s, self.omega_n, self.zeta)

    def zeros(self) -> np.ndarray:
        return _pair_roots(self.omega_n, self.zeta)

    def zpk_gain(self) -> float:
        return self.omega_n**-2

    def num_factors(self) -> tuple[np.ndarray, ...]:
        return _second(self.omega_n, self.zeta)

    def to_params(self) -> np.ndarray:
        if self.zeta <= 0:
            return np.zeros(0)
        return np.array([math.log(self.omega_n), _zeta_to_param(self.zeta)])

    def from_params(self, p: np.ndarray) -> "ComplexZero":
        if self.zeta <= 0:
            return self
        return ComplexZero(math.exp(p[0]), _param_to_zeta(p[1]))

    def params_response(self, p: np.ndarray, s: np.ndarray) -> np.ndarray:
        if self.zeta <= 0:
            return super().params_response(p, s)
        return _second_batch(s, p[:, 0], p[:, 1])


@dataclasses.dataclass(frozen=True)
class ComplexPole(Element):
    """``1 / (1 + 2 zeta s/omega_n + (s/omega_n)**2)``.

    Parameters
    ----------
    omega_n : float
        Natural frequency (rad/s), > 0.
    zeta : float
        Damping ratio in (-1, 1).
    """

    omega_n: float
    zeta: float

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "omega_n", check_real("ComplexPole.omega_n", self.omega_n, positive=True)
        )
        object.__setattr__(self, "zeta", _check_zeta("ComplexPole.zeta", self.zeta))

    def response(self, s: np.ndarray) -> np.ndarray:
        return 1.0 / _second_response(s, self.omega_n, self.zeta)

    def poles(self) -> np.ndarray:
        return _pair_roots(self.omega_n, self.zeta)

    def zpk_gain(self) -> float:
        return self.omega_n**2

    def den_factors(self) -> tuple[np.ndarray, ...]:
        return _second(self.omega_n, self.zeta)

    def to_params(self) -> np.ndarray:
        if self.zeta <= 0:
            return np.zeros(0)
        return np.array([math.log(self.omega_n), _zeta_to_param(self.zeta)])

    def from_params(self, p: np.ndarray) -> "ComplexPole":
        if self.zeta <= 0:
            return self
        return ComplexPole(math.exp(p[0]), _param_to_zeta(p[1]))

    def params_response(self, p: np.ndarray, s: np.ndarray) -> np.ndarray:
        if self.zeta <= 0:
            return super().params_response(p, s)
        return 1.0 / _second_batch(s, p[:, 0], p[:, 1])


@dataclasses.dataclass(frozen=True)
class LeadLag(Element):
    """``(1 + s/omega_zero) / (1 + s/omega_pole)``: lead if ``omega_zero < omega_pole``.

    Parameters
    ----------
    omega_zero, omega_pole : float
        Corner frequencies (rad/s) of the zero and the pole, > 0.
    """

    omega_zero: float
    omega_pole: float

    def __post_init__(self) -> None:
        for f in ("omega_zero", "omega_pole"):
            object.__setattr__(
                self, f, check_real(f"LeadLag.{f}", getattr(self, f), positive=True)
            )

    def response(self, s: np.ndarray) -> np.ndarray:
        return _first_response(s, self.omega_zero) / _first_response(s, self.omega_pole)

    def zeros(self) -> np.ndarray:
        return np.array([-self.omega_zero], complex)

    def poles(self) -> np.ndarray:
        return np.array([-self.omega_pole], complex)

    def zpk_gain(self) -> float:
        return self.omega_pole / self.omega_zero

    def num_factors(self) -> tuple[np.ndarray, ...]:
        return _first(self.omega_zero)

    def den_factors(self) -> tuple[np.ndarray, ...]:
        return _first(self.omega_pole)

    def to_params(self) -> np.ndarray:
        return np.log([self.omega_zero, self.omega_pole])

    def from_params(self, p: np.ndarray) -> "LeadLag":
        return LeadLag(math.exp(p[0]), math.exp(p[1]))

    def params_response(self, p: np.ndarray, s: np.ndarray) -> np.ndarray:
        return (1.0 + s[None, :] * np.exp(-p[:, :1])) / (1.0 + s[None, :] * np.exp(-p[:, 1:2]))


@dataclasses.dataclass(frozen=True)
class SecondOrder(Element):
    """DC-normalised second over second:
    ``(1 + 2 zeta_zero s/omega_zero + (s/omega_zero)^2) / (1 + 2 zeta_pole s/omega_pole + ...)``.

    Parameters
    ----------
    omega_zero, omega_pole : float
        Natural frequencies (rad/s) of numerator and denominator, > 0.
    zeta_zero, zeta_pole : float
        Their damping ratios.
    """

    omega_zero: float
    zeta_zero: float
    omega_pole: float
    zeta_pole: float

    def __post_init__(self) -> None:
        for f in ("omega_zero", "omega_pole"):
            object.__setattr__(
                self, f, check_real(f"{type(self).__name__}.{f}", getattr(self, f), positive=True)
            )
        for f in ("zeta_zero", "zeta_pole"):
            object.__setattr__(self, f, _check_zeta(f"{type(self).__name__}.{f}", getattr(self, f)))

    def response(self, s: np.ndarray) -> np.ndarray:
        return _second_response(s, self.omega_zero, self.zeta_zero) / _second_response(
            s, self.omega_pole, self.zeta_pole
        )

    def zeros(self) -> np.ndarray:
        return _pair_roots(self.omega_zero, self.zeta_zero)

    def poles(self) -> np.ndarray:
        return _pair_roots(self.omega_pole, self.zeta_pole)

    def zpk_gain(self) -> float:
        return (self.omega_pole / self.omega_zero) ** 2

    def num_factors(self) -> tuple[np.ndarray, ...]:
        return _second(self.omega_zero, self.zeta_zero)

    def den_factors(self) -> tuple[np.ndarray, ...]:
        return _second(self.omega_pole, self.zeta_pole)

    def to_params(self) -> np.ndarray:
        if self.zeta_zero <= 0 or self.zeta_pole <= 0:
            return np.zeros(0)
        return np.array(
            [
                math.log(self.omega_zero),
                _zeta_to_param(self.zeta_zero),
                math.log(self.omega_pole),
                _zeta_to_param(self.zeta_pole),
            ]
        )

    def from_params(self, p: np.ndarray) -> "SecondOrder":
        if self.zeta_zero <= 0 or self.zeta_pole <= 0:
            return self
        return dataclasses.replace(
            self,
            omega_zero=math.exp(p[0]),
            zeta_zero=_param_to_zeta(p[1]),
            omega_pole=math.exp(p[2]),
            zeta_pole=_param_to_zeta(p[3]),
        )

    def params_response(self, p: np.ndarray, s: np.ndarray) -> np.ndarray:
        if self.zeta_zero <= 0 or self.zeta_pole <= 0:
            return super().params_response(p, s)
        return _second_batch(s, p[:, 0], p[:, 1]) / _second_batch(s, p[:, 2], p[:, 3])


@dataclasses.dataclass(frozen=True)
class Notch(Element):
    """``(s^2 + 2 zeta_zero w s + w^2) / (s^2 + 2 zeta_pole w s + w^2)`` at ``w = omega_n``
    (a notch for ``zeta_zero < zeta_pole``).

    Parameters
    ----------
    omega_n : float
        Centre frequency (rad/s), > 0.
    zeta_zero, zeta_pole : float
        Damping ratios of the zeros and the poles.
    """

    omega_n: float
    zeta_zero: float
    zeta_pole: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "omega_n", check_real("Notch.omega_n", self.omega_n, positive=True))
        object.__setattr__(self, "zeta_zero", _check_zeta("Notch.zeta_zero", self.zeta_zero))
        object.__setattr__(self, "zeta_pole", _check_zeta("Notch.zeta_pole", self.zeta_pole))

    def _as_second(self) -> SecondOrder:
        return SecondOrder(self.omega_n, self.zeta_zero, self.omega_n, self.zeta_pole)

    def response(self, s: np.ndarray) -> np.ndarray:
        return self._as_second().response(s)

    def zeros(self) -> np.ndarray:
        return self._as_second().zeros()

    def poles(self) -> np.ndarray:
        return self._as_second().poles()

    def num_factors(self) -> tuple[np.ndarray, ...]:
        return self._as_second().num_factors()

    def den_factors(self) -> tuple[np.ndarray, ...]:
        return self._as_second().den_factors()

    def to_params(self) -> np.ndarray:
        if self.zeta_zero <= 0 or self.zeta_pole <= 0:
            return np.zeros(0)
        return np.array(
            [math.log(self.omega_n), _zeta_to_param(self.zeta_zero), _zeta_to_param(self.zeta_pole)]
        )

    def from_params(self, p: np.ndarray) -> "Notch":
        if self.zeta_zero <= 0 or self.zeta_pole <= 0:
            return self
        return Notch(math.exp(p[0]), _param_to_zeta(p[1]), _param_to_zeta(p[2]))

    def params_response(self, p: np.ndarray, s: np.ndarray) -> np.ndarray:
        if self.zeta_zero <= 0 or self.zeta_pole <= 0:
            return super().params_response(p, s)
        return _second_batch(s, p[:, 0], p[:, 1]) / _second_batch(s, p[:, 0], p[:, 2])




