"""The paper's control problem (section 4): plant family, dense sampling, specifications, references.

Part of :mod:`trilayer.runtime.paper.actuator_control`, which documents the whole problem.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from trilayer.runtime.model import fem
from trilayer.runtime.model import params as _params
from trilayer.runtime.model import plant as _plant
from trilayer.runtime import qft
from trilayer.runtime.paper.tables import (DISTURBANCE_BAND, TIP_MASS_RANGE, eq11)

__all__ = ['sine_reference', 'square_reference', 'ControlProblem', 'problem', 'SPEC_NAMES',
           'stack_families', 'STEP_TIME', 'SIGNAL_TIME', 'DISTURBANCE_TIME']

#: The required specifications, in report order: name -> what ``achieved`` measures.
SPEC_NAMES: Mapping[str, str] = {
    "closed_loop_stability": "max Re(closed-loop pole), 1/s",
    "robust_stability": "max |L/(1+L)| over all frequencies",
    "output_disturbance": "max |1/(1+L)| over the disturbance band",
    "input_disturbance": "max |P/(1+L)| over the disturbance band, mm/V",
    "step_overshoot": "max overshoot of the unit step response (fraction)",
    "step_settling_time": "max 2 % settling time of the unit step response, s",
    "steady_state_error": "max |r - y(inf)| / |r| for a step",
}

def _times(t: Any) -> np.ndarray:
    try:
        t = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"t must be times in s (real numbers), got {t!r}") from None
    if not np.all(np.isfinite(t)):
        raise ValueError(f"t must be finite times in s, got {t!r}")
    return t


def _finite_number(name: str, value: Any, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    if not math.isfinite(value) or (positive and value <= 0):
        raise ValueError(f"{name} must be finite{' and > 0' if positive else ''}, got {value!r}")
    return float(value)


def sine_reference(t: Any) -> np.ndarray:
    """The paper's test reference ``R = sin(0.5 pi t) + sin(2 pi t)``, mm.

    Parameters
    ----------
    t : array_like
        times, s, finite and >= 0.

    Returns
    -------
    numpy.ndarray
        the reference at ``t``, mm.
    """
    t = _times(t)
    return np.sin(0.5 * np.pi * t) + np.sin(2.0 * np.pi * t)


def square_reference(t: Any, amplitude: float = 1.0, period: float = 2.0) -> np.ndarray:
    """Square wave ``amplitude * sign(sin(2 pi t / period))`` (+amplitude at ``t = 0``), mm.

    The paper gives no amplitude or period for its square wave (Figs. 26-29); 1 mm and 2 s
    (four times the 0.4 s settling time per half period) are this module's choice.

    Parameters
    ----------
    t : array_like
        times, s, finite and >= 0.
    amplitude : float
        the wave's amplitude, mm.
    period : float
        the wave's period, s, > 0.

    Returns
    -------
    numpy.ndarray
        the reference at ``t``, mm.
    """
    t = _times(t)
    amplitude = _finite_number("amplitude", amplitude)
    period = _finite_number("period", period, positive=True)
    phase = np.mod(t, period) / period
    return np.where(phase < 0.5, amplitude, -amplitude)


# --------------------------------------------------------------------------------------------
# the problem
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class ControlProblem:
    """The robust-control problem of the paper's section 4 (build it with :func:`problem`).

    Parameters
    ----------
    params : Parameters
        physical parameters (beam, coupling; ``alpha``).
    family : PlantFamily
        the dense check sampling: every vertex of the Eq. (11) coefficient box at 0 and 30 mg,
        then ``n_random`` random members (coefficients and tip mass uniform in the box).
    n_vertices : int
        number of vertex members (the first ones of ``family``).
    design_family : PlantFamily
        the design (template) sampling: every Eq. (11) vertex at ``n_design_masses`` tip masses
        whose fundamentals are geometrically spaced between the 0 mg and the 30 mg fundamental.
    nominal : PlantFamily
        the nominal plant (interval midpoints, 0 mg), one member.
    tip_mass_range : (float, float)
        kg.
    disturbance_band : (float, float)
        rad/s, the band of the disturbance specifications.
    stability_limit, disturbance_limit : float
        1.1 and 0.1.
    step_spec : qft.StepSpec
        overshoot 0.05, settling 0.4 s in the 2 % band, steady-state error 0.02.
    tracking : qft.specs.TrackingSpec
        tolerance models ``B_U``, ``B_L`` made from ``step_spec``
        (:func:`trilayer.runtime.qft.specs.tolerance_models`), over ``tracking_band``: used to
        design the prefilter and shown in the frequency-response figure.
    output_unit : str
        ``"mm"``.
    seed, n_random : int
        of the random members.
    """

    params: _params.Parameters
    family: _plant.PlantFamily
    n_vertices: int
    design_family: _plant.PlantFamily
    nominal: _plant.PlantFamily
    tip_mass_range: tuple[float, float]
    disturbance_band: tuple[float, float]
    stability_limit: float
    disturbance_limit: float
    step_spec: qft.StepSpec
    tracking: qft.TrackingSpec
    output_unit: str
    seed: int
    n_random: int
    _cache: dict = dataclasses.field(default_factory=dict, init=False, repr=False, compare=False)

    def cached(self, key: str, build: Any) -> Any:
        """``build()`` once per problem under ``key``: design-independent work (the family with
        its current output, the uncontrolled responses) shared by every design evaluated on
        this problem in one run.

        Parameters
        ----------
        key : str
            name of the cached value.
        build : callable
            no arguments; computes it.

        Returns
        -------
        object
            the value of ``build()`` (computed on the first call only).
        """
        if not isinstance(key, str):
            raise TypeError(f"key must be a str, got {type(key).__name__}")
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    @property
    def alpha(self) -> float:
        """Strain-to-charge ratio of the parameter set, m^3/C."""
        return float(self.params.alpha)

    @property
    def frequency_specs(self) -> tuple[qft.ClosedLoopSpec, ...]:
        """Robust stability (all frequencies) and both disturbance specs (their band)."""
        band = self.disturbance_band
        return (qft.robust_stability(self.stability_limit, name="robust_stability"),
                qft.output_disturbance(self.disturbance_limit, band, name="output_disturbance"),
                qft.input_disturbance(self.disturbance_limit, band, name="input_disturbance"))


def _masses_by_fundamental(p: _params.Parameters, lo: float, hi: float, n: int) -> np.ndarray:
    """``n`` tip masses in ``[lo, hi]`` whose fundamentals are geometrically spaced."""
    if n == 1 or hi == lo:
        return np.unique([lo, hi])[:n]
    grid = np.linspace(lo, hi, 401)
    f1 = fem.from_parameters(p, n_elements=6, tip_mass=grid).omega[0]  # decreasing in mass
    target = np.geomspace(f1[0], f1[-1], n)
    masses = np.interp(target, f1[::-1], grid[::-1])
    masses[0], masses[-1] = lo, hi
    return masses


def stack_families(families: Sequence[_plant.PlantFamily], p: _params.Parameters,
                   units: str) -> _plant.PlantFamily:
    """One plant family holding the members of ``families`` in order.

    Parameters
    ----------
    families : sequence of PlantFamily
        families of the same parameter set.
    p : Parameters
        the parameter set.
    units : str
        output unit of the result.

    Returns
    -------
    PlantFamily
    """
    num = np.vstack([f.num for f in families])
    den = np.vstack([f.den for f in families])
    tm = np.concatenate([f.tip_mass for f in families])
    return _plant.family(p, (num, den), tm, units=units)


def problem(p: _params.Parameters | None = None, *, n_random: int = 500, seed: int = 0,
            tip_mass_range: tuple[float, float] = TIP_MASS_RANGE,
            disturbance_band: tuple[float, float] = DISTURBANCE_BAND,
            n_design_masses: int = 32, tracking_band: tuple[float, float] = (1e-2, 60.0)
            ) -> ControlProblem:
    """The paper's control problem: plant family, dense check sampling and specifications.

    Parameters
    ----------
    p : Parameters, optional
        default :func:`trilayer.runtime.model.params.paper` (``alpha = 1e-10 m^3/C``).
    n_random : int
        random interior members of the dense check sampling (issue 6: at least 500).
    seed : int
        seed of the random members (reproducible).
    tip_mass_range : (float, float)
        kg, default ``(0, 30e-6)``.
    disturbance_band : (float, float)
        rad/s, ``0 < lo < hi``; must cover ``2 pi`` (the fastest component of the sine reference).
    n_design_masses : int
        tip masses of the design (template) sampling, >= 2.
    tracking_band : (float, float)
        rad/s, band of the ``B_L <= |F T| <= B_U`` prefilter specification.

    Returns
    -------
    ControlProblem
    """
    p = _params.paper() if p is None else p
    if not isinstance(p, _params.Parameters):
        raise TypeError(f"p must be a trilayer.runtime.model.params.Parameters, got {type(p).__name__}")
    n_random = qft.check_count("n_random", n_random, 0)
    seed = qft.check_count("seed", seed, 0)
    n_design_masses = qft.check_count("n_design_masses", n_design_masses, 2)
    try:
        lo, hi = (float(x) for x in tip_mass_range)
    except (TypeError, ValueError):
        raise ValueError(f"tip_mass_range must be (lo, hi) in kg, got {tip_mass_range!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi):
        raise ValueError(f"tip_mass_range must satisfy 0 <= lo <= hi (kg), got {tip_mass_range!r}")
    try:
        dlo, dhi = (float(x) for x in disturbance_band)
    except (TypeError, ValueError):
        raise ValueError(f"disturbance_band must be (lo, hi) in rad/s, got {disturbance_band!r}") \
            from None
    if not (0.0 < dlo < dhi < math.inf):
        raise ValueError(f"disturbance_band must satisfy 0 < lo < hi < inf (rad/s), got "
                         f"{disturbance_band!r}")
    iv = eq11()
    units = "mm"
    vertices = _plant.family(p, iv, (lo, hi), sampling="vertices", units=units)
    parts = [vertices]
    if n_random:
        parts.append(_plant.family(p, iv, (lo, hi), sampling="random", n_samples=n_random,
                                   seed=seed, units=units))
    dense = stack_families(parts, p, units)
    num_v, den_v = iv.vertices()
    masses = _masses_by_fundamental(p, lo, hi, n_design_masses)
    design = _plant.family(p, (np.repeat(num_v, masses.size, axis=0),
                               np.repeat(den_v, masses.size, axis=0)),
                           np.tile(masses, num_v.shape[0]), units=units)
    nom_tf = iv.nominal()
    nominal = _plant.family(p, (np.atleast_2d(nom_tf.num[0][0]), np.atleast_2d(nom_tf.den[0][0])),
                            lo, units=units)
    step = qft.StepSpec(overshoot=0.05, settling_time=0.4, settling_band=0.02, steady_state_error=0.02)
    tracking = qft.TrackingSpec.from_step_spec(step, band=tuple(tracking_band), name="tracking")
    return ControlProblem(params=p, family=dense, n_vertices=vertices.n_plants,
                          design_family=design, nominal=nominal, tip_mass_range=(lo, hi),
                          disturbance_band=(dlo, dhi), stability_limit=1.1,
                          disturbance_limit=0.1, step_spec=step, tracking=tracking,
                          output_unit=units, seed=seed, n_random=n_random)


#: Time grids of the step, test-signal and disturbance simulations, s.
STEP_TIME = np.linspace(0.0, 1.2, 1201)        # settling times resolved to 1 ms
SIGNAL_TIME = np.linspace(0.0, 8.0, 2001)      # 4 ms: 250 samples per period of sin(2 pi t)
DISTURBANCE_TIME = np.linspace(0.0, 4.0, 2001)
