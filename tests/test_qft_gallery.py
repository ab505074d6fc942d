"""The QFT gallery end to end, and "feasible" as a guarantee on random families.

References are independent of the package's bound and stability code: closed-loop magnitudes
of thousands of members on a fine frequency grid (numpy), closed-loop poles from the
characteristic polynomial of each member (companion eigenvalues), and for the delay plant a
Nyquist winding count per member on a fine grid.
"""

import math

import control
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trilayer.runtime import qft
from trilayer.runtime.qft import gallery


@pytest.fixture(scope="module")
def designs(gallery_designs):
    return gallery_designs  # gallery_design of every problem, once per test run (tests/conftest.py)


def _design(designs, name):
    return designs[name]


@pytest.mark.parametrize("name", sorted(gallery.GALLERY))
def test_gallery_problem_is_solved_with_default_settings_and_verified_densely(designs, name):
    d = _design(designs, name)
    res = d.result
    check = gallery.gallery_verify(d.problem, res.controller)
    # the verdict is a guarantee: feasible designs pass the brute force; here every problem of
    # the gallery is feasible with the defaults
    assert res.feasible and d.family_passed, res.message
    assert check.passed, (check.worst, check.unstable_members)
    assert check.n_members >= 2000 and check.n_omega >= 4000
    assert check.method == ("nyquist" if d.problem.delay else "poles")
    # no degenerate controller: every corner inside the search box around the design band
    corners = np.abs(np.concatenate([res.controller.zeros, res.controller.poles]))
    corners = corners[corners > 0]
    assert np.all(corners >= d.problem.omega.min() / 100 * (1 - 1e-9))
    assert np.all(corners <= res.omega.max() * 100 * (1 + 1e-9))
    assert 1e-6 < res.controller.bode_gain < 1e9


def test_toolbox_example1_compared_with_the_published_hand_design(designs):
    d = _design(designs, "toolbox_ex1")
    hand = d.problem.published
    check_hand = gallery.gallery_verify(d.problem, hand)
    assert check_hand.passed  # the quoted hand design meets the specs as well
    # the automatic design meets the same specs; its order and high-frequency gain are reported
    # (the hand design is first order; the automatic one has an integrator and more roll-off)
    auto = d.result.controller
    assert gallery.gallery_verify(d.problem, auto).passed
    assert auto.poles.size >= hand.poles.size
    assert math.isfinite(auto.high_frequency_gain) and auto.high_frequency_gain > 0


def test_default_structure_reads_the_plant():
    type1 = control.tf([1.0], [1.0, 1.0, 0.0])
    names = [type(e).__name__ for e in qft.default_structure(0.1, 10.0, plant=type1).elements]
    assert "Integrator" not in names and names.count("RealZero") == 1
    type0 = control.tf([1.0], [1.0, 2.0, 1.0])
    names = [type(e).__name__ for e in qft.default_structure(0.1, 10.0, plant=type0).elements]
    assert names.count("Integrator") == 1
    light = control.tf([100.0], [1.0, 0.2, 100.0, 0.0])  # zeta 0.01 mode
    els = qft.default_structure(0.1, 10.0, plant=light).elements
    n_poles = sum(isinstance(e, qft.RealPole) for e in els)
    n_zeros = sum(isinstance(e, qft.RealZero) for e in els)
    assert n_poles == n_zeros + 2
    # a callable plant: the type from the low-frequency slope
    names = [type(e).__name__ for e in
             qft.default_structure(0.1, 10.0, plant=lambda w: 1.0 / (1j * w * (1j * w + 1.0))).elements]
    assert "Integrator" not in names


# ------------------------------------------------------------------------------------------
# property: a feasible verdict passes an independent dense check
# ------------------------------------------------------------------------------------------
def _brute_force(k, a, tau, g, t_max, s_max, s_band):
    """max |T|, max |S| over the band, unstable members: k/(s (s + a)) exp(-tau s) members."""
    w = np.geomspace(1e-4, 1e5, 20000)
    s = 1j * w
    loop = (k[:, None] * np.exp(-tau[:, None] * s) / (s * (s + a[:, None]))) * g.at_omega(w)[None, :]
    t = np.abs(loop / (1 + loop)).max()
    low = w <= s_band
    sv = np.abs(1 / (1 + loop[:, low])).max()
    f = 1 + loop
    dphi = np.angle(f[:, 1:] / f[:, :-1])
    assert np.abs(dphi).max() < 1.0
    k0 = 1 + int(np.sum(np.abs(g.poles) < 1e-12))
    n_cw = np.rint(-(2 * dphi.sum(axis=1) - k0 * math.pi) / (2 * math.pi)).astype(int)
    return t / t_max, sv / s_max, int(np.sum(n_cw + int(np.sum(g.poles.real > 0)) != 0))


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(k_hi=st.floats(1.5, 4.0), a_lo=st.floats(0.5, 2.0), a_span=st.floats(1.0, 4.0),
       tau_hi=st.sampled_from([0.0, 0.05]), seed_gain=st.floats(-2.0, 4.0),
       t_max=st.floats(1.2, 1.6))
def test_feasible_always_passes_an_independent_dense_check(k_hi, a_lo, a_span, tau_hi, seed_gain, t_max):
    """Random k/(s (s + a)) families (with or without a delay) and random seed gains: when
    shape_loop (with the specs) says feasible, the nominal loop meets the specs on a dense grid
    and is stable; and after the family check of iterate_loop_shaping, so do 300 random members."""
    rng = np.random.default_rng(0)
    w = np.geomspace(0.05, 50.0, 17)
    kk, aa = np.meshgrid(np.linspace(1.0, k_hi, 4), np.linspace(a_lo, a_lo + a_span, 4), indexing="ij")
    kk, aa = kk.ravel(), aa.ravel()
    tt = np.full(kk.shape, tau_hi)
    tpl = kk[:, None] * np.exp(-tt[:, None] * 1j * w) / (1j * w * (1j * w + aa[:, None]))
    specs = [qft.robust_stability(t_max), qft.output_disturbance(0.5, (0.0, 0.1))]
    if tau_hi:
        def nominal(x):
            x = np.atleast_1d(x)
            return np.exp(-tau_hi * 1j * x) / (1j * x * (1j * x + a_lo))
    else:
        nominal = control.tf([1.0], [1.0, a_lo, 0.0])
    bset = qft.bounds(tpl, nominal, specs, w, np.arange(-360.0, 0.1, 2.0))
    seed = qft.Controller((qft.Gain(10.0 ** seed_gain), qft.RealZero(1.0), qft.RealPole(30.0)))
    res = qft.shape_loop(bset, nominal, seed, specs=specs, n_starts=2, maxiter=1500)
    if res.feasible:
        r_t, r_s, bad = _brute_force(np.array([1.0]), np.array([a_lo]), np.array([tau_hi]),
                                     res.controller, t_max, 0.5, 0.1)
        assert r_t <= 1.0 and r_s <= 1.0 and bad == 0, res.message
    family_k = np.r_[rng.uniform(1.0, k_hi, 300), kk]
    family_a = np.r_[rng.uniform(a_lo, a_lo + a_span, 300), aa]
    family_t = np.r_[rng.uniform(0.0, tau_hi, 300) if tau_hi else np.zeros(300), tt]

    def family(x):
        x = np.ravel(x)
        return family_k[:, None] * np.exp(-family_t[:, None] * 1j * x) / (1j * x * (1j * x + family_a[:, None]))

    out = qft.iterate_loop_shaping(lambda om: qft.bounds(
        kk[:, None] * np.exp(-tt[:, None] * 1j * om) / (1j * om * (1j * om + aa[:, None])), nominal, specs, om,
        np.arange(-360.0, 0.1, 2.0)), nominal, family, specs, w, seed, initial_bounds=bset, n_starts=2,
        plant_origin_poles=1)  # the callable family's integrator, for its Nyquist count
    if out.loop.feasible and all(c.family_passed for c in out.checks):
        # the family check sampled these members (refined peaks); the brute force is independent
        r_t, r_s, bad = _brute_force(family_k, family_a, family_t, out.loop.controller, t_max, 0.5, 0.1)
        assert bad == 0
        assert r_t <= 1.0 + 1e-6 and r_s <= 1.0 + 1e-6
