# Over 600 lines because: the batched evaluator of a family is half of it and serves only families.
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

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np

from .discretisation import discretise
from .realisation import well_scaled_realisation
from .specs import SPEC_KINDS
from .validation import ArgumentTypeError, check_omega, complex_array, lti_frequency_response, real_array, short_repr

__all__ = [
    "INPUT_NAMES",
    "StateSpaceFamily",
    "ClosedLoopFamily",
    "FamilyEvaluator",
    "as_state_space_family",
    "closed_loop_family",
    "closed_loop_response",
    "closed_loop_magnitude",
    "family_frequency_response",
]

#: Exogenous inputs of the closed loop, in the order of the columns of ``ClosedLoopFamily.b``.
INPUT_NAMES: tuple[str, ...] = ("reference", "input_disturbance", "output_disturbance", "sensor_noise")

# ---------------------------------------------------------------------------------------------
# Plant family
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StateSpaceFamily:
    """A family of ``m`` continuous-time SISO plants with the same state dimension.

    Attributes
    ----------
    a : numpy.ndarray
        State matrices, shape ``(n, n, m)``.
    b : numpy.ndarray
        Input matrices, shape ``(n, 1, m)``.
    c : numpy.ndarray
        Output matrices, shape ``(p, n, m)``; row 0 is the controlled output, further rows are
        extra outputs that are reported but not fed back.
    d : numpy.ndarray
        Feedthrough, shape ``(p, 1, m)``.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    _evaluators: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("a", "b", "c", "d"):
            value = getattr(self, name)
            if isinstance(value, (str, bytes)) or np.iscomplexobj(value):
                raise ArgumentTypeError(f"StateSpaceFamily.{name}: expected real numbers, got "
                                        f"{short_repr(value)}")
            value = np.asarray(value)
            if value.ndim != 3:
                raise ValueError(f"StateSpaceFamily.{name}: expected a 3-D array (rows, cols, n_members), "
                                 f"got shape {value.shape}")
            if not np.issubdtype(value.dtype, np.number) or np.iscomplexobj(value):
                raise ValueError(f"StateSpaceFamily.{name}: expected real numbers, got dtype {value.dtype}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"StateSpaceFamily.{name}: contains NaN or inf")
            object.__setattr__(self, name, np.array(value, dtype=float))
        n, m = self.a.shape[0], self.a.shape[2]
        expected = {"a": (n, n, m), "b": (n, 1, m), "c": (self.c.shape[0], n, m), "d": (self.c.shape[0], 1, m)}
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"StateSpaceFamily.{name}: expected shape {shape} (single input, "
                                 f"{n} states, {m} members), got {getattr(self, name).shape}")
        if m < 1 or self.c.shape[0] < 1:
            raise ValueError(f"StateSpaceFamily: need at least one member and one output, got "
                             f"{m} members and {self.c.shape[0]} outputs")

    @property
    def n_members(self) -> int:
        """Number of plants in the family."""
        return self.a.shape[2]

    @property
    def n_states(self) -> int:
        """State dimension shared by all members."""
        return self.a.shape[0]

    @property
    def n_outputs(self) -> int:
        """Number of outputs (1 controlled output plus the extra outputs)."""
        return self.c.shape[0]

    def batch_first(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Views of ``(a, b, c, d)`` with the member axis first, e.g. ``a`` as ``(m, n, n)``."""
        return tuple(np.moveaxis(x, -1, 0) for x in (self.a, self.b, self.c, self.d))

    def evaluator(self, output: int = 0) -> "FamilyEvaluator":
        """The :class:`FamilyEvaluator` of ``output``, built once per family and output (its
        batched eigen-decomposition is shared by every check of the same family).

        Parameters
        ----------
        output : int
            Output row (0: the controlled output).

        Returns
        -------
        FamilyEvaluator
        """
        if not (isinstance(output, (int, np.integer)) and 0 <= output < self.n_outputs):
            raise ValueError(f"output: expected an integer 0 <= output < {self.n_outputs}, got {output!r}")
        if int(output) not in self._evaluators:
            self._evaluators[int(output)] = FamilyEvaluator(self, int(output))
        return self._evaluators[int(output)]

    def member(self, index: int) -> control.StateSpace:
        """Member ``index`` as a python-control ``StateSpace`` (all outputs).

        Parameters
        ----------
        index : int
            Member index.

        Returns
        -------
        control.StateSpace
        """
        return control.ss(self.a[..., index], self.b[..., index], self.c[..., index], self.d[..., index])


def as_state_space_family(plant: object) -> StateSpaceFamily:
    """Convert a plant family description into a :class:`StateSpaceFamily`.

    Parameters
    ----------
    plant : StateSpaceFamily, tuple of arrays, python-control LTI or sequence of LTI
        * a :class:`StateSpaceFamily` (returned as is);
        * a tuple ``(A, B, C, D)`` with batch axes last, ``A (n, n, m)``, ``B (n, 1, m)``,
          ``C (p, n, m)``, ``D (p, 1, m)``; 2-D entries are shared by all members;
        * one python-control SISO-input LTI object (a family of one);
        * a sequence of python-control LTI objects with one input and the same number of states
          and outputs (converted once, at the boundary);
        * an object with a ``to_statespace_arrays()`` method returning the tuple ``(A, B, C, D)``
          with batch axes last, as above (:class:`trilayer.runtime.model.plant.PlantFamily`).

    Returns
    -------
    StateSpaceFamily
        The family with batch axes last.
    """
    if isinstance(plant, StateSpaceFamily):
        return plant
    cache = getattr(plant, "_state_space_cache", None)  # PlantFamily: converted once per family
    if isinstance(cache, dict) and callable(getattr(plant, "to_statespace_arrays", None)):
        if "family" not in cache:
            cache["family"] = as_state_space_family(tuple(plant.to_statespace_arrays()))
        return cache["family"]
    if callable(getattr(plant, "to_statespace_arrays", None)):
        # trilayer.runtime.model.plant.PlantFamily: batch last (n, n, m), (n, 1, m), (p, n, m), (p, 1, m)
        plant = tuple(plant.to_statespace_arrays())
    if isinstance(plant, control.LTI):
        plant = [plant]
    if isinstance(plant, tuple) and len(plant) == 4 and not isinstance(plant[0], control.LTI):
        arrays = [real_array(f"plant: {name}", x) for name, x in zip("ABCD", plant)]
        for name, x in zip("ABCD", arrays):
            if x.ndim not in (2, 3):
                raise ValueError(f"plant: {name} must be 2-D (shared) or 3-D (batch last), got shape {x.shape}")
        sizes = {x.shape[2] for x in arrays if x.ndim == 3}
        if len(sizes) > 1:
            raise ValueError(f"plant: A, B, C, D have different numbers of members {sorted(sizes)}")
        m = sizes.pop() if sizes else 1
        arrays = [x if x.ndim == 3 else np.repeat(x[..., None], m, axis=2) for x in arrays]
        return StateSpaceFamily(*arrays)
    if isinstance(plant, Sequence) and len(plant) > 0 and all(isinstance(p, control.LTI) for p in plant):
        members = []
        for i, p in enumerate(plant):
            if p.isdtime(strict=True):
                raise ValueError(f"plant[{i}]: expected a continuous-time system, got dt={p.dt}")
            if p.ninputs != 1:
                raise ValueError(f"plant[{i}]: expected one input, got {p.ninputs}")
            s = control.ss(p)
            members.append((s.A, s.B, s.C, s.D))
        shapes = {tuple(x.shape for x in mem) for mem in members}
        if len(shapes) > 1:
            raise ValueError(f"plant: members have different state or output dimensions {sorted(shapes)}")
        return StateSpaceFamily(*(np.stack([mem[k] for mem in members], axis=-1) for k in range(4)))
    raise TypeError(f"plant: expected a StateSpaceFamily, a tuple (A, B, C, D) of arrays, a python-control "
                    f"LTI object or a non-empty list of them, got {type(plant).__name__}")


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
        disturbances, ...) reuse one batched matrix exponential.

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
            self._discretised.clear()  # keep one grid: the arrays are m * N * N each
            self._discretised[key] = discretise(a, b, dt, hold)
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


def closed_loop_family(plant: object, controller: object,
                       prefilter: object | None = None) -> ClosedLoopFamily:
    """Assemble the closed loop of every plant member with a shared controller and prefilter.

    Parameters
    ----------
    plant : see :func:`as_state_space_family`
        The plant family; output row 0 is fed back.
    controller : control.LTI or zpk-like object
        SISO feedback controller ``G`` (``u = G (F r - y - n)``); see
        :func:`well_scaled_realisation`.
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
    ag, bg, cg, dg = well_scaled_realisation(controller, "controller")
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
class FamilyEvaluator:
    """``P_i(s)`` of every member at member-specific points: modal sums, checked, else solved.

    The fast path is the partial-fraction sum ``P_i(s) = sum_k r_ik / (s - lambda_ik) + D_i``
    from one batched eigen-decomposition.  It loses accuracy where the terms cancel (well above
    the poles of a plant with relative degree > 1, the sum of ``r_k/s`` terms is ``O(1/s^d)``),
    and for members with ill-conditioned eigenvectors.  Its rounding error is bounded by
    ``eps cond(V) sum_k |r_k/(s - lambda_k)|``; every point where that bound exceeds
    ``1e-11 |P|`` is recomputed by a direct solve of ``(sI - A) x = B`` (batched over the
    selected points, block by block: see ``blocks``), so every value is accurate to about
    1e-11 relative.

    Parameters
    ----------
    family : StateSpaceFamily
        The plant family.
    output : int
        Output row evaluated (0: the controlled output).
    """

    _RTOL = 1e-11
    _CHUNK = 2_000_000  # complex elements per temporary array

    def __init__(self, family: StateSpaceFamily, output: int = 0) -> None:
        a, b, c, d = family.batch_first()
        self.a, self.b, self.c = a, b[:, :, 0], c[:, output, :]
        self.d = d[:, output, 0]
        m, n = a.shape[0], a.shape[1]
        self.lam = np.zeros((m, n), complex)
        self.res = np.zeros((m, n), complex)
        self.cond = np.full(m, np.inf)
        if n == 0:
            return
        lam, vec = np.linalg.eig(a)
        cond = np.linalg.cond(vec)
        good = np.isfinite(cond) & (cond < 1e8)
        self.lam = lam.astype(complex)  # eig returns a real array when every eigenvalue is real
        self.cond = np.where(good, cond, np.inf)
        if np.any(good):
            wb = np.linalg.solve(vec[good], self.b[good].astype(complex)[..., None])[..., 0]
            cv = np.einsum("mn,mnk->mk", self.c[good], vec[good])
            self.res[good] = cv * wb

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        """Responses at ``j omega``.

        Parameters
        ----------
        omega : numpy.ndarray
            ``(n_omega,)`` (shared by all members) or ``(m, k)`` (member-specific), rad/s.

        Returns
        -------
        numpy.ndarray
            Complex ``(m, n_omega)`` or ``(m, k)``.
        """
        omega = np.asarray(omega, dtype=float)
        m, n = self.a.shape[0], self.a.shape[1]
        s = 1j * (np.broadcast_to(omega, (m,) + omega.shape[-1:]) if omega.ndim == 1 else omega)
        out = np.empty(s.shape, complex)
        bound = np.empty(s.shape)
        seen = np.any(self.res != 0, axis=0)  # modes with a zero residue in every member add 0
        res, lam = self.res[:, seen], self.lam[:, seen]
        step = max(1, self._CHUNK // max(1, m * n))
        for start in range(0, s.shape[1], step):  # chunks of frequencies, all members at once
            sk = s[:, start:start + step]
            with np.errstate(divide="ignore", invalid="ignore"):
                terms = res[:, :, None] / (sk[:, None, :] - lam[:, :, None])
            out[:, start:start + step] = terms.sum(axis=1) + self.d[:, None]
            bound[:, start:start + step] = np.abs(terms).sum(axis=1)
        eps = np.finfo(float).eps
        with np.errstate(invalid="ignore", over="ignore"):
            suspect = ~(eps * self.cond[:, None] * bound <= self._RTOL * np.abs(out))
        if n and np.any(suspect):
            rows, cols = np.nonzero(suspect)
            per = max(1, self._CHUNK // (4 * n))  # x (per, n) and the small per-block gathers
            for start in range(0, rows.size, per):  # the selected points, batched
                r, k = rows[start:start + per], cols[start:start + per]
                x = self._solve(r, s[r, k])
                out[r, k] = np.einsum("pn,pn->p", self.c[r], x) + self.d[r]
        return out

    @property
    def blocks(self) -> list[np.ndarray]:
        """State index sets of the diagonal blocks of ``A`` in block-triangular order.

        The strongly connected components of the sparsity pattern shared by all members, sorted
        topologically: ``(sI - A) x = B`` is then solved block by block, each block depending
        only on earlier ones.  A dense ``A`` is one block (a plain solve); a modal plant such as
        the actuator's (admittance block driving 2x2 beam-mode blocks) splits into blocks of
        size 1 to 3, so a point costs O(nnz) instead of O(n^3).
        """
        if getattr(self, "_blocks", None) is None:
            self._blocks = _triangular_blocks(self.a)
        return self._blocks

    @property
    def _block_data(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """Per block the output depends on, for all members: its states, the earlier states it
        reads, its diagonal block ``(m, k, k)``, its coupling to those states ``(m, k, c)`` and
        its ``B`` rows (the states of the other blocks stay 0: ``C`` is 0 there)."""
        if getattr(self, "_blocks_data", None) is None:
            pattern = np.any(self.a != 0, axis=0)
            needed = np.any(self.c != 0, axis=0)  # states the output sees, directly or not
            data = []
            for blk in self.blocks[::-1]:  # later blocks first: they name what earlier ones feed
                if not np.any(needed[blk]):
                    continue  # e.g. the actuator current's states for the displacement output
                inside = np.zeros(pattern.shape[0], bool)
                inside[blk] = True
                deps = np.flatnonzero(np.any(pattern[blk], axis=0) & ~inside)
                needed[deps] = True
                data.append((blk, deps, self.a[:, blk[:, None], blk[None, :]],
                             self.a[:, blk[:, None], deps[None, :]], self.b[:, blk]))
            self._blocks_data = data[::-1]
        return self._blocks_data

    def _solve(self, r: np.ndarray, s: np.ndarray) -> np.ndarray:
        """``x = (s_p I - A_{r_p})^-1 B_{r_p}`` for points ``p`` (members ``r``, points ``s``)."""
        x = np.zeros((r.size, self.a.shape[1]), complex)
        for blk, deps, diag_all, coup_all, b_all in self._block_data:
            rhs = b_all[r].astype(complex)
            if deps.size:  # earlier blocks only (the shared pattern's nonzero columns)
                rhs += np.einsum("pkc,pc->pk", coup_all[r], x[:, deps])
            diag = diag_all[r]
            if blk.size == 1:
                with np.errstate(divide="ignore", invalid="ignore"):
                    x[:, blk] = rhs / (s[:, None] - diag[:, :, 0])
            elif blk.size == 2:  # closed form keeps the many 2x2 mode blocks cheap
                m11, m12 = s - diag[:, 0, 0], -diag[:, 0, 1]
                m21, m22 = -diag[:, 1, 0], s - diag[:, 1, 1]
                det = m11 * m22 - m12 * m21
                with np.errstate(divide="ignore", invalid="ignore"):
                    x[:, blk[0]] = (m22 * rhs[:, 0] - m12 * rhs[:, 1]) / det
                    x[:, blk[1]] = (m11 * rhs[:, 1] - m21 * rhs[:, 0]) / det
            else:
                mat = s[:, None, None] * np.eye(blk.size) - diag
                try:
                    x[:, blk] = np.linalg.solve(mat, rhs[:, :, None])[..., 0]
                except np.linalg.LinAlgError:  # s is a pole: report inf, callers raise on it
                    x[:, blk] = np.inf
        return x


def _triangular_blocks(a: np.ndarray) -> list[np.ndarray]:
    """Strongly connected components of the shared sparsity of ``a (m, n, n)``, ordered so that
    block ``i`` only needs the solution of blocks before it."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    pattern = np.any(a != 0, axis=0)
    n = pattern.shape[0]
    n_comp, labels = connected_components(csr_matrix(pattern | np.eye(n, dtype=bool)), directed=True,
                                          connection="strong")
    needs = [set() for _ in range(n_comp)]  # component -> components it reads from
    for i, j in zip(*np.nonzero(pattern)):
        if labels[i] != labels[j]:
            needs[labels[i]].add(labels[j])
    order, done = [], set()
    while len(order) < n_comp:  # Kahn's algorithm on the condensation (a DAG)
        ready = [c for c in range(n_comp) if c not in done and needs[c] <= done]
        order.extend(ready)
        done.update(ready)
    return [np.flatnonzero(labels == c) for c in order]


def family_frequency_response(plant: Any, omega: np.ndarray, output: int = 0) -> np.ndarray:
    """Frequency responses of every member of a plant family.

    Parameters
    ----------
    plant : see :func:`trilayer.runtime.qft.families.as_state_space_family`
        Plant family (batch axes last).
    omega : array_like
        Frequencies (rad/s), shape ``(n_omega,)``.
    output : int
        Output row (0: the controlled output).

    Returns
    -------
    numpy.ndarray
        Complex ``(n_members, n_omega)``.
    """
    fam = as_state_space_family(plant)
    if not (0 <= output < fam.n_outputs):
        raise ValueError(f"output: expected 0 <= output < {fam.n_outputs}, got {output}")
    return fam.evaluator(output)(check_omega(omega))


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
