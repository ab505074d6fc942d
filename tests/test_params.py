"""Tests of trilayer.runtime.model.params: validation, paper values, rho_a identification, TOML I/O."""

import dataclasses
import math
import os

import numpy
import pytest

from trilayer.runtime.model import params
from trilayer.runtime.model.params import Parameters


def test_paper_values_are_tables_1_and_3():
    p = params.paper()
    expected = dict(D=2e-10, h=24e-6, R=14.0, delta=27e-9, C=5.23e-5, h_ppy=24e-6,
                    h_pvdf=110e-6, E_ppy=80e6, E_pvdf=312e6, length=25e-3, width=2e-3,
                    alpha=1e-10, damping_ratio=0.03)
    for name, value in expected.items():
        assert getattr(p, name) == value, name
    assert isinstance(p.rho_a, float)


def test_flexural_rigidity_by_hand():
    p = params.paper()
    # parallel-axis theorem, written independently of the generated closed form
    a, b = p.h_pvdf / 2, p.h_pvdf / 2 + p.h_ppy
    I_ppy = 2 * p.width * (b**3 - a**3) / 3
    I_pvdf = p.width * p.h_pvdf**3 / 12
    assert p.EI == pytest.approx(p.E_ppy * I_ppy + p.E_pvdf * I_pvdf, rel=1e-14)


def test_cantilever_roots_solve_characteristic_equation():
    roots = params.cantilever_beta_l(6)
    assert numpy.all(numpy.diff(roots) > 0)
    # relative residual of cos x cosh x + 1 = 0 and the textbook asymptote (2n-1) pi / 2
    for n, x in enumerate(roots, start=1):
        assert abs(math.cos(x) * math.cosh(x) + 1) / math.cosh(x) < 1e-14
    assert roots[0] == pytest.approx(1.875104068711961, abs=1e-13)
    assert roots[-1] == pytest.approx(11 * math.pi / 2, rel=1e-6)


def test_rho_a_puts_analytic_fundamental_at_14_2_hz():
    p = params.paper()
    beta = params.cantilever_beta_l(1)[0] / p.length
    f1 = beta**2 * math.sqrt(p.EI / p.rho_a) / (2 * math.pi)
    assert f1 == pytest.approx(14.2, rel=1e-13)
    density = p.rho_a / (p.width * (p.h_pvdf + 2 * p.h_ppy))
    assert 800 < density < 2000  # kg/m^3: a plausible polymer composite


@pytest.mark.parametrize("name, value, error", [
    ("D", -1.0, ValueError), ("R", 0.0, ValueError), ("C", math.inf, ValueError),
    ("h", math.nan, ValueError), ("damping_ratio", 1.0, ValueError),
    ("damping_ratio", -0.1, ValueError), ("delta", "27e-9", TypeError), ("E_ppy", True, TypeError),
    ("rho_a", None, TypeError), ("length", 1j, TypeError),
])
def test_invalid_values_name_the_field(name, value, error):
    with pytest.raises(error, match=name):
        params.paper().with_(**{name: value})


def test_with_and_frozen():
    p = params.paper()
    q = p.with_(R=20, damping_ratio=0.01)
    assert q.R == 20.0 and isinstance(q.R, float) and q.damping_ratio == 0.01 and p.R == 14.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.R = 1.0
    with pytest.raises(TypeError, match="resistance"):
        p.with_(resistance=1.0)
    assert Parameters(**p.as_dict()) == p


def test_toml_round_trip_is_exact(tmp_path):
    p = params.paper().with_(D=1.2345678901234567e-11, alpha=3.3e-10)
    path = tmp_path / "p.toml"
    params.dump(p, path)
    assert params.load(path) == p
    assert [f.name for f in tmp_path.iterdir()] == ["p.toml"]  # no temporary file left behind


def test_toml_base_paper_fills_missing_keys(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('base = "paper"\nR = 20\n')
    assert params.load(path) == params.paper().with_(R=20.0)


@pytest.mark.parametrize("text, error, needle", [
    ("R = 14.0\n", ValueError, "missing"),
    ('base = "paper"\nresistance = 1.0\n', ValueError, "resistance"),
    ('base = "paper"\nR = "14"\n', TypeError, "'R'"),
    ('base = "paper"\nR = true\n', TypeError, "'R'"),
    ('base = "paper"\nR = -14\n', ValueError, "R"),
    ('base = "table1"\n', ValueError, "base"),
    ("R = = 3\n", ValueError, "malformed"),
    ('base = "paper"\n[R]\nx = 1\n', TypeError, "'R'"),
])
def test_toml_errors_name_the_key(tmp_path, text, error, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(error, match=needle):
        params.load(path)


def test_dump_failure_leaves_old_file_intact(tmp_path, monkeypatch):
    path = tmp_path / "p.toml"
    params.dump(params.paper(), path)
    before = path.read_text()

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError):
        params.dump(params.paper().with_(R=99.0), path)
    assert path.read_text() == before
    assert [f.name for f in tmp_path.iterdir()] == ["p.toml"]


@pytest.mark.parametrize("content, message", [
    (b"R = = 3\n", "malformed TOML"),
    (b"R = 1\n\xff\n", "not UTF-8"),
    (b"a = " + b"[" * 2000 + b"]" * 2000 + b"\n", "nested too deeply"),
    (b"#" * (params.MAX_FILE_BYTES + 1), "larger than"),
])
def test_parameter_and_hardware_files_are_read_by_one_reader(tmp_path, content, message):
    from trilayer.runtime.model import hardware

    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    errors = []
    for load in (params.load, hardware.load):
        with pytest.raises(ValueError, match=message) as info:
            load(path)
        errors.append(str(info.value))
    assert errors[0] == errors[1] and errors[0].startswith(str(path))
