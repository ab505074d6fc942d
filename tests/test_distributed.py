"""The distributed-parameter plant family, its QFT checks and the large-deflection models."""

import math

import numpy as np
import pytest

from trilayer.runtime import qft
from trilayer.runtime.model import distributed as dps
from trilayer.runtime.model import fem, large_deflection as ld, params, plant
from trilayer.runtime.paper import actuator_control as ac
from trilayer.runtime.paper import distributed_design as dd


@pytest.fixture(scope="module")
def p():
    return params.paper()


def test_plant_is_exact_admittance_times_gain_times_exact_beam(p):
    w = np.geomspace(1e-2, 2e3, 40)
    fam = dps.family_of(p, [0.0, 30e-6], units="m")
    ref = plant.family(p, "exact", [0.0, 30e-6], n_elements=24, units="m")
    # undamped comparison is impossible (poles); with damping the two models differ by the
    # damping law, so compare the beams with zeta -> 0 away from the resonances
    fam0 = dps.DistributedFamily({**fam.values, "damping_ratio": np.full(2, 1e-9)}, "m")
    ref0 = plant.PlantFamily(p, fem.cantilever(p.EI, p.rho_a, p.length, 24, tip_mass=[0.0, 30e-6],
                                               damping_ratio=1e-9), None, None, "m")
    f1 = fem.natural_frequencies(p.EI, p.rho_a, p.length, 24, [0.0, 30e-6], n_modes=8) * 2 * np.pi
    far = np.all(np.abs(w[None, None, :] / f1[:, :, None] - 1) > 0.05, axis=(0, 1))
    np.testing.assert_allclose(fam0.response(w)[:, far], ref0.response(w)[:, far], rtol=2e-4)
    # the structural damping's low-frequency lag atan(2 zeta)
    assert abs(np.angle(fam.response([1e-3])[0, 0] / ref.response([1e-3])[0, 0]) + math.atan(0.06)) < 1e-3


def test_member_specific_frequencies_match_the_shared_grid(p):
    box = dps.ParameterBox(p, {k: 0.1 for k in dps.BOX_NAMES})
    fam = dps.sample(box, n_samples=7, seed=2)
    w = np.geomspace(0.1, 1e4, 5)
    np.testing.assert_allclose(fam.response(np.tile(w, (7, 1))), fam.response(w), rtol=1e-13)


def test_box_sampling(p):
    box = dps.ParameterBox(p, {"D": 0.1, "E_ppy": 0.2})
    v = dps.sample(box, sampling="vertices", tip_masses=[0.0, 1e-5, 3e-5])
    assert v.n_members == 4 * 3
    np.testing.assert_allclose(np.unique(v.D), [0.9 * p.D, 1.1 * p.D])
    np.testing.assert_allclose(np.unique(v.E_ppy), [0.8 * p.E_ppy, 1.2 * p.E_ppy])
    r = dps.sample(box, n_samples=300, seed=1)
    assert np.all(np.abs(r.D / p.D - 1) <= 0.1) and np.all(r.R == p.R)
    assert np.all((r.tip_mass >= 0) & (r.tip_mass <= 30e-6))
    with pytest.raises(ValueError, match="half_widths"):
        dps.ParameterBox(p, {"D": 1.5})
    with pytest.raises(ValueError, match="unknown name"):
        dps.ParameterBox(p, {"alpha": 0.1})
    with pytest.raises(ValueError, match="tip_mass"):
        dps.ParameterBox(p, {}, (2e-5, 1e-5))


def test_charge_per_volt_matches_the_scalar_model(p):
    w = np.array([0.0, 1e-2, 1.0, 1e3, 1e6])
    got = dps.charge_per_volt({k: getattr(p, k) for k in ("D", "h", "delta", "R", "C")}, w)[0]
    np.testing.assert_allclose(got, plant.charge_per_volt_exact(p, w), rtol=1e-13)


def test_fem_error_falls_with_the_mesh(p):
    e = dps.fem_error(p, np.geomspace(1.0, 1e3, 30), (2, 4, 8), (0.0, 30e-6))
    worst = e.max(axis=(1, 2))
    assert worst[0] > worst[1] > worst[2] and worst[1] / worst[2] > 10


def test_vectorised_nyquist_agrees_with_the_package(p):
    G = qft.Controller((qft.Gain(40.0), qft.Integrator(), qft.RealZero(6.0), qft.RealPole(300.0),
                        qft.RealPole(2000.0)))
    box = dps.ParameterBox(p, {k: 0.1 for k in dps.BOX_NAMES})
    fam = dps.sample(box, n_samples=6, seed=4)
    for gain in (1.0, 300.0):
        Gk = qft.Controller(G.elements + (qft.Gain(gain),))
        ours = dd.nyquist_stable(fam, Gk)
        ref = [bool(qft.closed_loop_stability(lambda w, i=i: fam.subset([i]).response(w)[0], Gk).family_stable)
               for i in range(fam.n_members)]
        assert list(ours) == ref
    assert not all(dd.nyquist_stable(fam, qft.Controller(G.elements + (qft.Gain(300.0),))))


def test_step_inversion_matches_a_known_step():
    # F T = 1 / (s/10 + 1): y = 1 - exp(-10 t)
    w = dd.STEP_OMEGA
    H = (1.0 / (1j * w / 10.0 + 1.0))[None]
    y = dd.step_responses(H)
    assert np.abs(y[0, 20:] - (1 - np.exp(-10 * dd.STEP_T[20:]))).max() < 2e-3
    over, settle = dd.step_metrics(H)
    assert abs(settle[0] - math.log(50) / 10) < 0.01 and over[0] < 2e-3


def test_eq11_design_on_the_dps_family_is_checked_honestly(p):
    prob = dd.dps_problem(p, n_random=20, box={"D": 0.1, "R": 0.1, "E_pvdf": 0.1})
    v = dd.verify(prob, ac.paper_design().controller)
    assert v.n_members == 16 + 20
    assert not v.checks["output_disturbance"]["passed"]  # the paper's design: 0.7 vs 0.1
    assert v.checks["output_disturbance"]["achieved"] > 0.5


def test_arc_and_elastica(p):
    phi = np.array([0.0, 1e-5, 0.3, 1.5])
    y, x = ld.arc_tip(phi, 2.0)
    np.testing.assert_allclose(y[2:], 2.0 * (1 - np.cos(phi[2:])) / phi[2:], rtol=1e-14)
    assert y[0] == 0 and x[0] == 2.0
    np.testing.assert_allclose(ld.linear_error(np.array([1e-4, 0.5])),
                               [1e-4**2 / 12, (0.5**2 / 2) / (1 - math.cos(0.5)) - 1],
                               rtol=1e-6)
    phi1, y1 = ld.amplitude_at_error(0.01, p.length)
    assert abs(float(ld.linear_error(phi1)) - 0.01) < 1e-12 and abs(phi1 - math.sqrt(0.12)) < 0.01
    M = np.array([0.0, 0.3, 1.0]) * p.EI / p.length
    # no load: the elastica is the arc
    np.testing.assert_allclose(ld.elastica_tip(M, p.EI, p.length, 0.0)[1:],
                               ld.arc_tip(M[1:] * p.length / p.EI, p.length)[0], rtol=1e-6)
    # small moment, axial tension: the linear tension-stiffened beam
    P, m = 1e-4, 1e-3 * p.EI / p.length
    k = math.sqrt(P / p.EI)
    got = ld.elastica_tip([m], p.EI, p.length, P, 0.0)[0]
    assert abs(got / (m / P * (1 - 1 / math.cosh(k * p.length))) - 1) < 1e-4


def test_tabulated_nominal_matches_the_exact_nominal(p):
    prob = dd.dps_problem(p, n_random=0, box={"D": 0.1})
    nominal, error = dd.tabulated_nominal(prob)
    assert error < 1e-5
    w = np.geomspace(1e-9, 1e14, 3001)  # inside and outside the table
    np.testing.assert_allclose(nominal(w), prob.nominal_response(w), rtol=2 * error)


def test_step_checks_in_member_chunks_equal_one_batch(p, monkeypatch):
    """The chunked step checks (bounded memory) give what one batch of every member gives."""
    prob = dd.dps_problem(p, n_random=20, box={"D": 0.1, "R": 0.1, "E_pvdf": 0.1})
    design = ac.paper_design()
    monkeypatch.setattr(dd, "STEP_CHUNK", 10**6)
    whole = dd.step_checks(prob, design.controller, design.prefilter, n_members=15)
    monkeypatch.setattr(dd, "STEP_CHUNK", 4)   # 15 members: chunks of 4 and a last one of 3
    chunked = dd.step_checks(prob, design.controller, design.prefilter, n_members=15)
    assert whole.keys() == chunked.keys()
    for name in whole:
        for key in ("passed", "n_failing", "n_members"):
            assert whole[name][key] == chunked[name][key]
        for key in ("achieved", "truncation"):
            assert chunked[name][key] == pytest.approx(whole[name][key], rel=1e-12, abs=1e-15)
    assert whole["step_overshoot"]["n_members"] == 15


def test_design_restarts_near_the_warm_start_when_the_loop_fails(p, monkeypatch):
    """The dense check has no stability verdict for a distributed family, so the loop shaping
    restarts (qft.iterate_loop_shaping's ``restarts``, tested there) when the shaper calls a
    loop infeasible: warm-started from 18 outcomes of the Eq. (11) design, one ended unstable
    for all 1012 check members. Here the shaping and the prefilter are stood in for: the design
    asks for the Eq. (11) design's restarts and reports how many were needed."""
    from dataclasses import replace
    from types import SimpleNamespace

    from trilayer.runtime.paper import designs
    from trilayer.runtime.qft.iteration import ShapingRounds

    asked = []

    def shaping(bounds_at, nominal, family, specs, omega, structure, **kw):
        asked.append(kw["restarts"])
        loop = SimpleNamespace(controller=structure, feasible=True, message="stand-in")
        return replace(ShapingRounds(loop, omega, SimpleNamespace(feasible=True, infeasible=()), (), 1, None),
                       restarts=2)

    monkeypatch.setattr(dd.qft, "iterate_loop_shaping", shaping)
    monkeypatch.setattr(dd, "_prefilter", lambda prob, G, members: (
        qft.Controller(()), SimpleNamespace(message="stand-in", feasible=True)))
    prob = dd.dps_problem(p, n_random=20, box={"D": 0.1, "R": 0.1, "E_pvdf": 0.1})
    d = dd.design(prob, ac.paper_design().controller)
    assert asked == [designs.RESTARTS] and designs.RESTARTS >= 1
    assert d.info["restarts"] == 2
