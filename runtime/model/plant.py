"""The coupled plant: input voltage to tip displacement (paper Eq. 16 x Eq. 39).

The admittance ``Y(s) = I(s)/V(s)`` gives the transferred charge ``Q(s) = Y(s) V(s) / s``
(finite at ``s = 0``: ``Y`` has a zero there), the actuation moment is ``T_a = g Q`` with
``g = E_ppy alpha (h_ppy + h_pvdf) / L`` (Eq. 14-16, generated
:func:`~trilayer.generated.coupling.moment_gain`), and the FEM beam
(:mod:`trilayer.runtime.model.fem`) turns the moment into tip deflection::

    P(s) = y_tip(s) / V(s) = g * (Y(s) / s) * sum_j r_j / (s^2 + 2 zeta omega_j s + omega_j^2).

:func:`actuator` builds one plant, with the exact (infinite-dimensional) admittance of
:func:`trilayer.runtime.model.admittance.exact` or a rational one (a ``control.TransferFunction``);
:func:`family` builds an uncertain family (rational admittance coefficients x tip masses) that is
evaluated vectorised, in chunks of members, without python-control objects.

Units: SI inside; the output unit is ``"m"`` (metres per volt) or ``"mm"`` (the paper's control
problem), stated by the ``output_unit`` attribute of every plant object.

Arrays: a frequency axis is last (python-control's ``(..., n_omega)``): ``response(omega)`` is
``(n_plants, n_omega)``; the beam model has the members last (``beam.omega`` is
``(n_modes, n_plants)``, see :mod:`~trilayer.runtime.model.fem`); the admittance coefficients
``num``/``den`` are still ``(n_plants, n_coefficients)``; the batched state space of
:meth:`PlantFamily.to_statespace_arrays` has the batch axis last, as python-control and the QFT
room: ``A (n_x, n_x, n_plants)``, ``B (n_x, 1, n_plants)``, ``C (1, n_x, n_plants)`` and
``D (1, 1, n_plants)``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import control
import numpy
from numpy.typing import ArrayLike

from trilayer.runtime.model import fem
from trilayer.runtime.model.params import Parameters, short_repr
from trilayer.runtime.model.plant_family import (UNITS, PlantFamily, charge_per_volt_exact,  # noqa: F401
                                                check_units, take_beam)
from trilayer.runtime.model.validation import check_parameters, check_real_array

# UNITS, PlantFamily and charge_per_volt_exact are re-exported from plant_family
__all__ = ["Actuator", "actuator", "family"]


# --------------------------------------------------------------------------------------------
# checks
# --------------------------------------------------------------------------------------------

def _check_p(p: Any) -> Parameters:
    return check_parameters(p, "p")


def _check_tip_masses(tip_mass: Any) -> numpy.ndarray:
    m = numpy.atleast_1d(check_real_array(tip_mass, "tip_mass", "kg"))
    if m.ndim != 1 or m.size == 0:
        raise ValueError(f"tip_mass must be a non-empty 1-D array of masses (kg), got shape "
                         f"{m.shape}")
    if not numpy.all(numpy.isfinite(m)) or numpy.any(m < 0):
        bad = m[~numpy.isfinite(m) | (m < 0)][0]
        raise ValueError(f"tip_mass must be finite and >= 0 kg, got {bad!r}")
    return m


def _check_interval(name: str, value: Any) -> tuple[float, float]:
    v = check_real_array(value, name)
    if v.shape != (2,):
        raise ValueError(f"{name} must be an interval (lo, hi), got {short_repr(value)}")
    lo, hi = float(v[0]), float(v[1])
    if not (numpy.isfinite(lo) and numpy.isfinite(hi)):
        raise ValueError(f"{name} = ({lo!r}, {hi!r}) must have finite ends")
    if lo > hi:
        raise ValueError(f"{name} = ({lo!r}, {hi!r}) is inverted: expected lo <= hi")
    if lo < 0:
        raise ValueError(f"{name} = ({lo!r}, {hi!r}) must be >= 0")
    return lo, hi


# --------------------------------------------------------------------------------------------
# the family
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Actuator:
    """One voltage-to-tip-displacement plant (result of :func:`actuator`).

    Parameters
    ----------
    family : PlantFamily
        the one-member family that does the work.
    admittance : str or control.TransferFunction
        ``"exact"`` or the rational ``Y(s)`` it was built with.
    """

    family: PlantFamily
    admittance: Any

    @property
    def output_unit(self) -> str:
        """``"m/V"`` or ``"mm/V"``."""
        return self.family.output_unit

    @property
    def beam(self) -> fem.BeamModel:
        """The modal beam model (batch of one)."""
        return self.family.beam

    def response(self, omega: ArrayLike) -> numpy.ndarray:
        """``P(j omega)`` in :attr:`output_unit`, shape ``(n_omega,)``, all beam modes kept.

        Parameters
        ----------
        omega : array_like, shape (n_omega,)
            rad/s, finite, >= 0.
        """
        return self.family.response(omega)[0]

    def frequency_response(self, omega: ArrayLike) -> control.FrequencyResponseData:
        """The frequency response as a python-control object (works for the exact admittance too).

        Parameters
        ----------
        omega : array_like, shape (n_omega,)
            angular frequencies, rad/s, finite and > 0 (python-control plots on log axes).

        Returns
        -------
        control.FrequencyResponseData
            SISO, input ``"voltage"`` (V), output ``"tip"`` (:attr:`output_unit`); e.g.
            ``control.bode_plot(act.frequency_response(omega))``.
        """
        return self.family.frequency_response(omega)[0]

    def to_ss(self) -> control.StateSpace:
        """Modal-form ``control.StateSpace`` of the series connection (rational admittance).

        Returns
        -------
        control.StateSpace
            volts to :attr:`output_unit`, states as :meth:`PlantFamily.to_statespace_arrays`.

        Raises
        ------
        TypeError
            For ``admittance="exact"``.

        Examples
        --------
        >>> from trilayer.runtime.model import admittance, params
        >>> p = params.paper()
        >>> sys = actuator(p, admittance=admittance.series(p, 3)).to_ss()
        >>> sys.nstates  # 4 admittance poles + 2 x 12 beam modes
        28
        """
        return self.family.member(0)

    def to_statespace(self) -> control.StateSpace:
        """Alias of :meth:`to_ss`, kept for existing callers.

        Returns
        -------
        control.StateSpace
        """
        return self.to_ss()

    def to_tf(self) -> control.TransferFunction:
        """The plant as a ``control.TransferFunction`` (rational admittance), for interchange only.

        Converted from :meth:`to_ss`. The coefficients span many decades (a stiff plant): evaluate
        the plant with :meth:`response` or :meth:`to_ss`, not with this object.

        Returns
        -------
        control.TransferFunction
            volts to :attr:`output_unit`.

        Raises
        ------
        TypeError
            For ``admittance="exact"``.
        """
        return control.ss2tf(self.to_ss())


# --------------------------------------------------------------------------------------------
# builders
# --------------------------------------------------------------------------------------------

def _tf_coefficients(Y: control.TransferFunction) -> tuple[numpy.ndarray, numpy.ndarray]:
    if Y.ninputs != 1 or Y.noutputs != 1:
        raise ValueError(f"the admittance must be SISO, got {Y.noutputs}x{Y.ninputs}")
    if not Y.isctime():
        raise ValueError("the admittance must be a continuous-time transfer function")
    num = numpy.atleast_1d(numpy.asarray(Y.num[0][0], dtype=float))
    den = numpy.atleast_1d(numpy.asarray(Y.den[0][0], dtype=float))
    if num.size > den.size:
        raise ValueError(f"Y(s) must be proper, got numerator degree {num.size - 1} > "
                         f"denominator degree {den.size - 1}")
    num = numpy.concatenate([numpy.zeros(den.size - num.size), num])
    return num[None, :], den[None, :]


def _beam(p: Parameters, tip_mass: numpy.ndarray, n_elements: int,
          n_modes: int | None) -> fem.BeamModel:
    """Beam models for the tip masses, one eigen-solution per *distinct* mass."""
    distinct, inverse = numpy.unique(tip_mass, return_inverse=True)
    b = fem.from_parameters(p, n_elements=n_elements, tip_mass=distinct, n_modes=n_modes)
    return take_beam(b, inverse.reshape(-1))


def actuator(p: Parameters, tip_mass: float = 0.0, admittance: Any = "exact",
             n_elements: int = 6, units: str = "m", n_modes: int | None = None) -> Actuator:
    """Voltage to tip displacement of the actuator (Eq. 16 x Eq. 39).

    Parameters
    ----------
    p : Parameters
    tip_mass : float, optional
        point mass at the tip, kg, >= 0.
    admittance : "exact" or control.TransferFunction, optional
        ``"exact"`` for Eq. (8) with ``p``'s electrochemical parameters, or a rational
        ``Y(s) = I(s)/V(s)`` in A/V (proper, with a zero at ``s = 0``), e.g.
        ``admittance.series(p, 3)`` or a member of Eq. (11).
    n_elements : int, optional
        FEM elements (6, the paper's converged mesh).
    units : {"m", "mm"}, optional
        output unit (the paper's control problem uses mm).
    n_modes : int, optional
        beam modes kept (default all ``2 n_elements``).

    Returns
    -------
    Actuator

    Examples
    --------
    >>> import numpy
    >>> from trilayer.runtime.model import admittance, params
    >>> p = params.paper()
    >>> act = actuator(p, tip_mass=10e-6, units="mm")
    >>> act.response(numpy.array([1.0, 10.0])).shape, act.output_unit
    ((2,), 'mm/V')
    >>> actuator(p, admittance=admittance.series(p, 3)).to_ss().nstates
    28
    """
    p = _check_p(p)
    m = _check_tip_masses(tip_mass)
    if m.size != 1:
        raise ValueError(f"actuator takes one tip mass, got {m.size}; use family() for several")
    beam = _beam(p, m, n_elements, n_modes)
    if isinstance(admittance, str):
        if admittance != "exact":
            raise ValueError(f"admittance must be 'exact' or a control.TransferFunction, "
                             f"got {admittance!r}")
        return Actuator(PlantFamily(p, beam, None, None, check_units(units)), "exact")
    if not isinstance(admittance, control.TransferFunction):
        raise TypeError(f"admittance must be 'exact' or a control.TransferFunction, got "
                        f"{type(admittance).__name__}")
    num, den = _tf_coefficients(admittance)
    return Actuator(PlantFamily(p, beam, num, den, check_units(units)), admittance)


def family(p: Parameters, admittance: Any, tip_mass: Any = 0.0, n_elements: int = 6, *,
           sampling: str = "vertices", n_samples: int | None = None, seed: int = 0,
           units: str = "m", n_modes: int | None = None) -> PlantFamily:
    """An uncertain family of voltage-to-tip-displacement plants.

    Two ways to give the members:

    * **box** - ``admittance`` an :class:`~trilayer.runtime.qft.interval.IntervalTF` (e.g.
      :func:`trilayer.runtime.paper.tables.eq11`) and ``tip_mass`` an interval ``(lo, hi)`` (or
      one number): ``sampling="vertices"`` takes every vertex of the box (admittance vertices
      x the two tip-mass ends), ``sampling="random"`` draws ``n_samples`` members uniformly
      from it (seeded, reproducible);
    * **members** - ``admittance`` a pair ``(num, den)`` of coefficient arrays (descending
      powers) of shapes ``(n_plants, n_num)``, ``(n_plants, n_den)``, or one
      ``control.TransferFunction`` or ``"exact"`` shared by all, and ``tip_mass`` an array
      ``(n_plants,)`` (or one number shared by all).

    Parameters
    ----------
    p : Parameters
    admittance : IntervalTF, (num, den), control.TransferFunction or "exact"
        the admittance ``Y(s) = I(s)/V(s)`` in A/V.
    tip_mass : float, (lo, hi) or array_like, optional
        kg, >= 0.
    n_elements : int, optional
        FEM elements (default 6).
    sampling : {"vertices", "random"}, optional
        how to draw members from a box.
    n_samples : int, optional
        number of random members (``sampling="random"``).
    seed : int, optional
        seed of the random members.
    units : {"m", "mm"}, optional
        output unit.
    n_modes : int, optional
        beam modes kept (default all).

    Returns
    -------
    PlantFamily

    Raises
    ------
    ValueError
        For inverted, non-finite or negative intervals, empty member arrays, mismatched
        member counts or an unknown ``sampling``.

    Examples
    --------
    >>> import numpy
    >>> from trilayer.runtime.model import params
    >>> from trilayer.runtime.paper import tables
    >>> p = params.paper()
    >>> box = family(p, tables.eq11(), tip_mass=(0.0, 30e-6))  # 64 vertices x 2 tip masses
    >>> box.n_plants, box.response(numpy.logspace(0, 3, 5)).shape
    (128, (128, 5))
    >>> family(p, "exact", tip_mass=[0.0, 10e-6, 20e-6]).n_plants
    3
    """
    from trilayer.runtime.qft.interval import IntervalTF

    p = _check_p(p)
    units = check_units(units)
    if isinstance(admittance, IntervalTF):
        if numpy.ndim(tip_mass) == 0:
            lo = hi = float(_check_tip_masses(tip_mass)[0])
        else:
            lo, hi = _check_interval("tip_mass", tip_mass)
        if sampling == "vertices":
            num_v, den_v = admittance.vertices()
            ends = numpy.unique([lo, hi])
            num = numpy.repeat(num_v, ends.size, axis=0)
            den = numpy.repeat(den_v, ends.size, axis=0)
            masses = numpy.tile(ends, num_v.shape[0])
        elif sampling == "random":
            if isinstance(n_samples, bool) or not isinstance(n_samples, (int, numpy.integer)) \
                    or n_samples < 1:
                raise ValueError(f"n_samples must be an integer >= 1 for sampling='random', "
                                 f"got {n_samples!r}")
            rng = numpy.random.default_rng(seed)
            num, den = admittance.sample(int(n_samples), seed=int(rng.integers(2**63)))
            masses = rng.uniform(lo, hi, int(n_samples))
        else:
            raise ValueError(f"sampling must be 'vertices' or 'random', got {sampling!r}")
        return PlantFamily(p, _beam(p, masses, n_elements, n_modes), num, den, units)

    masses = _check_tip_masses(tip_mass)
    if isinstance(admittance, str):
        if admittance != "exact":
            raise ValueError(f"admittance must be an IntervalTF, (num, den), a "
                             f"control.TransferFunction or 'exact', got {admittance!r}")
        return PlantFamily(p, _beam(p, masses, n_elements, n_modes), None, None, units)
    if isinstance(admittance, control.TransferFunction):
        num, den = _tf_coefficients(admittance)
    else:
        try:
            num, den = admittance
        except (TypeError, ValueError):
            raise TypeError("admittance must be an IntervalTF, a pair (num, den) of "
                            "coefficient arrays, a control.TransferFunction or 'exact'; got "
                            f"{type(admittance).__name__}") from None
        num, den = numpy.atleast_2d(num), numpy.atleast_2d(den)
        if num.shape[0] != den.shape[0]:
            raise ValueError(f"admittance (num, den) must have one row per member each, got "
                             f"num {num.shape} and den {den.shape}")
        if num.shape[0] == 0 or den.shape[0] == 0:
            raise ValueError(f"admittance member arrays are empty: num {num.shape}, "
                             f"den {den.shape}; expected (n_plants, n) with n_plants >= 1")
    n = max(num.shape[0], masses.size)
    for name, count in (("admittance members", num.shape[0]), ("tip masses", masses.size)):
        if count not in (1, n):
            raise ValueError(f"{count} {name} do not match {n} members (give 1 or {n})")
    num = numpy.broadcast_to(num, (n, num.shape[1]))
    den = numpy.broadcast_to(den, (n, den.shape[1]))
    masses = numpy.broadcast_to(masses, (n,))
    return PlantFamily(p, _beam(p, masses, n_elements, n_modes), numpy.array(num),
                       numpy.array(den), units)
