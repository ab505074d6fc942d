"""State-space plant families: batched arrays, conversion from other forms, frequency responses.

Batch axes last: a family of ``m`` plants with ``n`` states and ``p`` outputs is
``A (n, n, m)``, ``B (n, 1, m)``, ``C (p, n, m)``, ``D (p, 1, m)``; output row 0 is the
controlled and measured output, rows ``1..p-1`` extra outputs (see :mod:`.families`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np

from .family_evaluator import FamilyEvaluator
from .validation import ArgumentTypeError, check_omega, real_array, short_repr

__all__ = ["StateSpaceFamily", "as_state_space_family", "family_frequency_response"]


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
