"""Delay plants: Pade helper, exact delay responses, Nyquist stability of every member."""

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
