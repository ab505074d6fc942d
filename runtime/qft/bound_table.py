"""Horowitz bounds as one table of allowed magnitude intervals, for the loop shaper.

:class:`BoundTable` stacks the bounds of a design (one intersected bound per design frequency,
on one phase grid) into arrays ``lo``, ``hi`` ``(n_f, n_p, n_i)`` so that the margins of many
candidate loops are one numpy expression (:meth:`BoundTable.margins`); the exact verdict uses
each bound's own ``margin_db`` / ``allows``. :func:`bound_margins` is the public margin query.
Part of :mod:`~trilayer.runtime.qft.loopshape`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from .validation import complex_array, real_array

__all__ = ["BoundTable", "bound_margins"]

_CAP_DB = 120.0  # margins are clipped to +-_CAP_DB (an unbounded interval has infinite margin)


@dataclasses.dataclass(frozen=True)
class BoundTable:
    """All bounds of a design, one (intersected) bound per design frequency, stacked: the
    loop shaper's vectorised view of the bounds (:meth:`from_bounds` builds it).

    Attributes
    ----------
    omega : numpy.ndarray
        Design frequencies ``(n_f,)``, rad/s, ascending.
    phases : numpy.ndarray
        The shared phase grid ``(n_p,)``, deg, ascending.
    lo, hi : numpy.ndarray
        Allowed magnitude intervals ``(n_f, n_p, n_i)``, dB; padding intervals have ``lo > hi``.
    bounds : tuple
        The intersected Bound objects, one per frequency.
    labels : tuple of str
        Specification names per frequency.
    components : tuple
        Per frequency: the original bounds that were intersected.
    """

    omega: np.ndarray
    phases: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    bounds: tuple
    labels: tuple
    components: tuple = ()

    def margins(self, loop: np.ndarray, smooth: bool = False) -> np.ndarray:
        """Signed distance in dB of the nominal loop values to the edge of the allowed region.

        Parameters
        ----------
        loop : numpy.ndarray
            ``loop[..., i]`` the nominal loop at ``omega[i]``.
        smooth : bool
            False: between two grid phases the smaller of the two margins (a positive margin
            never claims more than the grid computed). True: linear interpolation in phase
            between the two (continuous in the loop value: the optimiser's constraints; the
            verdict never uses it).

        Returns
        -------
        numpy.ndarray
            > 0 inside, < 0 outside (the distance to the nearest allowed interval), clipped to
            +-120 dB; the shape of ``loop``.
        """
        with np.errstate(divide="ignore"):
            mag_raw = 20.0 * np.log10(np.abs(loop))
        mag = np.clip(mag_raw, -1e6, 1e6)  # keeps inf - inf out of the interval arithmetic
        ph = np.degrees(np.angle(loop))
        grid = self.phases
        ph = grid[0] + np.mod(ph - grid[0], 360.0)  # into [grid0, grid0 + 360)
        n_p = grid.size
        j = np.clip(np.searchsorted(grid, ph, side="right") - 1, 0, n_p - 1)
        on_grid = np.abs(ph - grid[j]) <= 1e-9
        # the same neighbour rule as Bound.allows: the wrap-around pair counts as neighbours
        # when its gap is no wider than the widest gap inside the grid
        wrap_gap = grid[0] + 360.0 - grid[-1]
        spacing = np.max(np.diff(grid)) if n_p > 1 else 0.0
        cyclic = 0.0 < wrap_gap <= spacing * (1 + 1e-12)
        k = np.where(on_grid, j, j + 1)
        beyond = k >= n_p
        k = np.where(beyond, 0, k)  # between the last grid phase and the first one + 360
        f = np.broadcast_to(np.arange(self.omega.size), mag.shape)
        m_j = np.clip(self._signed(f, j, mag), -_CAP_DB, _CAP_DB)
        m_k = np.clip(self._signed(f, k, mag), -_CAP_DB, _CAP_DB)
        if smooth:
            gap = np.mod(grid[k] - grid[j], 360.0)
            t = np.where(gap > 0, np.mod(ph - grid[j], 360.0) / np.where(gap > 0, gap, 1.0), 0.0)
            m = (1.0 - t) * m_j + t * m_k
        else:
            m = np.minimum(m_j, m_k)
        if not cyclic:
            m = np.where(beyond & ~on_grid, -_CAP_DB, m)
        m = np.where(np.isnan(mag_raw), -_CAP_DB, m)
        return np.clip(m, -_CAP_DB, _CAP_DB)

    def exact_margins(self, loop: np.ndarray) -> np.ndarray:
        """:meth:`margins` from each bound's own ``margin_db`` (exact at any phase for bounds
        with a closed form, the grid rule otherwise): the sign agrees with ``Bound.allows``.
        One call per frequency, vectorised over the leading axes.

        Parameters
        ----------
        loop : numpy.ndarray
            ``loop[..., i]`` the nominal loop at ``omega[i]``.

        Returns
        -------
        numpy.ndarray
            Margins (dB), the shape of ``loop``.
        """
        loop = np.asarray(loop, complex)
        out = np.full(loop.shape, -_CAP_DB)
        ok = np.isfinite(loop) & (loop != 0)
        with np.errstate(divide="ignore"):
            mag = np.where(ok, 20.0 * np.log10(np.where(ok, np.abs(loop), 1.0)), 0.0)
        ph = np.degrees(np.angle(loop))
        for f, b in enumerate(self.bounds):
            if not hasattr(b, "margin_db"):  # a Bound-like object without it: the grid rule
                out[..., f] = self.margins(loop)[..., f]
                continue
            out[..., f] = np.where(ok[..., f], b.margin_db(ph[..., f], mag[..., f]), -_CAP_DB)
        return np.clip(np.nan_to_num(out, nan=-_CAP_DB, neginf=-_CAP_DB), -_CAP_DB, _CAP_DB)

    @classmethod
    def from_bounds(cls, bounds: Any) -> "BoundTable":
        """The table of a BoundSet (its per-specification bounds) or of a sequence of Bounds;
        bounds at one frequency are intersected.

        Parameters
        ----------
        bounds : BoundSet or sequence of Bound
            Every bound labelled with its frequency, all on one phase grid.

        Returns
        -------
        BoundTable
        """
        bounds = _as_bound_list(bounds)
        if not bounds:
            raise ValueError("bounds must contain at least one Bound")
        for i, b in enumerate(bounds):
            for attr in ("omega", "phases_deg", "intervals", "allows", "intersect"):
                if not hasattr(b, attr):
                    raise TypeError(f"bounds[{i}] has no attribute {attr!r}: expected a qft Bound")
            if b.omega is None:
                raise ValueError(
                    f"bounds[{i}] ({b.spec}) has no frequency: use Bound.with_omega(omega) or "
                    "qft.bounds(...), which labels its bounds"
                )
        omegas = np.array([float(b.omega) for b in bounds])
        if not np.all(np.isfinite(omegas)) or np.any(omegas <= 0):
            raise ValueError(f"bound frequencies must be finite and > 0, got {omegas}")
        order = np.argsort(omegas, kind="stable")
        groups: list[list[Any]] = []
        for i in order:
            if groups and np.isclose(float(groups[-1][0].omega), omegas[i], rtol=1e-9):
                groups[-1].append(bounds[i])
            else:
                groups.append([bounds[i]])
        merged, labels = [], []
        for g in groups:
            b = g[0]
            for other in g[1:]:
                b = b.intersect(other)
            merged.append(b)
            labels.append("+".join(str(x.spec) for x in g))
        phases = np.asarray(merged[0].phases_deg, float)
        for b in merged[1:]:
            if np.asarray(b.phases_deg).shape != phases.shape or not np.allclose(b.phases_deg, phases):
                raise ValueError("all bounds must share one phase grid (phases_deg)")
        n_i = max(np.asarray(b.intervals).shape[1] for b in merged)
        lo = np.full((len(merged), phases.size, n_i), np.inf)
        hi = np.full((len(merged), phases.size, n_i), -np.inf)
        for f, b in enumerate(merged):
            iv = np.asarray(b.intervals, float)
            lo[f, :, : iv.shape[1]] = iv[..., 0]
            hi[f, :, : iv.shape[1]] = iv[..., 1]
        om = np.array([float(b.omega) for b in merged])
        return cls(om, phases, lo, hi, tuple(merged), tuple(labels),
                   tuple(tuple(g) for g in groups))

    def extended(self, factors: Sequence[float]) -> "BoundTable":
        """The highest-frequency bound repeated at ``omega_last * factor`` (factors > 1): beyond
        the last design frequency the template of a strictly proper family stops changing
        shape (QFT's high-frequency bound), and this keeps the optimiser from hiding gain
        above the last bound.

        Parameters
        ----------
        factors : sequence of float
            Multiples of the last design frequency (those <= 1 are ignored).

        Returns
        -------
        BoundTable
        """
        given = real_array("extend_last", factors).ravel()
        if not np.all(np.isfinite(given)):
            raise ValueError(f"extend_last: expected finite factors of the last design frequency, got {given!r}")
        f = np.sort(given[given > 1.0])
        if f.size == 0:
            return self
        w_new = self.omega[-1] * f
        last = self.bounds[-1]
        rep = lambda a: np.concatenate([a, np.repeat(a[-1:], f.size, axis=0)])  # noqa: E731
        return BoundTable(
            np.concatenate([self.omega, w_new]), self.phases, rep(self.lo), rep(self.hi),
            self.bounds + tuple(last.with_omega(float(w)) for w in w_new),
            self.labels + tuple(f"{self.labels[-1]} (extended)" for _ in w_new),
            self.components + tuple(self.components[-1] for _ in w_new),
        )

    def rows_at(self, omega: np.ndarray, rows: np.ndarray, tag: str) -> "BoundTable":
        """A table whose row ``i`` is this table's row ``rows[i]`` placed at ``omega[i]``.

        Parameters
        ----------
        omega : numpy.ndarray
            New frequencies (rad/s).
        rows : numpy.ndarray of int
            Source row per new frequency.
        tag : str
            Appended to the labels, in parentheses.

        Returns
        -------
        BoundTable
        """
        return BoundTable(
            omega, self.phases, self.lo[rows], self.hi[rows],
            tuple(self.bounds[r].with_omega(float(w)) for r, w in zip(rows, omega)),
            tuple(f"{self.labels[r]} ({tag})" for r in rows),
            tuple(self.components[r] for r in rows),
        )

    def merged(self, other: "BoundTable") -> "BoundTable":
        """Rows of both tables, sorted by frequency.

        Parameters
        ----------
        other : BoundTable
            A table on the same phase grid.

        Returns
        -------
        BoundTable
        """
        order = np.argsort(np.concatenate([self.omega, other.omega]), kind="stable")
        n_i = max(self.lo.shape[2], other.lo.shape[2])

        def pad(a: np.ndarray, fill: float) -> np.ndarray:
            out = np.full(a.shape[:2] + (n_i,), fill)
            out[..., : a.shape[2]] = a
            return out

        lo = np.concatenate([pad(self.lo, np.inf), pad(other.lo, np.inf)])[order]
        hi = np.concatenate([pad(self.hi, -np.inf), pad(other.hi, -np.inf)])[order]
        pick = lambda a, b: tuple((tuple(a) + tuple(b))[i] for i in order)  # noqa: E731
        return BoundTable(np.concatenate([self.omega, other.omega])[order], self.phases, lo, hi,
                           pick(self.bounds, other.bounds), pick(self.labels, other.labels),
                           pick(self.components, other.components))

    def _signed(self, f: np.ndarray, j: np.ndarray, mag: np.ndarray) -> np.ndarray:
        # empty (padding) intervals [+inf, -inf] give -inf, so no mask is needed
        lo, hi = self.lo[f, j], self.hi[f, j]  # (..., n_i)
        return np.max(np.minimum(mag[..., None] - lo, hi - mag[..., None]), axis=-1)

    def allowed(self, loop: np.ndarray) -> np.ndarray:
        """Exact check with each bound's own ``allows`` (one call per design frequency).

        Parameters
        ----------
        loop : numpy.ndarray
            ``(n_f,)`` nominal loop values at :attr:`omega`.

        Returns
        -------
        numpy.ndarray of bool
            ``(n_f,)``.
        """
        mag = 20.0 * np.log10(np.abs(loop))
        ph = np.degrees(np.angle(loop))
        ph = np.mod(ph, 360.0) - 360.0  # the bounds' convention: phases in [-360, 0]
        return np.array([bool(np.all(b.allows(p, m))) for b, p, m in zip(self.bounds, ph, mag)])


def _as_bound_list(bounds: Any) -> list[Any]:
    """A BoundSet (its per-specification bounds) or a sequence of Bounds -> list of Bounds."""
    if hasattr(bounds, "per_spec") and hasattr(bounds, "combined"):
        out = [b for row in bounds.per_spec for b in row if b is not None]
        return out if out else list(bounds.combined)
    if isinstance(bounds, (str, bytes)) or not hasattr(bounds, "__iter__"):
        raise TypeError(f"bounds must be a BoundSet or a sequence of Bound, got {bounds!r}")
    return list(bounds)


def bound_margins(bounds: Sequence[Any], loop_values: Any) -> np.ndarray:
    """Margins in dB of nominal open-loop values against bounds.

    Parameters
    ----------
    bounds : sequence of Bound
        Bounds (several at one frequency are intersected), sorted by frequency internally.
    loop_values : array_like of complex, shape (..., n_frequencies)
        ``L0(j omega_i)`` at the distinct bound frequencies in ascending order.

    Returns
    -------
    numpy.ndarray
        Signed margin per frequency: > 0 allowed (distance to the nearest edge of the allowed
        interval, dB), < 0 forbidden (distance to the nearest allowed interval), clipped to
        +-120 dB. From each bound's ``Bound.margin_db``: exact at any phase for bounds that
        carry their closed form, so the sign agrees with ``Bound.allows``.
    """
    table = BoundTable.from_bounds(bounds)
    lv = complex_array("loop_values", loop_values)
    if not np.all(np.isfinite(lv)):
        raise ValueError("loop_values: contains NaN or inf; a margin cannot be measured there")
    if lv.shape[-1:] != table.omega.shape:
        raise ValueError(
            f"loop_values must end with the {table.omega.size} bound frequencies, got {lv.shape}"
        )
    return table.exact_margins(lv)
