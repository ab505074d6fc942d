"""``trilayer verify``: sampled studies in chunks, in-process and on a real Dask LocalCluster."""

from __future__ import annotations

import json

import numpy as np
import pytest

from trilayer.runtime import verify
from trilayer.runtime.cli import main as cli_main


@pytest.fixture(scope="module")
def design_json(tmp_path_factory):
    """design.json of the paper's Eq. (40) controller (no design run needed)."""
    from trilayer.runtime.paper import actuator_control as ac

    prob = ac.problem(n_random=0)
    G = ac.paper_design().controller
    doc = {"output_unit": prob.output_unit, "alpha": prob.alpha,
           "tip_mass_range_kg": list(prob.tip_mass_range), "disturbance_band_rad_s": list(prob.disturbance_band),
           "controller": {"zeros": [[z.real, z.imag] for z in G.zeros], "poles": [[p.real, p.imag] for p in G.poles],
                          "gain": float(G.gain)},
           "checks": {"robust_stability": {"required": 1.1}, "output_disturbance": {"required": 0.1},
                      "input_disturbance": {"required": 0.1}}}
    path = tmp_path_factory.mktemp("verify") / "design.json"
    path.write_text(json.dumps(doc))
    return path, doc


@pytest.fixture(scope="module")
def problem(design_json):
    return verify.problem_from_design(design_json[1], n_omega=80)


def test_members_do_not_depend_on_the_chunking(problem):
    a = verify.verify(problem, 300, chunk_size=100)
    b = verify.verify(problem, 300, chunk_size=75)
    assert a.worst == b.worst
    c = verify.verify(problem, 300, chunk_size=100, sampling="random", seed=3)
    again = verify.check_chunk(problem, 1, 100, 300, "random", 3)
    assert again.worst == verify.check_chunk(problem, 1, 100, 300, "random", 3).worst  # chunk 1: same members
    assert c.worst != a.worst  # another sampling, other members


def test_worst_case_is_recomputed_on_the_plant_path(problem):
    res = verify.verify(problem, 200, chunk_size=64)
    box = problem.box
    for label, v in res.worst.items():
        x = np.array([v["parameters"][n] for n in box.names])
        P = box.family(x[None]).response(np.array([v["omega"]]))[0, 0]
        s = 1j * v["omega"]
        G = problem.gain * np.prod(s - problem.zeros) / np.prod(s - problem.poles)
        f = {"robust_stability": G * P / (1 + G * P), "output_disturbance": 1 / (1 + G * P),
             "input_disturbance": P / (1 + G * P)}[label]
        assert abs(f) == pytest.approx(v["value"], rel=1e-9)
    assert not res.passed  # Eq. (40) misses the specs (issue 6)
    assert res.worst["robust_stability"]["value"] > 1.1


def test_dask_local_cluster_of_two_workers_gives_identical_worst_cases(problem):
    distributed = pytest.importorskip("dask.distributed")
    here = verify.verify(problem, 400, chunk_size=50)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        there = verify.verify(problem, 400, chunk_size=50, client=client)
    assert there.worst == here.worst
    assert there.n_members == here.n_members == 400


def test_cli_writes_the_worst_cases_and_fails_the_paper_design(design_json, tmp_path, capsys):
    out = tmp_path / "worst.json"
    code = cli_main(["verify", str(design_json[0]), "-n", "120", "--chunk", "50", "--n-omega", "60", "--quiet",
                     "--json", str(out)])
    assert code == 1
    doc = json.loads(out.read_text())
    assert doc["n_members"] == 120 and set(doc["worst"]) == {"robust_stability", "output_disturbance",
                                                             "input_disturbance"}
    assert "robust_stability: worst" in capsys.readouterr().out


def test_bad_input(tmp_path, problem):
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert cli_main(["verify", str(bad), "--quiet"]) == 2
    assert cli_main(["verify", str(tmp_path / "missing.json"), "--quiet"]) == 2
    with pytest.raises(ValueError, match="n_members"):
        verify.verify(problem, 0)
    with pytest.raises(ValueError, match="sampling"):
        verify.verify(problem, 10, sampling="grid")
