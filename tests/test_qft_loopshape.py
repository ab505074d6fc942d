"""Tests of trilayer.runtime.qft.loopshape: controllers, nominal stability, automatic loop shaping.

References: direct evaluation of the element formulas, python-control (zpk, feedback poles),
mpmath at 50 digits (Eq. 40), the Nyquist criterion against closed-loop poles, and brute force
over the QFT toolbox's Example 1 family (closed-loop functions of thousands of random members
on a dense frequency grid, closed-loop poles of every member).
"""

import math

import control
import mpmath as mp
import numpy as np
import scipy.linalg
import pytest

from trilayer.runtime.qft import bound as qft_bound
from trilayer.runtime.qft import (  # noqa: I001
    ComplexPole,
    ComplexZero,
    Controller,
    Differentiator,
    Gain,
    Integrator,
    LeadLag,
    Notch,
    RealPole,
    RealZero,
    SecondOrder,
    bound_margins,
    closed_loop_stability,
    default_structure,
    feedback_cost,
    shape_loop,
    well_scaled_realisation,
)

EQ40_NUM = [3.24e10, 1.49e11, 1.95e13, 2.5e13]
EQ40_DEN = [1.0, 2.1e7, 1.32e12, 7.36e13]


def rich_controller():
    return Controller(
        (
            Gain(2.0),
            Integrator(),
            RealZero(3.0),
            ComplexPole(10.0, 0.3),
            LeadLag(1.0, 20.0),
            Notch(5.0, 0.05, 0.5),
            SecondOrder(2.0, 0.2, 30.0, 0.7),
            RealPole(70.0),
        )
    )


# ------------------------------------------------------------------------------------------
# controllers
# ------------------------------------------------------------------------------------------
def test_elements_match_their_formulas():
    w = np.geomspace(1e-2, 1e3, 50)
    s = 1j * w
    cases = [
        (Gain(-3.0), -3.0 + 0 * s),
        (Integrator(2), 1 / s**2),
        (Differentiator(1), s),
        (RealZero(4.0), 1 + s / 4),
        (RealPole(-4.0), 1 / (1 - s / 4)),
        (ComplexZero(5.0, 0.1), 1 + 2 * 0.1 * s / 5 + (s / 5) ** 2),
        (ComplexPole(5.0, 0.1), 1 / (1 + 2 * 0.1 * s / 5 + (s / 5) ** 2)),
        (LeadLag(2.0, 40.0), (1 + s / 2) / (1 + s / 40)),
        (Notch(7.0, 0.02, 0.6), (s**2 + 2 * 0.02 * 7 * s + 49) / (s**2 + 2 * 0.6 * 7 * s + 49)),
        (
            SecondOrder(3.0, 0.4, 9.0, 0.8),
            (1 + 0.8 * s / 3 + (s / 3) ** 2) / (1 + 1.6 * s / 9 + (s / 9) ** 2),
        ),
    ]
    for element, ref in cases:
        got = Controller((element,)).at_omega(w)
        np.testing.assert_allclose(got, ref, rtol=1e-13, err_msg=repr(element))


def test_zpk_and_ss_agree_with_factored_evaluation():
    c = rich_controller()
    w = np.geomspace(1e-3, 1e4, 200)
    g = c.at_omega(w)
    zpk = c.to_zpk()
    np.testing.assert_allclose(np.squeeze(zpk(1j * w)), g, rtol=1e-10)
    ss = c.to_ss()
    np.testing.assert_allclose(np.squeeze(ss(1j * w)), g, rtol=1e-9)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(ss.A)), np.sort_complex(c.poles),
                               rtol=1e-9, atol=1e-9)
    # gain in the control.zpk convention
    ref = control.zpk(c.zeros, c.poles, c.gain)
    np.testing.assert_allclose(np.squeeze(ref(1j * w)), g, rtol=1e-10)
    assert c.pole_excess == 3  # 9 poles, 6 zeros
    assert c.high_frequency_gain == pytest.approx(abs(c.gain))


def test_from_zpk_round_trip_and_structure():
    z = [-1.0, -2.0 + 3.0j, -2.0 - 3.0j, 0.0]
    p = [0.0, 0.0, -5.0, -1.0 + 1.0j, -1.0 - 1.0j, -30.0]
    c = Controller.from_zpk(z, p, 7.5)
    kinds = sorted(type(e).__name__ for e in c.elements)
    assert kinds == sorted(
        ["Gain", "Differentiator", "RealZero", "ComplexZero", "Integrator", "RealPole", "RealPole",
         "ComplexPole"]
    )
    np.testing.assert_allclose(np.sort_complex(c.zeros), np.sort_complex(z), atol=1e-12)
    np.testing.assert_allclose(np.sort_complex(c.poles), np.sort_complex(p), atol=1e-12)
    assert c.gain == pytest.approx(7.5, rel=1e-13)


def test_eq40_evaluated_to_full_precision():
    """The paper's Eq. (40) spans 10^13 in its coefficients: the factored form matches mpmath
    at 50 digits to ~1e-13 from 1e-3 to 1e9 rad/s."""
    c = Controller.from_tf(EQ40_NUM, EQ40_DEN)
    w = np.geomspace(1e-3, 1e9, 25)
    mp.mp.dps = 50
    num = [mp.mpf(x) for x in EQ40_NUM]
    den = [mp.mpf(x) for x in EQ40_DEN]
    ref = np.array([complex(mp.polyval(num, 1j * mp.mpf(x)) / mp.polyval(den, 1j * mp.mpf(x))) for x in w])
    np.testing.assert_allclose(c.at_omega(w), ref, rtol=1e-12)
    np.testing.assert_allclose(np.squeeze(c.to_zpk()(1j * w)), ref, rtol=1e-12)
    # state space: exact poles; the response is limited by the 1e11 ratio of high- to
    # low-frequency gain (an inherent eps * 1e11 cancellation of the feedthrough)
    ss = c.to_ss()
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(ss.A).real), np.sort(np.roots(EQ40_DEN).real), rtol=1e-10)
    got = np.squeeze(ss(1j * w))
    floor = np.finfo(float).eps * abs(ss.D[0, 0]) / np.abs(ref)  # cancellation floor
    assert np.all(np.abs(got - ref) / np.abs(ref) <= 100 * floor + 1e-14)
    assert np.max(np.abs(got - ref) / np.abs(ref)) < 1e-4
    # from a python-control object as well
    c2 = Controller.from_tf(control.tf(EQ40_NUM, EQ40_DEN), None)
    np.testing.assert_allclose(c2.at_omega(w), ref, rtol=1e-12)


def test_editing_returns_new_controllers():
    c = Controller((Gain(2.0), RealPole(10.0)))
    c2 = c.add(RealZero(1.0))
    assert len(c.elements) == 2 and len(c2.elements) == 3
    c3 = c2.replace(1, RealPole(20.0))
    assert c3.elements[1] == RealPole(20.0) and c2.elements[1] == RealPole(10.0)
    c4 = c3.remove(0)
    assert all(not isinstance(e, Gain) for e in c4.elements)
    with pytest.raises(IndexError):
        c.remove(5)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: RealPole(0.0), "RealPole.omega"),
        (lambda: RealZero(float("nan")), "RealZero.omega"),
        (lambda: ComplexPole(5.0, 1.5), "ComplexPole.zeta"),
        (lambda: ComplexZero(-5.0, 0.5), "ComplexZero.omega_n"),
        (lambda: Integrator(0), "Integrator.count"),
        (lambda: Gain(0.0), "Gain.k"),
        (lambda: LeadLag(1.0, -2.0), "LeadLag.omega_pole"),
        (lambda: Controller((RealZero(1.0),)).to_ss(), "improper"),
        (lambda: Controller.from_tf([1, 2], [0, 0]), "den"),
    ],
)
def test_bad_input_raises_value_error(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_type_errors():
    with pytest.raises(TypeError, match="elements"):
        Controller((1.0,))
    with pytest.raises(TypeError, match="Gain.k"):
        Gain("big")


# ------------------------------------------------------------------------------------------
# nominal stability
# ------------------------------------------------------------------------------------------
def _random_cases():
    rng = np.random.default_rng(3)
    plants = [control.tf([5.0], [1, 6, 20]), control.tf([1.0, 2.0], [1, 3, 3, 1]),
              control.tf([1.0], [1.0, -1.0])]
    for i in range(12):
        p = plants[i % 3]
        els = [Gain(float(10 ** rng.uniform(-1, 2))), RealZero(float(10 ** rng.uniform(-1, 1))),
               RealPole(float(10 ** rng.uniform(0, 2))), ComplexPole(float(10 ** rng.uniform(0, 1.5)), 0.3)]
        if i % 2:
            els.append(Integrator())
        yield Controller(tuple(els)), p, int(i % 3 == 2)


def test_stability_poles_match_python_control_and_nyquist():
    n_stable = n_unstable = 0
    for c, p, p_rhp in _random_cases():
        rep = closed_loop_stability(p, c)
        ref = control.feedback(c.to_zpk() * p, 1).poles()
        np.testing.assert_allclose(np.sort_complex(rep.poles[:, 0]), np.sort_complex(ref), rtol=1e-6, atol=1e-8)
        assert rep.family_stable == bool(np.all(ref.real < 0))
        nyq = closed_loop_stability(lambda w, p=p: np.squeeze(p(1j * w)), c, plant_unstable_poles=p_rhp)
        assert nyq.method == "nyquist"
        assert nyq.family_stable == rep.family_stable
        assert nyq.unstable[0] == int(np.sum(ref.real > 0))
        n_stable += rep.family_stable
        n_unstable += not rep.family_stable
    assert n_stable >= 2 and n_unstable >= 2  # both outcomes exercised


# ------------------------------------------------------------------------------------------
# QFT toolbox Example 1: P = k/((s+a)(s+b)), k in [1,10], a in [1,5], b in [20,30]
# specs: |L/(1+L)| <= 1.2 at all frequencies,
#        |1/(1+L)| <= |0.02 (s^3+64 s^2+748 s+2400)/(s^2+14.4 s+169)| for omega <= 10
# ------------------------------------------------------------------------------------------
OMEGA = np.unique(np.r_[np.geomspace(0.1, 10, 25), np.geomspace(10, 1000, 25)])
PHASES = np.arange(-360.0, 0.1, 2.0)
P0 = control.tf([1.0], [1.0, 21.0, 20.0])  # k=1, a=1, b=20


def disturbance_weight(w):
    s = 1j * np.asarray(w, float)
    return np.abs(0.02 * (s**3 + 64 * s**2 + 748 * s + 2400) / (s**2 + 14.4 * s + 169))


def example1_members(k, a, b, w):
    s = 1j * np.asarray(w)[None, :]
    return k[:, None] / ((s + a[:, None]) * (s + b[:, None]))


@pytest.fixture(scope="module")
def example1_bounds():
    g = np.meshgrid(np.linspace(1, 10, 5), np.linspace(1, 5, 5), np.linspace(20, 30, 5), indexing="ij")
    k, a, b = (x.ravel() for x in g)
    tpl = example1_members(k, a, b, OMEGA)
    nom = np.squeeze(P0(1j * OMEGA))
    out = []
    for i, w in enumerate(OMEGA):
        out.append(qft_bound(tpl[:, i], nom[i], "stability", 1.2, PHASES).with_omega(w))
        if w <= 10:
            out.append(qft_bound(tpl[:, i], nom[i], "output_disturbance", float(disturbance_weight(w)),
                                PHASES).with_omega(w))
    return out


def family_closed_loop_poles(controller, k, a, b):
    """Closed-loop poles of every member, batched: companion form of each plant in series with
    the controller's state space, unity negative feedback."""
    ag, bg, cg, dg = well_scaled_realisation(controller)
    n = k.size
    ng = ag.shape[0]
    ap = np.zeros((n, 2, 2))
    ap[:, 0, 0], ap[:, 0, 1], ap[:, 1, 0] = -(a + b), -a * b, 1.0
    bp = np.array([1.0, 0.0])
    cp = np.zeros((n, 2))
    cp[:, 1] = k
    a_cl = np.zeros((n, ng + 2, ng + 2))
    a_cl[:, :ng, :ng] = ag
    a_cl[:, ng:, :ng] = bp[None, :, None] * cg[None, :, :]
    a_cl[:, ng:, ng:] = ap
    # u_g = -y = -cp x_p: controller input couples to the plant output
    a_cl[:, :ng, ng:] = -bg[None, :, :] * cp[:, None, :]
    a_cl[:, ng:, ng:] -= bp[None, :, None] * dg[0, 0] * cp[:, None, :]
    return np.linalg.eigvals(a_cl)


def brute_force_example1(controller, n=3000, seed=1):
    """Worst |T| over all frequencies, worst |S|/W over omega <= 10, worst closed-loop pole."""
    rng = np.random.default_rng(seed)
    k = np.r_[rng.uniform(1, 10, n), [1, 10] * 4]
    a = np.r_[rng.uniform(1, 5, n), [1, 1, 5, 5] * 2]
    b = np.r_[rng.uniform(20, 30, n), [20] * 4 + [30] * 4]
    w = np.geomspace(0.01, 1e4, 1500)
    loop = example1_members(k, a, b, w) * controller.at_omega(w)[None, :]
    t = np.abs(loop / (1 + loop))
    s = np.abs(1 / (1 + loop))
    low = w <= 10
    poles = family_closed_loop_poles(controller, k, a, b)
    return t.max(), (s[:, low] / disturbance_weight(w[low])).max(), poles.real.max()


def test_bound_margins_agree_with_bound_allows(example1_bounds):
    """The signed margins used by the optimiser: > 0 exactly where Bound.allows says so (at
    random off-grid phases), and moving a point by less than its margin keeps the verdict."""
    b = example1_bounds[-1]  # the 1000 rad/s stability bound
    rng = np.random.default_rng(0)
    ph = rng.uniform(-360, 0, 4000)
    mag = rng.uniform(-40, 20, 4000)
    loop = 10 ** (mag / 20) * np.exp(1j * np.radians(ph))
    m = bound_margins([b], loop[:, None])[:, 0]
    allowed = b.allows(ph, mag)
    assert np.all(allowed[m > 1e-9]) and not np.any(allowed[m < -1e-9])
    assert 0.1 < allowed.mean() < 0.99
    # on grid phases: mag +- 0.99*|margin| keeps the verdict
    gp = rng.choice(PHASES[:-1], 2000)
    gm = rng.uniform(-40, 20, 2000)
    mm = bound_margins([b], (10 ** (gm / 20) * np.exp(1j * np.radians(gp)))[:, None])[:, 0]
    for sign in (-1.0, 1.0):
        moved = gm + sign * 0.99 * np.abs(mm)
        assert np.array_equal(b.allows(gp, moved), b.allows(gp, gm))


def test_example1_automatic_design_meets_every_spec(example1_bounds):
    res = shape_loop(example1_bounds, P0, default_structure(0.1, 1000, n_poles=1, n_zeros=1, integrator=False))
    assert res.feasible and res.stable, res.message
    assert res.blocking == ()
    assert np.all(res.margins_db > 0)
    assert res.active  # the design sits on its bounds (least cost)
    t_max, s_ratio, pole = brute_force_example1(res.controller)
    assert t_max <= 1.2
    assert s_ratio <= 1.0
    assert pole < 0
    # least cost: cheaper than the toolbox's hand design 379 (s/42+1)/(s/247+1), which also
    # meets these bounds
    hand = Controller((Gain(379.0), RealZero(42.0), RealPole(247.0)))
    assert res.cost < feedback_cost(hand, OMEGA[-1])
    assert res.cost == pytest.approx(feedback_cost(res.controller, OMEGA[-1]))
    # deterministic
    again = shape_loop(example1_bounds, P0, default_structure(0.1, 1000, n_poles=1, n_zeros=1, integrator=False))
    assert again.controller == res.controller


def test_example1_with_integrator_structure(example1_bounds):
    res = shape_loop(example1_bounds, P0, default_structure(0.1, 1000, n_poles=2, n_zeros=2, integrator=True))
    assert res.feasible, res.message
    assert any(isinstance(e, Integrator) for e in res.controller.elements)
    t_max, s_ratio, pole = brute_force_example1(res.controller)
    assert t_max <= 1.2 and s_ratio <= 1.0 and pole < 0


def test_hand_seed_is_refined_and_callable_plant_uses_nyquist(example1_bounds):
    hand = Controller((Gain(379.0), RealZero(42.0), RealPole(247.0)))
    res = shape_loop(example1_bounds, lambda w: np.squeeze(P0(1j * w)), hand, use_lp=False, n_starts=2)
    assert res.feasible, res.message
    assert res.cost <= feedback_cost(hand, OMEGA[-1])
    assert [type(e) for e in res.controller.elements] == [Gain, RealZero, RealPole]
    t_max, s_ratio, pole = brute_force_example1(res.controller)
    assert t_max <= 1.2 and s_ratio <= 1.0 and pole < 0
    # a fixed element stays put
    fixed = shape_loop(example1_bounds, P0, hand, fixed=(2,), use_lp=False, n_starts=1)
    assert fixed.controller.elements[2] == RealPole(247.0)


def test_structure_too_poor_reports_blocking_frequencies(example1_bounds):
    res = shape_loop(example1_bounds, P0, Controller((Gain(1.0), RealPole(100.0))))
    assert not res.feasible
    assert res.blocking
    assert "infeasible" in res.message and "rad/s" in res.message
    # every reported blocking frequency really is violated by the returned controller
    by_omega = {float(b.omega): b for b in example1_bounds}
    for w, spec, margin in res.blocking:
        if "(extended)" in spec:
            continue
        loop = complex(np.squeeze(P0(1j * w)) * res.controller.at_omega(w))
        allowed = [b.allows(np.degrees(np.angle(loop)), 20 * np.log10(abs(loop)))
                   for b in example1_bounds if float(b.omega) == w and b.spec == spec]
        assert allowed and not all(allowed), (w, spec, margin)
        assert w in by_omega


def test_contradictory_specs_give_a_report_not_an_exception(example1_bounds):
    # |1/(1+L)| <= 0.4 and |L/(1+L)| <= 0.4 cannot hold together (|S| + |T| >= 1)
    w = 2.0
    tpl = example1_members(np.array([1.0, 10.0]), np.array([1.0, 5.0]), np.array([20.0, 30.0]), [w])[:, 0]
    nom = complex(np.squeeze(P0(1j * w)))
    bad = [qft_bound(tpl, nom, "stability", 0.4, PHASES).with_omega(w),
           qft_bound(tpl, nom, "output_disturbance", 0.4, PHASES).with_omega(w)]
    res = shape_loop(list(example1_bounds) + bad, P0,
                     default_structure(0.1, 1000, n_poles=1, n_zeros=1, integrator=False), n_starts=1)
    assert not res.feasible
    assert any(b[0] == w and b[2] == -math.inf for b in res.blocking)
    assert "no loop value satisfies the bound at omega = 2" in res.message


def test_shape_loop_input_validation(example1_bounds):
    with pytest.raises(ValueError, match="at least one Bound"):
        shape_loop([], P0)
    unlabelled = qft_bound(np.array([1.0 + 0j, 2.0]), 1.0 + 0j, "stability", 1.2, PHASES)
    with pytest.raises(ValueError, match="with_omega"):
        shape_loop([unlabelled], P0)
    with pytest.raises(TypeError, match="structure"):
        shape_loop(example1_bounds, P0, structure="lead")
    with pytest.raises(TypeError, match="plant"):
        shape_loop(example1_bounds, "P0")
    with pytest.raises(ValueError, match="sector_deg"):
        shape_loop(example1_bounds, P0, sector_deg=120.0)
    with pytest.raises(ValueError, match="n_starts"):
        shape_loop(example1_bounds, P0, n_starts=0)
    with pytest.raises(ValueError, match="margin_db"):
        shape_loop(example1_bounds, P0, margin_db=-1.0)
    with pytest.raises(ValueError, match="fixed"):
        shape_loop(example1_bounds, P0, Controller((Gain(1.0),)), fixed=(3,))


def test_feedback_cost_against_the_analytic_integral():
    g, p, w_l = 3.0, 50.0, 10.0
    ref = g * math.sqrt(p * (math.atan(1e4 * w_l / p) - math.atan(w_l / p)) / w_l)
    assert feedback_cost(Controller((Gain(g), RealPole(p))), w_l) == pytest.approx(ref, rel=1e-3)
    assert feedback_cost(Controller((Gain(g),)), w_l) == pytest.approx(g * math.sqrt(1e4 - 1), rel=1e-9)
    with pytest.raises(ValueError, match="omega_last"):
        feedback_cost(Controller((Gain(g),)), 0.0)


def test_lp_first_cut_alone_keeps_the_bounds_and_lowers_the_gain(example1_bounds):
    """LP only (no refinement): every accepted LP step keeps the nominal loop stable, and on
    Example 1 it turns the gain-scanned seed into a bound-satisfying design with a lower
    high-frequency gain."""
    seed = default_structure(0.1, 1000, n_poles=1, n_zeros=1, integrator=False)
    res = shape_loop(example1_bounds, P0, seed, refine=False)
    stages = [h[0] for h in res.history]
    assert stages == ["seed", "lp"]
    (_, seed_cost, seed_margin), (_, lp_cost, lp_margin) = res.history
    assert seed_margin > 0.05  # the gain scan already meets the bounds here ...
    assert lp_margin >= 0.05 - 1e-9  # ... and the LP keeps them
    assert lp_cost < 0.5 * seed_cost  # while cutting the cost of feedback
    assert res.feasible, res.message
    t_max, s_ratio, pole = brute_force_example1(res.controller)
    assert pole < 0


def test_nyquist_on_an_irrational_plant_matches_the_analytic_critical_gain():
    """P0 = exp(-s tau)/(s + 1) with G = K: stable iff K < sqrt(1 + w180^2), where
    w180 tau + atan(w180) = pi (phase crossover)."""
    import scipy.optimize

    tau = 0.5
    w180 = scipy.optimize.brentq(lambda w: w * tau + math.atan(w) - math.pi, 0.1, 100.0)
    k_crit = math.sqrt(1 + w180**2)

    def plant(w):
        return np.exp(-1j * w * tau) / (1j * w + 1)

    for factor, stable in ((0.97, True), (1.03, False)):
        rep = closed_loop_stability(plant, Controller((Gain(factor * k_crit), RealPole(1e4))))
        assert rep.family_stable is stable
        assert rep.method == "nyquist"
    # with an integrator: the indentation around s = 0 is counted
    rep = closed_loop_stability(plant, Controller((Gain(0.2), Integrator())))
    assert rep.family_stable
    rep = closed_loop_stability(plant, Controller((Gain(20.0), Integrator())))
    assert not rep.family_stable


# The automatic actuator design (trilayer.runtime.paper.actuator_control.automatic_design of
# problem(n_random=20)) as zpk input data: zeros from -0.7 +- 24.9j to -1.3e4, poles from 0 to
# -1.2e6, gain 6.8e14.
ACTUATOR_G_ZPK = ([-6.0, -0.7005609931445046 + 24.891243918009362j, -0.7005609931445046 - 24.891243918009362j,
                   -309.7627625593936, -13389.305301843915],
                  [0.0, -138.73678673974354, -2776.562086465418, -1194880.3505784515, -526075.6487859305,
                   -702797.0212805722],
                  678959061149820.2)


@pytest.mark.parametrize("n_terms", [3, 8])
def test_stiff_actuator_loop_is_stable_by_poles_as_by_nyquist_and_exact_eigenvalues(n_terms):
    """The actuator with the n-term series stand-in of its admittance and the automatic design.

    The loop assembled from the Bode-gain realisation (entries to 1e20) gave slow poles at +5.9
    (3 terms) and +3.8 1/s (8 terms).  References: the Nyquist count on the same plant's
    frequency response, and the closed-loop eigenvalues in 40-digit arithmetic (mpmath) of the
    loop built from G's equilibrated zpk cascade (each entry exact to rounding)."""
    from trilayer.runtime.model import admittance, params, plant
    from trilayer.runtime import qft as sim

    p = params.paper()
    P = plant.actuator(p, tip_mass=0.0, admittance=admittance.series(p, n_terms), units="mm").to_statespace()
    G = Controller.from_zpk(*ACTUATOR_G_ZPK)
    rep = closed_loop_stability(P, G)
    assert rep.method == "poles" and rep.family_stable and rep.unstable[0] == 0
    nyq = closed_loop_stability(lambda w: np.squeeze(P(1j * w)), G)
    assert nyq.family_stable and nyq.unstable[0] == 0
    a = sim.closed_loop_family(P, G).a[..., 0]
    mp.mp.dps = 40
    try:
        exact = np.array([complex(e) for e in mp.eig(mp.matrix(a.tolist()), left=False, right=False)])
    finally:
        mp.mp.dps = 15
    poles = rep.poles[:, 0]
    assert poles.shape == exact.shape
    # the verdict: the exact eigenvalues are all stable, the slowest by a margin of > 4 1/s
    assert exact.real.max() < -4.0 and poles.real.max() < -4.0
    # every double-precision pole within the first-order perturbation bound of an exact one:
    # kappa_i eps ||A||_2 (kappa_i = 1 / |y_i^H x_i| for unit left/right eigenvectors of the
    # balanced matrix, the one LAPACK's eig works on), not a fixed tolerance, which would state
    # one CPU's rounding. With G in the cascade form the slow poles had kappa ~ 1e10 (about
    # -5.9 1/s computed as -5.5 on one machine, within 5 % on another); closed_loop_family's
    # parallel form has kappa ~ 1e6 there (bound 1.3e-3, measured error 3e-5)
    ab, _ = scipy.linalg.matrix_balance(a)
    w, vl, vr = scipy.linalg.eig(ab, left=True, right=True)
    kappa = 1.0 / np.abs(np.sum(vl.conj() * vr, axis=0))
    bound = kappa * np.finfo(float).eps * np.linalg.norm(ab, 2)
    near = np.abs(poles[:, None] - w[None, :]).argmin(axis=1)  # each package pole's LAPACK twin
    dist = np.abs(poles[:, None] - exact[None, :]).min(axis=1)
    assert np.all(dist <= bound[near] + 1e-12 * np.abs(poles))
    # and the well-conditioned ones are accurate: those with a bound below 1e-6 relative
    good = bound[near] < 1e-6 * np.abs(poles)
    assert good.sum() >= poles.size // 2 and np.all(dist[good] <= 1e-6 * np.abs(poles[good]))


# ------------------------------------------------------------------------------------------
# a "feasible" verdict is a guarantee (issue "QFT for any plant")
# ------------------------------------------------------------------------------------------
def _five_line_case():
    """P = k / (s (s + 1)), k in [1, 2], |T| <= 1.2 bounds at omega = 1 and 10."""
    from trilayer.runtime import qft

    w = np.array([1.0, 10.0])
    ks = np.linspace(1.0, 2.0, 11)
    tpl = ks[:, None] / (1j * w[None, :] * (1j * w[None, :] + 1.0))
    p0 = control.tf([1.0], [1.0, 1.0, 0.0])
    spec = qft.robust_stability(1.2)
    return qft.bounds(tpl, p0, [spec], w, np.arange(-360.0, 0.1, 2.0)), p0, spec


def _nominal_peak(p0, controller):
    """Brute force: max |T0| on 200 001 log-spaced points plus 4001 around the peak."""
    w = np.geomspace(1e-3, 1e9, 200001)
    loop = np.squeeze(p0(1j * w)) * controller.at_omega(w)
    t = np.abs(loop / (1.0 + loop))
    w0 = w[np.argmax(t)]
    w2 = w0 * np.linspace(0.99, 1.01, 4001)
    loop2 = np.squeeze(p0(1j * w2)) * controller.at_omega(w2)
    return max(t.max(), np.abs(loop2 / (1.0 + loop2)).max())


def test_five_line_case_feasible_means_the_nominal_peak_holds():
    """Seed G = 1e8: it meets both bounds, but its nominal |T| peaks at ~9083 near 1e4 rad/s
    (reported feasible before the dense checks). With the spec given, feasible must mean
    max |T0| <= 1.2 on a dense grid (brute force and python-control poles)."""
    bset, p0, spec = _five_line_case()
    seed = Controller((Gain(1e8),))
    assert _nominal_peak(p0, seed) > 1000
    res = shape_loop(bset, p0, seed, specs=[spec])
    assert res.feasible == (_nominal_peak(p0, res.controller) <= 1.2), res.message
    # the result says where it was verified: the design frequencies, the dense tail to 1e6 times
    # the last one, and the nominal |T| grid (thousands of frequencies)
    v = res.verified_omega
    assert np.all(np.isin(res.omega, v)) and v.max() >= 1e6 * 10.0 * (1 - 1e-9) and v.size > 1000
    assert np.all(np.diff(v) > 0)
    if res.feasible:
        assert f"verified at {v.size} frequencies" in res.message
    if res.feasible:
        poles = control.feedback(control.zpk(res.controller.zeros, res.controller.poles,
                                             res.controller.gain) * p0, 1).poles()
        assert np.all(poles.real < 0)
    else:
        assert "infeasible" in res.message


def test_five_line_case_with_the_default_structure_is_feasible_and_meets_the_peak():
    """The same case from shape_loop's default (plant-aware) structure: a type-1 plant gets no
    integrator, and the design is feasible with max |T0| <= 1.2 (brute force)."""
    bset, p0, spec = _five_line_case()
    res = shape_loop(bset, p0, specs=[spec])
    assert not any(isinstance(e, Integrator) for e in res.controller.elements)
    assert res.feasible, res.message
    assert _nominal_peak(p0, res.controller) <= 1.2


def test_five_line_case_without_specs_checks_the_high_frequency_bound():
    """Without the specs only the bounds are known: the last bound is enforced densely above
    the last design frequency (the 9083 peak near 1e4 rad/s is gone) with a damping floor."""
    bset, p0, _ = _five_line_case()
    res = shape_loop(bset, p0, Controller((Gain(1e8),)))
    w = np.geomspace(10.0, 1e9, 100001)
    loop = np.squeeze(p0(1j * w)) * res.controller.at_omega(w)
    if res.feasible:
        assert np.abs(loop / (1 + loop)).max() <= 1.2
        poles = control.feedback(control.zpk(res.controller.zeros, res.controller.poles,
                                             res.controller.gain) * p0, 1).poles()
        assert np.all(-poles.real >= 1e-3 * np.abs(poles))


def test_never_worse_than_the_seed(example1_bounds):
    """A seed that already meets every bound is kept unless something better is found."""
    hand = Controller((Gain(379.0), RealZero(42.0), RealPole(247.0)))
    res = shape_loop(example1_bounds, P0, hand, use_lp=False, refine=False, margin_db=0.0)
    assert res.controller == hand and res.feasible
    res = shape_loop(example1_bounds, P0, hand, use_lp=False, maxiter=5, n_starts=1, margin_db=0.0)
    assert res.cost <= feedback_cost(hand, OMEGA[-1]) * (1 + 1e-12)


def test_shape_loop_argument_checks(example1_bounds):
    with pytest.raises(ValueError, match="n_starts must be at most"):
        shape_loop(example1_bounds, P0, n_starts=10**9)
    for bad in (0, -3):
        with pytest.raises(ValueError, match="maxiter"):
            shape_loop(example1_bounds, P0, maxiter=bad)
    with pytest.raises(ValueError, match="maxiter"):
        shape_loop(example1_bounds, P0, maxiter=True)
    with pytest.raises(ValueError, match="min_damping"):
        shape_loop(example1_bounds, P0, min_damping=1.5)
    with pytest.raises(ValueError, match="plant must be a continuous-time"):
        shape_loop(example1_bounds, control.tf([1.0], [1.0, -0.5], 0.1))


def test_iteration_adds_the_frequencies_of_unstable_members_poles():
    """P = 20/(s+1)^3 with G = 1 is unstable: 1 + P = 0 at s = -1 + 20^(1/3) e^(+-j pi/3), whose
    |Im| = 20^(1/3) sin(60 deg) is where the member's Nyquist curve passes -1 on the wrong side;
    the design iteration adds that frequency (and ShapingRounds.passed needs every member stable)."""
    import control as _control

    from trilayer.runtime.qft import Controller as _Controller, closed_loop_stability
    from trilayer.runtime.qft.iteration import _unstable_frequencies

    plants = [_control.tf([k], [1.0, 3.0, 3.0, 1.0]) for k in (1.0, 20.0)]
    stab = closed_loop_stability(plants, _Controller.from_tf([1.0], [1.0]))
    assert not stab.family_stable
    w = _unstable_frequencies(stab)
    assert w.size == 2 and np.allclose(w, 20.0 ** (1 / 3) * np.sin(np.pi / 3), rtol=1e-9)
    assert _unstable_frequencies(closed_loop_stability(plants[:1], _Controller.from_tf([1.0], [1.0]))).size == 0


def test_damping_floor_is_the_plants_lightest_modal_damping():
    """merit.damping_floor against the pole formula p = wn (-zeta +- j sqrt(1 - zeta^2)), and
    the refinement's search box: no free complex element below it."""
    from trilayer.runtime.qft import ComplexZero as _CZ, Controller as _Controller, Gain as _Gain
    from trilayer.runtime.qft.merit import ZETA_MIN, ParametricController, damping_floor

    def pair(wn, z):
        p = wn * (-z + 1j * math.sqrt(1 - z * z))
        return [p, p.conjugate()]

    poles = np.array(pair(89.0, 0.03) + pair(559.0, 0.021) + pair(3.0, 0.5) + [-2.0, 0.0])
    assert damping_floor(poles) == pytest.approx(0.021, rel=1e-12)
    assert damping_floor(np.array(pair(10.0, 0.001))) == ZETA_MIN        # never below ZETA_MIN
    assert damping_floor(np.array(pair(10.0, 0.5) + [-1.0])) == ZETA_MIN  # nothing lightly damped
    assert damping_floor(None) == ZETA_MIN                                # frequency-response plant
    par = ParametricController(_Controller((_Gain(1.0), _CZ(30.0, 0.2))), (), (1.0, 100.0), zeta_min=0.03)
    zeta_lo = 1.0 / (1.0 + math.exp(-par.lower[2]))
    assert zeta_lo == pytest.approx(0.03, rel=1e-12)
    assert par.build(np.array([0.0, math.log(30.0), -50.0])).elements[1].zeta == pytest.approx(0.03, rel=1e-9)
    with pytest.raises(ValueError, match="zeta_min"):
        ParametricController(_Controller((_Gain(1.0),)), (), (1.0, 100.0), zeta_min=0.9)


def test_shape_loop_search_box_keeps_complex_elements_as_damped_as_the_plant_mode():
    """The refinement's box on a lightly damped plant (zeta 0.04, and a stiffer mode at 0.2):
    every free damping ratio at least 0.04, the nominal plant's lightest modal damping (a
    sharper notch hides between the design frequencies); a seed already sharper keeps its
    own value as the box edge (the seed is a legal design)."""
    from trilayer.runtime import qft
    from trilayer.runtime.qft.bound_table import BoundTable
    from trilayer.runtime.qft.shaping_problem import ShapingProblem

    z_p, w_p = 0.04, 8.0
    plant = (control.tf([w_p**2], [1.0, 2 * z_p * w_p, w_p**2]) * control.tf([1.0], [1.0, 1.0])
             * control.tf([400.0], [1.0, 8.0, 400.0]))
    omega = np.geomspace(0.3, 30.0, 9)
    points = np.array([[complex(np.squeeze((k * plant)(1j * w))) for w in omega] for k in (0.7, 1.4)])
    bset = qft.bounds(points, plant, [qft.robust_stability(1.3)], omega, np.arange(-360.0, 0.1, 5.0))
    prob = ShapingProblem(BoundTable.from_bounds(bset), plant, 0.05, float(omega[-1]))
    seed = Controller((Gain(1.0), Integrator(1), ComplexZero(6.0, 0.3), ComplexPole(50.0, 0.01), RealPole(80.0)))
    par = prob.merit_for(seed, ()).param
    zeta = lambda q: 1.0 / (1.0 + np.exp(-q))  # noqa: E731  (the elements' logit parameters)
    assert zeta(par.lower[2]) == pytest.approx(z_p, rel=1e-9)     # the free zero pair
    assert zeta(par.lower[4]) == pytest.approx(0.01, rel=1e-9)    # the sharper seed pole pair
    assert zeta(par.upper[2]) == pytest.approx(0.995, rel=1e-9)



W1, Z1 = 3.0, 0.3  # a damped mode, then a sharp one (w2, z2) above the design band


def _two_mode_plant(w2, z2):
    """The plant as a transfer function (the eigenvalue reference) and as a frequency response
    only (what the Nyquist tests see)."""
    def response(w):
        s = 1j * np.asarray(w, float)
        return W1**2 / (s * s + 2 * Z1 * W1 * s + W1**2) * w2**2 / (s * s + 2 * z2 * w2 * s + w2**2)

    tf = control.tf([W1**2], [1.0, 2 * Z1 * W1, W1**2]) * control.tf([w2**2], [1.0, 2 * z2 * w2, w2**2])
    return tf, response


def _stable_by_eigenvalues(controller, plant_tf):
    return bool(np.all(control.poles(control.feedback(controller.to_tf() * plant_tf)).real < 0))


def test_nyquist_of_a_frequency_response_plant_sees_a_mode_narrower_than_its_grid():
    """closed_loop_stability on a callable plant against the closed-loop eigenvalues of the same
    plant as a transfer function, for sharp modes (damping down to 5e-4) at four frequencies and
    loop gains across the stability boundary. Such a mode's peak lies between two points of the
    grid, which sees only its skirts, where 1 + L barely turns; the grid is refined where L itself
    changes fast (stability.fast_loop_intervals). Without that, 2 of these 192 loops, unstable,
    were counted stable."""
    checked = unstable = 0
    for w2 in (30.0, 100.0, 317.0, 1000.0):
        for z2 in (0.01, 0.003, 0.001, 0.0005):
            plant_tf, response = _two_mode_plant(w2, z2)
            for k in np.geomspace(0.01, 3.0, 12):
                g = Controller((Gain(float(k)), RealZero(5.0), RealPole(200.0)))
                expected = _stable_by_eigenvalues(g, plant_tf)
                assert closed_loop_stability(response, g).family_stable == expected, (w2, z2, k)
                checked += 1
                unstable += not expected
    assert checked == 192 and 40 < unstable < 152  # both verdicts occur


def test_nyquist_refinement_stays_bounded_on_a_delay_loop_that_never_rolls_below_the_floor():
    """A biproper plant with a delay, 0.02 (s + 10) / (s + 1) e^(-s tau), under a lead: |L| stays
    at 0.04 up to the top of the grid while the delay turns it ever faster. Its rate of change
    varies slowly from interval to interval, so the sharp-mode refinement adds few points (an
    earlier form chased the rotation to 1e5 points and 24 GB for 300 members); |L| < 1 at every
    frequency, so every member is stable (small-gain theorem)."""
    from trilayer.runtime.qft.stability import LOOP_GROWTH

    g = Controller((Gain(2.0), RealZero(1.0), RealPole(2.0)))
    taus = np.linspace(0.05, 0.2, 50)
    evaluated = []

    def family(w):
        evaluated.append(np.size(w))
        s = 1j * np.asarray(w, float)[None, :]
        return 0.02 * (s + 10.0) / (s + 1.0) * np.exp(-s * taus[:, None])

    w = np.geomspace(1e-3, 1e7, 20001)
    assert np.max(np.abs(family(w) * g.at_omega(w))) < 0.5
    evaluated.clear()
    check = closed_loop_stability(family, g)
    assert check.family_stable and check.stable.size == taus.size
    assert sum(evaluated) <= LOOP_GROWTH * 2002


def test_barrier_grid_of_a_frequency_response_plant_resolves_a_sharp_mode_around_the_start():
    """A plant known only by its frequency response gets no points across its resonances from
    nyquist_grid (it has no poles to put them at), and a mode narrower than the grid spacing is
    not seen: there the plain grid counts unstable candidates stable. merit_for refines the
    barrier grid where the start loop turns or L changes fast: then the plant values are the
    formula's at every point, every candidate the grid resolves is counted as the closed-loop
    eigenvalues say, and the merit asks the exact Nyquist test only about the others and the
    unstable ones (to grade them)."""
    from trilayer.runtime import qft
    from trilayer.runtime.qft.bound_table import BoundTable
    from trilayer.runtime.qft.barrier_grid import START_LOOP_STEP
    from trilayer.runtime.qft.merit import winding_count
    from trilayer.runtime.qft.shaping_problem import ShapingProblem

    plant_tf, response = _two_mode_plant(100.0, 0.002)
    omega = np.geomspace(0.3, 30.0, 9)
    points = np.array([k * response(omega) for k in (0.7, 1.4)])
    bset = qft.bounds(points, response(omega), [qft.robust_stability(1.3)], omega, np.arange(-360.0, 0.1, 5.0))
    prob = ShapingProblem(BoundTable.from_bounds(bset), response, 0.05, float(omega[-1]))
    # a start whose 1 + L turns by 1.8 rad between two points of the plain grid: refined below
    # START_LOOP_STEP
    sharp_turn = Controller((Gain(5.0), Integrator(1), RealZero(2.0), RealPole(60.0)))

    def turns(w, p0):
        f = 1.0 + p0 * sharp_turn.at_omega(w)
        return np.abs(np.angle(f[1:] / f[:-1])).max()

    turning = prob.merit_for(sharp_turn, ())
    assert START_LOOP_STEP == 0.5
    assert turns(prob.w_nyq, prob.p0_nyq) > 1.5 and turns(turning.w_nyq, turning.p0_nyq) <= 0.5

    seed = Controller((Gain(0.3), RealZero(5.0), RealPole(200.0)))  # near the mode's stability edge
    merit = prob.merit_for(seed, ())
    w, p0 = merit.w_nyq, merit.p0_nyq
    assert np.all(np.diff(w) > 0) and np.isin(prob.w_nyq, w).all()
    np.testing.assert_allclose(p0, response(w), rtol=1e-13)

    rng = np.random.default_rng(3)
    x = np.clip(merit.param.x0 + rng.normal(0.0, 0.1, (200, merit.param.n)), merit.param.lower, merit.param.upper)
    by_poles = np.array([_stable_by_eigenvalues(merit.param.build(xb), plant_tf) for xb in x])
    assert 0 < by_poles.sum() < by_poles.size

    def grid_count(w, p0):
        g = merit.param.response(x)[:, -w.size:]
        n_cw, resolved = winding_count(1.0 + p0 * g, merit.origin)
        return n_cw + merit.rhp == 0, resolved

    stable, resolved = grid_count(w, p0)
    assert resolved.sum() >= 40 and np.array_equal(stable[resolved], by_poles[resolved])
    calls = []
    merit.exact_unstable = lambda xb: calls.append(xb) or 1.0
    merit(x)
    assert len(calls) == np.sum(~resolved | ~stable)
    # the plain grid (prepared anew for it) counts resolved candidates wrongly
    merit.param.prepare(np.concatenate([omega, merit.cost_omega, prob.w_nyq]))
    stable0, resolved0 = grid_count(prob.w_nyq, prob.p0_nyq)
    assert np.any(resolved0 & stable0 & ~by_poles)


def test_log_midpoints_halve_flagged_intervals_and_skip_adjacent_floats():
    """stability.log_midpoints: the geometric mean of each flagged interval, none for an
    interval between adjacent floats (sqrt rounds onto an end there), so the Nyquist
    refinements never insert a point twice."""
    from trilayer.runtime.qft.stability import log_midpoints

    w = np.array([1.0, 4.0, np.nextafter(4.0, 5.0), 100.0, 400.0])
    got = log_midpoints(w, np.array([True, True, False, True]))
    np.testing.assert_allclose(got, [2.0, 200.0], rtol=1e-15)
    assert log_midpoints(w, np.zeros(4, bool)).size == 0
