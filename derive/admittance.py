"""Electrochemical admittance of the trilayer (paper Eq. 7-10).

Eq. (7) is the Diffusive-Elastic-Metal admittance of one PPy/electrolyte interface; the
trilayer sees two interfaces in series, so Eq. (8) halves it. Dividing numerator and denominator
of Eq. (7) by ``sqrt(s)`` gives the form used everywhere below::

    Y(s) = 1/2 * s / (R s + 1 / (C T(s))),   T(s) = 1 + sqrt(D)/(delta sqrt(s)) tanh(h sqrt(s/D))

and the Mittag-Leffler expansion ``tanh(z)/z = sum_n 2 / (z^2 + (n + 1/2)^2 pi^2)`` turns
``T(s)`` into ``1 + 2D/(h delta) sum_n 1/(s + p_n)`` with ``p_n = (2n+1)^2 pi^2 D / (4 h^2)``
(Eq. 9). Truncating after ``N`` terms and clearing denominators, with ``Q = prod (s + p_n)`` and
``P = Q T_N``, gives a rational admittance of order ``N + 1``::

    Y_N(s) = (s P / (2R)) / (s P + Q / (R C))          (monic denominator, as Eq. 10)

whose coefficients are closed forms in ``(C, D, R, delta, h)``. Eq. (10) is the case ``N = 3``.
"""

import sympy

from trilayer.derive.symbols import C, D, R, delta, h, s

__all__ = [
    'N_TERMS', 'tanh_factor', 'exact', 'exact_from_factor', 'series_pole',
    'series_factor', 'series_polynomials', 'series', 'from_diffusion',
]

#: Truncation orders emitted into ``generated/admittance_series.py``.
N_TERMS = tuple(range(1, 9))


def tanh_factor() -> sympy.Expr:
    """``T(s) = 1 + sqrt(D)/(delta sqrt(s)) tanh(h sqrt(s/D))``, the diffusion factor of Eq. (8)."""
    return 1 + sympy.sqrt(D) / (delta * sympy.sqrt(s)) * sympy.tanh(h * sympy.sqrt(s / D))


def exact() -> sympy.Expr:
    """The infinite-dimensional trilayer admittance, Eq. (8) as printed (it is correct)."""
    th = sympy.tanh(h * sympy.sqrt(s / D))
    num = s * (sympy.sqrt(D) / delta * th + sympy.sqrt(s))
    den = sympy.sqrt(s) / C + R * s ** sympy.Rational(3, 2) + R * sympy.sqrt(D) / delta * s * th
    return sympy.Rational(1, 2) * num / den


def exact_from_factor() -> sympy.Expr:
    """Eq. (8) rewritten with :func:`tanh_factor`: ``1/2 s / (R s + 1/(C T))``."""
    return sympy.Rational(1, 2) * s / (R * s + 1 / (C * tanh_factor()))


def series_pole(n: int) -> sympy.Expr:
    """``p_n = (2n+1)^2 pi^2 D / (4 h^2)``: the n-th diffusion pole of the series (Eq. 9)."""
    return (2 * n + 1) ** 2 * sympy.pi**2 * D / (4 * h**2)


def series_factor(n_terms: int) -> sympy.Expr:
    """``T_N(s) = 1 + 2D/(h delta) sum_{n<N} 1/(s + p_n)``, the truncated diffusion factor."""
    return 1 + 2 * D / (h * delta) * sum(1 / (s + series_pole(n)) for n in range(n_terms))


def series_polynomials(n_terms: int) -> tuple[list[sympy.Expr], list[sympy.Expr]]:
    """Coefficients of ``Y_N = num(s) / den(s)`` with monic ``den``, ascending powers of ``s``.

    Returns
    -------
    num, den : list of sympy.Expr
        ``n_terms + 2`` coefficients each (degree ``n_terms + 1``); ``num[0] == 0`` (the zero
        at the origin) and ``den[-1] == 1``.
    """
    if n_terms < 1:
        raise ValueError(f"n_terms must be >= 1, got {n_terms!r}")
    poles = [series_pole(n) for n in range(n_terms)]
    Q = sympy.prod([s + p for p in poles])
    P = Q + 2 * D / (h * delta) * sum(sympy.prod([s + q for j, q in enumerate(poles) if j != i])
                                      for i in range(n_terms))
    num = sympy.Poly(sympy.expand(s * P / (2 * R)), s)
    den = sympy.Poly(sympy.expand(s * P + Q / (R * C)), s)
    degree = n_terms + 1

    def coefficients(poly: sympy.Poly) -> list[sympy.Expr]:
        return [sympy.expand(poly.coeff_monomial(s**k)) for k in range(degree + 1)]

    return coefficients(num), coefficients(den)


def series(n_terms: int) -> sympy.Expr:
    """``Y_N(s)`` as a rational function of ``s`` (the truncation of Eq. 9 after N terms)."""
    return sympy.Rational(1, 2) * s / (R * s + 1 / (C * series_factor(n_terms)))


def from_diffusion() -> sympy.Expr:
    """Derive the one-interface admittance, Eq. (7), from Eqs. (1)-(6).

    In the Laplace domain Eq. (5) is ``s c = D c''`` on ``0 < x < h`` with ``c'(h) = 0``
    (Eq. 6), so ``c(x) = A cosh(k (h - x))`` with ``k = sqrt(s/D)``. Eq. (3) and Eq. (4) give
    the diffusion and double-layer currents ``I_D = -F A_s D c'(0)`` and
    ``I_C = F A_s delta s c(0)``; Kirchhoff (Eq. 1-2) gives ``V = I R + I_C / (s C)`` with
    ``I = I_C + I_D``. The common factor ``F A_s A`` cancels.
    """
    k = sympy.sqrt(s / D)
    xx = sympy.Symbol("xx", real=True)
    c = sympy.cosh(k * (h - xx))  # amplitude A = 1; it cancels
    assert sympy.simplify(sympy.diff(c, xx, 2) - s / D * c) == 0  # Eq. (5)
    assert sympy.diff(c, xx).subs(xx, h) == 0  # Eq. (6)
    I_D = -D * sympy.diff(c, xx).subs(xx, 0)
    I_C = delta * s * c.subs(xx, 0)
    current = I_C + I_D
    voltage = current * R + I_C / (s * C)
    # sinh = tanh cosh, after which the cosh(k h) common to every term cancels: a rational
    # function of sqrt(s), tanh and cosh, so cancel() does it (simplify() took 1.4 s of trigsimp
    # for the same expression)
    kh = k * h
    ratio = (current / voltage).subs(sympy.sinh(kh), sympy.tanh(kh) * sympy.cosh(kh))
    return sympy.factor(sympy.cancel(ratio))
