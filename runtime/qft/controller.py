"""The factored SISO controller (and prefilter) of a QFT design: a product of elements.

Every element is evaluated in its own factored form, so a controller whose polynomial
coefficients span many decades (the paper's Eq. (40) spans 10^13) is evaluated to full
precision; :meth:`Controller.to_ss` builds the well-scaled cascade of
:func:`~trilayer.runtime.qft.realisation.well_scaled_realisation`.

:class:`Controller` is a python-control citizen: ``G(s)`` evaluates at complex ``s`` (as
``sys(s)`` does), :meth:`Controller.at_omega` at ``j omega``; ``G * P``, ``P * G``, ``G + P``,
``G - P`` with a python-control LTI object ``P`` return python-control objects (``StateSpace``
when ``P`` is one, else ``TransferFunction``), so ``control.feedback(G * P, 1)`` works; a
product or sum with a number or another ``Controller`` stays a ``Controller`` where it can.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from typing import Any

import control
import numpy as np

from . import elements as _elements
from .elements import (ComplexPole, ComplexZero, Differentiator, Element, Gain, Integrator, RealPole,
                       RealZero)
from .realisation import well_scaled_realisation
from .validation import check_real, complex_array, real_array, short_repr

__all__ = ["Controller"]


# --------------------------------------------------------------------------------------------
# controller
# --------------------------------------------------------------------------------------------
def _roots_to_elements(roots: np.ndarray, *, zero: bool, tol: float = 1e-9) -> list[Element]:
    """Group the roots of a real polynomial into elements (s**k, real, complex pairs)."""
    roots = np.asarray(roots, complex)
    scale = max(1.0, float(np.max(np.abs(roots)))) if roots.size else 1.0
    at_origin = np.abs(roots) <= tol * scale
    out: list[Element] = []
    n0 = int(at_origin.sum())
    if n0:
        out.append(Differentiator(n0) if zero else Integrator(n0))
    rest = roots[~at_origin]
    is_real = np.abs(rest.imag) <= tol * np.maximum(1.0, np.abs(rest))
    for r in np.sort(rest[is_real].real):
        out.append(RealZero(-r) if zero else RealPole(-r))
    upper = rest[~is_real & (rest.imag > 0)]
    lower = rest[~is_real & (rest.imag < 0)]
    if upper.size != lower.size:
        raise ValueError("complex roots must come in conjugate pairs (real coefficients)")
    for r in upper[np.argsort(np.abs(upper))]:
        wn = float(abs(r))
        zeta = float(-r.real / wn)
        out.append(ComplexZero(wn, zeta) if zero else ComplexPole(wn, zeta))
    return out


def _plain(value: Any) -> Any:
    """A JSON number for an element parameter (numpy scalars become int or float)."""
    return int(value) if isinstance(value, (int, np.integer)) else float(value)


def _element_from_mapping(index: int, item: Any) -> Element:
    """One element of :meth:`Controller.from_json` from ``{"type": name, <fields>}``."""
    if not isinstance(item, Mapping) or "type" not in item:
        raise ValueError(f"elements[{index}] must be a mapping with a 'type', got {short_repr(item)}")
    kind = getattr(_elements, str(item["type"]), None)
    if kind is None or kind is Element or str(item["type"]) not in _elements.__all__:
        raise ValueError(f"elements[{index}]['type'] must name an element class of "
                         f"{[n for n in _elements.__all__ if n != 'Element']}, got {item['type']!r}")
    fields = {f.name for f in dataclasses.fields(kind)}
    params = {k: v for k, v in item.items() if k != "type"}
    if set(params) != fields:
        raise ValueError(f"elements[{index}] ({item['type']}) must have the fields {sorted(fields)}, "
                         f"got {sorted(params)}")
    return kind(**params)


@dataclasses.dataclass(frozen=True)
class Controller:
    """A SISO controller as a product of elements (see the module docstring for the list).

    Parameters
    ----------
    elements : sequence of elements
        ``Gain``, ``Integrator``, ``Differentiator``, ``RealZero``, ``RealPole``,
        ``ComplexZero``, ``ComplexPole``, ``LeadLag``, ``Notch``, ``SecondOrder``.
        Several ``Gain`` elements multiply. An empty controller is ``G(s) = 1``.

    Notes
    -----
    Editing returns new controllers (:meth:`add`, :meth:`remove`, :meth:`replace`). The
    frequency response is evaluated element by element in Bode form, never from expanded
    polynomial coefficients.
    """

    elements: tuple[Element, ...] = ()
    __array_priority__ = 11  # numpy defers ``array * G`` to ``G.__rmul__``, as for python-control LTI

    def __post_init__(self) -> None:
        els = tuple(self.elements)
        for i, e in enumerate(els):
            if not isinstance(e, Element):
                raise TypeError(f"elements[{i}] must be a controller element, got {e!r}")
        object.__setattr__(self, "elements", els)

    # ---- editing -------------------------------------------------------------------------
    def add(self, element: Element) -> "Controller":
        """Return a controller with ``element`` appended.

        Parameters
        ----------
        element : Element
            The element to append.

        Returns
        -------
        Controller
        """
        return Controller(self.elements + (element,))

    def remove(self, index: int) -> "Controller":
        """Return a controller without the element at ``index``.

        Parameters
        ----------
        index : int
            Position of the element (negative counts from the end).

        Returns
        -------
        Controller
        """
        self._check_index(index)
        els = list(self.elements)
        del els[index]
        return Controller(tuple(els))

    def replace(self, index: int, element: Element) -> "Controller":
        """Return a controller with the element at ``index`` replaced by ``element``.

        Parameters
        ----------
        index : int
            Position of the element (negative counts from the end).
        element : Element
            The new element.

        Returns
        -------
        Controller
        """
        self._check_index(index)
        els = list(self.elements)
        els[index] = element
        return Controller(tuple(els))

    def _check_index(self, index: int) -> None:
        if not -len(self.elements) <= index < len(self.elements):
            raise IndexError(f"index {index} out of range for {len(self.elements)} elements")

    # ---- evaluation ----------------------------------------------------------------------
    def __call__(self, s: Any) -> Any:
        """``G(s)`` at complex points ``s`` (any shape), as python-control's ``sys(s)``.

        Parameters
        ----------
        s : complex or array_like
            Points of the complex plane; use :meth:`at_omega` for ``s = j omega``.

        Returns
        -------
        complex or numpy.ndarray
            A complex scalar for a scalar ``s``, else a complex array of the shape of ``s``.

        Raises
        ------
        ValueError
            If ``s`` is a pole of the controller (e.g. ``s = 0`` with an integrator).
        """
        s_arr = complex_array("s", s)
        if not np.all(np.isfinite(s_arr)):
            raise ValueError(f"s must be finite, got {short_repr(s)}")
        out = np.ones(s_arr.shape, complex)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for e in self.elements:
                out = out * e.response(s_arr)
        if not np.all(np.isfinite(out)):
            bad = s_arr[~np.isfinite(out)]
            raise ValueError(
                f"G(s) is not finite at s = {bad[:3].tolist()} (omega = {bad.imag[:3].tolist()}): "
                "a pole of the controller lies on the evaluation points (e.g. an integrator at "
                "omega = 0)"
            )
        return complex(out) if out.ndim == 0 and np.ndim(s) == 0 and not isinstance(s, np.ndarray) else out

    def at_omega(self, omega: Any) -> np.ndarray:
        """Frequency response values ``G(j omega)``.

        Parameters
        ----------
        omega : array_like
            Angular frequencies in rad/s, any shape (finite, >= 0).

        Returns
        -------
        numpy.ndarray
            Complex array of the shape of ``omega``.
        """
        w = real_array("omega", omega, "rad/s")
        if not np.all(np.isfinite(w)):
            raise ValueError(f"omega must be finite, got {short_repr(omega)}")
        return np.asarray(self(1j * w))

    # ---- zpk view ------------------------------------------------------------------------
    @property
    def zeros(self) -> np.ndarray:
        """Zeros (complex array)."""
        z = [e.zeros() for e in self.elements]
        return np.concatenate(z) if z else np.zeros(0, complex)

    @property
    def poles(self) -> np.ndarray:
        """Poles (complex array)."""
        p = [e.poles() for e in self.elements]
        return np.concatenate(p) if p else np.zeros(0, complex)

    @property
    def gain(self) -> float:
        """Gain in the ``control.zpk`` convention: ``G = gain * prod(s - z) / prod(s - p)``."""
        return float(np.prod([e.zpk_gain() for e in self.elements])) if self.elements else 1.0

    @property
    def bode_gain(self) -> float:
        """Product of the ``Gain`` elements (the gain of the DC-normalised form)."""
        return float(np.prod([e.k for e in self.elements if isinstance(e, Gain)] or [1.0]))

    @property
    def pole_excess(self) -> int:
        """Number of poles minus number of zeros."""
        return int(self.poles.size - self.zeros.size)

    @property
    def high_frequency_gain(self) -> float:
        """``|lim_{s->inf} s**e G(s)|`` with ``e`` the pole excess (= ``|gain|``)."""
        return abs(self.gain)

    # ---- conversions ---------------------------------------------------------------------
    def to_zpk(self) -> control.TransferFunction:
        """python-control transfer function built with ``control.zpk``."""
        return control.zpk(self.zeros, self.poles, self.gain)

    def to_tf(self) -> control.TransferFunction:
        """python-control transfer function (``control.zpk`` of the zeros, poles and gain).

        Returns
        -------
        control.TransferFunction
        """
        return self.to_zpk()

    def to_ss(self) -> control.StateSpace:
        """Well-conditioned state-space realisation (python-control ``StateSpace``).

        The cascade of first- and second-order sections of
        :func:`~trilayer.runtime.qft.realisation.well_scaled_realisation`, equilibrated.

        Returns
        -------
        control.StateSpace

        Raises
        ------
        ValueError
            If the controller is improper (more zeros than poles).
        """
        return control.ss(*well_scaled_realisation(self, "controller"))

    # ---- python-control arithmetic -------------------------------------------------------
    def _as_lti(self, other: Any) -> control.LTI:
        return self.to_ss() if isinstance(other, control.StateSpace) else self.to_tf()

    def __mul__(self, other: Any) -> Any:
        if isinstance(other, Controller):
            return Controller(self.elements + other.elements)
        if isinstance(other, (int, float, np.integer, np.floating)) and not isinstance(other, bool):
            return self.add(Gain(float(other)))
        if isinstance(other, control.LTI):
            return self._as_lti(other) * other
        return NotImplemented

    def __rmul__(self, other: Any) -> Any:
        if isinstance(other, control.LTI):
            return other * self._as_lti(other)
        return self.__mul__(other)

    def __add__(self, other: Any) -> Any:
        if isinstance(other, control.LTI):
            return self._as_lti(other) + other
        if isinstance(other, (Controller, int, float, np.integer, np.floating)) and not isinstance(other, bool):
            return self.to_tf() + (other.to_tf() if isinstance(other, Controller) else other)
        return NotImplemented

    def __radd__(self, other: Any) -> Any:
        if isinstance(other, control.LTI):
            return other + self._as_lti(other)
        return self.__add__(other)

    def __sub__(self, other: Any) -> Any:
        return self.__add__(-1.0 * other)

    def __rsub__(self, other: Any) -> Any:
        return (-1.0 * self).__add__(other)

    def __neg__(self) -> "Controller":
        return self.add(Gain(-1.0))

    def feedback(self, other: Any = 1, sign: int = -1) -> control.LTI:
        """Feedback interconnection as python-control's ``sys.feedback`` (``control.feedback(G, H)``).

        Parameters
        ----------
        other : control.LTI, Controller or float
            Feedback path ``H`` (default 1).
        sign : int
            -1 for negative feedback (default), +1 for positive.

        Returns
        -------
        control.LTI
            ``G / (1 - sign G H)`` as a python-control object.
        """
        if isinstance(other, Controller):
            other = other.to_tf()
        return self._as_lti(other).feedback(other, sign)

    @classmethod
    def from_zpk(cls, zeros: Any, poles: Any, gain: float) -> "Controller":
        """Controller from zeros, poles and gain in the ``control.zpk`` convention.

        Parameters
        ----------
        zeros, poles : array_like
            Complex roots (conjugate pairs complete), finite.
        gain : float
            ``k`` of ``G = k prod(s - z) / prod(s - p)``, nonzero.

        Returns
        -------
        Controller
        """
        z = np.atleast_1d(np.asarray(zeros, complex))
        p = np.atleast_1d(np.asarray(poles, complex))
        k = check_real("gain", gain, nonzero=True)
        if not (np.all(np.isfinite(z)) and np.all(np.isfinite(p))):
            raise ValueError("zeros and poles must be finite")
        els = _roots_to_elements(z, zero=True) + _roots_to_elements(p, zero=False)
        # Bode gain = k * prod(zpk factors of the elements)^-1
        bode = k / np.prod([e.zpk_gain() for e in els] or [1.0])
        return cls((Gain(float(np.real(bode))),) + tuple(els))

    @classmethod
    def from_tf(cls, num: Any, den: Any = None) -> "Controller":
        """Controller from descending polynomial coefficients (or a SISO ``control`` LTI).

        Parameters
        ----------
        num : array_like or control.LTI
            Descending numerator coefficients, or a python-control SISO system.
        den : array_like, optional
            Descending denominator coefficients; must be omitted (``None``) when ``num`` is a
            python-control system.

        Returns
        -------
        Controller
        """
        if isinstance(num, control.LTI):
            if den is not None:
                raise ValueError("den must be None when num is a python-control system")
            if num.ninputs != 1 or num.noutputs != 1:
                raise ValueError(f"system must be SISO, got {num.noutputs}x{num.ninputs}")
            tf = control.tf(num)
            n, d = np.asarray(tf.num[0][0], float), np.asarray(tf.den[0][0], float)
        else:
            if den is None:
                raise ValueError("den: required when num is a coefficient array, got None")
            n = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
            d = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
        if n.size == 0 or d.size == 0:
            raise ValueError("num and den must have a nonzero coefficient")
        if not (np.all(np.isfinite(n)) and np.all(np.isfinite(d))):
            raise ValueError("num and den must be finite")
        return cls.from_zpk(np.roots(n), np.roots(d), n[0] / d[0])

    # ---- JSON ----------------------------------------------------------------------------
    def zpk_dict(self) -> dict[str, Any]:
        """``{"zeros": [[re, im], ...], "poles": [...], "gain": k}``: the ``control.zpk`` form
        a ``design.json`` stores (plain floats).

        Returns
        -------
        dict
        """
        return {"zeros": [[float(z.real), float(z.imag)] for z in self.zeros],
                "poles": [[float(p.real), float(p.imag)] for p in self.poles], "gain": float(self.gain)}

    def to_json(self) -> str:
        """The controller as JSON text that :meth:`from_json` loads back exactly.

        ``{"format": "trilayer.qft.Controller", "elements": [{"type": "Gain", "k": ...},
        {"type": "RealPole", "omega": ...}, ...], "zeros": [[re, im], ...], "poles": [...],
        "gain": k}``: the elements with their parameters (the exact form), then the zeros,
        poles and ``control.zpk`` gain (the ``design.json`` form, for other tools).

        Returns
        -------
        str
        """
        doc = {"format": "trilayer.qft.Controller",
               "elements": [{"type": type(e).__name__,
                             **{f.name: _plain(getattr(e, f.name)) for f in dataclasses.fields(e)}}
                            for e in self.elements],
               **self.zpk_dict()}
        return json.dumps(doc, allow_nan=False)

    @classmethod
    def from_json(cls, document: Any) -> "Controller":
        """Controller from :meth:`to_json` text, or from a ``design.json`` controller mapping.

        Parameters
        ----------
        document : str, bytes or mapping
            JSON text or its parsed mapping. With an ``"elements"`` list (each
            ``{"type": <element class name>, <its parameters>}``) the elements are rebuilt
            exactly; otherwise ``"zeros"`` and ``"poles"`` (``[re, im]`` pairs) and ``"gain"``
            (``control.zpk`` convention, as ``design.json`` stores them) go to :meth:`from_zpk`.

        Returns
        -------
        Controller

        Raises
        ------
        ValueError
            If the text is not JSON or an element or field is unknown or invalid.
        TypeError
            If ``document`` is not text or a mapping.
        """
        if isinstance(document, (str, bytes, bytearray)):
            try:
                document = json.loads(document)
            except ValueError as error:
                raise ValueError(f"document: not JSON ({error})") from None
        if not isinstance(document, Mapping):
            raise TypeError(f"document must be JSON text or a mapping, got {type(document).__name__}")
        if "elements" in document:
            items = document["elements"]
            if not isinstance(items, list):
                raise ValueError(f"document['elements'] must be a list, got {short_repr(items)}")
            return cls(tuple(_element_from_mapping(i, item) for i, item in enumerate(items)))
        missing = [k for k in ("zeros", "poles", "gain") if k not in document]
        if missing:
            raise ValueError(f"document must hold 'elements' or 'zeros', 'poles' and 'gain'; missing {missing}")
        roots = {}
        for key in ("zeros", "poles"):
            try:
                arr = np.asarray(document[key], dtype=float)
            except (TypeError, ValueError):
                arr = np.zeros((0,))[None]  # not numbers: refused below
            if arr.size == 0 and arr.ndim == 1:
                arr = arr.reshape(0, 2)  # [] : no roots
            if arr.ndim != 2 or arr.shape[1] != 2:
                raise ValueError(f"document[{key!r}] must be a list of [re, im] pairs, got {short_repr(document[key])}")
            roots[key] = arr[:, 0] + 1j * arr[:, 1]
        return cls.from_zpk(roots["zeros"], roots["poles"], document["gain"])

    def __repr__(self) -> str:
        return ("Controller((" + ", ".join(repr(e) for e in self.elements) + ("," if len(self.elements) == 1 else "")
                + f"))  # zpk gain={self.gain:.6g}, bode_gain={self.bode_gain:.6g}")
