"""QFT templates: the value sets of an uncertain plant family at chosen frequencies.

Shapes (batch last, like python-control): ``points`` is complex (n_points, n_omega), one column
per frequency, ``nominal`` complex (n_omega,). Per-frequency point counts that differ (boundary
extraction) are returned as lists of 1-D arrays, which :func:`trilayer.runtime.qft.horowitz.bounds`
also accepts.

A plant family is a user function ``plant(params, omega) -> complex (n_members, n_omega)`` where
``params`` maps parameter names to 1-D arrays of length n_members. Members come from a parameter
grid, seeded random sampling or the vertices and edges of the parameter box; interval transfer
functions use their exact value-set boundary (:class:`~trilayer.runtime.qft.interval.IntervalTF`).

Phases in Nichols coordinates. python-control wraps phases and unwraps along frequency only;
a template must instead be contiguous around its nominal point. Each template stores the phase
of every point RELATIVE to the nominal, ``arg(P_i / P0)``: with ``unwrap="nominal"`` (default)
wrapped into (-180, 180] at each frequency; with ``unwrap="frequency"`` unwrapped along the
frequency axis for each member (for densely sampled omega, when a template spans more than
180 degrees, e.g. around an uncertain resonance). The absolute phase is the nominal phase,
unwrapped along frequency, plus the relative phase. Products of independent factors
(:func:`product`) add magnitudes in dB and relative phases: a Minkowski sum in Nichols
coordinates, exact for every pair of points.

Boundaries of non-convex clouds: :func:`~trilayer.runtime.qft.boundaries.nichols_boundary`.

"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np

from .boundaries import nichols_boundary  # noqa: F401 (re-export)
from .interval import IntervalTF
from .validation import check_count, check_omega, complex_array, real_array, short_repr

__all__ = [
    "Template",
    "grid_template",
    "random_template",
    "vertex_template",
    "interval_template",
    "response_template",
    "product",
]  # nichols_boundary is re-exported from boundaries

Plant = Callable[[Mapping[str, np.ndarray], np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Template:
    """Plant values of a family at several frequencies.

    Attributes
    ----------
    omega : numpy.ndarray
        Frequencies in rad/s, shape (n_omega,).
    points : numpy.ndarray
        Complex plant values, shape (n_points, n_omega).
    nominal : numpy.ndarray
        Complex nominal plant values, shape (n_omega,).
    relative_phase_deg : numpy.ndarray
        Phase of ``points / nominal`` in degrees, unwrapped as described in the module
        docstring, shape (n_points, n_omega).
    params : dict of str to numpy.ndarray, optional
        Parameter values of each point (arrays of length n_points), when known.
    disk_radius : numpy.ndarray, optional
        Unstructured multiplicative uncertainty per frequency, shape (n_omega,), in [0, 1):
        every point stands for the plants ``P (1 + delta)``, ``|delta| <= disk_radius``.
        :func:`~trilayer.runtime.qft.horowitz.bounds` accounts for it exactly
        (:meth:`with_disk`).
    """

    omega: np.ndarray
    points: np.ndarray
    nominal: np.ndarray
    relative_phase_deg: np.ndarray
    params: Mapping[str, np.ndarray] | None = None
    disk_radius: np.ndarray | None = None

    def __post_init__(self) -> None:
        w = np.atleast_1d(real_array("Template.omega", self.omega, "rad/s"))
        p = complex_array("Template.points", self.points)
        n = complex_array("Template.nominal", self.nominal).ravel()
        r = real_array("Template.relative_phase_deg", self.relative_phase_deg, "degrees")
        if w.ndim != 1 or p.ndim != 2 or p.shape[1] != w.size or n.size != w.size or r.shape != p.shape:
            raise ValueError(
                f"expected omega (n_omega,), points and relative_phase_deg (n_points, n_omega), nominal "
                f"(n_omega,); got {w.shape}, {p.shape}, {r.shape}, {n.shape}"
            )
        if p.shape[0] == 0:
            raise ValueError("points must hold at least one member")
        for name, arr in (("omega", w), ("points", p), ("nominal", n), ("relative_phase_deg", r)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} contains NaN or infinite values")
        if np.any(p == 0) or np.any(n == 0):
            raise ValueError("points and nominal must be nonzero (Nichols coordinates)")
        for name, arr in (("omega", w), ("points", p), ("nominal", n), ("relative_phase_deg", r)):
            arr = arr.copy()
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.disk_radius is not None:
            rho = np.array(np.broadcast_to(real_array("Template.disk_radius", self.disk_radius), w.shape))
            if not np.all((rho >= 0) & (rho < 1)):
                raise ValueError(f"disk_radius must lie in [0, 1) at every frequency, got "
                                 f"{short_repr(self.disk_radius)}")
            rho.setflags(write=False)
            object.__setattr__(self, "disk_radius", rho)

    def with_disk(self, radius: Any) -> "Template":
        """The same points with unstructured multiplicative uncertainty of ``radius`` around each.

        Parameters
        ----------
        radius : float, array_like or callable
            A constant, one radius per frequency (n_omega,), or a callable of omega, in [0, 1).

        Returns
        -------
        Template
        """
        rho = radius(self.omega) if callable(radius) else radius
        return Template(self.omega, self.points, self.nominal, self.relative_phase_deg, self.params, rho)

    @property
    def n_points(self) -> int:
        """Number of points per frequency."""
        return self.points.shape[0]

    def nominal_nichols(self) -> tuple[np.ndarray, np.ndarray]:
        """Nominal phase (unwrapped along frequency, starting in (-360, 0]) and magnitude in dB.

        Returns
        -------
        phase_deg, mag_db : numpy.ndarray
            Shapes (n_omega,).
        """
        phase = np.rad2deg(np.unwrap(np.angle(self.nominal)))
        phase = phase - 360.0 * np.ceil(phase[0] / 360.0)  # first phase in (-360, 0]
        return phase, 20.0 * np.log10(np.abs(self.nominal))

    def nichols(self) -> tuple[np.ndarray, np.ndarray]:
        """Nichols coordinates of every point: nominal phase plus relative phase, and dB.

        Returns
        -------
        phase_deg, mag_db : numpy.ndarray
            Shapes (n_points, n_omega).
        """
        phase0, _ = self.nominal_nichols()
        return phase0[None, :] + self.relative_phase_deg, 20.0 * np.log10(np.abs(self.points))

    def boundary_indices(self, k: int, alpha: float | None = None) -> np.ndarray:
        """Indices of the ordered boundary points at one frequency (see :func:`nichols_boundary`).

        Parameters
        ----------
        k : int
            Frequency index.
        alpha : float, optional
            Alpha-shape radius (default: automatic).

        Returns
        -------
        numpy.ndarray
            Point indices, counter-clockwise on the Nichols plane.
        """
        if not 0 <= int(k) < self.omega.size:
            raise ValueError(f"k must lie in [0, {self.omega.size}), got {k!r}")
        phase, mag = self.nichols()
        return nichols_boundary(phase[:, k], mag[:, k], alpha)

    def boundaries(self, alpha: float | None = None) -> list[np.ndarray]:
        """Complex boundary points per frequency.

        Parameters
        ----------
        alpha : float, optional
            Alpha-shape radius (default: automatic).

        Returns
        -------
        list of numpy.ndarray
            One 1-D complex array per omega, accepted by
            :func:`trilayer.runtime.qft.horowitz.bounds` (see the module note on when boundary
            points give the full bound).
        """
        return [self.points[self.boundary_indices(k, alpha), k] for k in range(self.omega.size)]


# --------------------------------------------------------------------------------------------
# construction
# --------------------------------------------------------------------------------------------
def _relative_phase(points: np.ndarray, nominal: np.ndarray, unwrap: str) -> np.ndarray:
    rel = np.angle(points / nominal[None, :])
    if unwrap == "frequency":
        rel = np.unwrap(rel, axis=1)
        rel = rel - 2 * np.pi * np.round(rel[:, :1] / (2 * np.pi))  # start within (-180, 180]
    elif unwrap != "nominal":
        raise ValueError(f"unwrap must be 'nominal' or 'frequency', got {unwrap!r}")
    return np.rad2deg(rel)


def response_template(
    points: np.ndarray, nominal: np.ndarray, omega: np.ndarray, unwrap: str = "nominal",
    params: Mapping[str, np.ndarray] | None = None,
) -> Template:
    """Template from precomputed plant values.

    Parameters
    ----------
    points : array_like
        Complex (n_points, n_omega).
    nominal : array_like
        Complex (n_omega,).
    omega : array_like
        (n_omega,) rad/s.
    unwrap : {"nominal", "frequency"}
        Relative-phase rule (module docstring).
    params : dict, optional
        Parameter arrays of the points.

    Returns
    -------
    Template

    Examples
    --------
    >>> import numpy as np
    >>> from trilayer.runtime import qft
    >>> omega = np.array([1.0, 10.0])
    >>> points = np.array([[1 / (1j * w + a) for w in omega] for a in (1.0, 2.0, 4.0)])
    >>> qft.response_template(points, points[0], omega).points.shape
    (3, 2)
    """
    p = complex_array("points", points)
    n = complex_array("nominal", nominal).ravel()
    if p.ndim != 2 or p.shape[1] != n.size:
        raise ValueError(f"points must be (n_points, n_omega={n.size}), got {p.shape}")
    if np.any(n == 0) or not np.all(np.isfinite(n)):
        raise ValueError("nominal must be finite and nonzero")
    return Template(check_omega(omega), p, n, _relative_phase(p, n, unwrap), params)


def _check_ranges(ranges: Mapping[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
    if not ranges:
        raise ValueError("ranges must name at least one parameter")
    out = {}
    for name, rng in ranges.items():
        pair = real_array(f"ranges[{name!r}]", rng)
        if pair.shape != (2,):
            raise ValueError(f"ranges[{name!r}] must be a pair (lo, hi), got {short_repr(rng)}")
        lo, hi = float(pair[0]), float(pair[1])
        if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
            raise ValueError(f"ranges[{name!r}] = {rng!r}; expected finite lo <= hi")
        out[name] = (lo, hi)
    return out


def _evaluate(plant: Plant, params: Mapping[str, np.ndarray], omega: np.ndarray) -> np.ndarray:
    n = len(next(iter(params.values())))
    w = check_omega(omega)
    val = complex_array("plant(params, omega)", plant(params, w))
    if val.shape != (n, w.size):
        raise ValueError(f"plant must return shape (n_members={n}, n_omega={w.size}), got {val.shape}")
    if not np.all(np.isfinite(val)):
        raise ValueError("plant returned NaN or infinite values")
    return val


def _family_template(
    plant: Plant, params: dict[str, np.ndarray], omega: np.ndarray, nominal: Mapping[str, float] | None,
    ranges: dict[str, tuple[float, float]], unwrap: str,
) -> Template:
    nom = {k: 0.5 * (lo + hi) for k, (lo, hi) in ranges.items()} if nominal is None else dict(nominal)
    if set(nom) != set(ranges):
        raise ValueError(f"nominal must give every parameter {sorted(ranges)}, got {sorted(nom)}")
    nom_val = _evaluate(plant, {k: np.array([float(v)]) for k, v in nom.items()}, omega)[0]
    pts = _evaluate(plant, params, omega)
    return response_template(pts, nom_val, omega, unwrap, params)


def grid_template(
    plant: Plant, ranges: Mapping[str, tuple[float, float]], n: int | Mapping[str, int], omega: np.ndarray,
    nominal: Mapping[str, float] | None = None, unwrap: str = "nominal",
    spacing: str | Mapping[str, str] = "linear",
) -> Template:
    """Template from a full parameter grid.

    Parameters
    ----------
    plant : callable
        ``plant(params, omega) -> complex (n_members, n_omega)``.
    ranges : dict
        ``{name: (lo, hi)}``.
    n : int or dict
        Grid points per parameter (>= 1; a fixed parameter takes 1).
    omega : array_like
        Frequencies in rad/s.
    nominal : dict, optional
        Nominal parameters (default: midpoints).
    unwrap : {"nominal", "frequency"}
    spacing : {"linear", "log"} or dict
        Grid spacing of every parameter, or per parameter ``{name: "linear" | "log"}`` (every
        parameter named; log needs a positive range), e.g. a gain spread over decades on a log
        axis and a pole on a linear one.

    Returns
    -------
    Template

    Examples
    --------
    >>> import numpy as np
    >>> from trilayer.runtime import qft
    >>> def plant(p, omega):  # P(s) = k / (s + a), members on axis 0
    ...     return p["k"][:, None] / (1j * omega[None, :] + p["a"][:, None])
    >>> t = qft.grid_template(plant, {"k": (1.0, 10.0), "a": (1.0, 5.0)}, 3, [1.0, 10.0])
    >>> t.points.shape
    (9, 2)
    """
    rng = _check_ranges(ranges)
    if isinstance(n, Mapping) and set(n) != set(rng):
        raise ValueError(f"n must give a count for every parameter {sorted(rng)}, got {sorted(n)}")
    counts = {k: check_count(f"n[{k!r}]" if isinstance(n, Mapping) else "n", n[k] if isinstance(n, Mapping) else n, 1)
              for k in rng}
    kinds = _spacings(spacing, rng)
    axes = []
    for k, (lo, hi) in rng.items():
        if kinds[k] == "log":
            if lo <= 0:
                raise ValueError(f"log spacing needs positive ranges; ranges[{k!r}] = {(lo, hi)}")
            axes.append(np.geomspace(lo, hi, counts[k]))
        else:
            axes.append(np.linspace(lo, hi, counts[k]))
    mesh = np.meshgrid(*axes, indexing="ij")
    params = {k: m.ravel() for k, m in zip(rng, mesh)}
    return _family_template(plant, params, omega, nominal, rng, unwrap)


def _spacings(spacing: Any, rng: Mapping[str, tuple[float, float]]) -> dict[str, str]:
    """``{name: "linear" | "log"}`` for every parameter of ``rng`` from one or per-parameter spacings."""
    if isinstance(spacing, Mapping):
        if set(spacing) != set(rng):
            raise ValueError(f"spacing must name every parameter {sorted(rng)}, got {sorted(spacing)}")
        kinds = dict(spacing)
    else:
        kinds = {k: spacing for k in rng}
    for k, v in kinds.items():
        if v not in ("linear", "log"):
            raise ValueError(f"spacing[{k!r}] must be 'linear' or 'log', got {v!r}")
    return kinds


def random_template(
    plant: Plant, ranges: Mapping[str, tuple[float, float]], n: int, omega: np.ndarray,
    seed: int | None = 0, nominal: Mapping[str, float] | None = None, unwrap: str = "nominal",
    include_vertices: bool = True,
) -> Template:
    """Template from ``n`` uniformly sampled parameter sets (seeded), plus the box vertices.

    Parameters
    ----------
    plant, ranges, omega, nominal, unwrap
        As in :func:`grid_template`.
    n : int
        Number of random members (>= 1).
    seed : int or None
        Seed of :func:`numpy.random.default_rng`.
    include_vertices : bool
        Append the ``2**n_params`` box vertices (extreme members are often on the boundary).

    Returns
    -------
    Template

    Examples
    --------
    >>> import numpy as np
    >>> from trilayer.runtime import qft
    >>> def plant(p, omega):  # P(s) = k / (s + a), members on axis 0
    ...     return p["k"][:, None] / (1j * omega[None, :] + p["a"][:, None])
    >>> t = qft.random_template(plant, {"k": (1.0, 10.0), "a": (1.0, 5.0)}, 20, [1.0, 10.0], seed=1)
    >>> t.points.shape
    (24, 2)
    """
    rng = _check_ranges(ranges)
    n = check_count("n", n, 1)
    gen = np.random.default_rng(seed)
    params = {k: gen.uniform(lo, hi, int(n)) for k, (lo, hi) in rng.items()}
    if include_vertices:
        verts = _vertices(rng)
        params = {k: np.concatenate([params[k], verts[k]]) for k in rng}
    return _family_template(plant, params, omega, nominal, rng, unwrap)


def _vertices(rng: dict[str, tuple[float, float]]) -> dict[str, np.ndarray]:
    names = list(rng)
    bits = (np.arange(2 ** len(names))[:, None] >> np.arange(len(names))[None, :]) & 1
    return {k: np.where(bits[:, i] == 1, rng[k][1], rng[k][0]) for i, k in enumerate(names)}


def vertex_template(
    plant: Plant, ranges: Mapping[str, tuple[float, float]], omega: np.ndarray, edge_points: int = 0,
    nominal: Mapping[str, float] | None = None, unwrap: str = "nominal",
) -> Template:
    """Template from the vertices of the parameter box and, optionally, points along its edges.

    Parameters
    ----------
    plant, ranges, omega, nominal, unwrap
        As in :func:`grid_template`.
    edge_points : int
        Interior points per box edge (0: vertices only). There are ``d 2**(d-1)`` edges.

    Returns
    -------
    Template

    Examples
    --------
    >>> import numpy as np
    >>> from trilayer.runtime import qft
    >>> def plant(p, omega):  # P(s) = k / (s + a), members on axis 0
    ...     return p["k"][:, None] / (1j * omega[None, :] + p["a"][:, None])
    >>> t = qft.vertex_template(plant, {"k": (1.0, 10.0), "a": (1.0, 5.0)}, [1.0, 10.0])
    >>> t.points.shape
    (4, 2)
    """
    rng = _check_ranges(ranges)
    edge_points = check_count("edge_points", edge_points, 0)
    verts = _vertices(rng)
    names = list(rng)
    params = {k: [verts[k]] for k in names}
    if edge_points:
        t = np.arange(1, edge_points + 1) / (edge_points + 1)
        n_v = 2 ** len(names)
        for i, k in enumerate(names):
            start = np.flatnonzero((np.arange(n_v) >> i) & 1 == 0)  # edge along parameter k
            for other in names:
                base = verts[other][start]
                if other == k:
                    lo, hi = rng[k]
                    params[other].append(np.repeat(lo + 0 * base, t.size) + np.tile(t, base.size) * (hi - lo))
                else:
                    params[other].append(np.repeat(base, t.size))
    params = {k: np.concatenate(v) for k, v in params.items()}
    return _family_template(plant, params, omega, nominal, rng, unwrap)


def interval_template(itf: IntervalTF, omega: np.ndarray, n_edge: int = 16, unwrap: str = "nominal") -> Template:
    """Template of an interval transfer function: its exact value-set boundary points.

    Parameters
    ----------
    itf : IntervalTF
    omega : array_like
        Frequencies in rad/s (> 0 for a nonzero nominal phase reference).
    n_edge : int
        Samples per Kharitonov rectangle edge (see :meth:`IntervalTF.value_set`).
    unwrap : {"nominal", "frequency"}

    Returns
    -------
    Template
        ``32 n_edge`` points per frequency containing the value-set boundary; the nominal is
        the midpoint transfer function.

    Examples
    --------
    >>> from trilayer.runtime import qft
    >>> itf = qft.IntervalTF([1.0], [2.0], [1.0, 1.0], [1.0, 3.0])  # [1, 2] / (s + [1, 3])
    >>> t = qft.interval_template(itf, [1.0, 10.0], n_edge=4)
    >>> t.points.shape[1]
    2
    """
    if not isinstance(itf, IntervalTF):
        raise TypeError(f"itf must be an IntervalTF, got {type(itf).__name__}")
    w = check_omega(omega)
    points, _ = itf.value_set(w, n_edge)
    mid_num = 0.5 * (itf.num_lo + itf.num_hi)
    mid_den = 0.5 * (itf.den_lo + itf.den_hi)
    nominal = IntervalTF.response(w, mid_num, mid_den)[0]
    return response_template(points, nominal, w, unwrap)


def product(a: Template, b: Template, boundary: bool = False, alpha: float | None = None) -> Template | list:
    """Template of the product of two independent factors: Minkowski sum in Nichols coordinates.

    Parameters
    ----------
    a, b : Template
        Factors at the same frequencies.
    boundary : bool
        If True, combine only the boundary points of each factor (the boundary of a Minkowski
        sum lies in the sum of the boundaries); then the result has different point counts per
        frequency and is returned as a list of Templates, one per frequency.
    alpha : float, optional
        Alpha-shape radius for the boundaries.

    Returns
    -------
    Template, or list of Template (one single-frequency template per omega) when ``boundary``.
    """
    for name, t in (("a", a), ("b", b)):
        if not isinstance(t, Template):
            raise TypeError(f"{name} must be a Template, got {type(t).__name__}")
    if not np.array_equal(a.omega, b.omega):
        raise ValueError("a and b must be given at the same omega")
    if not boundary:
        return _pairwise(a, b, np.arange(a.n_points), np.arange(b.n_points), slice(None))
    out = []
    for k in range(a.omega.size):
        out.append(_pairwise(a, b, a.boundary_indices(k, alpha), b.boundary_indices(k, alpha), slice(k, k + 1)))
    return out


def _pairwise(a: Template, b: Template, ia: np.ndarray, ib: np.ndarray, cols: slice) -> Template:
    pa, pb = a.points[ia][:, None, cols], b.points[ib][None, :, cols]
    ra, rb = a.relative_phase_deg[ia][:, None, cols], b.relative_phase_deg[ib][None, :, cols]
    points = (pa * pb).reshape(-1, pa.shape[-1])
    rel = (ra + rb).reshape(-1, pa.shape[-1])
    return Template(a.omega[cols], points, a.nominal[cols] * b.nominal[cols], rel)
