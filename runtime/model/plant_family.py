"""The :class:`PlantFamily` object: members ``P_i(s) = k g (Y_i(s)/s) H_i(s)``, voltage to tip displacement.

Its frequency response (vectorised over members and frequencies, in chunks), python-control
views of single members and the batched modal state space. Built by
:func:`~trilayer.runtime.model.plant.family` and :func:`~trilayer.runtime.model.plant.actuator`
(the model and the array conventions are described in :mod:`~trilayer.runtime.model.plant`).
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
from trilayer.runtime.model.params import Parameters
from trilayer.runtime.model.validation import check_real_array

__all__ = ["UNITS", "PlantFamily", "charge_per_volt_exact"]

#: Output units and their factor from metres.
UNITS: dict[str, float] = {"m": 1.0, "mm": 1e3}

#: Upper bound on the entries of one temporary array in :meth:`PlantFamily.response`.
_CHUNK_ENTRIES = 1 << 16


def _check_omega(omega: Any) -> numpy.ndarray:
    """Frequencies (rad/s): real (no complex, no strings), a scalar or non-empty 1-D array."""
    w = check_real_array(omega, "omega", "rad/s")
    if w.size == 0:
        raise ValueError("omega must have at least one frequency (rad/s), got an empty array")
    return fem.check_omega(w)


def check_units(units: Any) -> str:
    if units not in UNITS:
        raise ValueError(f"units must be one of {sorted(UNITS)}, got {units!r}")
    return units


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
        check_units(self.units)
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
        beam = take_beam(self.beam, idx)
        return PlantFamily(self.params, beam, None if self.exact else self.num[idx],
                           None if self.exact else self.den[idx], self.units)


def take_beam(b: fem.BeamModel, idx: numpy.ndarray) -> fem.BeamModel:
    """Members ``idx`` of a beam model with one batch axis."""
    return dataclasses.replace(
        b, EI=b.EI[idx], rho_a=b.rho_a[idx], length=b.length[idx], tip_mass=b.tip_mass[idx],
        omega=b.omega[:, idx], shapes=b.shapes[:, :, idx], participation=b.participation[:, idx],
        damping_ratio=b.damping_ratio[:, idx])
