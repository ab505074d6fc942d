"""Certified verification of the paper's designs on the Eq. (11) x tip-mass box.

:func:`certify_design` certifies, for every member of the box (every admittance coefficient in
its Eq. (11) interval, every tip mass in ``prob.tip_mass_range``) and every frequency of each
spec's band, closed-loop stability and the three frequency specs of the problem
(:mod:`trilayer.runtime.qft.certify`, plant enclosures of
:class:`trilayer.runtime.model.plant_box.ActuatorBox`). A counterexample is checked once more on
the package's own plant path (:meth:`~trilayer.runtime.model.plant.PlantFamily.response`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from trilayer.runtime import qft
from trilayer.runtime.model.plant_box import ActuatorBox
from trilayer.runtime.paper.control_problem import ControlProblem
from trilayer.runtime.paper.designs import Design
from trilayer.runtime.paper.tables import eq11
from trilayer.runtime.qft.certify import SpecCertificate, certify_spec, certify_stability

__all__ = ["actuator_box", "certify_design", "certified_json", "DEFAULT_TIME_LIMIT"]

#: CPU seconds per spec of :func:`certify_design` by default.
DEFAULT_TIME_LIMIT = 30.0

_NAMES = {"Y.num[0]": "a1", "Y.num[1]": "a2", "Y.num[2]": "a3", "Y.den[1]": "b1", "Y.den[2]": "b2",
          "Y.den[3]": "b3", "tip_mass": "tip_mass_kg"}


def actuator_box(prob: ControlProblem) -> ActuatorBox:
    """The problem's family as a box: Eq. (11) x ``prob.tip_mass_range``, in ``prob.output_unit``.

    Parameters
    ----------
    prob : ControlProblem

    Returns
    -------
    ActuatorBox
    """
    if not isinstance(prob, ControlProblem):
        raise TypeError(f"prob must be a ControlProblem, got {type(prob).__name__}")
    return ActuatorBox(prob.params, eq11(), prob.tip_mass_range, units=prob.output_unit)


def certify_design(prob: ControlProblem, design: Design, *, time_limit: float = DEFAULT_TIME_LIMIT,
                   progress: Callable[[str], None] | None = None) -> dict[str, SpecCertificate]:
    """Certify a design's stability and frequency specs over the whole box.

    Parameters
    ----------
    prob : ControlProblem
    design : Design
    time_limit : float
        CPU seconds per spec (the budget of each branch and bound).
    progress : callable(str), optional
        One line per spec.

    Returns
    -------
    dict
        ``{"closed_loop_stability", "robust_stability", "output_disturbance",
        "input_disturbance"}`` -> :class:`~trilayer.runtime.qft.certify.SpecCertificate`; a
        counterexample carries ``"checked"``, its value on the package's plant path.
    """
    if not isinstance(design, Design):
        raise TypeError(f"design must be a Design, got {type(design).__name__}")
    time_limit = qft.check_real("time_limit", time_limit, positive=True)
    say = progress or (lambda line: None)
    box = actuator_box(prob)
    out = {"closed_loop_stability": certify_stability(box, design.controller, time_limit=time_limit)}
    say(_line(out["closed_loop_stability"]))
    for spec in prob.frequency_specs:
        out[spec.label] = cert = certify_spec(box, design.controller, spec, time_limit=time_limit, batch=512)
        say(_line(cert))
    for cert in out.values():
        if cert.counterexample is not None:
            _check(box, design, cert)
    return out


def _line(cert: SpecCertificate) -> str:
    return (f"certified {cert.label}: {cert.status}, worst {cert.worst:.6g} (found {cert.attained:.6g}), "
            f"{cert.n_cells} cells, {cert.cpu_s:.1f} CPU-s")


def _check(box: ActuatorBox, design: Design, cert: SpecCertificate) -> None:
    """Recompute a counterexample on the package's plant path and rename its parameters."""
    cx = cert.counterexample
    x = np.array([cx["parameters"][n] for n in box.names])
    fam = box.family(x[None])
    if cx.get("omega") is not None:
        w = np.array([cx["omega"]])
        P = fam.response(w)[0, 0]
        G = complex(design.controller.at_omega(w)[0])
        L = G * P
        f = {"stability": L / (1 + L), "output_disturbance": 1 / (1 + L), "input_disturbance": P / (1 + L),
             "control_effort": G / (1 + L), "sensor_noise": L / (1 + L)}[cert.kind]
        cx["checked"] = float(abs(f))
    else:
        check = qft.closed_loop_stability(fam, design.controller)
        cx["checked"] = float(check.max_real_part.max())
    cx["parameters"] = {_NAMES.get(n, n): v for n, v in cx["parameters"].items()}


def certified_json(certificates: Mapping[str, SpecCertificate]) -> dict[str, Any]:
    """The ``"certified"`` entry of design.json: ``{spec: {"status", "worst", "counterexample", ...}}``.

    Parameters
    ----------
    certificates : mapping
        Result of :func:`certify_design`.

    Returns
    -------
    dict
    """
    return {name: c.to_json(max_remaining=3) for name, c in certificates.items()}
