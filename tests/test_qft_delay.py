"""Delay plants: Pade helper, exact delay responses, Nyquist stability of every member."""

import json
import math

import control
import numpy as np
import pytest
import scipy.optimize

from trilayer.runtime import qft
from trilayer.runtime.qft.delay import MAX_PADE_ORDER

TABLE = {1: 0.604, 2: 1.722, 3: 3.076, 4: 4.558, 5: 6.120, 6: 7.739, 8: 11.09, 10: 14.55}


@pytest.mark.parametrize("order", [1, 3, 6, 10])
def test_pade_is_all_pass_and_its_phase_error_matches_python_control(order):
    tau = 0.37
    tf = qft.pade(tau, order)
    w = np.linspace(0.01, 60.0, 400)
    values = tf(1j * w)
    np.testing.assert_allclose(np.abs(values), 1.0, atol=1e-12)
    phase = np.unwrap(np.angle(values))
    np.testing.assert_allclose(np.rad2deg(np.abs(phase + w * tau)), qft.pade_phase_error_deg(order, w * tau),
                               atol=1e-9)


@pytest.mark.parametrize("order, x1", sorted(TABLE.items()))
def test_pade_accuracy_table_of_the_docstring(order, x1):
    x = scipy.optimize.brentq(lambda v: qft.pade_phase_error_deg(order, v) - 1.0, 0.01, 40.0)
    assert x == pytest.approx(x1, abs=5e-3)
    grid = np.linspace(0.0, x1 * 0.999, 500)
    assert np.all(qft.pade_phase_error_deg(order, grid) < 1.0)


def test_pade_order_and_bad_input():
    assert qft.pade_order(0.1, 40.0, 1.0) == 4  # x = 4 lies between the order-3 and order-4 limits
    assert qft.pade(0.0, 3)(1j * 5.0) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="order"):
        qft.pade(0.1, MAX_PADE_ORDER + 1)
    with pytest.raises(ValueError, match="delay"):
        qft.pade(-0.1, 2)
    with pytest.raises(ValueError, match="no Pade order"):
        qft.pade_order(1.0, 1e3)
    with pytest.raises(ValueError, match="delay"):
        qft.delay_family([control.tf([1.0], [1.0, 1.0])], -1.0)


def test_delay_family_response_and_pade_family():
    plants = [control.tf([2.0, 1.0], [1.0, 3.0, 1.0]), control.tf([1.0, 1.0], [1.0, 2.0, 5.0])]
    fam = qft.delay_family(plants, [0.25, 0.0])
    w = np.array([0.1, 1.0, 7.0])
    exact = np.array([[p(1j * x) * np.exp(-1j * x * t) for x in w] for p, t in zip(plants, (0.25, 0.0))])
    np.testing.assert_allclose(fam.response(w), exact, rtol=1e-12)
    local = np.array([[0.5, 2.0], [3.0, 4.0]])  # member-specific frequencies
    np.testing.assert_allclose(fam.response(local)[1], [plants[1](1j * x) for x in (3.0, 4.0)], rtol=1e-12)
    rational = qft.family_frequency_response(fam.pade(5), w)
    ref = np.array([[(p * qft.pade(t, 5))(1j * x) for x in w] for p, t in zip(plants, (0.25, 0.0))])
    np.testing.assert_allclose(rational, ref, rtol=1e-10)
    assert fam.subset([1]).n_members == 1 and fam.subset([1]).delay[0] == 0.0


def test_nyquist_of_a_delay_family_matches_the_analytic_critical_gain():
    """P = k exp(-s tau)/(s + 1), G = 1 / (s/1e4 + 1): stable iff k < k_c, k_c = sqrt(1 + w^2)
    with w tau + atan(w) = pi (the filter pole far above moves k_c by < 0.1 %)."""
    tau = 0.5
    w180 = scipy.optimize.brentq(lambda w: w * tau + math.atan(w) - math.pi, 0.1, 100.0)
    k_c = math.sqrt(1 + w180 ** 2)
    factors = np.array([0.3, 0.9, 0.99, 1.01, 1.1, 3.0])
    fam = qft.delay_family([control.tf([f * k_c], [1.0, 1.0]) for f in factors], tau)
    rep = qft.closed_loop_stability(fam, qft.Controller((qft.Gain(1.0), qft.RealPole(1e4))))
    assert rep.method == "nyquist"
    np.testing.assert_array_equal(rep.stable, factors < 1.0)
    assert np.all(rep.unstable[factors > 1] == 2)  # one complex pair crosses at k_c


def test_nyquist_family_agrees_with_pade_poles_on_unstable_and_integrating_plants():
    """Random members k exp(-s tau)/((s - a)(s + b)) and k exp(-s tau)/(s (s + b)) under a lead
    controller; reference: closed-loop poles with an order-10 Pade delay (python-control)."""
    rng = np.random.default_rng(4)
    G = qft.Controller((qft.Gain(3.0), qft.RealZero(0.8), qft.RealPole(20.0)))
    members, taus, refs = [], [], []
    for i in range(24):
        k, a, b, tau = rng.uniform(0.5, 6.0), rng.uniform(0.2, 1.0), rng.uniform(1.0, 5.0), rng.uniform(0.02, 0.3)
        p = control.tf([k], [1.0, -a]) * control.tf([1.0], [1.0, b]) if i % 2 else \
            control.tf([k], [1.0, 0.0]) * control.tf([1.0], [1.0, b])
        members.append(control.ss(p))
        taus.append(tau)
        loop = G.to_zpk() * p * qft.pade(tau, 10)
        refs.append(bool(np.all(control.feedback(loop, 1).poles().real < -1e-9)))
    fam = qft.delay_family(members, taus)
    rep = qft.closed_loop_stability(fam, G)
    np.testing.assert_array_equal(rep.stable, refs)
    assert 4 <= sum(refs) <= 20  # both outcomes exercised
    # the same family as a bare callable with the counts given per member
    rhp = np.array([i % 2 for i in range(24)])
    rep2 = qft.closed_loop_stability(fam.response, G, plant_unstable_poles=rhp,
                                     plant_origin_poles=1 - rhp)
    np.testing.assert_array_equal(rep2.stable, refs)


def test_nyquist_family_input_checks():
    fam = qft.delay_family([control.tf([1.0], [1.0, 1.0])], 0.1)
    with pytest.raises(ValueError, match="controller"):
        qft.closed_loop_stability(fam)
    with pytest.raises(ValueError, match="plant_unstable_poles"):
        qft.closed_loop_stability(fam.response, qft.Controller((qft.Gain(1.0),)), plant_unstable_poles=[1, 2])
    with pytest.raises(ValueError, match="roll off"):  # a biproper loop with a delay never rolls off
        qft.closed_loop_stability(qft.delay_family([control.tf([2.0, 1.0], [1.0, 1.0])], 0.1),
                                  qft.Controller((qft.Gain(1.0),)))



def test_nyquist_family_widens_its_grid_for_a_high_gain_loop_and_asks_for_undeclared_integrators():
    """k/(s (1 + s/a)) under a high-gain lead (crossover ~1e8 rad/s, above the default grid's
    top at the controller's corners x 1e6 = 1e7): the count widens the grid and agrees with the
    closed-loop poles (numpy.roots); without plant_origin_poles it refuses rather than
    miscounting."""
    rng = np.random.default_rng(3)
    k, a = rng.uniform(1.0, 1.5, 20), 10.0 ** rng.uniform(7.0, 9.0, 20)
    G = qft.Controller((qft.Gain(1e7), qft.RealZero(1.0), qft.RealPole(10.0)))
    family = lambda w: k[:, None] * a[:, None] / (1j * np.ravel(w) * (1j * np.ravel(w) + a[:, None]))  # noqa: E731
    z, p, gain = G.zeros, G.poles, G.gain
    refs = [bool(np.all(np.roots(np.polyadd(np.polymul([1.0, ai, 0.0], np.poly(p)),
                                            gain * ki * ai * np.poly(z))).real < 0)) for ki, ai in zip(k, a)]
    assert all(refs)  # (before the widening, the count raised "does not roll off" here)
    rep = qft.closed_loop_stability(family, G, plant_origin_poles=1, tol=0.0)
    assert rep.method == "nyquist"
    np.testing.assert_array_equal(rep.stable, refs)
    with pytest.raises(ValueError, match="plant_origin_poles"):
        qft.closed_loop_stability(family, G)

# ---------------------------------------------------------------------------------------------
# time simulation with the delay line
# ---------------------------------------------------------------------------------------------
def _method_of_steps(plant, controller, tau, t_end, r=1.0, d_i=0.0):
    """Independent reference: the delay differential equation solved interval by interval
    (length tau, on which the delayed input is a known smooth function) by scipy's solve_ivp at
    rtol 1e-12, for x_P' = A_P x_P + B_P ((u + d_i)(t - tau)), x_G' = A_G x_G + B_G (r - y),
    u = C_G x_G + D_G (r - y); (u + d_i) = 0 before t = 0."""
    from scipy.integrate import solve_ivp

    p, g = control.ss(plant), control.ss(controller.to_zpk())
    ap, bp, cp = (np.asarray(x, float) for x in (p.A, p.B, p.C))
    ag, bg, cg, dg = (np.asarray(x, float) for x in (g.A, g.B, g.C, g.D))
    n, ng = ap.shape[0], ag.shape[0]

    def s_of(z):  # u + d_i from the state
        e = r - cp @ z[:n]
        return (cg @ z[n:] + dg @ e)[0] + d_i

    pieces = []

    def rhs(t, z):  # on interval k the delayed input comes from interval k - 1 (zero for k = 0)
        v = s_of(pieces[-1].sol(t - tau)) if pieces else 0.0
        e = r - (cp @ z[:n])[0]
        return np.concatenate([ap @ z[:n] + bp[:, 0] * v, ag @ z[n:] + bg[:, 0] * e])

    z0 = np.zeros(n + ng)
    for k in range(int(np.ceil(t_end / tau))):
        sol = solve_ivp(rhs, (k * tau, (k + 1) * tau), z0, rtol=1e-12, atol=1e-14, dense_output=True)
        pieces.append(sol)
        z0 = sol.y[:, -1]

    def y(t):
        k = np.minimum((t // tau).astype(int), len(pieces) - 1)
        return np.array([(cp @ pieces[kk].sol(tt)[:n])[0] for kk, tt in zip(k, t)])

    return y


FOPDT = control.tf([2.0], [1.0, 1.0])


@pytest.mark.parametrize("scale", [1.0, 1.0003])  # a delay on a sample, and between two samples
def test_delay_line_step_converges_at_second_order_to_the_method_of_steps(scale):
    G = qft.Controller((qft.Gain(0.8),))
    ref = _method_of_steps(FOPDT, G, 0.5, 4.5)
    errors = []
    for n in (201, 401, 801):
        t = np.linspace(0.0, 4.0 * scale, n)
        res = qft.simulate_delay_family(qft.delay_family([FOPDT], 0.5), G, t, reference=1.0)
        assert np.all(res.output[0, t < 0.5 - 1e-12] == 0.0)  # nothing before the delay has passed
        errors.append(np.abs(res.output[0] - ref(t)).max())
    assert errors[-1] < 1e-5
    assert errors[0] / errors[1] > 3.5 and errors[1] / errors[2] > 3.5  # O(dt^2)


def test_delay_line_family_with_pi_control_and_input_disturbance():
    """Two members with different delays (one off the grid), a PI controller with feedthrough
    (u jumps at t = 0), an input disturbance; each member against its method-of-steps solution."""
    plant = control.tf([1.0], [1.0, 1.4, 1.0])
    G = qft.Controller((qft.Gain(0.6), qft.Integrator(), qft.RealZero(0.7)))
    taus = (0.3, 0.4567)
    fam = qft.delay_family([plant, plant], list(taus))
    t = np.linspace(0.0, 6.0, 1201)
    res = qft.simulate_delay_family(fam, G, t, reference=1.0, input_disturbance=0.2)
    for i, tau in enumerate(taus):
        ref = _method_of_steps(plant, G, tau, 6.5, r=1.0, d_i=0.2)
        assert np.abs(res.output[i] - ref(t)).max() < 2e-5
    np.testing.assert_allclose(res.error, 1.0 - res.output)


def test_zero_delay_agrees_with_the_rational_simulation():
    plants = [control.tf([2.0, 1.0], [1.0, 1.0, 3.0]), control.tf([1.0, 2.0], [1.0, 1.0, 4.0])]
    G = qft.Controller((qft.Gain(2.0), qft.Integrator(), qft.RealZero(1.0), qft.RealPole(10.0)))
    F = qft.Controller((qft.Gain(1.0), qft.RealPole(3.0)))
    kw = dict(reference=1.0, input_disturbance=0.3, output_disturbance=0.2, sensor_noise=lambda t: 0.1 * np.sin(t))
    diffs = []
    for n in (501, 1001):
        t = np.linspace(0.0, 5.0, n)
        a = qft.simulate_family(qft.closed_loop_family(plants, G, F), t, **kw)
        b = qft.simulate_delay_family(qft.delay_family(plants, 0.0), G, t, F, **kw)
        diffs.append(max(np.abs(a.output - b.output).max(), np.abs(a.control - b.control).max()))
    assert diffs[1] < 5e-5 and diffs[0] / diffs[1] > 3.5  # the same loop, to second order
    with pytest.raises(TypeError, match="DelayFamily"):
        qft.simulate_delay_family(plants, G, t)


# ---------------------------------------------------------------------------------------------
# check_design on delay and frequency-response-only families
# ---------------------------------------------------------------------------------------------
PI = qft.Controller((qft.Gain(0.35), qft.Integrator(), qft.RealZero(1.0)))


def test_check_design_of_a_delay_family():
    taus = np.array([0.2, 0.35, 0.5])
    fam = qft.delay_family([FOPDT] * 3, taus)
    specs = [qft.robust_stability(1.6), qft.output_disturbance(2.5)]
    step = qft.StepSpec(overshoot=0.3, settling_time=8.0)
    result = qft.check_design(fam, PI, specs=specs, step_spec=step, t=np.linspace(0.0, 12.0, 2401))
    assert result.stability.method == "nyquist" and result.stability.family_stable
    # frequency checks: the exact delay response, against a direct dense evaluation
    w = np.logspace(-2, 2, 20001)
    p = np.array([FOPDT(1j * w) * np.exp(-1j * w * tau) for tau in taus])
    loop = PI.at_omega(w) * p
    np.testing.assert_allclose(result.frequency[0].worst_magnitude, np.abs(loop / (1 + loop)).max(axis=1), rtol=1e-6)
    # the step against the method of steps, member by member
    t = result.responses["step"].time
    for i, tau in enumerate(taus):
        ref = _method_of_steps(FOPDT, PI, tau, 12.5)(t)
        assert np.abs(result.responses["step"].output[i] - ref).max() < 1e-4
        over = max(ref.max() - 1.0, 0.0)
        assert result.step.overshoot[i] == pytest.approx(over, abs=1e-4)
    rows = {r.name: r for r in result.rows()}
    assert rows["closed_loop_stability"].passed and rows["step_overshoot"].applicable
    json.dumps(result.checks(), allow_nan=False)


def test_unstable_loop_makes_every_downstream_verdict_not_applicable():
    # the third member (delay 1.2 s) is unstable under this PI controller (Pade-10 poles confirm)
    taus = [0.2, 0.35, 1.2]
    G = qft.Controller((qft.Gain(0.9), qft.Integrator(), qft.RealZero(1.0)))
    poles = control.feedback(G.to_zpk() * FOPDT * qft.pade(1.2, 10), 1).poles()
    assert poles.real.max() > 0
    fam = qft.delay_family([FOPDT] * 3, taus)
    result = qft.check_design(fam, G, specs=[qft.robust_stability(100.0)],
                              step_spec=qft.StepSpec(overshoot=0.9, settling_time=50.0),
                              t=np.linspace(0.0, 20.0, 801))
    np.testing.assert_array_equal(result.stability.stable, [True, True, False])
    rows = result.rows()
    assert rows[0].name == "closed_loop_stability" and rows[0].passed is False
    assert result.stability.not_applicable.startswith("not applicable") and "[2]" in rows[0].where
    assert all(r.passed is None and not r.applicable for r in rows[1:])
    assert not result.passed
    table = result.summary().splitlines()
    assert "yes" not in " ".join(table[2:]).split() and sum("n/a" in line for line in table) == len(rows) - 1
    checks = result.checks()
    assert checks["stability"]["applicable"] is False and checks["stability"]["passed"] is None


def test_check_design_of_a_frequency_response_family():
    fam = qft.delay_family([FOPDT] * 2, [0.2, 0.35])
    result = qft.check_design(fam.response, PI, specs=[qft.robust_stability(1.6)])
    assert result.step is None and result.stability.method == "nyquist" and result.stability.family_stable
    direct = qft.check_design(fam, PI, specs=[qft.robust_stability(1.6)], t=np.linspace(0.0, 5.0, 101))
    np.testing.assert_allclose(result.frequency[0].worst_magnitude, direct.frequency[0].worst_magnitude, rtol=1e-9)
