"""The exact cantilever (derive/beam_exact -> generated/beam_exact -> runtime/model/beam_exact).

References are independent of the derivation: the textbook frequency equations solved by mpmath,
the textbook transfer functions evaluated by mpmath at 50 digits, the FEM, and statics.
"""

import math

import mpmath
import numpy as np
import pytest

from trilayer.runtime.model import beam_exact as be
from trilayer.runtime.model import fem, params

mpmath.mp.dps = 50


def _textbook(lam, mu, j):
    """Tip deflection and rotation per tip moment (dimensionless), typed from the textbook
    boundary conditions (Blevins, clamped / mass-loaded free end), not from derive/."""
    ch, sh, co, si = mpmath.cosh(lam), mpmath.sinh(lam), mpmath.cos(lam), mpmath.sin(lam)
    delta = (1 + ch * co + mu * lam * (co * sh - ch * si) - j * lam**3 * (ch * si + co * sh)
             + j * mu * lam**4 * (1 - ch * co))
    return sh * si / (lam**2 * delta), (ch * si + co * sh + lam * mu * (ch * co - 1)) / (lam * delta)


def test_clamped_free_roots_match_mpmath_to_1e_10():
    lam = be.frequency_roots(0.0, 0.0, 6)
    for k, value in enumerate(lam):
        guess = (k + 0.5) * math.pi
        ref = mpmath.findroot(lambda x: 1 + mpmath.cos(x) * mpmath.cosh(x), guess)
        assert abs(value - float(ref)) <= 1e-10 * float(ref)
    assert abs(lam[0] - 1.8751040687119611) < 1e-12  # the classical value


@pytest.mark.parametrize("mu", [0.05, 0.5, 1.0, 2.9, 25.0])
def test_tip_mass_roots_match_the_textbook_equation(mu):
    lam = be.frequency_roots(mu, 0.0, 4)

    def textbook(x):
        return 1 + mpmath.cos(x) * mpmath.cosh(x) + mu * x * (mpmath.cos(x) * mpmath.sinh(x)
                                                             - mpmath.sin(x) * mpmath.cosh(x))

    for value in lam:
        ref = mpmath.findroot(textbook, float(value))
        assert abs(value - float(ref)) <= 1e-10 * float(ref)
        assert abs(textbook(mpmath.mpf(float(value)))) < 1e-9 * float(mpmath.cosh(value))


def test_rotary_inertia_roots_are_roots_of_the_textbook_equation():
    mu, j = 0.8, 0.03
    for value in be.frequency_roots(mu, j, 3):
        _, rot = _textbook(mpmath.mpf(float(value)) * (1 + mpmath.mpf(1e-9)), mu, j)
        assert abs(rot) > 1e6  # a pole of the textbook transfer function


def test_roots_are_vectorised_and_decrease_with_tip_mass():
    lam = be.frequency_roots([0.0, 0.5, 2.0, 10.0], [[0.0], [0.01]], 3)
    assert lam.shape == (3, 2, 4)
    assert np.all(np.diff(lam[0], axis=-1) < 0) and np.all(np.diff(lam, axis=0) > 0)
    one = be.frequency_roots(2.0, 0.01, 3)
    np.testing.assert_allclose(lam[:, 1, 2], one, rtol=1e-15)


@pytest.mark.parametrize("magnitude", [1e-4, 0.4, 0.999, 1.001, 3.0, 12.0, 47.0, 120.0, 200.0])
@pytest.mark.parametrize("zeta", [0.0, 0.03])
def test_transfer_functions_agree_with_mpmath_at_50_digits(magnitude, zeta):
    arg = -math.atan(2 * zeta) / 4
    q = complex((magnitude * np.exp(1j * arg)) ** 4)
    for mu, j in ((0.0, 0.0), (2.9, 0.0), (0.7, 0.02)):
        W, T = be._dimensionless_tip(np.array([q]), np.array([mu]), np.array([j]))
        lam = mpmath.mpc(q) ** mpmath.mpf(0.25)
        rw, rt = _textbook(lam, mu, j)
        # the double-precision q -> lam step alone costs about |lam| eps in the phase
        tol = 2e-14 * max(1.0, magnitude) + 1e-14
        assert abs(complex(W[0]) - complex(rw)) <= tol * abs(rw)
        assert abs(complex(T[0]) - complex(rt)) <= tol * abs(rt)


def test_no_overflow_far_beyond_cosh_range():
    w = np.geomspace(1.0, 1e12, 50)
    y, t = be.tip_response(w, 1e-7, 4e-4, 0.025, 30e-6)
    assert np.all(np.isfinite(y)) and np.all(np.isfinite(t))
    lam = np.abs(be.dimensionless_frequency(w, 1e-7, 4e-4, 0.025)[0]) ** 0.25
    assert lam.max() > 1e4  # cosh(lam) would overflow beyond 710


def test_statics_and_physical_scaling():
    y, t = be.tip_response([0.0, 1e-6], 2.0, 1.0, 3.0, tip_mass=5.0, tip_inertia=1.0, damping_ratio=0.0)
    np.testing.assert_allclose(y, 3.0**2 / (2 * 2.0), rtol=1e-9)  # q = 4e-11 at 1e-6 rad/s
    np.testing.assert_allclose(t, 3.0 / 2.0, rtol=1e-9)
    assert y[0] == 2.25 and t[0] == 1.5
    # structural damping: a constant phase lag atan(2 zeta) below the first resonance
    y, _ = be.tip_response([1e-6], 2.0, 1.0, 3.0, damping_ratio=0.03)
    assert abs(np.angle(y[0]) + math.atan(0.06)) < 1e-9


def test_every_mode_has_the_damping_ratio_at_its_resonance():
    p = params.paper()
    f = be.natural_frequencies(p.EI, p.rho_a, p.length, 10e-6, n_modes=3)
    for wn in 2 * math.pi * f.ravel():
        w = wn * np.linspace(0.9, 1.1, 20001)
        y, _ = be.tip_response(w, p.EI, p.rho_a, p.length, 10e-6, damping_ratio=0.03)
        mag = np.abs(y)
        k = np.argmax(mag)
        above = w[mag >= mag[k] / math.sqrt(2)]
        zeta = (above[-1] - above[0]) / (2 * w[k])  # half-power bandwidth
        assert abs(zeta - 0.03) < 0.0015
        assert abs(w[k] / wn - 1) < 5e-3  # the other modes shift the peak slightly


def test_fem_converges_at_the_hermite_rate():
    p = params.paper()
    w = np.array([10.0, 300.0, 1000.0])
    for m in (0.0, 30e-6):
        exact, _ = be.tip_response(w, p.EI, p.rho_a, p.length, m, damping_ratio=0.0)
        errors = []
        for n in (4, 8, 16, 32):
            b = fem.cantilever(p.EI, p.rho_a, p.length, n, tip_mass=m, damping_ratio=0.0)
            errors.append(np.abs(b.tip_response(w) / exact - 1))
        rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
        assert np.all(rates[-2:] > 3.9) and np.all(rates[-2:] < 4.1), rates


def test_fem_frequencies_converge_to_the_exact_ones():
    p = params.paper()
    exact = be.natural_frequencies(p.EI, p.rho_a, p.length, [0.0, 30e-6], n_modes=3)
    e16 = fem.natural_frequencies(p.EI, p.rho_a, p.length, 16, [0.0, 30e-6], n_modes=3) / exact - 1
    e32 = fem.natural_frequencies(p.EI, p.rho_a, p.length, 32, [0.0, 30e-6], n_modes=3) / exact - 1
    assert np.all(e16 > 0) and np.all(e32 > 0)  # Rayleigh-Ritz: from above
    assert np.all(np.log2(e16 / e32) > 3.8)


@pytest.mark.parametrize("kwargs, error", [
    (dict(EI=-1.0), ValueError), (dict(rho_a=0.0), ValueError), (dict(tip_mass=-1e-6), ValueError),
    (dict(damping_ratio=1.0), ValueError), (dict(EI="1"), TypeError), (dict(length=1j), TypeError),
    (dict(omega=[-1.0]), ValueError), (dict(omega=[[1.0]]), ValueError), (dict(omega=[np.nan]), ValueError),
])
def test_bad_input_names_the_argument(kwargs, error):
    args = dict(omega=[1.0], EI=1.0, rho_a=1.0, length=1.0) | kwargs
    name = next(iter(kwargs))
    with pytest.raises(error, match=name):
        be.tip_response(**args)


def test_frequency_roots_reject_bad_counts():
    with pytest.raises(ValueError, match="n_modes"):
        be.frequency_roots(0.0, 0.0, 0)
    with pytest.raises(ValueError, match="mass_ratio"):
        be.frequency_roots(1e12, 0.0, 1)
