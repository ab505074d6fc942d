"""Tests of trilayer.runtime.qft.prefilter, and the full 2-DOF tracking flow on Example 1.

References: the band formula checked member by member, a problem whose minimal prefilter
order is known (a resonant target can not be followed by one real pole), and brute force over
thousands of random members of the Example 1 family on a dense frequency grid.
"""

import control
import numpy as np
import pytest

from trilayer.runtime.qft import bound as qft_bound
from trilayer.runtime.qft import tracking_bound
from trilayer.runtime.qft import Controller, Gain, default_structure, shape_loop, well_scaled_realisation
from trilayer.runtime.qft import closed_loop_response, design_prefilter, prefilter_band

# tracking tolerance models (textbook-like: second-order upper model with a zero, third-order
# overdamped lower model)
B_U = control.tf([16 / 8, 16], [1, 2 * 0.6 * 4, 16])
B_L = control.tf([1], np.polymul(np.polymul([1 / 2, 1], [1 / 5, 1]), [1 / 10, 1]))
P0 = control.tf([1.0], [1.0, 21.0, 20.0])
PHASES = np.arange(-360.0, 0.1, 2.0)


def mag(sys, w):
    return np.abs(np.squeeze(sys(1j * np.asarray(w))))


def members(k, a, b, w):
    s = 1j * np.asarray(w)[None, :]
    return k[:, None] / ((s + a[:, None]) * (s + b[:, None]))


def random_family(n, seed):
    rng = np.random.default_rng(seed)
    corners = np.array(np.meshgrid([1, 10], [1, 5], [20, 30], indexing="ij")).reshape(3, -1)
    k = np.r_[rng.uniform(1, 10, n), corners[0]]
    a = np.r_[rng.uniform(1, 5, n), corners[1]]
    b = np.r_[rng.uniform(20, 30, n), corners[2]]
    return k, a, b


# ------------------------------------------------------------------------------------------
# band and minimal order
# ------------------------------------------------------------------------------------------
def test_band_is_the_member_by_member_condition():
    rng = np.random.default_rng(0)
    w = np.geomspace(0.1, 10, 30)
    t = (0.8 + 0.4 * rng.random((50, w.size))) * np.exp(1j * rng.uniform(-1, 0, (50, w.size)))
    lo, hi = prefilter_band(t, w, B_L, B_U)
    for f_db in (lo, hi):  # on the edges every member satisfies the spec, one member touches it
        fm = 10 ** (f_db / 20)
        val = fm[None, :] * np.abs(t)
        ok = (val >= mag(B_L, w) * (1 - 1e-12)) & (val <= mag(B_U, w) * (1 + 1e-12))
        feasible = lo <= hi
        assert np.all(ok[:, feasible])
    # without a lower model the lower edge is -inf
    lo2, hi2 = prefilter_band(t, w, None, B_U)
    assert np.all(np.isneginf(lo2)) and np.allclose(hi2, hi)


def test_minimal_order_is_found():
    """The target is a resonant second-order response: |F| must follow its peak within
    +-0.5 dB, which no first-order prefilter can; the order-2 result is the minimal order."""
    target = control.tf([4.0], [1, 2 * 0.3 * 2, 4.0])
    w = np.geomspace(0.05, 20, 200)
    t = np.ones((1, w.size), complex)
    up = mag(target, w) * 10 ** (0.5 / 20)
    low = mag(target, w) * 10 ** (-0.5 / 20)
    one = design_prefilter(t, w, low, up, max_order=1)
    assert not one.feasible and one.margin_db < 0
    res = design_prefilter(t, w, low, up, max_order=4)
    assert res.feasible, res.message
    assert res.order == 2
    assert res.dc_gain == pytest.approx(1.0, abs=1e-12)
    fm = np.abs(res.prefilter.at_omega(w))
    assert np.all(fm >= low) and np.all(fm <= up)


def test_free_dc_gain_and_infeasible_band_report():
    w = np.geomspace(0.1, 10, 40)
    t = np.ones((1, w.size), complex)
    res = design_prefilter(t, w, 0.45 * np.ones(w.size), 0.55 * np.ones(w.size), dc_gain=None)
    assert res.feasible and 0.45 <= res.dc_gain <= 0.55
    # spread 3x among members but B_U/B_L = 2 -> no prefilter can help: blocking frequencies
    t2 = np.vstack([np.ones(w.size), 3 * np.ones(w.size)]).astype(complex)
    bad = design_prefilter(t2, w, 0.5 * np.ones(w.size), np.ones(w.size))
    assert not bad.feasible
    assert len(bad.blocking) == w.size
    assert "no prefilter can meet" in bad.message


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: prefilter_band(np.ones((2, 3)), [1.0, 2.0], 1.0, 2.0), "closed_loop"),
        (lambda: prefilter_band(np.ones((2, 2)), [1.0, np.nan], 1.0, 2.0), "omega"),
        (lambda: prefilter_band(np.ones((2, 2)), [1.0, 2.0], None, None), "lower and upper"),
        (lambda: prefilter_band(np.ones((2, 2)), [1.0, 2.0], [1.0, 2.0, 3.0], 2.0), "lower"),
        (lambda: design_prefilter(np.ones((1, 2)), [1.0, 2.0], 0.5, 2.0, dc_gain=0.0), "dc_gain"),
        (lambda: design_prefilter(np.ones((1, 2)), [1.0, 2.0], 0.5, 2.0, max_order=0), "max_order"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


# ------------------------------------------------------------------------------------------
# Example 1 tracking problem: bounds -> loop shaping -> prefilter -> brute-force check
# ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tracking_design():
    g = np.meshgrid(np.linspace(1, 10, 3), np.linspace(1, 5, 3), np.linspace(20, 30, 3), indexing="ij")
    k, a, b = (x.ravel() for x in g)
    w = np.unique(np.r_[np.geomspace(0.1, 10, 25), np.geomspace(10, 1000, 25)])
    tpl = members(k, a, b, w)
    nom = np.squeeze(P0(1j * w))
    delta = 20 * np.log10(mag(B_U, w) / mag(B_L, w))
    bounds = []
    for i, om in enumerate(w):
        bounds.append(qft_bound(tpl[:, i], nom[i], "stability", 1.2, PHASES).with_omega(om))
        if om <= 10:
            bounds.append(tracking_bound(tpl[:, i], nom[i], delta[i], PHASES).with_omega(om))
    loop = shape_loop(bounds, P0, default_structure(0.1, 1000, n_poles=2, n_zeros=2, integrator=True))
    kd, ad, bd = random_family(400, seed=11)
    wd = np.geomspace(0.1, 10, 300)
    t = closed_loop_response(members(kd, ad, bd, wd), loop.controller, wd)
    pre = design_prefilter(t, wd, B_L, B_U)
    return loop, pre


def test_tracking_design_meets_every_spec_on_a_dense_family(tracking_design):
    loop, pre = tracking_design
    assert loop.feasible, loop.message
    assert pre.feasible, pre.message
    assert pre.order <= 2
    assert pre.dc_gain == pytest.approx(1.0, abs=1e-12)
    k, a, b = random_family(3000, seed=99)  # members the design never saw
    w = np.geomspace(0.1, 10, 600)
    t = closed_loop_response(members(k, a, b, w), loop.controller, w)
    ft = np.abs(pre.prefilter.at_omega(w))[None, :] * np.abs(t)
    assert np.all(ft >= mag(B_L, w)) and np.all(ft <= mag(B_U, w))
    # robust stability spec at all frequencies
    wa = np.geomspace(0.01, 1e4, 1500)
    ta = np.abs(closed_loop_response(members(k, a, b, wa), loop.controller, wa))
    assert ta.max() <= 1.2
    # every member's closed loop is stable (python-control on the extreme members, batched
    # eigenvalues of the closed-loop matrix on all)
    ag, bg, cg, dg = well_scaled_realisation(loop.controller)
    n, ng = k.size, ag.shape[0]
    a_cl = np.zeros((n, ng + 2, ng + 2))
    a_cl[:, :ng, :ng] = ag
    a_cl[:, :ng, ng + 1] = -bg[:, 0][None, :] * k[:, None]
    a_cl[:, ng, :ng] = cg[0]
    a_cl[:, ng, ng] = -(a + b)
    a_cl[:, ng, ng + 1] = -a * b - dg[0, 0] * k
    a_cl[:, ng + 1, ng] = 1.0
    assert np.linalg.eigvals(a_cl).real.max() < 0
    for i in range(n - 8, n):
        p = control.tf([k[i]], np.polymul([1, a[i]], [1, b[i]]))
        cl = control.feedback(loop.controller.to_zpk() * p, 1)
        assert np.all(cl.poles().real < 0)


def test_prefilter_result_margins_are_consistent(tracking_design):
    _, pre = tracking_design
    assert pre.margin_db == pytest.approx(min(pre.lower_margin_db.min(), pre.upper_margin_db.min()))
    assert pre.margin_db >= 0
    assert isinstance(pre.prefilter, Controller)
    assert isinstance(pre.prefilter.elements[0], Gain)


def test_rejects_bool_and_out_of_range_order_and_maxiter():
    omega = np.logspace(-1, 1, 30)
    T = 1.0 / (1.0 + 1j * omega[None, :] / np.array([[2.0], [3.0]]))
    for kw in ({"max_order": True}, {"max_order": 0}, {"max_order": 10**6}):
        with pytest.raises(ValueError, match="max_order"):
            design_prefilter(T, omega, 0.5, 1.2, **kw)
    for kw in ({"maxiter": 0}, {"maxiter": True}, {"maxiter": -5}):
        with pytest.raises(ValueError, match="maxiter"):
            design_prefilter(T, omega, 0.5, 1.2, **kw)


def test_reported_margins_match_a_brute_force_evaluation_of_the_result():
    """The vectorised objective and the returned prefilter agree: the margins recomputed from
    the prefilter's python-control zpk on every member equal the reported ones."""
    omega = np.logspace(-2, 1.5, 120)
    T = 1.0 / (1.0 + 1j * omega[None, :] / np.array([[2.0], [3.0], [5.0]]))
    lower = 0.6 / np.abs(1 + 1j * omega / 0.8) ** 2
    upper = 1.1 / np.abs(1 + 1j * omega / 8.0)
    res = design_prefilter(T, omega, lower, upper, max_order=3)
    F = control.zpk(res.prefilter.zeros, res.prefilter.poles, res.prefilter.gain)
    fmag = np.abs(np.squeeze(F(1j * omega)))[None, :] * np.abs(T)
    lo_m = (20 * np.log10(fmag / lower)).min(axis=0)
    hi_m = (20 * np.log10(upper / fmag)).min(axis=0)
    np.testing.assert_allclose(res.lower_margin_db, lo_m, atol=1e-9)
    np.testing.assert_allclose(res.upper_margin_db, hi_m, atol=1e-9)
    assert res.margin_db == pytest.approx(min(lo_m.min(), hi_m.min()), abs=1e-9)


def test_unreachable_margin_tries_every_order_and_reports_infeasible():
    """A margin no prefilter reaches: every order up to max_order is searched (the damping
    logit of complex poles may run far out; it once overflowed math.exp) and the best one is
    reported infeasible with its true margin."""
    omega = np.logspace(-2, 1.5, 240)
    T = 1.0 / (1.0 + 1j * omega[None, :] / np.linspace(2.0, 5.0, 50)[:, None])
    lower = 0.6 / np.abs(1 + 1j * omega / 0.8) ** 2
    upper = 1.1 / np.abs(1 + 1j * omega / 8.0)
    res = design_prefilter(T, omega, lower, upper, max_order=4, margin_db=10.0)
    assert not res.feasible and "infeasible up to order 4" in res.message
    F = control.zpk(res.prefilter.zeros, res.prefilter.poles, res.prefilter.gain)
    fmag = np.abs(np.squeeze(F(1j * omega)))[None, :] * np.abs(T)
    worst = min((20 * np.log10(fmag / lower)).min(), (20 * np.log10(upper / fmag)).min())
    assert res.margin_db == pytest.approx(worst, abs=1e-9)


def test_unstable_loop_makes_the_prefilter_not_applicable():
    """P = k/(s+1)^3 with G = 1: k = 20 is above the critical gain 8 (Routh-Hurwitz), so one
    member's closed loop is unstable; its |T| values admit a prefilter, but the verdict must say
    "not applicable", never "feasible"."""
    from trilayer.runtime.qft import closed_loop_stability

    plants = [control.tf([k], [1.0, 3.0, 3.0, 1.0]) for k in (1.0, 20.0)]  # (s+1)^3: critical k = 8
    G = Controller.from_tf([1.0], [1.0])
    stab = closed_loop_stability(plants, G)
    assert list(stab.stable) == [True, False]  # independent: Routh-Hurwitz gives k < 8
    w = np.geomspace(0.05, 1.0, 40)
    t = np.array([np.squeeze(control.feedback(p, 1)(1j * w)) for p in plants])
    ok = design_prefilter(t, w, 0.0 * w + 1e-6, 1e6 + 0.0 * w)
    assert ok.feasible
    res = design_prefilter(t, w, 0.0 * w + 1e-6, 1e6 + 0.0 * w, stability=stab)
    assert not res.feasible and res.message.startswith("not applicable") and "[1]" in res.message
    with pytest.raises(TypeError, match="stability"):
        design_prefilter(t, w, 0.0 * w + 1e-6, 1e6 + 0.0 * w, stability=True)
