"""Tests of trilayer.runtime.model.fem against analytic beams, sympy, a direct solve and the paper."""

import math

import numpy
import pytest
import scipy.optimize

from trilayer.runtime.model import fem, fem_eigen, fem_subspace, params
from trilayer.runtime.paper import errata as paper_errata
from trilayer.runtime.paper import mechanics_check


def _roots(f, n_roots, upper):
    """The first ``n_roots`` roots of ``f`` on (0, upper): sign changes on a fine grid, brentq."""
    x = numpy.linspace(1e-3, upper, 20001)
    y = f(x)
    idx = numpy.nonzero(numpy.sign(y[:-1]) != numpy.sign(y[1:]))[0][:n_roots]
    return numpy.array([scipy.optimize.brentq(f, x[i], x[i + 1], xtol=1e-15, rtol=1e-15)
                        for i in idx])


def _clamped_free(x):
    # cos x cosh x + 1 = 0, divided by cosh x (same roots, no overflow)
    return numpy.cos(x) + 1.0 / numpy.cosh(x)


def _tip_mass_equation(mu):
    # 1 + cos cosh + mu x (cos sinh - sin cosh) = 0, divided by cosh x
    return lambda x: (1.0 / numpy.cosh(x) + numpy.cos(x)
                      + mu * x * (numpy.cos(x) * numpy.tanh(x) - numpy.sin(x)))


@pytest.fixture(scope="module")
def p():
    return params.paper()


# ---------------------------------------------------------------- analytic references

def test_analytic_cantilever_first_three_modes_40_elements():
    EI, rho_a, L = 2.3, 0.7, 1.9
    beta_l = _roots(_clamped_free, 3, 10.0)
    assert beta_l[0] == pytest.approx(1.8751040687, rel=1e-9)
    exact = beta_l**2 * math.sqrt(EI / (rho_a * L**4)) / (2 * math.pi)
    f = fem.natural_frequencies(EI, rho_a, L, 40, n_modes=3)
    assert f.shape == (3,)
    error = f / exact - 1
    # modes 1, 2 within 1e-6; mode 3 of a 40-element mesh is 1.03e-6 high: that is the
    # discretisation error itself, the leading term (beta h)^4 / 1440 of Hermite cubics with
    # consistent mass (lam_h / lam = 1 + (beta h)^4 / 720 + ...), which the test also checks
    assert numpy.all(numpy.abs(error[:2]) < 1e-6) and abs(error[2]) < 1.1e-6
    asymptotic = (beta_l / 40) ** 4 / 1440
    numpy.testing.assert_allclose(error, asymptotic, rtol=0.02)


def test_mesh_convergence_is_fourth_order():
    beta_l = _roots(_clamped_free, 3, 10.0)
    exact = beta_l**2 / (2 * math.pi)
    counts = numpy.array([8, 16, 32])
    errors = numpy.array([fem.natural_frequencies(1.0, 1.0, 1.0, int(n), n_modes=3) - exact
                          for n in counts])
    assert numpy.all(errors > 0)          # consistent mass, conforming elements: from above
    order = numpy.log2(errors[:-1] / errors[1:])
    # h^4 for the frequencies of Hermite cubics (eigenvalue error h^(2(p+1-m)) = h^4)
    assert numpy.all(numpy.abs(order - 4.0) < 0.1), order


@pytest.mark.parametrize("mu", [0.3, 1.0, 4.0])
def test_tip_mass_matches_transcendental_equation(mu):
    EI, rho_a, L = 1.7, 0.4, 0.8
    beta_l = _roots(_tip_mass_equation(mu), 3, 12.0)
    exact = beta_l**2 * math.sqrt(EI / (rho_a * L**4)) / (2 * math.pi)
    f = fem.natural_frequencies(EI, rho_a, L, 40, tip_mass=mu * rho_a * L, n_modes=3)
    numpy.testing.assert_allclose(f, exact, rtol=1e-6)


def test_heavy_tip_mass_tends_to_static_stiffness():
    EI, L, m = 1.0, 1.0, 1e4
    f = fem.natural_frequencies(EI, 1.0, L, 6, tip_mass=m, n_modes=1)[0]
    assert 2 * math.pi * f == pytest.approx(math.sqrt(3 * EI / (m * L**3)), rel=2e-5)


@pytest.mark.parametrize("n", [1, 3, 6, 40])
def test_static_tip_deflection_under_moment(n):
    EI, rho_a, L = 1.3e-7, 4e-4, 0.025
    model = fem.cantilever(EI, rho_a, L, n, tip_mass=numpy.array([0.0, 3e-5]))
    y0 = model.tip_response(numpy.array([0.0]))
    rtol = 1e-12 if n <= 6 else 1e-9   # rounding grows with the spread of the eigenvalues
    numpy.testing.assert_allclose(y0, L**2 / (2 * EI), rtol=rtol)
    printed = fem.cantilever(EI, rho_a, L, n, load="tip_force").tip_response([0.0])
    assert printed[0].real == pytest.approx(L**3 / (3 * EI), rel=rtol)


def test_modes_are_mass_normalised_and_diagonalise_k():
    EI, rho_a, L = 1.0e-7, 4e-4, 0.025
    tips = numpy.array([0.0, 1e-5, 4e-5])
    M, K, F = fem.system_matrices(EI, rho_a, L, 6, tip_mass=tips)
    assert M.shape == K.shape == (12, 12, 3) and F.shape == (12, 3)      # batch last
    model = fem.cantilever(EI, rho_a, L, 6, tip_mass=tips)
    assert model.shapes.shape == (12, 12, 3) and model.omega.shape == (12, 3)
    M, K, F = numpy.moveaxis(M, -1, 0), numpy.moveaxis(K, -1, 0), F.T   # stacks of matrices
    V = numpy.moveaxis(model.shapes, -1, 0)
    VT = numpy.swapaxes(V, -1, -2)
    numpy.testing.assert_allclose(VT @ M @ V, numpy.broadcast_to(numpy.eye(12), (3, 12, 12)),
                                  atol=1e-10)
    KV = VT @ K @ V
    w2 = model.omega.T**2
    numpy.testing.assert_allclose(KV / numpy.sqrt(w2[..., :, None] * w2[..., None, :]),
                                  numpy.broadcast_to(numpy.eye(12), (3, 12, 12)), atol=1e-9)
    # the assembled moment load telescopes to a unit moment on the tip rotation
    expected = numpy.zeros(12)
    expected[-1] = 1.0
    numpy.testing.assert_array_equal(F, numpy.broadcast_to(expected, (3, 12)))
    numpy.testing.assert_allclose(model.participation.T, V[..., -1, :], rtol=1e-14)


def test_modal_sum_equals_direct_frequency_domain_solve():
    EI, rho_a, L, zeta = 1.0e-7, 4e-4, 0.025, 0.03
    model = fem.cantilever(EI, rho_a, L, 6, tip_mass=1e-5, damping_ratio=zeta)
    M, K, F = fem.system_matrices(EI, rho_a, L, 6, tip_mass=1e-5)
    V = model.shapes
    # modal damping matrix C = M V diag(2 zeta w) V^T M (V^T C V = diag(2 zeta w), Eq. 32)
    C = M @ V @ numpy.diag(2 * zeta * model.omega) @ V.T @ M
    omega = numpy.array([0.0, 3.0, 89.2, 2 * math.pi * 6.4, 1e3, 4e4])
    direct = numpy.array([numpy.linalg.solve(K + 1j * w * C - w**2 * M, F)[-2] for w in omega])
    numpy.testing.assert_allclose(model.tip_response(omega), direct, rtol=1e-10)


def test_broadcasting_over_parameters():
    tips = numpy.array([0.0, 1e-5, 3e-5])
    lengths = numpy.array([[0.02], [0.025]])
    f = fem.natural_frequencies(1e-7, 4e-4, lengths, 5, tip_mass=tips, n_modes=4)
    assert f.shape == (4, 2, 3)                                           # modes first, batch last
    assert numpy.all(numpy.diff(f, axis=0) > 0)
    for i in range(2):
        for j in range(3):
            single = fem.natural_frequencies(1e-7, 4e-4, float(lengths[i, 0]), 5,
                                             tip_mass=float(tips[j]), n_modes=4)
            numpy.testing.assert_allclose(f[:, i, j], single, rtol=1e-13)
    EI = numpy.array([1e-7, 2e-7, 4e-7])
    f = fem.natural_frequencies(EI, 4e-4, 0.025, 6, n_modes=2)
    numpy.testing.assert_allclose(f[:, 1] / f[:, 0], math.sqrt(2), rtol=1e-12)
    assert fem.natural_frequencies(1.0, 1.0, 1.0, 3).shape == (6,)


@pytest.mark.parametrize("kwargs, match", [
    (dict(n_elements=0), "n_elements"),
    (dict(n_elements=2.0), "n_elements"),
    (dict(tip_mass=-1e-6), "tip_mass"),
    (dict(EI=0.0), "EI"),
    (dict(EI=-1.0), "EI"),
    (dict(rho_a=numpy.nan), "rho_a"),
    (dict(length=numpy.array([0.02, numpy.inf])), "length"),
    (dict(n_modes=13), "n_modes"),
    (dict(n_modes=0), "n_modes"),
])
def test_invalid_arguments(kwargs, match):
    args = dict(EI=1e-7, rho_a=4e-4, length=0.025, n_elements=6) | kwargs
    with pytest.raises(ValueError, match=match):
        fem.natural_frequencies(**args)


def test_non_broadcasting_parameters_are_named():
    with pytest.raises(ValueError, match=r"EI \(3,\).*tip_mass \(4,\)"):
        fem.natural_frequencies(numpy.ones(3), 1.0, 1.0, 2, tip_mass=numpy.zeros(4))


@pytest.mark.parametrize("omega", [[-1.0], [numpy.nan], [1.0, numpy.inf], [[1.0]]])
def test_invalid_frequencies(omega):
    model = fem.cantilever(1e-7, 4e-4, 0.025, 2)
    with pytest.raises(ValueError, match="omega"):
        model.tip_response(omega)


def test_undamped_response_at_resonance_raises():
    model = fem.cantilever(1.0, 1.0, 1.0, 2, damping_ratio=0.0)
    with pytest.raises(ValueError, match="undamped"):
        model.tip_response(model.omega[:1])


# ---------------------------------------------------------------- shape functions vs sympy

def test_shape_functions_match_sympy_derivation():
    sympy = pytest.importorskip("sympy")
    from trilayer.derive import beam
    from trilayer.derive.symbols import length, x
    N = sympy.lambdify((x, length), beam.shape_functions(), "numpy")
    rng = numpy.random.default_rng(1)
    xi, ell = rng.uniform(0, 1, 50), rng.uniform(1e-3, 2.0, 50)
    expected = numpy.array(N(xi * ell, ell), dtype=float).reshape(4, -1)
    numpy.testing.assert_allclose(fem.hermite_shape_functions(xi, ell), expected,
                                  rtol=1e-12, atol=1e-14)
    printed = numpy.array(beam.moment_load_printed().subs(length, 0.3), dtype=float).ravel()
    numpy.testing.assert_allclose(mechanics_check.printed_moment_load(0.3), printed, atol=1e-15)
    # assembled, the printed element vector is a unit force on the tip deflection DOF
    assembled = fem.assemble_vector(numpy.repeat(mechanics_check.printed_moment_load(0.05)[:, None], 5, axis=1))
    numpy.testing.assert_allclose(assembled[2:], fem.system_matrices(1.0, 1.0, 0.25, 5, load="tip_force")[2],
                                  rtol=0, atol=1e-15)


def test_shape_at_interpolates_nodal_values():
    model = fem.cantilever(1.0, 1.0, 2.0, 4, tip_mass=numpy.array([0.0, 1.0]))
    nodes = numpy.linspace(0, 2.0, 5)
    phi = model.shape_at(nodes)
    assert phi.shape == (5, 8, 2)                                          # (n_x, n_modes, *batch)
    numpy.testing.assert_allclose(phi[0], 0.0, atol=1e-15)
    numpy.testing.assert_allclose(phi[1:], model.shapes[0::2], rtol=1e-12)
    # the analytic first mode of the uniform cantilever, mass-normalised: phi(L) = 2/sqrt(m)
    fine = fem.cantilever(1.0, 1.0, 1.0, 40)
    assert fine.shape_at([1.0])[0, 0] == pytest.approx(2.0, rel=1e-6)
    with pytest.raises(ValueError, match="x must lie"):
        model.shape_at([2.5])


def test_assemble_matches_loop_reference():
    rng = numpy.random.default_rng(3)
    elements = rng.normal(size=(4, 4, 5, 2))                                # (4, 4, n_elements, *batch)
    G = fem.assemble(elements)
    ref = numpy.zeros((12, 12, 2))
    for e in range(5):   # reference only; the package never loops
        ref[2 * e:2 * e + 4, 2 * e:2 * e + 4] += elements[:, :, e]
    numpy.testing.assert_allclose(G, ref, rtol=1e-15)
    vec = rng.normal(size=(4, 5))
    ref_v = numpy.zeros(12)
    for e in range(5):
        ref_v[2 * e:2 * e + 4] += vec[:, e]
    numpy.testing.assert_allclose(fem.assemble_vector(vec), ref_v, rtol=1e-15)
    vecs = rng.normal(size=(4, 5, 3))
    for k in range(3):
        numpy.testing.assert_allclose(fem.assemble_vector(vecs)[:, k], fem.assemble_vector(vecs[:, :, k]),
                                      rtol=1e-15)


# ---------------------------------------------------------------- the paper's tables

def test_table4_pattern_agrees_except_seven_element_mode_2():
    rows = mechanics_check.table4_pattern()
    off = [(r["n_elements"], r["mode"]) for r in rows
           if abs(r["relative_difference"]) > 2 * r["resolution"]]
    assert off == [(7, 2)]


def test_table4_to_printed_digits_with_implied_scale(p):
    scale, q = mechanics_check.implied_stiffness_scale(p)
    assert abs(scale - 1) < 1e-4                   # 56 ppm: the paper's EI/rho_a vs ours
    rows = [r for r in mechanics_check.table4(q) if r["n_elements"] is not None]
    assert len(rows) == 14
    off = {(r["row"], r["mode"]) for r in rows if abs(r["last_digit_units"]) > 1.0}
    assert off == {("Seven elements", 2)}          # printed 89.0064, model 89.0044
    strict = {(r["row"], r["mode"]) for r in rows if not r["agrees"]}
    # six elements, mode 2: 89.01435 sits on the rounding boundary of the printed 89.0143
    assert strict <= {("Seven elements", 2), ("Six elements", 2)}


def test_table4_with_identified_rho_a_and_experimental_row(p):
    rows = mechanics_check.table4(p)
    for r in rows:
        if r["n_elements"] is not None and r["printed"] is not None:
            assert abs(r["relative_difference"]) < 6e-5, r
    experimental = [r for r in rows if r["row"] == "Experimental"]
    assert [r["mode"] for r in experimental] == [1, 2, 3]
    assert abs(experimental[0]["relative_difference"]) < 1e-5   # rho_a identified from it
    assert -0.006 < experimental[1]["relative_difference"] < -0.005
    assert -0.011 < experimental[2]["relative_difference"] < -0.009
    one = [r for r in rows if r["n_elements"] == 1]
    assert len(one) == 2 and one[1]["printed"] == 140.577


def test_table5_was_computed_with_three_elements(p):
    found = mechanics_check.table5_element_count()
    assert found["best"] == 3
    _, q = mechanics_check.implied_stiffness_scale(p)
    three = mechanics_check.table5(q, n_elements=3)
    assert all(abs(r["last_digit_units"]) <= 0.5 for r in three), three
    six = mechanics_check.table5(q, n_elements=6)
    assert [abs(r["last_digit_units"]) <= 1 for r in six] == [False, True, True, True]
    # with p itself (rho_a from 14.2 Hz) the tip-mass rows agree to 4e-5
    assert all(abs(r["relative_difference"]) < 4e-5 for r in mechanics_check.table5(p, 6)[1:])


def test_numeric_errata_are_computed(p):
    errata = paper_errata.mechanics_findings(p)
    assert all(set(e) == {"key", "where", "printed", "derived", "consequence"} for e in errata)
    where = [e["where"] for e in errata]
    assert "Table 5, 0 mg row" in where
    assert "Table 4, Seven elements, mode 2" in where
    assert "Eq. (23)-(24), numerically" in where
    t5 = next(e for e in errata if e["where"] == "Table 5, 0 mg row")
    assert "n = 3 elements" in t5["derived"]


def test_load_comparison_and_rayleigh(p):
    lc = mechanics_check.load_comparison(p)
    assert lc["static_ratio"] == pytest.approx(2 * p.length / 3, rel=1e-10)
    assert lc["derived"].shape == lc["printed"].shape == (200,)
    rd = mechanics_check.rayleigh_damping_spread(p)
    numpy.testing.assert_allclose(rd["zeta"][:2], p.damping_ratio, rtol=1e-10)
    assert rd["zeta"][2] > 2 * p.damping_ratio


def test_interpolated_mode_shapes_match_analytic_cantilever():
    beta_l = _roots(_clamped_free, 3, 10.0)
    x = numpy.linspace(0.0, 1.0, 101)
    exact = []
    for b in beta_l:
        sigma = (numpy.cosh(b) + numpy.cos(b)) / (numpy.sinh(b) + numpy.sin(b))
        phi = numpy.cosh(b * x) - numpy.cos(b * x) - sigma * (numpy.sinh(b * x) - numpy.sin(b * x))
        # this form has int_0^1 phi^2 dx = 1 and |phi(1)| = 2: mass-normalised for rho_a = L = 1
        assert abs(abs(phi[-1]) - 2) < 1e-12
        exact.append(phi * numpy.sign(phi[-1]))
    exact = numpy.array(exact).T
    errors = [numpy.abs(fem.cantilever(1.0, 1.0, 1.0, n).shape_at(x)[:, :3] - exact).max(axis=0)
              for n in (10, 20)]
    assert numpy.all(errors[1] < 1e-4), errors
    # Hermite interpolation of the deflection converges like h^4 as well
    assert numpy.all(numpy.log2(errors[0] / errors[1]) > 3.8), errors


def test_deflection_response_along_the_beam():
    EI, rho_a, L = 1.0e-7, 4e-4, 0.025
    model = fem.cantilever(EI, rho_a, L, 6, tip_mass=numpy.array([0.0, 2e-5]))
    omega = numpy.array([0.0, 50.0, 600.0])
    x = numpy.array([0.0, 0.3 * L, L])
    y = model.deflection_response(x, omega)
    assert y.shape == (3, 2, 3)                                           # (n_x, *batch, n_omega)
    numpy.testing.assert_allclose(y[-1], model.tip_response(omega), rtol=1e-13)
    numpy.testing.assert_allclose(y[0], 0.0, atol=1e-20)
    # static: a pure moment bends the beam into the parabola y = T x^2 / (2 EI)
    numpy.testing.assert_allclose(y[:, :, 0].real.T, numpy.broadcast_to(x**2 / (2 * EI), (2, 3)),
                                  rtol=1e-11, atol=1e-20)


# ---------------------------------------------------------------- O(n) assembly, large meshes

def test_assembly_is_linear_in_elements():
    import tracemalloc
    rng = numpy.random.default_rng(4)
    small = rng.normal(size=(4, 4, 7, 2))
    small = small + numpy.swapaxes(small, 0, 1)                 # symmetric element matrices
    dense = fem.assemble(small)
    band = fem.assemble_banded(small)
    assert band.shape == (4, 16, 2)
    for k in range(4):                                          # band[k, j] = A[j + k, j]
        numpy.testing.assert_array_equal(band[k, :16 - k], numpy.diagonal(dense, -k, 0, 1).T)
    n = 2000
    elements = numpy.broadcast_to(numpy.eye(4)[:, :, None], (4, 4, n))
    N = 2 * (n + 1)
    tracemalloc.start()
    out = fem.assemble_banded(elements)
    banded_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert out.shape == (4, N) and banded_peak < 1e6               # 64 kB of output
    tracemalloc.start()
    out = fem.assemble(elements)
    dense_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    # the dense output itself (128 MB) and O(n) besides; the scatter matrix needed 3.7 TiB
    assert out.shape == (N, N) and dense_peak < out.nbytes + 4e6
    numpy.testing.assert_array_equal(numpy.diagonal(out), numpy.where(
        (numpy.arange(N) < 2) | (numpy.arange(N) >= N - 2), 1.0, 2.0))


def test_2000_elements_in_bounded_memory():
    import tracemalloc
    fem.natural_frequencies(1.0, 1.0, 1.0, 2000, n_modes=3)      # warm the cached factors
    fem_subspace.banded_unit.cache_clear()
    tracemalloc.start()
    model = fem.cantilever(2.3, 0.7, 1.9, 2000, tip_mass=numpy.array([0.0, 0.5]), n_modes=3)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 20e6, peak                                     # dense K alone: 128 MB
    assert model.shapes.shape == (4000, 3, 2)
    V = numpy.moveaxis(model.shapes, -1, 0)
    assert numpy.all(V[:, -2, :] > 0)


def test_convergence_at_the_hermite_rate_up_to_2000_elements():
    beta_l = params.cantilever_beta_l(3)
    exact = beta_l**2 / (2 * math.pi)
    counts = [8, 16, 32, 64, 100, 128, 200, 300, 500, 1000, 2000]
    errors = numpy.array([fem.natural_frequencies(1.0, 1.0, 1.0, n, n_modes=3) / exact - 1
                          for n in counts])
    asymptotic = numpy.array([(beta_l / n) ** 4 / 1440 for n in counts])
    floor = 3e-15                                               # rounding of f / exact - 1
    # from above, falling like h^4 until it reaches rounding: no round-off growth with n
    assert numpy.all(errors > -floor), errors
    assert numpy.all((errors[1:] < errors[:-1]) | (numpy.abs(errors[1:]) < floor)), errors
    rows = numpy.array(counts) >= 32                            # the leading term dominates
    numpy.testing.assert_allclose(errors[rows], asymptotic[rows], rtol=0.02, atol=floor)
    # 200 elements: 5.4e-12 (the old dense solver gave 2.2e-10, 40 times the true error)
    assert abs(errors[counts.index(200), 0] / asymptotic[counts.index(200), 0] - 1) < 1e-3


def test_subspace_iteration_matches_dense_solver():
    tips = numpy.array([0.0, 3e-6, 4e-5])
    n = 150                                                     # 300 DOFs: iterative for 4 modes
    args = (1.3e-7, 4e-4, 0.025, n)
    few = fem.cantilever(*args, tip_mass=tips, n_modes=4)
    assert 2 * n >= fem_subspace.ITERATIVE_MIN_DOFS
    fem_eigen._unit.cache_clear()
    all_modes = fem.cantilever(*args, tip_mass=tips)            # dense: every mode
    numpy.testing.assert_allclose(few.omega, all_modes.omega[:4], rtol=1e-13)
    scale = numpy.abs(all_modes.shapes[:, :4]).max(axis=0)
    numpy.testing.assert_allclose(few.shapes / scale, all_modes.shapes[:, :4] / scale,
                                  rtol=0, atol=1e-12)


# ---------------------------------------------------------------- eigen-solutions per member

def test_every_member_matches_scipy_eigh():
    scipy_linalg = pytest.importorskip("scipy.linalg")
    rng = numpy.random.default_rng(7)
    m = 40
    EI, rho_a, L = (v * rng.uniform(0.5, 2.0, m) for v in (1e-7, 4e-4, 0.025))
    tips = rng.uniform(0.0, 40e-6, m)
    tips[0] = 0.0
    model = fem.cantilever(EI, rho_a, L, 6, tip_mass=tips)
    shared_k = fem.cantilever(1e-7, 4e-4, 0.025, 6, tip_mass=tips)   # only the tip varies
    M, K, _ = fem.system_matrices(EI, rho_a, L, 6, tip_mass=tips)
    M0, K0, _ = fem.system_matrices(1e-7, 4e-4, 0.025, 6, tip_mass=tips)
    for beam, Ms, Ks, ell in ((model, M, K, L / 6), (shared_k, M0, K0, numpy.full(m, 0.025 / 6))):
        for i in range(m):   # reference only; the package never loops over members
            d = numpy.tile([1.0, ell[i]], 6)                    # rotations in units of ell
            Kd, Md = Ks[..., i] * numpy.outer(d, d), Ms[..., i] * numpy.outer(d, d)
            lam, X = scipy_linalg.eigh(Kd, Md)
            mu = scipy_linalg.eigh(Md, Kd, eigvals_only=True)[::-1]
            # each scipy form resolves one end of the spectrum to full relative accuracy
            ref = numpy.where(lam < numpy.sqrt(lam[0] * lam[-1]), 1.0 / mu, lam)
            numpy.testing.assert_allclose(beam.omega[:, i] ** 2, ref, rtol=1e-12)
            X = d[:, None] * X * numpy.sign(X[-2])
            scale = numpy.abs(X).max(axis=0)
            numpy.testing.assert_allclose(beam.shapes[..., i] / scale, X / scale, rtol=0,
                                          atol=1e-11)


@pytest.mark.parametrize("r", [0.0, 1e-300, 1e-12, 1e-3, 24.0, 1e4, 1e8, 1e12])
def test_tip_mass_ratios_from_zero_to_heavy(r):
    # the dimensionless problem at tip mass ratio r = m / (rho_a ell), against mpmath: the
    # rank-one path, its eigh fallback and, for r >~ 1e10, the direct form all to rounding
    mpmath = pytest.importorskip("mpmath")
    n = 6
    M, K, _ = fem.system_matrices(1.0, 1.0, float(n), n, tip_mass=r)
    mpmath.mp.dps = 50
    L = mpmath.cholesky(mpmath.matrix(M.tolist()))
    Li = L ** -1
    exact = numpy.array(sorted(float(v) for v in mpmath.eigsy(Li * mpmath.matrix(K.tolist())
                                                              * Li.T, eigvals_only=True)))
    model = fem.cantilever(1.0, 1.0, float(n), n, tip_mass=r)
    numpy.testing.assert_allclose(model.omega ** 2, exact, rtol=1e-13)
    V = model.shapes
    numpy.testing.assert_allclose(V.T @ M @ V, numpy.eye(2 * n), atol=1e-13)


# ---------------------------------------------------------------- extreme and wrong inputs

def test_extreme_but_finite_parameters_scale_exactly():
    reference = fem.natural_frequencies(1.0, 1.0, 1.0, 6)
    numpy.testing.assert_allclose(fem.natural_frequencies(1e300, 1e-300, 1.0, 6), 1e300 * reference,
                                  rtol=1e-14)
    numpy.testing.assert_allclose(fem.natural_frequencies(1e-300, 1e300, 1.0, 6),
                                  1e-300 * reference, rtol=1e-14)
    shapes = fem.cantilever(1.0, 1e-300, 1.0, 6).shapes
    numpy.testing.assert_allclose(shapes, 1e150 * fem.cantilever(1.0, 1.0, 1.0, 6).shapes,
                                  rtol=1e-13)
    with pytest.raises(ValueError, match=r"EI=1e\+300.*length=1e-10.*usable range"):
        fem.natural_frequencies(1e300, 1e-300, 1e-10, 6)
    with pytest.raises(ValueError, match=r"tip_mass / \(rho_a \* length / n_elements\).*usable"):
        fem.natural_frequencies(1.0, 1e-300, 1e-10, 6, tip_mass=1e10)


@pytest.mark.parametrize("kwargs, match", [
    (dict(EI="1"), "EI.*string '1'"),
    (dict(EI=1e-7 + 1e-9j), "EI.*complex"),
    (dict(rho_a=True), "rho_a.*boolean"),
    (dict(length=[0.025, "0.03"]), "length.*string"),
    (dict(tip_mass=numpy.array([1e-6 + 0j])), "tip_mass.*complex"),
])
def test_non_real_arguments_are_type_errors(kwargs, match):
    args = dict(EI=1e-7, rho_a=4e-4, length=0.025, n_elements=6) | kwargs
    with pytest.raises(TypeError, match=match):
        fem.natural_frequencies(**args)
    with pytest.raises(TypeError, match="damping_ratio.*string"):
        fem.cantilever(1e-7, 4e-4, 0.025, 6, damping_ratio="0.03")


def test_object_arrays_of_real_numbers_are_accepted():
    from fractions import Fraction
    values = numpy.array([Fraction(1, 10), 0.2], dtype=object)
    numpy.testing.assert_array_equal(fem.natural_frequencies(values, 1.0, 1.0, 3),
                                     fem.natural_frequencies(numpy.array([0.1, 0.2]), 1.0, 1.0, 3))


def test_cantilever_beta_l_for_large_indices():
    roots = params.cantilever_beta_l(227)
    assert roots.shape == (227,) and numpy.all(numpy.isfinite(roots))
    assert numpy.all(numpy.diff(roots) > 0)
    numpy.testing.assert_array_equal(roots[:6], params.cantilever_beta_l(6))
    n = numpy.arange(1, 228)
    # (n - 1/2) pi + (-1)^(n+1) 2 exp(-(n - 1/2) pi): exact to rounding beyond a few roots
    asymptotic = (n - 0.5) * math.pi + (-1.0) ** (n + 1) * 2 * numpy.exp(-(n - 0.5) * math.pi)
    numpy.testing.assert_allclose(roots[10:], asymptotic[10:], rtol=4e-16)
    residual = numpy.cos(roots[:20]) + 1.0 / numpy.cosh(roots[:20])
    assert numpy.all(numpy.abs(residual) < 1e-14)


def test_generic_paths_agree(monkeypatch):
    # the paths taken for another element or tip-mass matrix: a Cholesky factor of K instead
    # of the exact curvature factor, and a general tip-mass matrix instead of the rank-one path
    import dataclasses
    tips = numpy.array([0.0, 1e-5, 4e-5])
    reference = fem.cantilever(1.0e-7, 4e-4, 0.025, 6, tip_mass=tips)
    unit = fem_eigen._unit(6)
    monkeypatch.setattr(fem_eigen, "_unit", lambda n: dataclasses.replace(unit, tip_dof=None))
    general_tip = fem.cantilever(1.0e-7, 4e-4, 0.025, 6, tip_mass=tips)
    numpy.testing.assert_allclose(general_tip.omega, reference.omega, rtol=1e-13)
    numpy.testing.assert_allclose(general_tip.shapes, reference.shapes, rtol=1e-10, atol=1e-10
                                  * numpy.abs(reference.shapes).max())
    monkeypatch.undo()
    monkeypatch.setattr(fem_eigen, "curvature_factor", lambda: None)
    fem_eigen._unit.cache_clear()
    try:
        cholesky = fem.cantilever(1.0e-7, 4e-4, 0.025, 6, tip_mass=tips)
    finally:
        fem_eigen._unit.cache_clear()
    numpy.testing.assert_allclose(cholesky.omega, reference.omega, rtol=1e-12)


# ---------------------------------------------------------------- the secular-equation solver

def _mpmath_pencil(K, M, dps=40):
    """Eigenvalues (ascending) and mass-normalised vectors (tip deflection >= 0) by mpmath."""
    mpmath = pytest.importorskip("mpmath")
    mpmath.mp.dps = dps
    L = mpmath.cholesky(mpmath.matrix(M.tolist()))
    Li = L ** -1
    E, Q = mpmath.eigsy(Li * mpmath.matrix(K.tolist()) * Li.T)
    order = sorted(range(len(E)), key=lambda j: E[j])
    X = Li.T * Q
    lam = numpy.array([float(E[j]) for j in order])
    V = numpy.array([[float(X[a, j]) for j in order] for a in range(K.shape[0])])
    return lam, V * numpy.where(V[-2] < 0, -1.0, 1.0)


@pytest.mark.parametrize("r", [2e-21, 1e-17, 3.2e-5, 0.37, 7.0, 23.2, 1e3, 1e10, 1e100])
def test_secular_eigenpairs_match_mpmath(r):
    # every eigenvalue to a few ulps and every vector to rounding of its largest entry, far
    # beyond the batched eigh of the benchmark's plain code (3e-11 on the frequencies)
    n = 6
    lam, V = fem_eigen.unit_eigen(n, numpy.array([r]), 2 * n)
    assert fem_eigen._unit(n).secular is not None                     # the secular path ran
    M, K, _ = fem.system_matrices(1.0, 1.0, float(n), n, tip_mass=r)   # unit elements
    exact, X = _mpmath_pencil(K, M, dps=40 if r < 1e20 else 250)
    numpy.testing.assert_allclose(lam[0], exact, rtol=1e-14)
    scale = numpy.abs(X).max(axis=0)
    numpy.testing.assert_allclose(V[0] / scale, X / scale, rtol=0, atol=2e-14)


def test_secular_blocks_and_first_order_members_match_refined_eigh():
    # more members than one block, light members (r <= r_small, first-order branch) among
    # them, against the independent dense path (batched eigh of the flexibility form, refined)
    n = 4
    u = fem_eigen._unit(n)
    rng = numpy.random.default_rng(3)
    r = rng.uniform(0.0, 30.0, 2500)
    r[::7] = 0.0
    r[1::11] = u.secular.r_small * rng.uniform(0.0, 1.0, r[1::11].size)
    lam, V = fem_eigen.unit_eigen(n, r, 2 * n)
    ref_lam, ref_V, _ = fem_eigen._refine(u, u.H, fem_eigen._vectors_eigh(u, r), r, 2 * n,
                                          max_passes=4)
    numpy.testing.assert_allclose(lam, ref_lam, rtol=1e-13)
    numpy.testing.assert_allclose(V, ref_V, rtol=0, atol=1e-12 * numpy.abs(ref_V).max())
    M = u.M0 + r[:, None, None] * u.T
    numpy.testing.assert_allclose(numpy.swapaxes(V, 1, 2) @ M @ V,
                                  numpy.broadcast_to(numpy.eye(2 * n), M.shape), atol=1e-13)


def test_secular_solver_on_a_generic_rank_one_pencil():
    # K = Q diag(P) Q^T, M0 = 1 (so V0 = Q), a point mass on DOF 2: against scipy per member
    scipy_linalg = pytest.importorskip("scipy.linalg")
    from trilayer.runtime.model import fem_secular
    rng = numpy.random.default_rng(11)
    N = 7
    P = numpy.sort(rng.uniform(0.5, 50.0, N))
    Q, _ = numpy.linalg.qr(rng.standard_normal((N, N)))
    data = fem_secular.secular_data(P, Q, tip_dof=2)
    r = numpy.array([0.0, 1e-3, 0.8, 5.0, 300.0])
    lam, V = fem_secular.tip_mass_eigen(data, r, 4)
    K = Q @ numpy.diag(P) @ Q.T
    for i, m in enumerate(r):
        M = numpy.eye(N)
        M[2, 2] += m
        ref, X = scipy_linalg.eigh(K, M)
        X = X * numpy.where(X[2] < 0, -1.0, 1.0)
        numpy.testing.assert_allclose(lam[i], ref[:4], rtol=1e-12)
        numpy.testing.assert_allclose(V[i], X[:, :4], rtol=0, atol=1e-12)
    # a mode that leaves the tip at rest, or a repeated pole, cannot be handled: None
    Q0 = numpy.eye(N)
    assert fem_secular.secular_data(P, Q0, tip_dof=2) is None
    assert fem_secular.secular_data(numpy.r_[P[:1], P[:-1]], Q, tip_dof=2) is None


def test_without_the_secular_data_the_dense_path_agrees(monkeypatch):
    import dataclasses
    tips = numpy.array([0.0, 2e-6, 4e-5])
    reference = fem.cantilever(1.0e-7, 4e-4, 0.025, 6, tip_mass=tips)
    unit = fem_eigen._unit(6)
    monkeypatch.setattr(fem_eigen, "_unit", lambda n: dataclasses.replace(unit, secular=None))
    dense = fem.cantilever(1.0e-7, 4e-4, 0.025, 6, tip_mass=tips)
    numpy.testing.assert_allclose(dense.omega, reference.omega, rtol=1e-13)
    numpy.testing.assert_allclose(dense.shapes, reference.shapes, rtol=0,
                                  atol=1e-12 * numpy.abs(reference.shapes).max())


def test_absurd_tip_mass_ratio_is_a_value_error_not_nan():
    # r = 1e100 is still resolved (test_secular_eigenpairs_match_mpmath); near 1e305 the
    # tip-mass mode's eigenvalue leaves float64
    heavy = fem.natural_frequencies(1.0, 1.0, 6.0, 6, tip_mass=1e100)
    assert numpy.all(numpy.isfinite(heavy)) and numpy.all(numpy.diff(heavy, axis=0) > 0)
    with pytest.raises(ValueError, match="tip mass ratio.*1e\\+305"):
        fem.natural_frequencies(1.0, 1.0, 6.0, 6, tip_mass=1e305)
