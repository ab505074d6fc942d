"""The ``design.json`` entries of the buildable design and the cost-of-feedback frontier
(:mod:`trilayer.runtime.paper.buildable`)."""

from __future__ import annotations

from typing import Any

from trilayer.runtime import qft
from trilayer.runtime.paper.buildable import BuildableCheck, Frontier
from trilayer.runtime.paper.designs import Design

__all__ = ["buildable_json", "frontier_json"]


def buildable_json(design: Design, evaluation: Any, check: BuildableCheck) -> dict[str, Any]:
    """The ``design.json`` ``"buildable"`` entry.

    Parameters
    ----------
    design : Design
    evaluation : Evaluation
    check : BuildableCheck

    Returns
    -------
    dict
        ``{"controller", "prefilter", "checks", "hardware_checks", "hardware", "buildable",
        "achieved", "cancellations", "structure"}``; ``checks`` as the top-level ones (the
        paper's seven specs), ``hardware_checks`` those of :func:`check_buildable`.
    """
    c = evaluation.cost
    return {"controller": design.controller.zpk_dict(), "prefilter": design.prefilter.zpk_dict(),
            "checks": {k: {"required": v["required"], "achieved": v["achieved"], "passed": v["passed"]}
                       for k, v in evaluation.checks.items()},
            "hardware_checks": {k: dict(v) for k, v in check.checks.items()},
            "hardware": dict(check.hardware), "buildable": check.passed,
            "achieved": {k: qft.jsonable(c[k]) for k in ("G_1e4", "G_1e5", "noise_amplification")},
            "cancellations": list(check.cancellations), "structure": design.info.get("structure"),
            "settling_time_60s_horizon_s": qft.jsonable(check.settling_time_s),
            "overshoot_60s_horizon": qft.jsonable(check.overshoot)}


def frontier_json(result: Frontier) -> list[dict[str, Any]]:
    """The ``design.json`` ``"frontier"`` entry: one mapping per point.

    Parameters
    ----------
    result : Frontier

    Returns
    -------
    list of dict
        ``{"band_rad_s", "rejection", "noise_amplification", "hf_gain", "feasible", "buildable",
        "controller"}`` (``None`` figures where infeasible).
    """
    return [{"band_rad_s": list(p.band_rad_s), "rejection": p.rejection,
             "noise_amplification": p.noise_amplification, "hf_gain": p.hf_gain,
             "feasible": p.feasible, "buildable": p.buildable,
             "controller": None if p.controller is None else p.controller.zpk_dict()}
            for p in result.points]
