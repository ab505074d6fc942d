"""Templates: family sampling, phase unwrapping, Minkowski products, non-convex boundaries."""

import numpy as np
import pytest
from matplotlib.path import Path
from scipy.spatial import ConvexHull

from trilayer.runtime.qft import templates as tp
from trilayer.runtime.qft import bound, enclosure_bound
from trilayer.runtime.qft.interval import IntervalTF

RANGES = dict(k=(1.0, 10.0), a=(1.0, 5.0), b=(20.0, 30.0))
OMEGA = np.array([0.5, 2.0, 10.0, 50.0])


def example1(p, w):
    s = 1j * w[None, :]
    return p["k"][:, None] / ((s + p["a"][:, None]) * (s + p["b"][:, None]))


def test_family_constructors():
    g = tp.grid_template(example1, RANGES, dict(k=3, a=4, b=2), OMEGA)
    assert g.points.shape == (24, 4) and g.relative_phase_deg.shape == (24, 4)
    np.testing.assert_allclose(g.nominal, 5.5 / ((1j * OMEGA + 3) * (1j * OMEGA + 25)))
    np.testing.assert_allclose(np.unique(g.params["a"]), np.linspace(1, 5, 4))
    np.testing.assert_allclose(g.points, example1(g.params, OMEGA))
    r = tp.random_template(example1, RANGES, 100, OMEGA, seed=3)
    assert r.points.shape == (108, 4)  # plus 8 vertices
    r2 = tp.random_template(example1, RANGES, 100, OMEGA, seed=3)
    np.testing.assert_array_equal(r.points, r2.points)
    assert np.all((r.params["b"] >= 20) & (r.params["b"] <= 30))
    v = tp.vertex_template(example1, RANGES, OMEGA, edge_points=3)
    assert v.points.shape == (8 + 12 * 3, 4)
    # every edge point has exactly one parameter strictly inside its range
    inner = sum(((v.params[k] > lo) & (v.params[k] < hi)).astype(int) for k, (lo, hi) in RANGES.items())
    assert np.all(inner[:8] == 0) and np.all(inner[8:] == 1)
    lg = tp.grid_template(example1, RANGES, 3, OMEGA, spacing="log", nominal=dict(k=2.0, a=2.0, b=25.0))
    np.testing.assert_allclose(np.unique(lg.params["k"]), [1, np.sqrt(10), 10])
    np.testing.assert_allclose(lg.nominal, 2 / ((1j * OMEGA + 2) * (1j * OMEGA + 25)))


def test_per_parameter_spacing():
    mixed = tp.grid_template(example1, RANGES, 3, OMEGA, spacing=dict(k="log", a="linear", b="linear"))
    np.testing.assert_allclose(np.unique(mixed.params["k"]), [1, np.sqrt(10), 10])
    np.testing.assert_allclose(np.unique(mixed.params["a"]), [1, 3, 5])
    np.testing.assert_allclose(np.unique(mixed.params["b"]), [20, 25, 30])
    np.testing.assert_allclose(mixed.points, example1(mixed.params, OMEGA))
    with pytest.raises(ValueError, match="every parameter"):
        tp.grid_template(example1, RANGES, 3, OMEGA, spacing=dict(k="log"))
    with pytest.raises(ValueError, match=r"spacing\['a'\]"):
        tp.grid_template(example1, RANGES, 3, OMEGA, spacing=dict(k="log", a="cubic", b="log"))
    with pytest.raises(ValueError, match="positive"):
        tp.grid_template(example1, dict(k=(-1.0, 1.0)), 3, OMEGA, spacing=dict(k="log"))


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: tp.grid_template(example1, {}, 3, OMEGA), "ranges"),
        (lambda: tp.grid_template(example1, dict(k=(2, 1)), 3, OMEGA), "ranges"),
        (lambda: tp.grid_template(lambda p, w: np.ones((2, 2)), RANGES, 3, OMEGA), "plant must return"),
        (lambda: tp.grid_template(example1, RANGES, 0, OMEGA), "n must"),
        (lambda: tp.random_template(example1, RANGES, 10, OMEGA, nominal=dict(k=1.0)), "nominal"),
        (lambda: tp.response_template(np.ones((3, 2)), np.ones(2), [1.0, 2.0], unwrap="x"), "unwrap"),
        (lambda: tp.response_template(np.zeros((3, 2)), np.ones(2), [1.0, 2.0]), "nonzero"),
        (lambda: tp.nichols_boundary([1.0, np.nan], [1.0, 2.0]), "finite"),
        (lambda: tp.grid_template(example1, RANGES, 3, np.array([-1.0])), "omega"),
        (lambda: tp.grid_template(example1, RANGES, 3, np.array([np.nan])), "omega"),
        (lambda: tp.grid_template(example1, RANGES, "x", OMEGA), "n"),
        (lambda: tp.grid_template(example1, RANGES, dict(k=2), OMEGA), "n"),
        (lambda: tp.vertex_template(example1, RANGES, OMEGA, edge_points=1.5), "edge_points"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_product_rejects_non_templates():
    with pytest.raises(TypeError, match="a must be a Template"):
        tp.product("a", "b")


def test_phase_relative_to_nominal_across_the_branch_cut():
    # k/(s (s + a)) near -180 deg: raw angles split across +-180, the template must not
    def plant(p, w):
        s = 1j * w[None, :]
        return p["k"][:, None] * np.exp(-p["tau"][:, None] * s) / (s * (s + 1.0))

    w = np.array([3.0])
    t = tp.random_template(plant, dict(k=(1, 2), tau=(0.0, 0.25)), 200, w)
    raw = np.rad2deg(np.angle(t.points[:, 0]))
    assert np.ptp(raw) > 300  # python's wrapped phases jump
    phase, mag = t.nichols()
    assert np.ptp(phase) < 60 and np.all(phase < -150)
    np.testing.assert_allclose(np.exp(1j * np.deg2rad(phase[:, 0])) * 10 ** (mag[:, 0] / 20), t.points[:, 0])


def test_frequency_unwrap_tracks_members_through_a_resonance():
    def plant(p, w):
        s = 1j * w[None, :]
        wn, z = p["wn"][:, None], p["zeta"][:, None]
        return wn**2 / (s * s + 2 * z * wn * s + wn * wn)

    w = np.linspace(5, 15, 400)
    ranges = dict(wn=(8.0, 12.0), zeta=(0.02, 0.05))
    t_f = tp.random_template(plant, ranges, 50, w, unwrap="frequency")
    t_n = tp.random_template(plant, ranges, 50, w, unwrap="nominal")
    assert np.max(np.abs(np.diff(t_f.relative_phase_deg, axis=1))) < 45
    assert np.ptp(t_f.relative_phase_deg, axis=0).max() > 150
    assert np.all(np.abs(t_n.relative_phase_deg) <= 180)
    np.testing.assert_allclose(
        np.exp(1j * np.deg2rad(t_f.relative_phase_deg)), np.exp(1j * np.deg2rad(t_n.relative_phase_deg)), atol=1e-9
    )


def test_interval_template_uses_exact_value_set():
    itf = IntervalTF.from_intervals(num=[(1, 10)], den=[(1, 1), (21, 35), (20, 150)])
    t = tp.interval_template(itf, OMEGA, n_edge=8)
    pts, _ = itf.value_set(OMEGA, 8)
    np.testing.assert_array_equal(t.points, pts)
    np.testing.assert_allclose(t.nominal, 5.5 / ((1j * OMEGA) ** 2 + 28j * OMEGA + 85))


def test_product_is_minkowski_sum_in_nichols_coordinates():
    def motor(p, w):
        return p["k"][:, None] / (1j * w[None, :] * (1j * w[None, :] / p["p"][:, None] + 1))

    def sensor(p, w):
        return p["g"][:, None] * np.exp(-1j * w[None, :] * p["d"][:, None])

    ra, rb = dict(k=(1, 3), p=(2, 6)), dict(g=(0.5, 1.0), d=(0.0, 0.3))
    a = tp.grid_template(motor, ra, 4, OMEGA)
    b = tp.grid_template(sensor, rb, 3, OMEGA)
    ab = tp.product(a, b)
    assert ab.points.shape == (16 * 9, 4)
    pa, ma = a.nichols()
    pb, mb = b.nichols()
    pab, mab = ab.nichols()
    np.testing.assert_allclose(mab, (ma[:, None, :] + mb[None, :, :]).reshape(-1, 4))
    p0a, _ = a.nominal_nichols()
    p0b, _ = b.nominal_nichols()
    p0ab, _ = ab.nominal_nichols()
    np.testing.assert_allclose(
        pab - p0ab, (pa[:, None, :] - p0a + pb[None, :, :] - p0b).reshape(-1, 4), atol=1e-9
    )
    # the same points as the joint family evaluated directly
    joint = tp.grid_template(
        lambda p, w: motor(p, w) * sensor(p, w), {**ra, **rb}, dict(k=4, p=4, g=3, d=3), OMEGA
    )
    key = lambda z: np.sort(np.round(z, 12))  # noqa: E731
    for k in range(4):
        np.testing.assert_allclose(key(ab.points[:, k]), key(joint.points[:, k]))
    # boundary-only product: contains the boundary of the full product
    parts = tp.product(a, b, boundary=True)
    assert len(parts) == 4 and parts[0].omega.tolist() == [OMEGA[0]]
    full_phase, full_mag = ab.nichols()
    for k, part in enumerate(parts):
        ph, mg = part.nichols()
        outer = tp.nichols_boundary(full_phase[:, k], full_mag[:, k])
        hull_full = ConvexHull(np.column_stack([full_phase[:, k], full_mag[:, k]]))
        hull_part = ConvexHull(np.column_stack([ph[:, 0], mg[:, 0]]))
        assert hull_part.volume == pytest.approx(hull_full.volume, rel=1e-6)
        assert outer.size >= 3


def _crescent(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    r = np.sqrt(rng.uniform(1, 4, n))
    th = rng.uniform(0, 1.5 * np.pi, n)
    return 40 * r * np.cos(th), 10 * r * np.sin(th), 0.75 * np.pi * 3 * 400


def test_boundary_of_non_convex_cloud():
    x, y, area = _crescent()
    idx = tp.nichols_boundary(x, y)
    poly = np.column_stack([x[idx], y[idx]])
    signed = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    assert signed > 0  # counter-clockwise
    assert 0.9 * area < signed < 1.02 * area  # the notch is kept: the convex hull is 60 % larger
    assert ConvexHull(np.column_stack([x, y])).volume > 1.5 * area
    path = Path(poly)
    inside = path.contains_points(np.column_stack([x, y]), radius=1e-6) | path.contains_points(
        np.column_stack([x, y]), radius=-1e-6)
    on = np.zeros(x.size, bool)
    on[idx] = True
    assert np.mean(inside | on) > 0.999
    # convex cloud: every convex-hull vertex is a boundary vertex
    rng = np.random.default_rng(1)
    u = rng.normal(size=(500, 2))
    hull = ConvexHull(u)
    assert set(hull.vertices) <= set(tp.nichols_boundary(u[:, 0], u[:, 1]))
    # degenerate clouds
    assert set(tp.nichols_boundary([1.0, 2.0, 3.0], [5.0, 5.0, 5.0])) == {0, 2}
    assert set(tp.nichols_boundary([0.0, 1.0, 0.0], [0.0, 0.0, 1.0])) == {0, 1, 2}
    with pytest.raises(ValueError, match="alpha"):
        tp.nichols_boundary(x, y, alpha=-1.0)


def wide(p, w):
    """Integrator with gain and delay uncertainty: a template wider than the M-circle."""
    s = 1j * w[None, :]
    return p["k"][:, None] * np.exp(-p["tau"][:, None] * s) / s


@pytest.mark.parametrize(
    "family, ranges, omega, min_differ",
    [(example1, RANGES, OMEGA, 0), (wide, dict(k=(1.0, 100.0), tau=(0.0, 0.4)), np.array([10.0]), 20)],
    ids=["example1", "wide"],
)
def test_boundary_points_give_the_full_bound_unless_minus_one_is_enclosed(family, ranges, omega, min_differ):
    t = tp.random_template(family, ranges, 3000, omega, seed=5)
    phases = np.linspace(-360, 0, 181)
    rng = np.random.default_rng(2)
    phase, mag = t.nichols()
    p0_phase, p0_mag = t.nominal_nichols()
    for k in range(omega.size):
        idx = t.boundary_indices(k)
        full = bound(t.points[:, k], t.nominal[k], "stability", 1.2, phases)
        edge = bound(t.points[idx, k], t.nominal[k], "stability", 1.2, phases)
        ph = phases[rng.integers(0, phases.size, 3000)]
        mg = rng.uniform(-40, 40, 3000)
        a_full, a_edge = full.allows(ph, mg), edge.allows(ph, mg)
        assert not np.any(a_full & ~a_edge)  # fewer points never forbid more
        differ = a_edge & ~a_full
        assert differ.sum() >= min_differ
        if differ.any():
            # there the critical plant value p* = -P0/L0 lies inside the boundary polygon
            poly = Path(np.column_stack([phase[idx, k], mag[idx, k]]))
            crit_mag = p0_mag[k] - mg[differ]
            crit_phase = p0_phase[k] + 180.0 - ph[differ]
            inside = np.zeros(crit_mag.size, bool)
            for shift in range(-3, 4):
                inside |= poly.contains_points(np.column_stack([crit_phase + 360 * shift, crit_mag]), radius=1e-6)
            assert np.all(inside)
        # the enclosure bound closes that gap: boundary bound & enclosure is never more
        # permissive than the full cloud, and forbids little more (members between samples)
        safe = edge.intersect(enclosure_bound(t.points[idx, k], t.nominal[k], phases)).allows(ph, mg)
        assert not np.any(safe & ~a_full)
        assert np.mean(a_full & ~safe) < 0.01


def test_boundary_product_templates_feed_bounds():
    from trilayer.runtime.qft import specs as sp
    from trilayer.runtime.qft import bounds

    a = tp.grid_template(example1, RANGES, 3, OMEGA)
    b = tp.grid_template(lambda p, w: np.exp(-1j * w[None, :] * p["d"][:, None]), dict(d=(0.0, 0.05)), 5, OMEGA)
    parts = tp.product(a, b, boundary=True)
    full = tp.product(a, b)
    specs = [sp.robust_stability(1.3)]
    phases = np.linspace(-360, 0, 91)
    from_parts = bounds(parts, full.nominal, specs, OMEGA, phases)
    from_full = bounds(full, full.nominal, specs, OMEGA, phases)
    rng = np.random.default_rng(4)
    ph, mg = phases[rng.integers(0, 91, 2000)], rng.uniform(-30, 30, 2000)
    for k in range(OMEGA.size):
        a_parts, a_full = from_parts.combined[k].allows(ph, mg), from_full.combined[k].allows(ph, mg)
        assert not np.any(a_full & ~a_parts)  # a subset of the points never forbids more
        # at 50 rad/s the 157-degree template can enclose -1 (the M-circle fits inside it), where
        # boundary points are more permissive (see the enclosure test); below, only where a
        # sampled pair lies just outside the pairs of boundary points
        if OMEGA[k] < 50:
            assert np.mean(a_parts & ~a_full) < 0.005
