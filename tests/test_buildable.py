"""The buildable design, its hardware checks and the cost-of-feedback frontier (issue 13).

The search runs on a coarse candidate grid (every other value of each parameter) so that the
module takes seconds; the verdicts are re-derived with independent code: python-control closed
loops and frequency responses on the 20-element FEM model, and ``qft.check_frequency_specs`` on
dense grids for the frontier's designs.
"""

from __future__ import annotations

import json
import pathlib

import control
import numpy as np
import pytest

from trilayer.runtime import qft
from trilayer.runtime.model import hardware, params
from trilayer.runtime.model import plant as _plant
from trilayer.runtime.paper import actuator_control as ac
from trilayer.runtime.paper import buildable as bd
from trilayer.runtime.paper import buildable_json as bj
from trilayer.runtime.paper.tables import eq11


@pytest.fixture(scope="module")
def stage():
    prob = ac.problem(n_random=60)
    hw = hardware.default()
    found = bd.search(prob, hw, bd.candidate_grid(step=2))
    design = bd.buildable_design(prob, hw, found)
    ev = ac.evaluate(prob, design)
    check = bd.check_buildable(prob, hw, design, ev)
    front = bd.frontier(prob, hw, found)
    return prob, hw, found, design, ev, check, front


def test_stability_verdicts_with_suspect_members_first_equal_the_whole_family_s(stage, monkeypatch):
    """Search.stable tries the members that made the last unstable candidate unstable first;
    every verdict equals closed_loop_stability on all the search members (python-control
    poles of two as a second reference), most unstable candidates are rejected on the suspects
    alone, and a candidate unstable for other members names new suspects."""
    prob, hw, _, _, _, _, _ = stage
    found = bd.search(prob, hw, bd.candidate_grid(step=2))  # a fresh cache
    rng = np.random.default_rng(5)
    picks = [int(i) for i in rng.choice(found.rows.shape[0], 40, replace=False)]
    full = {i: qft.closed_loop_stability(found.members, bd.controller_of(found.rows[i])) for i in picks}
    unstable_members = {i: set(np.flatnonzero(~np.asarray(c.stable)).tolist()) for i, c in full.items()}
    sizes = []
    real = qft.closed_loop_stability
    monkeypatch.setattr(qft, "closed_loop_stability", lambda fam, g, *a, **k: sizes.append(fam.n_plants) or real(fam, g, *a, **k))
    verdicts = [found.stable(i) for i in picks]
    assert verdicts == [bool(full[i].family_stable) for i in picks]
    assert 10 <= sum(verdicts) <= 30  # both kinds (19 of 40 stable)
    n_all = found.members.n_plants
    rejected_on_suspects = len(picks) - sizes.count(n_all)
    assert rejected_on_suspects >= 10 and all(s == n_all or s <= bd.SUSPECTS for s in sizes)
    # suspects that pass, on an unstable candidate: the whole family decides, and names its own
    fresh = bd.search(prob, hw, bd.candidate_grid(step=2))
    b = next(i for i in picks if unstable_members[i])
    passing = np.array(sorted(set(range(found.members.n_plants)) - unstable_members[b])[:bd.SUSPECTS])
    object.__setattr__(fresh, "_suspects", passing)
    assert not fresh.stable(b)
    assert fresh._suspects.size and set(fresh._suspects.tolist()) <= unstable_members[b]
    monkeypatch.undo()
    for i in [picks[verdicts.index(True)], picks[verdicts.index(False)]]:
        g = bd.controller_of(found.rows[i]).to_tf()
        members = [found.members.member(k) for k in range(found.members.n_plants)]
        stable = all(np.all(control.poles(control.feedback(g * m)).real < 0) for m in members)
        assert stable == found.stable(i)


def test_buildable_design_meets_its_hardware_checks(stage):
    prob, hw, _, design, ev, check, _ = stage
    assert check.passed, {k: v for k, v in check.checks.items() if not v["passed"]}
    assert ev.check.stability.family_stable
    for signal in ("step", "sines", "square", "input_disturbance_step"):
        assert ev.cost[f"peak_voltage_{signal}"] <= hw.voltage_limit
        assert ev.cost[f"peak_current_{signal}"] <= hw.current_limit
    assert ev.cost["noise_amplification"] * hw.sensor_noise_rms * 1e3 <= \
        hw.noise_voltage_fraction * hw.voltage_limit
    assert qft.lightly_damped_cancellations(bd.family_poles(prob.family), design.controller) == []
    # the paper's own robust-stability margin is kept; what is given up is said
    assert ev.checks["robust_stability"]["passed"]
    assert not ev.checks["output_disturbance"]["passed"]
    assert 0.0 < design.info["band_edge_rad_s"] < prob.disturbance_band[1]


def test_buildable_design_on_a_20_element_model_with_python_control(stage):
    prob, hw, _, design, _, check, _ = stage
    assert check.checks["stability_20_elements"]["passed"]
    assert check.checks["unmodelled_dynamics_20_elements"]["passed"]
    fine = _plant.family(prob.params, eq11(), prob.tip_mass_range, n_elements=20, sampling="vertices",
                         units=prob.output_unit)
    G = design.controller.to_tf()
    limit = bd.hardware_specs(prob, hw)[0]
    w = np.geomspace(1e-2, 1e6, 3000)
    for i in (0, fine.n_plants - 1):  # the 0 mg and the 30 mg end of the vertex list
        P = fine.member(i)
        assert P.nstates > 2 * 20  # the 20-element beam's 40 modal states and the admittance
        loop = control.series(G, P)
        closed = control.feedback(loop, 1)
        assert np.all(control.poles(closed).real < 0)
        L = np.squeeze(loop(1j * w))
        T = np.abs(L / (1 + L))
        assert np.all(T <= 1.02 * limit.weight(w))  # grid points between the checker's refinements


def test_frontier_is_monotone_and_its_designs_meet_the_band(stage):
    prob, hw, found, _, _, _, front = stage
    levels = sorted({p.rejection for p in front.points})
    by = {lvl: [p for p in front.points if p.rejection == lvl] for lvl in levels}
    for lvl, pts in by.items():
        edges = [p.band_rad_s[1] for p in pts]
        assert edges == sorted(edges)
        feasible = [p.feasible for p in pts]
        assert feasible == sorted(feasible, reverse=True)  # once infeasible, stays infeasible
        costs = [p.noise_amplification for p in pts if p.feasible]
        assert all(a <= b for a, b in zip(costs, costs[1:]))
        assert any(feasible) and not all(feasible)  # the paper's 2 pi is out of reach here
    tight, loose = by[levels[0]], by[levels[-1]]
    for a, b in zip(tight, loose):  # a looser rejection level never costs more
        if a.feasible:
            assert b.feasible and b.noise_amplification <= a.noise_amplification
    members = prob.family.subset(np.arange(prob.n_vertices))
    for p in front.points:
        if not p.feasible:
            continue
        specs = [qft.output_disturbance(p.rejection, p.band_rad_s), qft.input_disturbance(p.rejection, p.band_rad_s)]
        for c in qft.check_frequency_specs(members, p.controller, specs):
            assert c.worst_ratio.max() <= 1.02, (p.band_rad_s, p.rejection, c.label)
        assert qft.closed_loop_stability(members, p.controller).family_stable
        effort = qft.check_frequency_specs(members, p.controller, [qft.control_effort(1.0)])[0]
        assert effort.worst_magnitude.max() == pytest.approx(p.noise_amplification, rel=0.05)
        assert p.hf_gain == pytest.approx(abs(p.controller.at_omega(1e4)), rel=1e-9)


def test_design_json_entries(stage):
    prob, hw, _, design, ev, check, front = stage
    entry = bj.buildable_json(design, ev, check)
    points = bj.frontier_json(front)
    text = json.dumps({"buildable": entry, "frontier": points}, allow_nan=False)
    back = json.loads(text)
    assert set(back["buildable"]) >= {"controller", "prefilter", "checks", "hardware_checks", "hardware"}
    assert back["buildable"]["hardware"]["voltage_limit"] == hw.voltage_limit
    assert back["buildable"]["buildable"] is True
    sys = control.zpk([complex(*z) for z in entry["controller"]["zeros"]],
                      [complex(*p) for p in entry["controller"]["poles"]], entry["controller"]["gain"])
    assert abs(complex(sys(1e4j))) == pytest.approx(ev.cost["G_1e4"], rel=1e-9)
    for p in back["frontier"]:
        assert set(p) >= {"band_rad_s", "noise_amplification", "hf_gain", "feasible"}
        assert (p["noise_amplification"] is None) == (not p["feasible"])


def test_hardware_table_in_the_parameter_file(tmp_path: pathlib.Path):
    file = tmp_path / "rig.toml"
    file.write_text('base = "paper"\nh_ppy = 30e-6\n[hardware]\nvoltage_limit = 1.5\n'
                    'sensor_noise_rms = 5e-7\n')
    assert params.load(file).h_ppy == 3e-5  # the parameters ignore the table
    hw = hardware.load(file)
    assert hw.voltage_limit == 1.5 and hw.sensor_noise_rms == 5e-7
    assert hw.current_limit == hardware.default().current_limit
    assert hw.noise_amplification_limit == pytest.approx(0.1 * 1.5 / 5e-7)
    plain = tmp_path / "plain.toml"
    plain.write_text('base = "paper"\n')
    assert hardware.load(plain) == hardware.default()
    bad = tmp_path / "bad.toml"
    bad.write_text('base = "paper"\n[hardware]\nvoltage_limt = 1.5\n')
    with pytest.raises(ValueError, match="bad.toml.*voltage_limt"):
        hardware.load(bad)
    bad.write_text('base = "paper"\n[hardware]\nvoltage_limit = -1\n')
    with pytest.raises(ValueError, match="voltage_limit.*out of range"):
        hardware.load(bad)
    bad.write_text('base = "paper"\n[hardware]\nvoltage_limit = "2 V"\n')
    with pytest.raises(TypeError, match="voltage_limit"):
        hardware.load(bad)


def test_reproduce_refuses_a_bad_hardware_table_before_any_work(tmp_path: pathlib.Path):
    from trilayer.runtime.report import reproduce

    bad = tmp_path / "bad.toml"
    bad.write_text('base = "paper"\n[hardware]\ncurrent_limit = 0\n')
    with pytest.raises(reproduce.ReproduceError, match="current_limit"):
        reproduce.run(tmp_path / "out", params_file=bad, progress=lambda line: None)
    assert not (tmp_path / "out").exists()


def test_bad_arguments():
    prob = ac.problem(n_random=0)
    with pytest.raises(TypeError, match="hw"):
        bd.search(prob, {"voltage_limit": 2.0})
    with pytest.raises(ValueError, match="rows"):
        bd.search(prob, hardware.default(), np.ones((3, 3)))
    with pytest.raises(ValueError, match="step"):
        bd.candidate_grid(step=0)
    with pytest.raises(TypeError, match="voltage_limit"):
        hardware.Hardware(voltage_limit=True)


def test_frontier_command_refuses_bad_input_before_any_work(tmp_path: pathlib.Path, capsys):
    from trilayer.runtime import cli

    bad = tmp_path / "bad.toml"
    bad.write_text('base = "paper"\n[hardware]\nsensor_noise_rms = "1 um"\n')
    assert cli.main(["frontier", "--params", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("trilayer frontier: error: ") and "sensor_noise_rms" in err
    assert cli.main(["frontier", "--params", str(tmp_path / "missing.toml")]) == 2
    assert "not found" in capsys.readouterr().err
    assert "frontier" in cli.build_parser().format_help()


def test_frontier_figure_draws_demands_without_a_design_off_the_noise_axis():
    """A demand with no design has no noise amplification: its marker goes to the strip below the
    frontier (its row the rejection level), never onto the noise axis at an arbitrary height."""
    from types import SimpleNamespace as NS

    from trilayer.runtime.report import buildable_sections as bs

    pts = [NS(rejection=lvl, band_rad_s=(0.0, e), noise_amplification=n, feasible=n is not None)
           for lvl in (0.1, 0.3) for e, n in ((0.01, 0.2), (0.1, 0.5 if lvl == 0.3 else None), (1.0, None))]
    ev = lambda c: NS(cost={"noise_amplification": c}, check=NS(frequency=[None, NS(band=(0.0, 6.28))]))  # noqa: E731
    res = NS(frontier=NS(points=pts, noise_limit=200.0), design=NS(info={"band_edge_rad_s": 0.05}),
             evaluations={"paper": ev(3e10), "automatic": ev(2e8), "buildable": ev(0.8)})
    fig = bs.frontier_figure(res)
    main, strip = fig.axes
    ys = {float(y) for line in main.lines for y in line.get_ydata()}
    assert ys == {0.2, 0.5, 200.0, 3e10, 2e8, 0.8}  # noise amplifications, the budget, the designs
    drawn = sorted((float(x), float(y)) for line in strip.lines for x, y in zip(line.get_xdata(), line.get_ydata()))
    assert drawn == [(0.1, 0.0), (1.0, 0.0), (1.0, 1.0)]  # (band edge, row of its rejection level)
    assert [t.get_text() for t in strip.get_yticklabels()] == ["0.1", "0.3"]
