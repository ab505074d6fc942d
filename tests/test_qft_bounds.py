"""QFT bounds against brute-force evaluation of every spec over every template point."""

import importlib

import control

import numpy as np
import pytest

from trilayer.runtime.qft import MAGNITUDE_KINDS, Bound, bound, bounds, tracking_bound
from trilayer.runtime.qft import specs as qft_specs

PHASES = np.linspace(-360.0, 0.0, 181)
RNG = np.random.default_rng(42)


def example1(omega, n=150):
    """QFT toolbox Example 1: k/((s+a)(s+b)), k in [1,10], a in [1,5], b in [20,30]."""
    rng = np.random.default_rng(7)
    k, a, b = rng.uniform(1, 10, n), rng.uniform(1, 5, n), rng.uniform(20, 30, n)
    # add the 8 box vertices
    kv, av, bv = (np.array(v, float) for v in np.meshgrid([1, 10], [1, 5], [20, 30]))
    k, a, b = np.r_[k, kv.ravel()], np.r_[a, av.ravel()], np.r_[b, bv.ravel()]
    s = 1j * omega
    return k / ((s + a) * (s + b)), 5.5 / ((s + 3) * (s + 25))


def resonance(omega, n=150):
    """Uncertain lightly damped resonance: k wn^2/(s (s^2 + 2 zeta wn s + wn^2))."""
    rng = np.random.default_rng(8)
    k, wn, z = rng.uniform(0.5, 2, n), rng.uniform(8, 12, n), rng.uniform(0.02, 0.1, n)
    s = 1j * omega

    def p(k, wn, z):
        return k * wn**2 / (s * (s * s + 2 * z * wn * s + wn * wn))

    return p(k, wn, z), p(1.25, 10.0, 0.06)


def brute(template, nominal, spec, phase_deg, mag_db):
    """max over the template of the spec's closed-loop magnitude, nominal loop L0 given."""
    l0 = 10 ** (mag_db / 20) * np.exp(1j * np.deg2rad(phase_deg))
    lp = l0[..., None] * template / nominal
    g = (l0 / nominal)[..., None]
    f = {
        "stability": np.abs(lp / (1 + lp)),
        "sensor_noise": np.abs(lp / (1 + lp)),
        "output_disturbance": np.abs(1 / (1 + lp)),
        "input_disturbance": np.abs(template / (1 + lp)),
        "control_effort": np.abs(g / (1 + lp)),
    }[spec]
    return f.max(axis=-1)


CASES = [(example1, w) for w in (0.5, 5.0, 40.0)] + [(resonance, w) for w in (2.0, 9.5, 11.0, 30.0)]
WEIGHTS = {
    "stability": (0.6, 1.0, 1.3, 3.0),
    "sensor_noise": (0.1, 0.8),
    "output_disturbance": (0.3, 1.0, 2.0),
    "input_disturbance": (0.01, 0.1, 1.0),
    "control_effort": (0.5, 5.0, 50.0),
}


@pytest.mark.parametrize("plant, omega", CASES, ids=[f"{p.__name__}-{w}" for p, w in CASES])
@pytest.mark.parametrize("spec", MAGNITUDE_KINDS)
def test_bound_matches_brute_force(plant, omega, spec):
    template, nominal = plant(omega)
    n = 4000
    phase = PHASES[RNG.integers(0, PHASES.size, n)]
    mag = RNG.uniform(-60, 60, n)
    for weight in WEIGHTS[spec]:
        b = bound(template, nominal, spec, weight, PHASES)
        f = brute(template, nominal, spec, phase, mag)
        clear = np.abs(f - weight) > 1e-7 * weight  # not on the boundary itself
        np.testing.assert_array_equal(b.allows(phase, mag)[clear], (f <= weight)[clear])
        # interval ends are exact: the spec is active there
        iv = b.intervals
        ends = np.isfinite(iv)
        rows = np.nonzero(ends)[0]
        f_end = brute(template, nominal, spec, PHASES[rows], iv[ends])
        np.testing.assert_allclose(f_end, weight, rtol=1e-7)
        nxt = iv[:, 1:, 0]  # sorted, disjoint: each start after the previous end
        assert np.all(nxt[np.isfinite(nxt)] > iv[:, :-1, 1][np.isfinite(nxt)])


def test_multivalued_bound_is_kept():
    template, nominal = example1(5.0)
    b = bound(template, nominal, "stability", 1.3, PHASES)
    n_valid = np.sum(b.intervals[..., 0] < b.intervals[..., 1], axis=1)
    assert n_valid.max() >= 2  # below the M-circle and above it near -180 deg
    k = int(np.argmax(n_valid))
    iv = b.intervals[k, : n_valid[k]]
    assert iv[0, 0] == -np.inf and iv[-1, 1] == np.inf
    for (lo1, hi1), (lo2, hi2) in zip(iv[:-1], iv[1:]):
        assert hi1 < lo2
        mid = 0.5 * (hi1 + lo2)  # a forbidden gap between two allowed intervals
        assert brute(template, nominal, "stability", PHASES[k], np.array(mid)) > 1.3
        assert not b.allows(PHASES[k], mid)
        assert b.allows(PHASES[k], hi1 - 1e-6) and b.allows(PHASES[k], lo2 + 1e-6)


@pytest.mark.parametrize("plant, omega", [(example1, 2.0), (example1, 20.0), (resonance, 9.0), (resonance, 12.0)])
def test_tracking_bound_matches_brute_force(plant, omega):
    template, nominal = plant(omega, n=40)
    n = 3000
    phase = PHASES[RNG.integers(0, PHASES.size, n)]
    mag = RNG.uniform(-40, 40, n)
    l0 = 10 ** (mag / 20) * np.exp(1j * np.deg2rad(phase))
    lp = l0[:, None] * template / nominal
    t_db = 20 * np.log10(np.abs(lp / (1 + lp)))
    spread = t_db.max(axis=1) - t_db.min(axis=1)
    for delta in (0.5, 3.0, 12.0):
        b = tracking_bound(template, nominal, delta, PHASES)
        clear = np.abs(spread - delta) > 1e-7
        np.testing.assert_array_equal(b.allows(phase, mag)[clear], (spread <= delta)[clear])


def test_point_template_reproduces_m_circles():
    nichols = importlib.import_module("control.nichols")
    for m_db in (-3.0, 2.3, 6.0):
        contour = nichols.m_circles(np.array([m_db]), -359.0, -1.0)[:, 0]
        phase = np.rad2deg(np.angle(contour))
        phase = np.where(phase > 0, phase - 360, phase)
        mag = 20 * np.log10(np.abs(contour))
        keep = np.isfinite(mag) & (np.abs(mag) < 40)
        phase, mag = phase[keep], mag[keep]
        order = np.argsort(phase)
        grid, idx = np.unique(phase[order], return_index=True)
        b = bound([1.0 + 0j], 1.0, "stability", 10 ** (m_db / 20), grid)
        ends = b.intervals[..., :].reshape(grid.size, -1)
        # every contour point is an end of an allowed interval at its phase
        gap = np.min(np.abs(ends - mag[order][idx][:, None]), axis=1)
        assert np.max(gap) < 1e-6
        # and crossing it flips the verdict (where the contour's two branches are apart)
        m = mag[order][idx]
        finite = np.where(np.isfinite(ends), ends, np.nan)
        d = np.abs(finite - m[:, None])
        apart = ~np.any((d > 1e-6) & (d < 0.05), axis=1)
        assert apart.sum() > grid.size // 2
        np.testing.assert_array_equal(b.allows(grid, m + 0.01)[apart], ~b.allows(grid, m - 0.01)[apart])


def test_between_grid_rule_and_wrap():
    """The rule for a Bound built from intervals alone (no closed form to evaluate)."""
    template, nominal = example1(5.0)
    grid = np.linspace(-360, -2, 180)
    full = bound(template, nominal, "stability", 1.3, grid)
    b = Bound(full.spec, full.phases_deg, full.intervals)
    assert b.exact is None and full.exact is not None
    phase = RNG.uniform(-360, 0, 5000)
    mag = RNG.uniform(-30, 30, 5000)
    k = np.searchsorted(grid, phase)
    inner = (k > 0) & (k < grid.size)
    got = b.allows(phase, mag)
    both = b.allows(grid[np.clip(k - 1, 0, None)], mag) & b.allows(grid[np.clip(k, None, grid.size - 1)], mag)
    np.testing.assert_array_equal(got[inner], both[inner])
    # wrap-around neighbours -2 and -360 (= 0): the gap equals the grid step, so it interpolates
    top = phase > -2
    both_wrap = b.allows(-2.0, mag) & b.allows(-360.0, mag)
    np.testing.assert_array_equal(got[top], both_wrap[top])
    # periodicity of the query phase
    np.testing.assert_array_equal(b.allows(phase + 720, mag), got)
    # a partial grid claims nothing outside it (the wrap-around gap is wider than its steps)
    part = bound(template, nominal, "stability", 1.3, np.array([-200.0, -190.0, -180.0]))
    part = Bound(part.spec, part.phases_deg, part.intervals)
    assert part.allows(-185.0, -100.0) and part.allows(-180.0, -100.0)
    assert not part.allows(-100.0, -100.0) and not part.allows(-300.0, -100.0)


@pytest.mark.parametrize("plant, omega", [(resonance, 9.5), (resonance, 11.0), (example1, 5.0)])
def test_allows_is_exact_between_grid_phases(plant, omega):
    """On a coarse 10-degree grid, loop points between grid phases: allowed exactly when the
    brute force over every template point allows them (also on an intersection and in
    bounds()), while the old neighbour rule rejects valid points by several dB."""
    template, nominal = plant(omega)
    grid = np.linspace(-360.0, 0.0, 37)
    phase = RNG.uniform(-360, 0, 6000)
    mag = RNG.uniform(-40, 40, 6000)
    for spec, weight in (("stability", 1.3), ("output_disturbance", 2.0), ("control_effort", 5.0)):
        b = bound(template, nominal, spec, weight, grid)
        f = brute(template, nominal, spec, phase, mag)
        clear = np.abs(f - weight) > 1e-9 * weight
        ok = b.allows(phase, mag)
        np.testing.assert_array_equal(ok[clear], (f <= weight)[clear])
        assert np.any(ok & (f <= weight)) and np.any(~ok & (f > weight))  # both verdicts exercised
        dist = b.violation_db(phase, mag)
        np.testing.assert_array_equal(dist == 0, ok)
        # the interval ends at an off-grid phase are where the spec is active (to 1e-10 dB)
        at = np.array([-183.7, -97.3, -271.9])
        iv = b.intervals_at(at)
        rows, cols = np.nonzero(np.isfinite(iv[..., 0]) & (iv[..., 0] < iv[..., 1]))
        for edge in (0, 1):
            m = iv[rows, cols, edge]
            fin = np.isfinite(m)
            if fin.any():
                f_end = brute(template, nominal, spec, at[rows][fin], m[fin])
                assert np.max(np.abs(20 * np.log10(f_end / weight))) < 1e-10
    combined = bounds(template[:, None], np.array([nominal]), [qft_specs.robust_stability(1.3), qft_specs.output_disturbance(2.0)],
                      np.array([omega]), grid).combined[0]
    f_t = brute(template, nominal, "stability", phase, mag)
    f_s = brute(template, nominal, "output_disturbance", phase, mag)
    clear = (np.abs(f_t - 1.3) > 1e-9) & (np.abs(f_s - 2.0) > 1e-9)
    np.testing.assert_array_equal(combined.allows(phase, mag)[clear], ((f_t <= 1.3) & (f_s <= 2.0))[clear])


def test_old_neighbour_rule_rejected_valid_loops_near_a_resonance():
    """What exactness buys: the magnitudes (dB per phase) the neighbour rule rejected."""
    template, nominal = resonance(9.5)
    grid = np.linspace(-360.0, 0.0, 73)
    b = bound(template, nominal, "stability", 1.3, grid)
    rule = Bound(b.spec, b.phases_deg, b.intervals)
    phase = np.linspace(-360.0, 0.0, 3601)
    mag = np.linspace(-40.0, 40.0, 801)
    pp, mm = np.meshgrid(phase, mag, indexing="ij")
    exact, old = b.allows(pp, mm), rule.allows(pp, mm)
    lost = np.where(exact & ~old, 1.0, 0.0).sum(axis=1) * (mag[1] - mag[0])  # dB lost per phase
    assert lost.max() > 5.0  # measured 9.3 dB on a 5-degree grid


def test_intersect_and_feasible():
    template, nominal = example1(5.0)
    a = bound(template, nominal, "stability", 1.3, PHASES)
    b = bound(template, nominal, "output_disturbance", 0.3, PHASES)
    both = a.intersect(b)
    phase = PHASES[RNG.integers(0, PHASES.size, 4000)]
    mag = RNG.uniform(-60, 60, 4000)
    np.testing.assert_array_equal(both.allows(phase, mag), a.allows(phase, mag) & b.allows(phase, mag))
    assert both.feasible and both.spec == "stability & output_disturbance"
    # far-out template: a tight stability upper bound and a demanding disturbance lower bound
    high_t, high_n = example1(200.0)
    c = bound(high_t, high_n, "stability", 0.2, PHASES).intersect(
        bound(high_t, high_n, "output_disturbance", 0.01, PHASES))
    assert not c.feasible and not c.feasible_phases.any()
    with pytest.raises(ValueError, match="phase grid"):
        a.intersect(bound(template, nominal, "stability", 1.3, PHASES[1:]))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(template=[]), "template"),
        (dict(template=[1 + 1j, np.nan]), "template"),
        (dict(template=[[1 + 1j]]), "template"),
        (dict(nominal=0.0), "nominal"),
        (dict(nominal=np.inf), "nominal"),
        (dict(nominal="x"), "nominal"),
        (dict(weight="a"), "weight"),
        (dict(template=np.array(["a", "b"])), "template"),
        (dict(weight=0.0), "weight"),
        (dict(weight=-1.0), "weight"),
        (dict(spec="robustness"), "spec"),
        (dict(phases_deg=[-400.0, -100.0]), "phases_deg"),
        (dict(phases_deg=[-100.0, 10.0]), "phases_deg"),
        (dict(phases_deg=[-10.0, -100.0]), "phases_deg"),
        (dict(phases_deg=[]), "phases_deg"),
    ],
)
def test_bad_input(kwargs, match):
    args = dict(template=[1 + 1j, 2 - 1j], nominal=1 + 0j, spec="stability", weight=1.2, phases_deg=PHASES)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        bound(**args)


def test_tracking_bad_input_and_bound_validation():
    with pytest.raises(ValueError, match="delta_db"):
        tracking_bound([1 + 1j, 2 + 0j], 1.0, 0.0, PHASES)
    with pytest.raises(ValueError, match="intervals"):
        Bound("x", PHASES, np.zeros((3, 1, 2)))
    b = bound([1 + 1j], 1.0, "stability", 1.2, PHASES)
    with pytest.raises(ValueError, match="mag_db"):
        b.allows(-180.0, np.nan)


def test_bounds_over_frequencies_and_infeasibility_report():
    from trilayer.runtime.qft import specs as sp

    omegas = np.array([0.5, 5.0, 40.0, 300.0])
    cols = [example1(w, n=60) for w in omegas]
    templates = np.stack([c[0] for c in cols], axis=1)
    nominal = np.array([c[1] for c in cols])
    spec_list = [
        sp.robust_stability(1.2),
        sp.output_disturbance(lambda w: 0.02 * w, band=(0.0, 100.0)),
        sp.control_effort(1000.0, name="effort"),
        sp.TrackingSpec(control.tf([4], [1, 2, 4]), control.tf([8], [1, 6, 12, 8]), band=(0.0, 10.0)),
        sp.output_disturbance(0.05, band=(250.0, 400.0), name="hf_dist"),
    ]
    result = bounds(templates, nominal, spec_list, omegas, PHASES)
    assert result.labels == ("stability", "output_disturbance", "effort", "tracking", "hf_dist")
    assert result.per_spec[3][2] is None and result.per_spec[4][0] is None
    assert result.per_spec[0][1].omega == 5.0 and result.combined[1].omega == 5.0
    phase = PHASES[RNG.integers(0, PHASES.size, 3000)]
    mag = RNG.uniform(-40, 60, 3000)
    for k in range(omegas.size):
        expect = np.ones(phase.shape, bool)
        for j in range(len(spec_list)):
            b = result.per_spec[j][k]
            if b is not None:
                expect &= b.allows(phase, mag)
        np.testing.assert_array_equal(result.combined[k].allows(phase, mag), expect)
    # at 300 rad/s rejecting output disturbances to 0.05 needs |L0| of about 26 dB, which the
    # control-effort limit forbids: reported as a conflicting pair
    bad = [r for r in result.infeasible if r.omega == 300.0]
    assert [set(r.specs) for r in bad] == [{"effort", "hf_dist"}]
    ph, mg = np.meshgrid(PHASES, np.linspace(-80, 80, 321))
    t300, n300 = cols[3]
    both = (brute(t300, n300, "control_effort", ph, mg) <= 1000.0) & (brute(t300, n300, "output_disturbance", ph, mg) <= 0.05)
    assert not both.any()
    assert not result.combined[3].feasible and not result.feasible
    assert all(result.combined[k].feasible for k in range(3))
    with pytest.raises(ValueError, match="nominal"):
        bounds(templates, nominal[:2], spec_list, omegas, PHASES)
    with pytest.raises(ValueError, match="templates"):
        bounds(templates[:, :2], nominal, spec_list, omegas, PHASES)


@pytest.mark.parametrize("spec, weight", [("stability", 1.3), ("output_disturbance", 0.3), ("input_disturbance", 0.05)])
def test_violation_db(spec, weight):
    template, nominal = resonance(9.5)
    b = bound(template, nominal, spec, weight, PHASES)
    phase = np.r_[PHASES[RNG.integers(0, PHASES.size, 2000)], RNG.uniform(-360, 0, 2000)]
    mag = RNG.uniform(-60, 60, phase.size)
    v = b.violation_db(phase, mag)
    np.testing.assert_array_equal(v == 0, b.allows(phase, mag))
    assert np.all(v >= 0)
    # at grid phases, moving by the violation (up or down) reaches an allowed magnitude, and
    # half of it does not (it is the distance to the nearest allowed magnitude)
    on = (np.arange(phase.size) < 2000) & np.isfinite(v) & (v > 1e-6)
    step = v[on] * (1 + 1e-9) + 1e-9  # past the rounding of m + (end - m)
    up, down = b.allows(phase[on], mag[on] + step), b.allows(phase[on], mag[on] - step)
    assert np.all(up | down)
    assert not np.any(b.allows(phase[on], mag[on] + 0.5 * v[on]) | b.allows(phase[on], mag[on] - 0.5 * v[on]))
    with pytest.raises(ValueError, match="finite"):
        b.violation_db(-180.0, np.inf)


def test_enclosure_bound_of_a_square_template():
    from trilayer.runtime.qft import enclosure_bound

    # a square in relative Nichols coordinates: phase in [-20, 20] deg, magnitude in [-6, 6] dB
    side = np.linspace(-1, 1, 21)[:-1]
    ph = np.r_[20 * side, 20 + 0 * side, -20 * side, -20 + 0 * side]
    mg = np.r_[-6 + 0 * side, 6 * side, 6 + 0 * side, -6 * side]
    nominal = 0.3 * np.exp(-1j * 1.0)
    poly = nominal * 10 ** (mg / 20) * np.exp(1j * np.deg2rad(ph))
    b = enclosure_bound(poly, nominal, PHASES)
    phase = PHASES[RNG.integers(0, PHASES.size, 4000)]
    mag = RNG.uniform(-20, 20, 4000)
    inside = (np.abs(phase + 180) < 20) & (np.abs(mag) < 6)
    edge = (np.abs(np.abs(phase + 180) - 20) < 1e-9) | (np.abs(np.abs(mag) - 6) < 1e-9)
    np.testing.assert_array_equal(b.allows(phase, mag)[~edge], ~inside[~edge])
    with pytest.raises(ValueError, match="at least 3"):
        enclosure_bound(poly[:2], nominal, PHASES)


def test_bounds_tracks_large_templates_on_their_boundary():
    from trilayer.runtime.qft import specs as sp

    omegas = np.array([1.0, 8.0])
    cols = [example1(w, n=200) for w in omegas]
    templates = np.stack([c[0] for c in cols], axis=1)
    nominal = np.array([c[1] for c in cols])
    track = sp.TrackingSpec(lambda w: 1.3 / (1 + (w / 8) ** 2), lambda w: 0.9 / (1 + (w / 3) ** 2) ** 1.5)
    reduced = bounds(templates, nominal, [track], omegas, PHASES, tracking_max_points=100)
    exact = bounds(templates, nominal, [track], omegas, PHASES, tracking_max_points=10_000)
    phase = PHASES[RNG.integers(0, PHASES.size, 3000)]
    mag = RNG.uniform(-30, 40, 3000)
    for k in range(omegas.size):
        a_red, a_ex = reduced.combined[k].allows(phase, mag), exact.combined[k].allows(phase, mag)
        # the boundary forbids more than the sampled cloud only where the region it encloses
        # contains a member with L = -1 (the enclosure bound), which the samples missed
        rel = templates[:, k] / nominal[k]
        from trilayer.runtime.qft.templates import nichols_boundary
        from trilayer.runtime.qft import enclosure_bound

        idx = nichols_boundary(np.rad2deg(np.angle(rel)), 20 * np.log10(np.abs(rel)))
        enclosed = ~enclosure_bound(templates[idx, k], nominal[k], PHASES).allows(phase, mag)
        assert not np.any(a_ex & ~a_red & ~enclosed)
        assert np.mean(a_red != a_ex) < 0.01


def test_tracking_bound_of_a_wide_template_falls_back_to_every_pair():
    # a template whose relative phase runs from 60 to 300 deg (across 180 deg, as a delay's
    # does): the boundary, computed on phases wrapped to (-180, 180], is cut open there and
    # missed points that tighten the bound (it allowed loops that the pairs forbid);
    # bounds() must then use every pair, as tracking_bound does
    from trilayer.runtime import qft

    angles = np.deg2rad(np.linspace(60.0, 300.0, 60))
    radii = np.random.default_rng(0).random(120)
    template = np.concatenate([(1.0 + 0.6 * radii[:60]) * np.exp(1j * angles),
                               (0.5 + radii[60:]) * np.exp(1j * angles)])
    phases = np.arange(-360.0, 0.1, 5.0)
    spec = qft.TrackingSpec(upper=2.0, lower=1.0, band=(0.0, 10.0))
    bset = qft.bounds(template[:, None], np.array([1.0 + 0j]), [spec], np.array([1.0]), phases,
                      tracking_max_points=10)
    full = qft.tracking_bound(template, 1.0 + 0j, float(spec.delta_db(1.0)), phases)
    np.testing.assert_array_equal(bset.combined[0].intervals, full.intervals)


def test_margin_db_is_signed_and_consistent_with_allows():
    template, nominal = resonance(9.5)
    grid = np.linspace(-360.0, 0.0, 37)
    b = bound(template, nominal, "stability", 1.3, grid)
    phase, mag = RNG.uniform(-360, 0, 5000), RNG.uniform(-40, 40, 5000)
    m = b.margin_db(phase, mag)
    ok = b.allows(phase, mag)
    assert np.all(ok[m > 0]) and not np.any(ok[m < 0])
    np.testing.assert_allclose(np.where(m < 0, -m, 0.0), b.violation_db(phase, mag))
    # moving by less than the margin keeps the verdict (exact at the loop's own phase)
    for sign in (-1.0, 1.0):
        moved = mag + sign * 0.99 * np.abs(m)
        assert np.array_equal(b.allows(phase, moved)[np.isfinite(m)], ok[np.isfinite(m)])
    rule = Bound(b.spec, b.phases_deg, b.intervals)  # the grid rule: never claims more than allows
    mr = rule.margin_db(phase, mag)
    assert np.all(rule.allows(phase, mag)[mr > 0]) and not np.any(rule.allows(phase, mag)[mr < 0])
