"""A gallery of textbook QFT problems as data, solved end to end and verified by brute force.

Each :class:`GalleryProblem` is a plant family (a vectorised evaluator over parameter arrays,
the parameter box and the nominal member), closed-loop specifications, design frequencies and,
where one exists in a source that could be checked, a published controller.
:func:`gallery_design` runs the package's workflow with its default settings (grid templates,
:func:`~trilayer.runtime.qft.horowitz.bounds`, :func:`~trilayer.runtime.qft.loopshape.shape_loop`
with the plant-aware :func:`~trilayer.runtime.qft.loopshape.default_structure`);
:func:`gallery_verify` checks a controller without any of the package's bound or stability code: the
closed-loop magnitudes of thousands of members (vertices and random interior members) on a
fine frequency grid, and every member's closed-loop poles (roots of ``den_P den_G + num_P
num_G``) or, for a plant with a delay, its Nyquist count on a fine grid.

The problems (:data:`GALLERY`):

================  ==========================================================================
name              plant family
================  ==========================================================================
horowitz_sidi     ``k a / (s (s + a))``, ``k, a`` in [1, 10] (the family of Horowitz and
                  Sidi, Int. J. Control 16(2), 1972, the classic QFT example)
toolbox_ex1       ``k / ((s + a)(s + b))``, ``k`` in [1, 10], ``a`` in [1, 5], ``b`` in
                  [20, 30], with the hand design ``379 (s/42 + 1)/(s/247 + 1)`` as this
                  project's tests state it for the MATLAB QFT toolbox's Example 1 (Borghesani,
                  Chait, Yaniv); not re-checked against the toolbox's distributed files
flexible          ``k wn^2 / (s (s^2 + 2 zeta wn s + wn^2))``: a rigid body with one lightly
                  damped mode, ``wn`` in [8, 12] rad/s, ``zeta`` in [0.01, 0.05]
unstable          ``k / (s - a)``, ``a`` in [0.5, 1.5] (open-loop unstable)
nonminimum_phase  ``k (1 - s/z) / (s (s + 1))``, right half-plane zero ``z`` in [2, 5]
delay             ``k exp(-tau s) / (s + a)``, ``tau`` in [0.05, 0.2] s (exact delay)
interval          ``b0 / (s^2 + a1 s + a0)`` with interval coefficients (an interval plant in
                  the sense of Kharitonov, 1978)
================  ==========================================================================

The specifications of every problem except ``toolbox_ex1`` are chosen here (a robust-stability
bound on ``|T|`` and a low-frequency output-disturbance bound on ``|S|``); the published sources
define other specs (time-domain tolerances) that this gallery does not reproduce.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from collections.abc import Callable, Mapping
from typing import Any

import control
import numpy as np

from .controller import Controller
from .elements import Gain, RealPole, RealZero
from .horowitz import bounds as _bounds
from .iteration import iterate_loop_shaping
from .loopshape import LoopShapeResult
from .specs import output_disturbance, robust_stability

__all__ = ["GalleryProblem", "GalleryDesign", "Verification", "GALLERY", "GALLERY_RESTARTS", "gallery_problem", "gallery_design",
           "gallery_verify", "gallery_members"]

Params = Mapping[str, np.ndarray]


@dataclasses.dataclass(frozen=True)
class GalleryProblem:
    """One textbook QFT problem.

    Attributes
    ----------
    name : str
        Key in :data:`GALLERY`.
    title : str
        One line.
    reference : str
        Where the problem comes from (and what is chosen here).
    ranges : dict of str to (float, float)
        Parameter box.
    nominal : dict of str to float
        The nominal member.
    polynomials : callable
        ``polynomials(params) -> (num, den)``: descending coefficients of the rational part per
        member, ``(n_members, k)`` and ``(n_members, m)``.
    delay : str or None
        Name of the delay parameter (``exp(-tau s)`` multiplies the rational part), if any.
    specs : tuple
        Closed-loop specifications.
    omega : numpy.ndarray
        Design frequencies (rad/s).
    published : Controller or None
        A published controller for the problem, where one is known.
    published_source : str
        Where it is published.
    """

    name: str
    title: str
    reference: str
    ranges: dict
    nominal: dict
    polynomials: Callable[[Params], tuple[np.ndarray, np.ndarray]]
    delay: str | None
    specs: tuple
    omega: np.ndarray
    published: Controller | None = None
    published_source: str = ""

    def response(self, params: Params, omega: np.ndarray) -> np.ndarray:
        """Members' frequency responses ``P(j omega)``, ``(n_members, n_omega)``.

        Parameters
        ----------
        params : dict of str to numpy.ndarray
            Parameter values, each ``(n_members,)``.
        omega : numpy.ndarray
            Frequencies (rad/s), 1-D.

        Returns
        -------
        numpy.ndarray
        """
        num, den = self.polynomials(params)
        n = next(iter(params.values())).size
        num, den = np.broadcast_to(num, (n, num.shape[1])), np.broadcast_to(den, (n, den.shape[1]))
        s = 1j * np.asarray(omega, float)
        out = _polyval(num, s) / _polyval(den, s)
        if self.delay is not None:
            out = out * np.exp(-np.asarray(params[self.delay], float)[:, None] * s[None, :])
        return out

    def nominal_plant(self) -> Any:
        """The nominal plant: a python-control TransferFunction, or a callable ``omega ->
        P0(j omega)`` for a delay plant.

        Returns
        -------
        control.TransferFunction or callable
        """
        p = {k: np.array([v]) for k, v in self.nominal.items()}
        if self.delay is None:
            num, den = self.polynomials(p)
            return control.tf(np.trim_zeros(num[0], "f"), den[0])
        return lambda w: self.response(p, np.atleast_1d(w))[0]

    def open_loop_rhp_poles(self) -> int:
        """Right half-plane poles of the nominal plant's rational part.

        Returns
        -------
        int
        """
        _, den = self.polynomials({k: np.array([v]) for k, v in self.nominal.items()})
        return int(np.sum(np.roots(den[0]).real > 1e-12))

    def open_loop_origin_poles(self) -> int:
        """Poles at ``s = 0`` of the nominal plant's rational part (integrators).

        Returns
        -------
        int
        """
        _, den = self.polynomials({k: np.array([v]) for k, v in self.nominal.items()})
        return int(np.sum(np.abs(np.roots(den[0])) < 1e-12))


def _polyval(coef: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Rows of descending coefficients at points ``s``: ``(n, k), (F,) -> (n, F)`` (Horner)."""
    out = np.zeros((coef.shape[0], s.size), complex)
    for j in range(coef.shape[1]):
        out = out * s[None, :] + coef[:, j: j + 1]
    return out


def _stack(*cols: Any) -> np.ndarray:
    n = max(np.size(c) for c in cols)
    return np.stack([np.broadcast_to(np.asarray(c, float), (n,)) for c in cols], axis=1)


def _disturbance_weight(w: np.ndarray) -> np.ndarray:
    s = 1j * np.asarray(w, float)
    return np.abs(0.02 * (s**3 + 64 * s**2 + 748 * s + 2400) / (s**2 + 14.4 * s + 169))


def _grid(*parts: np.ndarray) -> np.ndarray:
    return np.unique(np.concatenate(parts))


GALLERY: dict[str, GalleryProblem] = {p.name: p for p in (
    GalleryProblem(
        "horowitz_sidi", "Horowitz-Sidi: k a / (s (s + a))",
        "I. Horowitz, M. Sidi, Synthesis of feedback systems with large plant ignorance for "
        "prescribed time-domain tolerances, Int. J. Control 16(2):287-309, 1972 (plant family); "
        "specs chosen here: |T| <= 1.2, |S| <= 0.2 for omega <= 0.2 rad/s",
        {"k": (1.0, 10.0), "a": (1.0, 10.0)}, {"k": 1.0, "a": 1.0},
        lambda p: (_stack(0.0, 0.0, p["k"] * p["a"]), _stack(1.0, p["a"], 0.0)), None,
        (robust_stability(1.2), output_disturbance(0.2, (0.0, 0.2))),
        np.geomspace(0.05, 200.0, 25)),
    GalleryProblem(
        "toolbox_ex1", "QFT toolbox Example 1: k / ((s + a)(s + b))",
        "Borghesani, Chait, Yaniv, The QFT Frequency Domain Control Design Toolbox for MATLAB, "
        "Example 1, as this project's tests state it (k in [1, 10], a in [1, 5], b in [20, 30]; "
        "|T| <= 1.2; |S| <= |0.02 (s^3 + 64 s^2 + 748 s + 2400)/(s^2 + 14.4 s + 169)| for "
        "omega <= 10); not re-checked against the toolbox's distributed files",
        {"k": (1.0, 10.0), "a": (1.0, 5.0), "b": (20.0, 30.0)}, {"k": 1.0, "a": 1.0, "b": 20.0},
        lambda p: (_stack(0.0, 0.0, p["k"]), _stack(1.0, p["a"] + p["b"], p["a"] * p["b"])), None,
        (robust_stability(1.2), output_disturbance(_disturbance_weight, (0.0, 10.0))),
        np.unique(np.r_[np.geomspace(0.1, 10, 13), np.geomspace(10, 1000, 13)]),
        Controller((Gain(379.0), RealZero(42.0), RealPole(247.0))),
        "the hand design 379 (s/42 + 1)/(s/247 + 1) quoted in tests/test_qft_loopshape.py"),
    GalleryProblem(
        "flexible", "Flexible servo: k wn^2 / (s (s^2 + 2 zeta wn s + wn^2))",
        "a rigid body with one lightly damped mode (the structure of flexible-servo QFT "
        "examples); family and specs chosen here: |T| <= 1.3, |S| <= 0.3 for omega <= 0.1 rad/s",
        {"k": (1.0, 3.0), "wn": (8.0, 12.0), "zeta": (0.01, 0.05)}, {"k": 1.0, "wn": 10.0, "zeta": 0.02},
        lambda p: (_stack(0.0, 0.0, 0.0, p["k"] * p["wn"] ** 2),
                   _stack(1.0, 2 * p["zeta"] * p["wn"], p["wn"] ** 2, 0.0)), None,
        (robust_stability(1.3), output_disturbance(0.3, (0.0, 0.1))),
        _grid(np.array([0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 4.0]), np.geomspace(6.0, 14.0, 17),
              np.array([20.0, 50.0, 100.0]))),
    GalleryProblem(
        "unstable", "Unstable plant: k / (s - a)",
        "an open-loop unstable first-order family; chosen here: k in [1, 4], a in [0.5, 1.5], "
        "|T| <= 1.5, |S| <= 0.5 for omega <= 0.1 rad/s",
        {"k": (1.0, 4.0), "a": (0.5, 1.5)}, {"k": 1.0, "a": 1.0},
        lambda p: (_stack(0.0, p["k"]), _stack(1.0, -p["a"])), None,
        (robust_stability(1.5), output_disturbance(0.5, (0.0, 0.1))),
        np.geomspace(0.01, 100.0, 25)),
    GalleryProblem(
        "nonminimum_phase", "Non-minimum phase: k (1 - s/z) / (s (s + 1))",
        "a type-1 family with an uncertain right half-plane zero; chosen here: k in [1, 3], "
        "z in [2, 5], |T| <= 1.3, |S| <= 0.5 for omega <= 0.05 rad/s",
        {"k": (1.0, 3.0), "z": (2.0, 5.0)}, {"k": 1.0, "z": 2.0},
        lambda p: (_stack(0.0, -p["k"] / p["z"], p["k"]), _stack(1.0, 1.0, 0.0)), None,
        (robust_stability(1.3), output_disturbance(0.5, (0.0, 0.05))),
        np.geomspace(0.01, 20.0, 21)),
    GalleryProblem(
        "delay", "Delay: k exp(-tau s) / (s + a)",
        "a first-order lag with an uncertain transport delay (exact, no Pade); chosen here: "
        "k in [1, 3], a in [1, 2], tau in [0.05, 0.2] s, |T| <= 1.3, |S| <= 0.3 for "
        "omega <= 0.2 rad/s",
        {"k": (1.0, 3.0), "a": (1.0, 2.0), "tau": (0.05, 0.2)}, {"k": 1.0, "a": 1.0, "tau": 0.1},
        lambda p: (_stack(0.0, p["k"]), _stack(1.0, p["a"])), "tau",
        (robust_stability(1.3), output_disturbance(0.3, (0.0, 0.2))),
        np.geomspace(0.02, 50.0, 21)),
    GalleryProblem(
        "interval", "Interval plant: b0 / (s^2 + a1 s + a0)",
        "an interval plant (independent coefficient intervals; V. L. Kharitonov, Differentsial'nye "
        "Uravneniya 14, 1978); chosen here: b0 in [1, 3], a1 in [0.5, 2], a0 in [1, 4], "
        "|T| <= 1.2, |S| <= 0.3 for omega <= 0.5 rad/s",
        {"b0": (1.0, 3.0), "a1": (0.5, 2.0), "a0": (1.0, 4.0)}, {"b0": 1.0, "a1": 0.5, "a0": 1.0},
        lambda p: (_stack(0.0, 0.0, p["b0"]), _stack(1.0, p["a1"], p["a0"])), None,
        (robust_stability(1.2), output_disturbance(0.3, (0.0, 0.5))),
        np.geomspace(0.05, 100.0, 23)),
)}


def gallery_problem(name: str) -> GalleryProblem:
    """A gallery problem by name.

    Parameters
    ----------
    name : str
        A key of :data:`GALLERY`.

    Returns
    -------
    GalleryProblem
    """
    if name not in GALLERY:
        raise ValueError(f"name must be one of {sorted(GALLERY)}, got {name!r}")
    return GALLERY[name]


def gallery_members(prob: GalleryProblem, n_random: int = 2000, seed: int = 1, n_grid: int = 0) -> dict[str, np.ndarray]:
    """Members of the family: every vertex of the parameter box, ``n_grid`` points per parameter
    on a grid (``0``: none) and ``n_random`` uniform interior members.

    Parameters
    ----------
    prob : GalleryProblem
    n_random : int
        Random members (``numpy.random.default_rng(seed)``).
    seed : int
        Their seed.
    n_grid : int
        Grid points per parameter (log-spaced for positive ranges spanning more than a decade).

    Returns
    -------
    dict of str to numpy.ndarray
    """
    names = list(prob.ranges)
    rng = np.random.default_rng(seed)
    cols: dict[str, list[np.ndarray]] = {k: [] for k in names}
    for corner in itertools.product(*(prob.ranges[k] for k in names)):
        for k, v in zip(names, corner):
            cols[k].append(np.array([v]))
    if n_grid:
        axes = [np.linspace(*prob.ranges[k], n_grid) for k in names]
        for k, a in zip(names, np.meshgrid(*axes, indexing="ij")):
            cols[k].append(a.ravel())
    for k in names:
        lo, hi = prob.ranges[k]
        cols[k].append(rng.uniform(lo, hi, n_random))
        cols[k].append(np.array([prob.nominal[k]]))
    return {k: np.concatenate(v) for k, v in cols.items()}


#: Restarts of :func:`gallery_design`'s loop shaping. With 6 other perturbation seeds per problem,
#: 3 of 42 designs called "feasible" had failed their own dense check (and the brute force, by
#: 0.1 to 2.4 %); the restarts are for those.
GALLERY_RESTARTS = 4


@dataclasses.dataclass(frozen=True)
class GalleryDesign:
    """A gallery problem solved by the package.

    Attributes
    ----------
    problem : GalleryProblem
    result : LoopShapeResult
        ``shape_loop``'s result (its ``controller`` is the design).
    bounds : BoundSet
        The bounds it was shaped on.
    cpu_s : float
        CPU seconds of templates + bounds + loop shaping.
    family_passed : bool
        The design's own dense check of its check members (every frequency spec, stability)
        passed after the last round. ``result.feasible`` alone judges the nominal loop.
    restarts : int
        Restarts near the seed the design needed (``iterate_loop_shaping``'s ``restarts``).
    """

    problem: GalleryProblem
    result: LoopShapeResult
    bounds: Any
    cpu_s: float
    family_passed: bool
    restarts: int


def gallery_design(prob: GalleryProblem, *, n_grid: int = 5, phase_step: float = 2.0, max_rounds: int = 3,
           seed: int = 3, **shape_kw: Any) -> GalleryDesign:
    """Solve a gallery problem with the package's defaults: grid templates (``n_grid`` per
    parameter), bounds of every spec, then
    :func:`~trilayer.runtime.qft.iteration.iterate_loop_shaping` (``shape_loop`` from
    ``default_structure(plant=...)``, a check of 300 random members and the vertices on a dense
    grid, failing frequencies added, up to :data:`GALLERY_RESTARTS` restarts near the seed while the
    loop still fails) with its defaults otherwise.

    Parameters
    ----------
    prob : GalleryProblem
    n_grid : int
        Template points per parameter.
    phase_step : float
        Phase grid spacing of the bounds (deg).
    max_rounds : int
        Loop-shaping rounds.
    seed : int
        Seed of the check members (not those of :func:`gallery_verify`).
    **shape_kw
        Passed to :func:`~trilayer.runtime.qft.iteration.iterate_loop_shaping`.

    Returns
    -------
    GalleryDesign
    """
    t0 = time.process_time()
    tpl_members = gallery_members(prob, n_random=0, n_grid=n_grid)
    templates = prob.response(tpl_members, prob.omega)
    nominal = prob.nominal_plant()
    phases = np.arange(-360.0, 0.0 + 1e-9, phase_step)
    bset = _bounds(templates, nominal, prob.specs, prob.omega, phases)
    check = gallery_members(prob, n_random=300, seed=seed)
    family = lambda w: prob.response(check, np.ravel(w))  # noqa: E731
    # the check family is a callable: its Nyquist count needs the plant's poles in the closed
    # right half plane (the family's members share the nominal's counts)
    kw: dict[str, Any] = {"plant_unstable_poles": prob.open_loop_rhp_poles(),
                          "plant_origin_poles": prob.open_loop_origin_poles(), "restarts": GALLERY_RESTARTS}
    kw.update(shape_kw)
    rounds = iterate_loop_shaping(lambda w: _bounds(prob.response(tpl_members, w), nominal, prob.specs, w, phases),
                                  nominal, family, prob.specs, prob.omega, initial_bounds=bset,
                                  max_rounds=max_rounds, **kw)
    res, bset = rounds.loop, rounds.bounds
    return GalleryDesign(prob, res, bset, time.process_time() - t0, rounds.passed, rounds.restarts)


@dataclasses.dataclass(frozen=True)
class Verification:
    """An independent dense check of a controller on a gallery problem.

    Attributes
    ----------
    n_members : int
        Members checked.
    n_omega : int
        Frequencies of the fine grid.
    worst : dict of str to float
        Per spec label: the largest ``|f(L)| / W`` over members and frequencies (<= 1 passes).
    unstable_members : int
        Members whose closed loop is unstable (poles, or Nyquist count for a delay plant).
    method : str
        ``"poles"`` or ``"nyquist"``.
    passed : bool
        Every spec met and every member stable.
    """

    n_members: int
    n_omega: int
    worst: dict
    unstable_members: int
    method: str
    passed: bool


def _controller_polynomials(g: Controller) -> tuple[np.ndarray, np.ndarray]:
    num = np.real(np.poly(g.zeros)) * g.gain if g.zeros.size else np.array([g.gain])
    den = np.real(np.poly(g.poles)) if g.poles.size else np.array([1.0])
    return num, den


def _broadcast_polynomials(prob: GalleryProblem, params: Params) -> tuple[np.ndarray, np.ndarray]:
    num, den = prob.polynomials(params)
    n = max(num.shape[0], den.shape[0], next(iter(params.values())).size)
    return np.broadcast_to(num, (n, num.shape[1])), np.broadcast_to(den, (n, den.shape[1]))


def _closed_loop_unstable(prob: GalleryProblem, params: Params, g: Controller) -> np.ndarray:
    """Per member: a root of ``den_P den_G + num_P num_G`` with ``Re >= 0`` (batched companion
    eigenvalues)."""
    num_p, den_p = _broadcast_polynomials(prob, params)
    num_g, den_g = _controller_polynomials(g)
    a = np.stack([np.convolve(d, den_g) for d in den_p])
    b = np.stack([np.convolve(n, num_g) for n in num_p])
    width = max(a.shape[1], b.shape[1])
    char = np.zeros((a.shape[0], width))
    char[:, width - a.shape[1]:] += a
    char[:, width - b.shape[1]:] += b
    char = char / char[:, :1]
    m = width - 1
    comp = np.zeros((char.shape[0], m, m))
    comp[:, 0, :] = -char[:, 1:]
    comp[:, np.arange(1, m), np.arange(m - 1)] = 1.0
    roots = np.linalg.eigvals(comp)
    return np.any(roots.real >= -1e-9 * np.maximum(1.0, np.abs(roots)), axis=1)


def _nyquist_unstable(prob: GalleryProblem, params: Params, g: Controller, w: np.ndarray) -> np.ndarray:
    """Per member: ``Z = N + P != 0`` by the winding of ``1 + P_i G`` on ``w`` (mirrored), with
    the indentation at the origin; ``P`` from the rational part's denominator roots."""
    num_p, den_p = _broadcast_polynomials(prob, params)
    k0 = sum(int(np.sum(np.abs(np.roots(d)) < 1e-12)) for d in den_p[:1]) + \
        int(np.sum(np.abs(g.poles) < 1e-12))
    f = 1.0 + prob.response(params, w) * g.at_omega(w)[None, :]
    dphi = np.angle(f[:, 1:] / f[:, :-1])
    if np.abs(dphi).max() > 1.0:
        raise ValueError("verify: the Nyquist grid does not resolve 1 + L (refine omega)")
    n_cw = np.rint(-(2.0 * dphi.sum(axis=1) - k0 * math.pi) / (2 * math.pi)).astype(int)
    p_rhp = np.array([int(np.sum(np.roots(d).real > 1e-12)) for d in den_p]) + int(np.sum(g.poles.real > 0))
    return (n_cw + p_rhp) != 0


def gallery_verify(prob: GalleryProblem, controller: Controller, *, n_random: int = 2000, seed: int = 7,
           n_omega: int = 4000) -> Verification:
    """Brute-force check of ``controller`` on ``prob``, independent of the bound code: every
    vertex and ``n_random`` random members, ``n_omega`` log-spaced frequencies (four decades
    beyond the design band on each side) plus 2001 points across every lightly damped plant
    pole of the box, closed-loop ``|T|`` and ``|S|`` against the specs, closed-loop stability
    of every member.

    Parameters
    ----------
    prob : GalleryProblem
    controller : Controller
    n_random : int
        Random members.
    seed : int
        Their seed (another one than the templates').
    n_omega : int
        Log-spaced frequencies.

    Returns
    -------
    Verification
    """
    p = gallery_members(prob, n_random=n_random, seed=seed)
    lo, hi = float(prob.omega.min()) / 1e4, float(prob.omega.max()) * 1e4
    corners = np.abs(np.concatenate([controller.zeros, controller.poles]))
    corners = corners[corners > 0]
    if corners.size:
        lo, hi = min(lo, corners.min() / 1e3), max(hi, corners.max() * 1e3)
    parts = [np.geomspace(lo, hi, n_omega)]
    if "wn" in prob.ranges:
        parts.append(np.linspace(prob.ranges["wn"][0] * 0.9, prob.ranges["wn"][1] * 1.1, 2001))
    w = np.unique(np.concatenate(parts))
    loop = prob.response(p, w) * controller.at_omega(w)[None, :]
    worst = {}
    for spec in prob.specs:
        act = np.asarray(spec.active(w), bool)
        x = loop[:, act]
        mag = np.abs(x / (1.0 + x)) if spec.kind == "stability" else np.abs(1.0 / (1.0 + x))
        worst[spec.label] = float((mag / spec.weight(w[act])[None, :]).max())
    if prob.delay is None:
        bad = _closed_loop_unstable(prob, p, controller)
        method = "poles"
    else:
        bad = _nyquist_unstable(prob, p, controller, np.geomspace(lo, hi, 3 * n_omega))
        method = "nyquist"
    n_bad = int(bad.sum())
    return Verification(int(next(iter(p.values())).size), int(w.size), worst, n_bad, method,
                        bool(n_bad == 0 and all(v <= 1.0 for v in worst.values())))
