"""Certified verification (qft.enclosures, qft.certify, model.plant_box, paper.certification).

Known answers: an interval family whose supremum of |T| is a closed form, a design that
violates a spec only between two grid frequencies (a grid check passes it, the certificate finds
the counterexample), a design passing with a 0.2 % margin (certified), the third-order loop
stable exactly for k < 8 (zero exclusion), and every enclosure against sampled members.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from trilayer.runtime import qft
from trilayer.runtime.qft import enclosures as E
from trilayer.runtime.qft.certify import IntervalTFPlant, certify_spec, certify_specs, certify_stability

K, C = (1.0, 2.0), (0.2, 0.4)


def _second_order() -> IntervalTFPlant:
    """P = k / (s^2 + c s + 1), k in K, c in C."""
    return IntervalTFPlant(qft.IntervalTF.from_intervals(num=[K], den=[(1, 1), C, (1, 1)]))


def _sup_t() -> float:
    """With G = 1: |T|^2 = k^2 / ((1 + k - w^2)^2 + c^2 w^2); the minimum over w^2 of the
    denominator is c^2 (1 + k) - c^4 / 4, so sup |T| = k / sqrt(c^2 (1 + k) - c^4 / 4), largest
    at k = k_max and c = c_min (the denominator grows with c while c^2 < 2 (1 + k))."""
    k, c = K[1], C[0]
    return k / np.sqrt(c * c * (1 + k) - c ** 4 / 4)


def _value(kind: str, num: list[float], den: list[float], gain: float, omega: float) -> float:
    """|f| of one member at one frequency from python-control (independent of the package)."""
    P = complex(np.squeeze(control.tf(num, den)(1j * omega)))
    L = gain * P
    return abs({"stability": L / (1 + L), "output_disturbance": 1 / (1 + L), "input_disturbance": P / (1 + L)}[kind])


# --------------------------------------------------------------------------------------------
# enclosures
# --------------------------------------------------------------------------------------------

def test_interval_operations_contain_every_sampled_result():
    rng = np.random.default_rng(0)
    a_lo, b_lo = rng.normal(size=500), rng.normal(size=500)
    a = E.Interval(a_lo, a_lo + rng.random(500))
    b = E.Interval(b_lo, b_lo + rng.random(500))
    for _ in range(50):
        x = a.lo + rng.random(500) * (a.hi - a.lo)
        y = b.lo + rng.random(500) * (b.hi - b.lo)
        for iv, v in ((a + b, x + y), (a - b, x - y), (a * b, x * y), (a.square(), x * x)):
            assert np.all((iv.lo <= v) & (v <= iv.hi))
        q = a / b
        assert np.all((q.lo <= x / y) & (x / y <= q.hi))
    # outward rounding: 0.1 + 0.2 is not representable; the enclosure is strictly wider
    s = E.Interval.point(np.array([0.1])) + 0.2
    assert s.lo[0] < 0.1 + 0.2 < s.hi[0]


def test_zpk_sector_and_tail_bound_contain_the_response():
    z = np.array([-1.0, -3 + 4j, -3 - 4j, 2.0])
    p = np.array([-0.5, -10 + 30j, -10 - 30j, -100.0, 0.0])
    k = -2.5
    w_lo = np.geomspace(1e-2, 1e3, 60)
    w_hi = 1.3 * w_lo
    sec = E.zpk_sector(z, p, k, w_lo, w_hi)
    for f in np.linspace(0, 1, 51):
        w = w_lo + f * (w_hi - w_lo)
        v = np.squeeze(control.zpk(z, p, k)(1j * w))
        assert np.all((np.abs(v) >= sec.r.lo) & (np.abs(v) <= sec.r.hi))
        assert np.all(sec.t.lo + np.mod(np.angle(v) - sec.t.lo, 2 * np.pi) <= sec.t.hi)
    w = np.geomspace(200.0, 1e7, 5000)
    mag = np.abs(np.squeeze(control.zpk(z, p, k)(1j * w)))
    for w_b, bound in zip((200.0, 1e3), E.zpk_tail_bound(z, p, k, np.array([200.0, 1e3]))):
        assert mag[w >= w_b].max() <= bound


def test_sup_t_and_sup_s_are_the_maxima_over_a_sector():
    sec = E.Sector(E.Interval(np.array([0.5, 2.0, 0.0]), np.array([0.8, 3.0, 0.5])),
                   E.Interval(np.array([-3.0, -2.0, -10.0]), np.array([-2.5, -1.0, 10.0])))
    r = np.linspace(0, 1, 401)[:, None]
    t = np.linspace(0, 1, 401)[None, :]
    for i in range(3):
        L = (sec.r.lo[i] + r * (sec.r.hi[i] - sec.r.lo[i])) * np.exp(1j * (sec.t.lo[i] + t * (sec.t.hi[i] - sec.t.lo[i])))
        for sup, f in ((E.sup_t(sec)[i], L / (1 + L)), (E.sup_s(sec)[i], 1 / (1 + L))):
            assert np.abs(f).max() <= sup <= np.abs(f).max() * (1 + 1e-4)  # the grid max is within 1e-4


def test_interval_tf_enclosure_and_tail_contain_sampled_members():
    fam = qft.IntervalTF.from_intervals(num=[(0.05, 0.07), (1.1, 1.2), (2.3, 3.0)],
                                        den=[(1, 1), (25.0, 26.0), (95.0, 105.0), (35.0, 45.0)])
    plant = IntervalTFPlant(fam)
    rng = np.random.default_rng(1)
    n = 200
    lo = plant.lo + 0.5 * rng.random((n, 6)) * (plant.hi - plant.lo)
    hi = lo + 0.5 * rng.random((n, 6)) * (plant.hi - lo)
    w_lo = np.geomspace(1e-2, 1e4, n)
    w_hi = np.where(np.arange(n) % 10 == 0, np.inf, 1.2 * w_lo)
    sec = plant.enclose(lo, hi, w_lo, w_hi)
    for _ in range(20):
        x = lo + rng.random((n, 6)) * (hi - lo)
        w = np.where(np.isfinite(w_hi), w_lo + rng.random(n) * (np.where(np.isfinite(w_hi), w_hi, w_lo) - w_lo),
                     w_lo * 10 ** (3 * rng.random(n)))
        v = plant.evaluate(x, w)
        assert np.all((np.abs(v) >= sec.r.lo) & (np.abs(v) <= sec.r.hi))
        assert np.all(sec.t.lo + np.mod(np.angle(v) - sec.t.lo, 2 * np.pi) <= sec.t.hi)
    # the member path agrees with python-control
    m = plant.member(x[0])
    assert abs(complex(np.squeeze(m(1j * w[0]))) - v[0]) <= 1e-12 * abs(v[0])


# --------------------------------------------------------------------------------------------
# known answers
# --------------------------------------------------------------------------------------------

def test_closed_form_supremum_is_bracketed_and_a_lower_limit_fails():
    sup = _sup_t()
    ok = certify_spec(_second_order(), control.tf([1], [1]), qft.robust_stability(6.0), rtol=1e-4)
    assert ok.status == "holds"
    assert ok.attained <= sup <= ok.worst <= sup * (1 + 2e-4)
    bad = certify_spec(_second_order(), control.tf([1], [1]), qft.robust_stability(5.7))
    assert bad.status == "fails"
    cx = bad.counterexample
    value = _value("stability", [cx["parameters"]["num[0]"]], [1, cx["parameters"]["den[1]"], 1], 1.0, cx["omega"])
    assert value == pytest.approx(cx["value"], rel=1e-12) and value > 5.7


def test_thin_margin_is_certified():
    spec = qft.robust_stability(_sup_t() * 1.002)
    cert = certify_spec(_second_order(), control.tf([1], [1]), spec)
    assert cert.status == "holds" and cert.worst <= spec.limit and cert.counterexample is None


def test_a_violation_between_two_grid_frequencies_is_found():
    # a resonance 0.2 % wide at 1.05 rad/s: the 200-point grid over two decades misses it
    plant = IntervalTFPlant(qft.IntervalTF.from_intervals(num=[(1.0, 1.01)], den=[(1, 1), (0.002, 0.0021), (1, 1)]))
    G = control.tf([0.1], [1])
    w = np.geomspace(0.1, 10.0, 200)
    grid = max(np.max(np.abs(np.squeeze((0.1 * f) / (1 + 0.1 * f)))) for f in
               (control.tf([k], [1, c, 1])(1j * w) for k in (1.0, 1.01) for c in (0.002, 0.0021)))
    assert grid < 10.0  # a sampled check on the grid passes
    cert = certify_spec(plant, G, qft.robust_stability(10.0))
    assert cert.status == "fails"
    cx = cert.counterexample
    value = _value("stability", [cx["parameters"]["num[0]"]], [1, cx["parameters"]["den[1]"], 1], 0.1, cx["omega"])
    assert value > 10.0
    i = np.searchsorted(w, cx["omega"])
    assert w[i - 1] < cx["omega"] < w[i]


def test_other_kinds_and_undecided_with_remaining_cells():
    plant, G = _second_order(), control.tf([1], [1])
    out = certify_specs(plant, G, [qft.input_disturbance(6.0, name="ps"), qft.output_disturbance(10.0, (0.0, 5.0))])
    assert out["ps"].status == "holds"          # |P S| = |T| for G = 1
    assert out["ps"].worst == pytest.approx(_sup_t(), rel=2e-3)
    assert out["output_disturbance"].status == "holds" and out["closed_loop_stability"].status == "holds"
    tiny = certify_spec(plant, G, qft.robust_stability(_sup_t() * 1.0001), max_cells=500)
    assert tiny.status == "undecided" and tiny.remaining
    assert tiny.to_json()["n_remaining"] == len(tiny.remaining)
    with pytest.raises(TypeError, match="callable"):
        certify_spec(plant, G, qft.robust_stability(lambda w: 2.0 + 0 * w))


@pytest.mark.parametrize("k_max, status", [(7.0, "holds"), (10.0, "fails")])
def test_stability_by_zero_exclusion(k_max, status):
    # 1 + k/(s+1)^3: stable exactly for k < 8 (Routh)
    plant = IntervalTFPlant(qft.IntervalTF.from_intervals(num=[(1.0, k_max)], den=[(1, 1), (3, 3), (3, 3), (1, 1)]))
    cert = certify_stability(plant, control.tf([1], [1]))
    assert cert.status == status
    if status == "fails":
        k = cert.counterexample["parameters"]["num[0]"]
        assert k > 8.0
        assert np.max(np.roots([1, 3, 3, 1 + k]).real) > 0
    else:
        assert cert.worst > 0


# --------------------------------------------------------------------------------------------
# the actuator
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def box():
    from trilayer.runtime.model import params
    from trilayer.runtime.model.plant_box import ActuatorBox
    from trilayer.runtime.paper.tables import eq11

    return ActuatorBox(params.paper(), eq11(), (0.0, 30e-6), units="mm")


def test_rank_one_residues_enclose_the_fem_residues(box):
    from trilayer.runtime.model import fem

    m = np.array([0.0, 1e-6, 10e-6, 30e-6, 1e-3])
    lam = box.eigenvalues(m).T
    r = box.residues(E.Interval(lam, lam))
    ref = fem.from_parameters(box.params, tip_mass=m).residues.T
    assert np.all((r.lo <= ref) & (ref <= r.hi))
    assert np.max((r.hi - r.lo) / np.abs(ref)) < 1e-4  # the 1e-10 widening, amplified by cancellation


def test_actuator_enclosure_contains_the_plant_family_response(box):
    rng = np.random.default_rng(2)
    n = 120
    lo = box.lo + 0.6 * rng.random((n, 7)) * (box.hi - box.lo)
    hi = lo + 0.3 * rng.random((n, 7)) * (box.hi - lo)
    w_lo = np.geomspace(0.1, 1e5, n)
    w_hi = w_lo * (1 + 0.05 * rng.random(n))
    sec = box.enclose(lo, hi, w_lo, w_hi)
    for _ in range(10):
        x = lo + rng.random((n, 7)) * (hi - lo)
        w = w_lo + rng.random(n) * (w_hi - w_lo)
        v = box.evaluate(x, w)
        assert np.all((np.abs(v) >= sec.r.lo) & (np.abs(v) <= sec.r.hi))
        assert np.all(sec.t.lo + np.mod(np.angle(v) - sec.t.lo, 2 * np.pi) <= sec.t.hi)
    ref = np.diag(box.family(x[:8]).response(w[:8]))   # the package's plant path
    assert np.allclose(box.evaluate(x[:8], w[:8]), ref, rtol=1e-12, atol=0)
    tail = box.enclose(box.lo[None], box.hi[None], np.array([1e6]), np.array([np.inf]))
    w = np.geomspace(1e6, 1e9, 50)
    assert np.abs(box.evaluate(np.repeat(box.hi[None], 50, 0), w)).max() <= tail.r.hi[0]


def test_paper_design_fails_with_checked_counterexamples(actuator_problem):
    from trilayer.runtime.paper import actuator_control as ac
    from trilayer.runtime.paper.certification import certified_json, certify_design

    certs = certify_design(actuator_problem, ac.paper_design(), time_limit=2.0)
    assert certs["robust_stability"].status == "fails"
    assert certs["input_disturbance"].status == "fails"
    for name in ("robust_stability", "output_disturbance", "input_disturbance"):
        cx = certs[name].counterexample
        if cx is not None:
            assert cx["checked"] == pytest.approx(cx["value"], rel=1e-9) and cx["value"] > cx["limit"]
            assert set(cx["parameters"]) == {"a1", "a2", "a3", "b1", "b2", "b3", "tip_mass_kg"}
    doc = certified_json(certs)
    assert set(doc) == {"closed_loop_stability", "robust_stability", "output_disturbance", "input_disturbance"}


def test_automatic_design_stability_and_input_disturbance_certified(actuator_problem, actuator_design):
    from trilayer.runtime.paper.certification import actuator_box

    b = actuator_box(actuator_problem)
    stab = certify_stability(b, actuator_design.controller, time_limit=20.0)
    assert stab.status == "holds"
    spec = actuator_problem.frequency_specs[2]
    cert = certify_spec(b, actuator_design.controller, spec, rtol=0.05, time_limit=30.0, batch=512)
    assert cert.status == "holds" and cert.worst <= 0.1


def test_report_section_and_design_json_entry():
    from trilayer.runtime.paper import actuator_control as ac
    from trilayer.runtime.report import certified_sections
    from trilayer.runtime.report.control_sections import ControlResults
    from trilayer.runtime.report.html import Report

    prob = ac.problem(n_random=0)
    paper = ac.paper_design()
    evaluation = ac.evaluate(prob, paper)
    control = ControlResults(prob, {"automatic": paper}, {"automatic": evaluation}, {}, None, ())
    off = Report("t")
    assert certified_sections.section(off, control, certify=False) is None
    assert off._json["design"]["certified"] is None
    on = Report("t")
    lines = []
    res = certified_sections.section(on, control, certify=True, time_limit=1.0, say=lines.append)
    doc = on._json["design"]["certified"]
    assert set(doc) == set(res["automatic"]) and len(lines) == 4
    assert doc["robust_stability"]["status"] == "fails" and doc["robust_stability"]["counterexample"]
    for entry in doc.values():
        assert entry["status"] in ("holds", "fails", "undecided")
    rows = on._tables["certified"].rows
    assert [r[1] for r in rows] == list(doc)
    sampled = {r[1]: r[4] for r in rows}
    assert sampled["robust_stability"] == evaluation.checks["robust_stability"]["achieved"]
