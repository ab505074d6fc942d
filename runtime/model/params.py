"""Physical parameters of the trilayer PPy actuator (paper Tables 1 and 3), in SI units.

:class:`Parameters` is a frozen dataclass validated at construction. :func:`paper` returns the
paper's values; :func:`load` and :func:`dump` read and write them as TOML.

Values the paper does not give are explicit fields with a documented source:

``alpha``
    strain-to-charge ratio of Eq. (12). The paper uses it (Eq. 13-16) but never gives a number;
    ``1e-10 m^3/C`` is a typical order of magnitude for PPy (Madden-type measurements report
    ``1e-10 .. 1e-9 m^3/C``). It only scales the voltage-to-moment gain.
``rho_a``
    mass per unit length of the composite beam, kg/m. The paper gives no densities, so
    :func:`paper` *identifies* it: ``rho_a`` is chosen such that the analytic clamped-free
    Euler-Bernoulli cantilever with the Table 3 flexural rigidity has its fundamental at the
    experimental 14.2 Hz of Table 4 (:func:`identify_rho_a`). The FEM frequencies of Table 4
    are then predictions for the higher modes and discretisation effects, not for mode 1.
``damping_ratio``
    modal damping ratio (Eq. 31-37), 0.03; the paper gives no value in its tables.

Usable ranges
-------------
Every field must lie in a documented *usable range* (inclusive, ``FIELD_INFO[name]["lower"]``
and ``["upper"]``), and four derived groups (:data:`GROUPS`) in theirs; outside them some
stage of the model stops being well conditioned (overflow in ``EI`` or the FEM matrices,
diffusion or RC poles outside the frequency grid, resonances without damping), so the value is
rejected at construction instead of failing minutes later. The paper's values lie at least two
decades inside every range (``damping_ratio`` 0.03 in ``[1e-3, 0.9]``)::

    field          usable range             paper
    D              1e-14 .. 1e-6  m^2/s     2e-10
    h              1e-7  .. 1e-2  m         24e-6
    R              1e-3  .. 1e5   ohm       14
    delta          1e-11 .. 1e-5  m         27e-9
    C              1e-9  .. 1     F         5.23e-5
    h_ppy          1e-7  .. 1e-2  m         24e-6
    h_pvdf         1e-7  .. 0.1   m         110e-6
    E_ppy, E_pvdf  1e4   .. 1e12  Pa        80e6, 312e6
    length         1e-4  .. 10    m         25e-3
    width          1e-5  .. 1     m         2e-3
    alpha          1e-14 .. 1e-6  m^3/C     1e-10
    rho_a          1e-9  .. 1e2   kg/m      4.14e-4
    damping_ratio  1e-3  .. 0.9             0.03

    group          usable range             paper    controls
    D/h^2          1e-6 .. 1e6   1/s        0.347    diffusion poles vs the RC pole
    h/delta        1    .. 1e6              889      series coupling K = 2D/(h delta)
    R*C            1e-9 .. 1e3   s          7.3e-4   charging pole inside the grid
    f1             1e-5 .. 1e8   Hz         14.2     first bending mode inside the grid

TOML files (:func:`load`)
-------------------------
A file is a flat table of the field names below with numbers (TOML integers or floats) in SI
units. Every field must be present, *unless* the file contains ``base = "paper"``: then the
missing fields are taken from :func:`paper` (explicitly requested, never silent). Note that with
``base = "paper"`` a missing ``rho_a`` is the paper's identified value, not re-identified for
changed stiffness or length. A ``[hardware]`` table is
ignored here (it is read by :func:`trilayer.runtime.model.hardware.load`). Unknown keys, wrong types, malformed TOML (also non-UTF-8 bytes or
deep nesting) and values outside the usable ranges raise a single one-line
``ValueError``/``TypeError`` naming the file, the key, its value (truncated) and the usable
range. Nothing in a file is ever executed.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import pathlib
import tempfile
import tomllib
from typing import Any

import numpy
import scipy.optimize

from trilayer.generated.beam_element import flexural_rigidity

__all__ = ["Parameters", "paper", "identify_rho_a", "cantilever_beta_l", "load", "read_toml", "dump",
           "FIELD_INFO", "GROUPS", "short_repr"]


def _field(unit: str, doc: str, lower: float, upper: float) -> Any:
    return dataclasses.field(metadata={"unit": unit, "doc": doc, "lower": lower, "upper": upper})


@dataclasses.dataclass(frozen=True)
class Parameters:
    """Physical parameters of the actuator, SI units, validated at construction.

    Every field is a finite real number in its documented *usable range* (``FIELD_INFO[name]
    ["lower"]`` to ``["upper"]``, inclusive; see the module docstring), chosen so that every stage
    of the model (admittance series and eigenproblems, FEM, plant state space, QFT templates,
    time simulation) stays well conditioned; the derived groups in :data:`GROUPS` are checked
    as well. Use :func:`paper` for the paper's values and
    :meth:`with_` (or :func:`dataclasses.replace`) to change some of them.

    Parameters
    ----------
    D : float
        diffusion coefficient of ions in PPy, m^2/s (Table 1).
    h : float
        diffusion thickness, m (Table 1; the PPy layer thickness).
    R : float
        electrolyte and contact resistance, ohm (Table 1).
    delta : float
        double-layer thickness, m (Table 1).
    C : float
        double-layer capacitance, F (Table 1).
    h_ppy : float
        thickness of one PPy layer, m (Table 3).
    h_pvdf : float
        thickness of the PVDF core, m (Table 3).
    E_ppy : float
        Young's modulus of PPy, Pa (Table 3).
    E_pvdf : float
        Young's modulus of PVDF, Pa (Table 3).
    length : float
        free length of the cantilever, m (Table 3).
    width : float
        width of the actuator, m (Table 3).
    alpha : float
        strain-to-charge ratio of Eq. (12), m^3/C (not given by the paper).
    rho_a : float
        mass per unit length, kg/m (not given by the paper; see :func:`identify_rho_a`).
    damping_ratio : float
        modal damping ratio, dimensionless, ``0 <= damping_ratio < 1``.

    Raises
    ------
    TypeError
        If a field is not a real number (bools and strings are rejected).
    ValueError
        If a field is not finite or outside its usable range, or a derived group of
        :data:`GROUPS` is outside its range.
    """

    D: float = _field("m^2/s", "diffusion coefficient", 1e-14, 1e-6)
    h: float = _field("m", "diffusion thickness (PPy layer)", 1e-7, 1e-2)
    R: float = _field("ohm", "electrolyte and contact resistance", 1e-3, 1e5)
    delta: float = _field("m", "double-layer thickness", 1e-11, 1e-5)
    C: float = _field("F", "double-layer capacitance", 1e-9, 1.0)
    h_ppy: float = _field("m", "thickness of one PPy layer", 1e-7, 1e-2)
    h_pvdf: float = _field("m", "thickness of the PVDF core", 1e-7, 0.1)
    E_ppy: float = _field("Pa", "Young's modulus of PPy", 1e4, 1e12)
    E_pvdf: float = _field("Pa", "Young's modulus of PVDF", 1e4, 1e12)
    length: float = _field("m", "free length of the actuator", 1e-4, 10.0)
    width: float = _field("m", "width of the actuator", 1e-5, 1.0)
    alpha: float = _field("m^3/C", "strain-to-charge ratio (not in the paper; typical PPy value)",
                          1e-14, 1e-6)
    rho_a: float = _field("kg/m", "mass per unit length (not in the paper; identified from 14.2 Hz)",
                          1e-9, 1e2)
    damping_ratio: float = _field("1", "modal damping ratio", 1e-3, 0.9)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _checked(f, getattr(self, f.name)))
        for group in GROUPS.values():
            value = group["value"](self)
            if not group["lower"] <= value <= group["upper"]:
                used = ", ".join(f"{k}={getattr(self, k)!r}" for k in group["keys"])
                raise ValueError(
                    f"Parameters: {group['name']} = {value:.4g} {group['unit']} (from {used}) is "
                    f"outside the usable range [{group['lower']:g}, {group['upper']:g}] "
                    f"{group['unit']}: {group['why']}")

    @property
    def EI(self) -> float:
        """Flexural rigidity of the trilayer section, N m^2 (generated closed form)."""
        return float(flexural_rigidity(self.E_ppy, self.E_pvdf, self.h_ppy, self.h_pvdf,
                                       self.width))

    def with_(self, **changes: float) -> Parameters:
        """Return a copy with some fields changed (validated like the constructor).

        Parameters
        ----------
        **changes : float
            new values of fields of :class:`Parameters`, by name, SI units.

        Returns
        -------
        Parameters

        Raises
        ------
        TypeError
            If a name is not a field of :class:`Parameters`.
        """
        unknown = sorted(set(changes) - set(FIELD_INFO))
        if unknown:
            raise TypeError(f"Parameters.with_: unknown field(s) {unknown}; "
                            f"expected some of {list(FIELD_INFO)}")
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        """The fields as a plain ``{name: value}`` dict (SI units), in declaration order."""
        return {name: getattr(self, name) for name in FIELD_INFO}


def short_repr(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters with a note of the full length.

    Parameters
    ----------
    value : Any
        any object.
    limit : int, optional
        largest number of characters kept.

    Returns
    -------
    str
        the repr, or its first ``limit`` characters followed by ``...(N chars)``.
    """
    try:
        text = repr(value)
    except Exception:  # a repr that itself fails (e.g. a huge int over the digit limit)
        text = f"<{type(value).__name__}>"
    text = text.replace("\n", " ")
    return text if len(text) <= limit else f"{text[:limit]}...({len(text)} chars)"


def _checked(f: dataclasses.Field, value: Any) -> float:
    """Validate one field value and return it as a Python float."""
    meta = f.metadata
    lo, hi = meta["lower"], meta["upper"]
    expected = (f"a finite real number in the usable range [{lo:g}, {hi:g}] {meta['unit']}")
    if isinstance(value, bool) or not isinstance(value, (int, float, numpy.integer,
                                                         numpy.floating)):
        raise TypeError(f"Parameters.{f.name} must be {expected}, got {short_repr(value)} of "
                        f"type {type(value).__name__}")
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not (math.isfinite(x) and lo <= x <= hi):
        raise ValueError(f"Parameters.{f.name} = {short_repr(value)} is out of range: expected "
                         f"{expected} ({_RANGE_REASON[f.name]})")
    return x


#: Why each field's usable range is what it is (quoted in the error message).
_RANGE_REASON = {
    "D": "ion diffusion in conducting polymers is 1e-14..1e-8 m^2/s; with h this sets D/h^2",
    "h": "PPy films of 0.1 um..1 cm; with D this sets D/h^2",
    "R": "beyond it the RC time constant leaves the frequency grid",
    "delta": "a double layer is 0.01 nm..10 um thick; with h this sets h/delta",
    "C": "beyond it the RC time constant leaves the frequency grid",
    "h_ppy": "a polymer film of 0.1 um..1 cm; sets the flexural rigidity",
    "h_pvdf": "a membrane of 0.1 um..10 cm; sets the flexural rigidity",
    "E_ppy": "soft gels (10 kPa) to stiff solids (1 TPa); beyond it EI overflows the FEM",
    "E_pvdf": "soft gels (10 kPa) to stiff solids (1 TPa); beyond it EI overflows the FEM",
    "length": "a beam model of 0.1 mm..10 m; sets the fundamental with EI and rho_a",
    "width": "10 um..1 m; sets the flexural rigidity",
    "alpha": "measured PPy values are 1e-10..1e-9 m^3/C; only scales the gain",
    "rho_a": "a section of 1e-9..1e2 kg/m; sets the fundamental with EI and length",
    "damping_ratio": ("zero damping gives infinite resonance peaks (the QFT templates and the "
                      "time simulation never settle); above 0.9 the modal model is meaningless"),
}


def _fundamental_hz(p: Parameters) -> float:
    """Analytic clamped-free fundamental ``(beta_1 L)^2 sqrt(EI/rho_a) / (2 pi L^2)``, Hz."""
    return 1.8751040687119611**2 * math.sqrt(p.EI / p.rho_a) / (2 * math.pi * p.length**2)


#: Derived groups checked at construction: each controls the conditioning of one model stage.
GROUPS: dict[str, dict[str, Any]] = {
    "D/h^2": dict(name="D/h^2", unit="1/s", lower=1e-6, upper=1e6, keys=("D", "h"),
                  value=lambda p: p.D / p.h**2,
                  why="the diffusion poles (2n+1)^2 pi^2 D/(4 h^2) must stay within 12 decades "
                      "of the RC pole for the series and eigenvalue problems to stay accurate"),
    "h/delta": dict(name="h/delta", unit="1", lower=1.0, upper=1e6, keys=("h", "delta"),
                    value=lambda p: p.h / p.delta,
                    why="the diffusion term (h/delta) tanh(z)/z must dominate the double layer "
                        "(>= 1) without swamping the series coupling K = 2D/(h delta)"),
    "R*C": dict(name="R*C", unit="s", lower=1e-9, upper=1e3, keys=("R", "C"),
                value=lambda p: p.R * p.C,
                why="the charging time constant must lie within the model's frequency range "
                    "(1e-3..1e9 rad/s)"),
    "f1": dict(name="fundamental f1", unit="Hz", lower=1e-5, upper=1e8,
               keys=("E_ppy", "E_pvdf", "h_ppy", "h_pvdf", "width", "length", "rho_a"),
               value=_fundamental_hz,
               why="the first bending mode must lie within the frequency range of the model "
                   "(FEM modes and electrical poles in one well-scaled state space)"),
}


#: ``{field name: {"unit", "doc", ...}}`` for every field, in declaration order.
FIELD_INFO: dict[str, dict[str, Any]] = {f.name: dict(f.metadata)
                                         for f in dataclasses.fields(Parameters)}


def cantilever_beta_l(n_modes: int) -> numpy.ndarray:
    """First roots ``beta_n L`` of the clamped-free characteristic equation ``cos x cosh x + 1 = 0``.

    Solved as ``cos x + 1/cosh x = 0`` (same roots) with :func:`scipy.optimize.brentq` on the
    brackets ``[(n-1) pi, n pi]``, each of which holds exactly one root, for ``n <= 20``. Beyond,
    the root is ``(n - 1/2) pi + (-1)^(n+1) 2 e^-((n - 1/2) pi) + ...``, whose correction is
    below 1e-26 of the root: ``(n - 1/2) pi`` to double precision, for any ``n`` (no overflow).

    Parameters
    ----------
    n_modes : int
        number of roots, ``>= 1``.

    Returns
    -------
    numpy.ndarray, shape (n_modes,)
        ``beta_n L``, ascending (1.8751..., 4.6941..., 7.8548..., ...).
    """
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, numpy.integer)) or n_modes < 1:
        raise ValueError(f"n_modes must be an integer >= 1, got {n_modes!r}")

    def f(x: float) -> float:
        return math.cos(x) + 1.0 / math.cosh(x)

    n_bracketed = min(int(n_modes), _BETA_L_BRACKETED)
    bracketed = [scipy.optimize.brentq(f, (n - 1) * math.pi, n * math.pi, xtol=1e-15,
                                       rtol=4 * numpy.finfo(float).eps)
                 for n in range(1, n_bracketed + 1)]
    asymptotic = (numpy.arange(n_bracketed + 1, int(n_modes) + 1) - 0.5) * math.pi
    return numpy.concatenate([numpy.array(bracketed), asymptotic])


#: Roots found by bracketing; above, ``(n - 1/2) pi`` is exact to double precision.
_BETA_L_BRACKETED = 20


def identify_rho_a(EI: float, length: float, f1_hz: float) -> float:
    """Mass per length that puts the analytic cantilever fundamental at ``f1_hz``.

    The clamped-free Euler-Bernoulli beam has ``omega_1 = (beta_1 L)^2 sqrt(EI / (rho_a L^4))``,
    hence ``rho_a = EI (beta_1 L)^4 / (omega_1^2 L^4)`` with ``omega_1 = 2 pi f1_hz``.

    Parameters
    ----------
    EI : float
        flexural rigidity, N m^2.
    length : float
        free length, m.
    f1_hz : float
        target fundamental frequency, Hz.

    Returns
    -------
    float
        mass per unit length, kg/m (finite and positive).

    Raises
    ------
    TypeError
        If an argument is not a real number (complex, string, bool).
    ValueError
        If an argument is not finite and positive, or the result is outside the float range.
    """
    for name, value in (("EI", EI), ("length", length), ("f1_hz", f1_hz)):
        if isinstance(value, (bool, complex, numpy.complexfloating)) \
                or not isinstance(value, (int, float, numpy.integer, numpy.floating)):
            raise TypeError(f"identify_rho_a: {name} must be a real number, got "
                            f"{short_repr(value)} of type {type(value).__name__}")
        try:
            ok = math.isfinite(float(value)) and value > 0
        except OverflowError:
            ok = False
        if not ok:
            raise ValueError(f"identify_rho_a: {name} must be a finite positive number, "
                             f"got {short_repr(value)}")
    beta_l = cantilever_beta_l(1)[0]
    omega = 2.0 * math.pi * float(f1_hz)
    # in logarithms: EI / (omega^2 L^4) overflows or underflows for extreme but finite inputs
    log_rho = (math.log(float(EI)) + 4 * math.log(beta_l) - 2 * math.log(omega)
               - 4 * math.log(float(length)))
    if not -700.0 < log_rho < 700.0:
        raise ValueError(f"identify_rho_a: EI = {short_repr(EI)}, length = {short_repr(length)}, "
                         f"f1_hz = {short_repr(f1_hz)} give rho_a = exp({log_rho:.4g}) kg/m, "
                         "outside the floating-point range")
    rho = float(EI * beta_l**4 / (omega**2 * length**4)) if -300.0 < log_rho < 300.0 \
        else math.exp(log_rho)
    return rho


#: Experimental fundamental of Table 4, Hz, used to identify ``rho_a``.
PAPER_F1_HZ = 14.2


@functools.lru_cache(maxsize=1)
def paper() -> Parameters:
    """The paper's parameters: Table 1 (electrochemistry) and Table 3 (mechanics).

    ``alpha = 1e-10 m^3/C`` and ``damping_ratio = 0.03`` are not given by the paper (see the
    module docstring); ``rho_a`` is identified with :func:`identify_rho_a` from the 14.2 Hz
    experimental fundamental of Table 4 (computed here, not typed in). The result, about
    4.14e-4 kg/m over the 2 mm x 158 um section, is a mean density of about 1.31e3 kg/m^3:
    plausible for a PVDF/PPy/electrolyte composite, which supports the identification.

    Returns
    -------
    Parameters
        the same (immutable, cached) object on every call.

    Examples
    --------
    >>> p = paper()
    >>> p.R, p.C, p.length
    (14.0, 5.23e-05, 0.025)
    >>> p.with_(R=20.0).R
    20.0
    """
    mech = dict(h_ppy=24e-6, h_pvdf=110e-6, E_ppy=80e6, E_pvdf=312e6, length=25e-3, width=2e-3)
    EI = float(flexural_rigidity(mech["E_ppy"], mech["E_pvdf"], mech["h_ppy"], mech["h_pvdf"],
                                 mech["width"]))
    return Parameters(D=2e-10, h=24e-6, R=14.0, delta=27e-9, C=5.23e-5, **mech, alpha=1e-10,
                      rho_a=identify_rho_a(EI, mech["length"], PAPER_F1_HZ),
                      damping_ratio=0.03)


def read_toml(path: str | os.PathLike) -> dict[str, Any]:
    """The table of a TOML parameter file, read whole and size-checked (shared by
    :func:`load` and :func:`trilayer.runtime.model.hardware.load`).

    Parameters
    ----------
    path : str or os.PathLike
        the TOML file.

    Returns
    -------
    dict
        The parsed top-level table.

    Raises
    ------
    ValueError
        A file over :data:`MAX_FILE_BYTES`, non-UTF-8 bytes or malformed TOML (also nesting too
        deep); the message is one line starting with the file name.
    """
    path = pathlib.Path(path)
    with open(path, "rb") as stream:
        raw = stream.read(MAX_FILE_BYTES + 1)
    if len(raw) > MAX_FILE_BYTES:
        raise ValueError(f"{path}: larger than {MAX_FILE_BYTES} bytes; a parameter file is a "
                         "short flat table of numbers")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ValueError(f"{path}: not UTF-8 text (byte 0x{raw[error.start]:02x} at offset "
                         f"{error.start}); TOML files are UTF-8") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        message = " ".join(str(error).split())
        raise ValueError(f"{path}: malformed TOML: {message[:200]}") from None
    except ValueError as error:  # e.g. an integer over Python's digit limit
        raise ValueError(f"{path}: malformed TOML: {short_repr(str(error), 200)}") from None
    except RecursionError:
        raise ValueError(f"{path}: malformed TOML: arrays or tables nested too deeply; expected "
                         "a flat table of numbers") from None
    return data


def load(path: str | os.PathLike) -> Parameters:
    """Read :class:`Parameters` from a TOML file (schema in the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        the TOML file.

    Returns
    -------
    Parameters

    Raises
    ------
    ValueError
        Malformed TOML (also non-UTF-8 bytes, nesting too deep, a file over
        :data:`MAX_FILE_BYTES`), unknown or missing keys, a bad ``base``, or a value outside its
        usable range. Every message is one line starting with the file name; long values are
        truncated.
    TypeError
        A value that is not a number.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> file = pathlib.Path(tempfile.mkdtemp()) / "thicker.toml"
    >>> _ = file.write_text('base = "paper"\\nh_ppy = 30e-6\\n')
    >>> load(file).h_ppy
    3e-05
    """
    path = pathlib.Path(path)
    data = read_toml(path)
    base = data.pop("base", None)
    data.pop("hardware", None)  # the drive electronics: trilayer.runtime.model.hardware.load
    if base is not None and base != "paper":
        raise ValueError(f"{path}: key 'base' must be the string \"paper\" if present, "
                         f"got {short_repr(base)}")
    unknown = sorted(set(data) - set(FIELD_INFO))
    if unknown:
        shown = short_repr([short_repr(key, 40) for key in unknown[:5]], 200)
        raise ValueError(f"{path}: unknown key(s) {shown}{' and more' if len(unknown) > 5 else ''}"
                         f"; allowed keys are 'base' and {list(FIELD_INFO)}")
    for key, value in data.items():
        info = FIELD_INFO[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise TypeError(f"{path}: key {key!r} must be a number ({info['unit']}) in the usable "
                            f"range [{info['lower']:g}, {info['upper']:g}], got "
                            f"{short_repr(value)} of type {type(value).__name__}")
        if isinstance(value, int) and abs(value) > 10**300:
            raise ValueError(f"{path}: key {key!r} = {short_repr(value)} is out of range: expected "
                             f"a value in the usable range [{info['lower']:g}, {info['upper']:g}] "
                             f"{info['unit']}")
    if base == "paper":
        values = paper().as_dict() | data
    else:
        missing = [key for key in FIELD_INFO if key not in data]
        if missing:
            raise ValueError(f"{path}: missing key(s) {missing}; give every field or add "
                             "base = \"paper\" to take the missing ones from params.paper()")
        values = data
    try:
        return Parameters(**values)
    except (TypeError, ValueError) as error:
        message = str(error).replace("Parameters.", "key ", 1) if str(error).startswith(
            "Parameters.") else str(error)
        raise type(error)(f"{path}: {message}") from None


#: Largest parameter file :func:`load` reads, bytes.
MAX_FILE_BYTES = 1 << 20


def dump(p: Parameters, path: str | os.PathLike) -> None:
    """Write ``p`` to a TOML file that :func:`load` reads back exactly.

    Every field is written (no ``base``), as the shortest ``repr`` that round-trips the float.
    The file is written to a temporary file in the same folder and moved into place with
    :func:`os.replace`, so ``path`` holds either the old content or the complete new one.

    Parameters
    ----------
    p : Parameters
        the parameters to write.
    path : str or os.PathLike
        the TOML file (replaced atomically if it exists).

    Raises
    ------
    TypeError
        If ``p`` is not a :class:`Parameters`.
    """
    if not isinstance(p, Parameters):
        raise TypeError(f"dump: p must be a Parameters, got {type(p).__name__}")
    path = pathlib.Path(path)
    lines = ["# trilayer actuator parameters, SI units (written by trilayer.runtime.model.params.dump)"]
    for name, info in FIELD_INFO.items():
        lines.append(f"{name} = {getattr(p, name)!r}  # {info['unit']}: {info['doc']}")
    text = "\n".join(lines) + "\n"
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
