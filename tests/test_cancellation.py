"""The generic rule against cancelling lightly damped plant poles, and the hardware specs.

References are independent: plant poles from python-control (``control.poles``), weights and
lag errors from python-control frequency responses and closed forms.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from trilayer.runtime import qft


def _mode(omega: float, zeta: float) -> control.TransferFunction:
    return control.tf([omega ** 2], [1.0, 2.0 * zeta * omega, omega ** 2])


def _poles(*plants: control.TransferFunction) -> np.ndarray:
    rows = [np.sort_complex(control.poles(p)) for p in plants]
    n = max(r.size for r in rows)
    return np.array([np.pad(r, (0, n - r.size), constant_values=np.nan) for r in rows])


def test_a_notch_on_a_lightly_damped_mode_is_flagged():
    plant = _mode(25.0, 0.03) * control.tf([1.0], [1.0, 1.0])
    G = qft.Controller((qft.Gain(2.0), qft.Integrator(1), qft.ComplexZero(24.9, 0.028),
                        qft.RealPole(300.0), qft.RealPole(400.0)))
    flagged = qft.lightly_damped_cancellations(_poles(plant), G)
    assert len(flagged) == 2  # both zeros of the pair, each next to its conjugate pole
    for c in flagged:
        assert c.member == 0
        assert abs(c.pole_damping - 0.03) < 1e-9
        assert c.distance == pytest.approx(abs(c.zero - c.pole) / abs(c.pole))
        assert c.distance < 0.01
        assert "member 0" in c.describe()


def test_the_actuator_automatic_design_zeros_cancel_its_first_mode():
    # the zeros the issue reports for the automatic design, on the paper's loaded (30 mg) mode
    from trilayer.runtime.paper import actuator_control as ac
    from trilayer.runtime.paper import buildable

    prob = ac.problem(n_random=0)
    poles = buildable.family_poles(prob.family)
    zeros = np.array([-0.70 + 24.9j, -0.70 - 24.9j, -6.0])
    flagged = qft.lightly_damped_cancellations(poles, zeros)
    assert flagged and {c.member for c in flagged} <= set(np.flatnonzero(prob.family.tip_mass > 0))
    assert all(abs(c.pole.imag) == pytest.approx(24.8, abs=0.1) for c in flagged)


def test_well_damped_or_distant_zeros_pass():
    plant = _mode(10.0, 0.02)
    poles = _poles(plant)
    damped = qft.Controller((qft.Gain(1.0), qft.ComplexZero(10.0, 0.7)))
    distant = qft.Controller((qft.Gain(1.0), qft.ComplexZero(12.5, 0.02)))  # 25 % away
    assert qft.lightly_damped_cancellations(poles, damped) == []
    assert qft.lightly_damped_cancellations(poles, distant) == []
    assert len(qft.lightly_damped_cancellations(poles, distant, max_distance=0.3)) == 2
    # a well-damped plant pole is never "lightly damped"
    assert qft.lightly_damped_cancellations(_poles(_mode(10.0, 0.5)),
                                            qft.Controller((qft.ComplexZero(10.0, 0.5),))) == []


def test_a_family_reports_the_members_it_concerns():
    plants = [_mode(w, 0.03) for w in (20.0, 25.0, 40.0)]
    G = qft.Controller((qft.Gain(1.0), qft.ComplexZero(25.0, 0.03)))
    flagged = qft.lightly_damped_cancellations(_poles(*plants), G)
    assert {c.member for c in flagged} == {1}


def test_cancellation_bad_input():
    G = qft.Controller((qft.Gain(1.0),))
    with pytest.raises(ValueError, match="max_damping"):
        qft.lightly_damped_cancellations([-1 + 10j], G, max_damping=0.0)
    with pytest.raises(ValueError, match="max_distance"):
        qft.lightly_damped_cancellations([-1 + 10j], G, max_distance=-1.0)
    with pytest.raises(ValueError, match="plant_poles"):
        qft.lightly_damped_cancellations(np.zeros((2, 2, 2)), G)
    assert qft.lightly_damped_cancellations([-1 + 10j], G) == []  # no zeros


def test_damping_of_roots():
    r = np.array([-1.0 + 0.0j, -0.3 + 10j, 0.0, 2.0])
    assert qft.damping(r) == pytest.approx([1.0, 0.3 / abs(r[1]), 1.0, -1.0])


# ---- hardware specs --------------------------------------------------------------------

def test_model_error_weight_matches_its_transfer_function():
    low, high, wt = 0.1, 2.0, 1e3
    weight = qft.model_error_weight(low, high, wt)
    w = np.geomspace(1e-2, 1e7, 50)
    assert weight(np.array([1e-6]))[0] == pytest.approx(low, rel=1e-6)
    assert weight(np.array([1e12]))[0] == pytest.approx(high, rel=1e-6)
    assert weight(np.array([wt]))[0] == pytest.approx(1.0, rel=1e-9)
    # the same first-order weight realised in python-control from its asymptotes
    a = wt / math.sqrt((1 - low ** 2) / (low ** 2 - (low / high) ** 2))
    ref = control.tf([low / a, low], [low / (high * a), 1.0])
    mag = np.abs(ref(1j * w))
    assert weight(w) == pytest.approx(mag, rel=1e-9)
    assert np.all(np.diff(weight(w)) > 0)
    w0 = qft.model_error_weight(0.0, 2.0, wt)
    assert w0(np.array([wt]))[0] == pytest.approx(1.0, rel=1e-9)
    with pytest.raises(ValueError, match="low"):
        qft.model_error_weight(1.5, 2.0, wt)


def test_lag_error_against_python_control():
    bw, delay = (2e3, 5e3), 1.5e-4
    err = qft.lag_error(bw, delay)
    w = np.geomspace(1.0, 1e5, 40)
    lags = control.tf([1.0], [1 / bw[0], 1.0]) * control.tf([1.0], [1 / bw[1], 1.0])
    ref = np.abs(1.0 - lags(1j * w) * np.exp(-1j * w * delay))
    assert err(w) == pytest.approx(ref, rel=1e-9)
    assert qft.lag_error()(w) == pytest.approx(np.zeros_like(w), abs=1e-15)
    with pytest.raises(ValueError, match="delay"):
        qft.lag_error(bw, -1.0)


def test_unmodelled_dynamics_and_noise_specs():
    weight = qft.model_error_weight(0.1, 2.0, 1e3)
    lag = qft.lag_error((1e4,))
    spec = qft.unmodelled_dynamics(weight, lag, limit=1.1)
    w = np.geomspace(1e-2, 1e6, 30)
    assert spec.kind == "stability" and spec.label == "unmodelled_dynamics"
    assert spec.weight(w) == pytest.approx(np.minimum(1.1, 1.0 / (weight(w) + lag(w))))
    effort = qft.noise_effort(2.0, 1e-3, 0.1)
    assert effort.kind == "control_effort" and effort.weight(np.array([5.0]))[0] == pytest.approx(200.0)
    out = qft.noise_output(0.02, 1e-3)
    assert out.kind == "sensor_noise" and out.weight(np.array([5.0]))[0] == pytest.approx(20.0)
    with pytest.raises(ValueError, match="fraction"):
        qft.noise_effort(2.0, 1e-3, 1.5)
    with pytest.raises(TypeError, match="weights"):
        qft.unmodelled_dynamics()
    # the bounds machinery accepts the callable limit
    plant = control.tf([1.0], [1.0, 1.0])
    omega = np.array([1.0, 1e3])
    pts = np.array([[complex(plant(1j * x)) for x in omega]])
    bset = qft.bounds(pts, plant, [spec, effort], omega, np.arange(-360.0, 0.1, 10.0))
    assert len(bset.combined) == 2
