"""The best plain numpy/scipy code for each benchmark's work: what a competent user would write.

Each function here does the same work as a package path, batched over members with numpy, as a
user who knows numpy well but does not have this package would write it in an afternoon. The
benchmark times the package against these (the bar it must clear), besides the naive per-member
python-control or scipy loops. They are readable on purpose: the comparison is honest only if
the competitor is good code.
"""

from __future__ import annotations

import numpy
import scipy.linalg

__all__ = ["family_response", "modal_arithmetic_floor", "element_matrices", "write_floor",
           "tip_mass_eigen", "bounds_at_frequency", "tracking_every_pair", "closed_loop_step", "ss_arrays", "sos_ss_arrays"]


# --- plant-family frequency response ----------------------------------------------------------

def family_response(num: numpy.ndarray, den: numpy.ndarray, gain: float, omega_n: numpy.ndarray,
                    zeta: numpy.ndarray, residues: numpy.ndarray,
                    omega: numpy.ndarray, chunk: int = 256) -> numpy.ndarray:
    """``gain * (num(s)/s) / den(s) * sum_j r_j / (w_j^2 - omega^2 + 2 j zeta_j w_j omega)``.

    ``num`` and ``den`` are descending coefficients, one row per member, ``num`` ending in the
    zero of the admittance at the origin (dropped: ``Y(s)/s``); the modal data are
    ``(n_members, n_modes)``. Horner over the few coefficients; the modal sum as one complex
    reciprocal per member, mode and frequency and a batched product over the modes, in chunks
    of members that stay in cache.
    """
    s = 1j * numpy.asarray(omega)
    w2 = (numpy.asarray(omega) ** 2)[None, None, :]
    out = numpy.empty((num.shape[0], s.size), complex)
    for start in range(0, num.shape[0], chunk):
        rows = slice(start, start + chunk)
        top = numpy.zeros((num[rows].shape[0], s.size), complex)
        for c in num[rows, :-1].T:
            top = top * s + c[:, None]
        bottom = numpy.zeros_like(top)
        for c in den[rows].T:
            bottom = bottom * s + c[:, None]
        wn = omega_n[rows, :, None]
        modes = 1.0 / (wn * wn - w2 + (2j * zeta[rows, :, None]) * wn * omega[None, None, :])
        beam = numpy.einsum("mk,mkw->mw", residues[rows], modes)
        out[rows] = gain * top / bottom * beam
    return out


def modal_arithmetic_floor(n_members: int, n_modes: int, omega: numpy.ndarray) -> float:
    """The arithmetic the modal sum cannot avoid: one complex division and addition per mode,
    member and frequency, on preallocated arrays (returns a checksum so nothing is skipped)."""
    d = numpy.full((n_members, omega.size), 1.0 + 1j)
    acc = numpy.zeros_like(d)
    tmp = numpy.empty_like(d)
    for _ in range(n_modes):
        numpy.divide(2.0, d, out=tmp)
        acc += tmp
    return float(acc[0, 0].real)


# --- element matrices ------------------------------------------------------------------------

def element_matrices(EI: numpy.ndarray, rho_a: numpy.ndarray, length: numpy.ndarray,
                     block: int = 16384, check: bool = False) -> tuple[numpy.ndarray, numpy.ndarray]:
    """The textbook Hermite beam element, mass and stiffness, ``(4, 4, n)`` each.

    ``M = rho_a l / 420 [[156, 22l, 54, -13l], ...]``, ``K = EI / l^3 [[12, 6l, -12, 6l], ...]``
    of any FEM text, each distinct entry computed once and written in place
    (``numpy.multiply(..., out=...)``) into preallocated arrays, its mirror copied; ``block``
    elements at a time, so that the few scale factors of a block stay in cache. With ``check``,
    first the package's argument contract: each argument finite and ``> 0`` (its min and max),
    else ``ValueError`` (garbage in would otherwise come out as silent NaN or negative mass).
    """
    if check:
        for name, a in (("EI", EI), ("rho_a", rho_a), ("length", length)):
            if not (a.min() > 0 and a.max() < numpy.inf):
                raise ValueError(f"element_matrices: {name} must be finite and > 0")
    n = length.size
    mass, stiffness = numpy.empty((4, 4, n)), numpy.empty((4, 4, n))
    mul = numpy.multiply
    for start in range(0, n, block):
        b = slice(start, start + block)
        l, M, K = length[b], mass[:, :, b], stiffness[:, :, b]
        c = rho_a[b] * l / 420.0
        cl = c * l
        cll = cl * l
        for (i, j), scale, factor in (((0, 0), c, 156.0), ((0, 2), c, 54.0), ((0, 1), cl, 22.0),
                                      ((2, 3), cl, -22.0), ((0, 3), cl, -13.0), ((1, 2), cl, 13.0),
                                      ((1, 1), cll, 4.0), ((1, 3), cll, -3.0)):
            mul(scale, factor, out=M[i, j])
            M[j, i] = M[i, j]
        M[2, 2], M[3, 3] = M[0, 0], M[1, 1]
        k = EI[b] / l**3
        kl = k * l
        kll = kl * l
        for (i, j), scale, factor in (((0, 0), k, 12.0), ((0, 2), k, -12.0), ((0, 1), kl, 6.0),
                                      ((1, 2), kl, -6.0), ((1, 1), kll, 4.0), ((1, 3), kll, 2.0)):
            mul(scale, factor, out=K[i, j])
            K[j, i] = K[i, j]
        K[0, 3] = K[3, 0] = K[0, 1]
        K[2, 3] = K[3, 2] = K[1, 2]
        K[2, 2], K[3, 3] = K[0, 0], K[1, 1]
    return mass, stiffness


def write_floor(n: int) -> float:
    """Memory-bandwidth floor of the element matrices: writing ``2 * 16 * n`` floats once."""
    out = numpy.empty((2, 4, 4, n))
    out.fill(1.0)
    return float(out[0, 0, 0, 0])


# --- FEM eigen-solutions ---------------------------------------------------------------------

def tip_mass_eigen(K: numpy.ndarray, M0: numpy.ndarray, tip: numpy.ndarray,
                   tip_mass: numpy.ndarray) -> tuple[numpy.ndarray, numpy.ndarray]:
    """Eigenpairs of ``K x = lambda (M0 + m T) x`` for every tip mass ``m``, all at once.

    ``K`` is shared, so with its Cholesky factor ``K = R R^T`` the problem becomes the standard
    symmetric one ``B y = mu y``, ``B = R^-1 (M0 + m T) R^-T = B0 + m B1``, ``mu = 1/lambda``:
    one batched ``numpy.linalg.eigh`` of small matrices. Returns the natural frequencies, Hz,
    ``(n, N)`` ascending, and the mass-normalised mode shapes ``x = R^-T y / sqrt(mu)``,
    ``(n, N, N)``.
    """
    R = numpy.linalg.cholesky(K)
    Rinv = scipy.linalg.solve_triangular(R, numpy.eye(K.shape[0]), lower=True)
    B0, B1 = Rinv @ M0 @ Rinv.T, Rinv @ tip @ Rinv.T
    mu, y = numpy.linalg.eigh(B0[None] + tip_mass[:, None, None] * B1[None])
    mu, y = mu[:, ::-1], y[:, :, ::-1]  # largest mu = lowest frequency first
    shapes = (Rinv.T @ y) / numpy.sqrt(mu)[:, None, :]
    return numpy.sqrt(1.0 / mu) / (2.0 * numpy.pi), shapes


# --- QFT bounds ------------------------------------------------------------------------------

def bounds_at_frequency(template: numpy.ndarray, nominal: complex, spec: str, weight: float,
                        phases_deg: numpy.ndarray) -> numpy.ndarray:
    """Allowed nominal open-loop magnitudes (dB) per phase, exactly, for one spec at one frequency.

    For ``L0 = m e^{j phi}`` every template point ``p_i`` sees ``L_i = m c_i``, ``c_i = (p_i/P0)
    e^{j phi}``, and each spec ``|A/(1 + L_i)| <= W`` is a quadratic inequality ``a m^2 + b m +
    c <= 0`` in ``m > 0``. Points with ``a > 0`` allow ``[r1, r2]``: their intersection is one
    envelope interval; points with ``a < 0`` forbid ``(r1, r2)``: their union is merged after a
    sort. The allowed set is the envelope minus that union: the gaps between merged forbidden
    intervals, clipped to the envelope. Returns ``(n_phase, n_intervals, 2)`` in dB, padded with
    ``[+inf, -inf]`` (the package's :class:`Bound` layout).
    """
    c = (template / nominal)[:, None] * numpy.exp(1j * numpy.deg2rad(phases_deg))[None, :]
    c2, re, w2 = numpy.abs(c) ** 2, c.real, weight**2
    a = {"stability": c2 * (1.0 - w2), "output_disturbance": -w2 * c2,
         "input_disturbance": -w2 * c2, "control_effort": 1.0 / abs(nominal) ** 2 - w2 * c2}[spec]
    g = {"stability": -w2, "output_disturbance": 1.0 - w2,
         "input_disturbance": numpy.abs(template)[:, None] ** 2 - w2, "control_effort": -w2}[spec]
    a, b, g = numpy.broadcast_arrays(a, -2.0 * w2 * re, g)
    if numpy.any(a == 0):
        raise ValueError("a template point makes the inequality linear; not handled here")
    disc = b * b - 4.0 * a * g
    root = numpy.sqrt(numpy.maximum(disc, 0.0))
    q = -0.5 * (b + numpy.copysign(root, b))  # the stable quadratic formula
    with numpy.errstate(divide="ignore"):
        r = numpy.sort(numpy.stack([q / a, numpy.where(q != 0, g / q, 0.0)]), axis=0)
        db = 20.0 * numpy.log10(numpy.maximum(r, 0.0))  # m <= 0 is -inf dB (outside m > 0)
    up = a > 0
    lo = numpy.where(up & (disc >= 0), db[0], numpy.where(up, numpy.inf, -numpy.inf)).max(axis=0)
    hi = numpy.where(up & (disc >= 0), db[1], numpy.where(up, -numpy.inf, numpy.inf)).min(axis=0)
    forbid = ~up & (disc > 0)
    start = numpy.where(forbid, db[0], numpy.inf)
    end = numpy.where(forbid, db[1], -numpy.inf)
    order = numpy.argsort(start, axis=0)
    start, end = numpy.take_along_axis(start, order, 0), numpy.take_along_axis(end, order, 0)
    reach = numpy.maximum.accumulate(end, axis=0)  # right end of the union so far
    gap_lo = numpy.concatenate([numpy.full((1, start.shape[1]), -numpy.inf), reach])
    gap_hi = numpy.concatenate([start, numpy.full((1, start.shape[1]), numpy.inf)])
    # once the sorted starts reach the non-forbidding points (start +inf) the gaps repeat
    repeated = numpy.concatenate([numpy.zeros((1, start.shape[1]), bool), start == numpy.inf])
    gap_lo, gap_hi = numpy.maximum(gap_lo, lo), numpy.minimum(gap_hi, hi)
    valid = (gap_lo < gap_hi) & ~repeated
    count = int(valid.sum(axis=0).max(initial=1)) or 1
    rank = numpy.argsort(~valid, axis=0, kind="stable")[:count]
    out = numpy.stack([numpy.take_along_axis(numpy.where(valid, gap_lo, numpy.inf), rank, 0),
                       numpy.take_along_axis(numpy.where(valid, gap_hi, -numpy.inf), rank, 0)], -1)
    return numpy.moveaxis(out, 0, 1)


def tracking_every_pair(template: numpy.ndarray, nominal: complex, delta_db: float,
                        phases_deg: numpy.ndarray) -> list[numpy.ndarray]:
    """Forbidden open-loop magnitudes (dB) of a tracking spread ``delta_db``, per phase.

    The textbook route: for every ordered pair of template points ``(i, k)``, ``|T_i| <= D |T_k|``
    is a quadratic inequality in ``m = |L0|`` (negative leading coefficient), whose forbidden
    set is the open interval between its roots; the bound is their union, merged after a sort
    per phase. Vectorised over all ``n (n - 1)`` pairs of one phase. Returns per phase the
    merged forbidden intervals ``(n_intervals, 2)`` in dB.
    """
    rel = template / nominal
    r, th = numpy.abs(rel), numpy.angle(rel)
    i, k = numpy.nonzero(~numpy.eye(rel.size, dtype=bool))
    d2 = 10.0 ** (delta_db / 10.0)
    ri, rk = r[i], r[k]
    a = ri * ri * rk * rk * (1.0 - d2)
    c = ri * ri - d2 * rk * rk
    out = []
    for phi in numpy.deg2rad(phases_deg):
        b = 2.0 * ri * rk * (ri * numpy.cos(phi + th[k]) - d2 * rk * numpy.cos(phi + th[i]))
        disc = b * b - 4.0 * a * c
        root = numpy.sqrt(numpy.maximum(disc, 0.0))
        q = -0.5 * (b + numpy.copysign(root, b))
        with numpy.errstate(divide="ignore", invalid="ignore"):
            lo, hi = numpy.minimum(q / a, c / q), numpy.maximum(q / a, c / q)
        keep = (disc > 0) & (q != 0) & (hi > 0)
        with numpy.errstate(divide="ignore"):
            lo, hi = 20 * numpy.log10(numpy.maximum(lo[keep], 0.0)), 20 * numpy.log10(hi[keep])
        if lo.size == 0:
            out.append(numpy.zeros((0, 2)))
            continue
        order = numpy.argsort(lo)
        lo, hi = lo[order], numpy.maximum.accumulate(hi[order])
        new = numpy.concatenate([[True], lo[1:] > hi[:-1]])  # a gap before this interval
        ends = numpy.append(hi[numpy.flatnonzero(new)[1:] - 1], hi[-1])
        out.append(numpy.stack([lo[new], ends], axis=-1))
    return out


# --- closed-loop step responses --------------------------------------------------------------

def ss_arrays(sys: object) -> tuple[numpy.ndarray, ...]:
    """``(A, B, C, D)`` of a SISO python-control system, balanced (``scipy.linalg.matrix_balance``)."""
    import control

    ss = control.ss(sys)
    A, B, C, D = (numpy.asarray(x, float) for x in (ss.A, ss.B, ss.C, ss.D))
    if A.size:
        _, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
        A, B, C = A * scale[None, :] / scale[:, None], B / scale[:, None], C * scale[None, :]
    return A, B, C, D


def sos_ss_arrays(num: list[float], den: list[float]) -> tuple[numpy.ndarray, ...]:
    """A transfer function from its coefficients as a balanced cascade of second-order sections.

    ``scipy.signal.tf2sos`` factors it (the roots, not the raw coefficients, set the sections),
    ``control.series`` connects the sections' state spaces; then :func:`ss_arrays` balances.
    """
    import control
    import scipy.signal

    sections = [control.ss(control.tf(row[:3], row[3:])) for row in scipy.signal.tf2sos(num, den)]
    return ss_arrays(control.series(*sections) if len(sections) > 1 else sections[0])


def closed_loop_step(plant: tuple[numpy.ndarray, ...], controller: tuple[numpy.ndarray, ...],
                     prefilter: tuple[numpy.ndarray, ...], t: numpy.ndarray) -> numpy.ndarray:
    """Unit-step responses ``y = F G P / (1 + G P) r`` of every member, ``(m, n_t)``.

    ``plant`` is batch-last ``A (n, n, m), B (n, 1, m), C (1, n, m)`` (strictly proper, the
    controlled output first); controller and prefilter are shared ``(A, B, C, D)``. The closed
    loop is assembled block by block for all members, discretised exactly for the step (one
    batched matrix exponential of ``[[A dt, B dt], [0, 0]]``) and run by the step-invariant
    recursion ``x[k+1] = Phi x[k] + Gamma``, one batched matrix-vector product per time step;
    the outputs of all steps in one product at the end.
    """
    Ap, Bp, Cp = (numpy.moveaxis(x, -1, 0) for x in plant[:3])
    Cp = Cp[:, :1, :]
    Ag, Bg, Cg, Dg = controller
    Af, Bf, Cf, Df = prefilter
    m, n, ng, nf = Ap.shape[0], Ap.shape[1], Ag.shape[0], Af.shape[0]

    def shared(x: numpy.ndarray) -> numpy.ndarray:
        return numpy.broadcast_to(x, (m, *x.shape))

    A = numpy.block([
        [Ap - Bp @ (Dg[0, 0] * Cp), Bp @ shared(Cg), Bp @ shared(Dg @ Cf)],
        [-shared(Bg) @ Cp, shared(Ag), shared(Bg @ Cf)],
        [numpy.zeros((m, nf, n)), numpy.zeros((m, nf, ng)), shared(Af)]])
    B = numpy.concatenate([Bp * (Dg[0, 0] * Df[0, 0]), shared(Bg * Df[0, 0]), shared(Bf)], axis=1)
    C = numpy.concatenate([Cp, numpy.zeros((m, 1, ng + nf))], axis=2)[:, 0, :]
    N = A.shape[1]
    dt = t[1] - t[0]
    block = numpy.zeros((m, N + 1, N + 1))
    block[:, :N, :N], block[:, :N, N] = A * dt, B[:, :, 0] * dt
    E = scipy.linalg.expm(block)
    Phi, Gamma = E[:, :N, :N], E[:, :N, N]
    x = numpy.zeros((m, N, 1))
    states = numpy.zeros((t.size, m, N, 1))
    for k in range(1, t.size):
        x = Phi @ x
        x += Gamma[..., None]
        states[k] = x
    return numpy.einsum("mn,tmn->mt", C, states[..., 0])
