"""``trilayer shape``: the interactive loop-shaping page for the paper's actuator problem.

Sources: a ``design.json`` written by ``trilayer reproduce`` (its controller ``G`` and prefilter
``F``, on the problem it records: tip-mass range, disturbance band, ``alpha``), a controller JSON
exported by the page (``Controller.to_json`` form) to continue shaping, or a problem name:
``actuator`` (alias ``paper``), the paper's problem starting from its Eq. (40)/(41) design, or a
problem of the QFT gallery (``trilayer.runtime.qft.gallery``, where installed:
:func:`write_gallery_page`).
The bounds are those of the automatic design (:func:`~trilayer.runtime.paper.designs.design_bounds`
at :data:`~trilayer.runtime.paper.designs.DESIGN_OMEGA`); the envelopes are over the box
vertices plus ``--members`` random members. The page itself is
:func:`trilayer.runtime.qft.shaping_page.shaping_page_html`, written by :func:`write_shaping_page`
(any plant family).
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from trilayer.runtime import atomic
from trilayer.runtime.model import params as _params
from trilayer.runtime.paper import control_problem, designs
from trilayer.runtime import qft
from trilayer.runtime.qft import Controller

__all__ = ["PROBLEMS", "ShapeError", "write_shaping_page", "load_source", "grid", "gallery_names",
           "write_gallery_page", "write_actuator_page", "main"]

#: Problem names ``trilayer shape`` accepts instead of a file.
PROBLEMS = ("actuator", "paper")
_PROG = "trilayer shape"


class ShapeError(ValueError):
    """A source ``trilayer shape`` cannot use (one line: what and why)."""


def write_shaping_page(path: str | pathlib.Path, plants: Any, omega: Any, bounds: qft.BoundSet,
                       controller: Controller, **options: Any) -> pathlib.Path:
    """Write the shaping page of any plant family to ``path``, whole or not at all.

    The page is :func:`trilayer.runtime.qft.shaping_page.shaping_page_html` (this function
    adds the atomic write of :mod:`trilayer.runtime.atomic`).

    Parameters
    ----------
    path : str or pathlib.Path
        The HTML file (its folder must exist); checked before the page is built.
    plants : array_like
        Complex plant responses of the members on ``omega``, shape (n_members, n_omega).
    omega : array_like
        Frequency grid (rad/s, ascending, > 0) of the loop and the envelopes.
    bounds : BoundSet
        The QFT bounds at the design frequencies.
    controller : Controller
        The initial controller.
    **options
        ``nominal`` (required), ``specs``, ``prefilter``, ``title``, ``plant_unit``,
        ``controller_unit`` of :func:`~trilayer.runtime.qft.shaping_page.shaping_page_html`.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    target = atomic.check_file_target(path)
    atomic.write_text(target, qft.shaping_page_html(plants, omega, bounds, controller, **options))
    return target


def grid(points: int = 400) -> np.ndarray:
    """Frequency grid of the page: ``points`` log-spaced in 1e-3..2e5 rad/s plus :data:`DESIGN_OMEGA`.

    Parameters
    ----------
    points : int
        Log-spaced points (>= 2).

    Returns
    -------
    numpy.ndarray
        Ascending, rad/s.
    """
    return np.unique(np.concatenate([np.geomspace(1e-3, 2e5, int(points)), designs.DESIGN_OMEGA]))


def load_source(source: str, p: _params.Parameters | None = None, n_random: int = 40
                ) -> tuple[control_problem.ControlProblem, Controller, Controller]:
    """The problem, controller and prefilter of a ``trilayer shape`` source.

    Parameters
    ----------
    source : str
        ``"actuator"``/``"paper"``, a ``design.json`` path or a controller JSON path.
    p : Parameters, optional
        Model parameters (default the paper's).
    n_random : int
        Random interior members besides the box vertices.

    Returns
    -------
    (ControlProblem, Controller, Controller)
        The problem, ``G`` and ``F``.

    Raises
    ------
    ShapeError
        Unknown name, unreadable or malformed file, or a design.json made with other parameters.
    """
    paper = designs.paper_design()
    if source in PROBLEMS:
        return control_problem.problem(p, n_random=n_random), paper.controller, paper.prefilter
    path = pathlib.Path(source)
    if not path.is_file():
        names = ", ".join((*PROBLEMS, *gallery_names()))
        raise ShapeError(f"{source!r} is neither a problem name ({names}) nor a file")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise ShapeError(f"{source}: cannot read JSON ({error})") from None
    if not isinstance(doc, dict):
        raise ShapeError(f"{source}: expected a JSON object, got {type(doc).__name__}")
    try:
        if "controller" in doc:  # design.json of trilayer reproduce
            prob = _problem_of(doc, p, n_random, source)
            prefilter = Controller.from_json(doc["prefilter"]) if "prefilter" in doc else paper.prefilter
            return prob, Controller.from_json(doc["controller"]), prefilter
        return control_problem.problem(p, n_random=n_random), Controller.from_json(doc), paper.prefilter
    except (TypeError, ValueError) as error:
        if isinstance(error, ShapeError):
            raise
        raise ShapeError(f"{source}: {error}") from None


def _problem_of(doc: dict[str, Any], p: _params.Parameters | None, n_random: int, source: str
                ) -> control_problem.ControlProblem:
    try:
        tip = tuple(float(x) for x in doc["tip_mass_range_kg"])
        band = tuple(float(x) for x in doc["disturbance_band_rad_s"])
        alpha = float(doc["alpha"])
    except (KeyError, TypeError, ValueError) as error:
        raise ShapeError(f"{source}: not a design.json of trilayer reproduce (missing or bad {error})") from None
    prob = control_problem.problem(p, n_random=n_random, tip_mass_range=tip, disturbance_band=band)
    if not math.isclose(prob.alpha, alpha, rel_tol=1e-12):
        raise ShapeError(f"{source} was written with alpha = {alpha:g} m^3/C, the parameters give "
                         f"{prob.alpha:g}: pass the run's parameter file with --params")
    return prob


def _gallery() -> Any:
    """The QFT gallery module (``trilayer.runtime.qft.gallery``), or None where it is not installed."""
    try:
        from trilayer.runtime.qft import gallery
    except ImportError:
        return None
    return gallery


def gallery_names() -> tuple[str, ...]:
    """Names of the gallery problems ``trilayer shape`` accepts (empty without the gallery).

    Returns
    -------
    tuple of str
    """
    gallery = _gallery()
    return tuple(sorted(gallery.GALLERY)) if gallery is not None else ()


def write_gallery_page(out: str | pathlib.Path, name: str, *, n_random: int = 40, points: int = 400,
                       progress: Callable[[str], None] | None = None) -> pathlib.Path:
    """Write the shaping page of a QFT gallery problem (``trilayer.runtime.qft.gallery``).

    The bounds are those :func:`gallery.gallery_design` starts from (5 template points per parameter,
    2 deg phase grid); the initial controller is the problem's published one where it has one,
    else the package's automatic design (``gallery.gallery_design``); the envelopes are over the box
    vertices, ``n_random`` random members and the nominal.

    Parameters
    ----------
    out : str or pathlib.Path
        HTML file to write.
    name : str
        A gallery problem name (:func:`gallery_names`).
    n_random : int
        Random members in the envelopes.
    points : int
        Log-spaced grid points, a decade beyond the design frequencies on each side.
    progress : callable(str), optional
        Receives one line before the automatic design.

    Returns
    -------
    pathlib.Path
    """
    gallery = _gallery()
    if gallery is None or name not in gallery.GALLERY:
        raise ShapeError(f"{name!r} is not a gallery problem (known: {', '.join(gallery_names()) or 'none'})")
    prob = gallery.gallery_problem(name)
    wd = np.asarray(prob.omega, float)
    nominal = prob.nominal_plant()
    templates = prob.response(gallery.gallery_members(prob, n_random=0, n_grid=5), wd)
    bset = qft.bounds(templates, nominal, prob.specs, wd, np.arange(-360.0, 1e-9, 2.0))
    if prob.published is not None:
        controller, origin = prob.published, "published controller"
    else:
        if progress is not None:
            progress(f"{name}: no published controller; starting from the automatic design (gallery.gallery_design)")
        controller, origin = gallery.gallery_design(prob).result.controller, "automatic design"
    w = np.unique(np.concatenate([np.geomspace(wd.min() / 10.0, wd.max() * 10.0, int(points)), wd]))
    family = prob.response(gallery.gallery_members(prob, n_random=n_random), w)
    return write_shaping_page(out, family, w, bset, controller, nominal=nominal, specs=prob.specs,
                              title=f"QFT loop shaping: {prob.title} (from the {origin})")


def write_actuator_page(out: str | pathlib.Path, prob: control_problem.ControlProblem, controller: Controller,
                        prefilter: Controller, *, points: int = 400, title: str | None = None) -> pathlib.Path:
    """Write the shaping page of the actuator problem.

    Parameters
    ----------
    out : str or pathlib.Path
        HTML file to write.
    prob : ControlProblem
        The problem (bounds on its design sampling, envelopes over ``prob.family``).
    controller, prefilter : Controller
        The initial ``G`` (V/mm) and the prefilter ``F``.
    points : int
        Log-spaced grid points (see :func:`grid`).
    title : str, optional
        Page title.

    Returns
    -------
    pathlib.Path
    """
    w = grid(points)
    bset = designs.design_bounds(prob)
    nominal = lambda omega: prob.nominal.response(omega)[0]  # noqa: E731
    return write_shaping_page(out, prob.family.response(w), w, bset, controller, nominal=nominal,
                              specs=(*prob.frequency_specs, prob.tracking), prefilter=prefilter,
                              title=title or f"QFT loop shaping: trilayer actuator, tip mass "
                                             f"{prob.tip_mass_range[0] * 1e6:g}..{prob.tip_mass_range[1] * 1e6:g} mg",
                              plant_unit=f"{prob.output_unit}/V", controller_unit=f"V/{prob.output_unit}")


def _load_params(path: str) -> _params.Parameters:
    try:
        return _params.load(path)
    except (OSError, ValueError, TypeError) as error:
        raise ShapeError(f"--params {path}: {error}") from None


def main(args: argparse.Namespace) -> int:
    """Handler of ``trilayer shape``: 0 on success, 2 on a user error.

    Parameters
    ----------
    args : argparse.Namespace
        ``source``, ``out``, ``params``, ``members``, ``points``.

    Returns
    -------
    int
    """
    try:
        atomic.check_file_target(args.out)
        if args.source in gallery_names():
            path = write_gallery_page(args.out, args.source, n_random=args.members, points=args.points,
                                      progress=lambda line: print(line, flush=True))
        else:
            p = None if args.params is None else _load_params(args.params)
            prob, G, F = load_source(args.source, p, args.members)
            path = write_actuator_page(args.out, prob, G, F, points=args.points)
    except (ShapeError, atomic.TargetError, OSError) as error:
        print(f"{_PROG}: error: {' '.join(str(error).split())}", file=sys.stderr, flush=True)
        return 2
    print(f"wrote {path}")
    return 0
