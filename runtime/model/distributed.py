"""The distributed-parameter plant family: exact admittance x moment gain x exact beam.

Every member is infinite-dimensional in both parts and known by its frequency response only::

    P(j omega) = k * g * Y(j omega) / (j omega) * y_tip(j omega) / T_a(j omega)

with ``Y`` the tanh admittance of Eq. (8) (:mod:`trilayer.runtime.model.admittance`), ``g =
E_ppy alpha (h_ppy + h_pvdf) / L`` (:func:`trilayer.generated.coupling.moment_gain`), and
``y_tip / T_a`` the exact Euler-Bernoulli cantilever with tip mass and structural damping
(:mod:`trilayer.runtime.model.beam_exact`); ``k`` converts metres to the output unit.

The family is a *box of physical parameters* (:class:`ParameterBox`): relative half-widths
around a :class:`~trilayer.runtime.model.params.Parameters` for the diffusion coefficient
``D``, the PPy thickness ``h`` (the diffusion depth ``h`` and the layer thickness ``h_ppy``
together: one layer), ``delta``, ``R``, ``C``, both Young's moduli and the density (the paper
gives no layer densities: ``rho_a`` is identified from 14.2 Hz, so the box scales it, i.e. both
layer densities by the same factor), and an interval of tip masses. :func:`sample` draws its
vertices (times chosen tip masses) or uniform random members; :class:`DistributedFamily`
evaluates every member vectorised (members first, frequency last: ``(n_members, n_omega)``).

:func:`fem_error` compares the FEM beam (any number of elements; its modal data with the same
structural damping, so that only the discretisation differs) with the exact one.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping
from typing import Any

import numpy
from numpy.typing import ArrayLike

from trilayer.generated.beam_element import flexural_rigidity
from trilayer.generated.coupling import moment_gain
from trilayer.runtime.model import admittance as _admittance
from trilayer.runtime.model import beam_exact, fem
from trilayer.runtime.model.params import Parameters
from trilayer.runtime.model.validation import check_nonnegative, check_parameters

__all__ = ["BOX_NAMES", "UNITS", "ParameterBox", "DistributedFamily", "sample", "family_of",
           "charge_per_volt", "fem_error", "modal_table"]

#: Output units and their factor from metres.
UNITS: dict[str, float] = {"m": 1.0, "mm": 1e3}
#: Names of the relative half-widths of a :class:`ParameterBox`, in order.
BOX_NAMES = ("D", "h", "delta", "R", "C", "E_ppy", "E_pvdf", "density")
#: Fields of a member, in order (``h`` is also ``h_ppy``).
_FIELDS = ("D", "h", "delta", "R", "C", "E_ppy", "E_pvdf", "h_pvdf", "width", "length", "alpha",
           "rho_a", "damping_ratio", "tip_mass")


@dataclasses.dataclass(frozen=True)
class ParameterBox:
    """A box of physical parameters around ``base``.

    Parameters
    ----------
    base : Parameters
        the centre.
    half_widths : Mapping[str, float]
        relative half-width in ``[0, 1)`` of every name in :data:`BOX_NAMES` (missing: 0).
    tip_mass : (float, float)
        tip-mass interval, kg, ``0 <= lo <= hi``.
    """

    base: Parameters
    half_widths: Mapping[str, float]
    tip_mass: tuple[float, float] = (0.0, 30e-6)

    def __post_init__(self) -> None:
        check_parameters(self.base, "base")
        if not isinstance(self.half_widths, Mapping):
            raise TypeError(f"half_widths must be a mapping name -> relative half-width, got "
                            f"{type(self.half_widths).__name__}")
        widths = {}
        for name, value in self.half_widths.items():
            if name not in BOX_NAMES:
                raise ValueError(f"half_widths: unknown name {name!r}; expected some of {BOX_NAMES}")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value < 1:
                raise ValueError(f"half_widths[{name!r}] must be a number in [0, 1), got {value!r}")
            widths[name] = float(value)
        object.__setattr__(self, "half_widths", {n: widths.get(n, 0.0) for n in BOX_NAMES})
        try:
            lo, hi = (float(x) for x in self.tip_mass)
        except (TypeError, ValueError):
            raise ValueError(f"tip_mass must be (lo, hi) in kg, got {self.tip_mass!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
            raise ValueError(f"tip_mass must satisfy 0 <= lo <= hi (kg), got {self.tip_mass!r}")
        object.__setattr__(self, "tip_mass", (lo, hi))

    def as_json(self) -> dict[str, Any]:
        """The box as plain JSON: relative half-widths, the centre values, the tip-mass interval."""
        b = self.base
        centre = {"D": b.D, "h": b.h, "delta": b.delta, "R": b.R, "C": b.C, "E_ppy": b.E_ppy,
                  "E_pvdf": b.E_pvdf, "density": b.rho_a}
        return {"relative_half_widths": dict(self.half_widths),
                "centre": {k: float(v) for k, v in centre.items()},
                "centre_units": {"D": "m^2/s", "h": "m", "delta": "m", "R": "ohm", "C": "F",
                                 "E_ppy": "Pa", "E_pvdf": "Pa", "density": "kg/m (rho_a)"},
                "tip_mass_kg": list(self.tip_mass)}


@dataclasses.dataclass(frozen=True)
class DistributedFamily:
    """Members of the distributed-parameter plant, one physical parameter set each.

    Parameters
    ----------
    values : Mapping[str, numpy.ndarray]
        every field of a member (``D, h, delta, R, C, E_ppy, E_pvdf, h_pvdf, width, length,
        alpha, rho_a, damping_ratio, tip_mass``), arrays of shape ``(n_members,)``, SI units;
        ``h`` is both the diffusion depth and the PPy layer thickness.
    units : str
        ``"m"`` or ``"mm"`` (the control problem's): the plant maps volts to this unit.
    """

    values: Mapping[str, numpy.ndarray]
    units: str = "mm"

    def __post_init__(self) -> None:
        if self.units not in UNITS:
            raise ValueError(f"units must be one of {tuple(UNITS)}, got {self.units!r}")
        missing = [f for f in _FIELDS if f not in self.values]
        if missing:
            raise ValueError(f"values: missing fields {missing}")
        arrays = {f: numpy.atleast_1d(numpy.asarray(self.values[f], dtype=float)) for f in _FIELDS}
        n = max(a.size for a in arrays.values())
        for f, a in arrays.items():
            if a.ndim != 1 or a.size not in (1, n):
                raise ValueError(f"values[{f!r}] must have shape (1,) or ({n},), got {a.shape}")
            if not numpy.all(numpy.isfinite(a)) or numpy.any(a < 0) or (f != "tip_mass" and numpy.any(a <= 0)):
                raise ValueError(f"values[{f!r}] must be finite and positive, got {a}")
            arrays[f] = numpy.broadcast_to(a, (n,)).copy()
            arrays[f].setflags(write=False)
        object.__setattr__(self, "values", arrays)

    @property
    def n_members(self) -> int:
        """Number of members."""
        return self.values["D"].size

    @property
    def output_unit(self) -> str:
        """Unit of the response: ``"mm/V"`` or ``"m/V"``."""
        return f"{self.units}/V"

    def __getattr__(self, name: str) -> numpy.ndarray:
        values = self.__dict__.get("values", {})
        if name in values:
            return values[name]
        raise AttributeError(name)

    @property
    def EI(self) -> numpy.ndarray:
        """Flexural rigidity of every member, N m^2."""
        v = self.values
        return flexural_rigidity(v["E_ppy"], v["E_pvdf"], v["h"], v["h_pvdf"], v["width"])

    @property
    def moment_gain(self) -> numpy.ndarray:
        """``g`` of every member, N m per coulomb."""
        v = self.values
        return moment_gain(v["E_ppy"], v["alpha"], v["h"], v["h_pvdf"], v["length"])

    def subset(self, index: ArrayLike) -> DistributedFamily:
        """The members ``index``.

        Parameters
        ----------
        index : array_like
            integer indices or a boolean mask of the members.

        Returns
        -------
        DistributedFamily
        """
        return DistributedFamily({f: a[numpy.asarray(index)] for f, a in self.values.items()}, self.units)

    def charge(self, omega: ArrayLike) -> numpy.ndarray:
        """``Q / V = Y(j omega) / (j omega)`` of every member, C/V, ``(n_members, n_omega)``.

        Parameters
        ----------
        omega : array_like, shape (n_omega,)
            rad/s, finite and >= 0.
        """
        return charge_per_volt(self.values, omega)

    def beam(self, omega: ArrayLike) -> numpy.ndarray:
        """Exact ``y_tip / T_a`` of every member, m/(N m), ``(n_members, n_omega)``.

        Parameters
        ----------
        omega : array_like, shape (n_omega,)
            rad/s, finite and >= 0.
        """
        v = self.values
        return beam_exact.tip_response(omega, self.EI, v["rho_a"], v["length"], v["tip_mass"],
                                       damping_ratio=v["damping_ratio"])[0]

    def response(self, omega: ArrayLike) -> numpy.ndarray:
        """Frequency response ``P(j omega)`` of every member in :attr:`output_unit`.

        Parameters
        ----------
        omega : array_like
            rad/s, finite and >= 0: ``(n_omega,)`` shared by all members, or ``(n_members, k)``
            member-specific frequencies (as ``qft.check_frequency_specs`` refines them).

        Returns
        -------
        numpy.ndarray of complex, shape (n_members, n_omega)
        """
        w = check_nonnegative(omega, "omega")
        if w.ndim == 2:
            if w.shape[0] != self.n_members:
                raise ValueError(f"omega of shape {w.shape}: expected (n_omega,) or ({self.n_members}, k)")
            flat = DistributedFamily({f: numpy.repeat(a, w.shape[1]) for f, a in self.values.items()},
                                     self.units)
            return flat._diagonal(w.ravel()).reshape(w.shape)
        if w.ndim != 1:
            raise ValueError(f"omega must be 1-D (or (n_members, k)), got shape {w.shape}")
        return UNITS[self.units] * self.moment_gain[:, None] * self.charge(w) * self.beam(w)

    def _diagonal(self, w: numpy.ndarray) -> numpy.ndarray:
        """Member ``i`` at ``w[i]`` (one frequency per member)."""
        v = self.values
        Q = _charge(v, w[:, None])[:, 0]
        zeta = v["damping_ratio"] * (w > 0)
        EI = self.EI
        EI_star = EI * (1 + 2j * zeta)
        q = w * w * ((v["rho_a"] / EI) * v["length"] ** 4) / (1 + 2j * zeta)
        W, _ = beam_exact._dimensionless_tip(q, v["tip_mass"] / (v["rho_a"] * v["length"]),
                                             numpy.zeros_like(w))
        return UNITS[self.units] * self.moment_gain * Q * W * v["length"] ** 2 / EI_star


def _charge(v: Mapping[str, numpy.ndarray], w: numpy.ndarray) -> numpy.ndarray:
    """``Y / s`` for members (rows of ``v``) at ``w`` (broadcasting against ``(n, 1)``)."""
    s = 1j * w
    D, h, delta, R, C = (v[k][:, None] for k in ("D", "h", "delta", "R", "C"))
    z = (h / numpy.sqrt(D)) * numpy.sqrt(s)
    z, _ = numpy.broadcast_arrays(z, D)
    T = 1 + (h / delta) * _admittance._tanhc(numpy.ascontiguousarray(z, dtype=complex))
    CT = C * T
    return 0.5 * CT / (1 + R * s * CT)   # Y/s = 1/2 C T / (1 + R C s T), finite at s = 0


def charge_per_volt(values: Mapping[str, ArrayLike], omega: ArrayLike) -> numpy.ndarray:
    """``Q / V = Y(j omega) / (j omega)`` of the exact admittance (Eq. 8), vectorised over members.

    Parameters
    ----------
    values : Mapping[str, array_like]
        ``D, h, delta, R, C`` of every member, shape ``(n_members,)``, SI units.
    omega : array_like, shape (n_omega,)
        rad/s, finite and >= 0.

    Returns
    -------
    numpy.ndarray of complex, shape (n_members, n_omega)
        C/V; ``C (1 + h / delta) / 2`` at ``omega = 0``.
    """
    w = check_nonnegative(omega, "omega")
    if w.ndim != 1:
        raise ValueError(f"omega must be 1-D, got shape {w.shape}")
    v = {k: numpy.atleast_1d(numpy.asarray(values[k], dtype=float)) for k in ("D", "h", "delta", "R", "C")}
    return _charge(v, w[None, :])


def _member_values(base: Parameters, factors: Mapping[str, numpy.ndarray], tip_mass: numpy.ndarray
                   ) -> dict[str, numpy.ndarray]:
    n = tip_mass.size
    f = {k: numpy.broadcast_to(factors.get(k, 1.0), (n,)) for k in BOX_NAMES}
    return {"D": base.D * f["D"], "h": base.h * f["h"], "delta": base.delta * f["delta"],
            "R": base.R * f["R"], "C": base.C * f["C"], "E_ppy": base.E_ppy * f["E_ppy"],
            "E_pvdf": base.E_pvdf * f["E_pvdf"], "h_pvdf": numpy.full(n, base.h_pvdf),
            "width": numpy.full(n, base.width), "length": numpy.full(n, base.length),
            "alpha": numpy.full(n, base.alpha), "rho_a": base.rho_a * f["density"],
            "damping_ratio": numpy.full(n, base.damping_ratio), "tip_mass": tip_mass}


def sample(box: ParameterBox, *, sampling: str = "random", n_samples: int = 500, seed: int = 0,
           tip_masses: ArrayLike | None = None, units: str = "mm") -> DistributedFamily:
    """Members of a :class:`ParameterBox`.

    Parameters
    ----------
    box : ParameterBox
    sampling : {"random", "vertices", "centre"}
        ``"random"``: ``n_samples`` members uniform in the box (every factor and the tip mass);
        ``"vertices"``: every vertex of the non-degenerate factors times ``tip_masses``;
        ``"centre"``: the centre at ``tip_masses``.
    n_samples : int
        number of random members.
    seed : int
        seed of the random members.
    tip_masses : array_like, optional
        kg, for ``"vertices"`` and ``"centre"`` (default: both ends of the interval).
    units : {"mm", "m"}
        output unit.

    Returns
    -------
    DistributedFamily
    """
    if not isinstance(box, ParameterBox):
        raise TypeError(f"box must be a ParameterBox, got {type(box).__name__}")
    lo, hi = box.tip_mass
    masses = numpy.unique([lo, hi]) if tip_masses is None else check_nonnegative(tip_masses, "tip_masses", unit="kg").ravel()
    widths = box.half_widths
    if sampling == "random":
        if isinstance(n_samples, bool) or not isinstance(n_samples, (int, numpy.integer)) or n_samples < 1:
            raise ValueError(f"n_samples must be an integer >= 1, got {n_samples!r}")
        rng = numpy.random.default_rng(seed)
        factors = {k: 1.0 + widths[k] * rng.uniform(-1.0, 1.0, n_samples) for k in BOX_NAMES}
        return DistributedFamily(_member_values(box.base, factors, rng.uniform(lo, hi, n_samples)), units)
    if sampling == "vertices":
        names = [k for k in BOX_NAMES if widths[k] > 0]
        corners = numpy.array(list(itertools.product((-1.0, 1.0), repeat=len(names))))
        corners = numpy.repeat(corners, masses.size, axis=0)
        factors = {k: 1.0 + widths[k] * corners[:, i] for i, k in enumerate(names)}
        return DistributedFamily(_member_values(box.base, factors, numpy.tile(masses, len(corners) // masses.size)), units)
    if sampling == "centre":
        return DistributedFamily(_member_values(box.base, {}, masses), units)
    raise ValueError(f"sampling must be 'random', 'vertices' or 'centre', got {sampling!r}")


def family_of(p: Parameters, tip_mass: ArrayLike = 0.0, units: str = "mm") -> DistributedFamily:
    """The distributed-parameter plant of one parameter set at one or several tip masses.

    Parameters
    ----------
    p : Parameters
    tip_mass : array_like
        kg, >= 0.
    units : {"mm", "m"}

    Returns
    -------
    DistributedFamily
    """
    p = check_parameters(p)
    masses = check_nonnegative(tip_mass, "tip_mass", unit="kg").ravel()
    return DistributedFamily(_member_values(p, {}, masses), units)


def fem_error(p: Parameters, omega: ArrayLike, element_counts: ArrayLike = (1, 2, 3, 4, 6, 8, 12, 16),
              tip_mass: ArrayLike = (0.0, 30e-6)) -> numpy.ndarray:
    """Relative error of the FEM beam against the exact one, per element count and frequency.

    Both with the same structural damping ``omega_n^2 (1 + 2 i zeta)`` (the FEM's modal data,
    :class:`~trilayer.runtime.model.fem.BeamModel`, summed with it), so that the error is the
    discretisation alone; the plant error is the same, since admittance and gain are common.

    Parameters
    ----------
    p : Parameters
    omega : array_like, shape (n_omega,)
        rad/s, > 0.
    element_counts : array_like of int
        FEM meshes.
    tip_mass : array_like, shape (n_masses,)
        kg.

    Returns
    -------
    numpy.ndarray, shape (n_counts, n_masses, n_omega)
        ``|H_fem / H_exact - 1|``.
    """
    p = check_parameters(p)
    w = check_nonnegative(omega, "omega", positive=True)
    masses = check_nonnegative(tip_mass, "tip_mass", unit="kg").ravel()
    exact, _ = beam_exact.tip_response(w, p.EI, p.rho_a, p.length, masses, damping_ratio=p.damping_ratio)
    out = []
    for n in element_counts:   # a handful of meshes; each vectorised over masses and frequencies
        b = fem.cantilever(p.EI, p.rho_a, p.length, int(n), tip_mass=masses, damping_ratio=0.0)
        wn2 = (b.omega**2)[..., None]                                   # (modes, masses, 1)
        H = numpy.sum(b.residues[..., None] / (wn2 * (1 + 2j * p.damping_ratio) - w * w), axis=0)
        out.append(numpy.abs(H / exact - 1))
    return numpy.array(out)


def modal_table(p: Parameters, n_modes: int = 3, tip_masses: ArrayLike = (0.0, 10e-6, 30e-6, 40e-6)
                ) -> dict[str, numpy.ndarray]:
    """Exact natural frequencies (Hz) of ``p``'s beam, bare and at tip masses.

    Parameters
    ----------
    p : Parameters
    n_modes : int
    tip_masses : array_like
        kg.

    Returns
    -------
    dict
        ``{"tip_mass": (n_masses,), "frequency_hz": (n_modes, n_masses)}``.
    """
    p = check_parameters(p)
    masses = check_nonnegative(tip_masses, "tip_masses", unit="kg").ravel()
    return {"tip_mass": masses,
            "frequency_hz": beam_exact.natural_frequencies(p.EI, p.rho_a, p.length, masses, n_modes=n_modes)}
