"""Plant families and their closed loops: state-space families, frequency responses, closed-loop families.

The loop is the two-degree-of-freedom QFT structure::

    r ──► F ──►(+)──► G ──► u ──►(+)──► P ──►(+)──► y
              ▲ -               ▲ d_i          ▲ d_o
              └───── y + n ◄────┴──────────────┘

with a controller ``G`` and a prefilter ``F`` (python-control SISO LTI objects or
:class:`~trilayer.runtime.qft.controller.Controller`, shared by every member) and a family of
plants ``P`` given as batched state-space arrays.  :func:`closed_loop_family` assembles the
closed loop of every member at once (state space, for simulation and stability);
:func:`closed_loop_response` gives ``T = L/(1+L)`` from frequency-response values;
:func:`family_frequency_response` evaluates a family at frequencies.

Array conventions (public)
--------------------------
Batch axes last, as in the rest of the project: a family of ``m`` plants with ``n`` states and
``p`` outputs is ``A (n, n, m)``, ``B (n, 1, m)``, ``C (p, n, m)``, ``D (p, 1, m)``.  Output row 0
is the controlled and measured output ``y``; rows ``1..p-1`` are extra outputs (for the actuator:
the current) that are reported but not fed back.  Time signals are ``(m, n_t)``, time last, like
python-control's ``(..., n_omega)``.  Internally the member axis is moved first, because
``numpy.matmul`` and :func:`expm_batched` batch over leading axes.

"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np

from .discretisation import discretise, double_step
from .family_evaluator import FamilyEvaluator  # noqa: F401 (re-export)
from .plant_families import StateSpaceFamily, as_state_space_family, family_frequency_response  # noqa: F401
from .realisation import parallel_realisation, well_scaled_realisation
from .specs import SPEC_KINDS
from .validation import check_omega, complex_array, lti_frequency_response

# StateSpaceFamily, as_state_space_family, family_frequency_response (plant_families) and
# FamilyEvaluator (family_evaluator) are re-exported
__all__ = ["INPUT_NAMES", "ClosedLoopFamily", "closed_loop_family", "closed_loop_response", "closed_loop_magnitude"]

#: Exogenous inputs of the closed loop, in the order of the columns of ``ClosedLoopFamily.b``.
INPUT_NAMES: tuple[str, ...] = ("reference", "input_disturbance", "output_disturbance", "sensor_noise")

# ---------------------------------------------------------------------------------------------
# Closed loop of every member
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ClosedLoopFamily:
    """Closed loops of a plant family with a shared controller and prefilter.

    State ``x = [x_plant, x_controller, x_prefilter]``; inputs :data:`INPUT_NAMES`
    (reference, input disturbance, output disturbance, sensor noise); outputs ``output_names``:
    plant output ``y`` (including the output disturbance), control effort ``u`` (controller
    output), tracking error ``r - y``, then the plant's extra outputs (evaluated at the plant
    input ``u + d_i``).

    Attributes
    ----------
    a : numpy.ndarray
        ``(N, N, m)``.
    b : numpy.ndarray
        ``(N, 4, m)``.
    c : numpy.ndarray
        ``(q, N, m)``.
    d : numpy.ndarray
        ``(q, 4, m)``.
    output_names : tuple of str
        Names of the ``q`` outputs.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    output_names: tuple[str, ...] = field(default=("output", "control", "error"))
    _discretised: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def discretised(self, dt: float, hold: str = "foh") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact discretisation of all members for all four inputs (batch first), cached.

        Returns ``phi (m, N, N)``, ``gamma0 (m, N, 4)``, ``gamma1 (m, N, 4)`` of
        :func:`discretise`; repeated simulations on the same step (step reference, the
        disturbances, ...) reuse one batched matrix exponential, and a step ``2^k`` times the
        cached one (``k <= 4``, equal to 1e-12 relative) is derived from it by
        :func:`~trilayer.runtime.qft.discretisation.double_step` (``k`` squarings: what the
        exponential's own scaling and squaring would do, at a few per cent of its cost).

        Parameters
        ----------
        dt : float
            Time step (s).
        hold : {"foh", "zoh"}
            Inter-sample assumption.

        Returns
        -------
        tuple of numpy.ndarray
        """
        key = (float(dt), hold)
        if key not in self._discretised:
            a, b = np.moveaxis(self.a, -1, 0), np.moveaxis(self.b, -1, 0)
            doublings = _doublings(self._discretised, key)
            if doublings:  # dt = 2^k times the cached step: squarings, not a new exponential
                value = double_step(*next(iter(self._discretised.values())), hold, doublings)
            else:
                value = discretise(a, b, dt, hold)
            self._discretised.clear()  # keep one grid: the arrays are m * N * N each
            self._discretised[key] = value
        return self._discretised[key]

    @property
    def n_members(self) -> int:
        """Number of members."""
        return self.a.shape[-1]

    def poles(self) -> np.ndarray:
        """Closed-loop poles of every member, shape ``(N, m)`` (batched ``numpy.linalg.eigvals``)."""
        return np.moveaxis(np.linalg.eigvals(np.moveaxis(self.a, -1, 0)), 0, -1)

    def dcgain(self) -> np.ndarray:
        """Static gain ``D - C A^-1 B`` of every member, shape ``(q, 4, m)``.

        Raises
        ------
        ValueError
            If a member has a closed-loop pole at the origin (no finite static gain).
        """
        a, b, c, d = (np.moveaxis(x, -1, 0) for x in (self.a, self.b, self.c, self.d))
        if a.shape[1] == 0:
            return self.d.copy()
        size = np.abs(np.linalg.eigvals(a))
        singular = size.min(axis=1) <= 1e-13 * np.maximum(size.max(axis=1), 1.0)
        if np.any(singular):
            bad = np.flatnonzero(singular)
            raise ValueError(f"closed loop: members {bad[:10].tolist()} have a pole at (or numerically at) "
                             f"the origin; no finite static gain")
        return np.moveaxis(d - c @ np.linalg.solve(a, b), 0, -1)

    def member(self, index: int) -> control.StateSpace:
        """Member ``index`` as a python-control ``StateSpace`` (4 inputs, ``q`` outputs).

        Parameters
        ----------
        index : int
            Member index.

        Returns
        -------
        control.StateSpace
        """
        return control.ss(self.a[..., index], self.b[..., index], self.c[..., index], self.d[..., index])


def _doublings(cache: dict, key: tuple[float, str]) -> int:
    """``k`` if the one cached step is ``key``'s step over ``2^k`` (``1 <= k <= 4``, to 1e-12
    relative: grids from ``linspace`` are) with the same hold, else 0."""
    if len(cache) != 1:
        return 0
    (dt0, hold0), = cache
    ratio = key[0] / dt0
    k = int(round(np.log2(ratio))) if ratio > 1.5 else 0
    return k if hold0 == key[1] and 1 <= k <= 4 and abs(ratio / 2.0 ** k - 1.0) <= 1e-12 else 0


def closed_loop_family(plant: object, controller: object,
                       prefilter: object | None = None) -> ClosedLoopFamily:
    """Assemble the closed loop of every plant member with a shared controller and prefilter.

    Parameters
    ----------
    plant : see :func:`as_state_space_family`
        The plant family; output row 0 is fed back.
    controller : control.LTI or zpk-like object
        SISO feedback controller ``G`` (``u = G (F r - y - n)``), realised by
        :func:`~trilayer.runtime.qft.realisation.parallel_realisation` (partial fractions when
        strictly proper with distinct poles, else the cascade of :func:`well_scaled_realisation`):
        a cascade inside a high-gain loop makes the closed-loop matrix too non-normal for its
        double-precision exponential.
    prefilter : control.LTI or zpk-like object, optional
        SISO prefilter ``F``; ``None`` means ``F = 1``.

    Returns
    -------
    ClosedLoopFamily
        Batch-last closed-loop matrices.

    Raises
    ------
    ValueError
        If the loop is ill-posed (``1 + D_G D_P = 0`` for a member).

    Examples
    --------
    >>> import control, numpy as np
    >>> from trilayer.runtime import qft
    >>> plants = [control.tf([k], [1.0, 1.0]) for k in (1.0, 2.0)]
    >>> G = qft.Controller((qft.Gain(5.0), qft.Integrator(), qft.RealZero(1.0)))
    >>> loops = qft.closed_loop_family(plants, G)
    >>> loops.a.shape, loops.output_names
    ((2, 2, 2), ('output', 'control', 'error'))
    """
    fam = as_state_space_family(plant)
    ap, bp, cp, dp = fam.batch_first()  # (m, n, n), (m, n, 1), (m, p, n), (m, p, 1)
    # the controller in parallel form: a cascade makes high-gain loops too non-normal to simulate
    ag, bg, cg, dg = parallel_realisation(controller, "controller")
    if prefilter is None:
        af, bf, cf, df = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    else:
        af, bf, cf, df = well_scaled_realisation(prefilter, "prefilter")
    m, n, ng, nf = fam.n_members, fam.n_states, ag.shape[0], af.shape[0]
    cp0, dp0 = cp[:, :1, :], dp[:, :1, :]  # controlled output, (m, 1, n) and (m, 1, 1)
    ret = 1.0 + dg[0, 0] * dp0[:, 0, 0]
    if np.any(np.abs(ret) < 1e-12):
        bad = np.flatnonzero(np.abs(ret) < 1e-12)
        raise ValueError(f"controller: the loop is ill-posed (1 + D_G D_P = 0) for members {bad[:10].tolist()}")
    inv = (1.0 / ret)[:, None, None]  # (m, 1, 1)

    def row(xp: np.ndarray | float, xg: np.ndarray | float, xf: np.ndarray | float) -> np.ndarray:
        """A (m, 1, N) row over the closed-loop state from its three parts (broadcast)."""
        parts = [np.broadcast_to(np.asarray(x, float), (m, 1, k)) for x, k in ((xp, n), (xg, ng), (xf, nf))]
        return np.concatenate(parts, axis=2)

    unit = np.eye(4)[:, None, :]  # unit[k] is the (1, 1, 4) selector of input k
    # controller output u = Ux x + Uw w (loop equation solved for u)
    ux = inv * row(-dg[0, 0] * cp0, cg[None], dg[0, 0] * cf[None])
    uw = inv * np.concatenate([np.broadcast_to(dg * df, (m, 1, 1)), -dg[0, 0] * dp0,
                               np.broadcast_to(-dg, (m, 1, 1)), np.broadcast_to(-dg, (m, 1, 1))], axis=2)
    vx, vw = ux, uw + unit[1]  # plant input u + d_i
    yx = row(cp0, 0.0, 0.0) + dp0 * vx  # plant output y = C0 x_p + D0 v + d_o
    yw = dp0 * vw + unit[2]
    ex = row(0.0, 0.0, cf[None]) - yx  # controller input F r - y - n
    ew = df[0, 0] * unit[0] - yw - unit[3]
    # rows of A and B block by block (each block broadcast to (m, rows, N) / (m, rows, 4))
    a_p = np.concatenate([ap, np.zeros((m, n, ng + nf))], axis=2) + bp * vx
    b_p = bp * vw
    a_g = np.concatenate([np.zeros((m, ng, n)), np.broadcast_to(ag, (m, ng, ng)),
                          np.zeros((m, ng, nf))], axis=2) + bg[None] * ex
    b_g = bg[None] * ew
    a_f = np.concatenate([np.zeros((m, nf, n + ng)), np.broadcast_to(af, (m, nf, nf))], axis=2)
    b_f = np.broadcast_to(bf[None] * unit[0], (m, nf, 4))
    a = np.concatenate([a_p, a_g, a_f], axis=1)
    b = np.concatenate([b_p, b_g, b_f], axis=1)
    extra_x = np.concatenate([cp[:, 1:, :], np.zeros((m, fam.n_outputs - 1, ng + nf))], axis=2) + dp[:, 1:, :] * vx
    extra_w = dp[:, 1:, :] * vw
    c = np.concatenate([yx, ux, -yx, extra_x], axis=1)
    d = np.concatenate([yw, uw, unit[0] - yw, extra_w], axis=1)
    names = ("output", "control", "error") + tuple(f"extra_{k}" for k in range(1, fam.n_outputs))
    return ClosedLoopFamily(*(np.ascontiguousarray(np.moveaxis(x, 0, -1)) for x in (a, b, c, d)),
                            output_names=names)


# ---------------------------------------------------------------------------------------------
# Frequency responses
# ---------------------------------------------------------------------------------------------


def closed_loop_magnitude(kind: str, plant_response: np.ndarray, controller_response: np.ndarray,
                          prefilter_response: np.ndarray | None = None) -> np.ndarray:
    """The closed-loop magnitude a spec of ``kind`` constrains, from frequency responses.

    Parameters
    ----------
    kind : str
        One of :data:`SPEC_KINDS` but ``"general"`` (see :meth:`GeneralSpec.value`).
    plant_response, controller_response, prefilter_response : array_like
        ``P``, ``G`` and ``F`` at the same frequencies (broadcast); ``F`` defaults to 1.

    Returns
    -------
    numpy.ndarray
        ``|T|`` (broadcast shape); ``inf`` where ``1 + L = 0``.

    Raises
    ------
    ValueError
        If a response is NaN or infinite (a pole on the imaginary axis at a checked frequency).
    """
    if kind not in SPEC_KINDS:
        raise ValueError(f"kind: expected one of {SPEC_KINDS}, got {kind!r}")
    if kind == "general":
        raise ValueError("kind: 'general' has spec-specific coefficients; use GeneralSpec.value(omega, plant, loop)")
    p = complex_array("plant_response", plant_response)
    g = complex_array("controller_response", controller_response)
    f = np.ones(1, complex) if prefilter_response is None else complex_array("prefilter_response", prefilter_response)
    try:
        np.broadcast_shapes(p.shape, g.shape, f.shape)
    except ValueError:
        raise ValueError(f"plant_response, controller_response, prefilter_response: shapes {p.shape}, "
                         f"{g.shape}, {f.shape} do not broadcast (one value per frequency, members first)") from None
    for name, x in (("plant_response", p), ("controller_response", g), ("prefilter_response", f)):
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{name}: NaN or inf (a pole on the imaginary axis at a checked frequency?)")
    loop = g * p
    formula = {"stability": lambda sens: loop * sens, "sensor_noise": lambda sens: loop * sens,
               "output_disturbance": lambda sens: sens, "input_disturbance": lambda sens: p * sens,
               "control_effort": lambda sens: g * sens, "tracking": lambda sens: f * loop * sens,
               "tracking_error": lambda sens: 1.0 - f * loop * sens,
               "reference_control_effort": lambda sens: f * g * sens}[kind]  # only the one asked for
    with np.errstate(divide="ignore", invalid="ignore"):
        value = formula(1.0 / (1.0 + loop))
    mag = np.abs(value)
    return np.where(np.isnan(mag), np.inf, mag)  # 1 + L == 0 exactly


def closed_loop_response(plant_values: Any, controller: Any, omega: Any) -> np.ndarray:
    """Complementary sensitivity ``T_i(j omega) = L_i / (1 + L_i)`` of every member, from values.

    The array counterpart of :func:`closed_loop_family` (which builds state space), for a family
    given by its frequency responses.

    Parameters
    ----------
    plant_values : array_like, complex, shape (n_members, n_omega)
        ``P_i(j omega_k)``.
    controller : Controller or control.LTI
        Feedback controller ``G``.
    omega : array_like, shape (n_omega,)
        Frequencies (rad/s).

    Returns
    -------
    numpy.ndarray
        Complex, shape (n_members, n_omega).

    Examples
    --------
    >>> import numpy as np
    >>> from trilayer.runtime import qft
    >>> G = qft.Controller((qft.Gain(2.0),))
    >>> qft.closed_loop_response(np.ones((1, 2)), G, [1.0, 2.0]).real
    array([[0.66666667, 0.66666667]])
    """
    w = check_omega(omega)
    p = complex_array("plant_values", plant_values)
    if p.ndim != 2 or p.shape[1] != w.size:
        raise ValueError(f"plant_values must have shape (n_members, {w.size}), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("plant_values must be finite (no NaN or inf)")
    g = controller.at_omega(w) if hasattr(controller, "at_omega") else lti_frequency_response(controller, w, "controller")
    loop = p * g[None, :]
    return loop / (1.0 + loop)
