"""The exact Euler-Bernoulli cantilever of the trilayer, driven by the actuation moment.

The beam of :mod:`trilayer.derive.beam` without discretisation: uniform flexural rigidity
``EI`` and mass per length ``rho_a`` on ``0 <= x <= L``, clamped at ``x = 0``, a point mass
``m`` with rotary inertia ``J`` at the free end. The actuation moment ``T_a`` is uniform along
the beam (Eq. 15); its virtual work ``int T_a delta(w'') dx = T_a delta w'(L)`` (the clamped root
does no work) is that of a moment ``T_a`` at the tip, so the beam is driven at the tip.

Harmonic motion ``w(x) e^{j omega t}``; with ``xi = x / L`` and ``w = T_a L^2 / EI * W(xi)`` the
boundary-value problem (Hamilton's principle, the tip terms from varying ``w(L)`` and ``w'(L)``)
is dimensionless::

    W'''' = lam^4 W,                     lam^4 = rho_a omega^2 L^4 / EI  (= (beta L)^4)
    W(0) = 0,   W'(0) = 0,
    W''(1) - j lam^4 W'(1) = 1,          j  = J / (rho_a L^3)   (inertia ratio)
    W'''(1) + mu lam^4 W(1) = 0,         mu = m / (rho_a L)     (mass ratio)

:func:`boundary_value_problem` checks that ``cosh, sinh, cos, sin`` of ``lam xi`` span the
solutions of the field equation and solves the four conditions by Cramer's rule; products of
the hyperbolic (trigonometric) functions are reduced with ``cosh^2 - sinh^2 = 1``
(``cos^2 + sin^2 = 1``). The results (:func:`closed_forms`) are::

    W(1)  = N_w / (lam^2 Delta),         y_tip / T_a   = L^2 / EI * W(1)
    W'(1) = N_t / (lam Delta),           theta_tip / T_a = L / EI * W'(1)

with ``Delta(lam) = 0`` the frequency equation; for ``mu = j = 0`` it is the clamped-free
``1 + cos(lam) cosh(lam) = 0`` and with a tip mass the textbook
``1 + cos cosh + mu lam (cos sinh - sin cosh) = 0``.

Damping (structural, frequency domain only): ``EI -> EI (1 + 2 i zeta)`` for ``omega > 0``.
Near every resonance ``omega_n^2 (1 + 2 i zeta) - omega^2`` equals the viscous
``omega_n^2 - omega^2 + 2 i zeta omega_n omega`` at ``omega = omega_n``, so every mode has damping
ratio ``zeta`` there. Its limits: it is non-causal (no real impulse response, no state space),
defined for ``omega > 0`` (``omega < 0`` by conjugate symmetry, a jump at 0), and below the first
resonance it adds a constant phase lag ``atan(2 zeta)`` (3.4 deg for 0.03) that viscous damping
does not have. ``lam`` is then complex, ``lam = q^(1/4)`` with ``q = rho_a omega^2 L^4 /
(EI (1 + 2 i zeta))``, in ``0 >= arg(lam) > -pi/8``.

Evaluation (emitted code):

* ``|lam| <= 1``: :func:`series_forms`, ``N_w / lam^2``, ``N_t / lam`` and ``Delta`` are entire
  functions of ``q = lam^4``; their Taylor polynomials of degree :data:`SERIES_DEGREE` in ``q``
  have no cancellation at small ``lam`` (the hyperbolic-trigonometric forms lose ``lam^3`` of
  their digits there);
* ``|lam| > 1``: :func:`scaled_forms`, numerator and ``Delta`` multiplied by ``4 u v`` with
  ``u = exp(-lam)`` and ``v = exp(-i lam)``, both of modulus ``<= 1`` for ``Re lam >= 0 >= Im lam``:
  polynomials in ``u, v`` and ``lam`` that cannot overflow (``cosh`` overflows at ``lam = 710``);
* the frequency equation for real ``lam`` scaled by ``2 exp(-lam)``
  (:func:`scaled_frequency_equation`), real and bounded, for the natural frequencies.
"""

from __future__ import annotations

import functools

import sympy

__all__ = [
    'lam', 'q', 'lam_re', 'lam_im', 'q_re', 'q_im', 'mass_ratio', 'inertia_ratio',
    'SERIES_DEGREE', 'boundary_value_problem', 'closed_forms', 'frequency_equation',
    'series_forms', 'scaled_polynomials', 'scaled_forms', 'scaled_frequency_equation', 'u', 'v',
]

#: ``lam = beta L``; complex with structural damping.
lam = sympy.Symbol("lam")
#: ``q = lam^4 = rho_a omega^2 L^4 / EI*``.
q = sympy.Symbol("q")
lam_re = sympy.Symbol("lam_re", nonnegative=True, real=True)  #: real part of ``lam``, >= 0
lam_im = sympy.Symbol("lam_im", real=True)  #: imaginary part of ``lam`` (<= 0 with damping)
q_re = sympy.Symbol("q_re", real=True)  #: real part of ``q``
q_im = sympy.Symbol("q_im", real=True)  #: imaginary part of ``q``
mass_ratio = sympy.Symbol("mass_ratio", nonnegative=True, real=True)  #: ``mu = m / (rho_a L)``
inertia_ratio = sympy.Symbol("inertia_ratio", nonnegative=True, real=True)  #: ``j = J / (rho_a L^3)``

#: Degree in ``q`` of the Taylor polynomials used for ``|lam| <= 1``: the first neglected term
#: is below ``1 / (4 (SERIES_DEGREE + 1))! < 1e-45`` of the leading one there.
SERIES_DEGREE = 10

_xi = sympy.Symbol("xi", real=True)
_lam_pos = sympy.Symbol("lam", positive=True)  # for the derivation; lam is substituted after
_CH, _SH, _CO, _SI = sympy.symbols("ch sh co si")  # cosh, sinh, cos, sin of lam
_PYTHAGORAS = (_SH**2 - _CH**2 + 1, _SI**2 + _CO**2 - 1)


def _reduce(expr: sympy.Expr) -> sympy.Expr:
    """``expr`` (a polynomial in ch, sh, co, si) reduced by the two Pythagorean identities."""
    return sympy.reduced(sympy.expand(expr), _PYTHAGORAS, _SH, _SI, _CH, _CO)[1]


@functools.cache
def boundary_value_problem() -> tuple[sympy.Expr, sympy.Expr, sympy.Expr]:
    """Solve the clamped / tip-mass boundary-value problem: ``(N_w, N_t, Delta)``.

    Polynomials in the symbols ``ch, sh, co, si`` (cosh, sinh, cos, sin of ``lam``), ``lam``,
    ``mass_ratio`` and ``inertia_ratio`` with ``W(1) = N_w / (lam^2 Delta)`` and
    ``W'(1) = N_t / (lam Delta)``.
    """
    lp, mu, j = _lam_pos, mass_ratio, inertia_ratio
    basis = [sympy.cosh(lp * _xi), sympy.sinh(lp * _xi), sympy.cos(lp * _xi), sympy.sin(lp * _xi)]
    for f in basis:  # the basis spans the solutions of W'''' = lam^4 W
        assert sympy.simplify(f.diff(_xi, 4) - lp**4 * f) == 0
    at_tip = {sympy.cosh(lp): _CH, sympy.sinh(lp): _SH, sympy.cos(lp): _CO, sympy.sin(lp): _SI}

    def row(operator, where):
        return [sympy.expand(operator(f).subs(_xi, where)).subs(at_tip) for f in basis]

    A = sympy.Matrix([row(lambda f: f, 0), row(lambda f: f.diff(_xi), 0),
                      row(lambda f: f.diff(_xi, 2) - j * lp**4 * f.diff(_xi), 1),
                      row(lambda f: f.diff(_xi, 3) + mu * lp**4 * f, 1)])
    rhs = sympy.Matrix([0, 0, 1, 0])
    det = _reduce(A.det(method="berkowitz"))
    coefficients = A.adjugate(method="berkowitz") * rhs  # Cramer: c = adj(A) rhs / det(A)
    tip_w = sympy.Matrix([row(lambda f: f, 1)])
    tip_t = sympy.Matrix([row(lambda f: f.diff(_xi), 1)])
    num_w = _reduce((tip_w * coefficients)[0])
    num_t = _reduce((tip_t * coefficients)[0])
    # det = 2 lam^6 Delta with Delta = 1 + cos cosh at mu = j = 0 (the clamped-free equation)
    delta = sympy.expand(sympy.cancel(det / (2 * lp**6)))
    N_w = sympy.expand(sympy.cancel(num_w / (2 * lp**4)))
    N_t = sympy.expand(sympy.cancel(num_t / (2 * lp**5)))
    assert sympy.expand(num_w * lp**2 * delta - det * N_w) == 0  # W(1) = N_w / (lam^2 Delta)
    assert sympy.expand(num_t * lp * delta - det * N_t) == 0     # W'(1) = N_t / (lam Delta)
    assert sympy.expand(delta.subs({mu: 0, j: 0}) - (1 + _CO * _CH)) == 0
    return tuple(e.subs(_lam_pos, lam) for e in (N_w, N_t, delta))


def _functions_of_lam(expr: sympy.Expr) -> sympy.Expr:
    return expr.subs({_CH: sympy.cosh(lam), _SH: sympy.sinh(lam), _CO: sympy.cos(lam),
                      _SI: sympy.sin(lam)})


def closed_forms() -> dict[str, sympy.Expr]:
    """``{"deflection": W(1), "rotation": W'(1)}`` in hyperbolic and trigonometric functions of ``lam``.

    ``y_tip / T_a = L^2 / EI * W(1)`` and ``theta_tip / T_a = L / EI * W'(1)``.
    """
    N_w, N_t, delta = (_functions_of_lam(e) for e in boundary_value_problem())
    return {"deflection": N_w / (lam**2 * delta), "rotation": N_t / (lam * delta)}


def frequency_equation() -> sympy.Expr:
    """``Delta(lam)``: the natural frequencies with tip mass and inertia are its real roots."""
    return _functions_of_lam(boundary_value_problem()[2])


def _taylor(kind: str, degree: int) -> sympy.Poly:
    """Taylor polynomial of cosh/sinh/cos/sin of ``lam`` up to ``lam^degree`` (exact rationals)."""
    terms = []
    for k in range(degree + 1):
        if kind in ("ch", "co") and k % 2 == 0:
            sign = (-1) ** (k // 2) if kind == "co" else 1
            terms.append(sympy.Rational(sign, sympy.factorial(k)) * lam**k)
        if kind in ("sh", "si") and k % 2 == 1:
            sign = (-1) ** (k // 2) if kind == "si" else 1
            terms.append(sympy.Rational(sign, sympy.factorial(k)) * lam**k)
    return sum(terms)


def _in_q(expr: sympy.Expr, shift: int) -> sympy.Expr:
    """``expr / lam^shift`` with the Taylor polynomials inserted, as a polynomial in ``q = lam^4``."""
    degree = 4 * SERIES_DEGREE + shift
    series = {s: _taylor(str(s), degree + 4) for s in (_CH, _SH, _CO, _SI)}
    poly = sympy.Poly(sympy.expand(expr.subs(series)), lam)
    out = 0
    for (power,), coefficient in poly.terms():
        if power > degree:
            continue
        k, rest = divmod(power - shift, 4)
        assert rest == 0 and k >= 0, (power, shift)  # an entire function of lam^4 times lam^shift
        out += sympy.factor(coefficient) * q**k
    return out


def series_forms() -> dict[str, sympy.Expr]:
    """``N_w / lam^2``, ``N_t / lam`` and ``Delta`` as polynomials of degree :data:`SERIES_DEGREE` in ``q``."""
    N_w, N_t, delta = boundary_value_problem()
    return {"deflection_numerator": _in_q(N_w, 2), "rotation_numerator": _in_q(N_t, 1),
            "denominator": _in_q(delta, 0)}


#: The scaling variables of :func:`scaled_forms`: ``u = exp(-lam)``, ``v = exp(-i lam)``.
u, v = sympy.symbols("u v")


def scaled_polynomials() -> dict[str, sympy.Expr]:
    """``4 u v`` times ``N_w``, ``N_t`` and ``Delta`` as polynomials in ``u``, ``v`` (symbols).

    ``cosh = (1 + u^2) / (2u)``, ``sinh = (1 - u^2) / (2u)``, ``cos = (1 + v^2) / (2v)``,
    ``sin = (1 - v^2) / (2 i v)``; every product in ``N_w, N_t, Delta`` has at most one
    hyperbolic and one trigonometric factor, so ``4 u v`` clears every denominator.
    """
    sub = {_CH: (1 + u**2) / (2 * u), _SH: (1 - u**2) / (2 * u), _CO: (1 + v**2) / (2 * v),
           _SI: (1 - v**2) / (2 * sympy.I * v)}
    out = {}
    for name, expr in zip(("deflection_numerator", "rotation_numerator", "denominator"),
                          boundary_value_problem()):
        scaled = sympy.expand(sympy.cancel(4 * u * v * expr.subs(sub)))
        poly = sympy.Poly(scaled, u, v)
        assert all(min(m) >= 0 for m in poly.monoms()), name  # no negative powers left
        out[name] = sympy.collect(scaled, [u, v])
    return out


def scaled_forms() -> dict[str, sympy.Expr]:
    """:func:`scaled_polynomials` with ``u = exp(-lam)`` and ``v = exp(-i lam)``: in ``lam`` alone."""
    return {name: expr.subs({u: sympy.exp(-lam), v: sympy.exp(-sympy.I * lam)})
            for name, expr in scaled_polynomials().items()}


def scaled_frequency_equation() -> sympy.Expr:
    """``2 exp(-lam) Delta(lam)`` for real ``lam >= 0``: real, bounded, same roots."""
    u = sympy.Symbol("u")
    delta = boundary_value_problem()[2]
    sub = {_CH: (1 + u**2) / (2 * u), _SH: (1 - u**2) / (2 * u), _CO: sympy.cos(lam),
           _SI: sympy.sin(lam)}
    scaled = sympy.expand(sympy.cancel(2 * u * delta.subs(sub)))
    return scaled.subs(u, sympy.exp(-lam))
