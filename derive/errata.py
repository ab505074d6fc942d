"""Printed equations of the paper, encoded as printed and compared with their derivations.

Each :class:`Check` holds one printed equation (typos included) as a sympy expression, the
derived counterpart, and what a reader who used the printed form would get wrong. The checks
that disagree are the symbolic errata; they are emitted as data into
``generated/errata.py`` so that the runtime can report them without sympy. Every record has a
stable ``key`` (e.g. ``"eq10.num.s3"``: Eq. 10, numerator, coefficient of ``s^3``); look records
up by it, never by their text. A scalar erratum in physical quantities is also emitted as a
function of those quantities returning the printed and the derived value, listed by key in
``EVALUATE``. Numeric findings (printed tables that disagree with the model or with each other)
are added by the runtime.
"""

import functools
from dataclasses import dataclass, field

import sympy

from trilayer.derive import admittance, beam, coupling
from trilayer.derive.symbols import (
    C, D, EI, E_ppy, R, alpha, delta, h, h_ppy, h_pvdf, length, s, width, x,
)

__all__ = ['TABLE_1', 'Check', 'checks', 'errata', 'evaluable', 'verified']

#: Table 1 of the paper, as printed (SI); used only to put a number on a consequence.
TABLE_1 = {D: sympy.Rational(2, 10**10), h: sympy.Rational(24, 10**6), R: 14,
           delta: sympy.Rational(27, 10**9), C: sympy.Rational(523, 10**7)}


@dataclass(frozen=True)
class Check:
    """One printed equation against its derivation."""

    key: str  #: stable identifier, e.g. "eq10.num.s3"
    where: str  #: equation reference, e.g. "Eq. (10)"
    what: str  #: which part of the equation
    printed: sympy.Basic
    derived: sympy.Basic
    consequence: str  #: what using the printed form does (used when they disagree)
    #: the physical quantities a scalar check is evaluated in (sorted by name); empty: not emitted
    #: as a function
    arguments: tuple[sympy.Symbol, ...] = field(default=())

    @functools.cached_property
    def agrees(self) -> bool:
        """Whether printed and derived are identical as expressions (after simplification;
        decided once per check, it is the costly part)."""
        printed, derived = sympy.Matrix([self.printed]), sympy.Matrix([self.derived])
        if printed.shape != derived.shape:
            return False
        return all(_is_zero(p - d) for p, d in zip(printed, derived))

    @property
    def function_name(self) -> str:
        """Name of the emitted evaluation function: the key with ``.`` replaced by ``_``."""
        return self.key.replace(".", "_")

    def as_record(self) -> dict[str, str]:
        """A plain ``{"key", "where", "what", "printed", "derived", "consequence"}`` record."""
        return {"key": self.key, "where": self.where, "what": self.what, "printed": sympy.sstr(self.printed),
                "derived": sympy.sstr(self.derived), "consequence": self.consequence}


def _is_zero(expression: sympy.Expr) -> bool:
    difference = sympy.simplify(expression)
    if difference != 0:  # hyperbolic identities need the exponential form
        difference = sympy.simplify(difference.rewrite(sympy.exp))
    return difference == 0


def _ratio_at_table_1(printed: sympy.Expr, derived: sympy.Expr) -> str:
    ratio = sympy.simplify(printed / derived)
    value = sympy.N(ratio.subs(TABLE_1), 4)
    return f"printed/derived = {sympy.sstr(ratio)}, which is {value} with Table 1's values"


def _eq10_checks() -> list[Check]:
    num, den = admittance.series_polynomials(3)
    pi = sympy.pi
    printed_num = {
        4: 1 / (2 * R),
        3: 3 / (delta * R * h) + sympy.Rational(35, 8) * pi**2 * D / (R * h**2),
        2: 35 / (2 * delta * R * h**3) + sympy.Rational(259, 32) * pi**4 * D**2 / (R * h**4),
        1: sympy.Rational(259, 16) * pi**4 * D**3 / (R * delta * h**5)
        + sympy.Rational(225, 128) * pi**6 * D**3 / (R * h**6),
    }
    printed_den = {
        3: sympy.Rational(35, 4) * pi**2 * D / h**2 + 6 * D / (delta * h) + 1 / (R * C),
        2: sympy.Rational(35, 4) * pi**2 * D / (R * C * h**2) + 35 * pi**2 * D**2 / (delta * h**3)
        + sympy.Rational(259, 16) * pi**4 * D**2 / h**4,
        1: sympy.Rational(259, 16) * pi**4 * D**2 / (R * C * h**4)
        + sympy.Rational(259, 8) * pi**4 * D**3 / (delta * h**5)
        + sympy.Rational(225, 64) * pi**6 * D**3 / h**6,
        0: sympy.Rational(225, 64) * pi**6 * D**3 / (R * C * h**6),
    }
    a1, a2, a3, a4 = sympy.symbols("a1:5")
    checks = [Check(
        "eq10.num.template", "Eq. (10)", "numerator template",
        a1 * s**4 + a2 * s**3 + a1 * s**2 + a4 * s, a1 * s**4 + a2 * s**3 + a3 * s**2 + a4 * s,
        "a1 appears twice and a3 never: read literally the s^2 coefficient would equal the s^4 "
        "one. The coefficients given under 'Num(s)' are the intended a1..a4.")]
    arguments = (C, D, R, delta, h)  # sorted by name
    for polynomial, printed_all, derived_all in (("Num", printed_num, num), ("Den", printed_den, den)):
        for power, printed in sorted(printed_all.items(), reverse=True):
            derived = derived_all[power]
            checks.append(Check(f"eq10.{polynomial.lower()}.s{power}", "Eq. (10)",
                                f"{polynomial}(s), coefficient of s^{power}", printed, derived,
                                _ratio_at_table_1(printed, derived), arguments))
    return checks


def _eq9_check(n_terms: int = 4) -> Check:
    term = sum(1 / (s + pi_n) for pi_n in
               (sympy.pi**2 * (2 * n + 1) ** 2 * D * (2 * h) ** -2 for n in range(n_terms)))
    printed = sympy.Rational(1, 2) * s / (s * R + 1 / (C * (1 + 2 * D / (h * delta) * term)))
    return Check("eq9.series", "Eq. (9)", f"series admittance truncated after {n_terms} terms",
                 printed, admittance.series(n_terms), "")


def _eq16_check() -> Check:
    th = sympy.tanh(h * sympy.sqrt(s / D))
    printed = (1 / (2 * length) * E_ppy * alpha * (h_ppy + h_pvdf)
               / (s * R + 1 / (C * (1 + sympy.sqrt(D) / (delta * sympy.sqrt(s)) * th))))
    return Check("eq16.moment_transfer", "Eq. (16)", "voltage-to-moment transfer T_a/V", printed,
                 coupling.moment_transfer(), "")


def _beam_checks() -> list[Check]:
    l = length
    N = beam.shape_functions(l)
    d2N = N.diff(x, 2)
    # Eq. (22) as printed has a leading 1/2 (the 1/2 of the energy in Eq. 21, copied twice).
    printed_K = (sympy.Rational(1, 2) * EI * d2N * d2N.T).applyfunc(
        lambda e: sympy.integrate(sympy.expand(e), (x, 0, l)))
    return [
        Check("eq7.admittance", "Eq. (7)", "one-interface admittance, from Eqs. (1)-(6)",
              2 * admittance.exact(), admittance.from_diffusion(), ""),
        Check("eq15.moment_per_charge_density", "Eq. (15)", "moment per charge density T_a/rho",
              E_ppy * alpha * width * h_ppy * (h_ppy + h_pvdf), coupling.moment_per_charge_density(), ""),
        # (immutable: the checks are shared by every caller of checks())
        Check("eq22.stiffness", "Eq. (22)", "element stiffness matrix", sympy.ImmutableMatrix(printed_K),
              sympy.ImmutableMatrix(beam.element_stiffness(l)),
              "the printed 1/2 halves the stiffness: every natural frequency would drop by a "
              "factor sqrt(2) (14.2 Hz -> 10.0 Hz for the same mass). The factor 1/2 belongs "
              "to the strain energy, Eq. (21), not to [K]."),
        Check("eq23_24.load", "Eq. (23)-(24)", "nodal load vector of the actuation moment",
              sympy.ImmutableMatrix(beam.moment_load_printed(l)), sympy.ImmutableMatrix(beam.moment_load(l)),
              "the printed {f} = int N' dx = [-1, 0, 1, 0] puts forces on the deflection DOFs: "
              "assembled, it is a transverse tip force of magnitude T_a (units N m, not N), "
              "instead of the moment T_a on the tip rotation. The virtual work of a bending "
              "moment is int T_a delta(y'') dx, so {f} = int N'' dx = [0, -1, 0, 1]."),
    ]


def checks() -> list[Check]:
    """Every printed equation that the derivations touch, in paper order."""
    return list(_checks())


@functools.cache
def _checks() -> tuple[Check, ...]:
    # derived once per process: errata(), evaluable() and verified() all read them, and the
    # derivations (Eq. 7 from the diffusion equation above all) are most of `trilayer derive`
    beam_checks = _beam_checks()
    return (beam_checks[0], _eq9_check(), *_eq10_checks(), beam_checks[1], _eq16_check(), *beam_checks[2:])


def errata() -> list[dict[str, str]]:
    """The checks that disagree, as ``{"key", "where", "what", "printed", "derived", "consequence"}``."""
    return [c.as_record() for c in checks() if not c.agrees]


def evaluable() -> list[Check]:
    """The disagreeing checks that are scalar expressions in physical quantities (emitted as functions)."""
    out = []
    for c in checks():
        if c.agrees or not c.arguments:
            continue
        names = [a.name for a in c.arguments]
        if names != sorted(names):
            raise ValueError(f"{c.key}: arguments must be sorted by name, got {names}")
        free = (sympy.sympify(c.printed).free_symbols | sympy.sympify(c.derived).free_symbols)
        if not free <= set(c.arguments):
            raise ValueError(f"{c.key}: symbols {sorted(map(str, free - set(c.arguments)))} are "
                             "not arguments")
        out.append(c)
    return out


def verified() -> list[dict[str, str]]:
    """The printed equations that agree with their derivation, as ``{"key", "where", "what"}``."""
    return [{"key": c.key, "where": c.where, "what": c.what} for c in checks() if c.agrees]
