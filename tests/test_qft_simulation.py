"""Batched closed-loop simulation (``trilayer.runtime.qft.families`` and ``.simulation``) against independent references.

References: ``control.forced_response`` of loops built member by member with python-control
(superposition over the four exogenous inputs), ``control.c2d`` for the zero-order hold, and an
exact step response computed with mpmath (partial fractions of the closed-loop transfer function at
60 digits) for the stiff controller of the paper's Eq. (40).
"""

from __future__ import annotations

import control
import mpmath as mp
import numpy as np
import pytest
import scipy.linalg

from trilayer.runtime import qft as sim
from _mpmath_poly import poly_add, poly_mul

# QFT toolbox Example 1: P = k / ((s + a)(s + b)), k in [1, 10], a in [1, 5], b in [20, 30]
EXAMPLE1 = [(1.0, 1.0, 20.0), (10.0, 5.0, 30.0), (1.0, 5.0, 20.0), (10.0, 1.0, 30.0), (4.3, 2.7, 24.1),
            (7.5, 3.9, 21.5)]
CONTROLLER = control.tf(control.zpk([-3.0], [-60.0, 0.0], 800.0))  # PI-lead, integral action
PREFILTER = control.tf([25.0], [1.0, 10.0, 25.0])

EQ40_NUM = ["3.24e10", "1.49e11", "1.95e13", "2.5e13"]
EQ40_DEN = ["1", "2.1e7", "1.32e12", "7.36e13"]
EQ41_NUM = ["120.62"]
EQ41_DEN = ["1", "24.53", "110.12"]


def example1_plants() -> list[control.StateSpace]:
    return [control.ss(control.zpk([], [-a, -b], k)) for k, a, b in EXAMPLE1]


def channel_responses(plant: control.StateSpace, t: np.ndarray, signals: dict[str, np.ndarray],
                      controller=CONTROLLER, prefilter=PREFILTER) -> dict[str, np.ndarray]:
    """y, u, e of one member by superposition of python-control closed loops (forced_response)."""
    g, p, f = control.ss(controller), control.ss(plant), control.ss(prefilter)
    one = control.ss([], [], [], 1.0)
    sens = control.feedback(one, g * p)  # 1 / (1 + G P)
    gains = {  # (to y, to u) per input
        "reference": (f * g * p * sens, f * g * sens),
        "input_disturbance": (p * sens, -g * p * sens),
        "output_disturbance": (sens, -g * sens),
        "sensor_noise": (-g * p * sens, -g * sens),
    }
    y = np.zeros_like(t)
    u = np.zeros_like(t)
    for name, w in signals.items():
        ty, tu = gains[name]
        y += control.forced_response(ty, t, w).outputs
        u += control.forced_response(tu, t, w).outputs
    r = signals.get("reference", np.zeros_like(t))
    return {"output": y, "control": u, "error": r - y}


def test_batched_simulation_matches_forced_response_for_every_input():
    plants = example1_plants()
    t = np.linspace(0.0, 4.0, 801)
    signals = {
        "reference": np.sin(0.5 * np.pi * t) + np.sin(2.0 * np.pi * t),
        "input_disturbance": np.where(t >= 1.0, 0.7, 0.0),
        "output_disturbance": -0.3 * np.ones_like(t),
        "sensor_noise": 0.05 * np.sign(np.sin(7.0 * t)),
    }
    cl = sim.closed_loop_family(plants, CONTROLLER, PREFILTER)
    res = sim.simulate_family(cl, t, **signals)
    assert res.output.shape == res.control.shape == res.error.shape == (len(plants), t.size)
    for i, plant in enumerate(plants):
        ref = channel_responses(plant, t, signals)
        for key in ("output", "control", "error"):
            got = getattr(res, key)[i]
            amplitude = np.max(np.abs(ref[key]))
            assert np.max(np.abs(got - ref[key])) <= 1e-6 * amplitude, (i, key)


def test_step_amplitudes_and_callables_are_the_same_signal():
    cl = sim.closed_loop_family(example1_plants(), CONTROLLER, PREFILTER)
    t = np.linspace(0.0, 2.0, 201)
    a = sim.simulate_family(cl, t, reference=2.0, output_disturbance=lambda tt: np.cos(tt))
    b = sim.simulate_family(cl, t, reference=np.full_like(t, 2.0), output_disturbance=np.cos(t))
    np.testing.assert_array_equal(a.output, b.output)
    np.testing.assert_array_equal(a.control, b.control)


def test_zero_order_hold_matches_c2d():
    plants = example1_plants()[:3]
    t = np.linspace(0.0, 3.0, 301)
    r = np.sign(np.sin(2.0 * np.pi * 0.5 * t))  # square wave, held constant over each step
    cl = sim.closed_loop_family(plants, CONTROLLER, PREFILTER)
    res = sim.simulate_family(cl, t, reference=r, hold="zoh")
    for i in range(len(plants)):
        member = cl.member(i)[0, 0]  # reference -> output of the assembled loop
        discrete = control.c2d(member, t[1] - t[0], method="zoh")
        ref = control.forced_response(discrete, t, r).outputs
        assert np.max(np.abs(res.output[i] - ref)) <= 1e-9


def test_extra_plant_output_is_simulated():
    # two-output plant: row 0 is fed back, row 1 (here the plant's first state) only reported
    plants = [control.ss(p.A, p.B, np.vstack([p.C, [[1.0, 0.0]]]), [[0.0], [0.0]]) for p in example1_plants()]
    t = np.linspace(0.0, 2.0, 401)
    cl = sim.closed_loop_family(plants, CONTROLLER, PREFILTER)
    assert cl.output_names == ("output", "control", "error", "extra_1")
    res = sim.simulate_family(cl, t, reference=1.0)
    assert res.extra.shape == (1, len(plants), t.size)
    g, f = control.ss(CONTROLLER), control.ss(PREFILTER)
    for i, p in enumerate(plants):
        # extra = P1 u with u = F G / (1 + G P0) r, built member by member with python-control
        p0, p1 = control.ss(p.A, p.B, p.C[:1], 0.0), control.ss(p.A, p.B, p.C[1:], 0.0)
        to_extra = p1 * f * g * control.feedback(control.ss([], [], [], 1.0), g * p0)
        ref = control.forced_response(to_extra, t, np.ones_like(t)).outputs
        assert np.max(np.abs(res.extra[0, i] - ref)) <= 1e-6 * np.max(np.abs(ref))


def test_dcgain_and_poles_match_python_control():
    plants = example1_plants()
    cl = sim.closed_loop_family(plants, CONTROLLER, PREFILTER)
    dc = cl.dcgain()
    poles = cl.poles()
    for i, p in enumerate(plants):
        t_ry = control.feedback(CONTROLLER * control.tf(p), 1) * PREFILTER
        assert dc[0, 0, i] == pytest.approx(1.0, rel=1e-12)  # integral action: no steady-state error
        expected = np.sort_complex(control.ss(t_ry).poles())
        got = np.sort_complex(poles[:, i])
        np.testing.assert_allclose(got, expected, rtol=1e-8, atol=1e-6)  # F has a double pole at -5
        # input-disturbance static gain is zero with integral action; output disturbance too
        assert abs(dc[0, 1, i]) < 1e-12 and abs(dc[0, 2, i]) < 1e-12


def test_family_from_arrays_equals_family_from_list():
    plants = example1_plants()
    arrays = tuple(np.stack([np.asarray(getattr(p, name)) for p in plants], axis=-1) for name in "ABCD")
    fam = sim.as_state_space_family(arrays)
    assert fam.n_members == len(plants) and fam.n_states == 2
    t = np.linspace(0.0, 1.0, 101)
    a = sim.simulate_family(sim.closed_loop_family(arrays, CONTROLLER), t, reference=1.0)
    b = sim.simulate_family(sim.closed_loop_family(plants, CONTROLLER), t, reference=1.0)
    np.testing.assert_array_equal(a.output, b.output)


# --- realisation of ill-conditioned controllers ------------------------------------------------
def _mp_tf(num: list[str], den: list[str], s: complex) -> complex:
    return complex(mp.polyval([mp.mpf(c) for c in num], s) / mp.polyval([mp.mpf(c) for c in den], s))


def _realisation_response(mats: tuple[np.ndarray, ...], omega: np.ndarray) -> np.ndarray:
    a, b, c, d = mats
    eye = np.eye(a.shape[0])
    return np.array([(c @ np.linalg.solve(1j * w * eye - a, b) + d)[0, 0] for w in omega])


def test_eq40_realisation_matches_exact_frequency_response():
    mp.mp.dps = 40
    g = control.tf([float(c) for c in EQ40_NUM], [float(c) for c in EQ40_DEN])
    mats = sim.well_scaled_realisation(g)
    assert np.max(np.abs(mats[0])) < 1e8  # never the raw 1e13 coefficients
    omega = np.logspace(-2, 9, 45)
    exact = np.array([_mp_tf(EQ40_NUM, EQ40_DEN, 1j * w) for w in omega])
    got = _realisation_response(mats, omega)
    # |G(inf)| / |G(0)| ~ 1e11: a biproper realisation loses up to that many digits at DC
    assert np.max(np.abs(got - exact) / np.abs(exact)) < 1e-4


@pytest.mark.parametrize("zeros, poles, gain", [
    ([], [-1.0, -1.0, -1.0], 2.0),  # repeated real poles
    ([-2.0 + 5j, -2.0 - 5j], [-1.0, -1.0], 3.0),  # complex zeros on repeated real poles
    ([-0.5, -20.0], [0.0, -3.0 + 4j, -3.0 - 4j], 7.0),  # integrator
    ([1.0], [-1e4, -1.0], -5.0),  # non-minimum phase zero, spread poles
    ([-1.0, -2.0, -3.0], [-10.0, -20.0 + 1j, -20.0 - 1j], 1.0),  # biproper
])
def test_realisation_of_zpk_systems(zeros, poles, gain):
    sys = control.tf(control.zpk(zeros, poles, gain))
    mats = sim.well_scaled_realisation(sys)
    omega = np.logspace(-2, 5, 30)
    s = 1j * omega
    expected = gain * np.prod([s - z for z in zeros], axis=0) / np.prod([s - p for p in poles], axis=0)
    np.testing.assert_allclose(_realisation_response(mats, omega), expected, rtol=1e-9)


def _exact_step(num: list, den: list, t: np.ndarray) -> np.ndarray:
    """Exact unit-step response of num/den (mpmath polynomials, distinct poles) at the times t."""
    roots = mp.polyroots(den, maxsteps=500, extraprec=400)
    dden = [c * (len(den) - 1 - i) for i, c in enumerate(den[:-1])]
    out = np.empty(t.size)
    for j, tt in enumerate(t):
        y = mp.polyval(num, 0) / mp.polyval(den, 0)
        for p in roots:
            y += mp.polyval(num, p) / (mp.polyval(dden, p) * p) * mp.exp(p * mp.mpf(float(tt)))
        out[j] = float(mp.re(y))
    return out


@pytest.mark.parametrize("zeros, poles, gain, chained", [
    ([-0.5, -20.0], [0.0, -3.0 + 4j, -3.0 - 4j], 7.0, 0),  # integrator and a complex pair
    ([1.0], [-1e4, -1.0], -5.0, 0),  # non-minimum phase zero, spread poles
    ([-6.0, -142.0, -7926.0], [0.0, -70.5, -1868.0, -4.0526e5, -4.0658e5, -1.4585e6], 4.7e14, 1),
    ([-3.0], [-1.0, -1.3, -1.6, -2.0, -50.0], 3.0, 3),  # a chain of four poles
])
def test_parallel_realisation_of_strictly_proper_systems(zeros, poles, gain, chained):
    """Partial fractions (real poles, 2 x 2 blocks for pairs) and chains for clusters of real
    poles (``chained`` couplings below the diagonal): the transfer function, to 1e-9 of its
    peak (a roll-off steeper than 1/s is a cancellation among the branches, so far above the
    poles the error is small against the peak, not against the tiny ``|G|`` there)."""
    sys = control.tf(control.zpk(zeros, poles, gain))
    mats = sim.parallel_realisation(sys)
    a = mats[0]
    assert np.count_nonzero(np.tril(a, -1)) - sum(np.iscomplex(poles)) // 2 == chained
    assert mats[3][0, 0] == 0.0
    omega = np.logspace(-2, 7, 40)
    s_ = 1j * omega
    expected = gain * np.prod([s_ - z for z in zeros], axis=0) / np.prod([s_ - p for p in poles], axis=0)
    got = np.array([(mats[2] @ np.linalg.solve(x * np.eye(a.shape[0]) - a, mats[1]))[0, 0] for x in s_])
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("sys", [
    control.tf(control.zpk([], [-1.0, -1.0, -1.0], 2.0)),           # repeated poles
    control.tf(control.zpk([-1.0], [0.0, 0.0, -5.0], 2.0)),          # double integrator
    control.tf(control.zpk([-1.0, -2.0], [-10.0, -20.0], 1.0)),      # biproper
    control.tf(control.zpk([], [-10.0, -11.0 + 1j, -11.0 - 1j], 1.0)),  # pair near a real pole
    control.ss([[-1.0, 1.0], [0.0, -2.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]),
    # 30 poles over four decades: the branches would cancel by 3e17 at the output
    control.tf(control.zpk(-np.geomspace(1.3, 8e3, 20), -np.geomspace(1.0, 1e4, 30), 1e7)),
])
def test_parallel_realisation_falls_back_to_the_cascade(sys):
    got, expected = sim.parallel_realisation(sys), sim.well_scaled_realisation(sys)
    for x, y in zip(got, expected):
        np.testing.assert_array_equal(x, y)


def test_parallel_realisation_rejects_bad_input():
    with pytest.raises(ValueError, match="controller"):
        sim.parallel_realisation(control.tf([1.0, 0.0, 0.0], [1.0, 1.0]), "controller")
    with pytest.raises((TypeError, ValueError), match="controller"):
        sim.parallel_realisation("G", "controller")


@pytest.mark.parametrize("omega_n, zeta, gain", [(20.0, 0.03, 1.0), (25.0, 0.05, 0.5)])
def test_eq40_eq41_closed_loop_step_matches_exact(omega_n, zeta, gain):
    """Stiff loop: the paper's G (poles to -2.1e7) and F on a lightly damped second-order plant."""
    mp.mp.dps = 60
    f = lambda cs: [mp.mpf(c) for c in cs]
    gn, gd, fn, fd = f(EQ40_NUM), f(EQ40_DEN), f(EQ41_NUM), f(EQ41_DEN)
    pn = [mp.mpf(gain) * mp.mpf(omega_n) ** 2]
    pd = [mp.mpf(1), 2 * mp.mpf(zeta) * mp.mpf(omega_n), mp.mpf(omega_n) ** 2]
    num = poly_mul(poly_mul(fn, gn), pn)
    den = poly_mul(fd, poly_add(poly_mul(gd, pd), poly_mul(gn, pn)))
    t = np.linspace(0.0, 1.0, 201)
    exact = _exact_step(num, den, t)

    g = control.tf([float(c) for c in EQ40_NUM], [float(c) for c in EQ40_DEN])
    fil = control.tf([float(c) for c in EQ41_NUM], [float(c) for c in EQ41_DEN])
    plant = control.ss(control.tf([gain * omega_n ** 2], [1.0, 2 * zeta * omega_n, omega_n ** 2]))
    cl = sim.closed_loop_family([plant], g, fil)
    assert np.min(cl.poles().real) < -2e7  # the fast controller pole survives in the loop
    res = sim.simulate_family(cl, t, reference=1.0)
    amplitude = np.max(np.abs(exact))
    # The loop is stiff. Any state-space route in double precision loses about
    # eps * |G(inf)| / |G(0)| ~ 2e-5 (relative) of the low-frequency loop gain: the controller
    # output is D_G e + C_G x_G with D_G = 3.24e10 while G(0) = 0.34. Measured: ~1.5e-5 of the
    # amplitude; python-control's forced_response of the same matrices is at the same level.
    assert np.max(np.abs(res.output[0] - exact)) <= 4e-5 * amplitude
    ref = control.forced_response(cl.member(0)[0, 0], t, np.ones_like(t)).outputs
    assert np.max(np.abs(ref - exact)) <= 4e-5 * amplitude
    # the control voltage u = F G / (1 + G P) r: formed as C_u x it cancelled terms of ~1e10 to
    # values near 0.5 (rounded to a 2^-18 grid: errors 2.8e-5 of the amplitude that jump from
    # sample to sample by 6e-5); formed from the step vector it is at the floor of y (measured
    # 7.4e-6 and 1.4e-5 on one machine, 2.1e-5 on another: the same eps |G(inf)| / |G(0)|
    # floor, and the same 4e-5 bound, as y; a smooth drift whose second differences are below 3e-8)
    error = res.control[0] - _exact_step(poly_mul(poly_mul(fn, gn), pd), den, t)
    u_amplitude = np.max(np.abs(res.control[0]))
    assert np.max(np.abs(error)) <= 4e-5 * u_amplitude
    assert np.max(np.abs(np.diff(error, 2))) <= 1e-6 * u_amplitude


def test_expm_batched_matches_scipy():
    rng = np.random.default_rng(7)
    a = rng.standard_normal((40, 6, 6)) * rng.uniform(0.01, 30.0, (40, 1, 1))
    a[0] = 0.0  # exp(0) = I
    expected = np.stack([scipy.linalg.expm(x) for x in a])
    got = sim.expm_batched(a)
    scale = np.abs(expected).max(axis=(1, 2), keepdims=True)
    assert np.max(np.abs(got - expected) / scale) < 1e-11
    np.testing.assert_allclose(got[0], np.eye(6), rtol=0, atol=1e-15)


# --- bad input -----------------------------------------------------------------------------
def test_bad_input_names_the_argument():
    plants = example1_plants()
    cl = sim.closed_loop_family(plants, CONTROLLER)
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match="t:"):
        sim.simulate_family(cl, np.array([0.0, 0.1, 0.3]))
    with pytest.raises(ValueError, match="reference"):
        sim.simulate_family(cl, t, reference=np.ones(5))
    with pytest.raises(ValueError, match="input_disturbance"):
        sim.simulate_family(cl, t, input_disturbance=np.full(t.size, np.nan))
    with pytest.raises(ValueError, match="hold"):
        sim.simulate_family(cl, t, reference=1.0, hold="cubic")
    with pytest.raises(TypeError, match="controller"):
        sim.closed_loop_family(plants, "not a system")
    with pytest.raises(ValueError, match="prefilter"):
        sim.closed_loop_family(plants, CONTROLLER, control.tf([1.0, 0.0, 0.0], [1.0, 1.0]))
    with pytest.raises(ValueError, match="different numbers of members"):
        sim.as_state_space_family((np.zeros((2, 2, 3)), np.zeros((2, 1, 4)), np.zeros((1, 2, 3)), np.zeros((1, 1, 3))))
    with pytest.raises(ValueError, match="plant"):
        sim.as_state_space_family([control.ss(control.tf([1.0], [1.0, 1.0])), plants[0]])
    with pytest.raises(ValueError, match="controller"):
        sim.closed_loop_family(plants, control.tf([1.0], [1.0, 1.0], dt=0.1))


def test_stiff_controller_matches_forced_response():
    # controller poles at -2e4 and -3e5 next to plant poles near -1 (stiffness ~1e5), moderate
    # high-frequency gain: python-control's interconnection is accurate here
    g = control.tf(control.zpk([-2.0, -30.0], [-2e4, -3e5, 0.0], 6e10))
    plants = example1_plants()
    t = np.linspace(0.0, 3.0, 601)
    r = np.sin(2.0 * np.pi * t) + 0.5
    cl = sim.closed_loop_family(plants, g, PREFILTER)
    assert np.min(cl.poles().real) < -1e5 and np.max(cl.poles().real) < -1.0  # stiff and stable
    res = sim.simulate_family(cl, t, reference=r, input_disturbance=np.where(t > 1.5, 1.0, 0.0))
    for i, p in enumerate(plants):
        ref = channel_responses(p, t, {"reference": r, "input_disturbance": np.where(t > 1.5, 1.0, 0.0)},
                                controller=g)
        for key in ("output", "control"):
            amplitude = np.max(np.abs(ref[key]))
            assert np.max(np.abs(getattr(res, key)[i] - ref[key])) <= 1e-6 * amplitude, (i, key)


def _eq40_loops_times(dt: float) -> np.ndarray:
    """A*dt of the Eq. (40) controller (poles to 2.1e7 rad/s) around 30 lightly damped plants."""
    g = control.tf([float(x) for x in EQ40_NUM], [float(x) for x in EQ40_DEN])
    wn = np.linspace(5.0, 150.0, 30) * 2 * np.pi
    plants = [control.tf([1e-3 * w * w], [1.0, 0.02 * w, w * w]) for w in wn]
    return np.moveaxis(sim.closed_loop_family(plants, g).a, -1, 0) * dt


def test_expm_batched_on_a_stiff_non_normal_stack_matches_scipy_and_mpmath():
    """||A dt||_1 ~ 5e5 with a lightly damped pair at |lambda dt| ~ 1e-3: the scaling must not
    under-scale (the reported symptom was a transition matrix of spectral radius > 1 where the
    exact one is < 1).  Member by member against scipy.linalg.expm, and one member against a
    40-digit exponential (mpmath)."""
    a = _eq40_loops_times(5e-4)
    got = sim.expm_batched(a)
    expected = scipy.linalg.expm(a)
    rel = np.linalg.norm(got - expected, axis=(1, 2)) / np.linalg.norm(expected, axis=(1, 2))
    assert rel.max() < 1e-9  # scipy itself is off by up to 6e-11 here (see the mpmath check)
    np.testing.assert_allclose(np.abs(np.linalg.eigvals(got)).max(axis=1),
                               np.abs(np.linalg.eigvals(expected)).max(axis=1), rtol=1e-10)
    i = int(np.argmax(rel))
    mp.mp.dps = 40
    try:
        exact = np.array(mp.expm(mp.matrix(a[i].tolist()), method="taylor").tolist(), dtype=float)
    finally:
        mp.mp.dps = 15
    # as accurate as scipy's own expm of the same member (both ~1e-11 here: the bound is the
    # problem's conditioning, not a fixed number that one CPU's rounding happens to meet)
    err = np.linalg.norm(got[i] - exact) / np.linalg.norm(exact)
    err_scipy = np.linalg.norm(expected[i] - exact) / np.linalg.norm(exact)
    assert err < 1e-10 and err <= 2.0 * err_scipy + 1e-12


def test_extra_squarings_follow_the_pade_error_bound():
    """Al-Mohy & Higham (2009) Eq. (5.1): no extra squaring for a matrix well inside theta_13,
    and for a scaled strongly non-normal matrix exactly the halvings that bring
    |c_27| || |A|^27 ||_1 / ||A||_1 below the unit roundoff."""
    small = np.array([[[-1.0, 2.0], [0.0, -3.0]]])
    assert sim.discretisation._extra_squarings(small)[0] == 0
    big = np.array([[[-5.0, 1e6], [0.0, -5.0]]])
    ell = int(sim.discretisation._extra_squarings(big)[0])
    absa = np.abs(big[0])
    def bound(k: int) -> float:
        x = absa / 2.0 ** k
        return sim.discretisation._PADE13_ERROR * np.abs(np.linalg.matrix_power(x, 27)).sum(axis=0).max() / x.sum(axis=0).max()
    assert ell > 0
    assert bound(ell) <= sim.discretisation._UNIT_ROUNDOFF * (1 + 1e-12) < bound(ell - 1)
    # and the result is right: exp of [[a, b], [0, a]] is e^a [[1, b], [0, 1]]
    got = sim.expm_batched(big)[0]
    np.testing.assert_allclose(got, np.exp(-5.0) * np.array([[1.0, 1e6], [0.0, 1.0]]), rtol=1e-13, atol=1e-20)


def test_badly_scaled_closed_loops_match_forced_response():
    """Members whose closed-loop matrix is badly scaled (a plant realisation with states in units
    1e-13 apart: ||A dt||_1 from 9e3 to 9e15, eigenvalues unchanged) in one batch: every member is
    scaled and squared by its own count, so each matches python-control's forced_response."""
    t = np.linspace(0.0, 1.0, 101)
    g = control.tf([50.0, 100.0], [1.0, 1000.0])
    plants = [control.ss([[0.0, 1.0 / s], [-400.0 * s, -1.2]], [[0.0], [400.0 * s]], [[1.0, 0.0]], [[0.0]])
              for s in (1e0, 1e7, 1e13)]
    cl = sim.closed_loop_family(plants, g)
    norms = np.abs(np.moveaxis(cl.a, -1, 0) * (t[1] - t[0])).sum(axis=1).max(axis=1)
    assert norms.min() < 1e4 and norms.max() > 1e15
    res = sim.simulate_family(cl, t, reference=1.0)
    for i in range(len(plants)):
        ref = control.forced_response(cl.member(i)[:2, 0], t, np.ones_like(t)).outputs
        np.testing.assert_allclose(res.output[i], ref[0], rtol=0, atol=1e-10)
        np.testing.assert_allclose(res.control[i], ref[1], rtol=0, atol=1e-10 * np.abs(ref[1]).max())


@pytest.mark.parametrize("hold", ["foh", "zoh"])
def test_blocked_recursion_matches_forced_response_for_any_block_length(hold):
    """The blocked recursion (phi^K between block starts, Markov-parameter Toeplitz inside a
    block) against python-control's forced_response of each member's closed loop with all four
    inputs active, for block lengths that do and do not divide the number of steps, 1 (one step
    at a time) and longer than the whole run."""
    plants = example1_plants()[:2]
    t = np.linspace(0.0, 3.0, 152)
    signals = {"reference": np.sin(2.0 * np.pi * t), "input_disturbance": np.where(t >= 1.0, 0.7, 0.0),
               "output_disturbance": -0.3 * np.ones_like(t), "sensor_noise": 0.05 * np.cos(7.0 * t)}
    cl = sim.closed_loop_family(plants, CONTROLLER, PREFILTER)
    w = np.vstack([signals[k] for k in ("reference", "input_disturbance", "output_disturbance", "sensor_noise")])
    refs = []
    for i in range(len(plants)):
        member = cl.member(i)
        if hold == "foh":  # python-control simulates a continuous system with linear inputs
            refs.append(control.forced_response(member, t, w).outputs)
        else:  # the zero-order-hold discretisation by python-control, then its recursion
            refs.append(control.forced_response(control.c2d(member, t[1] - t[0], "zoh"), t, w).outputs)
    for block in (1, 7, 16, 1000):
        res = sim.simulate_family(cl, t, hold=hold, block=block, **signals)
        for i, ref in enumerate(refs):
            for row, key in enumerate(("output", "control", "error")):
                got = getattr(res, key)[i]
                amplitude = np.max(np.abs(ref[row]))
                assert np.max(np.abs(got - ref[row])) <= 1e-9 * amplitude, (block, i, key)


def test_double_step_matches_discretise_and_a_40_digit_exponential():
    """The exact discretisation on 2 dt and 4 dt by doubling the one on dt, against the direct
    discretisation (both holds) and, for the stiff Eq. (40) loops, against the 40-digit
    exponential of the augmented matrix: the doubled step is as accurate as a new exponential."""
    from trilayer.runtime.qft import discretisation as dz
    g = control.tf([float(x) for x in EQ40_NUM], [float(x) for x in EQ40_DEN])
    wn = np.array([5.0, 150.0]) * 2 * np.pi
    cl = sim.closed_loop_family([control.tf([1e-3 * w * w], [1.0, 0.02 * w, w * w]) for w in wn], g)
    a, b = np.moveaxis(cl.a, -1, 0), np.moveaxis(cl.b, -1, 0)[:, :, :2]
    nx, k = b.shape[1:]
    for hold in ("foh", "zoh"):
        base = dz.discretise(a, b, 1e-3, hold)
        for doublings, dt in ((1, 2e-3), (2, 4e-3)):
            direct = dz.discretise(a, b, dt, hold)
            doubled = dz.double_step(*base, hold, doublings)
            for x, y in zip(doubled, direct):
                assert np.abs(x - y).max() <= 1e-10 * max(np.abs(y).max(), 1e-300)
            if hold == "zoh":
                continue
            for i in range(a.shape[0]):
                blk = np.zeros((nx + 2 * k,) * 2)
                blk[:nx, :nx], blk[:nx, nx:nx + k], blk[nx:nx + k, nx + k:] = a[i] * dt, b[i] * dt, np.eye(k)
                mp.mp.dps = 40
                try:
                    e = np.array(mp.expm(mp.matrix(blk.tolist()), method="taylor").tolist(), dtype=float)
                finally:
                    mp.mp.dps = 15
                exact = (e[:nx, :nx], e[:nx, nx:nx + k] - e[:nx, nx + k:], e[:nx, nx + k:])

                def error(got):
                    return max(np.linalg.norm(x[i] - y) / np.linalg.norm(y) for x, y in zip(got, exact))
                assert error(doubled) <= 1.5 * error(direct) + 1e-13
                assert error(doubled) < 1e-8
    # a closed-loop family derives 4 dt from its cached dt: the same responses as a fresh exponential
    t1, t4 = np.linspace(0.0, 0.1, 101), np.linspace(0.0, 0.4, 101)
    plants = example1_plants()
    fresh = sim.closed_loop_family(plants, CONTROLLER, PREFILTER)
    reused = sim.closed_loop_family(plants, CONTROLLER, PREFILTER)
    sim.simulate_family(reused, t1, reference=1.0)
    np.testing.assert_allclose(sim.simulate_family(reused, t4, reference=1.0).output,
                               sim.simulate_family(fresh, t4, reference=1.0).output, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="doublings"):
        dz.double_step(*base, "foh", -1)
    with pytest.raises(ValueError, match="hold"):
        dz.double_step(*base, "linear", 1)
