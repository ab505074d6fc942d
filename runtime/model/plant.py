# Over 600 lines: PlantFamily with its response, python-control views and modal realisation is one object.
"""The coupled plant: input voltage to tip displacement (paper Eq. 16 x Eq. 39).

The admittance ``Y(s) = I(s)/V(s)`` gives the transferred charge ``Q(s) = Y(s) V(s) / s``
(finite at ``s = 0``: ``Y`` has a zero there), the actuation moment is ``T_a = g Q`` with
``g = E_ppy alpha (h_ppy + h_pvdf) / L`` (Eq. 14-16, generated
:func:`~trilayer.generated.coupling.moment_gain`), and the FEM beam
(:mod:`trilayer.runtime.model.fem`) turns the moment into tip deflection::

    P(s) = y_tip(s) / V(s) = g * (Y(s) / s) * sum_j r_j / (s^2 + 2 zeta omega_j s + omega_j^2).

:func:`actuator` builds one plant, with the exact (infinite-dimensional) admittance of
:func:`trilayer.runtime.model.admittance.exact` or a rational one (a ``control.TransferFunction``);
:func:`family` builds an uncertain family (rational admittance coefficients x tip masses) that is
evaluated vectorised, in chunks of members, without python-control objects.

Units: SI inside; the output unit is ``"m"`` (metres per volt) or ``"mm"`` (the paper's control
problem), stated by the ``output_unit`` attribute of every plant object.

Arrays: a frequency axis is last (python-control's ``(..., n_omega)``): ``response(omega)`` is
``(n_plants, n_omega)``; the beam model has the members last (``beam.omega`` is
``(n_modes, n_plants)``, see :mod:`~trilayer.runtime.model.fem`); the admittance coefficients
``num``/``den`` are still ``(n_plants, n_coefficients)``; the batched state space of
:meth:`PlantFamily.to_statespace_arrays` has the batch axis last, as python-control and the QFT
room: ``A (n_x, n_x, n_plants)``, ``B (n_x, 1, n_plants)``, ``C (1, n_x, n_plants)`` and
``D (1, 1, n_plants)``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import control
import numpy
from numpy.typing import ArrayLike

from trilayer.generated.coupling import moment_gain
from trilayer.runtime.model import admittance as _admittance
from trilayer.runtime.model import fem
from trilayer.runtime.model.params import Parameters, short_repr
from trilayer.runtime.model.validation import check_parameters, check_real_array

__all__ = ["UNITS", "PlantFamily", "Actuator", "actuator", "family", "charge_per_volt_exact"]

#: Output units and their factor from metres.
UNITS: dict[str, float] = {"m": 1.0, "mm": 1e3}

#: Upper bound on the entries of one temporary array in :meth:`PlantFamily.response`.
_CHUNK_ENTRIES = 1 << 16


# --------------------------------------------------------------------------------------------
# checks
# --------------------------------------------------------------------------------------------

def _check_p(p: Any) -> Parameters:
    return check_parameters(p, "p")


def _check_omega(omega: Any) -> numpy.ndarray:
    """Frequencies (rad/s): real (no complex, no strings), a scalar or non-empty 1-D array."""
    w = check_real_array(omega, "omega", "rad/s")
    if w.size == 0:
        raise ValueError("omega must have at least one frequency (rad/s), got an empty array")
    return fem.check_omega(w)


def _check_units(units: Any) -> str:
    if units not in UNITS:
        raise ValueError(f"units must be one of {sorted(UNITS)}, got {units!r}")
    return units


def _check_tip_masses(tip_mass: Any) -> numpy.ndarray:
    m = numpy.atleast_1d(check_real_array(tip_mass, "tip_mass", "kg"))
    if m.ndim != 1 or m.size == 0:
        raise ValueError(f"tip_mass must be a non-empty 1-D array of masses (kg), got shape "
                         f"{m.shape}")
    if not numpy.all(numpy.isfinite(m)) or numpy.any(m < 0):
        bad = m[~numpy.isfinite(m) | (m < 0)][0]
        raise ValueError(f"tip_mass must be finite and >= 0 kg, got {bad!r}")
    return m


def _check_interval(name: str, value: Any) -> tuple[float, float]:
    v = check_real_array(value, name)
    if v.shape != (2,):
        raise ValueError(f"{name} must be an interval (lo, hi), got {short_repr(value)}")
    lo, hi = float(v[0]), float(v[1])
    if not (numpy.isfinite(lo) and numpy.isfinite(hi)):
        raise ValueError(f"{name} = ({lo!r}, {hi!r}) must have finite ends")
    if lo > hi:
        raise ValueError(f"{name} = ({lo!r}, {hi!r}) is inverted: expected lo <= hi")
    if lo < 0:
        raise ValueError(f"{name} = ({lo!r}, {hi!r}) must be >= 0")
    return lo, hi


def _check_coefficients(num: Any, den: Any) -> tuple[numpy.ndarray, numpy.ndarray]:
    """Member coefficients (descending) of ``Y(s)``: shapes (n, n_num), (n, n_den)."""
    num = numpy.atleast_2d(check_real_array(num, "admittance numerator coefficients"))
    den = numpy.atleast_2d(check_real_array(den, "admittance denominator coefficients"))
    if num.ndim != 2 or den.ndim != 2 or num.shape[0] != den.shape[0] or num.shape[0] == 0:
        raise ValueError(f"admittance coefficients must be arrays (n_plants, n_num) and "
                         f"(n_plants, n_den) with n_plants >= 1, got {num.shape} and {den.shape}")
    for name, c in (("numerator", num), ("denominator", den)):
        if not numpy.all(numpy.isfinite(c)):
            raise ValueError(f"admittance {name} coefficients must be finite")
    if numpy.any(den[:, 0] == 0):
        raise ValueError("the leading admittance denominator coefficient is 0 for some member")
    if numpy.any(num[:, -1] != 0):
        i = int(numpy.flatnonzero(num[:, -1] != 0)[0])
        raise ValueError(f"the admittance must vanish at s = 0 (a capacitive, charge-storing "
                         f"element): numerator constant term of member {i} is {num[i, -1]!r}, "
                         "expected 0")
    num = num[:, :-1]                                  # Y(s) / s
    while num.shape[1] > 1 and numpy.all(num[:, 0] == 0):
        num = num[:, 1:]
    if numpy.any(num[:, 0] == 0):
        raise ValueError("the numerator degree differs between members (leading coefficient 0 "
                         "for some of them)")
    if num.shape[1] >= den.shape[1]:
        raise ValueError(f"Y(s) must be proper: numerator degree {num.shape[1]} exceeds the "
                         f"denominator degree {den.shape[1] - 1}")
    return num, den


def _roots(c: numpy.ndarray) -> numpy.ndarray:
    """Roots of the polynomials ``c`` (n, d+1), descending: eigenvalues of stacked companions."""
    n, d = c.shape[0], c.shape[1] - 1
    if d == 0:
        return numpy.zeros((n, 0), dtype=complex)
    comp = numpy.zeros((n, d, d))
    comp[:, 0, :] = -c[:, 1:] / c[:, :1]
    comp[:, numpy.arange(1, d), numpy.arange(d - 1)] = 1.0
    return numpy.linalg.eigvals(comp).astype(complex)


def _by_magnitude(r: numpy.ndarray) -> numpy.ndarray:
    return numpy.take_along_axis(r, numpy.argsort(numpy.abs(r), axis=-1, kind="stable"), axis=-1)


def charge_per_volt_exact(p: Parameters, omega: ArrayLike) -> numpy.ndarray:
    """``Q(j omega)/V(j omega) = Y(j omega) / (j omega)`` of the exact admittance (Eq. 8), C/V.

    At ``omega = 0`` the limit is used: ``Y(s) = s C T / (2 (1 + R C s T))`` with
    ``T -> 1 + h/delta``, hence ``Y/s -> C (1 + h/delta) / 2``.

    Parameters
    ----------
    p : Parameters
    omega : array_like, shape (n_omega,)
        rad/s, finite, >= 0.

    Returns
    -------
    numpy.ndarray of complex, shape (n_omega,)
    """
    w = _check_omega(omega)
    s = 1j * w
    out = numpy.empty(w.shape, dtype=complex)
    pos = w > 0
    out[pos] = _admittance.exact(s[pos], p) / s[pos]
    out[~pos] = 0.5 * p.C * (1 + p.h / p.delta)
    return out


# --------------------------------------------------------------------------------------------
# the family
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class PlantFamily:
    """Members ``P_i(s) = k g (Y_i(s)/s) H_i(s)``: voltage to tip displacement.

    Build it with :func:`family` (or :func:`actuator` for one member). Members are on the first
    axis of the admittance and response arrays, on the last of the beam model's.

    Parameters
    ----------
    params : Parameters
        physical parameters (beam, coupling and, for ``"exact"``, the admittance).
    beam : fem.BeamModel
        modal beam model, batch ``(n_plants,)`` (one tip mass per member).
    num, den : numpy.ndarray or None
        admittance coefficients ``Y_i(s)``, descending powers, ``(n_plants, n_num)`` and
        ``(n_plants, n_den)``; ``None`` for the exact admittance.
    units : str
        ``"m"`` or ``"mm"``: the plant maps volts to this unit.
    """

    params: Parameters
    beam: fem.BeamModel
    num: numpy.ndarray | None
    den: numpy.ndarray | None
    units: str = "m"
    _gain: numpy.ndarray = dataclasses.field(init=False, repr=False)
    _zeros: numpy.ndarray = dataclasses.field(init=False, repr=False)
    _poles: numpy.ndarray = dataclasses.field(init=False, repr=False)
    #: derived objects built once per family (the QFT toolkit's state-space family of the
    #: members: :func:`trilayer.runtime.qft.families.as_state_space_family`)
    _state_space_cache: dict = dataclasses.field(default_factory=dict, init=False, repr=False,
                                                 compare=False)

    def __post_init__(self) -> None:
        _check_units(self.units)
        n = self.beam.batch_shape
        if len(n) != 1:
            raise ValueError(f"beam must have one batch axis (n_plants,), got {n}")
        if (self.num is None) != (self.den is None):
            raise ValueError("give both num and den (rational admittance) or neither (exact)")
        if self.num is None:
            gain = numpy.ones(n)
            zeros = poles = numpy.zeros(n + (0,), dtype=complex)
        else:
            num, den = _check_coefficients(self.num, self.den)
            if num.shape[0] != n[0]:
                raise ValueError(f"{num.shape[0]} admittance members for {n[0]} tip masses")
            gain = num[:, 0] / den[:, 0]
            zeros, poles = _by_magnitude(_roots(num)), _by_magnitude(_roots(den))
        for name, value in (("_gain", gain), ("_zeros", zeros), ("_poles", poles)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    # ---- facts ---------------------------------------------------------------------------
    @property
    def n_plants(self) -> int:
        """Number of members."""
        return self.beam.batch_shape[0]

    @property
    def exact(self) -> bool:
        """True if the admittance is the infinite-dimensional Eq. (8)."""
        return self.num is None

    @property
    def tip_mass(self) -> numpy.ndarray:
        """Tip mass of every member, kg, ``(n_plants,)``."""
        return self.beam.tip_mass

    @property
    def output_unit(self) -> str:
        """Unit of the response: ``"m/V"`` or ``"mm/V"``."""
        return f"{self.units}/V"

    @property
    def moment_gain(self) -> float:
        """``g = E_ppy alpha (h_ppy + h_pvdf) / L``, N m per coulomb (Eq. 14-16)."""
        p = self.params
        return float(moment_gain(p.E_ppy, p.alpha, p.h_ppy, p.h_pvdf, p.length))

    @property
    def admittance_poles(self) -> numpy.ndarray:
        """Poles of ``Y_i(s)`` (= of ``Y_i/s``), ``(n_plants, n_den - 1)``, by ascending modulus."""
        if self.exact:
            raise TypeError("the exact admittance has no finite set of poles")
        return self._poles

    # ---- frequency response ------------------------------------------------------------------
    def _charge(self, s: numpy.ndarray, rows: slice) -> numpy.ndarray:
        """``Y_i(s)/s`` for members ``rows`` at ``s`` (n_omega,), from zeros, poles and gain.

        Each zero is paired with a pole of similar modulus, so the running product neither
        overflows nor cancels, whatever the coefficient spread.
        """
        z, p = self._zeros[rows], self._poles[rows]
        out = numpy.broadcast_to(self._gain[rows, None], (z.shape[0], s.size)).astype(complex)
        for i in range(p.shape[1]):            # the few factors, vectorised over members
            if i < z.shape[1]:
                out *= (s - z[:, i, None]) / (s - p[:, i, None])
            else:
                out /= s - p[:, i, None]
        return out

    def response(self, omega: ArrayLike) -> numpy.ndarray:
        """Frequency response ``P_i(j omega)`` of every member, in :attr:`output_unit`.

        Evaluated in chunks of members so that no temporary exceeds about 65 thousand
        entries, whatever ``n_plants``.

        Parameters
        ----------
        omega : array_like, shape (n_omega,)
            angular frequencies, rad/s, finite and >= 0.

        Returns
        -------
        numpy.ndarray of complex, shape (n_plants, n_omega)

        Raises
        ------
        ValueError
            For negative or non-finite ``omega``, or an admittance pole on ``j omega``.
        """
        w = _check_omega(omega)
        s = 1j * w
        self._check_axis_poles(w)
        scale = UNITS[self.units] * self.moment_gain
        b = self.beam
        out = numpy.empty((self.n_plants, w.size), dtype=complex)
        width = max(b.n_modes, self._poles.shape[1], 1)
        step = max(1, _CHUNK_ENTRIES // (w.size * width))
        exact = charge_per_volt_exact(self.params, w) if self.exact else None
        residues = b.residues
        for start in range(0, self.n_plants, step):
            rows = slice(start, start + step)
            H = fem.modal_sum(b.omega[:, rows], b.damping_ratio[:, rows], residues[:, rows], w)
            Q = exact[None, :] if exact is not None else self._charge(s, rows)
            out[rows] = scale * Q * H
        if not numpy.all(numpy.isfinite(out)):
            i, k = numpy.argwhere(~numpy.isfinite(out))[0]
            raise ValueError(f"member {i} is not finite at omega = {w[k]!r} rad/s (an admittance "
                             "pole on the imaginary axis?)")
        return out

    def frequency_response(self, omega: ArrayLike) -> control.FrequencyResponseList:
        """The members' frequency responses as python-control objects.

        One SISO ``control.FrequencyResponseData`` per member (a family is not a MIMO system:
        ``control.bode_plot`` overlays the members in one pair of axes), built from
        :meth:`response`.

        Parameters
        ----------
        omega : array_like, shape (n_omega,)
            angular frequencies, rad/s, finite and > 0 (python-control plots on log axes).

        Returns
        -------
        control.FrequencyResponseList
            ``n_plants`` FRDs named ``"member i"``, input ``"voltage"`` (V), output ``"tip"``
            (:attr:`output_unit`); e.g. ``control.bode_plot(fam.frequency_response(omega))``.

        Raises
        ------
        ValueError
            For ``omega`` that is not finite and > 0.
        """
        w = _check_omega(omega)
        if numpy.any(w <= 0):
            raise ValueError(f"omega must be > 0 rad/s for a FrequencyResponseData, got "
                             f"{w[w <= 0][0]!r}")
        data = self.response(w)
        return control.FrequencyResponseList(
            control.FrequencyResponseData(data[i], w, name=f"member {i}", inputs="voltage",
                                          outputs="tip")
            for i in range(self.n_plants))

    def _check_axis_poles(self, w: numpy.ndarray) -> None:
        """Raise if ``j omega`` hits an admittance pole on the imaginary axis (to 1e-9)."""
        p = self._poles
        on_axis = numpy.abs(p.real) <= 1e-9 * numpy.abs(p)
        if not numpy.any(on_axis):
            return
        for i, k in numpy.argwhere(on_axis):
            hit = numpy.abs(1j * w - p[i, k]) <= 1e-9 * numpy.maximum(numpy.abs(p[i, k]), 1.0)
            if numpy.any(hit):
                raise ValueError(f"member {i}: omega = {w[hit][0]!r} rad/s hits the admittance "
                                 f"pole {p[i, k]} on the imaginary axis; the response is not "
                                 "finite there")

    # ---- state space ----------------------------------------------------------------------
    def to_statespace_arrays(self) -> tuple[numpy.ndarray, numpy.ndarray, numpy.ndarray,
                                            numpy.ndarray]:
        """Batched real modal-form state space of every member (rational admittance only).

        States: first the admittance part ``Y/s`` in real modal form (a 1x1 block per real
        pole, a 2x2 block ``[[sigma, w], [-w, sigma]]`` per complex pair, input and output
        weights split evenly between ``B`` and ``C``), then one 2x2 block per beam mode on
        the coordinates ``(omega_j eta_j, eta_j')``, ``[[0, w_j], [-w_j, -2 zeta w_j]]``. The
        admittance output (charge) drives the modes through ``g``. ``A`` is block lower
        triangular with modal diagonal blocks.

        Returns
        -------
        A : numpy.ndarray, shape (n_x, n_x, n_plants)
        B : numpy.ndarray, shape (n_x, 1, n_plants)
        C : numpy.ndarray, shape (1, n_x, n_plants)
        D : numpy.ndarray, shape (1, 1, n_plants)
            ``n_x = n_den - 1 + 2 n_modes``; the batch (member) axis is last.

        Raises
        ------
        TypeError
            For the exact admittance (infinite-dimensional: no finite state space).
        ValueError
            If an admittance member has repeated poles (no diagonal modal form).
        """
        if self.exact:
            raise TypeError("the exact admittance (Eq. 8) is infinite-dimensional and has no "
                            "state space; build the plant with a rational admittance, e.g. "
                            "admittance.series(p, n_terms) or a member of admittance.eq11()")
        Ae, Be, Ce = self._electrical_modal()
        Am, Bm, Cm = self._mechanical_modal()
        n, k, m2 = self.n_plants, Ae.shape[1], Am.shape[1]
        # split |g * units| evenly between the coupling and the output
        total = UNITS[self.units] * self.moment_gain
        root = numpy.sqrt(abs(total))
        A = numpy.zeros((n, k + m2, k + m2))
        A[:, :k, :k] = Ae
        A[:, k:, k:] = Am
        A[:, k:, :k] = Bm[:, :, None] * (root * Ce)[:, None, :]
        B = numpy.zeros((n, k + m2, 1))
        B[:, :k, 0] = Be
        C = numpy.zeros((n, 1, k + m2))
        C[:, 0, k:] = numpy.sign(total) * root * Cm
        return tuple(numpy.ascontiguousarray(numpy.moveaxis(x, 0, -1))
                     for x in (A, B, C, numpy.zeros((n, 1, 1))))

    def _electrical_modal(self) -> tuple[numpy.ndarray, numpy.ndarray, numpy.ndarray]:
        """Real modal realisation of ``Y_i(s)/s`` from poles and residues, batched."""
        poles = self._poles
        n, k = poles.shape
        scale = numpy.maximum(numpy.abs(poles), 1e-300)
        is_complex = numpy.abs(poles.imag) > 1e3 * numpy.finfo(float).eps * scale
        p = numpy.where(is_complex, poles, poles.real + 0j)
        # canonical order: real poles, then complex pairs (upper member first) adjacent
        order = numpy.lexsort((p.imag < 0, numpy.abs(p.imag), p.real, is_complex), axis=-1)
        p = numpy.take_along_axis(p, order, axis=-1)
        is_complex = numpy.take_along_axis(is_complex, order, axis=-1)
        diff = p[:, :, None] - p[:, None, :]
        distance = numpy.abs(diff) / scale.max(axis=-1)[:, None, None]
        distance[:, numpy.arange(k), numpy.arange(k)] = numpy.inf
        gap = distance.min(axis=(1, 2)) if k > 1 else numpy.full(n, numpy.inf)
        diff[:, numpy.arange(k), numpy.arange(k)] = 1.0
        if numpy.any(gap < 1e-9):
            i = int(numpy.argmax(gap < 1e-9))
            raise ValueError(f"admittance member {i} has (nearly) repeated poles {p[i]}: no "
                             "diagonal modal form")
        # residues c_k = K prod(p_k - z) / prod_{i != k} (p_k - p_i)
        z = self._zeros
        c = self._gain[:, None] * numpy.prod(p[:, :, None] - z[:, None, :], axis=-1) \
            / numpy.prod(diff, axis=-1)
        first = is_complex & (p.imag > 0)           # first slot of a conjugate pair
        second = numpy.zeros_like(first)
        second[:, 1:] = first[:, :-1]
        A = numpy.zeros((n, k, k))
        A[:, numpy.arange(k), numpy.arange(k)] = p.real
        upper = numpy.where(first[:, :-1], p.imag[:, :-1], 0.0)
        A[:, numpy.arange(k - 1), numpy.arange(1, k)] = upper
        A[:, numpy.arange(1, k), numpy.arange(k - 1)] = -upper
        # real pole: c/(s-p) -> B = sqrt|c|, C = c/sqrt|c|;
        # pair p = sigma + j w, c = a + j b: B = sqrt(2|c|) [1, 0], C = [2a, 2b] / sqrt(2|c|)
        mag = numpy.abs(c)
        pair = numpy.sqrt(2 * mag)
        B = numpy.where(first, pair, numpy.sqrt(mag))
        C = numpy.where(first, 2 * c.real / numpy.where(pair > 0, pair, 1.0),
                        c.real / numpy.where(mag > 0, numpy.sqrt(mag), 1.0))
        prev_pair = numpy.zeros_like(pair)
        prev_pair[:, 1:] = pair[:, :-1]
        prev_c = numpy.zeros_like(c)
        prev_c[:, 1:] = c[:, :-1]
        B = numpy.where(second, 0.0, B)
        C = numpy.where(second, 2 * prev_c.imag / numpy.where(prev_pair > 0, prev_pair, 1.0), C)
        return A, B, C

    def _mechanical_modal(self) -> tuple[numpy.ndarray, numpy.ndarray, numpy.ndarray]:
        """Modal realisation of ``sum_j r_j/(s^2 + 2 zeta w_j s + w_j^2)``, batched."""
        b = self.beam
        w, zeta, r = b.omega.T, b.damping_ratio.T, b.residues.T     # (n_plants, n_modes)
        n, m = w.shape
        i = numpy.arange(m)
        A = numpy.zeros((n, 2 * m, 2 * m))
        A[:, 2 * i, 2 * i + 1] = w
        A[:, 2 * i + 1, 2 * i] = -w
        A[:, 2 * i + 1, 2 * i + 1] = -2 * zeta * w
        beta = numpy.sqrt(numpy.abs(r) / w)         # gamma * beta = r / w, split evenly
        B = numpy.zeros((n, 2 * m))
        B[:, 2 * i + 1] = beta
        C = numpy.zeros((n, 2 * m))
        C[:, 2 * i] = numpy.sign(r) * beta
        return A, B, C

    def member(self, i: int) -> control.StateSpace:
        """Member ``i`` as a modal-form ``control.StateSpace`` (see :meth:`to_statespace_arrays`).

        Parameters
        ----------
        i : int
            member index, ``0 <= i < n_plants`` (negative indices count from the end).

        Returns
        -------
        control.StateSpace
            volts to :attr:`output_unit`.
        """
        if isinstance(i, bool) or not isinstance(i, (int, numpy.integer)) \
                or not -self.n_plants <= i < self.n_plants:
            raise ValueError(f"member index must be an integer in [-{self.n_plants}, "
                             f"{self.n_plants}), got {i!r}")
        sub = self.subset(numpy.array([int(i)]))
        A, B, C, D = sub.to_statespace_arrays()
        return control.StateSpace(A[..., 0], B[..., 0], C[..., 0], D[..., 0])

    def subset(self, index: ArrayLike) -> PlantFamily:
        """The family restricted to some members.

        Parameters
        ----------
        index : array_like of int or slice
            member indices (numpy indexing of ``range(n_plants)``).

        Returns
        -------
        PlantFamily
        """
        idx = numpy.atleast_1d(numpy.arange(self.n_plants)[index])
        beam = _take_beam(self.beam, idx)
        return PlantFamily(self.params, beam, None if self.exact else self.num[idx],
                           None if self.exact else self.den[idx], self.units)


@dataclasses.dataclass(frozen=True)
class Actuator:
    """One voltage-to-tip-displacement plant (result of :func:`actuator`).

    Parameters
    ----------
    family : PlantFamily
        the one-member family that does the work.
    admittance : str or control.TransferFunction
        ``"exact"`` or the rational ``Y(s)`` it was built with.
    """

    family: PlantFamily
    admittance: Any

    @property
    def output_unit(self) -> str:
        """``"m/V"`` or ``"mm/V"``."""
        return self.family.output_unit

    @property
    def beam(self) -> fem.BeamModel:
        """The modal beam model (batch of one)."""
        return self.family.beam

    def response(self, omega: ArrayLike) -> numpy.ndarray:
        """``P(j omega)`` in :attr:`output_unit`, shape ``(n_omega,)``, all beam modes kept.

        Parameters
        ----------
        omega : array_like, shape (n_omega,)
            rad/s, finite, >= 0.
        """
        return self.family.response(omega)[0]

    def frequency_response(self, omega: ArrayLike) -> control.FrequencyResponseData:
        """The frequency response as a python-control object (works for the exact admittance too).

        Parameters
        ----------
        omega : array_like, shape (n_omega,)
            angular frequencies, rad/s, finite and > 0 (python-control plots on log axes).

        Returns
        -------
        control.FrequencyResponseData
            SISO, input ``"voltage"`` (V), output ``"tip"`` (:attr:`output_unit`); e.g.
            ``control.bode_plot(act.frequency_response(omega))``.
        """
        return self.family.frequency_response(omega)[0]

    def to_ss(self) -> control.StateSpace:
        """Modal-form ``control.StateSpace`` of the series connection (rational admittance).

        Returns
        -------
        control.StateSpace
            volts to :attr:`output_unit`, states as :meth:`PlantFamily.to_statespace_arrays`.

        Raises
        ------
        TypeError
            For ``admittance="exact"``.

        Examples
        --------
        >>> from trilayer.runtime.model import admittance, params
        >>> p = params.paper()
        >>> sys = actuator(p, admittance=admittance.series(p, 3)).to_ss()
        >>> sys.nstates  # 4 admittance poles + 2 x 12 beam modes
        28
        """
        return self.family.member(0)

    def to_statespace(self) -> control.StateSpace:
        """Alias of :meth:`to_ss`, kept for existing callers.

        Returns
        -------
        control.StateSpace
        """
        return self.to_ss()

    def to_tf(self) -> control.TransferFunction:
        """The plant as a ``control.TransferFunction`` (rational admittance), for interchange only.

        Converted from :meth:`to_ss`. The coefficients span many decades (a stiff plant): evaluate
        the plant with :meth:`response` or :meth:`to_ss`, not with this object.

        Returns
        -------
        control.TransferFunction
            volts to :attr:`output_unit`.

        Raises
        ------
        TypeError
            For ``admittance="exact"``.
        """
        return control.ss2tf(self.to_ss())


# --------------------------------------------------------------------------------------------
# builders
# --------------------------------------------------------------------------------------------

def _tf_coefficients(Y: control.TransferFunction) -> tuple[numpy.ndarray, numpy.ndarray]:
    if Y.ninputs != 1 or Y.noutputs != 1:
        raise ValueError(f"the admittance must be SISO, got {Y.noutputs}x{Y.ninputs}")
    if not Y.isctime():
        raise ValueError("the admittance must be a continuous-time transfer function")
    num = numpy.atleast_1d(numpy.asarray(Y.num[0][0], dtype=float))
    den = numpy.atleast_1d(numpy.asarray(Y.den[0][0], dtype=float))
    if num.size > den.size:
        raise ValueError(f"Y(s) must be proper, got numerator degree {num.size - 1} > "
                         f"denominator degree {den.size - 1}")
    num = numpy.concatenate([numpy.zeros(den.size - num.size), num])
    return num[None, :], den[None, :]


def _take_beam(b: fem.BeamModel, idx: numpy.ndarray) -> fem.BeamModel:
    """Members ``idx`` of a beam model with one batch axis."""
    return dataclasses.replace(
        b, EI=b.EI[idx], rho_a=b.rho_a[idx], length=b.length[idx], tip_mass=b.tip_mass[idx],
        omega=b.omega[:, idx], shapes=b.shapes[:, :, idx], participation=b.participation[:, idx],
        damping_ratio=b.damping_ratio[:, idx])


def _beam(p: Parameters, tip_mass: numpy.ndarray, n_elements: int,
          n_modes: int | None) -> fem.BeamModel:
    """Beam models for the tip masses, one eigen-solution per *distinct* mass."""
    distinct, inverse = numpy.unique(tip_mass, return_inverse=True)
    b = fem.from_parameters(p, n_elements=n_elements, tip_mass=distinct, n_modes=n_modes)
    return _take_beam(b, inverse.reshape(-1))


def actuator(p: Parameters, tip_mass: float = 0.0, admittance: Any = "exact",
             n_elements: int = 6, units: str = "m", n_modes: int | None = None) -> Actuator:
    """Voltage to tip displacement of the actuator (Eq. 16 x Eq. 39).

    Parameters
    ----------
    p : Parameters
    tip_mass : float, optional
        point mass at the tip, kg, >= 0.
    admittance : "exact" or control.TransferFunction, optional
        ``"exact"`` for Eq. (8) with ``p``'s electrochemical parameters, or a rational
        ``Y(s) = I(s)/V(s)`` in A/V (proper, with a zero at ``s = 0``), e.g.
        ``admittance.series(p, 3)`` or a member of Eq. (11).
    n_elements : int, optional
        FEM elements (6, the paper's converged mesh).
    units : {"m", "mm"}, optional
        output unit (the paper's control problem uses mm).
    n_modes : int, optional
        beam modes kept (default all ``2 n_elements``).

    Returns
    -------
    Actuator

    Examples
    --------
    >>> import numpy
    >>> from trilayer.runtime.model import admittance, params
    >>> p = params.paper()
    >>> act = actuator(p, tip_mass=10e-6, units="mm")
    >>> act.response(numpy.array([1.0, 10.0])).shape, act.output_unit
    ((2,), 'mm/V')
    >>> actuator(p, admittance=admittance.series(p, 3)).to_ss().nstates
    28
    """
    p = _check_p(p)
    m = _check_tip_masses(tip_mass)
    if m.size != 1:
        raise ValueError(f"actuator takes one tip mass, got {m.size}; use family() for several")
    beam = _beam(p, m, n_elements, n_modes)
    if isinstance(admittance, str):
        if admittance != "exact":
            raise ValueError(f"admittance must be 'exact' or a control.TransferFunction, "
                             f"got {admittance!r}")
        return Actuator(PlantFamily(p, beam, None, None, _check_units(units)), "exact")
    if not isinstance(admittance, control.TransferFunction):
        raise TypeError(f"admittance must be 'exact' or a control.TransferFunction, got "
                        f"{type(admittance).__name__}")
    num, den = _tf_coefficients(admittance)
    return Actuator(PlantFamily(p, beam, num, den, _check_units(units)), admittance)


def family(p: Parameters, admittance: Any, tip_mass: Any = 0.0, n_elements: int = 6, *,
           sampling: str = "vertices", n_samples: int | None = None, seed: int = 0,
           units: str = "m", n_modes: int | None = None) -> PlantFamily:
    """An uncertain family of voltage-to-tip-displacement plants.

    Two ways to give the members:

    * **box** - ``admittance`` an :class:`~trilayer.runtime.qft.interval.IntervalTF` (e.g.
      :func:`trilayer.runtime.paper.tables.eq11`) and ``tip_mass`` an interval ``(lo, hi)`` (or
      one number): ``sampling="vertices"`` takes every vertex of the box (admittance vertices
      x the two tip-mass ends), ``sampling="random"`` draws ``n_samples`` members uniformly
      from it (seeded, reproducible);
    * **members** - ``admittance`` a pair ``(num, den)`` of coefficient arrays (descending
      powers) of shapes ``(n_plants, n_num)``, ``(n_plants, n_den)``, or one
      ``control.TransferFunction`` or ``"exact"`` shared by all, and ``tip_mass`` an array
      ``(n_plants,)`` (or one number shared by all).

    Parameters
    ----------
    p : Parameters
    admittance : IntervalTF, (num, den), control.TransferFunction or "exact"
        the admittance ``Y(s) = I(s)/V(s)`` in A/V.
    tip_mass : float, (lo, hi) or array_like, optional
        kg, >= 0.
    n_elements : int, optional
        FEM elements (default 6).
    sampling : {"vertices", "random"}, optional
        how to draw members from a box.
    n_samples : int, optional
        number of random members (``sampling="random"``).
    seed : int, optional
        seed of the random members.
    units : {"m", "mm"}, optional
        output unit.
    n_modes : int, optional
        beam modes kept (default all).

    Returns
    -------
    PlantFamily

    Raises
    ------
    ValueError
        For inverted, non-finite or negative intervals, empty member arrays, mismatched
        member counts or an unknown ``sampling``.

    Examples
    --------
    >>> import numpy
    >>> from trilayer.runtime.model import params
    >>> from trilayer.runtime.paper import tables
    >>> p = params.paper()
    >>> box = family(p, tables.eq11(), tip_mass=(0.0, 30e-6))  # 64 vertices x 2 tip masses
    >>> box.n_plants, box.response(numpy.logspace(0, 3, 5)).shape
    (128, (128, 5))
    >>> family(p, "exact", tip_mass=[0.0, 10e-6, 20e-6]).n_plants
    3
    """
    from trilayer.runtime.qft.interval import IntervalTF

    p = _check_p(p)
    units = _check_units(units)
    if isinstance(admittance, IntervalTF):
        if numpy.ndim(tip_mass) == 0:
            lo = hi = float(_check_tip_masses(tip_mass)[0])
        else:
            lo, hi = _check_interval("tip_mass", tip_mass)
        if sampling == "vertices":
            num_v, den_v = admittance.vertices()
            ends = numpy.unique([lo, hi])
            num = numpy.repeat(num_v, ends.size, axis=0)
            den = numpy.repeat(den_v, ends.size, axis=0)
            masses = numpy.tile(ends, num_v.shape[0])
        elif sampling == "random":
            if isinstance(n_samples, bool) or not isinstance(n_samples, (int, numpy.integer)) \
                    or n_samples < 1:
                raise ValueError(f"n_samples must be an integer >= 1 for sampling='random', "
                                 f"got {n_samples!r}")
            rng = numpy.random.default_rng(seed)
            num, den = admittance.sample(int(n_samples), seed=int(rng.integers(2**63)))
            masses = rng.uniform(lo, hi, int(n_samples))
        else:
            raise ValueError(f"sampling must be 'vertices' or 'random', got {sampling!r}")
        return PlantFamily(p, _beam(p, masses, n_elements, n_modes), num, den, units)

    masses = _check_tip_masses(tip_mass)
    if isinstance(admittance, str):
        if admittance != "exact":
            raise ValueError(f"admittance must be an IntervalTF, (num, den), a "
                             f"control.TransferFunction or 'exact', got {admittance!r}")
        return PlantFamily(p, _beam(p, masses, n_elements, n_modes), None, None, units)
    if isinstance(admittance, control.TransferFunction):
        num, den = _tf_coefficients(admittance)
    else:
        try:
            num, den = admittance
        except (TypeError, ValueError):
            raise TypeError("admittance must be an IntervalTF, a pair (num, den) of "
                            "coefficient arrays, a control.TransferFunction or 'exact'; got "
                            f"{type(admittance).__name__}") from None
        num, den = numpy.atleast_2d(num), numpy.atleast_2d(den)
        if num.shape[0] != den.shape[0]:
            raise ValueError(f"admittance (num, den) must have one row per member each, got "
                             f"num {num.shape} and den {den.shape}")
        if num.shape[0] == 0 or den.shape[0] == 0:
            raise ValueError(f"admittance member arrays are empty: num {num.shape}, "
                             f"den {den.shape}; expected (n_plants, n) with n_plants >= 1")
    n = max(num.shape[0], masses.size)
    for name, count in (("admittance members", num.shape[0]), ("tip masses", masses.size)):
        if count not in (1, n):
            raise ValueError(f"{count} {name} do not match {n} members (give 1 or {n})")
    num = numpy.broadcast_to(num, (n, num.shape[1]))
    den = numpy.broadcast_to(den, (n, den.shape[1]))
    masses = numpy.broadcast_to(masses, (n,))
    return PlantFamily(p, _beam(p, masses, n_elements, n_modes), numpy.array(num),
                       numpy.array(den), units)
