"""Tests of trilayer.runtime.model.admittance against independent references.

References: mpmath at 50 digits (Eq. 7 as printed), the direct series sum (Eq. 9), numpy.roots
of the generated polynomials, python-control evaluation and step responses, a numerical inverse
Laplace transform (mpmath Talbot), synthetic data from known parameters, and Table 2 as printed.
"""

import control
import mpmath
import numpy
import pytest

from trilayer.generated.admittance_series import SERIES_COEFFICIENTS
from trilayer.runtime.model import admittance as A
from trilayer.runtime.model import identification as I
from trilayer.runtime.model import params
from trilayer.runtime.paper import admittance_check, tables
from trilayer.runtime.paper import errata as paper_errata
from trilayer.runtime.qft.interval import IntervalTF

P = params.paper()
PARAMETER_SETS = [P, P.with_(D=7e-11, h=60e-6, delta=5e-9, R=3.0, C=2e-3),
                  P.with_(D=1e-9, h=5e-6, delta=400e-9, R=120.0, C=1e-6)]


def eq7_mpmath(s, p, dps=50):
    """Eq. (8) exactly as printed (Eq. 7 halved), at ``dps`` digits."""
    with mpmath.workdps(dps):
        s = mpmath.mpc(s)
        D, h, d, R, C = (mpmath.mpf(repr(v)) for v in (p.D, p.h, p.delta, p.R, p.C))
        th = mpmath.tanh(h * mpmath.sqrt(s / D))
        num = s * (mpmath.sqrt(D) / d * th + mpmath.sqrt(s))
        den = mpmath.sqrt(s) / C + R * s**1.5 + R * mpmath.sqrt(D) / d * s * th
        return complex(num / den / 2)


def series_direct(s, p, n):
    """``Y_N`` from the truncated sum of Eq. (9), term by term."""
    T = 1 + 2 * p.D / (p.h * p.delta) * sum(
        1 / (s + numpy.pi**2 * (2 * k + 1) ** 2 * p.D / (2 * p.h) ** 2) for k in range(n))
    return 0.5 * s / (s * p.R + 1 / (p.C * T))


# ---------------------------------------------------------------------------- exact, Eq. (8)

@pytest.mark.parametrize("p", PARAMETER_SETS)
def test_exact_matches_mpmath_on_imaginary_axis(p):
    omega = numpy.logspace(-8, 10, 73)
    got = A.exact_response(p, omega)
    ref = numpy.array([eq7_mpmath(1j * w, p) for w in omega])
    assert numpy.max(numpy.abs(got / ref - 1)) < 1e-12


@pytest.mark.parametrize("p", PARAMETER_SETS[:2])
def test_exact_matches_mpmath_off_axis(p):
    radius = numpy.logspace(-8, 10, 19)
    angle = numpy.array([0.0, 0.3, 1.2, 2.0, 2.9])  # incl. the right and the left half plane
    s = (radius[:, None] * numpy.exp(1j * angle)).ravel()
    got = A.exact(s, p)
    ref = numpy.array([eq7_mpmath(x, p) for x in s])
    assert numpy.max(numpy.abs(got / ref - 1)) < 1e-12


def test_tanhc_matches_mpmath_from_1e_300_to_1e300():
    """tanh(z)/z (the exact admittance's kernel) for |z| over 600 decades and every argument
    with Re z >= 0, against mpmath at 50 digits; 1 at z = 0 and at subnormal z."""
    rng = numpy.random.default_rng(11)
    z = 10.0 ** rng.uniform(-300, 300, 400) * numpy.exp(1j * rng.uniform(-numpy.pi / 2, numpy.pi / 2, 400))
    z = numpy.concatenate([z, [0j, 1e-310, 5e-324j, 1e-310 + 1e-310j, 1e-150, 1e-4, 1e-4j, 0.5 + 0.5j,
                               20.0 + 20.0j, 1e308 + 1e308j]])
    got = A._tanhc(z)
    with mpmath.workdps(50):
        ref = numpy.array([complex(mpmath.tanh(mpmath.mpc(x.real, x.imag)) / mpmath.mpc(x.real, x.imag))
                           if x != 0 else 1.0 for x in z])
    finite = numpy.abs(ref) > 1e-300  # (below it the reference itself is subnormal)
    assert numpy.max(numpy.abs(got[finite] / ref[finite] - 1)) < 1e-14
    assert got[numpy.flatnonzero(z == 0)[0]] == 1
    assert numpy.all(numpy.isfinite(got))


def test_exact_limits_and_shape():
    assert A.exact(0.0, P) == 0
    assert A.exact(numpy.zeros((2, 3)), P).shape == (2, 3)
    low = A.exact_response(P, 1e-12)  # next-order terms are ~ RC T(0) omega ~ 1e-12
    assert low / (1j * 1e-12) == pytest.approx(0.5 * P.C * (1 + P.h / P.delta), rel=1e-9)
    assert A.exact_response(P, 1e14) == pytest.approx(0.5 / P.R, rel=1e-9)
    assert A.exact(-1e12 + 1e15j, P) == pytest.approx(0.5 / P.R, rel=1e-6)


@pytest.mark.parametrize("call, error", [
    (lambda: A.exact(numpy.nan, P), ValueError),
    (lambda: A.exact([1j, numpy.inf], P), ValueError),
    (lambda: A.exact("1j", P), TypeError),
    (lambda: A.exact(1j, {"R": 14}), TypeError),
    (lambda: A.exact_response(P, -1.0), ValueError),
    (lambda: A.exact_response(P, [1.0, numpy.nan]), ValueError),
    (lambda: A.exact_response(P, 1j), TypeError),
    (lambda: A.series(P, 9), ValueError),
    (lambda: A.poles_zeros(P, 0), ValueError),
    (lambda: A.step_current(P, -1.0), ValueError),
])
def test_bad_input(call, error):
    with pytest.raises(error):
        call()


# ---------------------------------------------------------------------------- series, Eq. (9)

@pytest.mark.parametrize("n", sorted(SERIES_COEFFICIENTS))
def test_generated_coefficients_equal_direct_series_sum(n):
    num, den = SERIES_COEFFICIENTS[n](P.C, P.D, P.R, P.delta, P.h)
    s = numpy.array([0.3j, 2 + 5j, -0.1 + 40j, 700j])
    got = numpy.polyval(num[::-1], s) / numpy.polyval(den[::-1], s)
    assert numpy.max(numpy.abs(got / series_direct(s, P, n) - 1)) < 1e-10


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_poles_zeros_vs_numpy_roots_and_control(n):
    tf = A.series(P, n)
    num, den = (c.ravel() for c in (tf.num[0][0], tf.den[0][0]))
    poles, zeros = A.poles_zeros(P, n)
    assert numpy.allclose(poles, sorted(numpy.roots(den).real, key=abs), rtol=1e-8)
    assert numpy.allclose(zeros, sorted(numpy.roots(num).real, key=abs), rtol=1e-8, atol=1e-12)
    assert numpy.allclose(poles, sorted(control.poles(tf).real, key=abs), rtol=1e-8)


def test_poles_and_zeros_interlace_for_many_terms():
    poles, zeros = A.poles_zeros(P, 60)
    merged = numpy.empty(poles.size + zeros.size)
    merged[0::2], merged[1::2] = zeros, poles  # 0 > p_0 > z_1 > p_1 > ...
    assert merged[0] == 0 and numpy.all(numpy.diff(merged) < 0)


@pytest.mark.parametrize("n", [2, 4, 8])
def test_series_response_vs_control_and_direct_sum(n):
    omega = numpy.logspace(-3, 4, 50)
    got = A.series_response(P, n, omega)
    assert numpy.max(numpy.abs(got / control.evalfr(A.series(P, n), 1j * omega) - 1)) < 1e-9
    wide = numpy.logspace(-8, 10, 90)
    ref = series_direct(1j * wide, P, n)
    assert numpy.max(numpy.abs(A.series_response(P, n, wide) / ref - 1)) < 1e-11
    assert A.series_response(P, n, 0.0) == 0


def test_series_converges_to_exact():
    omega = numpy.logspace(-2, 4, 61)
    exact = A.exact_response(P, omega)
    errors = [numpy.max(numpy.abs(A.series_response(P, n, omega) / exact - 1))
              for n in (2, 4, 8, 32, 128, 256)]
    assert numpy.all(numpy.diff(errors) < 0)
    assert errors[-1] * 256 < 1.0  # the error decays like 1/N (here ~ 0.8/N)


# ---------------------------------------------------------------------------- step response

def test_step_current_plain_series_matches_control_step_response():
    t = numpy.linspace(0, 5, 201)
    ref = control.step_response(A.series(P, 4), t).outputs
    got = A.step_current(P, t, n_terms=4, tail=False)
    assert numpy.max(numpy.abs(got - ref)) < 1e-9 * (0.5 / P.R)


def test_step_current_matches_inverse_laplace_of_exact():
    t = numpy.array([1e-5, 1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0])
    with mpmath.workdps(20):
        ref = numpy.array([float(mpmath.invertlaplace(
            lambda s: mpmath.mpc(A.exact(complex(s), P)) / s, float(x), method="talbot"))
            for x in t])
    i0 = 0.5 / P.R
    assert A.step_current(P, 0.0) == pytest.approx(i0, rel=1e-9)  # sum of residues
    assert numpy.max(numpy.abs(A.step_current(P, t) - ref)) < 4e-4 * i0
    assert numpy.max(numpy.abs(A.step_current(P, t, 400) - ref)) < 5e-5 * i0
    # without the static remainder the slow tail is off by ~ 2/(pi^2 N)
    plain = numpy.abs(A.step_current(P, t[-2:], 200, tail=False) - ref[-2:])
    assert plain.max() > 10 * numpy.abs(A.step_current(P, t[-2:]) - ref[-2:]).max()


# ---------------------------------------------------------------------------- identification

def synthetic_table(p, rows=(2, 3, 4)):
    return {n: A.poles_zeros(p, n) for n in rows}


def test_identify_recovers_groups_of_synthetic_table():
    truth = P.with_(D=3.1e-10, h=20e-6, delta=41e-9, R=9.0, C=1.1e-4)
    fit = I.identify(synthetic_table(truth))  # starts from Table 1
    expected = A.identifiable_groups(truth)
    for name in ("D/h^2", "D/(h*delta)", "R*C"):
        assert fit.groups[name] == pytest.approx(expected[name], rel=1e-8)
    assert set(fit.groups) == {"D/h^2", "D/(h*delta)", "R*C"}
    assert fit.max_abs_residual < 1e-10
    # 5 log-parameters, 3 identifiable directions, 2 exact null directions
    assert numpy.all(fit.singular_values[:3] > 1e-3) and numpy.all(fit.singular_values[3:] < 1e-6)
    assert fit.parameters.h == P.h and fit.parameters.R == P.R  # unobservable: held at p0


def test_pole_zero_invariance_under_scalings():
    lam, mu = 1.7, 0.3
    scaled = P.with_(D=lam**2 * P.D, h=lam * P.h, delta=lam * P.delta, R=mu * P.R, C=P.C / mu)
    for n in (2, 5):
        for a, b in zip(A.poles_zeros(P, n), A.poles_zeros(scaled, n)):
            assert numpy.allclose(a, b, rtol=1e-12, atol=0)
    omega = numpy.logspace(-3, 5, 30)
    geometric = P.with_(D=lam**2 * P.D, h=lam * P.h, delta=lam * P.delta)
    assert numpy.allclose(A.exact_response(geometric, omega), A.exact_response(P, omega),
                          rtol=1e-12, atol=0)
    assert not numpy.allclose(A.exact_response(scaled, omega), A.exact_response(P, omega))


def test_identify_frequency_response_recovers_four_groups():
    truth = P.with_(D=1.5e-10, h=30e-6, delta=20e-9, R=17.0, C=4e-5)
    omega = numpy.logspace(-2, 4, 60)
    fit = I.identify_frequency_response(omega, A.exact_response(truth, omega))
    expected = A.identifiable_groups(truth) | {"C": truth.C}
    for name, value in fit.groups.items():
        assert value == pytest.approx(expected[name], rel=1e-8), name
    assert fit.parameters.R == pytest.approx(17.0, rel=1e-8)
    assert numpy.all(fit.singular_values[:4] > 1e-5) and fit.singular_values[4] < 1e-8
    with pytest.raises(ValueError):
        I.identify_frequency_response(omega, numpy.zeros(omega.size, complex))


def test_table1_does_not_reproduce_table2():
    rows = [r for r in admittance_check.table2_comparison() if r["printed"] != "0"]
    assert len(rows) == 21
    assert not any(r["within_printed_digits"] for r in rows)
    assert min(abs(r["relative_error"]) for r in rows) > 0.05


def test_identified_parameters_reproduce_table2_rows_3_and_4_to_printed_digits():
    rows = (3, 4)
    fit = I.identify(tables.table2_printed(rows), sigma=tables.table2_resolution(rows))
    assert fit.max_abs_residual <= 1.0  # every entry within half a unit of its last digit
    comparison = admittance_check.table2_comparison(identified=fit.parameters)
    for r in comparison:
        if r["n_terms"] in rows:
            assert r["identified_within_printed_digits"], r
    # the identified groups: D/h^2 = 2/9 1/s (h = 30 um with D = 2e-10), h/delta = 1200, RC = 8e-4 s
    assert fit.groups["D/h^2"] == pytest.approx(2 / 9, rel=2e-4)
    assert fit.groups["D/(h*delta)"] / fit.groups["D/h^2"] == pytest.approx(1200, rel=5e-4)
    assert fit.groups["R*C"] == pytest.approx(8e-4, rel=1e-3)


def test_two_term_row_of_table2_is_inconsistent():
    fit_all = I.identify(tables.table2_printed())  # relative (log) residuals, all 21 entries
    assert fit_all.max_abs_residual < 3e-3  # close, but ...
    fit2 = I.identify(tables.table2_printed((2,)), sigma=tables.table2_resolution((2,)))
    assert fit2.max_abs_residual > 10  # ... no parameters give the 2-term row to its digits
    rows = [r for r in admittance_check.table2_comparison(identified=fit_all.parameters) if r["n_terms"] == 2]
    assert not all(r["identified_within_printed_digits"] for r in rows)


def test_identify_rejects_bad_tables():
    with pytest.raises(ValueError):
        I.identify({})
    with pytest.raises(ValueError):
        I.identify({2: ([-1.0, -2.0], [0.0, -1.5, -3.0])})  # 2 poles for 2 terms
    with pytest.raises(ValueError):
        I.identify({2: ([-1.0, 2.0, -3.0], [0.0, -1.5, -3.0])})  # positive pole
    with pytest.raises(ValueError, match="sigma"):
        I.identify(tables.table2_printed((3,)), sigma=tables.table2_resolution((4,)))


# ---------------------------------------------------------------------------- Eq. (11), Golubev

def test_eq11_as_printed():
    iv = tables.eq11()
    assert isinstance(iv, IntervalTF)
    assert numpy.array_equal(iv.num_lo, [0.05068, 1.1, 2.3, 0.0])
    assert numpy.array_equal(iv.num_hi, [0.06675, 1.211, 3.004, 0.0])
    assert numpy.array_equal(iv.den_lo, [1.0, 25.63, 95.0, 35.0])
    assert numpy.array_equal(iv.den_hi, [1.0, 26.0, 105.0, 45.0])


def test_third_order_fits_recover_a_third_order_system():
    q, c = numpy.array([0.4, 5.0, 300.0]), numpy.array([0.01, 0.02, 0.005])
    tf = sum((control.tf([ck, 0], [1, qk]) for qk, ck in zip(q, c)), control.tf([0], [1]))
    expected = numpy.concatenate([tf.num[0][0][:3], tf.den[0][0][1:]])
    omega = numpy.logspace(-2, 4, 120)
    coef, err = I.fit_third_order_response(omega, control.evalfr(tf, 1j * omega), [1, 10, 100])
    assert numpy.allclose(coef, expected, rtol=1e-7) and err < 1e-8
    uniform = numpy.linspace(0, 30, 30001)  # control needs a uniform grid; fit on a log subset
    pick = numpy.unique(numpy.geomspace(1, uniform.size - 1, 150).astype(int))
    t, step = uniform[pick], control.step_response(tf, uniform).outputs[pick]
    coef, err = I.fit_third_order_step(t, step, [1, 10, 100])
    assert numpy.allclose(coef, expected, rtol=1e-6) and err < 1e-8


def _central_jacobian(f, x, step=1e-6):
    """Central differences of ``f`` at ``x``, one column per parameter (the reference)."""
    return numpy.stack([(f(x + step * e) - f(x - step * e)) / (2 * step)
                        for e in numpy.eye(x.size)], axis=1)


@pytest.mark.parametrize("signal", ["sine sweep", "step"])
def test_variable_projection_jacobian_matches_finite_differences(signal):
    # the Table 1 data of each Golubev signal, at poles away from the fit (nonzero residual,
    # where the Golub-Pereyra term that Kaufman's approximation drops matters)
    if signal == "sine sweep":
        y = A.exact_response(P, I.GOLUBEV_OMEGA)
        target, weight = numpy.r_[y.real, y.imag], numpy.tile(1 / numpy.abs(y), 2)
        basis = lambda q: I._sweep_basis(I.GOLUBEV_OMEGA, q)  # noqa: E731
    else:
        target = A.step_current(P, I.GOLUBEV_TIME)
        weight = numpy.full(target.size, 1 / target.max())
        basis = lambda q: I._step_basis(I.GOLUBEV_TIME, q)  # noqa: E731

    def projection(x):
        B, dB = basis(numpy.exp(x))
        return I._projection(B * weight[:, None], dB * weight[:, None], target * weight)

    x = numpy.log([0.3, 20.0, 500.0])
    r, c, J = projection(x)
    reference = _central_jacobian(lambda x: projection(x)[0], x)
    scale = numpy.max(numpy.abs(reference), axis=0)
    assert numpy.max(numpy.abs(J - reference) / scale) < 1e-6
    # the residual is the least-squares one (orthogonal to the basis) and c its solution
    M = basis(numpy.exp(x))[0] * weight[:, None]
    assert numpy.allclose(c, numpy.linalg.lstsq(M, target * weight, rcond=None)[0], rtol=1e-10)
    assert numpy.max(numpy.abs(M.T @ r)) < 1e-12 * numpy.linalg.norm(M) * numpy.linalg.norm(r)
    # Kaufman's approximation alone is measurably wrong here: the comparison can fail
    Q = numpy.linalg.qr(M)[0]
    dM = basis(numpy.exp(x))[1] * weight[:, None]
    kaufman = (dM - Q @ (Q.T @ dM)) * c
    assert numpy.max(numpy.abs(kaufman - reference) / scale) > 1e-3
    # the bases' own derivatives with respect to log q
    for k in range(3):
        column = lambda xk: basis(numpy.exp(numpy.r_[x[:k], xk, x[k + 1:]]))[0][:, k]  # noqa: E731
        assert numpy.allclose(basis(numpy.exp(x))[1][:, k],
                              _central_jacobian(column, x[k:k + 1])[:, 0], rtol=1e-6, atol=1e-9)


@pytest.fixture(scope="module")
def golubev_result():
    return I.golubev(P)


def test_golubev_does_not_depend_on_the_blas_thread_count():
    # set both counts here: the suite's xdist workers run on one BLAS thread, so comparing with
    # the module's result alone would compare one thread with one thread
    threadpoolctl = pytest.importorskip("threadpoolctl")
    with threadpoolctl.threadpool_limits(2, user_api="blas"):
        if not any(pool["num_threads"] >= 2 for pool in threadpoolctl.threadpool_info()
                   if pool["user_api"] == "blas"):
            pytest.skip("this BLAS cannot run two threads here")
        several = I.golubev(P)
    with threadpoolctl.threadpool_limits(1, user_api="blas"):
        single = I.golubev(P)
    assert numpy.array_equal(single.coefficients, several.coefficients)
    assert numpy.array_equal(single.errors, several.errors)


def test_golubev_intervals_hull_every_fit(golubev_result):
    r = golubev_result
    assert len(r.signals) == 2 * 17 and set(r.signals) == {"sine sweep", "step"}
    iv = r.interval
    lo = numpy.concatenate([iv.num_lo[:3], iv.den_lo[1:]])
    hi = numpy.concatenate([iv.num_hi[:3], iv.den_hi[1:]])
    assert numpy.all(r.coefficients >= lo) and numpy.all(r.coefficients <= hi)
    assert numpy.all(lo < hi) and iv.num_lo[3] == iv.num_hi[3] == 0 and iv.den_lo[0] == 1
    assert numpy.all(r.errors < 0.06)  # a third-order model captures Eq. (8) to a few %


def test_golubev_fits_track_the_exact_model(golubev_result):
    r = golubev_result
    omega = I.GOLUBEV_OMEGA
    for coef, member, signal in zip(r.coefficients, r.members, r.signals):
        if signal != "sine sweep":
            continue
        y3 = numpy.polyval(numpy.r_[coef[:3], 0], 1j * omega) / numpy.polyval(
            numpy.r_[1, coef[3:]], 1j * omega)
        assert numpy.max(numpy.abs(y3 / A.exact_response(member, omega) - 1)) < 0.06
        # Y(infinity) = a1 ~ 1/(2R): the third-order model keeps the series resistance
        assert coef[0] == pytest.approx(0.5 / member.R, rel=0.1)


def test_golubev_single_signal_and_bad_input():
    r = I.golubev(P, box={"R": 0.05}, signals=("step",))
    assert r.signals == ("step",) * 3 and len(r.members) == 3
    with pytest.raises(ValueError, match="signals"):
        I.golubev(P, signals=("ramp",))
    with pytest.raises(ValueError, match="box"):
        I.golubev(P, box={"E_ppy": 0.1})


def test_eq11_comparison_rows(golubev_result):
    rows = admittance_check.eq11_comparison(golubev_result)
    assert [r["coefficient"] for r in rows] == ["a1", "a2", "a3", "b1", "b2", "b3"]
    assert rows[0]["printed_lo"] == 0.05068 and rows[5]["printed_hi"] == 45.0
    # Eq. (11) is not a reduction of Eq. (8) with Table 1: a1 = 1/(2R) needs R ~ 7.5..9.9 ohm
    assert rows[0]["computed_hi"] < rows[0]["printed_lo"]


def test_numeric_errata(golubev_result):
    errata = paper_errata.admittance_findings(P, golubev_result)
    assert [e["where"] for e in errata] == ["Table 2", "Table 2, two-term row", "Eq. (11)"]
    for e in errata:
        assert set(e) == {"key", "where", "what", "printed", "derived", "consequence"}
        assert all(isinstance(v, str) and v for v in e.values())
    assert "h = 30 um" in errata[0]["consequence"]


# ---------------------------------------------------------------------------- figures

def test_fig4_and_fig5(golubev_result, tmp_path):
    from matplotlib.collections import PolyCollection

    from trilayer.runtime.report import figures_admittance as F

    fig = F.fig4(P)
    mag, phase = fig.axes
    assert len(mag.lines) == len(phase.lines) == 4
    exact_db = mag.lines[0].get_ydata()
    assert exact_db[-1] == pytest.approx(20 * numpy.log10(0.5 / P.R), abs=0.2)  # RC omega ~ 7
    path = F.save_png(fig, tmp_path / "out" / "fig4.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    omega = numpy.logspace(-2, 4, 60)
    fig = F.fig5(P, golubev_result, omega)
    mag, phase = fig.axes
    # the computed interval model as two edge lines (a fill hid the curves), two bands
    assert len(mag.lines) == len(phase.lines) == 5
    assert sum(isinstance(c, PolyCollection) for c in mag.collections) == 2
    env = F.interval_envelope(golubev_result.interval, omega)
    # the exact envelope contains a dense sampling of the value set's boundary (every sample is a
    # member) and is approached by it (the extremes sit on edges, between samples)
    points, _ = golubev_result.interval.value_set(omega, 256)
    mag_s, ph_s = numpy.abs(points), numpy.degrees(numpy.angle(points))
    assert numpy.all(env["mag_hi"] >= mag_s.max(axis=0) * (1 - 1e-12))
    assert numpy.all(env["mag_lo"] <= mag_s.min(axis=0) * (1 + 1e-12))
    numpy.testing.assert_allclose(env["mag_hi"], mag_s.max(axis=0), rtol=1e-4)
    numpy.testing.assert_allclose(env["mag_lo"], mag_s.min(axis=0), rtol=1e-4)
    assert numpy.all(env["phase_hi"] >= ph_s.max(axis=0) - 1e-9)
    assert numpy.all(env["phase_lo"] <= ph_s.min(axis=0) + 1e-9)
    numpy.testing.assert_allclose(env["phase_hi"], ph_s.max(axis=0), atol=0.01)
    numpy.testing.assert_allclose(env["phase_lo"], ph_s.min(axis=0), atol=0.01)
    assert numpy.all(env["mag_lo"] <= env["mag_hi"]) and numpy.all(env["mag_lo"] > 0)
    # every fitted member lies inside the envelope of the hull
    for coef in golubev_result.coefficients[:4]:
        y = IntervalTF.response(omega, numpy.r_[coef[:3], 0], numpy.r_[1, coef[3:]])[0]
        assert numpy.all(numpy.abs(y) <= env["mag_hi"] * (1 + 1e-9))
        assert numpy.all(numpy.abs(y) >= env["mag_lo"] * (1 - 1e-9))
    F.save_png(fig, tmp_path / "fig5.png")
    # both figures: units in parentheses on every axis label, fixed legends, no layout engine
    for f in (F.fig4(P, omega=omega), fig):
        assert f.get_layout_engine() is None
        for ax in f.axes:
            assert ax.get_ylabel().endswith(")") and "(" in ax.get_ylabel()
            assert ax.get_legend() is None or ax.get_legend()._loc != 0
        assert f.axes[-1].get_xlabel() == "frequency ω (rad/s)"
        assert "(dB re 1 A/V)" in f.axes[0].get_ylabel() and f.axes[1].get_ylabel().endswith("(deg)")
