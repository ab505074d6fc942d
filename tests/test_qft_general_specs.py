"""The general spec |(A + B L)/(C + D L)| <= W, tracking error, reference control effort, and
disk (multiplicative) uncertainty: exact bounds against brute force over magnitude x phase."""

import control
import numpy as np
import pytest

from trilayer.runtime import qft
from trilayer.runtime.qft import Bound, bound, bounds, general_intervals

from test_qft_bounds import example1, resonance

RNG = np.random.default_rng(11)
GRID = np.linspace(-360.0, 0.0, 73)
CASES = [(example1, 5.0), (resonance, 9.5), (resonance, 11.0)]


def _points(n=6000):
    return RNG.uniform(-360.0, 0.0, n), RNG.uniform(-40.0, 40.0, n)  # phases off the grid too


def _loops(template, nominal, phase, mag):
    return (10 ** (mag / 20) * np.exp(1j * np.deg2rad(phase)))[:, None] * template / nominal


@pytest.mark.parametrize("kind, coeffs", [("stability", (0, 1, 1, 1)), ("output_disturbance", (1, 0, 1, 1))])
def test_general_form_reproduces_the_special_kernels(kind, coeffs):
    template, nominal = resonance(9.5)
    for w in (0.7, 1.3, 3.0):
        a = bound(template, nominal, kind, w, GRID).intervals
        g = general_intervals(template, nominal, coeffs, w, GRID)
        assert a.shape == g.shape
        fin = np.isfinite(a)
        np.testing.assert_array_equal(fin, np.isfinite(g))
        assert np.max(np.abs(a[fin] - g[fin])) < 1e-10  # dB


@pytest.mark.parametrize("plant, omega", CASES)
def test_general_bound_matches_brute_force(plant, omega):
    template, nominal = plant(omega)
    n = template.size
    a = 1.0 + 0.3 * (RNG.normal(size=n) + 1j * RNG.normal(size=n))
    b = 0.4 * (RNG.normal(size=n) + 1j * RNG.normal(size=n))
    c = 1.0 + 0.3 * (RNG.normal(size=n) + 1j * RNG.normal(size=n))
    d = 1.0 + 0.3 * (RNG.normal(size=n) + 1j * RNG.normal(size=n))
    phase, mag = _points()
    lp = _loops(template, nominal, phase, mag)
    f = np.abs((a + b * lp) / (c + d * lp)).max(axis=1)
    shares = []
    for w in (0.8, 1.5, 4.0):
        spec = qft.general_spec(w, lambda om, p: a, lambda om, p: b, lambda om, p: c, lambda om, p: d)
        bd = bounds(template[:, None], np.array([nominal]), [spec], np.array([omega]), GRID).combined[0]
        clear = np.abs(f - w) > 1e-9 * w
        ok = bd.allows(phase, mag)
        np.testing.assert_array_equal(ok[clear], (f <= w)[clear])
        shares.append(ok.mean())
        # interval ends (grid phases) are where the spec is active, to 1e-10 dB
        rows, cols = np.nonzero(np.isfinite(bd.intervals[..., 0]) & (bd.intervals[..., 0] < bd.intervals[..., 1]))
        for edge in (0, 1):
            m = bd.intervals[rows, cols, edge]
            fin = np.isfinite(m)
            if not fin.any():
                continue
            lp_end = _loops(template, nominal, GRID[rows][fin], m[fin])
            f_end = np.abs((a + b * lp_end) / (c + d * lp_end)).max(axis=1)
            assert np.max(np.abs(20 * np.log10(f_end / w))) < 1e-10
    assert max(shares) > 0.05 and min(shares) < 0.95  # both verdicts exercised


@pytest.mark.parametrize("plant, omega", CASES)
def test_tracking_error_and_reference_control_effort_match_brute_force(plant, omega):
    template, nominal = plant(omega)
    F = control.tf([1.0], [0.2, 1.0])
    fv = complex(F(1j * omega))
    phase, mag = _points()
    lp = _loops(template, nominal, phase, mag)
    g = (10 ** (mag / 20) * np.exp(1j * np.deg2rad(phase)) / nominal)[:, None]
    cases = [(qft.tracking_error(1.2, prefilter=F), np.abs(1 - fv * lp / (1 + lp)).max(axis=1)),
             (qft.tracking_error(0.6), np.abs(1 / (1 + lp)).max(axis=1)),
             (qft.reference_control_effort(3.0, prefilter=F), np.abs(fv * g / (1 + lp)).max(axis=1))]
    for spec, f in cases:
        w = spec.weight(omega)
        bd = bounds(template[:, None], np.array([nominal]), [spec], np.array([omega]), GRID).combined[0]
        clear = np.abs(f - w) > 1e-9 * w
        ok = bd.allows(phase, mag)
        np.testing.assert_array_equal(ok[clear], (f <= w)[clear])
        assert 0.02 < ok.mean() < 0.98
    # F = 1: reference control effort is control effort
    same = bounds(template[:, None], np.array([nominal]), [qft.reference_control_effort(3.0)], np.array([omega]),
                  GRID).combined[0]
    ce = bound(template, nominal, "control_effort", 3.0, GRID)
    fin = np.isfinite(ce.intervals)
    assert np.max(np.abs(same.intervals[fin] - ce.intervals[fin])) < 1e-9


def _brute_one(template, nominal, kind, phase, mag):
    """max over the template of one spec's closed-loop magnitude (nominal loop given)."""
    l0 = (10 ** (mag / 20) * np.exp(1j * np.deg2rad(phase)))[:, None]
    lp = l0 * template / nominal
    num = {"stability": lp, "sensor_noise": lp, "output_disturbance": 1.0, "input_disturbance": template,
           "control_effort": l0 / nominal}[kind]
    return np.abs(num / (1 + lp)).max(axis=1)


def _disk_cloud(template, rho):
    """Each point times 1 + delta for delta on the disk boundary (180) and inside (61)."""
    delta = rho * np.concatenate([np.exp(2j * np.pi * np.arange(180) / 180),
                                  0.5 * np.exp(2j * np.pi * np.arange(60) / 60), [0.0]])
    return (template[:, None] * (1 + delta[None, :])).ravel()


@pytest.mark.parametrize("kind, weight", [("stability", 1.3), ("output_disturbance", 2.0), ("control_effort", 5.0),
                                          ("input_disturbance", 0.5), ("sensor_noise", 0.7)])
@pytest.mark.parametrize("rho", [0.1, 0.4])
def test_disk_uncertainty_bounds_against_the_sampled_disks(kind, weight, rho):
    """Allowed loops keep every sampled disk plant within the spec (exact, no tolerance beyond
    rounding); forbidden loops clear of the boundary violate it for some sampled plant."""
    template, nominal = resonance(9.5, n=20)
    cloud = _disk_cloud(template, rho)
    b = bound(template, nominal, kind, weight, GRID, disk_radius=rho)
    phase, mag = _points(2000)
    f = _brute_one(cloud, nominal, kind, phase, mag)
    ok = b.allows(phase, mag)
    assert not np.any(ok & (f > weight * (1 + 1e-9)))
    clear = np.abs(f - weight) > 1e-3 * weight  # the sampled circle can miss the worst plant by less
    assert not np.any(~ok & (f <= weight) & clear)
    assert 0.02 < ok.mean() < 0.98
    # a disk costs magnitude: the no-disk bound allows everything the disk bound allows
    plain = bound(template, nominal, kind, weight, GRID)
    assert not np.any(ok & ~plain.allows(phase, mag))


def test_disk_radius_through_bounds_general_and_tracking():
    template, nominal = example1(5.0, n=20)
    rho = 0.3
    cloud = _disk_cloud(template, rho)
    spec = qft.tracking_error(0.8)
    bd = bounds(template[:, None], np.array([nominal]), [spec, qft.robust_stability(1.4)], np.array([5.0]), GRID,
                disk_radius=[rho]).combined[0]
    phase, mag = _points(2000)
    lp = _loops(cloud, nominal, phase, mag)
    f_s, f_t = np.abs(1 / (1 + lp)).max(axis=1), np.abs(lp / (1 + lp)).max(axis=1)
    ok = bd.allows(phase, mag)
    assert not np.any(ok & ((f_s > 0.8 * (1 + 1e-9)) | (f_t > 1.4 * (1 + 1e-9))))
    clear = (np.abs(f_s - 0.8) > 1e-3) & (np.abs(f_t - 1.4) > 1e-3)
    assert not np.any(~ok & (f_s <= 0.8) & (f_t <= 1.4) & clear)
    zero = bounds(template[:, None], np.array([nominal]), [spec], np.array([5.0]), GRID, disk_radius=0.0)
    plain = bounds(template[:, None], np.array([nominal]), [spec], np.array([5.0]), GRID)
    np.testing.assert_array_equal(zero.combined[0].intervals, plain.combined[0].intervals)
    track = qft.TrackingSpec(2.0, 1.0)
    with pytest.raises(ValueError, match="disk"):
        bounds(template[:, None], np.array([nominal]), [track], np.array([5.0]), GRID, disk_radius=0.1)
    with pytest.raises(ValueError, match="disk_radius"):
        bound(template, nominal, "stability", 1.3, GRID, disk_radius=1.0)


def test_checks_of_the_general_kinds_use_the_real_prefilter():
    plants = [control.tf([k], [1.0, 1.0, 0.0]) for k in (1.0, 2.0)]
    G = qft.Controller((qft.Gain(2.0), qft.RealZero(0.5), qft.RealPole(10.0)))
    F = qft.Controller((qft.Gain(1.0), qft.RealPole(1.5)))
    w = np.logspace(-2, 2, 401)
    specs = [qft.tracking_error(0.5, (0.0, 0.3)), qft.reference_control_effort(10.0),
             qft.general_spec(2.0, 1.0, 0.5, 1.0, 1.0)]
    out = qft.check_frequency_specs(plants, G, specs, prefilter=F, omega=w, refine=False)
    p = np.array([pl(1j * w) for pl in plants])
    g, f = G.at_omega(w), F.at_omega(w)
    loop = g * p
    keep = w <= 0.3
    np.testing.assert_allclose(out[0].magnitude, np.abs(1 - f * loop / (1 + loop))[:, keep], rtol=1e-12)
    np.testing.assert_allclose(out[1].magnitude, np.abs(f * g / (1 + loop)), rtol=1e-12)
    np.testing.assert_allclose(out[2].magnitude, np.abs((1 + 0.5 * loop) / (1 + loop)), rtol=1e-12)
    res = qft.check_design(plants, G, F, specs, t=np.linspace(0.0, 20.0, 401))
    rows = {r.name: r for r in res.rows()}
    assert rows["tracking_error"].passed == bool(np.abs(1 - f * loop / (1 + loop))[:, keep].max() <= 0.5)
    with pytest.raises(ValueError, match="kind"):
        qft.GeneralSpec("nonsense", 1.0)


def test_template_with_disk_carries_its_radius_into_bounds():
    def plant(p, w):
        return p["k"][:, None] / (1j * w[None, :] * (1j * w[None, :] + p["a"][:, None]))

    omega = np.array([0.5, 2.0])
    tpl = qft.grid_template(plant, {"k": (1.0, 10.0), "a": (0.5, 2.0)}, {"k": 4, "a": 3}, omega,
                            spacing={"k": "log", "a": "linear"})
    disk = tpl.with_disk(lambda w: 0.1 + 0.05 * w)
    np.testing.assert_allclose(disk.disk_radius, [0.125, 0.2])
    specs = [qft.robust_stability(1.3), qft.output_disturbance(0.5, (0.0, 1.0))]
    a = bounds(disk, tpl.nominal, specs, omega, GRID)
    b = bounds(tpl, tpl.nominal, specs, omega, GRID, disk_radius=[0.125, 0.2])
    for x, y in zip(a.combined, b.combined):
        np.testing.assert_array_equal(x.intervals, y.intervals)
    plain = bounds(tpl, tpl.nominal, specs, omega, GRID)
    assert any(not np.array_equal(x.intervals, y.intervals) for x, y in zip(a.combined, plain.combined))
    with pytest.raises(ValueError, match="disk_radius"):
        tpl.with_disk(1.5)


@pytest.mark.parametrize("rho", [0.1, 0.3, 0.6])
def test_disk_stability_bound_ends_are_active_for_the_analytic_worst_plant(rho):
    """Independent reference: over the disk L = c (1 + delta), T = 1 - 1/(1 + L) fills a disk
    (Moebius image) with centre 1 - conj(g)/(|g|^2 - r^2) and radius r/(|g|^2 - r^2),
    g = 1 + c, r = rho |c|; so max |T| = |centre| + radius. At every finite interval end the
    worst plant of the disk sits exactly on the spec (measured: 3e-14 dB)."""
    template, nominal = resonance(9.5)
    for w in (0.8, 1.3, 3.0):
        iv = bound(template, nominal, "stability", w, GRID, disk_radius=rho).intervals
        rows, cols = np.nonzero(iv[..., 0] < iv[..., 1])
        for edge in (0, 1):
            m = iv[rows, cols, edge]
            fin = np.isfinite(m)
            if not fin.any():
                continue
            c = (10 ** (m[fin] / 20) * np.exp(1j * np.deg2rad(GRID[rows[fin]])))[:, None] * template / nominal
            g, r = 1 + c, rho * np.abs(c)
            den = np.abs(g) ** 2 - r ** 2
            t_max = np.where(den > 0, np.abs(1 - np.conj(g) / np.where(den > 0, den, 1.0))
                             + r / np.where(den > 0, den, 1.0), np.inf).max(axis=1)
            assert np.max(np.abs(20 * np.log10(t_max / w))) < 1e-10
