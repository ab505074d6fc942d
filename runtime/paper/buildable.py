"""A controller one could build, and the cost-of-feedback frontier, for the paper's actuator.

The automatic design meets all seven of the paper's specs, but only by crossing over above
several beam modes and phase-stabilising them: its noise amplification ``max |G/(1+L)|`` is
about 3e8 V/mm, so 1 um of sensor noise asks for hundreds of volts. This module puts the
hardware (:mod:`trilayer.runtime.model.hardware`) into the problem and asks what can be had.

**Why a low-order direct search, not the loop shaper.** With the unmodelled-dynamics margin
(:func:`trilayer.runtime.qft.unmodelled_dynamics`: ``|T| <= 1/|W|``, ``|W| = 1`` at 1e3
rad/s) the loop must be gain-stabilised above the first mode. The first mode (24.8..89
rad/s over the tip-mass range, damping 0.03: a peak 17 times the off-peak gain) then has to be
gain-stabilised too, because phase-stabilising it leaves ``|L| >> 1`` up to the second mode,
and no stable loop falls from there to ``|L Q| < 1/2`` at the second mode within the octave
between them. A gain-stabilised loop of this plant is a PI controller with a roll-off below
the first mode: :data:`STRUCTURE`, four parameters. The search evaluates every candidate of a
fixed grid (:func:`candidate_grid`) on the vertex members of the dense sampling at
:data:`SEARCH_OMEGA`, vectorised over candidates, members and frequencies, and checks the
closed-loop poles of the chosen ones. The direct search is deterministic, takes about 5
CPU-s for all 6000 candidates and judges every band edge on one candidate set, which makes the
frontier monotone; the package's ``iterate_loop_shaping`` (continuous parameters, about 5..15
CPU-s per demand) seeded with the buildable design agrees where it was tried: a design of
this structure with ``k`` 0.32, ``z`` 0.64, ``a`` 7.4 rad/s at a band edge of 0.03 rad/s, and
no feasible design at 0.1 rad/s (input disturbance 0.105 > 0.1, robust stability 1.16 > 1.1),
measured on 2026-12-16.

* :func:`buildable_design`: among the stable candidates that meet every hardware spec
  (robust stability with the unmodelled-dynamics margin, the noise budget), the one whose
  band of disturbance rejection at the paper's level reaches highest; then the package's prefilter
  (:func:`trilayer.runtime.paper.designs.prefilter_for`). It gives up what the hardware does
  not allow, and :func:`check_buildable` says what and by how much.
* :func:`frontier`: for each disturbance band edge and rejection level, the least noise
  amplification among the stable candidates that meet the band, robust stability and the
  unmodelled-dynamics margin. Because every band edge is judged on the same candidate set,
  the least noise amplification is non-decreasing in the band edge and the set of feasible
  points shrinks as the demand grows (monotone by construction). It is an upper bound on the
  true least cost (a better structure may do better), and exact for this structure on the grid.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from trilayer.runtime import qft
from trilayer.runtime.model import hardware as _hardware
from trilayer.runtime.model import plant as _plant
from trilayer.runtime.paper.control_problem import ControlProblem, stack_families
from trilayer.runtime.paper.designs import Design, prefilter_for
from trilayer.runtime.paper.tables import eq11
from trilayer.runtime.qft import ComplexPole, Controller, Gain, Integrator, RealPole, RealZero

__all__ = ["STRUCTURE", "SEARCH_OMEGA", "BAND_EDGES", "REJECTION_LEVELS", "hardware_specs",
           "family_poles", "candidate_grid", "controller_of", "Search", "search", "FrontierPoint",
           "Frontier", "frontier", "buildable_design", "BuildableCheck", "check_buildable",
           "LONG_STEP_TIME", "CHECK_OMEGA", "SEARCH_CHUNK"]

#: The candidate structure ``G(s) = k (1 + z/s) / (1 + 2 zeta s/a + (s/a)^2)``: integral
#: action for the input disturbance (``|P(0)|`` = 8.5 mm/V), the PI zero ``z`` that ends it,
#: and a second-order roll-off at ``a`` below the first mode (a double real pole when
#: ``zeta = 1``). No complex zero: nothing can cancel a beam mode.
STRUCTURE = "k (1 + z/s) / (1 + 2 zeta s/a + (s/a)^2)"

#: Frequencies of the search, rad/s: 20 per decade from 1e-3 to 1e5, 80 more over the
#: first-mode range (its peak is narrow: damping 0.03 gives a -3 dB width of 6 % of the mode).
SEARCH_OMEGA = np.unique(np.concatenate([np.geomspace(1e-3, 1e5, 161), np.geomspace(20.0, 100.0, 81)]))

#: Candidates per block of :func:`search`: 16 x 128 vertex members x 242 frequencies is 8 MB per
#: complex temporary, which the allocator reuses from block to block. Blocks of 256 (127 MB per
#: temporary, a fresh mapping each time) took 12.4 CPU-s for the 6000 candidates, 7 of them in
#: the kernel zeroing pages, and 0.56 GB; blocks of 16 take 5.0 CPU-s and 0.19 GB, same values.
SEARCH_CHUNK = 16
#: How many members of an unstable candidate's family are tried first on the next candidate
#: (:meth:`Search.stable`).
SUSPECTS = 4
#: Upper edges of the disturbance band swept by :func:`frontier`, rad/s (the paper's: 2 pi).
BAND_EDGES = (0.003, 0.01, 0.03, 0.1, 0.3, 1.0, 2.0 * np.pi)
#: Rejection levels swept by :func:`frontier` (the paper's: 0.1).
REJECTION_LEVELS = (0.1, 0.3)


def hardware_specs(prob: ControlProblem, hw: _hardware.Hardware) -> tuple[qft.ClosedLoopSpec, ...]:
    """The hardware as QFT specs on the actuator (plant output in ``prob.output_unit``).

    * ``unmodelled_dynamics``: ``|T| <= min(M, 1/|W|)`` with ``M`` the paper's 1.1 and
      ``|W|`` the model-error weight plus the relative error of the amplifier and sensor lags
      and 1.5 sample periods of delay;
    * ``noise_effort``: ``|G/(1+L)| <= fraction * voltage_limit / noise`` (noise in the output
      unit): the noise-induced control voltage within its share of the amplifier range.

    Parameters
    ----------
    prob : ControlProblem
    hw : Hardware

    Returns
    -------
    tuple of ClosedLoopSpec
    """
    scale = {"mm": 1e3, "m": 1.0}[prob.output_unit]
    weight = qft.model_error_weight(hw.model_error_low, hw.model_error_high, hw.model_trust_frequency)
    lags = qft.lag_error((hw.amplifier_bandwidth, hw.sensor_bandwidth), 1.5 * hw.sample_period)
    return (qft.unmodelled_dynamics(weight, lags, limit=prob.stability_limit),
            qft.noise_effort(hw.voltage_limit, hw.sensor_noise_rms * scale, hw.noise_voltage_fraction))


def family_poles(fam: _plant.PlantFamily) -> np.ndarray:
    """Poles of every member, ``(n_members, n_poles)``: the beam modes ``-zeta w +- j w
    sqrt(1 - zeta^2)`` and the admittance poles.

    Parameters
    ----------
    fam : PlantFamily
        rational admittance.

    Returns
    -------
    numpy.ndarray
        complex.
    """
    z = fam.params.damping_ratio
    w = np.asarray(fam.beam.omega, dtype=float).T            # (members, modes)
    mech = np.concatenate([-z * w + 1j * w * np.sqrt(1 - z * z), -z * w - 1j * w * np.sqrt(1 - z * z)], axis=1)
    return np.concatenate([mech, np.asarray(fam.admittance_poles, dtype=complex)], axis=1)


def candidate_grid(step: int = 1) -> np.ndarray:
    """The candidates of the search, ``(n, 4)`` rows ``(k, z, a, zeta)``: ``k`` 0.02..50 V/mm
    (25 values), ``z`` 0.03..30 rad/s (10), ``a`` 2..60 rad/s (12), ``zeta`` 0.7, 1 (6000).

    Parameters
    ----------
    step : int
        keep every ``step``-th value of ``k``, ``z`` and ``a`` (a coarser grid, for tests).

    Returns
    -------
    numpy.ndarray
    """
    step = qft.check_count("step", step, 1)
    grid = itertools.product(np.geomspace(0.02, 50.0, 25)[::step], np.geomspace(0.03, 30.0, 10)[::step],
                             np.geomspace(2.0, 60.0, 12)[::step], (0.7, 1.0))
    return np.array(list(grid), dtype=float)


def controller_of(row: Sequence[float]) -> Controller:
    """The :data:`STRUCTURE` controller of one candidate ``(k, z, a, zeta)``.

    Parameters
    ----------
    row : sequence of 4 floats

    Returns
    -------
    Controller
    """
    k, z, a, zeta = (float(x) for x in row)
    roll = (RealPole(a), RealPole(a)) if zeta >= 1.0 else (ComplexPole(a, zeta),)
    return Controller((Gain(k * z), Integrator(1), RealZero(z)) + roll)


def _responses(rows: np.ndarray, s: np.ndarray) -> np.ndarray:
    k, z, a, zeta = (rows[:, i, None] for i in range(4))
    x = s[None, :] / a
    return k * (1.0 + z / s[None, :]) / (1.0 + 2.0 * zeta * x + x * x)


@dataclasses.dataclass(frozen=True)
class Search:
    """Every candidate of :func:`candidate_grid` judged on the search members (:func:`search`).

    Parameters
    ----------
    rows : numpy.ndarray
        ``(n, 4)`` candidates.
    omega : numpy.ndarray
        rad/s.
    margin_ratio : numpy.ndarray
        ``(n,)`` worst ``|T| / min(M, 1/|W|)`` (<= 1: robust stability and unmodelled margin met).
    noise_amplification : numpy.ndarray
        ``(n,)`` worst ``|G/(1+L)|``, V per output unit.
    rejection : numpy.ndarray
        ``(n, n_omega)`` worst ``max(|1/(1+L)|, |P/(1+L)|)`` at each frequency.
    hf_gain : numpy.ndarray
        ``(n,)`` ``|G(j 1e4)|``.
    members : PlantFamily
        the search members.
    time_s : float
        CPU seconds.
    """

    rows: np.ndarray
    omega: np.ndarray
    margin_ratio: np.ndarray
    noise_amplification: np.ndarray
    rejection: np.ndarray
    hf_gain: np.ndarray
    members: _plant.PlantFamily
    time_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "_stable", {})  # candidate index -> stable (a cache, not a field)
        # members that made the last unstable candidate unstable: most candidates the frontier
        # and the design try are unstable, nearly always for the same members, and checking
        # those first rejects them at a fraction of the family's eigenvalues
        object.__setattr__(self, "_suspects", np.zeros(0, int))

    def band_edge(self, level: float) -> np.ndarray:
        """``(n,)`` largest search frequency up to which ``rejection <= level`` (0 if none).

        Parameters
        ----------
        level : float
            the rejection level.

        Returns
        -------
        numpy.ndarray
        """
        bad = self.rejection > level
        first = np.where(bad.any(axis=1), np.argmax(bad, axis=1), self.omega.size)
        return np.where(first > 0, self.omega[np.maximum(first - 1, 0)], 0.0)

    def stable(self, i: int) -> bool:
        """Closed-loop stability (poles) of candidate ``i`` on the search members (cached).

        Parameters
        ----------
        i : int
            candidate index.

        Returns
        -------
        bool
        """
        if i not in self._stable:
            g = controller_of(self.rows[i])
            if self._suspects.size and not qft.closed_loop_stability(self.members.subset(self._suspects),
                                                                     g).family_stable:
                self._stable[i] = False
            else:
                check = qft.closed_loop_stability(self.members, g)
                self._stable[i] = bool(check.family_stable)
                if not check.family_stable:
                    object.__setattr__(self, "_suspects", np.flatnonzero(~np.asarray(check.stable))[:SUSPECTS])
        return self._stable[i]

    def first_stable(self, order: np.ndarray) -> int | None:
        """The first stable candidate of ``order`` (indices), or None.

        Parameters
        ----------
        order : numpy.ndarray
            candidate indices in order of preference.

        Returns
        -------
        int or None
        """
        return next((int(i) for i in order if self.stable(int(i))), None)


def search(prob: ControlProblem, hw: _hardware.Hardware, rows: np.ndarray | None = None,
           chunk: int = SEARCH_CHUNK) -> Search:
    """Judge every candidate on the vertex members of ``prob.family`` at :data:`SEARCH_OMEGA`.

    Parameters
    ----------
    prob : ControlProblem
    hw : Hardware
    rows : numpy.ndarray, optional
        ``(n, 4)`` candidates (default :func:`candidate_grid`).
    chunk : int
        candidates per vectorised block (memory: ``chunk * members * frequencies`` complex;
        the result does not depend on it, see :data:`SEARCH_CHUNK`).

    Returns
    -------
    Search
    """
    if not isinstance(prob, ControlProblem):
        raise TypeError(f"prob must be a ControlProblem, got {type(prob).__name__}")
    if not isinstance(hw, _hardware.Hardware):
        raise TypeError(f"hw must be a trilayer.runtime.model.hardware.Hardware, got {type(hw).__name__}")
    t0 = time.process_time()
    rows = candidate_grid() if rows is None else np.asarray(rows, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != 4 or not np.all(rows[:, :3] > 0):
        raise ValueError(f"rows must be (n, 4) candidates (k, z, a, zeta) with k, z, a > 0, got "
                         f"shape {rows.shape}")
    chunk = qft.check_count("chunk", chunk, 1)
    w = SEARCH_OMEGA
    s = 1j * w
    members = prob.family.subset(np.arange(prob.n_vertices))
    P = members.response(w)                                         # (m, n)
    limit = hardware_specs(prob, hw)[0].weight(w)
    margin, noise, rej = [], [], []
    for lo in range(0, rows.shape[0], chunk):
        g = _responses(rows[lo:lo + chunk], s)                      # (c, n)
        S = 1.0 / (1.0 + g[:, None, :] * P[None])                   # (c, m, n)
        margin.append((np.abs(1.0 - S) / limit).max(axis=(1, 2)))
        noise.append(np.abs(g[:, None, :] * S).max(axis=(1, 2)))
        rej.append(np.maximum(np.abs(S), np.abs(P[None] * S)).max(axis=1))
    hf = np.abs(_responses(rows, np.array([1e4j])))[:, 0]
    return Search(rows, w, np.concatenate(margin), np.concatenate(noise), np.concatenate(rej), hf,
                  members, time.process_time() - t0)


# --------------------------------------------------------------------------------------------
# the frontier
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class FrontierPoint:
    """The least noise amplification at one performance demand.

    Parameters
    ----------
    band_rad_s : (float, float)
        the disturbance band.
    rejection : float
        the rejection level (``|1/(1+L)|`` and ``|P/(1+L)|`` at most this over the band).
    noise_amplification : float or None
        least worst ``|G/(1+L)|`` (V per output unit); None when infeasible.
    hf_gain : float or None
        ``|G(j 1e4)|`` of that design.
    feasible : bool
        a stable candidate meets the band, robust stability and the unmodelled margin.
    buildable : bool
        feasible and within the noise budget.
    controller : Controller or None
    """

    band_rad_s: tuple[float, float]
    rejection: float
    noise_amplification: float | None
    hf_gain: float | None
    feasible: bool
    buildable: bool
    controller: Controller | None


@dataclasses.dataclass(frozen=True)
class Frontier:
    """The cost-of-feedback frontier (:func:`frontier`).

    Parameters
    ----------
    points : tuple of FrontierPoint
        by rejection level, then band edge.
    noise_limit : float
        the hardware's noise budget on ``|G/(1+L)|``, V per output unit.
    n_candidates : int
    time_s : float
        CPU seconds (search and stability checks).
    """

    points: tuple[FrontierPoint, ...]
    noise_limit: float
    n_candidates: int
    time_s: float


def frontier(prob: ControlProblem, hw: _hardware.Hardware, found: Search | None = None, *,
             band_edges: Sequence[float] = BAND_EDGES,
             levels: Sequence[float] = REJECTION_LEVELS) -> Frontier:
    """For each band edge and rejection level, the least noise amplification of a stable
    candidate meeting the band, robust stability and the unmodelled-dynamics margin.

    Parameters
    ----------
    prob : ControlProblem
        its disturbance band's lower edge is kept.
    hw : Hardware
    found : Search, optional
        a :func:`search` of the same problem (computed if not given).
    band_edges : sequence of float
        rad/s, increasing.
    levels : sequence of float
        rejection levels, > 0.

    Returns
    -------
    Frontier
    """
    t0 = time.process_time()
    found = search(prob, hw) if found is None else found
    edges = qft.check_omega(band_edges, "band_edges", increasing=True)
    limit = hardware_specs(prob, hw)[1].weight(np.array([1.0]))[0]
    ok = found.margin_ratio <= 1.0
    points = []
    for level in levels:
        level = qft.check_real("levels", level, positive=True)
        reach = found.band_edge(level)
        for hi in edges:
            idx = np.flatnonzero(ok & (reach >= hi))
            i = found.first_stable(idx[np.argsort(found.noise_amplification[idx], kind="stable")])
            na = None if i is None else float(found.noise_amplification[i])
            points.append(FrontierPoint((float(prob.disturbance_band[0]), float(hi)), float(level), na,
                                        None if i is None else float(found.hf_gain[i]), i is not None,
                                        bool(na is not None and na <= limit),
                                        None if i is None else controller_of(found.rows[i])))
    return Frontier(tuple(points), float(limit), int(found.rows.shape[0]),
                    found.time_s + time.process_time() - t0)


# --------------------------------------------------------------------------------------------
# the buildable design and its checks
# --------------------------------------------------------------------------------------------

def buildable_design(prob: ControlProblem, hw: _hardware.Hardware, found: Search | None = None) -> Design:
    """The recommended design under the hardware: among the stable candidates meeting the
    unmodelled margin and the noise budget, the one whose band of disturbance rejection at the
    paper's level (0.1) reaches highest (ties: at three times that level, then the least noise
    amplification); the package's prefilter for the step specs, kept only if the unit step of the
    vertex members (60 s) settles faster with it than without it (overshoot within the spec first).

    Parameters
    ----------
    prob : ControlProblem
    hw : Hardware
    found : Search, optional
        a :func:`search` of the same problem.

    Returns
    -------
    Design
        ``name = "buildable"``; ``info`` holds the search figures.

    Raises
    ------
    ValueError
        if no candidate meets the hardware specs (the message says which limit is binding).
    """
    t0 = time.process_time()
    found = search(prob, hw) if found is None else found
    limit = hardware_specs(prob, hw)[1].weight(np.array([1.0]))[0]
    ok = (found.margin_ratio <= 1.0) & (found.noise_amplification <= limit)
    if not ok.any():
        raise ValueError(f"no candidate of {STRUCTURE} meets the hardware: best margin ratio "
                         f"{found.margin_ratio.min():.3g} (needs <= 1), least noise amplification "
                         f"{found.noise_amplification.min():.3g} (limit {limit:.3g})")
    lo, hi = prob.disturbance_band
    band = (found.omega >= lo) & (found.omega <= hi)
    worst = found.rejection[:, band].max(axis=1) / prob.disturbance_limit
    reach = found.band_edge(prob.disturbance_limit)
    reach_3 = found.band_edge(3.0 * prob.disturbance_limit)
    idx = np.flatnonzero(ok)
    order = np.lexsort((found.noise_amplification[idx], -reach_3[idx], -reach[idx]))
    i = found.first_stable(idx[order])
    if i is None:
        raise ValueError(f"none of the {idx.size} candidates meeting the hardware specs is stable")
    G = controller_of(found.rows[i])
    check = stack_families([prob.family.subset(np.arange(prob.n_vertices)),
                            _plant.family(prob.params, eq11(), prob.tip_mass_range, sampling="random",
                                          n_samples=200, seed=prob.seed + 1, units=prob.output_unit)],
                           prob.params, prob.output_unit)
    F, pre, pre_band = prefilter_for(prob, G, check)
    # the prefilter is shaped against tolerance models this slow loop cannot follow; keep it
    # only if the step (overshoot within the spec, then settling) is better with it than without
    steps = {name: _long_step(prob, Design("buildable", G, f))
             for name, f in (("prefilter", F), ("none", Controller((Gain(1.0),))))}
    key = {n: (o > prob.step_spec.overshoot, t) for n, (o, t) in steps.items()}
    kept = min(key, key=key.get)
    F = F if kept == "prefilter" else Controller((Gain(1.0),))
    info = {"structure": STRUCTURE, "parameters": dict(zip(("k", "z", "a", "zeta"),
                                                             map(float, found.rows[i]))),
            "search_candidates": int(found.rows.shape[0]), "search_time_s": found.time_s,
            "design_time_s": time.process_time() - t0, "prefilter": pre.message,
            "prefilter_band_rad_s": pre_band, "search_rejection_ratio": float(worst[i]),
            "band_edge_rad_s": float(reach[i]), "band_edge_3x_rad_s": float(reach_3[i]),
            "prefilter_kept": kept == "prefilter",
            "step_60s": {n: {"overshoot": o, "settling_time_s": t} for n, (o, t) in steps.items()}}
    return Design("buildable", G, F, info)


@dataclasses.dataclass(frozen=True)
class BuildableCheck:
    """The hardware checks of a design (:func:`check_buildable`).

    Parameters
    ----------
    checks : Mapping[str, Mapping[str, Any]]
        ``{name: {"required", "achieved", "passed", "unit"}}``.
    cancellations : tuple of str
        descriptions of the flagged pole-zero cancellations (dense sampling).
    hardware : Mapping[str, float]
        the limits used.
    settling_time_s : float
        worst 2 % settling time of the unit step on the vertex members over
        :data:`LONG_STEP_TIME` (``inf`` if some member has not settled by its end): the
        evaluation's 1.2 s horizon reports ``inf`` for any slower design.
    overshoot : float
        worst overshoot of the same 60 s step (the 1.2 s horizon misses a late one).
    """

    checks: Mapping[str, Mapping[str, Any]]
    cancellations: tuple[str, ...]
    hardware: Mapping[str, float]
    settling_time_s: float = float("inf")
    overshoot: float = float("inf")

    @property
    def passed(self) -> bool:
        """Every hardware check holds: the design is buildable."""
        return all(c["passed"] for c in self.checks.values())


#: Grid of the unmodelled-dynamics checks of :func:`check_buildable`, rad/s: 400 points per
#: decade (0.6 % spacing, a tenth of the -3 dB width of a mode with damping 0.03), on the
#: members' modal responses (faster than the state-space evaluator with refinement).
CHECK_OMEGA = np.geomspace(1e-3, 1e6, 3601)

#: Time grid of the long step simulation of :func:`check_buildable`, s.
LONG_STEP_TIME = np.linspace(0.0, 60.0, 6001)


def _long_step(prob: ControlProblem, design: Design) -> tuple[float, float]:
    """Worst overshoot and 2 % settling time of the unit step on the vertex members, 60 s."""
    fam = prob.family.subset(np.arange(prob.n_vertices))
    loops = qft.closed_loop_family(fam, design.controller, design.prefilter)
    res = qft.simulate_family(loops, LONG_STEP_TIME, reference=1.0)
    m = qft.step_metrics(LONG_STEP_TIME, res.output, loops.dcgain()[0, 0], 1.0, prob.step_spec.settling_band)
    return float(np.max(m.overshoot)), float(np.max(m.settling_time))


def _fine_family(prob: ControlProblem, n_elements: int) -> _plant.PlantFamily:
    return _plant.family(prob.params, eq11(), prob.tip_mass_range, n_elements=n_elements,
                         sampling="vertices", units=prob.output_unit)


def check_buildable(prob: ControlProblem, hw: _hardware.Hardware, design: Design, evaluation: Any,
                    fine_elements: int = 20) -> BuildableCheck:
    """Judge a design against the hardware.

    On the dense sampling (from ``evaluation``, :func:`trilayer.runtime.paper.evaluation.evaluate`):
    peak voltage and current of every test signal within the limits, noise-induced control
    voltage (``max |G/(1+L)|`` times the sensor noise) within its share of the voltage range,
    the unmodelled-dynamics margin (:func:`hardware_specs`), no lightly damped pole cancelled by
    a controller zero (:func:`trilayer.runtime.qft.lightly_damped_cancellations`, damping
    < 0.1, within 10 %). On the ``fine_elements``-element FEM model (the Eq. 11 vertices at
    both tip-mass ends): closed-loop stability and the same margin.

    Parameters
    ----------
    prob : ControlProblem
    hw : Hardware
    design : Design
    evaluation : Evaluation
        ``evaluate(prob, design)``.
    fine_elements : int
        elements of the finer FEM model (>= 7).

    Returns
    -------
    BuildableCheck
    """
    if not isinstance(design, Design):
        raise TypeError(f"design must be a Design, got {type(design).__name__}")
    fine_elements = qft.check_count("fine_elements", fine_elements, 7)
    G = design.controller
    scale = {"mm": 1e3, "m": 1.0}[prob.output_unit]
    unmodelled, effort = hardware_specs(prob, hw)
    cost = evaluation.cost
    out: dict[str, dict[str, Any]] = {}

    def put(name: str, required: float, achieved: float, unit: str, passed: bool | None = None) -> None:
        out[name] = {"required": qft.jsonable(required), "achieved": qft.jsonable(achieved),
                     "passed": bool(achieved <= required if passed is None else passed), "unit": unit}

    for signal in ("step", "sines", "square", "input_disturbance_step"):
        put(f"peak_voltage_{signal}", hw.voltage_limit, cost[f"peak_voltage_{signal}"], "V")
        put(f"peak_current_{signal}", hw.current_limit, cost[f"peak_current_{signal}"], "A")
    noise_v = cost["noise_amplification"] * hw.sensor_noise_rms * scale
    put("noise_voltage", hw.noise_voltage_fraction * hw.voltage_limit, noise_v, "V (RMS bound)")
    dense = qft.check_frequency_specs(prob.family.response, G, [unmodelled], omega=CHECK_OMEGA)[0]
    put("unmodelled_dynamics", 1.0, float(dense.worst_ratio.max()), "|T| / min(1.1, 1/|W|)")
    fine = _fine_family(prob, fine_elements)
    st = qft.closed_loop_stability(fine, G, design.prefilter)
    put(f"stability_{fine_elements}_elements", 0.0, float(st.max_real_part.max()), "1/s",
        passed=st.family_stable)
    fine_check = qft.check_frequency_specs(fine.response, G, [unmodelled], omega=CHECK_OMEGA)[0]
    put(f"unmodelled_dynamics_{fine_elements}_elements", 1.0, float(fine_check.worst_ratio.max()),
        "|T| / min(1.1, 1/|W|)")
    flagged = qft.lightly_damped_cancellations(family_poles(prob.family), G)
    put("lightly_damped_cancellations", 0, len(flagged), "count")
    over, settle = (_long_step(prob, design) if evaluation.check.stability.family_stable
                    else (float("inf"), float("inf")))
    return BuildableCheck(out, tuple(c.describe() for c in flagged[:5]), hw.as_dict(), settle, over)
