"""Interactive loop shaping in the browser: one self-contained HTML page (no server, no network).

The page shows the Nichols chart with the QFT bounds (as curves: solid the upper part, dashed
the lower part of each bound, one colour per design frequency, labelled at the curve), the
nominal loop ``L0 = G P0`` with the design frequencies marked, and the controller's elements as
handles to drag (gain, real and complex poles and zeros; elements are added and deleted with
buttons or keys). While dragging, the page recomputes the loop, the bound violation at every
design frequency and the min/max over the family of the spec'd closed-loop magnitudes
(``|L/(1+L)|``, ``|1/(1+L)|``, ``|P/(1+L)|``, ``|G/(1+L)|``, ``|F L/(1+L)|``, and the general
``|(A + B L)/(C + D L)|`` of a :class:`~trilayer.runtime.qft.specs.GeneralSpec`). "Export" gives the
controller as JSON that :meth:`Controller.from_json <trilayer.runtime.qft.controller.Controller.from_json>`
loads and as a python-control ``control.zpk`` expression.

Division of labour: everything QFT (templates, bounds, specs) is computed here in Python; the
page gets the bounds (their exact allowed intervals per grid phase, and their curves), the plant
responses of the members on a frequency grid and the nominal plant at the grid and the design
frequencies. The JavaScript evaluates the controller exactly as :class:`Controller` does: the
same elements (``Gain``, ``Integrator``, ``Differentiator``, ``RealZero``, ``RealPole``,
``ComplexZero``, ``ComplexPole``) with the same parameters and the same Bode-form factors,
multiplied in element order. The violation is :meth:`Bound.violation_db
<trilayer.runtime.qft.horowitz.Bound.violation_db>` of the bound's intervals on its phase grid
(a ``Bound`` without its closed form: exact at grid phases, between two the larger of their
distances). Python's bounds also carry the closed form, exact at any phase; between grid phases
the two can differ (measured on the paper's problem with Eq. (40), 2 deg grid: the same 39 of
120 design frequencies violated, the amounts up to 1.2 dB apart), so check the exported
controller in Python (``Bound.violation_db``, ``check_design``). ``LeadLag``, ``Notch`` and
``SecondOrder`` elements are split into their real or complex zero and pole (same response) and
the gains merged into one leading ``Gain`` (:func:`editable_controller`).

Drag rules (also on the page): a pole or zero handle sits on the loop at its frequency;
dragging it right or left moves its frequency up or down by one decade per
:data:`SHAPING_PX_PER_DECADE` pixels (from where the drag began); dragging a complex pair up or down
multiplies its damping ratio by ten per :data:`SHAPING_PX_PER_DECADE` pixels (up: more damping). The
gain handle moves the loop with the pointer (vertical drag, in the chart's dB). Keys on a
focused handle: arrows move it (5 px steps, Shift 0.5 px), ``+``/``-`` change the gain by 1 dB,
``Delete`` removes the element.

Numbers are passed to the page as base-64 little-endian float64 arrays, so the page computes
with the same binary values as Python.

This module returns the page as text (:func:`shaping_page_html`; the QFT room writes no files);
:func:`trilayer.runtime.paper.shaping.write_shaping_page` writes it whole or not at all, and
``trilayer shape`` writes it for the actuator, a ``design.json`` or a gallery problem.
"""

from __future__ import annotations

import base64
import html
import importlib.resources
import json
import re
from collections.abc import Sequence
from typing import Any

import numpy as np

from .controller import Controller
from .elements import (ComplexPole, ComplexZero, Differentiator, Gain, Integrator, LeadLag, Notch, RealPole,
                       RealZero, SecondOrder)
from .horowitz import Bound, BoundSet
from .specs import FORMULA, ClosedLoopSpec, GeneralSpec, TrackingSpec
from .validation import check_omega, complex_array, nominal_response, short_repr

__all__ = ["SHAPING_PX_PER_DECADE", "editable_controller", "bound_curves", "shaping_page_data",
           "shaping_page_html"]

#: Pixels of drag per decade of an element's frequency (and per factor 10 of a damping ratio).
SHAPING_PX_PER_DECADE = 100.0

_EDITABLE = (Gain, Integrator, Differentiator, RealZero, RealPole, ComplexZero, ComplexPole)
#: Closed-loop function of each spec kind, as the page evaluates it.
_FUNCTION = {"stability": "T", "sensor_noise": "T", "output_disturbance": "S", "input_disturbance": "PS",
             "control_effort": "GS", "tracking": "FT"}


def editable_controller(controller: Controller) -> Controller:
    """The controller in the page's element set: one leading ``Gain``, then the other elements.

    ``LeadLag`` becomes ``RealZero`` and ``RealPole``; ``Notch`` and ``SecondOrder`` become
    ``ComplexZero`` and ``ComplexPole``; all ``Gain`` elements are multiplied into one (a
    ``Gain(1)`` when there is none). The frequency response is unchanged (up to rounding).

    Parameters
    ----------
    controller : Controller
        Any controller.

    Returns
    -------
    Controller
        Elements ``Gain`` first, then ``Integrator``, ``Differentiator``, ``RealZero``,
        ``RealPole``, ``ComplexZero``, ``ComplexPole`` in the original order.
    """
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a Controller, got {type(controller).__name__}")
    k = 1.0
    rest: list[Any] = []
    for e in controller.elements:
        if isinstance(e, Gain):
            k *= e.k
        elif isinstance(e, LeadLag):
            rest += [RealZero(e.omega_zero), RealPole(e.omega_pole)]
        elif isinstance(e, Notch):
            rest += [ComplexZero(e.omega_n, e.zeta_zero), ComplexPole(e.omega_n, e.zeta_pole)]
        elif isinstance(e, SecondOrder):
            rest += [ComplexZero(e.omega_zero, e.zeta_zero), ComplexPole(e.omega_pole, e.zeta_pole)]
        elif isinstance(e, _EDITABLE):
            rest.append(e)
        else:  # pragma: no cover - every element class is handled above
            raise TypeError(f"controller: element {e!r} has no form on the shaping page")
    return Controller((Gain(k), *rest))


def bound_curves(bound: Bound) -> list[dict[str, Any]]:
    """The edges of a bound as polylines on the Nichols chart.

    At each grid phase the finite lower ends of the allowed intervals are the upper parts of
    the bound (the loop may lie on or above them: ``"solid": True``), the finite upper ends the
    lower parts (``"solid": False``). The k-th edge of a kind is joined to the k-th edge at the
    next phase when both phases have the same number of edges of that kind; elsewhere the
    polyline breaks.

    Parameters
    ----------
    bound : Bound
        A bound (e.g. ``BoundSet.combined[k]``).

    Returns
    -------
    list of dict
        ``{"solid": bool, "phase": [deg, ...], "mag": [dB, ...]}`` per polyline (at least two points).
    """
    if not isinstance(bound, Bound):
        raise TypeError(f"bound must be a Bound, got {type(bound).__name__}")
    iv = bound.intervals
    valid = iv[..., 0] < iv[..., 1]
    out: list[dict[str, Any]] = []
    for column, solid in ((0, True), (1, False)):
        edge = np.where(valid & np.isfinite(iv[..., column]), iv[..., column], np.nan)
        edge = np.sort(edge, axis=-1)  # NaN last
        count = np.sum(np.isfinite(edge), axis=-1)
        joined = count[1:] == count[:-1]
        for j in range(edge.shape[1]):
            present = np.isfinite(edge[:, j])
            link = joined & present[1:] & present[:-1]  # phase k-1 joined to phase k
            for run in np.split(np.arange(edge.shape[0]), np.flatnonzero(~link) + 1):
                if run.size >= 2:
                    out.append({"solid": solid, "phase": bound.phases_deg[run].tolist(),
                                "mag": np.round(edge[run, j], 4).tolist()})
    return out


def _b64(x: Any) -> str:
    return base64.b64encode(np.ascontiguousarray(x, dtype="<f8").tobytes()).decode("ascii")


def _c64(x: np.ndarray) -> dict[str, str]:
    return {"re": _b64(x.real), "im": _b64(x.imag)}


def _db(x: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(x)


def _coefficients(spec: GeneralSpec, omega: np.ndarray, plants: np.ndarray) -> dict[str, Any]:
    """``A, B, C, D`` of a general spec on the grid: one row when it is the same for every member."""
    out: dict[str, Any] = {}
    for name, value in zip("abcd", spec.coefficients(omega[None, :], plants)):
        full = np.broadcast_to(value, plants.shape)
        same = bool(np.all(full == full[:1]))
        out[name] = {"rows": 1 if same else int(plants.shape[0]), **_c64(full[0] if same else full)}
    return out


def _functions(specs: Sequence[Any], prefilter: Controller | None, omega: np.ndarray, plants: np.ndarray,
               plant_unit: str, controller_unit: str) -> list[dict[str, Any]]:
    """One closed-loop panel per spec kind, one per general spec (weights in dB on ``omega``, NaN
    outside the band)."""
    unit = {"T": "", "S": "", "PS": plant_unit, "GS": controller_unit, "FT": ""}
    panels: dict[str, dict[str, Any]] = {}
    for i, spec in enumerate(specs):
        if not isinstance(spec, (ClosedLoopSpec, TrackingSpec, GeneralSpec)):
            raise TypeError(f"specs[{i}] must be a ClosedLoopSpec, TrackingSpec or GeneralSpec, "
                            f"got {type(spec).__name__}")
        if isinstance(spec, GeneralSpec):
            panels[f"general-{i}"] = {"key": "general", "formula": FORMULA[spec.kind], "unit": "",
                                      "labels": [spec.label], "coefficients": _coefficients(spec, omega, plants),
                                      "limits": [{"label": f"W ({spec.label})",
                                                  "db": _b64(np.where(spec.active(omega), _db(spec.weight(omega)),
                                                                      np.nan))}]}
            continue
        key = _FUNCTION[spec.kind]
        if key == "FT" and prefilter is None:
            continue  # tracking needs F: without one the page shows |T| only
        panel = panels.setdefault(key, {"key": key, "formula": FORMULA[spec.kind], "unit": unit[key],
                                        "labels": [], "limits": []})
        panel["labels"].append(spec.label)
        active = spec.active(omega)
        if isinstance(spec, TrackingSpec):
            for name, values in (("B_U", spec.upper_magnitude(omega)), ("B_L", spec.lower_magnitude(omega))):
                panel["limits"].append({"label": f"{name} ({spec.label})", "db": _b64(np.where(active, _db(values), np.nan))})
        else:
            panel["limits"].append({"label": f"W ({spec.label})", "db": _b64(np.where(active, _db(spec.weight(omega)), np.nan))})
    if not panels:
        panels["T"] = {"key": "T", "formula": FORMULA["stability"], "unit": "", "labels": [], "limits": []}
    if "FT" in panels:
        panels["FT"]["prefilter"] = _c64(prefilter.at_omega(omega))
    return list(panels.values())


def _default_shown(design_omega: np.ndarray, count: int = 8) -> list[int]:
    """Indices of about ``count`` design frequencies spread evenly in log frequency."""
    if design_omega.size <= count:
        return list(range(design_omega.size))
    targets = np.linspace(np.log(design_omega[0]), np.log(design_omega[-1]), count)
    return sorted({int(np.argmin(np.abs(np.log(design_omega) - t))) for t in targets})


def shaping_page_data(plants: Any, omega: Any, bounds: BoundSet, controller: Controller, *, nominal: Any,
                      specs: Sequence[Any] = (), prefilter: Controller | None = None,
                      title: str = "QFT loop shaping", plant_unit: str = "",
                      controller_unit: str = "") -> dict[str, Any]:
    """The data the shaping page embeds (a JSON-ready mapping); see :func:`shaping_page_html`.

    Parameters
    ----------
    plants : array_like
        Complex plant responses of the family's members on ``omega``, shape (n_members, n_omega).
    omega : array_like
        Frequency grid of the loop curve and the closed-loop envelopes, rad/s, ascending, > 0.
    bounds : BoundSet
        The QFT bounds; ``bounds.combined`` at ``bounds.omega`` (the design frequencies).
    controller : Controller
        The initial controller (converted with :func:`editable_controller`).
    nominal : control.LTI or callable
        The nominal plant ``P0``: a SISO system or a vectorised ``omega -> P0(j omega)``
        (evaluated on ``omega`` and at the design frequencies).
    specs : sequence of ClosedLoopSpec, TrackingSpec or GeneralSpec
        The specifications whose closed-loop functions and limits the page plots (one panel
        per closed-loop kind, one per general spec ``|(A + B L)/(C + D L)|`` with its
        coefficients on the grid; a ``TrackingSpec`` only with ``prefilter``). None:
        ``|L/(1+L)|`` alone.
    prefilter : Controller, optional
        The prefilter ``F`` of the tracking panel (not shaped on the page).
    title : str
        Page title.
    plant_unit, controller_unit : str
        Units of ``P`` and ``G`` (e.g. ``"mm/V"``, ``"V/mm"``) for the axis labels.

    Returns
    -------
    dict
    """
    w = check_omega(omega)
    if w.size < 2 or np.any(np.diff(w) <= 0) or w[0] <= 0:
        raise ValueError(f"omega must be ascending, > 0, with at least 2 points, got {short_repr(omega)}")
    p = complex_array("plants", plants)
    if p.ndim != 2 or p.shape[1] != w.size or p.shape[0] < 1:
        raise ValueError(f"plants must have shape (n_members, n_omega={w.size}), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("plants contain NaN or infinite values")
    if not isinstance(bounds, BoundSet):
        raise TypeError(f"bounds must be a BoundSet, got {type(bounds).__name__}")
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a Controller, got {type(controller).__name__}")
    if prefilter is not None and not isinstance(prefilter, Controller):
        raise TypeError(f"prefilter must be a Controller or None, got {type(prefilter).__name__}")
    if isinstance(nominal, (np.ndarray, list, tuple)):
        raise TypeError("nominal must be a python-control system or a callable of omega (it is "
                        "evaluated on omega and at the design frequencies), got an array")
    wd = np.asarray(bounds.omega, float)
    p0 = nominal_response(nominal, w, "nominal")
    p0d = nominal_response(nominal, wd, "nominal")
    ctrl = editable_controller(controller)
    phases = np.asarray(bounds.phases_deg, float)
    bound_list = [{"omega": float(wd[k]), "spec": b.spec, "nint": int(b.intervals.shape[1]),
                   "iv": _b64(b.intervals), "curves": bound_curves(b)} for k, b in enumerate(bounds.combined)]
    return {"title": str(title), "plantUnit": str(plant_unit), "controllerUnit": str(controller_unit),
            "pxPerDecade": SHAPING_PX_PER_DECADE, "omega": _b64(w), "nominal": _c64(p0),
            "plants": {"n": int(p.shape[0]), **_c64(p)},
            "design": {"omega": _b64(wd), "nominal": _c64(p0d)}, "phases": _b64(phases),
            "bounds": bound_list, "shown": _default_shown(wd),
            "functions": _functions(tuple(specs), prefilter, w, p, str(plant_unit), str(controller_unit)),
            "controller": json.loads(ctrl.to_json())}


def _resource(name: str) -> str:
    return importlib.resources.files(__package__).joinpath(name).read_text(encoding="utf-8")


def shaping_page_html(plants: Any, omega: Any, bounds: BoundSet, controller: Controller, *, nominal: Any,
                      specs: Sequence[Any] = (), prefilter: Controller | None = None,
                      title: str = "QFT loop shaping", plant_unit: str = "", controller_unit: str = "") -> str:
    """The shaping page as one self-contained HTML document (inline script and style).

    Parameters
    ----------
    plants : array_like
        Complex plant responses of the members on ``omega``, shape (n_members, n_omega).
    omega : array_like
        Frequency grid (rad/s, ascending, > 0) of the loop curve and the closed-loop envelopes.
    bounds : BoundSet
        The QFT bounds at the design frequencies ``bounds.omega``.
    controller : Controller
        The initial controller.
    nominal : control.LTI or callable
        The nominal plant ``P0`` (system or ``omega -> P0(j omega)``).
    specs : sequence of ClosedLoopSpec, TrackingSpec or GeneralSpec
        Specifications whose closed-loop functions and limits are plotted.
    prefilter : Controller, optional
        Prefilter ``F`` for the tracking panel.
    title : str
        Page title.
    plant_unit, controller_unit : str
        Units of ``P`` and ``G``.

    Returns
    -------
    str
        The HTML text.
    """
    data = shaping_page_data(plants, omega, bounds, controller, nominal=nominal, specs=specs, prefilter=prefilter,
                             title=title, plant_unit=plant_unit, controller_unit=controller_unit)
    parts = {"TITLE": html.escape(str(title)),
             "DATA": json.dumps(data, allow_nan=False, separators=(",", ":")).replace("</", "<\\/"),
             "SCRIPT": _resource("shaping_page.js").replace("</", "<\\/")}
    # one pass, so that a title or data holding "{{...}}" is never substituted again
    return re.sub(r"\{\{(TITLE|DATA|SCRIPT)\}\}", lambda m: parts[m.group(1)], _resource("shaping_page.html"))
