"""Horowitz (QFT) bounds on the nominal open loop, closed form, with multi-valued (union) bounds.

Conventions
-----------
The nominal open loop at one frequency is ``L0 = m exp(j phi)`` with ``m = 10**(mag_db/20)``.
Template point ``i`` sees ``L_i = L0 P_i / P0 = x exp(j psi)`` with ``x = m r_i``,
``r_i = |P_i / P0|`` and ``psi = phi + arg(P_i / P0)``. With ``c = cos(psi)``,
``|1 + L_i|**2 = 1 + 2 c x + x**2``, so every magnitude specification becomes a quadratic
inequality in ``x`` (exact in magnitude):

* ``|L/(1+L)| <= w``  (stability, sensor noise):  ``(1 - w**2) x**2 - 2 w**2 c x - w**2 <= 0``
* ``|1/(1+L)| <= w``  (output disturbance):       ``x**2 + 2 c x + 1 - 1/w**2 >= 0``
* input disturbance ``|P_i/(1+L_i)| <= W`` is the output-disturbance form with
  ``w = W / |P_i|``; control effort ``|G/(1+L_i)| <= W`` with ``|G| = m / |P0| = x / |P_i|`` is
  the stability form with ``w = W |P_i|``. Both are handled per point, exactly.

For each point and phase the FORBIDDEN set of ``x >= 0`` is a single open interval (possibly
empty, possibly unbounded), so the allowed set over the whole template is the complement of a
union of open intervals. That union is computed without pairing starts and ends: with the
interval starts ``lo`` and ends ``hi`` sorted separately, ``[hi_(k), lo_(k+1)]`` is uncovered
exactly when ``hi_(k) < lo_(k+1)`` (k intervals have begun before it and k have ended). This keeps
every allowed interval (multi-valued bounds), vectorised over points and phases with two sorts.
Points whose forbidden set is one-sided (``(u, inf)`` for ``w <= 1`` in the first form,
``[0, h)`` for ``w < 1`` in the second: the classical single-valued bounds) collapse to one
interval by a min/max first, so only the two-sided points (``w > 1``) are sorted.

Boundary-only templates: see :func:`enclosure_bound` for the loops a boundary misses.

Tracking (:func:`tracking_bound`): the spread condition ``max_i |T_i| / min_k |T_k| <= D``,
``T = L/(1+L)``, ``D = 10**(delta_db/20)``, is the set of pair conditions
``|T_i| <= D |T_k|`` for all ordered pairs; each is, after cancelling ``m**2``,
``m**2 r_i**2 r_k**2 (1 - D**2) + 2 m r_i r_k (r_i c_k - D**2 r_k c_i) + r_i**2 - D**2 r_k**2 <= 0``,
a quadratic with negative leading coefficient, whose forbidden set is again one open interval.
The same union machinery applies. Only the pairs (nearest, farthest) of ``P0/P`` along each phase
ray can be extreme, and they cover the union of all pairs exactly (:func:`.tracking_bounds._extreme_pairs`), so
the cost is O(n_points n_phase) times the number of envelope pieces, not O(n_points**2 n_phase)
(1000 points x 145 phases: about 0.03 CPU-s).

Phases between grid points (:meth:`Bound.allows`): every bound from :func:`bound` and
:func:`bounds` (and every intersection of such bounds) carries its closed form
(:attr:`Bound.exact`), and :meth:`Bound.allows` / :meth:`Bound.violation_db` evaluate it at the
actual phase of the loop, so they are exact at any phase, also inside forbidden slivers narrower
than the grid step (a resonance). A :class:`Bound` built from intervals alone has no closed form
and uses a rule instead: a magnitude is allowed at a phase between two neighbouring grid phases
only if it is allowed at BOTH of them (conservative except for slivers narrower than the grid
step); at a grid phase the stored intervals are used. Neighbours are consecutive grid phases,
plus the wrap-around pair (last, first + 360) when that gap is no wider than the widest gap
inside the grid; phases farther from the grid are not allowed. Phases are taken modulo 360.

Speed (measured, not a test): 1,000 points x 360 phases x 40 frequencies x 4 specs
(stability, output and input disturbance, control effort) take about 1.4 s CPU in
:func:`bounds` on the project's shared 2-core machine under load (load average 5); the sort of
the two-sided stability intervals is the largest part.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from .bound_checks import MAX_TEMPLATE_POINTS, check_phases, check_positive, check_radius, check_template  # noqa: F401
from .bound_type import Bound
from .closed_loop_bounds import closed_loop_exact, geometry_of
from .general_bounds import general_intervals
from .specs import GENERAL_KINDS, MAGNITUDE_KINDS, SPEC_KINDS
from .tracking_bounds import enclosure_bound, tracking_bound, tracking_on_boundary  # noqa: F401 (re-export)
from .validation import check_omega, nominal_response, real_array, short_repr

# Bound, tracking_bound, enclosure_bound and general_intervals are re-exported from their modules
__all__ = ["BoundSet", "Infeasibility", "bound", "bounds"]


# --------------------------------------------------------------------------------------------
# public entry points
# --------------------------------------------------------------------------------------------
def bound(
    template: np.ndarray, nominal: complex, spec: str, weight: float, phases_deg: np.ndarray,
    disk_radius: float = 0.0,
) -> Bound:
    """Bound of a closed-loop magnitude specification at one frequency.

    Parameters
    ----------
    template : array_like
        Complex plant values at one frequency, shape (n_points,), nonzero and finite.
    nominal : complex
        Nominal plant value at that frequency (nonzero).
    spec : str
        One of ``"stability"`` (``|L/(1+L)| <= W``), ``"output_disturbance"``
        (``|1/(1+L)| <= W``), ``"input_disturbance"`` (``|P/(1+L)| <= W``),
        ``"control_effort"`` (``|G/(1+L)| <= W``), ``"sensor_noise"`` (``|L/(1+L)| <= W``).
    weight : float
        The bound W > 0 at this frequency (linear magnitude).
    phases_deg : array_like
        Strictly ascending phases of the nominal open loop, degrees within [-360, 0].
    disk_radius : float
        Unstructured multiplicative uncertainty on every template point: the plants
        ``P_i (1 + delta)``, ``|delta| <= disk_radius < 1``, all satisfy the bound (exact: the
        image of the disk against the spec's region in the L plane, one quadratic per point).

    Returns
    -------
    Bound
        Exact allowed magnitudes of the nominal open loop at each grid phase.

    Raises
    ------
    ValueError
        On an empty or non-finite template, a zero nominal, ``weight <= 0``, an unknown spec
        or phases out of range.
    """
    t, p0 = check_template(template, nominal)
    if spec not in MAGNITUDE_KINDS:
        raise ValueError(f"spec must be one of {MAGNITUDE_KINDS}, got {spec!r}")
    w = check_positive("weight", weight)
    phases = check_phases(phases_deg)
    rho = check_radius(disk_radius)
    geometry = geometry_of(t, p0)
    exact = closed_loop_exact(geometry, spec, w, rho)
    return Bound(spec, phases, exact(phases), exact=exact)


# --------------------------------------------------------------------------------------------
# all specs at all frequencies
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Infeasibility:
    """A frequency where no nominal open loop satisfies some specifications together.

    Attributes
    ----------
    omega : float
        Frequency in rad/s.
    specs : tuple of str
        Labels of the conflicting specifications (one label: infeasible on its own).
    reason : str
    """

    omega: float
    specs: tuple[str, ...]
    reason: str


@dataclass(frozen=True)
class BoundSet:
    """Bounds of several specifications at several frequencies.

    Attributes
    ----------
    omega : numpy.ndarray
        Frequencies, shape (n_omega,).
    phases_deg : numpy.ndarray
        The shared phase grid.
    labels : tuple of str
        One label per specification (``spec.label``).
    per_spec : tuple of tuple of (Bound or None)
        ``per_spec[j][k]``: bound of specification j at ``omega[k]``; None outside its band.
    combined : tuple of Bound
        Intersection of the active specifications at each frequency (everything allowed when
        none is active).
    infeasible : tuple of Infeasibility
        Frequencies where a specification, or a pair of them, or all of them together, allow
        no magnitude at any phase: no LTI controller can satisfy them there. At one frequency
        each closed-loop spec alone is always satisfiable (``|L/(1+L)|``-type specs by a small
        enough gain, ``|1/(1+L)|``-type ones by a large enough gain, tracking by a large gain),
        so the reports are conflicts between specs, e.g. a disturbance spec that needs more
        gain than the stability or control-effort spec allows wherever the template sits.
    """

    omega: np.ndarray
    phases_deg: np.ndarray
    labels: tuple[str, ...]
    per_spec: tuple[tuple[Bound | None, ...], ...]
    combined: tuple[Bound, ...]
    infeasible: tuple[Infeasibility, ...] = field(default=())

    @property
    def feasible(self) -> bool:
        """True when every frequency has a nonempty combined bound."""
        return all(b.feasible for b in self.combined)


def _template_columns(templates: Any, n_omega: int) -> list[np.ndarray]:
    pts = getattr(templates, "points", templates)
    if isinstance(pts, np.ndarray) and pts.ndim == 2:
        if pts.shape[1] != n_omega:
            raise ValueError(f"templates must have shape (n_points, n_omega={n_omega}), got {pts.shape}")
        return [pts[:, k] for k in range(n_omega)]
    cols = list(pts)
    if len(cols) != n_omega:
        raise ValueError(f"templates must hold one array per frequency ({n_omega}), got {len(cols)}")
    # single-frequency Templates (e.g. from templates.product(..., boundary=True)) or arrays
    return [np.asarray(c.points)[:, 0] if hasattr(c, "points") else np.asarray(c) for c in cols]


def _general_exact(t: np.ndarray, p0: complex, coeffs: tuple, weight: float,
                   rho: float) -> Callable[[np.ndarray], np.ndarray]:
    return lambda ph: general_intervals(t, p0, coeffs, weight, ph, rho)


def _radii(value: Any, omega: np.ndarray) -> np.ndarray:
    """Disk radius per frequency from None, a constant, an array (n_omega,) or a callable."""
    if value is None:
        return np.zeros(omega.size)
    raw = value(omega) if callable(value) else value
    r = np.broadcast_to(real_array("disk_radius", raw), omega.shape) if np.ndim(raw) <= 1 else np.asarray(raw)
    if r.shape != omega.shape or not np.all((r >= 0) & (r < 1)):
        raise ValueError(f"disk_radius must be in [0, 1), a constant or one per frequency {omega.shape}, "
                         f"got {short_repr(value)}")
    return np.asarray(r, dtype=float)


def _tracking_exact(track: Callable[..., Bound], t: np.ndarray, p0: complex,
                    delta: float) -> Callable[[np.ndarray], np.ndarray]:
    """The tracking computation used for a bound, as a function of (ascending, unique) phases."""
    return lambda ph: track(t, p0, delta, np.asarray(ph, dtype=float)).intervals


def bounds(
    templates: Any,
    nominal: Any,
    specs: Sequence[Any],
    omega: np.ndarray,
    phases_deg: np.ndarray,
    tracking_max_points: int = 200,
    disk_radius: Any = None,
) -> BoundSet:
    """Bounds of all specifications at all frequencies, their intersections, and conflicts.

    Parameters
    ----------
    templates : numpy.ndarray, sequence of arrays, or Template
        Plant values: complex (n_points, n_omega), one 1-D array (or single-frequency
        Template) per frequency, or an object with such a ``points`` attribute
        (:class:`trilayer.runtime.qft.templates.Template`).
    nominal : control.LTI, callable or array_like
        Nominal plant ``P0``: a python-control SISO system, a callable ``omega -> P0(j omega)``,
        or its complex values (n_omega,) at ``omega``.
    specs : sequence of spec objects
        From :mod:`trilayer.runtime.qft.specs`: each has ``kind`` (a closed-loop spec name or
        ``"tracking"``), ``label``, ``active(omega)``, and ``weight(omega)`` (closed-loop specs)
        or ``delta_db(omega)`` (tracking).
    omega : array_like
        Frequencies in rad/s, shape (n_omega,).
    phases_deg : array_like
        Phase grid in degrees within [-360, 0].
    tracking_max_points : int
        Tracking bounds cost O(n_points**2); templates with more points use their boundary
        (alpha shape on the Nichols plane, relative to the nominal) intersected with
        :func:`enclosure_bound`: exact for the region the boundary encloses (maximum-modulus
        principle), slightly more permissive than the raw cloud where interior samples stick
        out of the polygon between boundary samples. Relative phases are wrapped to
        (-180, 180] for this; a template whose relative phases span 180 degrees or more falls
        back to every pair (exact, O(n_points**2)).
    disk_radius : float, array_like, callable or None
        Unstructured multiplicative uncertainty around every template point, ``P_i (1 +
        delta)`` with ``|delta| <= rho(omega) < 1``: a constant, one radius per frequency
        ``(n_omega,)`` or a callable of omega. Default: the template's own ``disk_radius``
        attribute if it has one, else none. The closed-loop and general bounds account for it
        exactly (see :func:`bound`, :func:`general_intervals`); tracking bounds do not support
        it (ValueError): add points on each disk's boundary to the template instead.

    Returns
    -------
    BoundSet
        Bounds labelled with their frequency; conflicts reported as data in ``infeasible``.

    Examples
    --------
    >>> import control, numpy as np
    >>> from trilayer.runtime import qft
    >>> omega = np.array([1.0, 10.0])
    >>> plants = [control.tf([k], [1.0, 1.0]) for k in (1.0, 2.0, 4.0)]
    >>> points = np.array([[complex(np.squeeze(p(1j * w))) for w in omega] for p in plants])
    >>> bset = qft.bounds(points, plants[0], [qft.robust_stability(1.3)], omega, np.arange(-360.0, 0.1, 5.0))
    >>> len(bset.combined), bset.feasible
    (2, True)
    """
    w = check_omega(omega)
    values = np.ravel(np.asarray(nominal, dtype=complex)) if isinstance(nominal, (np.ndarray, list, tuple)) else nominal
    nom = nominal_response(values, w, "nominal")
    cols = _template_columns(templates, w.size)
    phases = check_phases(phases_deg)
    specs = list(specs)
    for s in specs:
        if getattr(s, "kind", None) not in SPEC_KINDS:
            raise ValueError(f"specs must be spec objects with a known kind, got {s!r}")
    labels = tuple(s.label for s in specs)
    radii = _radii(getattr(templates, "disk_radius", None) if disk_radius is None else disk_radius, w)
    per_spec: list[list[Bound | None]] = [[] for _ in specs]
    combined: list[Bound] = []
    report: list[Infeasibility] = []
    everything = np.tile([[-np.inf, np.inf]], (phases.size, 1, 1))
    for k, om in enumerate(w):  # loop over frequencies; each step is vectorised over points x phases
        t, p0 = check_template(cols[k], nom[k])
        geometry = geometry_of(t, p0)
        active: list[Bound] = []
        for j, s in enumerate(specs):
            if not bool(s.active(om)):
                per_spec[j].append(None)
                continue
            if s.kind == "tracking" and radii[k] > 0:
                raise ValueError(f"specs: tracking bounds with disk uncertainty (disk_radius={radii[k]:g} at "
                                 f"omega={om:g}) are not supported; sample the disk boundaries into the template")
            if s.kind in GENERAL_KINDS:
                wt = check_positive(f"weight of {s.label} at omega={om}", s.weight(om))
                coeffs = s.coefficients(om, t)
                exact = _general_exact(t, p0, coeffs, wt, float(radii[k]))
                b = Bound(s.kind, phases, exact(phases))
            elif s.kind == "tracking":
                delta = float(s.delta_db(om))
                track = tracking_on_boundary if t.size > tracking_max_points else tracking_bound
                b = track(t, p0, delta, phases)
                exact = _tracking_exact(track, t, p0, delta)
            else:
                wt = check_positive(f"weight of {s.label} at omega={om}", s.weight(om))
                exact = closed_loop_exact(geometry, s.kind, wt, float(radii[k]))
                b = Bound(s.kind, phases, exact(phases))
            b = Bound(s.label, phases, b.intervals, float(om), exact)
            per_spec[j].append(b)
            active.append(b)
        total = Bound("all", phases, everything, float(om), lambda ph: np.tile([[[-np.inf, np.inf]]], (len(ph), 1, 1)))
        for b in active:
            total = total.intersect(b)
        combined.append(total.relabel("all", float(om)))
        report.extend(_conflicts(active, total, float(om)))
    return BoundSet(w, phases, labels, tuple(tuple(p) for p in per_spec), tuple(combined), tuple(report))


def _conflicts(active: list[Bound], total: Bound, omega: float) -> list[Infeasibility]:
    out = []
    for b in active:
        if not b.feasible:
            out.append(Infeasibility(omega, (b.spec,), "no open-loop magnitude at any phase satisfies it"))
    if out or total.feasible:
        return out
    pairs = []
    for a in range(len(active)):
        for c in range(a + 1, len(active)):
            if not active[a].intersect(active[c]).feasible:
                names = (active[a].spec, active[c].spec)
                pairs.append(Infeasibility(omega, names, "the two bounds do not overlap at any phase"))
    if pairs:
        return pairs
    return [Infeasibility(omega, tuple(b.spec for b in active), "each pair overlaps but all together allow nothing")]
