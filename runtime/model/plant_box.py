"""The actuator family over a parameter box, with rigorous enclosures for certification.

Members ``P(s) = k g (Y(s)/s) H(s; m)`` (see :mod:`trilayer.runtime.model.plant`): ``Y`` an
interval admittance (independent coefficient intervals, e.g. Eq. 11) and ``m`` the tip mass in
an interval. :class:`ActuatorBox` is a :class:`trilayer.runtime.qft.certify.BoxPlant`.

How the tip mass is bounded. The tip mass enters the FEM mass matrix as a rank-one term,
``M(m) = M_0 + m e e^T`` (``e`` the tip deflection DOF; generated ``tip_mass_matrix``). With the
unloaded modes ``(lambda_k, v_k)`` (``V^T M_0 V = 1``), tip deflections ``phi_k = e^T v_k`` and
participations ``q_k = F^T v_k``, a loaded mode with eigenvalue ``lambda`` is
``v ~ sum_k v_k phi_k / (lambda_k - lambda)`` and ``lambda m S_1(lambda) = 1`` (the secular
equation), ``S_1 = sum phi_k^2 / (lambda_k - lambda)``. Its residue ``r = (e^T v)(F^T v) / (v^T M v)``
is therefore a function of ``lambda`` alone; multiplied through by ``d^2``, ``d = lambda_j - lambda``::

    r_j = (phi_j^2 + d A_1) (phi_j q_j + d A_q) / (phi_j^2 + d^2 A_2 + d (phi_j^2 + d A_1) / lambda)

with ``A_1 = sum_{k != j} phi_k^2 / (lambda_k - lambda)``, ``A_q = sum_{k != j} phi_k q_k / (...)``,
``A_2 = sum_{k != j} phi_k^2 / (...)^2`` - smooth on the mode's eigenvalue interval, evaluated in
interval arithmetic. The eigenvalues fall monotonically as mass is added (the Rayleigh quotient
of every vector grows with ``M``) and interlace the unloaded ones, so over ``[m_a, m_b]`` mode
``j`` has ``lambda in [lambda_j(m_b), lambda_j(m_a)]`` within ``(lambda_{j-1}(0), lambda_j(0)]``.
The eigenvalues at the interval ends and the unloaded modal data come from the package's
eigen-solver (:func:`~trilayer.runtime.model.fem.from_parameters`, relative accuracy better than
1e-13, checked against mpmath) and are widened by a relative :data:`EIGEN_RTOL`. The modal
damping ratio is the parameter set's (the same for every mode, independent of ``m``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np

from trilayer.generated.coupling import moment_gain
from trilayer.runtime.model import fem
from trilayer.runtime.model import plant as _plant
from trilayer.runtime.model.params import Parameters
from trilayer.runtime.qft.certify import IntervalTFPlant
from trilayer.runtime.qft.enclosures import Interval, Rect, Sector, down, up
from trilayer.runtime.qft.interval import IntervalTF

__all__ = ["ActuatorBox", "EIGEN_RTOL"]

#: Relative widening of every eigenvalue and modal quantity taken from the eigen-solver.
EIGEN_RTOL = 1e-10


def _widen(x: np.ndarray, rtol: float = EIGEN_RTOL) -> Interval:
    x = np.asarray(x, float)
    return Interval(down(x - rtol * np.abs(x)), up(x + rtol * np.abs(x)))


def _isum(x: Interval, axis: int) -> Interval:
    """Sum along ``axis`` with the float summation error bound ``(n - 1) u sum |x|``."""
    n = x.lo.shape[axis]
    with np.errstate(invalid="ignore", over="ignore"):  # inf - inf: NaN, an unbounded (never closed) cell
        err = (n + 1) * np.finfo(float).eps * np.sum(np.maximum(np.abs(x.lo), np.abs(x.hi)), axis=axis)
        return Interval(down(np.sum(x.lo, axis=axis) - err), up(np.sum(x.hi, axis=axis) + err))


@dataclass(frozen=True)
class ActuatorBox:
    """The actuator's plant family over ``admittance coefficients x [m_lo, m_hi]``.

    Parameters
    ----------
    params : Parameters
        Beam, coupling and damping.
    admittance : IntervalTF
        ``Y(s)`` in A/V with a zero at ``s = 0`` (the numerator's constant coefficient 0), e.g.
        :func:`trilayer.runtime.paper.tables.eq11`.
    tip_mass : (float, float)
        kg, ``0 <= lo <= hi``.
    units : str
        ``"m"`` or ``"mm"``.
    n_elements : int
        FEM elements (all ``2 n_elements`` modes are kept, as :func:`~.plant.family` does).
    """

    params: Parameters
    admittance: IntervalTF
    tip_mass: tuple[float, float]
    units: str = "mm"
    n_elements: int = 6
    names: tuple[str, ...] = field(init=False)
    lo: np.ndarray = field(init=False)
    hi: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.admittance, IntervalTF):
            raise TypeError(f"admittance must be an IntervalTF, got {type(self.admittance).__name__}")
        y = self.admittance
        if y.num_lo[-1] != 0 or y.num_hi[-1] != 0:
            raise ValueError(f"admittance: the numerator's constant coefficient must be 0 (Y(0) = 0), got "
                             f"[{y.num_lo[-1]}, {y.num_hi[-1]}]")
        m = np.asarray(self.tip_mass, float)
        if m.shape != (2,) or not np.all(np.isfinite(m)) or not 0 <= m[0] <= m[1]:
            raise ValueError(f"tip_mass must be (lo, hi) kg with 0 <= lo <= hi, got {self.tip_mass!r}")
        if self.units not in _plant.UNITS:
            raise ValueError(f"units must be one of {sorted(_plant.UNITS)}, got {self.units!r}")
        q = IntervalTFPlant(IntervalTF(y.num_lo[:-1], y.num_hi[:-1], y.den_lo, y.den_hi))
        b0 = fem.from_parameters(self.params, n_elements=self.n_elements, tip_mass=np.zeros(1))
        p = self.params
        scale = _plant.UNITS[self.units] * float(moment_gain(p.E_ppy, p.alpha, p.h_ppy, p.h_pvdf, p.length))
        n_y = y.num_lo.size
        names = tuple(f"Y.{n}" for n in q.names)
        object.__setattr__(self, "names", names + ("tip_mass",))
        object.__setattr__(self, "lo", np.concatenate([q.lo, m[:1]]))
        object.__setattr__(self, "hi", np.concatenate([q.hi, m[1:]]))
        object.__setattr__(self, "_q", q)
        object.__setattr__(self, "_n_y", n_y)
        object.__setattr__(self, "_scale", scale)
        object.__setattr__(self, "_lam0", b0.omega[:, 0] ** 2)
        object.__setattr__(self, "_phi", b0.tip_shape[:, 0].copy())
        object.__setattr__(self, "_part", b0.participation[:, 0].copy())
        object.__setattr__(self, "_zeta", float(np.asarray(b0.damping_ratio)[0, 0]))
        if not np.allclose(b0.damping_ratio, self._zeta, rtol=0, atol=0):
            raise ValueError("ActuatorBox needs one damping ratio for every mode")

    # ---- modal data -------------------------------------------------------------------------
    def eigenvalues(self, tip_mass: np.ndarray) -> np.ndarray:
        """``omega_j^2`` of every mode at the given tip masses, ``(n_modes, n)``.

        Parameters
        ----------
        tip_mass : numpy.ndarray
            kg, ``(n,)``.

        Returns
        -------
        numpy.ndarray
        """
        m = np.asarray(tip_mass, float)
        u, inv = np.unique(m, return_inverse=True)
        lam = fem.from_parameters(self.params, n_elements=self.n_elements, tip_mass=u).omega ** 2
        return lam[:, inv.reshape(-1)]

    def residues(self, lam: Interval) -> Interval:
        """Enclosure of the modal residues over eigenvalue intervals (the rank-one formula).

        Parameters
        ----------
        lam : Interval
            Eigenvalue intervals ``(n, n_modes)``, mode ``j`` inside
            ``(lambda_{j-1}(0), lambda_j(0)]``.

        Returns
        -------
        Interval
            ``r_j``, ``(n, n_modes)``.
        """
        lam0 = _widen(self._lam0)
        phi, part = _widen(self._phi), _widen(self._part)
        n_modes = self._lam0.size
        other = ~np.eye(n_modes, dtype=bool)                                   # (j, k)
        lk = Interval(lam0.lo[None, None, :], lam0.hi[None, None, :])
        lj = Interval(lam.lo[:, :, None], lam.hi[:, :, None])
        den = lk - lj                                                          # (n, j, k)
        den = Interval(np.where(other, den.lo, 1.0), np.where(other, den.hi, 1.0))
        inv = den.reciprocal()
        phi2 = phi.square()
        pq = phi * part
        mask = Interval(other.astype(float), other.astype(float))
        a1 = _isum(Interval(phi2.lo[None, None, :], phi2.hi[None, None, :]) * inv * mask, 2)
        aq = _isum(Interval(pq.lo[None, None, :], pq.hi[None, None, :]) * inv * mask, 2)
        a2 = _isum(Interval(phi2.lo[None, None, :], phi2.hi[None, None, :]) * inv.square() * mask, 2)
        d = Interval(np.maximum(down(lam0.lo[None, :] - lam.hi), 0.0), up(lam0.hi[None, :] - lam.lo))
        p2j = Interval(np.broadcast_to(phi2.lo, d.lo.shape), np.broadcast_to(phi2.hi, d.lo.shape))
        pqj = Interval(np.broadcast_to(pq.lo, d.lo.shape), np.broadcast_to(pq.hi, d.lo.shape))
        num1 = p2j + d * a1
        num2 = pqj + d * aq
        den_r = p2j + d.square() * a2 + d * num1 / lam
        return num1 * num2 / den_r

    def _lambda(self, m_lo: np.ndarray, m_hi: np.ndarray) -> Interval:
        """Eigenvalue intervals ``(n, n_modes)`` over ``[m_lo, m_hi]`` (monotone, interlacing)."""
        both = self.eigenvalues(np.concatenate([m_lo, m_hi]))
        n = m_lo.size
        hi = _widen(both[:, :n].T).hi
        lo = _widen(both[:, n:].T).lo
        lam0 = self._lam0
        floor = np.concatenate([[0.0], lam0[:-1]])
        return Interval(np.maximum(lo, floor[None, :]), np.minimum(hi, up(lam0 * (1 + EIGEN_RTOL))[None, :]))

    # ---- BoxPlant ----------------------------------------------------------------------------
    def corner_frequencies(self) -> list[float]:
        """Natural frequencies (unloaded and at the heaviest tip mass), rad/s.

        Returns
        -------
        list of float
        """
        heavy = self.eigenvalues(np.array([self.hi[-1]]))[:, 0]
        return list(np.sqrt(self._lam0)) + [float(np.sqrt(heavy[0]))]

    def enclose(self, lo: np.ndarray, hi: np.ndarray, w_lo: np.ndarray, w_hi: np.ndarray) -> Sector:
        """Sector containing ``P(j w)`` for every member of each sub-box and ``w`` in each interval.

        Parameters
        ----------
        lo, hi : numpy.ndarray
            Sub-boxes ``(n, d)`` (admittance coefficients, then the tip mass).
        w_lo, w_hi : numpy.ndarray
            Frequency intervals ``(n,)``; ``w_hi = inf`` gives the tail bound.

        Returns
        -------
        Sector
        """
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        w_lo, w_hi = np.asarray(w_lo, float), np.asarray(w_hi, float)
        q = self._q.enclose(lo[:, :-1], hi[:, :-1], w_lo, w_hi)
        # the modal data depend on the tip-mass interval only: once per distinct interval
        ends, inv = np.unique(np.stack([lo[:, -1], hi[:, -1]], axis=1), axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        lam_u = self._lambda(ends[:, 0], ends[:, 1])
        r_u = self.residues(lam_u)
        lam = Interval(lam_u.lo[inv], lam_u.hi[inv])
        r = Interval(r_u.lo[inv], r_u.hi[inv])
        tail = ~np.isfinite(w_hi)
        wh = np.where(tail, w_lo, w_hi)
        w = Interval(w_lo[:, None], wh[:, None])
        re = lam - w.square()
        im = lam.sqrt() * w * (2.0 * self._zeta)
        term = Rect(re, im).to_sector().inverse().to_rect().scale(r)
        h = Rect(_isum(term.re, 1), _isum(term.im, 1)).to_sector()
        if np.any(tail):
            gap = Interval.point(w_lo[:, None]).square() - Interval(lam.hi, lam.hi)
            with np.errstate(divide="ignore"):
                each = np.where(gap.lo > 0, up(r.abs_max() / np.where(gap.lo > 0, gap.lo, 1.0)), np.inf)
            bound = _isum(Interval(each, each), 1).hi
            h = Sector(Interval(np.where(tail, 0.0, h.r.lo), np.where(tail, bound, h.r.hi)),
                       Interval(np.where(tail, -np.pi, h.t.lo), np.where(tail, 3 * np.pi, h.t.hi)))
        return Sector.from_real(np.full(w_lo.shape, self._scale)) * q * h

    def evaluate(self, x: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """``P(j omega_i)`` of members ``x_i``: the FEM at each tip mass, the admittance by Horner.

        Parameters
        ----------
        x : numpy.ndarray
            Members ``(n, d)``.
        omega : numpy.ndarray
            One frequency per member, ``(n,)``.

        Returns
        -------
        numpy.ndarray
            Complex ``(n,)``.
        """
        x = np.atleast_2d(np.asarray(x, float))
        w = np.asarray(omega, float)
        u, inv = np.unique(x[:, -1], return_inverse=True)
        b = fem.from_parameters(self.params, n_elements=self.n_elements, tip_mass=u)
        wn, res = b.omega[:, inv.reshape(-1)], b.residues[:, inv.reshape(-1)]
        zeta = b.damping_ratio[:, inv.reshape(-1)]
        h = np.sum(res / (wn * wn - w * w + 2j * zeta * wn * w), axis=0)
        return self._scale * self._q.evaluate(x[:, :-1], w) * h

    def coefficients(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Admittance coefficients ``Y`` (numerator with its zero constant term, denominator) of members.

        Parameters
        ----------
        x : numpy.ndarray
            Members ``(n, d)``.

        Returns
        -------
        num, den : numpy.ndarray
            ``(n, n_num)`` and ``(n, n_den)``, descending powers.
        """
        x = np.atleast_2d(np.asarray(x, float))
        c, _ = self._q._coefficients(x[:, :-1], x[:, :-1])
        n = self._n_y - 1
        num = np.concatenate([c[:, :n], np.zeros((c.shape[0], 1))], axis=1)
        return num, c[:, n:]

    def family(self, x: np.ndarray) -> _plant.PlantFamily:
        """Members ``x`` as a :class:`~.plant.PlantFamily` (the package's own plant path).

        Parameters
        ----------
        x : numpy.ndarray
            Members ``(n, d)``.

        Returns
        -------
        PlantFamily
        """
        x = np.atleast_2d(np.asarray(x, float))
        num, den = self.coefficients(x)
        return _plant.family(self.params, (num, den), x[:, -1], n_elements=self.n_elements, units=self.units)

    def member(self, x: np.ndarray) -> control.StateSpace:
        """Member ``x`` as a modal ``control.StateSpace``.

        Parameters
        ----------
        x : numpy.ndarray
            ``(d,)``.

        Returns
        -------
        control.StateSpace
        """
        return self.family(np.atleast_2d(x)).member(0)

    def sample(self, u: np.ndarray) -> np.ndarray:
        """Members at unit-cube points ``u`` ``(n, d)``: ``lo + u (hi - lo)``.

        Parameters
        ----------
        u : numpy.ndarray
            Points in ``[0, 1]^d``.

        Returns
        -------
        numpy.ndarray
        """
        return self.lo + np.asarray(u, float) * (self.hi - self.lo)

    def parameters_of(self, x: Any) -> dict[str, float]:
        """``{name: value}`` of one member.

        Parameters
        ----------
        x : array_like
            ``(d,)``.

        Returns
        -------
        dict
        """
        return {n: float(v) for n, v in zip(self.names, np.asarray(x, float))}
