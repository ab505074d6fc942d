"""The tracking bound from the envelope pairs equals the bound from every ordered point pair.

:func:`qft.tracking_bound` uses only the pairs (nearest, farthest) of ``w = P0/P`` along each
phase ray (:func:`tracking_bounds._extreme_pairs`); the reference here is the O(n**2) computation over
every ordered pair, written out independently, and a brute-force spread on sampled loops.
"""

import numpy as np
import pytest

from trilayer.runtime.qft import interval_sets, tracking_bound, tracking_bounds

PHASES = np.linspace(-360.0, 0.0, 145)


def every_pair(template, nominal, delta_db, phases):
    """Allowed intervals from all n (n - 1) ordered pairs (the package's former algorithm)."""
    rel = template / nominal
    r, th = np.abs(rel), np.angle(rel)
    i, k = np.nonzero(~np.eye(rel.size, dtype=bool))
    d2 = 10.0 ** (delta_db / 10.0)
    ri, rk = r[i], r[k]
    alpha = ri * ri * rk * rk * (1.0 - d2)
    gamma = ri * ri - d2 * rk * rk
    phi = np.deg2rad(phases)[:, None]
    beta = 2.0 * ri * rk * (ri * np.cos(phi + th[k]) - d2 * rk * np.cos(phi + th[i]))
    disc = beta * beta - 4.0 * alpha * gamma
    sq = np.sqrt(np.maximum(disc, 0.0))
    qq = -0.5 * (beta + np.where(beta >= 0, sq, -sq))
    with np.errstate(divide="ignore", invalid="ignore"):
        r1, r2 = qq / alpha, gamma / qq
    hit = (disc > 0) & (qq != 0) & (np.maximum(r1, r2) > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = np.where(hit, 20 * np.log10(np.maximum(np.minimum(r1, r2), 0.0)), np.inf)
        hi = np.where(hit, 20 * np.log10(np.maximum(r1, r2)), np.inf)
    return interval_sets.allowed_from_forbidden(lo, hi)


def same_intervals(a, b):
    width = max(a.shape[1], b.shape[1])

    def pad(x):
        return np.concatenate([x, np.tile([np.inf, -np.inf], (x.shape[0], width - x.shape[1], 1))], axis=1)

    np.testing.assert_array_equal(pad(a), pad(b))


def templates(rng):
    """Random templates: discs, non-convex crescents and rings spanning more than 180 deg of
    relative phase, heavy-tailed clouds, duplicates and near-collinear lines."""
    out = []
    for trial in range(24):
        n = int(rng.integers(2, 90))
        kind = trial % 6
        if kind == 0:
            t = (1 + rng.random(n)) * np.exp(1j * rng.uniform(-0.6, 0.6, n))
        elif kind == 1:  # crescent: non-convex in the complex and the Nichols plane
            t = (1 + 0.2 * rng.random(n)) * np.exp(1j * rng.uniform(-2.6, 2.6, n))
        elif kind == 2:  # a ring around the origin: relative phases over the full circle
            t = (0.5 + rng.random(n)) * np.exp(1j * rng.uniform(-np.pi, np.pi, n))
        elif kind == 3:  # decades of magnitude
            t = np.exp(2 * rng.normal(size=n) + 1j * rng.normal(size=n))
        elif kind == 4:  # an L-shaped (non-convex) set in the log-polar plane
            x, y = rng.random(n), rng.random(n)
            x = np.where(rng.random(n) < 0.5, 0.2 * x, x)
            y = np.where(x > 0.2, 0.2 * y, y)
            t = 10 ** (2 * y) * np.exp(1j * 3.0 * x)
        else:  # repeated points and points on one ray
            base = (1 + rng.random(max(n // 2, 1))) * np.exp(1j * rng.uniform(-1, 1, max(n // 2, 1)))
            t = np.concatenate([base, base, np.linspace(1, 3, 3) * np.exp(0.3j)])
        out.append(t)
    return out


@pytest.mark.parametrize("delta_db", [0.2, 3.0, 25.0])
def test_envelope_pairs_equal_every_pair(delta_db):
    rng = np.random.default_rng(int(delta_db * 10))
    for t in templates(rng):
        nominal = t[int(rng.integers(t.size))] * (1 if rng.random() < 0.5 else 1.3 * np.exp(0.2j))
        fast = tracking_bound(t, nominal, delta_db, PHASES)
        same_intervals(fast.intervals, every_pair(t, nominal, delta_db, PHASES))


def test_large_wide_nonconvex_template_against_brute_force():
    # 1000 points on a crescent spanning 300 deg of relative phase: the spread of |T| over the
    # points, on sampled loops away from the bound's edges, decides allowed vs forbidden
    rng = np.random.default_rng(3)
    t = (1 + 0.5 * rng.random(1000)) * np.exp(1j * np.deg2rad(rng.uniform(-150, 150, 1000)))
    b = tracking_bound(t, 1.0 + 0j, 6.0, PHASES)
    reference = every_pair(t[:120], 1.0 + 0j, 6.0, PHASES)
    same_intervals(tracking_bound(t[:120], 1.0 + 0j, 6.0, PHASES).intervals, reference)
    phase = PHASES[rng.integers(0, PHASES.size, 4000)]
    mag = rng.uniform(-40, 40, 4000)
    lp = (10 ** (mag / 20) * np.exp(1j * np.deg2rad(phase)))[:, None] * t
    t_db = 20 * np.log10(np.abs(lp / (1 + lp)))
    spread = t_db.max(axis=1) - t_db.min(axis=1)
    clear = np.abs(spread - 6.0) > 1e-6
    np.testing.assert_array_equal(b.allows(phase, mag)[clear], (spread <= 6.0)[clear])


def test_envelope_pairs_are_few():
    # the reduction is what makes 1000 points cheap: a few hundred pairs per phase, not 10**6
    rng = np.random.default_rng(5)
    t = (1 + rng.random(1000)) * np.exp(1j * rng.uniform(-1, 1, 1000))
    near, far = tracking_bounds._extreme_pairs(1.0 / t, np.deg2rad(PHASES))
    assert near.shape == far.shape and near.shape[0] == PHASES.size
    assert near.shape[1] < 5000
