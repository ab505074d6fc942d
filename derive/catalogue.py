"""What ``trilayer derive`` emits: every module of ``generated/`` and its functions, each with
the sympy expressions of :mod:`trilayer.derive.beam`, ``beam_exact``, ``admittance``,
``coupling`` and ``errata`` (the machinery that renders them is :mod:`trilayer.derive.emit`)."""

from __future__ import annotations

import sympy

from trilayer.derive import admittance, beam, beam_exact, coupling, errata
from trilayer.derive import symbols as sym
from trilayer.derive.emit import Argument, Function, Module, Output

__all__ = ["modules"]


def _beam_module() -> Module:
    l = sym.length
    el = "length of the element, m"
    return Module("beam_element", "beam", beam.__doc__, functions=(
        Function("flexural_rigidity", "Flexural rigidity ``(EI)_PVDF + 2 (EI)_PPy`` of the trilayer section, N m^2.",
                 beam.flexural_rigidity.__doc__.split("\n", 1)[1],
                 (Argument(sym.E_ppy, "Young's modulus of PPy, Pa"),
                  Argument(sym.E_pvdf, "Young's modulus of PVDF, Pa"),
                  Argument(sym.h_ppy, "thickness of one PPy layer, m"),
                  Argument(sym.h_pvdf, "thickness of the PVDF core, m"),
                  Argument(sym.width, "width of the actuator, m")),
                 (Output("EI", beam.flexural_rigidity(), "flexural rigidity, N m^2"),)),
        Function("mass_per_length", "Mass per unit length ``(rho A)_PVDF + 2 (rho A)_PPy``, kg/m.", "",
                 (Argument(sym.h_ppy, "thickness of one PPy layer, m"),
                  Argument(sym.h_pvdf, "thickness of the PVDF core, m"),
                  Argument(sym.rho_ppy, "density of PPy, kg/m^3"),
                  Argument(sym.rho_pvdf, "density of PVDF, kg/m^3"),
                  Argument(sym.width, "width of the actuator, m")),
                 (Output("rho_a", beam.mass_per_length(), "mass per unit length, kg/m"),)),
        Function("shape_functions", "Hermite cubic shape functions ``N(x)`` of an element (Eq. 17).",
                 "The cubics whose value and slope at ``x = 0`` and ``x = length`` are the unit vectors of "
                 "``[w_i, theta_i, w_i+1, theta_i+1]``.",
                 (Argument(l, el), Argument(sym.x, "position along the element, m (0 <= x <= length)")),
                 (Output("N", list(beam.shape_functions(l)), "shape function values"),)),
        Function("element_mass", "Consistent mass matrix of a Hermite beam element (Eq. 19).",
                 "DOFs ``[w_i, theta_i, w_i+1, theta_i+1]``; ``int_0^l rho_a N N^T dx``.",
                 (Argument(l, el), Argument(sym.rho_a, "mass per unit length, kg/m")),
                 (Output("mass", beam.element_mass(l), "element mass matrix"),)),
        Function("element_stiffness", "Bending stiffness matrix of a Hermite beam element (Eq. 21).",
                 "DOFs ``[w_i, theta_i, w_i+1, theta_i+1]``; ``int_0^l EI N'' N''^T dx``.",
                 (Argument(sym.EI, "flexural rigidity, N m^2"), Argument(l, el)),
                 (Output("stiffness", beam.element_stiffness(l), "element stiffness matrix"),)),
        Function("tip_mass_matrix", "Tip-mass term ``m N(l) N(l)^T`` of the last element (Eq. 20).", "",
                 (Argument(l, el), Argument(sym.tip_mass, "point mass at the free end, kg")),
                 (Output("mass", beam.tip_mass_matrix(l), "tip-mass contribution to the element mass matrix"),)),
        Function("moment_load", "Consistent nodal load of a unit bending moment uniform along the element.",
                 beam.moment_load.__doc__.split("\n", 1)[1],
                 (Argument(l, el),),
                 (Output("load", list(beam.moment_load(l)), "nodal load per unit moment (N m per N m)"),)),
    ))


def _admittance_module() -> Module:
    functions = []
    for n in admittance.N_TERMS:
        num, den = admittance.series_polynomials(n)
        functions.append(Function(
            f"series_coefficients_{n}",
            f"Coefficients of the {n}-term series admittance ``Y_{n}(s) = num(s) / den(s)`` (Eq. 9).",
            f"Ascending powers of ``s``, degree {n + 1}; ``den`` is monic and ``num[0] == 0``."
            + (" This is Eq. (10) as derived." if n == 3 else ""),
            (Argument(sym.C, "double-layer capacitance, F"),
             Argument(sym.D, "diffusion coefficient, m^2/s"),
             Argument(sym.R, "electrolyte and contact resistance, ohm"),
             Argument(sym.delta, "double-layer thickness, m"),
             Argument(sym.h, "PPy layer thickness, m")),
            (Output("num", num, "numerator coefficients, A/V times powers of rad/s"),
             Output("den", den, "denominator coefficients (monic)"))))
    table = ", ".join(f"{n}: series_coefficients_{n}" for n in admittance.N_TERMS)
    return Module("admittance_series", "admittance", admittance.__doc__, functions=tuple(functions),
                  epilogue=f"#: ``{{n_terms: function}}`` for every emitted truncation order.\n"
                           f"SERIES_COEFFICIENTS = {{{table}}}")


def _coupling_module() -> Module:
    return Module("coupling", "coupling", coupling.__doc__, functions=(
        Function("moment_gain", "Moment per transferred charge ``g``: ``T_a(s) = g Y(s) V(s) / s``, N m/C.",
                 "``g = E_ppy alpha (h_ppy + h_pvdf) / L`` (Eq. 14-16).",
                 (Argument(sym.E_ppy, "Young's modulus of PPy, Pa"),
                  Argument(sym.alpha, "strain-to-charge ratio, m^3/C"),
                  Argument(sym.h_ppy, "thickness of one PPy layer, m"),
                  Argument(sym.h_pvdf, "thickness of the PVDF core, m"),
                  Argument(sym.length, "length of the actuator, m")),
                 (Output("gain", coupling.moment_gain(), "moment per charge, N m/C"),)),
        Function("moment_per_charge_density", "Moment per unit charge density ``T_a / rho`` (Eq. 15), N m^4/C.", "",
                 (Argument(sym.E_ppy, "Young's modulus of PPy, Pa"),
                  Argument(sym.alpha, "strain-to-charge ratio, m^3/C"),
                  Argument(sym.h_ppy, "thickness of one PPy layer, m"),
                  Argument(sym.h_pvdf, "thickness of the PVDF core, m"),
                  Argument(sym.width, "width of the actuator, m")),
                 (Output("moment", coupling.moment_per_charge_density(), "moment per charge density"),)),
    ))


def _errata_module() -> Module:
    docs = {"C": "double-layer capacitance, F", "D": "diffusion coefficient, m^2/s",
            "R": "electrolyte and contact resistance, ohm", "delta": "double-layer thickness, m",
            "h": "PPy layer thickness, m"}
    functions = tuple(
        Function(c.function_name, f"{c.where}, {c.what}: the printed and the derived expression.",
                 f"Erratum ``{c.key}``.\n\nPrinted: ``{sympy.sstr(c.printed)}``\n\n"
                 f"Derived: ``{sympy.sstr(c.derived)}``",
                 tuple(Argument(a, docs.get(a.name, a.name)) for a in c.arguments),
                 (Output("printed", c.printed, "value of the expression as printed"),
                  Output("derived", c.derived, "value of the derived expression")))
        for c in errata.evaluable())
    table = ", ".join(f"{c.key!r}: {c.function_name}" for c in errata.evaluable())
    return Module("errata", "errata", errata.__doc__, functions=functions, data=(
        ("ERRATA", "Printed equations that disagree with their derivation.", tuple(errata.errata())),
        ("VERIFIED", "Printed equations that agree with their derivation.", tuple(errata.verified())),
    ), epilogue="#: ``{key: function}``: the errata that evaluate to numbers, each function returning\n"
                f"#: ``(printed, derived)``.\nEVALUATE = {{{table}}}")


def _beam_exact_module() -> Module:
    b = beam_exact
    ratios = (Argument(b.inertia_ratio, "tip rotary inertia over rho_a L^3, >= 0"),)
    mass = (Argument(b.mass_ratio, "tip mass over the beam mass rho_a L, >= 0"),)
    z = b.lam_re + sympy.I * b.lam_im
    # the scaled forms in u = exp(-lam), v = exp(-i lam), computed once each (definitions)
    scaled = {k: v.subs(b.lam, z) for k, v in b.scaled_polynomials().items()}
    scaling = ((b.u, sympy.exp(-z)), (b.v, sympy.exp(-sympy.I * z)))
    # Horner's scheme in q: no powers of the complex q, one product and one sum per degree
    series = {k: sympy.horner(v, wrt=b.q).subs(b.q, b.q_re + sympy.I * b.q_im)
              for k, v in b.series_forms().items()}
    tip = ("``y_tip / T_a = L^2 / EI* * deflection`` and ``theta_tip / T_a = L / EI* * rotation`` "
           "(``EI* = EI (1 + 2 i zeta)`` with structural damping).")
    return Module("beam_exact", "beam_exact", b.__doc__, functions=(
        Function("tip_response_series", "Dimensionless tip deflection and rotation per tip moment, for ``|lam| <= 1``.",
                 f"Taylor polynomials of degree {b.SERIES_DEGREE} in ``q = lam^4`` of the entire numerators and "
                 "the frequency equation, then their ratio. " + tip,
                 ratios + mass + (Argument(b.q_im, "imaginary part of q = lam^4"),
                                  Argument(b.q_re, "real part of q = lam^4 = rho_a omega^2 L^4 / EI*")),
                 (Output("deflection", series["deflection_numerator"] / series["denominator"],
                         "W(1), tip deflection in units of T_a L^2 / EI*", complex=True),
                  Output("rotation", series["rotation_numerator"] / series["denominator"],
                         "W'(1), tip rotation in units of T_a L / EI*", complex=True)),
                 blocked=True),
        Function("tip_response_scaled", "Dimensionless tip deflection and rotation per tip moment, exponentially scaled.",
                 "Numerators and frequency equation multiplied by ``4 exp(-lam) exp(-i lam)``: bounded for "
                 "``Re lam >= 0 >= Im lam`` whatever ``|lam|`` (use for ``|lam| > 1``). " + tip,
                 ratios + (Argument(b.lam_im, "imaginary part of lam = beta L, <= 0"),
                           Argument(b.lam_re, "real part of lam = beta L, >= 0")) + mass,
                 (Output("deflection", scaled["deflection_numerator"] / (z**2 * scaled["denominator"]),
                         "W(1), tip deflection in units of T_a L^2 / EI*", complex=True),
                  Output("rotation", scaled["rotation_numerator"] / (z * scaled["denominator"]),
                         "W'(1), tip rotation in units of T_a L / EI*", complex=True)),
                 definitions=scaling, blocked=True),
        Function("frequency_equation", "The frequency equation ``2 exp(-lam) Delta(lam)`` for real ``lam``.",
                 "Its roots ``lam_n`` give the natural frequencies ``omega_n = lam_n^2 sqrt(EI / (rho_a L^4))``; "
                 "``1 + cos cosh`` for a bare cantilever, scaled so that it is bounded.",
                 ratios + (Argument(sympy.Symbol("lam", nonnegative=True, real=True), "lam = beta L, real, >= 0"),) + mass,
                 (Output("delta", b.scaled_frequency_equation().subs(b.lam, sympy.Symbol("lam", nonnegative=True, real=True)),
                         "2 exp(-lam) Delta(lam)"),)),
    ))


def modules() -> list[Module]:
    """Every module of ``generated/``, in the order they are written."""
    return [_beam_module(), _beam_exact_module(), _admittance_module(), _coupling_module(), _errata_module()]
