"""The paper's control problem: automatic design meets every spec on the dense sampling; the
paper's design is evaluated consistently; design.json, current and distributed checks."""

import json

import control
import numpy as np
import pytest

from trilayer.runtime.paper import actuator_control as ac
from trilayer.runtime.paper.tables import EQ40, EQ41
from trilayer.runtime.model import params


@pytest.fixture(scope="module")
def prob(actuator_problem):
    return actuator_problem                  # the full dense check: 128 vertices + 500 random


@pytest.fixture(scope="module")
def auto(actuator_design):
    return actuator_design                   # designed once per session (tests/conftest.py)


@pytest.fixture(scope="module")
def evals(prob, auto):
    return {"paper": ac.evaluate(prob, ac.paper_design()), "automatic": ac.evaluate(prob, auto)}


def test_problem_sampling_and_specs(prob):
    fam = prob.family
    assert prob.n_vertices == 128 and fam.n_plants == 128 + 500
    assert set(np.unique(fam.tip_mass[:128])) == {0.0, 30e-6}
    assert np.all((fam.tip_mass[128:] >= 0) & (fam.tip_mass[128:] <= 30e-6))
    assert prob.output_unit == "mm" and fam.output_unit == "mm/V"
    assert prob.alpha == params.paper().alpha
    dc = np.abs(fam.response(np.array([1e-6]))[:, 0])
    assert 6.0 < dc.min() and dc.max() < 12.0           # ~8.5 mm/V
    lo, hi = prob.disturbance_band
    assert lo > 0 and hi >= 2 * np.pi
    labels = [s.label for s in prob.frequency_specs]
    assert labels == ["robust_stability", "output_disturbance", "input_disturbance"]
    # first mode 89 rad/s unloaded, 24.8 rad/s at 30 mg
    f1 = prob.design_family.beam.omega[0]
    assert f1.max() == pytest.approx(89.0, rel=0.01) and f1.min() == pytest.approx(24.8, rel=0.01)


def test_problem_rejects_bad_input():
    with pytest.raises(ValueError, match="n_random"):
        ac.problem(n_random=-1)
    with pytest.raises(ValueError, match="tip_mass_range"):
        ac.problem(tip_mass_range=(30e-6, 0.0))
    with pytest.raises(ValueError, match="disturbance_band"):
        ac.problem(disturbance_band=(0.0, 1.0))
    with pytest.raises(TypeError, match="Parameters"):
        ac.problem(p={"alpha": 1e-10})


def test_paper_design_is_eq40_eq41():
    d = ac.paper_design()
    w = np.geomspace(1e-2, 1e6, 50)
    G = control.tf(*EQ40)
    F = control.tf(*EQ41)
    np.testing.assert_allclose(d.controller.at_omega(w), G(1j * w), rtol=1e-7)
    np.testing.assert_allclose(d.prefilter.at_omega(w), F(1j * w), rtol=1e-9)
    assert abs(d.controller.at_omega(1e5)) == pytest.approx(1.3e8, rel=0.02)


def test_automatic_design_meets_every_spec_on_the_dense_sampling(evals):
    ev = evals["automatic"]
    checks = ev.checks
    assert list(checks) == list(ac.SPEC_NAMES)
    failed = {k: v for k, v in checks.items() if not v["passed"]}
    assert not failed, failed
    assert checks["closed_loop_stability"]["achieved"] < 0
    assert checks["robust_stability"]["achieved"] <= 1.1
    assert checks["output_disturbance"]["achieved"] <= 0.1
    assert checks["input_disturbance"]["achieved"] <= 0.1
    assert checks["step_overshoot"]["achieved"] <= 0.05
    assert checks["step_settling_time"]["achieved"] <= 0.4
    assert checks["steady_state_error"]["achieved"] <= 0.02
    # every member individually, not only the reported worst
    st = ev.check.step
    assert np.all(ev.check.stability.stable)
    assert np.all(st.overshoot <= 0.05) and np.all(st.settling_time <= 0.4)
    assert all(fc.family_passed for fc in ev.check.frequency)
    # less high-frequency controller gain than the paper's Eq. (40)
    assert ev.cost["G_1e5"] < evals["paper"].cost["G_1e5"]


def test_automatic_design_meets_every_spec_with_another_optimiser_budget(prob):
    """The verdict does not hinge on one optimiser path. ``maxiter`` changes every refinement's
    path (the Nelder-Mead polish spends its whole budget). 2000 once gave a design whose steps
    failed in simulation. On an AMD EPYC (AVX-512) the default 1500 once gave an unstable loop:
    SLSQP's line searches spent the whole refinement budget, so no polish ran. The SQP now gets a
    quarter of it. Judged on the dense sampling, as the default design is."""
    d = ac.automatic_design(prob, maxiter=2000)
    assert d.info["family_passed"] and d.info["loop_feasible"], d.info["loop_shaping"]
    checks = ac.evaluate(prob, d).checks
    failed = {k: v for k, v in checks.items() if not v["passed"]}
    assert not failed, failed


def _seed_scaled_by(factors):
    """The automatic design's seed structure with every pole and zero frequency, damping and gain
    multiplied by the next of ``factors`` (a stand-in for another machine's rounding)."""
    import dataclasses

    from trilayer.runtime.paper import designs
    from trilayer.runtime.qft import Controller

    original = designs._seed_structure

    def perturbed(prob):
        it = iter(factors)
        return Controller(tuple(
            type(e)(**{f.name: getattr(e, f.name) * next(it) if isinstance(getattr(e, f.name), float)
                       else getattr(e, f.name) for f in dataclasses.fields(e)})
            for e in original(prob).elements))

    return perturbed


def test_automatic_design_meets_every_spec_from_a_seed_changed_by_1e_12(prob, monkeypatch):
    """The verdict does not hinge on the last bits of the seed. On an AMD EPYC, 8 of 70 seeds
    changed by relative 1e-12 or 1e-9 (as another machine's rounding changes the path) ended on
    a loop that fails. This one, like four others, on a loop (cost of feedback 1.4e9) that
    passes every frequency check, yet whose steps settle in 0.43 s (limit 0.4) with any
    prefilter; two on a degenerate, unstable loop; one outside its bounds. The design now
    shapes the loop again from a restart near the seed when the loop fails its checks. Judged
    on the dense sampling, as the default design is."""
    from trilayer.runtime.paper import designs

    factors = 1.0 + 1e-12 * np.random.default_rng(10).standard_normal(32)
    monkeypatch.setattr(designs, "_seed_structure", _seed_scaled_by(factors))
    d = ac.automatic_design(prob)
    assert d.info["family_passed"] and d.info["step_specs_met_on_vertices"], d.info["loop_shaping"]
    checks = ac.evaluate(prob, d).checks
    failed = {k: v for k, v in checks.items() if not v["passed"]}
    assert not failed, failed


def test_automatic_design_shapes_again_when_no_prefilter_meets_the_step_specs(prob, monkeypatch):
    """The restart itself, machine-independently: the first loop's prefilter is reported as
    missing the step specs, so the loop is shaped again from a restart near the seed, whose
    design is returned and said so."""
    from trilayer.runtime.paper import designs

    calls = []

    def first_fails(*args):
        F, pre, band, ok = real(*args)
        calls.append(ok)
        return F, pre, band, ok and len(calls) > 1

    real = designs._prefilter
    monkeypatch.setattr(designs, "_prefilter", first_fails)
    lines = []
    d = ac.automatic_design(prob, progress=lines.append)
    # one verdict per shaped loop (the first forced to fail); on this machine the first restart's
    # loop passes, elsewhere a later one may: the count, not the number, is the invariant
    assert designs.RESTARTS >= 1 and d.info["restarts"] == len(calls) - 1 >= 1
    assert d.info["step_specs_met_on_vertices"] == calls[-1]
    assert any("not accepted: restart 1 of" in line for line in lines), lines


def test_paper_design_robust_stability_matches_python_control(prob, evals):
    """The paper design's |T| peak on a vertex member, brute force with python-control."""
    ev = evals["paper"]
    fc = ev.check.frequency[0]
    i = 1                                                  # first vertex, 30 mg
    assert prob.family.tip_mass[i] == 30e-6
    P = prob.family.member(i)
    G = control.zpk(ac.paper_design().controller.zeros, ac.paper_design().controller.poles,
                    ac.paper_design().controller.gain)
    w0 = fc.worst_omega[i]
    w = np.concatenate([np.geomspace(1e-3, 1e8, 20001), w0 * np.linspace(0.98, 1.02, 4001)])
    L = np.squeeze(P(1j * w)) * np.squeeze(G(1j * w))
    brute = np.abs(L / (1 + L)).max()
    assert fc.worst_magnitude[i] == pytest.approx(brute, rel=1e-4)
    assert ev.checks["robust_stability"]["achieved"] >= brute * (1 - 1e-9)


def test_checks_are_strict_json_and_paper_values_consistent(evals):
    for ev in evals.values():
        json.dumps(ev.checks, allow_nan=False)
        for v in ev.checks.values():
            assert set(v) == {"required", "achieved", "passed"}
            assert isinstance(v["passed"], bool)
    paper = evals["paper"]
    # the numbers are what they are; they must agree with the per-member data
    st = paper.check.step
    assert paper.checks["step_overshoot"]["achieved"] == pytest.approx(float(st.overshoot.max()))
    assert paper.checks["steady_state_error"]["achieved"] == pytest.approx(
        float(st.steady_state_error.max()))
    assert paper.cost["G_1e5"] == pytest.approx(abs(control.tf(*EQ40)(1e5j)), rel=1e-6)


def test_design_json_schema_and_zpk_round_trip(prob, auto, evals):
    d = ac.design_json(prob, auto, evals["automatic"])
    text = json.dumps(d, allow_nan=False)
    d = json.loads(text)
    assert set(d) == {"output_unit", "alpha", "tip_mass_range_kg", "disturbance_band_rad_s",
                      "controller", "prefilter", "checks"}
    assert d["output_unit"] == "mm" and d["tip_mass_range_kg"] == [0.0, 30e-6]
    assert d["disturbance_band_rad_s"] == list(prob.disturbance_band)
    for key, ctrl in (("controller", auto.controller), ("prefilter", auto.prefilter)):
        z = [complex(a, b) for a, b in d[key]["zeros"]]
        p = [complex(a, b) for a, b in d[key]["poles"]]
        rebuilt = control.zpk(z, p, d[key]["gain"])
        w = np.geomspace(1e-2, 1e6, 40)
        np.testing.assert_allclose(np.squeeze(rebuilt(1j * w)), ctrl.at_omega(w), rtol=1e-6)
    for name, v in d["checks"].items():
        assert set(v) == {"required", "achieved"}


def test_current_is_admittance_times_voltage(prob, evals):
    """I = Y(s) u: the current output of the plant against python-control's forced response of
    Y on one member (plant input a sampled sine, exact under the same first-order hold)."""
    from trilayer.runtime.qft import simulate_family

    i = 7
    sub = prob.family.subset(np.array([i]))
    t = ac.SIGNAL_TIME
    u = ac.sine_reference(t)
    res = simulate_family(ac.open_loop(ac.current_family(sub)), t,
                          input_disturbance=u)
    Y = control.tf(prob.family.num[i], prob.family.den[i])
    ref = np.squeeze(control.forced_response(Y, T=t, U=u).outputs)
    np.testing.assert_allclose(res.extra[0][0], ref, rtol=1e-7, atol=1e-9 * np.abs(ref).max())
    # and the displacement output of the same family is the plant's
    ref_y = np.squeeze(control.forced_response(prob.family.member(i), T=t, U=u).outputs)
    np.testing.assert_allclose(res.output[0], ref_y, rtol=1e-6, atol=1e-8 * np.abs(ref_y).max())
    # the closed-loop evaluation reports the same current output (a second plant output)
    assert evals["automatic"].check.responses["sines"].extra.shape[0] == 1


def test_comparison_rows(prob, evals):
    cols, rows = ac.comparison_rows(prob, evals)
    assert cols[:3] == ["spec", "quantity", "required"] and "automatic" in cols and "paper" in cols
    names = [r[0] for r in rows]
    assert names[:len(ac.SPEC_NAMES)] == list(ac.SPEC_NAMES)
    assert "G_1e5" in names and "peak_voltage_sines" in names and "peak_current_square" in names
    assert all(len(r) == len(cols) for r in rows)
    with pytest.raises(ValueError):
        ac.comparison_rows(prob, {})


def test_distributed_check_nyquist_agrees_with_series_stand_in(auto):
    res = ac.distributed_check(auto, box={"D": 0.1}, n_terms=8)
    assert set(res.worst) == {"table1", "table2_identified"}
    assert len(res.members) == 2 * 3 * 2                  # bases x (centre + 2 corners) x masses
    for m in res.members:
        assert m["stable"] == m["stable_series"], m
        assert np.isfinite(m["robust_stability"])


def test_figures(prob, evals):
    from trilayer.runtime.report import figures_control

    figs = figures_control.figures(prob, None, evals)
    kinds = ("nichols", "step", "tracking_frequency", "input_disturbance", "disturbance_effort",
             "sines", "square")
    assert set(figs) == {"templates"} | {f"{d}_{k}" for d in evals for k in kinds}
    for name, fig in figs.items():
        assert fig.axes and fig.get_layout_engine() is None, name  # no constrained layout
        for ax in fig.axes:
            assert ax.get_ylabel().endswith(")") and "(" in ax.get_ylabel(), (name, ax.get_ylabel())
            assert ax.get_xlabel() == "" or (ax.get_xlabel().endswith(")") and "(" in ax.get_xlabel())
            legend = ax.get_legend()
            assert legend is None or legend._loc != 0, name  # never loc="best"
        # the x axis of every column is labelled somewhere
        assert any(ax.get_xlabel() for ax in fig.axes), name
        assert fig.axes[0].get_title() or fig._suptitle is not None, name
    # families are envelopes: the step figure's fill is the member-wise min/max of the outputs
    res = evals["automatic"].check.responses["step"]
    ax = figs["automatic_step"].axes[0]
    (fill,) = [c for c in ax.collections if c.get_gid() == "family_range"]
    n_t = res.time.size
    verts = fill.get_paths()[0].vertices
    np.testing.assert_allclose(verts[1:n_t + 1, 1], res.output.min(axis=0))
    np.testing.assert_allclose(verts[n_t + 2:2 * n_t + 2, 1][::-1], res.output.max(axis=0))
    assert len(ax.lines) <= 4  # range, worst member, tolerance: not one line per member
    assert f"range of {res.output.shape[0]} members" in [t.get_text() for t in ax.get_legend().get_texts()]
    # the Nichols chart: bound curves, the loop with its marked design frequencies, the
    # critical point, and a phase view that holds the whole visible loop
    ax = figs["automatic_nichols"].axes[0]
    assert sum(c.get_gid() == "bound_above" for c in ax.collections) >= 2
    assert any(ln.get_gid() == "critical_point" for ln in ax.lines)
    marks = [t.get_text() for t in ax.texts if t.get_gid() == "loop_mark"]
    assert marks and all(t.endswith(" rad/s") for t in marks)
    loop = next(ln for ln in ax.lines if ln.get_label().startswith("nominal loop"))
    x, y = loop.get_xdata(), loop.get_ydata()
    seen = (y >= ax.get_ylim()[0]) & (y <= ax.get_ylim()[1])
    assert ax.get_xlim()[0] <= x[seen].min() and x[seen].max() <= ax.get_xlim()[1]
    # the templates are outlined, their point clouds rasterized
    ax = figs["templates"].axes[0]
    assert ax.collections and all(c.get_rasterized() for c in ax.collections)
    outlines = [ln for ln in ax.lines if ln.get_label().endswith("rad/s")]
    assert len(outlines) == len(ax.collections) == len(figures_control.TEMPLATE_OMEGA)
    for ring, cloud in zip(outlines, ax.collections):  # closed, through member points
        xy = ring.get_xydata()
        assert np.array_equal(xy[0], xy[-1])
        pts = cloud.get_offsets()
        assert pts.shape[0] == prob.design_family.n_plants
        assert all(np.any(np.all(pts == p, axis=1)) for p in xy)


def test_nichols_bounds_are_the_design_bounds_at_the_shown_frequencies(prob):
    """The Nichols figure computes its 8 bounds alone: bounds are per frequency, so they equal
    those of a larger design set at the same frequencies (to rounding)."""
    from trilayer.runtime.report.figures_control import NICHOLS_OMEGA

    w = ac.DESIGN_OMEGA
    assert np.array_equal(NICHOLS_OMEGA, w[::15]) and NICHOLS_OMEGA.size == 8
    together = ac.design_bounds(prob, w[[0, 15, 30, 31]])
    for k, i in enumerate((0, 15, 30, 31)):
        alone = ac.design_bounds(prob, w[[i]]).combined[0]
        assert alone.omega == together.combined[k].omega == w[i]
        np.testing.assert_allclose(alone.intervals, together.combined[k].intervals, rtol=1e-12, atol=1e-12)


def test_one_per_cell_keeps_one_member_per_sub_pixel_cell():
    from trilayer.runtime.report.figures_control import _one_per_cell

    rng = np.random.default_rng(1)
    x, y = rng.uniform(-300, 0, 5000), rng.uniform(-100, 20, 5000)
    x[1000:] = x[:4000] + 1e-6  # near-coincident copies
    y[1000:] = y[:4000]
    keep = _one_per_cell(x, y, (300.0, 120.0))
    cells = {(int(np.floor(a / 0.15)), int(np.floor(b / 0.06))) for a, b in zip(x, y)}
    assert len(keep) == len(cells) and np.all(np.diff(keep) > 0)


def test_automatic_design_stability_by_nyquist_on_the_vertices(prob, auto, evals):
    """Independent of the eigenvalue computation (stiff, lightly damped loop): the Nyquist
    criterion on every vertex member's frequency response."""
    from trilayer.runtime.qft import closed_loop_stability

    fam = prob.family
    for i in range(0, prob.n_vertices, 3):
        one = fam.subset(np.array([i]))
        rep = closed_loop_stability(lambda w, one=one: one.response(w)[0], auto.controller)
        assert rep.family_stable and rep.method == "nyquist", (i, rep)
    # the test can fail: a pure gain of 13 meets every magnitude spec on the family (research
    # note) but its loop encircles -1 twice (closed-loop poles at +14 1/s)
    one = fam.subset(np.array([1]))
    from trilayer.runtime.qft import Controller, Gain
    bad = closed_loop_stability(lambda w: one.response(w)[0], Controller((Gain(13.0),)))
    assert not bad.family_stable and bad.unstable[0] == 2
    # the slowest closed-loop poles are the lightly damped pair next to G's complex zeros
    st = evals["automatic"].check.stability
    i = st.worst_member
    p = st.poles[:, i]
    slow = p[np.argmax(p.real)]
    zc = [e for e in auto.controller.elements if type(e).__name__ == "ComplexZero"][0]
    assert abs(abs(slow) - zc.omega_n) < 0.05 * zc.omega_n


def test_automatic_design_passes_its_dense_check_with_one_blas_thread(prob, auto):
    """The design does not depend on the BLAS thread count. With one OpenBLAS thread the loop
    shaper used to take another optimisation path and end on a complex zero pair at damping
    0.006 at 47 rad/s, inside the first mode's range (24.8..89 rad/s): every sampled bound held,
    yet 462 of the 628 members (those with the mode below ~56 rad/s) were unstable. The cure is
    the shaper's damping floor (no controller element sharper than the plant's modes).
    Reference independent of the package's stability code: the Nyquist winding count of
    ``1 + P_i G`` on a dense grid (numpy, unwrapped phase) for members across the mode range."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    with threadpoolctl.threadpool_limits(1):
        d = ac.automatic_design(prob)
    assert d.info["family_passed"] and d.info["family_stable"], d.info["design_check_frequency"]
    G = d.controller
    # the same design as the session's (default BLAS threads): the shaper's path no longer
    # depends on the thread count
    w_cmp = np.geomspace(1e-2, 1e7, 200)
    np.testing.assert_allclose(G.at_omega(w_cmp), auto.controller.at_omega(w_cmp), rtol=1e-6)
    f1 = prob.family.beam.omega[0]
    assert prob.nominal.beam.omega[0][0] == pytest.approx(f1.max())
    # the sharpest controller feature is no sharper than the plant's first mode (damping 0.03)
    cz = G.zeros[np.abs(G.zeros.imag) > 0]
    assert cz.size and np.all(-cz.real / np.abs(cz) >= 0.03 * (1 - 1e-6))
    # members across the mode range, the vertices first
    pick = np.unique(np.concatenate([np.arange(0, prob.n_vertices, 16),
                                     np.argsort(f1)[:: max(1, f1.size // 24)]]))
    w = np.geomspace(1e-4, 1e9, 60_001)
    L = prob.family.subset(pick).response(w) * G.at_omega(w)[None, :]
    f = 1.0 + L
    step = np.angle(f[:, 1:] / f[:, :-1])
    assert np.abs(step).max() < 0.5                        # the grid resolves every curve
    # open loop: no right half-plane pole, one integrator (the indentation adds -pi/2 twice)
    total = 2.0 * step.sum(axis=1) - np.pi
    encirclements = np.rint(-total / (2 * np.pi)).astype(int)
    assert np.all(encirclements == 0), dict(zip(f1[pick][encirclements != 0], encirclements[encirclements != 0]))


def _fourier_step(members, G, F, t):
    """Unit-step response of ``F T`` from its frequency response alone (no state space):
    ``y(t) = (2/pi) int_0^inf Re(F T)(j w) sin(w t) / w dw`` for a causal stable loop,
    trapezoid rule on 0..2000 rad/s in 0.005 rad/s steps (the lightly damped closed-loop
    pairs near 25 rad/s are 1.5 rad/s wide) and a geometric grid up to 1e8 rad/s. Checked
    against a 40-digit ``mpmath.expm`` of the closed loop to 1e-7 on the two members below."""
    w = np.concatenate([np.linspace(0.0, 2000.0, 400001)[1:], np.geomspace(2000.0, 1e8, 200001)[1:]])
    from trilayer.runtime.qft import closed_loop_response

    H = closed_loop_response(members.response(w), G, w) * F.at_omega(w)[None]
    wf = np.concatenate([[0.0], w])
    g = [np.concatenate([np.full((H.shape[0], 1), x), H.real * np.sin(w * x) / w], axis=1) for x in t]
    return np.stack([2.0 / np.pi * np.trapezoid(v, wf, axis=1) for v in g], axis=1)


def _high_gain_design(which):
    """Two automatic designs written out: ``"401df6c"``, main's ``automatic_design(prob,
    maxiter=2000)`` at that commit (the 'fragile step specs' of issue 12: with the controller
    realised as a cascade its simulated steps overshot by 4.9, 3000: 135), and ``"0fde787"``,
    the same call at that commit on the development machine, whose two fast poles are 0.3 %
    apart (as partial fractions their residues cancel; :func:`parallel_realisation` chains them)."""
    from trilayer.runtime.qft import (ComplexPole, ComplexZero, Controller, Gain, Integrator,
                                      RealPole, RealZero)
    if which == "401df6c":
        zc = ComplexZero(24.822658403325356, 0.04064630123176645)
        G = Controller((Gain(61.19705301560856), Integrator(1), RealZero(5.999999999999999), zc,
                        RealZero(312.3758412596645), RealZero(11367.41218551301),
                        RealPole(137.77276435391562), RealPole(2593.392693463695),
                        RealPole(1439803.218498759), RealPole(444975.56926316314),
                        RealPole(383350.40720213536)))
        F = Controller((Gain(1.0), RealPole(12.849814378638612), zc, ComplexPole(zc.omega_n, 0.7),
                        RealPole(60.0), RealPole(60.0)))
    else:
        zc = ComplexZero(24.751463957092618, 0.037909971976172636)
        G = Controller((Gain(61.58178193450534), Integrator(1), RealZero(5.999999999999999), zc,
                        RealZero(141.96473433990903), RealZero(7925.863572995756),
                        RealPole(70.54109358818442), RealPole(1867.694409933508),
                        RealPole(405260.7955617206), RealPole(406575.566143606),
                        RealPole(1458468.9197602363)))
        F = Controller((Gain(1.0), RealPole(12.732970760982203), zc, ComplexPole(zc.omega_n, 0.7),
                        RealPole(60.0), RealPole(60.0)))
    return G, F


@pytest.mark.parametrize("which", ["401df6c", "0fde787"])
def test_step_simulation_of_a_maxiter_2000_design_matches_a_frequency_domain_reference(prob, which):
    """Step simulations of high-gain automatic designs (zpk gain ~4.5e14) against the step
    responses of the 30 mg and 0 mg vertex members from the frequency response alone
    (:func:`_fourier_step`), which settle (y(1.2 s) within 0.3 % of 1). With the controller
    realised as a cascade inside the loop, the closed loop was so non-normal that the double
    exponential was wrong: spectral radius of phi 1.02 and divergent steps for ``"401df6c"``,
    errors of 4.7e-3 for ``"0fde787"``. With the parallel realisation of the controller
    (:func:`~trilayer.runtime.qft.realisation.parallel_realisation`) both agree to 2e-7 (the
    reference's own accuracy, measured on the development machine); the bound leaves a wide
    margin for other machines' rounding."""
    from trilayer.runtime.qft import closed_loop_family, simulate_family
    G, F = _high_gain_design(which)
    f1 = prob.family.beam.omega[0][:prob.n_vertices]
    members = prob.family.subset(np.array([int(np.argmin(f1)), int(np.argmax(f1))]))
    t_check = (0.2, 0.4, 0.8, 1.2)
    ref = _fourier_step(members, G, F, t_check)
    assert np.all(np.abs(ref[:, -1] - 1.0) < 3e-3)     # the true responses have settled
    loops = closed_loop_family(members, G, F)
    sim = simulate_family(loops, ac.STEP_TIME, reference=1.0)
    idx = [int(np.argmin(np.abs(ac.STEP_TIME - x))) for x in t_check]
    np.testing.assert_allclose(sim.output[:, idx], ref, atol=1e-5)
    phi = loops.discretised(float(ac.STEP_TIME[1] - ac.STEP_TIME[0]))[0]
    assert np.abs(np.linalg.eigvals(phi)).max() < 1.0
