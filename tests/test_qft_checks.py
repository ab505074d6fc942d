"""Design checks over a plant family (``trilayer.runtime.qft.checks``) against python-control.

The family is the QFT toolbox's Example 1, ``P = k / ((s + a)(s + b))`` with ``k in [1, 10]``,
``a in [1, 5]``, ``b in [20, 30]``; every vectorised result is compared member by member with
python-control (``control.feedback``, evaluation at ``j omega``, ``poles()``, ``step_info``).
"""

from __future__ import annotations

import itertools
import json

import control
import matplotlib

matplotlib.use("Agg")
import matplotlib.figure  # noqa: E402
import mpmath as mp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from trilayer.runtime import qft  # noqa: E402
from trilayer.runtime import qft as an  # noqa: E402
from trilayer.runtime import qft as sim  # noqa: E402

CONTROLLER = control.tf(control.zpk([-3.0], [-60.0, 0.0], 800.0))
PREFILTER = control.tf([25.0], [1.0, 10.0, 25.0])


def example1(n_random: int = 12, seed: int = 0) -> list[tuple[float, float, float]]:
    """Box vertices plus random interior members of (k, a, b)."""
    rng = np.random.default_rng(seed)
    vertices = list(itertools.product((1.0, 10.0), (1.0, 5.0), (20.0, 30.0)))
    inner = list(zip(rng.uniform(1, 10, n_random), rng.uniform(1, 5, n_random), rng.uniform(20, 30, n_random)))
    return vertices + inner


def family_arrays(members: list[tuple[float, float, float]]) -> tuple[np.ndarray, ...]:
    """Batch-last (A, B, C, D) of P = k/((s+a)(s+b)): x1' = -a x1 + u, x2' = x1 - b x2, y = k x2."""
    k, a, b = (np.array(v) for v in zip(*members))
    m = k.size
    A = np.zeros((2, 2, m))
    A[0, 0], A[1, 0], A[1, 1] = -a, 1.0, -b
    B = np.zeros((2, 1, m))
    B[0, 0] = 1.0
    C = np.zeros((1, 2, m))
    C[0, 1] = k
    return A, B, C, np.zeros((1, 1, m))


def tf_member(k: float, a: float, b: float) -> control.TransferFunction:
    return control.tf([k], np.polymul([1.0, a], [1.0, b]))


def reference_closed_loop(kind: str, p: control.TransferFunction) -> control.TransferFunction:
    g, f = CONTROLLER, PREFILTER
    return {"stability": control.feedback(g * p, 1), "sensor_noise": control.feedback(g * p, 1),
            "output_disturbance": control.feedback(1, g * p), "input_disturbance": control.feedback(p, g),
            "control_effort": control.feedback(g, p), "tracking": f * control.feedback(g * p, 1)}[kind]


SPECS = [
    an.ClosedLoopSpec("stability", 1.2),
    an.ClosedLoopSpec("sensor_noise", lambda w: 1.5 + 0.0 * w, band=(1.0, 100.0)),
    an.ClosedLoopSpec("output_disturbance", lambda w: np.maximum(0.02 * w, 0.01), band=(0.0, 10.0)),
    an.ClosedLoopSpec("input_disturbance", 0.1, band=(0.0, 5.0)),
    an.ClosedLoopSpec("control_effort", 1000.0),
    an.TrackingSpec(lower=control.tf([1.0], [1.0, 3.0, 1.0]), upper=control.tf([144.0], [1.0, 12.0, 120.0]),
                     band=(0.0, 20.0)),
]


def test_frequency_checks_match_python_control_per_member():
    members = example1()
    checks = an.check_frequency_specs(family_arrays(members), CONTROLLER, SPECS, PREFILTER, refine=False)
    assert [c.label for c in checks] == [s.kind for s in SPECS]
    for check, spec in zip(checks, SPECS):
        assert np.all(check.omega >= spec.band[0]) and np.all(check.omega <= spec.band[1])
        for i, member in enumerate(members):
            ref_sys = reference_closed_loop(spec.kind, tf_member(*member))
            ref = np.abs(ref_sys(1j * check.omega))
            np.testing.assert_allclose(check.magnitude[i], ref, rtol=1e-9, err_msg=f"{spec.kind} member {i}")
            if spec.kind == "tracking":
                lower = np.abs(spec.lower(1j * check.omega))
                upper = np.abs(spec.upper(1j * check.omega))
                ratio = np.maximum(ref / upper, lower / ref)
            else:
                w = spec.weight(check.omega) if callable(spec.weight) else spec.weight
                ratio = ref / w
            assert check.worst_ratio[i] == pytest.approx(ratio.max(), rel=1e-9)
            assert check.passed[i] == (ratio.max() <= 1.0)


def test_refinement_finds_the_peak_between_grid_points():
    # a lightly damped plant: the closed-loop peak is narrow
    plants = [control.ss(control.tf([w ** 2], [1.0, 2 * 0.02 * w, w ** 2])) for w in (7.0, 9.3, 13.1)]
    g = control.tf([0.5], [1.0])
    spec = [an.ClosedLoopSpec("stability", 1.0)]
    coarse = an.check_frequency_specs(plants, g, spec, points_per_decade=10, refine=False)[0]
    fine = an.check_frequency_specs(plants, g, spec, points_per_decade=10, refine=True)[0]
    for i, p in enumerate(plants):
        # brute force: 2e5 points around the resonance
        w = np.linspace(3.0, 20.0, 200001)
        t = np.abs(control.feedback(g * p, 1)(1j * w))
        assert fine.worst_magnitude[i] == pytest.approx(t.max(), rel=1e-6)
        assert fine.worst_magnitude[i] >= coarse.worst_magnitude[i]
        assert fine.worst_omega[i] == pytest.approx(w[np.argmax(t)], rel=1e-4)
    assert np.min(coarse.worst_magnitude / fine.worst_magnitude) < 0.5  # the coarse grid can miss it


def test_frequency_responses_as_arrays_give_the_same_check():
    members = example1(4)
    omega = np.logspace(-2, 3, 300)
    P = np.array([tf_member(*m)(1j * omega) for m in members])
    from_arrays = an.check_frequency_specs(P, CONTROLLER, SPECS, PREFILTER, omega=omega)
    from_ss = an.check_frequency_specs(family_arrays(members), CONTROLLER, SPECS, PREFILTER, omega=omega,
                                       refine=False)
    for a, b in zip(from_arrays, from_ss):
        np.testing.assert_allclose(a.magnitude, b.magnitude, rtol=1e-10)
        np.testing.assert_array_equal(a.passed, b.passed)


def test_family_frequency_response_including_a_defective_member():
    members = [control.ss(tf_member(*m)) for m in example1(3)]
    # a Jordan block (double pole): eigenvectors are singular, the direct solve path is used
    members.append(control.ss([[-2.0, 1.0], [0.0, -2.0]], [[0.0], [1.0]], [[3.0, 0.0]], [[0.1]]))
    omega = np.logspace(-2, 3, 50)
    got = an.family_frequency_response(members, omega)
    for i, p in enumerate(members):
        np.testing.assert_allclose(got[i], p(1j * omega), rtol=1e-10)


def test_family_frequency_response_far_above_the_poles():
    # relative degree 4 with a lightly damped pair: the modal sum cancels to ~1/omega^4, the
    # evaluator must notice and solve those points directly
    members = [control.ss(control.zpk([], [-1.0, -3.0 + 40j, -3.0 - 40j, -k], 5.0 * k)) for k in (2.0, 7.0, 19.0)]
    omega = np.logspace(-2, 6, 81)
    got = an.family_frequency_response(members, omega)
    for i, p in enumerate(members):
        z, pl, k = p.zeros(), p.poles(), 5.0 * (2.0, 7.0, 19.0)[i]
        exact = k / np.prod([1j * omega - x for x in pl], axis=0)
        np.testing.assert_allclose(got[i], exact, rtol=5e-9)


def test_controller_response_from_zeros_and_poles_matches_exact_eq40():
    mp.mp.dps = 40
    num, den = ["3.24e10", "1.49e11", "1.95e13", "2.5e13"], ["1", "2.1e7", "1.32e12", "7.36e13"]
    g = control.tf([float(c) for c in num], [float(c) for c in den])
    omega = np.logspace(-6, 8, 57)
    exact = np.array([complex(mp.polyval([mp.mpf(c) for c in num], 1j * mp.mpf(w))
                              / mp.polyval([mp.mpf(c) for c in den], 1j * mp.mpf(w))) for w in omega])
    got = an.lti_frequency_response(g, omega)
    assert np.max(np.abs(got - exact) / np.abs(exact)) < 1e-10


def test_closed_loop_stability_matches_python_control_poles():
    members = example1(6) + [(400.0, 1.0, 20.0), (2000.0, 3.0, 25.0)]  # high gains: unstable
    stab = an.closed_loop_stability(family_arrays(members), CONTROLLER, PREFILTER)
    assert stab.poles.shape == (2 + 2 + 2, len(members))
    for i, member in enumerate(members):
        ref = control.feedback(CONTROLLER * tf_member(*member), 1).poles()
        # prefilter poles (-5, -5) are part of the assembled loop
        assert stab.max_real_part[i] == pytest.approx(max(ref.real.max(), -5.0), abs=1e-7)
        assert stab.stable[i] == bool(ref.real.max() < 0)
    assert not stab.stable[-1] and not stab.stable[-2] and np.all(stab.stable[:-2])
    assert not stab.family_stable and stab.worst_member in (len(members) - 2, len(members) - 1)


def test_a_cancelled_unstable_mode_is_detected():
    # controller zero cancels the unstable plant pole at +1: the transfer function looks stable,
    # the loop is not internally stable
    plant = control.ss(control.tf([1.0], [1.0, -1.0]))
    g = control.tf([2.0, -2.0], [1.0, 5.0])
    stab = an.closed_loop_stability([plant], g)
    assert stab.max_real_part[0] == pytest.approx(1.0, abs=1e-9) and not stab.stable[0]


def test_step_metrics_match_step_info():
    members = example1(4)[8:] + [(10.0, 5.0, 30.0)]  # interior members and the fastest vertex
    loops = sim.closed_loop_family(family_arrays(members), CONTROLLER, PREFILTER)
    t = np.linspace(0.0, 20.0, 8001)
    res = sim.simulate_family(loops, t, reference=1.0)
    final = loops.dcgain()[0, 0]
    metrics = an.step_metrics(t, res.output, final, control_effort=res.control)
    dt = t[1] - t[0]
    for i, member in enumerate(members):
        ref_sys = PREFILTER * control.feedback(CONTROLLER * tf_member(*member), 1)
        info = control.step_info(ref_sys, T=t)
        assert metrics.overshoot[i] * 100 == pytest.approx(info["Overshoot"], abs=1e-6)
        assert metrics.rise_time[i] == pytest.approx(info["RiseTime"], abs=dt * 1.01)
        if np.isfinite(metrics.settling_time[i]):
            assert metrics.settling_time[i] == pytest.approx(info["SettlingTime"], abs=dt * 1.01)
        assert metrics.peak[i] == pytest.approx(info["Peak"], rel=1e-9)
        assert metrics.final_value[i] == pytest.approx(info["SteadyStateValue"], rel=1e-9)
        assert metrics.steady_state_error[i] < 1e-12  # integral action
        assert metrics.peak_control[i] == pytest.approx(np.max(np.abs(res.control[i])))


def test_step_metrics_of_known_responses():
    t = np.linspace(0.0, 10.0, 10001)
    wn, zeta = 2.0, 0.3
    wd = wn * np.sqrt(1 - zeta ** 2)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta ** 2) * np.sin(wd * t))
    ramp = np.minimum(t / 5.0, 1.0) * 2.0  # ramp to 2 at t = 5, no overshoot
    m = an.step_metrics(t, np.vstack([y, ramp]), np.array([1.0, 2.0]), reference=1.0)
    assert m.overshoot[0] == pytest.approx(np.exp(-np.pi * zeta / np.sqrt(1 - zeta ** 2)), rel=1e-6)
    assert m.peak_time[0] == pytest.approx(np.pi / wd, abs=1e-3)
    assert m.overshoot[1] == 0.0 and m.rise_time[1] == pytest.approx(0.8 * 5.0, abs=2e-3)
    assert m.settling_time[1] == pytest.approx(0.98 * 5.0, abs=2e-3)
    assert m.steady_state_error[1] == pytest.approx(1.0)  # final value 2 for a unit reference
    never = an.step_metrics(t, np.vstack([0.5 * y]), np.array([1.0]))  # never reaches the final value
    assert np.isinf(never.settling_time[0]) and np.isinf(never.rise_time[0])
    unstable = an.step_metrics(t, np.vstack([y]), np.array([np.inf]))
    assert np.isinf(unstable.overshoot[0]) and np.isinf(unstable.steady_state_error[0])


def test_check_design_end_to_end():
    members = example1(10)
    specs = [an.ClosedLoopSpec("stability", 1.3), an.ClosedLoopSpec("input_disturbance", 0.1, band=(0.0, 5.0))]
    step = an.StepSpec(overshoot=0.2, settling_time=4.0, steady_state_error=0.02)
    t_sig = np.linspace(0.0, 8.0, 1601)
    result = an.check_design(family_arrays(members), CONTROLLER, PREFILTER, specs, step,
                             t=np.linspace(0.0, 12.0, 2401),
                             signals={"sines": lambda tt: np.sin(0.5 * np.pi * tt) + np.sin(2 * np.pi * tt),
                                      "square": np.sign(np.sin(0.5 * np.pi * t_sig))},
                             signal_t=t_sig)
    rows = {r.name: r for r in result.rows()}
    for name in ("closed_loop_stability", "stability", "input_disturbance", "step_overshoot", "step_settling_time",
                 "steady_state_error", "input_disturbance_step_peak_output", "output_disturbance_step_peak_output",
                 "sines_peak_error", "square_peak_control"):
        assert name in rows, name
    # the rows agree with the pieces
    assert rows["step_overshoot"].achieved == pytest.approx(result.step.overshoot.max())
    assert rows["stability"].achieved == pytest.approx(result.frequency[0].worst_magnitude.max())
    assert rows["stability"].passed == bool(result.frequency[0].worst_magnitude.max() <= 1.3)
    assert result.passed == all(r.passed for r in result.rows() if r.passed is not None)
    # disturbance and reference-signal simulations agree with python-control for one member
    i = 5
    t = result.responses["input_disturbance_step"].time
    y_d = control.forced_response(control.feedback(tf_member(*members[i]), CONTROLLER), t, np.ones_like(t)).outputs
    assert np.max(np.abs(result.responses["input_disturbance_step"].output[i] - y_d)) < 1e-6 * np.max(np.abs(y_d))
    assert result.disturbances["input_disturbance_step"].peak_output[i] == pytest.approx(np.max(np.abs(y_d)))
    ref_sys = PREFILTER * control.feedback(CONTROLLER * tf_member(*members[i]), 1)
    r = np.sin(0.5 * np.pi * t_sig) + np.sin(2 * np.pi * t_sig)
    y = control.forced_response(ref_sys, t_sig, r).outputs
    assert np.max(np.abs(result.responses["sines"].output[i] - y)) < 1e-6 * np.max(np.abs(y))
    table = result.summary()
    assert "step_overshoot" in table and "required" in table.splitlines()[0]
    checks = result.checks()
    json.dumps(checks, allow_nan=False)
    assert checks["stability"]["required"] == 1.3
    assert checks["step_settling_time"]["required"] == 4.0


def test_check_design_reports_a_failing_design():
    members = example1(4) + [(400.0, 1.0, 20.0)]  # one unstable member
    result = an.check_design(family_arrays(members), CONTROLLER, PREFILTER, [an.ClosedLoopSpec("stability", 1.1)],
                             an.StepSpec(overshoot=0.05, settling_time=2.0), t=np.linspace(0.0, 6.0, 601))
    assert not result.passed
    assert not result.stability.stable[-1]
    assert np.isinf(result.step.overshoot[-1]) and np.isinf(result.step.settling_time[-1])
    checks = result.checks()
    assert checks["step_overshoot"]["achieved"] == "inf" and checks["closed_loop_stability"]["passed"] is False


def test_callable_and_constant_weights_agree():
    # one spec model (qft.specs): a callable weight and a constant one give the same check
    members = example1(3)
    omega = np.logspace(-3, 1, 400)
    label = "S below 0.5 up to 2 rad/s"
    byfn = an.check_frequency_specs(family_arrays(members), CONTROLLER,
                                    [an.output_disturbance(lambda w: 0.5 + 0.0 * w, (0.0, 2.0), label)], omega=omega)[0]
    mine = an.check_frequency_specs(family_arrays(members), CONTROLLER,
                                    [an.ClosedLoopSpec("output_disturbance", 0.5, band=(0.0, 2.0))], omega=omega)[0]
    np.testing.assert_array_equal(byfn.omega, mine.omega)
    assert byfn.label == label and byfn.weight is None and mine.weight == 0.5
    np.testing.assert_allclose(byfn.worst_ratio, mine.worst_ratio, rtol=1e-12)


def test_plots_return_figures():
    members = example1(3)
    spec = an.StepSpec(overshoot=0.2, settling_time=4.0)
    result = an.check_design(family_arrays(members), CONTROLLER, PREFILTER,
                             [an.ClosedLoopSpec("stability", 1.3), SPECS[-1]], spec, t=np.linspace(0, 8, 401))
    lower, upper = an.step_envelope(result.responses["step"].time, spec)
    step = result.responses["step"]
    fig = an.plot_time_family(step, "output", lower, upper, title="step")
    ax = fig.axes[0]
    assert isinstance(fig, matplotlib.figure.Figure)
    # the family is one envelope: its fill is the member-wise min/max at every time
    (fill,) = [c for c in ax.collections if c.get_gid() == "family_range"]
    assert fill.get_label() == f"range of {len(members)} members"
    verts = fill.get_paths()[0].vertices
    n_t = step.time.size
    np.testing.assert_allclose(verts[1:n_t + 1, 1], step.output.min(axis=0))
    np.testing.assert_allclose(verts[n_t + 2:2 * n_t + 2, 1][::-1], step.output.max(axis=0))
    # plus the worst member (furthest outside / closest to the tolerance) and the tolerance,
    # not one line per member
    k, why = an.worst_time_member(step.output, lower, upper)
    worst = next(ln for ln in ax.lines if ln.get_gid() == "worst_member")
    np.testing.assert_array_equal(worst.get_ydata(), step.output[k])
    assert worst.get_label() == f"worst member {k} ({why})"
    excess = np.nanmax(np.fmax(step.output - upper, lower - step.output), axis=1)
    assert excess[k] == np.nanmax(excess)
    assert len(ax.lines) == 3
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        f"range of {len(members)} members", f"worst member {k} ({why})", "tolerance"]
    assert ax.get_legend()._loc != 0 and ax.get_xlabel() == "time (s)"
    fig2 = an.plot_time_family(result.responses["input_disturbance_step"], "control")
    fig3 = an.plot_frequency_check(result.frequency[0])
    fig4 = an.plot_frequency_check(result.frequency[1])  # tracking: two bounds
    assert all(isinstance(f, matplotlib.figure.Figure) for f in (fig2, fig3, fig4))
    texts = [t.get_text() for t in fig4.axes[0].get_legend().get_texts()]
    chk = result.frequency[1]
    assert texts[0] == f"range of {len(members)} members" and texts[2:] == ["lower tolerance B_L", "upper tolerance B_U"]
    assert texts[1].startswith(f"worst member {chk.worst_member} (ratio ")
    (fill,) = [c for c in fig4.axes[0].collections if c.get_gid() == "family_range"]
    db = 20 * np.log10(chk.magnitude)
    verts = fill.get_paths()[0].vertices
    n_w = chk.omega.size
    np.testing.assert_allclose(verts[1:n_w + 1, 1], db.min(axis=0))
    np.testing.assert_allclose(verts[n_w + 2:2 * n_w + 2, 1][::-1], db.max(axis=0))
    assert fig4.axes[0].get_xlabel().endswith("(rad/s)") and fig4.axes[0].get_ylabel().endswith("(dB)")
    with pytest.raises(ValueError, match="legend_loc"):
        an.plot_frequency_check(chk, legend_loc="best")
    with pytest.raises(ValueError, match="signal"):
        an.plot_time_family(result.responses["step"], "voltage")


def test_bad_input_names_the_argument():
    fam = family_arrays(example1(2))
    with pytest.raises(ValueError, match="kind"):
        an.ClosedLoopSpec("robustness", 1.0)
    with pytest.raises(ValueError, match="limit"):
        an.ClosedLoopSpec("stability", -1.0)
    with pytest.raises(TypeError, match="limit"):
        an.ClosedLoopSpec("stability")
    with pytest.raises(ValueError, match="band"):
        an.ClosedLoopSpec("stability", 1.0, band=(5.0, 1.0))
    with pytest.raises(TypeError, match="upper"):
        an.TrackingSpec()
    with pytest.raises(ValueError, match="omega"):
        an.check_frequency_specs(np.ones((2, 5), complex), CONTROLLER, SPECS[:1])
    with pytest.raises(ValueError, match="plant"):
        an.check_frequency_specs(np.ones((2, 5), complex), CONTROLLER, SPECS[:1], omega=np.logspace(0, 1, 4))
    with pytest.raises(TypeError, match="specs"):
        an.check_frequency_specs(fam, CONTROLLER, [object()])
    with pytest.raises(ValueError, match="points_per_decade"):
        an.check_frequency_specs(fam, CONTROLLER, SPECS[:1], points_per_decade=0)
    with pytest.raises(ValueError, match="limit"):
        an.check_frequency_specs(fam, CONTROLLER, [an.ClosedLoopSpec("stability", lambda w: 0.0 * w)])
    with pytest.raises(ValueError, match="y:"):
        an.step_metrics(np.linspace(0, 1, 5), np.ones((2, 4)), np.ones(2))
    with pytest.raises(ValueError, match="settling_band"):
        an.StepSpec(settling_band=2.0)
    with pytest.raises(ValueError, match="overshoot"):
        an.StepSpec(overshoot=-0.1)
    with pytest.raises(ValueError, match="tol"):
        an.closed_loop_stability(fam, CONTROLLER, tol=-1.0)
    with pytest.raises(ValueError, match="controller"):
        an.closed_loop_stability(fam)
    with pytest.raises(ValueError, match="step_amplitude"):
        an.check_design(fam, CONTROLLER, step_amplitude=0.0)
    with pytest.raises(ValueError, match="kind"):
        an.closed_loop_magnitude("gain", 1.0, 1.0)


def test_specs_of_the_specs_module_are_accepted():
    qs = qft

    members = example1(3)
    omega = np.logspace(-2, 2, 300)
    upper, lower = control.tf([144.0], [1.0, 12.0, 120.0]), control.tf([1.0], [1.0, 3.0, 1.0])
    theirs = [qs.robust_stability(1.2), qs.input_disturbance(0.1, band=(0.0, 5.0)),
              qs.TrackingSpec(upper, lower, band=(0.0, 20.0))]
    mine = [an.ClosedLoopSpec("stability", 1.2), an.ClosedLoopSpec("input_disturbance", 0.1, band=(0.0, 5.0)),
            an.TrackingSpec(lower=lower, upper=upper, band=(0.0, 20.0))]
    a = an.check_frequency_specs(family_arrays(members), CONTROLLER, theirs, PREFILTER, omega=omega)
    b = an.check_frequency_specs(family_arrays(members), CONTROLLER, mine, PREFILTER, omega=omega)
    for x, y in zip(a, b):
        np.testing.assert_allclose(x.worst_ratio, y.worst_ratio, rtol=1e-12)
        assert x.weight == y.weight
    step = qs.StepSpec(overshoot=0.3, settling_time=8.0, steady_state_error=0.0)  # exactly 0
    result = an.check_design(family_arrays(members), CONTROLLER, PREFILTER, theirs, step, t=np.linspace(0, 20, 801))
    assert result.step_spec.settling_time == 8.0
    assert {r.name: r for r in result.rows()}["steady_state_error"].passed  # integral action


def test_callable_plants_and_refinement():
    members = example1(4)
    ss_family = family_arrays(members)
    k, a, b = (np.array(v)[:, None] for v in zip(*members))

    def flat_only(omega):  # shared 1-D grids only: no refinement possible
        if np.ndim(omega) != 1:
            raise TypeError("1-D only")
        s = 1j * omega[None, :]
        return k / ((s + a) * (s + b))

    def any_shape(omega):  # also member-specific (m, k) frequencies
        s = 1j * np.asarray(omega)
        return k / ((s + a) * (s + b))

    spec = [an.ClosedLoopSpec("stability", 1.2), an.ClosedLoopSpec("input_disturbance", 0.1, band=(0.0, 5.0))]
    omega = np.logspace(-3, 4, 351)
    plain = an.check_frequency_specs(ss_family, CONTROLLER, spec, omega=omega, refine=False)
    refined = an.check_frequency_specs(ss_family, CONTROLLER, spec, omega=omega)
    via_flat = an.check_frequency_specs(flat_only, CONTROLLER, spec, omega=omega)
    via_any = an.check_frequency_specs(any_shape, CONTROLLER, spec, omega=omega)

    class WithResponse:
        response = staticmethod(any_shape)

    via_object = an.check_frequency_specs(WithResponse(), CONTROLLER, spec, omega=omega)
    for p, r, f, y, o in zip(plain, refined, via_flat, via_any, via_object):
        np.testing.assert_allclose(f.worst_ratio, p.worst_ratio, rtol=1e-10)
        np.testing.assert_allclose(y.worst_ratio, r.worst_ratio, rtol=1e-10)
        np.testing.assert_allclose(o.worst_ratio, r.worst_ratio, rtol=1e-10)
        assert np.all(r.worst_ratio >= p.worst_ratio)
    with pytest.raises(ValueError, match="plant"):
        an.check_frequency_specs(lambda w: np.ones(3), CONTROLLER, spec)


def test_objects_with_batch_last_state_space_arrays():
    members = example1(3)
    arrays = family_arrays(members)

    class PlantFamilyLike:  # the convention of trilayer.runtime.model.plant.PlantFamily
        def to_statespace_arrays(self):
            return arrays

    fam = sim.as_state_space_family(PlantFamilyLike())
    for x, y in zip((fam.a, fam.b, fam.c, fam.d), arrays):
        np.testing.assert_array_equal(x, y)


def test_block_triangular_families_are_solved_block_by_block():
    # a lag 1/(s + q) driving three lightly damped modes in parallel (the actuator's structure:
    # admittance block -> 2x2 beam-mode blocks), y = sum of the mode displacements
    rng = np.random.default_rng(3)
    m = 5
    q = rng.uniform(1.0, 10.0, m)
    wn = np.sort(rng.uniform(10.0, 1e4, (m, 3)), axis=1)
    zeta = 0.03
    n = 1 + 2 * 3
    A = np.zeros((n, n, m))
    B = np.zeros((n, 1, m))
    C = np.zeros((1, n, m))
    A[0, 0] = -q
    B[0, 0] = 1.0
    for j in range(3):
        i = 1 + 2 * j
        A[i, i + 1] = wn[:, j]
        A[i + 1, i] = -wn[:, j]
        A[i + 1, i + 1] = -2 * zeta * wn[:, j]
        A[i + 1, 0] = wn[:, j]  # the lag output drives the mode
        C[0, i] = 1.0
    ev = qft.FamilyEvaluator(sim.as_state_space_family((A, B, C, np.zeros((1, 1, m)))))
    assert sorted(len(b) for b in ev.blocks) == [1, 2, 2, 2] and len(ev.blocks[0]) == 1
    omega = np.logspace(-1, 7, 161)
    got = an.family_frequency_response((A, B, C, np.zeros((1, 1, m))), omega)
    s = 1j * omega
    for i in range(m):
        # mode j: x1' = w x2, x2' = -w x1 - 2 zeta w x2 + w u  =>  x1 = w^2 / (s^2 + 2 zeta w s + w^2) u
        modes = sum(w ** 2 / (s ** 2 + 2 * zeta * w * s + w ** 2) for w in wn[i])
        np.testing.assert_allclose(got[i], modes / (s + q[i]), rtol=1e-10)



def test_states_the_output_does_not_see_are_skipped_and_the_response_is_unchanged():
    # a lag driving one mode (output 0) beside a 3-state chain driven by the input that only
    # output 1 reads (like the actuator current): output 0 skips that block, and both outputs
    # equal the closed-form responses, at high frequencies too (the direct-solve path)
    rng = np.random.default_rng(8)
    m = 4
    q, w, zeta = rng.uniform(1.0, 10.0, m), rng.uniform(10.0, 1e3, m), 0.05
    p1, p2, p3 = rng.uniform(1.0, 50.0, (3, m))
    A, B, C = np.zeros((6, 6, m)), np.zeros((6, 1, m)), np.zeros((2, 6, m))
    A[0, 0], B[0, 0] = -q, 1.0
    A[1, 2], A[2, 1], A[2, 2], A[2, 0] = w, -w, -2 * zeta * w, w
    C[0, 1] = 1.0
    A[3, 3], A[4, 4], A[5, 5], A[4, 3], A[5, 4] = -p1, -p2, -p3, 1.0, 1.0  # chain 3 -> 4 -> 5
    B[3, 0], C[1, 5] = 1.0, 1.0
    fam = sim.as_state_space_family((A, B, C, np.zeros((2, 1, m))))
    assert fam.evaluator(0) is fam.evaluator(0) and fam.evaluator(1) is not fam.evaluator(0)
    used = {tuple(d[0]) for d in fam.evaluator(0)._block_data}
    assert used == {(0,), (1, 2)}
    omega = np.logspace(-1, 7, 121)
    s = 1j * omega
    for out, expected in ((0, lambda i: w[i] ** 2 / (s ** 2 + 2 * zeta * w[i] * s + w[i] ** 2) / (s + q[i])),
                          (1, lambda i: 1.0 / ((s + p1[i]) * (s + p2[i]) * (s + p3[i])))):
        got = an.family_frequency_response(fam, omega, output=out)
        for i in range(m):
            np.testing.assert_allclose(got[i], expected(i), rtol=1e-10)
    with pytest.raises(ValueError, match="output"):
        fam.evaluator(2)


def test_plant_family_objects_prefer_state_space_and_fall_back_to_response():
    members = example1(3)
    arrays = family_arrays(members)
    k, a, b = (np.array(v)[:, None] for v in zip(*members))

    class Rational:  # like trilayer.runtime.model.plant.PlantFamily with a rational admittance
        def to_statespace_arrays(self):
            return arrays

        def response(self, omega):
            raise AssertionError("the state-space path should be used")

    class Irrational:  # like the exact-admittance PlantFamily: no state space
        def to_statespace_arrays(self):
            raise TypeError("infinite-dimensional")

        def response(self, omega):
            s = 1j * np.asarray(omega)[None, :]
            return k / ((s + a) * (s + b))

    spec = [an.ClosedLoopSpec("stability", 1.2)]
    omega = np.logspace(-2, 3, 200)
    ref = an.check_frequency_specs(arrays, CONTROLLER, spec, omega=omega)[0]
    rational = an.check_frequency_specs(Rational(), CONTROLLER, spec, omega=omega)[0]
    irrational = an.check_frequency_specs(Irrational(), CONTROLLER, spec, omega=omega)[0]
    np.testing.assert_allclose(rational.worst_ratio, ref.worst_ratio, rtol=1e-12)
    np.testing.assert_allclose(irrational.magnitude, ref.magnitude, rtol=1e-10)
    assert np.all(irrational.worst_ratio <= ref.worst_ratio * (1 + 1e-12))  # grid only: no refinement


# The automatic actuator design (trilayer.runtime.paper.actuator_control.automatic_design of
# problem(n_random=20)), rounded zpk data as the input of the stiff-loop regressions below.
ACTUATOR_G_ZPK = ([-6.0, -0.7005609931445046 + 24.891243918009362j, -0.7005609931445046 - 24.891243918009362j,
                   -309.7627625593936, -13389.305301843915],
                  [0.0, -138.73678673974354, -2776.562086465418, -1194880.3505784515, -526075.6487859305,
                   -702797.0212805722],
                  678959061149820.2)
ACTUATOR_F_ZPK = ([-0.7005609931445046 + 24.891243918009362j, -0.7005609931445046 - 24.891243918009362j],
                  [-12.780094911946481, -17.43077039750588 + 17.78294274973595j,
                   -17.43077039750588 - 17.78294274973595j, -60.0, -60.0],
                  46008.341683007326)


def test_prefilter_does_not_disturb_the_loop_poles_of_a_stiff_actuator_loop():
    """Member 69 of the actuator's vertex family: 27 plant + 6 controller (poles to 1.2e6 rad/s)
    + 5 prefilter states.  Reference: the eigenvalues of the assembled closed-loop matrix in
    40-digit arithmetic (mpmath).  In double precision that one 38-state matrix gives the lightly
    damped pair near G's complex zeros at -0.29 1/s (true -0.669); the feedback loop alone plus
    F's poles gives it within ~0.03."""
    from trilayer.runtime.paper import actuator_control as ac
    from trilayer.runtime.qft import Controller

    G, F = Controller.from_zpk(*ACTUATOR_G_ZPK), Controller.from_zpk(*ACTUATOR_F_ZPK)
    fam = ac.problem(n_random=1).family.subset(np.array([69]))
    full = sim.closed_loop_family(fam, G, F)
    mp.mp.dps = 40
    try:
        exact = np.array([complex(e) for e in mp.eig(mp.matrix(full.a[..., 0].tolist()), left=False, right=False)])
    finally:
        mp.mp.dps = 15
    stab = an.closed_loop_stability(fam, G, F)
    assert stab.poles.shape == (full.a.shape[0], 1)
    assert stab.stable[0]
    assert abs(stab.max_real_part[0] - exact.real.max()) < 0.05
    # every exact pole is matched (the prefilter's exactly, the others to the double-precision
    # accuracy of a loop with eigenvalue condition numbers near 1e9)
    dist = np.abs(stab.poles[:, 0][:, None] - exact[None, :])
    assert np.all(dist.min(axis=0) <= 0.05 * np.maximum(1.0, np.abs(exact)))
    for p in F.poles:
        assert np.min(np.abs(stab.poles[:, 0] - p)) < 1e-9 * abs(p)


def test_shifted_modal_sums_replace_direct_solves_and_match_a_dense_solve(monkeypatch):
    # relative degree 3 (a lag driving lightly damped modes, output the displacement) plus a
    # feedthrough: far above the poles the plain modal sum cancels, the shifted forms
    # (Markov parameters split off) are trusted instead of direct solves; every value must equal
    # a dense per-point solve of (sI - A) x = B (an independent route) to 1e-10 relative
    rng = np.random.default_rng(11)
    m, nm = 4, 3
    n = 1 + 2 * nm
    A, B, C = np.zeros((n, n, m)), np.zeros((n, 1, m)), np.zeros((1, n, m))
    A[0, 0], B[0, 0] = -rng.uniform(1.0, 10.0, m), 1.0
    wn = np.sort(rng.uniform(10.0, 1e4, (m, nm)), axis=1)
    for j in range(nm):
        i = 1 + 2 * j
        A[i, i + 1], A[i + 1, i], A[i + 1, i + 1], A[i + 1, 0] = wn[:, j], -wn[:, j], -0.06 * wn[:, j], wn[:, j]
        C[0, i] = rng.uniform(0.5, 2.0, m)
    for D in (np.zeros((1, 1, m)), np.full((1, 1, m), 1e-9)):
        ev = qft.FamilyEvaluator(sim.as_state_space_family((A, B, C, D)))
        solved = []
        original = type(ev)._solve
        monkeypatch.setattr(type(ev), "_solve", lambda self, r, s: solved.append(r.size) or original(self, r, s))
        omega = np.logspace(-2, 8, 201)
        got = ev(omega)
        assert sum(solved) == 0  # no point needed a direct solve
        for i in range(m):
            a, b, c = A[..., i], B[..., i], C[..., i]
            ref = np.array([(c @ np.linalg.solve(1j * w * np.eye(n) - a, b))[0, 0] for w in omega]) + D[0, 0, i]
            np.testing.assert_allclose(got[i], ref, rtol=1e-10)
        # member-specific points too
        local = np.geomspace(1e3, 1e7, 2 * m).reshape(m, 2)
        got = ev(local)
        for i in range(m):
            a, b, c = A[..., i], B[..., i], C[..., i]
            ref = [(c @ np.linalg.solve(1j * w * np.eye(n) - a, b))[0, 0] + D[0, 0, i] for w in local[i]]
            np.testing.assert_allclose(got[i], ref, rtol=1e-10)
        monkeypatch.undo()
    # without shifted forms the same points go to the direct solves, with the same values
    monkeypatch.setattr(qft.FamilyEvaluator, "MAX_SHIFT", 0)
    plain = qft.FamilyEvaluator(sim.as_state_space_family((A, B, C, D)))
    solved = []
    original = type(plain)._solve
    monkeypatch.setattr(type(plain), "_solve", lambda self, r, s: solved.append(r.size) or original(self, r, s))
    np.testing.assert_allclose(plain(omega), ev(omega), rtol=1e-10)
    assert sum(solved) > 0
