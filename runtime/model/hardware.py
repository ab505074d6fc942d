"""The hardware around the actuator: amplifier, current limit, displacement sensor, model trust.

The paper designs its controller as if any voltage, current and sensor were available. A
controller one could build has to respect the drive electronics and the sensor; this module
holds their numbers (:class:`Hardware`) with documented defaults, and reads them from the
``[hardware]`` table of the same TOML parameter file that :func:`trilayer.runtime.model.params.load`
reads (that function ignores the table)::

    base = "paper"
    h_ppy = 30e-6

    [hardware]
    voltage_limit = 1.5       # V
    sensor_noise_rms = 0.5e-6 # m

Missing keys take the defaults below; unknown keys, non-numbers and values outside the usable
ranges raise one-line errors naming the file and the key.

Where each default comes from (none is given by the paper, so each is a stated assumption):

``voltage_limit`` 2 V
    PPy trilayers in an organic electrolyte are driven at 0.5..2 V; beyond about 2 V the
    polymer over-oxidises and degrades (the paper's abstract: "low voltage"). The upper end.
``amplifier_bandwidth`` 6.3e4 rad/s (10 kHz)
    a small power op-amp buffer or potentiostat stage driving a few-ohm load.
``current_limit`` 0.1 A
    the output current of such a stage (100 mA class); with ``R = 14 ohm`` (Table 1) a 2 V step
    draws 0.14 A into the double layer, so the limit is active.
``sensor_noise_rms`` 1 um over ``sensor_bandwidth`` 1.26e4 rad/s (2 kHz)
    a laser-triangulation displacement sensor of the kind used for such benders (1 um RMS at
    full bandwidth, the figure the issue quotes; less with averaging, at lower bandwidth).
``noise_voltage_fraction`` 0.1
    the share of the amplifier range the sensor noise may take (RMS); the rest is for the signal.
``sample_period`` 1e-4 s
    a 10 kHz digital implementation; the loop sees about 1.5 sample periods of delay
    (zero-order hold plus computation).
``model_error_low``, ``model_error_high``, ``model_trust_frequency`` 0.1, 2, 1e3 rad/s
    the multiplicative uncertainty of the design model: 10 % at low frequency (the Eq. 11 box
    already covers the electrochemistry), 100 % at ``model_trust_frequency`` and 200 % above:
    1e3 rad/s lies between the second (400..560 rad/s) and third (1.3e3..1.6e3 rad/s) beam
    modes, beyond which the modes' frequencies and residues depend on the mesh, the damping
    model and the clamp, none of which the paper identifies.
"""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib
from typing import Any

from trilayer.runtime.model.params import read_toml, short_repr

__all__ = ["Hardware", "HARDWARE_INFO", "default", "load", "from_mapping"]


def _field(default: float, unit: str, doc: str, lower: float, upper: float) -> Any:
    return dataclasses.field(default=default, metadata={"unit": unit, "doc": doc, "lower": lower,
                                                        "upper": upper, "source": _SOURCE[doc]})


#: Where each default comes from (the module docstring says more), by field meaning.
_SOURCE = {
    "amplifier voltage limit": "PPy trilayers are driven at 0.5..2 V; above ~2 V the polymer over-oxidises",
    "amplifier bandwidth": "a small power op-amp or potentiostat stage (10 kHz)",
    "actuator current limit": "a 100 mA-class amplifier stage",
    "displacement sensor noise, RMS": "a laser-triangulation sensor at full bandwidth (1 um RMS)",
    "displacement sensor bandwidth": "such a sensor's output filter (2 kHz)",
    "share of the voltage range for noise": "a choice: 10 % for noise, the rest for the signal",
    "sample period of the digital controller": "a 10 kHz digital implementation (1.5 periods of delay)",
    "relative model error at low frequency": "the Eq. (11) box covers the electrochemistry; 10 % for the rest",
    "relative model error at high frequency": "beyond the trusted band the model may be off by 200 %",
    "frequency where the model error is 100 %": "between the 2nd (400..560) and 3rd (1.3e3..1.6e3 rad/s) beam modes",
}


@dataclasses.dataclass(frozen=True)
class Hardware:
    """Limits of the drive electronics and the sensor, SI units (defaults: module docstring).

    Parameters
    ----------
    voltage_limit : float
        largest amplifier output voltage magnitude, V.
    amplifier_bandwidth : float
        amplifier -3 dB bandwidth (first-order lag), rad/s.
    current_limit : float
        largest actuator current magnitude the amplifier supplies, A.
    sensor_noise_rms : float
        RMS displacement noise of the sensor over ``sensor_bandwidth``, m.
    sensor_bandwidth : float
        sensor -3 dB bandwidth (first-order lag), rad/s.
    noise_voltage_fraction : float
        share of ``voltage_limit`` the noise-induced control voltage may take, in (0, 1].
    sample_period : float
        sample period of a digital implementation, s (its delay is 1.5 periods).
    model_error_low : float
        relative model error at low frequency.
    model_error_high : float
        relative model error at high frequency, > ``model_error_low``.
    model_trust_frequency : float
        frequency where the relative model error reaches 1, rad/s.

    Raises
    ------
    TypeError
        a field that is not a real number.
    ValueError
        a field outside its usable range (``HARDWARE_INFO[name]["lower"]`` to ``["upper"]``),
        or ``model_error_high <= model_error_low``.
    """

    voltage_limit: float = _field(2.0, "V", "amplifier voltage limit", 1e-3, 1e3)
    amplifier_bandwidth: float = _field(2.0 * math.pi * 1e4, "rad/s", "amplifier bandwidth",
                                        1.0, 1e9)
    current_limit: float = _field(0.1, "A", "actuator current limit", 1e-6, 1e3)
    sensor_noise_rms: float = _field(1e-6, "m", "displacement sensor noise, RMS", 1e-12, 1e-2)
    sensor_bandwidth: float = _field(2.0 * math.pi * 2e3, "rad/s", "displacement sensor bandwidth",
                                     1.0, 1e9)
    noise_voltage_fraction: float = _field(0.1, "1", "share of the voltage range for noise",
                                           1e-6, 1.0)
    sample_period: float = _field(1e-4, "s", "sample period of the digital controller", 0.0, 1.0)
    model_error_low: float = _field(0.1, "1", "relative model error at low frequency", 0.0, 0.99)
    model_error_high: float = _field(2.0, "1", "relative model error at high frequency", 1.01, 1e3)
    model_trust_frequency: float = _field(1e3, "rad/s", "frequency where the model error is 100 %",
                                          1e-3, 1e9)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _checked(f, getattr(self, f.name)))

    def as_dict(self) -> dict[str, float]:
        """The fields as ``{name: value}`` (SI units), in declaration order."""
        return {name: getattr(self, name) for name in HARDWARE_INFO}

    @property
    def noise_amplification_limit(self) -> float:
        """Largest ``|G/(1+L)|`` allowed by the noise budget, V per m of sensor noise.

        ``noise_voltage_fraction * voltage_limit / sensor_noise_rms``: the noise-induced control
        voltage is at most ``max |G/(1+L)|`` times the noise RMS.
        """
        return self.noise_voltage_fraction * self.voltage_limit / self.sensor_noise_rms


def _checked(f: dataclasses.Field, value: Any) -> float:
    meta = f.metadata
    expected = f"a finite real number in [{meta['lower']:g}, {meta['upper']:g}] {meta['unit']}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            import numpy
            ok = isinstance(value, (numpy.integer, numpy.floating))
        except ImportError:  # pragma: no cover - numpy is a core dependency
            ok = False
        if not ok:
            raise TypeError(f"Hardware.{f.name} must be {expected}, got {short_repr(value)} of type "
                            f"{type(value).__name__}")
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not (math.isfinite(x) and meta["lower"] <= x <= meta["upper"]):
        raise ValueError(f"Hardware.{f.name} = {short_repr(value)} is out of range: expected {expected}")
    return x


#: Unit, meaning and usable range of every field.
HARDWARE_INFO: dict[str, dict[str, Any]] = {f.name: dict(f.metadata) for f in dataclasses.fields(Hardware)}


def default() -> Hardware:
    """The documented defaults (module docstring).

    Returns
    -------
    Hardware
    """
    return Hardware()


def from_mapping(data: Any, where: str = "hardware") -> Hardware:
    """A :class:`Hardware` from a mapping of field names to numbers (missing: defaults).

    Parameters
    ----------
    data : mapping
        ``{field: number}``.
    where : str
        prefix of error messages (e.g. the file name).

    Returns
    -------
    Hardware

    Raises
    ------
    TypeError
        ``data`` is not a mapping, or a value is not a number.
    ValueError
        an unknown key or a value out of range.
    """
    if not isinstance(data, dict):
        raise TypeError(f"{where}: the [hardware] table must be a table of numbers, got "
                        f"{short_repr(data)}")
    unknown = sorted(set(data) - set(HARDWARE_INFO))
    if unknown:
        raise ValueError(f"{where}: unknown [hardware] key(s) {short_repr(unknown, 200)}; allowed "
                         f"keys are {list(HARDWARE_INFO)}")
    try:
        return Hardware(**data)
    except (TypeError, ValueError) as error:
        raise type(error)(f"{where}: [hardware] {str(error).replace('Hardware.', 'key ', 1)}") from None


def load(path: str | os.PathLike) -> Hardware:
    """Read the ``[hardware]`` table of a TOML parameter file (defaults if it has none).

    Parameters
    ----------
    path : str or os.PathLike
        the parameter file (schema of :func:`trilayer.runtime.model.params.load`).

    Returns
    -------
    Hardware

    Raises
    ------
    ValueError
        malformed TOML, an oversized file, unknown keys or out-of-range values.
    TypeError
        a value that is not a number.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> file = pathlib.Path(tempfile.mkdtemp()) / "rig.toml"
    >>> _ = file.write_text('base = "paper"\\n[hardware]\\nvoltage_limit = 1.5\\n')
    >>> load(file).voltage_limit
    1.5
    """
    path = pathlib.Path(path)
    data = read_toml(path)
    return from_mapping(data.get("hardware", {}), str(path))
