"""Tests of trilayer.runtime.model.plant against python-control, independent compositions and limits."""

import math

import control
import numpy
import pytest

from trilayer.generated.coupling import moment_gain
from trilayer.runtime.model import admittance, fem, params, plant, plant_family
from trilayer.runtime.paper import tables
from trilayer.runtime.qft.interval import IntervalTF

OMEGA = numpy.logspace(-2, 4.5, 60)


@pytest.fixture(scope="module")
def p():
    return params.paper()


@pytest.fixture(scope="module")
def g(p):
    return float(moment_gain(p.E_ppy, p.alpha, p.h_ppy, p.h_pvdf, p.length))


def _ss_response(sys, omega):
    return numpy.array([complex(numpy.squeeze(sys(1j * w))) for w in omega])


# ---------------------------------------------------------------- agreement with python-control

def test_family_members_agree_with_their_statespace(p):
    fam = plant.family(p, tables.eq11(), (0.0, 30e-6))
    assert fam.n_plants == 2**6 * 2
    R = fam.response(OMEGA)
    assert R.shape == (128, OMEGA.size)
    for i in (0, 1, 37, 127):
        sys = fam.member(i)
        assert isinstance(sys, control.StateSpace)
        numpy.testing.assert_allclose(_ss_response(sys, OMEGA), R[i], rtol=1e-10)
    # python-control's own frequency_response on one member
    fr = control.frequency_response(fam.member(5), OMEGA)
    numpy.testing.assert_allclose(numpy.squeeze(fr.complex), R[5], rtol=1e-10)


def test_actuator_statespace_with_series_admittance_in_mm(p):
    Y = admittance.series(p, 3)
    act = plant.actuator(p, tip_mass=10e-6, admittance=Y, units="mm")
    assert act.output_unit == "mm/V"
    sys = act.to_statespace()
    numpy.testing.assert_allclose(_ss_response(sys, OMEGA), act.response(OMEGA), rtol=1e-10)
    metres = plant.actuator(p, tip_mass=10e-6, admittance=Y)
    assert metres.output_unit == "m/V"
    numpy.testing.assert_allclose(act.response(OMEGA), 1e3 * metres.response(OMEGA), rtol=1e-14)


def test_complex_admittance_poles_use_2x2_blocks(p):
    # a made-up admittance with a complex pole pair and a zero at s = 0
    Y = control.tf([0.05, 0.4, 0.2, 0.0],
                   numpy.polymul([1.0, 3.0], [1.0, 2.0, 26.0]))
    act = plant.actuator(p, 0.0, Y)
    A, B, C, D = (numpy.moveaxis(x, -1, 0) for x in act.family.to_statespace_arrays())  # batch last
    assert A.shape == (1, 3 + 24, 3 + 24) and B.shape == (1, 27, 1) and C.shape == (1, 1, 27)
    assert D.shape == (1, 1, 1) and numpy.all(D == 0)
    eig = numpy.sort_complex(numpy.linalg.eigvals(A[0, :3, :3]))
    numpy.testing.assert_allclose(eig, numpy.sort_complex(numpy.roots([1, 5, 32, 78])), rtol=1e-12)
    numpy.testing.assert_allclose(_ss_response(act.to_statespace(), OMEGA), act.response(OMEGA),
                                  rtol=1e-10)


def test_batched_statespace_arrays_match_members_and_poles(p):
    fam = plant.family(p, tables.eq11(), (0.0, 40e-6), sampling="random", n_samples=7,
                       seed=3)
    A, B, C, D = (numpy.moveaxis(x, -1, 0) for x in fam.to_statespace_arrays())  # batch last
    assert A.shape == (7, 27, 27)
    for i in (0, 6):
        sys = fam.member(i)
        numpy.testing.assert_array_equal(sys.A, A[i])
        numpy.testing.assert_array_equal(sys.C, C[i])
    # the spectrum is the admittance poles and the damped beam poles
    wn, z = fam.beam.omega[:, 2], fam.beam.damping_ratio[:, 2]
    beam_poles = numpy.concatenate([-z * wn + 1j * wn * numpy.sqrt(1 - z**2),
                                    -z * wn - 1j * wn * numpy.sqrt(1 - z**2)])
    expected = numpy.sort_complex(numpy.concatenate([fam.admittance_poles[2], beam_poles]))
    numpy.testing.assert_allclose(numpy.sort_complex(numpy.linalg.eigvals(A[2])), expected,
                                  rtol=1e-9)
    # well conditioned: the eigenvector matrix is nearly orthogonal (a companion-form
    # realisation of the same member has a condition number beyond 1e80)
    for i in range(7):
        assert numpy.linalg.cond(numpy.linalg.eig(A[i])[1]) < 10


# ---------------------------------------------------------------- independent compositions

def test_rational_response_equals_independent_composition(p, g):
    num, den = tables.eq11().sample(5, seed=11)
    masses = numpy.array([0.0, 5e-6, 1e-5, 2e-5, 3e-5])
    fam = plant.family(p, (num, den), masses)
    R = fam.response(OMEGA)
    # Horner evaluation of the same coefficients (the QFT helper's code), times the beam
    Y = IntervalTF.response(OMEGA, num, den)
    H = fem.from_parameters(p, 6, tip_mass=masses).tip_response(OMEGA)
    numpy.testing.assert_allclose(R, g * Y / (1j * OMEGA) * H, rtol=1e-10)


def test_series_plant_equals_zpk_composition(p, g):
    w = OMEGA
    act = plant.actuator(p, 0.0, admittance.series(p, 4))
    H = fem.from_parameters(p, 6).tip_response(w)
    ref = g * admittance.series_response(p, 4, w) / (1j * w) * H
    numpy.testing.assert_allclose(act.response(w), ref, rtol=1e-9)


def test_exact_plant_and_its_static_limit(p, g):
    act = plant.actuator(p, 0.0, "exact")
    w = OMEGA
    H = fem.from_parameters(p, 6).tip_response(w)
    ref = g * admittance.exact(1j * w, p) / (1j * w) * H
    numpy.testing.assert_allclose(act.response(w), ref, rtol=1e-13)
    # omega = 0: Y/s -> C (1 + h/delta)/2, beam -> L^2/(2 EI)
    static = act.response([0.0])[0]
    assert static.imag == 0
    assert static.real == pytest.approx(
        g * 0.5 * p.C * (1 + p.h / p.delta) * p.length**2 / (2 * p.EI), rel=1e-12)
    tiny = plant.charge_per_volt_exact(p, [1e-9])[0]
    assert tiny == pytest.approx(plant.charge_per_volt_exact(p, [0.0])[0], rel=1e-6)
    with pytest.raises(TypeError, match="infinite-dimensional"):
        act.to_statespace()


def test_series_plants_converge_to_exact(p):
    w = numpy.logspace(-2, 3, 40)
    exact = plant.actuator(p, 20e-6).response(w)
    errors = []
    for n in (1, 2, 4, 8):
        series = plant.actuator(p, 20e-6, admittance.series(p, n)).response(w)
        errors.append(numpy.abs(series / exact - 1))
    errors = numpy.array(errors)                              # (4, n_omega)
    worst = errors.max(axis=1)
    assert numpy.all(numpy.diff(worst) < 0), worst
    assert worst[-1] < 0.2
    # at low frequency the truncated diffusion series converges like 1/N (tail of sum 1/p_n)
    low = errors[:, w <= 1.0].max(axis=1)
    numpy.testing.assert_allclose(low[1:] / low[:-1], 0.5, atol=0.05)


def test_family_with_exact_admittance_over_tip_masses(p):
    masses = numpy.array([0.0, 10e-6, 30e-6, 40e-6])
    fam = plant.family(p, "exact", masses, units="mm")
    R = fam.response(OMEGA)
    for i, m in enumerate(masses):
        numpy.testing.assert_allclose(R[i], plant.actuator(p, m, units="mm").response(OMEGA),
                                      rtol=1e-13)
    with pytest.raises(TypeError):
        fam.member(0)


# ---------------------------------------------------------------- families

def test_box_builders(p):
    iv = tables.eq11()
    vertices = plant.family(p, iv, 10e-6)
    assert vertices.n_plants == 64 and numpy.all(vertices.tip_mass == 10e-6)
    a = plant.family(p, iv, (0.0, 30e-6), sampling="random", n_samples=50, seed=7)
    b = plant.family(p, iv, (0.0, 30e-6), sampling="random", n_samples=50, seed=7)
    c = plant.family(p, iv, (0.0, 30e-6), sampling="random", n_samples=50, seed=8)
    numpy.testing.assert_array_equal(a.num, b.num)
    numpy.testing.assert_array_equal(a.tip_mass, b.tip_mass)
    assert not numpy.array_equal(a.tip_mass, c.tip_mass)
    assert numpy.all((a.tip_mass >= 0) & (a.tip_mass <= 30e-6))
    assert numpy.all((a.num >= iv.num_lo) & (a.num <= iv.num_hi))
    assert numpy.all((a.den >= iv.den_lo) & (a.den <= iv.den_hi))


def test_chunked_evaluation_equals_per_member(p, monkeypatch):
    fam = plant.family(p, tables.eq11(), (0.0, 30e-6), sampling="random", n_samples=23,
                       seed=5)
    monkeypatch.setattr(plant_family, "_CHUNK_ENTRIES", 3 * OMEGA.size * 12)   # 3 members per chunk
    R = fam.response(OMEGA)
    for i in (0, 2, 3, 22):
        numpy.testing.assert_allclose(R[i], fam.subset([i]).response(OMEGA)[0], rtol=1e-14)


def test_shared_tip_masses_share_one_eigen_solution(p):
    fam = plant.family(p, tables.eq11(), (0.0, 30e-6))
    direct = fem.from_parameters(p, 6, tip_mass=fam.tip_mass)
    numpy.testing.assert_allclose(fam.beam.omega, direct.omega, rtol=1e-13)
    numpy.testing.assert_allclose(fam.beam.residues, direct.residues, rtol=1e-11)


# ---------------------------------------------------------------- bad input

@pytest.mark.parametrize("tip_mass, match", [
    ((30e-6, 0.0), "inverted"),
    ((0.0, numpy.nan), "finite"),
    ((-1e-6, 1e-6), ">= 0"),
    ((1.0,), "interval"),
])
def test_bad_tip_mass_intervals(p, tip_mass, match):
    with pytest.raises(ValueError, match=match):
        plant.family(p, tables.eq11(), tip_mass)


@pytest.mark.parametrize("tip_mass", [[], -1e-6, [0.0, numpy.inf]])
def test_bad_tip_mass_members(p, tip_mass):
    with pytest.raises(ValueError, match="tip_mass"):
        plant.family(p, "exact", tip_mass)


def test_inverted_interval_admittance_is_rejected():
    with pytest.raises(ValueError, match="exceeds"):
        IntervalTF.from_intervals(num=[(0.07, 0.05), (1.0, 1.1), (2.3, 3.0), (0, 0)],
                                  den=[(1, 1), (25, 26), (95, 105), (35, 45)])


@pytest.mark.parametrize("omega", [[-1.0], [numpy.nan], [0.0, numpy.inf]])
def test_bad_frequencies(p, omega):
    with pytest.raises(ValueError, match="omega"):
        plant.actuator(p).response(omega)
    with pytest.raises(ValueError, match="omega"):
        plant.family(p, tables.eq11(), 0.0).response(omega)


def test_bad_admittances_and_options(p):
    with pytest.raises(ValueError, match="vanish at s = 0"):
        plant.actuator(p, 0.0, control.tf([1.0, 1.0], [1.0, 2.0]))
    with pytest.raises(ValueError, match="proper"):
        plant.actuator(p, 0.0, control.tf([1.0, 1.0, 0.0], [1.0, 2.0]))
    with pytest.raises(ValueError, match="repeated poles"):
        plant.actuator(p, 0.0, control.tf([1.0, 0.0], [1.0, 2.0, 1.0])).to_statespace()
    with pytest.raises(ValueError, match="admittance"):
        plant.actuator(p, 0.0, "series")
    with pytest.raises(TypeError, match="admittance"):
        plant.actuator(p, 0.0, 3.0)
    with pytest.raises(ValueError, match="units"):
        plant.actuator(p, 0.0, units="cm")
    with pytest.raises(TypeError, match="Parameters"):
        plant.actuator({"EI": 1.0})
    with pytest.raises(ValueError, match="sampling"):
        plant.family(p, tables.eq11(), 0.0, sampling="grid")
    with pytest.raises(ValueError, match="n_samples"):
        plant.family(p, tables.eq11(), 0.0, sampling="random")
    num, den = tables.eq11().sample(3)
    with pytest.raises(ValueError, match="do not match"):
        plant.family(p, (num, den), [0.0, 1e-5])
    with pytest.raises(ValueError, match=r"num \(2, 4\) and den \(3, 4\)"):
        plant.family(p, (num[:2], numpy.vstack([den, den[:1]])[:3]), [0.0, 0.0])
    with pytest.raises(ValueError, match="empty"):
        plant.family(p, (numpy.zeros((0, 4)), numpy.zeros((0, 4))), 0.0)
    with pytest.raises(ValueError, match="member index"):
        plant.family(p, (num, den), 0.0).member(3)
    with pytest.raises(ValueError, match="n_elements"):
        plant.actuator(p, 0.0, n_elements=0)


def test_admittance_pole_on_the_axis_is_reported(p):
    Y = control.tf([1.0, 0.0, 0.0], [1.0, 0.0, 4.0])   # poles at +-2j
    with pytest.raises(ValueError, match="imaginary axis"):
        plant.actuator(p, 0.0, Y).response([1.0, 2.0])
    assert math.isfinite(abs(plant.actuator(p, 0.0, Y).response([1.0])[0]))


# ---------------------------------------------------------------- figures

def test_mechanics_figures_build(p):
    import io

    from trilayer.runtime.report import figures_mechanics as fm

    w = numpy.logspace(-1, 4, 80)
    fig9 = fm.mode_shapes(p)
    ax = fig9.axes[0]
    assert len(ax.lines) >= 5 and "14.2" in ax.get_legend().get_texts()[0].get_text()
    # the drawn mode 1 is the Hermite interpolation: zero at the root, 1 at the tip
    x, y = ax.lines[0].get_data()
    assert x[0] == 0 and y[0] == 0 and y[-1] == pytest.approx(1.0)
    fig10 = fm.bode_voltage_to_tip(p, w, admittances=("exact", tables.eq11().nominal()))
    assert len(fig10.axes) == 2 and len(fig10.axes[0].lines) == 2
    fig12 = fm.bode_tip_masses(p, omega=w)
    assert len(fig12.axes[0].lines) == 4
    for fig in (fig9, fig10, fig12):
        assert fig.get_layout_engine() is None
        for ax in fig.axes:  # units in parentheses, fixed legends
            assert ax.get_ylabel().endswith(")") and "(" in ax.get_ylabel()
            assert ax.get_legend() is None or ax.get_legend()._loc != 0
        assert fig.axes[-1].get_xlabel().endswith(("(mm)", "(rad/s)"))
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=50)
        assert buffer.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"


# --- python-control citizenship ---------------------------------------------------------------

def test_family_frequency_response_is_one_frd_per_member_and_draws(p):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fam = plant.family(p, tables.eq11(), tip_mass=(0.0, 30e-6), units="mm")
    frd = fam.frequency_response(OMEGA[OMEGA > 0])
    assert isinstance(frd, control.FrequencyResponseList) and len(frd) == fam.n_plants
    expected = fam.response(OMEGA[OMEGA > 0])
    for i in (0, fam.n_plants - 1):
        assert isinstance(frd[i], control.FrequencyResponseData)
        assert (frd[i].ninputs, frd[i].noutputs) == (1, 1)
        numpy.testing.assert_array_equal(frd[i].frdata[0, 0], expected[i])
        numpy.testing.assert_array_equal(frd[i].omega, OMEGA[OMEGA > 0])
    plt.close("all")
    result = control.bode_plot(frd[:8])
    assert len(result.figure.axes) == 2 and sum(len(a.get_lines()) for a in result.figure.axes) >= 16
    plt.close("all")
    with pytest.raises(ValueError, match="omega"):
        fam.frequency_response([0.0, 1.0])


def test_actuator_frequency_response_and_lti_conversions(p):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = OMEGA[OMEGA > 0]
    exact = plant.actuator(p).frequency_response(w)
    assert isinstance(exact, control.FrequencyResponseData) and (exact.ninputs, exact.noutputs) == (1, 1)
    numpy.testing.assert_array_equal(exact.frdata[0, 0], plant.actuator(p).response(w))
    plt.close("all")
    assert len(control.bode_plot(exact).figure.axes) == 2
    plt.close("all")
    act = plant.actuator(p, admittance=admittance.series(p, 2))
    sys = act.to_ss()
    assert isinstance(sys, control.StateSpace)
    numpy.testing.assert_allclose(_ss_response(sys, w), act.response(w), rtol=1e-9)
    tf = act.to_tf()
    assert isinstance(tf, control.TransferFunction) and tf.den[0][0].size == sys.nstates + 1
    numpy.testing.assert_allclose(tf(1j * w[::20]), act.response(w[::20]), rtol=1e-6)
    with pytest.raises(TypeError):
        plant.actuator(p).to_ss()
