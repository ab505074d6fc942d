"""``trilayer bench --quick``: the JSON schema, and that package and reference agree.

Ratios are *not* checked against their targets: speed is claimed by a full benchmark run on a
stated machine, and a test must not fail on a slow one. Agreement is checked against the
tolerances the project states for each case (issue 7), written here independently of the
tolerances the benchmark module declares for itself.
"""

import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest

from trilayer.runtime import bench, cli
from trilayer.runtime.bench import core as bench_core

#: Largest accepted ``agreement`` per case, as the project states it.
STATED_TOLERANCE = {
    "family_response": 1e-10,     # response() vs python-control evaluation of the same member
    "bounds": 0.25,               # dB: within the 0.25 dB Nichols grid step
    "tracking_bound": 1e-9,       # dB: the bound edges vs the every-pair union (identical in practice)
    "closed_loop_simulation": 1e-6,  # of the signal amplitude
    # the paper's loop: Eq. (40) has G(inf)/G(0) ~ 1e11, so every double-precision state-space
    # simulation of it is off by ~1e-5 of the amplitude (exact mpmath step of one member: batched
    # 1.7e-5, control.forced_response 3.5e-5); two correct simulators agree to ~2e-5, not 1e-6
    "closed_loop_simulation_paper": 1e-4,
    "element_matrices": 1e-12,    # same closed forms, two evaluators
    "derive_wall_time": 0.0,      # regenerated files identical to generated/
    "fem_eigen": 1e-8,            # natural frequencies, batched vs scipy.linalg.eigh
    "verify_throughput": 1e-5,    # worst |T| vs python-control (Eq. 40 spans 13 decades)
    # QFT gallery designs: no spec exceeded on the brute-force check, no unstable member
    **{f"gallery_{n}": 0.0 for n in ("horowitz_sidi", "toolbox_ex1", "flexible", "unstable",
                                     "nonminimum_phase", "delay", "interval")},
}
CASE_KEYS = {"name", "unit", "work", "agreement", "best_agreement", "tolerance", "package", "best",
             "naive", "floor", "vs_best", "vs_naive", "budget_s", "others"}


#: The cases of the quick run: all but six of the seven gallery cases, which run the same code
#: on other problems (their designs are checked by tests/test_qft_gallery.py; about 20 CPU-s).
QUICK_CASES = [case for case in bench.CASES
               if not case.name.startswith("gallery_") or case.name == "gallery_horowitz_sidi"]


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """One ``trilayer bench --quick --repeats 1 --json FILE --case ...`` in a fresh interpreter."""
    path = tmp_path_factory.mktemp("bench") / "bench.json"
    # the `trilayer` command line of this checkout (no install needed)
    names = [arg for case in QUICK_CASES for arg in ("--case", case.name)]
    proc = subprocess.run([sys.executable, "-c", bench.IN_FRESH_INTERPRETER, "bench", "--quick",
                           "--repeats", "1", "--json", str(path), *names],
                          capture_output=True, text=True, timeout=600)
    return proc, path


def test_quick_run_succeeds_with_a_progress_line_per_case(quick_run):
    proc, _ = quick_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for i, case in enumerate(QUICK_CASES, 1):
        assert f"[{i}/{len(QUICK_CASES)}] {case.name}:" in proc.stdout


def test_json_has_exactly_the_schema(quick_run):
    _, path = quick_run
    document = json.loads(path.read_text(encoding="utf-8"))
    assert set(document) == {"machine", "cases"}
    assert document["machine"]["cpu_count"] == __import__("os").cpu_count()
    assert [c["name"] for c in document["cases"]] == [case.name for case in QUICK_CASES]
    for record in document["cases"]:
        assert set(record) == CASE_KEYS, record
        assert isinstance(record["name"], str)
        assert isinstance(record["agreement"], float) and math.isfinite(record["agreement"]), record
        assert record["package"]["cpu_s"] > 0 and record["package"]["wall_s"] > 0, record
        for path, ratio in (("best", "vs_best"), ("naive", "vs_naive")):
            if record[path] is None:
                assert record[ratio] is None, record
                continue
            assert set(record[path]) == {"cpu_s", "wall_s", "runs"}
            runs = record[path]["runs"]
            assert runs is None or (isinstance(runs, int) and runs >= 1), record
            assert all(isinstance(record[path][k], float) and math.isfinite(record[path][k]) and record[path][k] > 0
                       for k in ("cpu_s", "wall_s"))
            assert record[ratio] == pytest.approx(record[path]["cpu_s"] / record["package"]["cpu_s"])
        assert isinstance(record["others"], dict), record
        for timing in record["others"].values():
            assert set(timing) == {"cpu_s", "wall_s", "runs"} and timing["cpu_s"] > 0 and timing["wall_s"] > 0, record
    by_name = {r["name"]: r for r in document["cases"]}
    # every case but the derive budget has the best plain code and the naive peer beside it
    # (budget cases: the derive wall time and the QFT gallery designs, which have no peer)
    for name, record in by_name.items():
        budget_case = name == "derive_wall_time" or name.startswith("gallery_")
        assert (record["best"] is None) == budget_case, name
        assert (record["budget_s"] is None) != budget_case, name
    assert set(by_name["element_matrices"]["others"]) == {"unchecked"}
    blas = document["machine"]["blas"]
    assert isinstance(blas, list) and all("internal_api" in b for b in blas)


def test_agreement_is_within_the_stated_tolerance(quick_run):
    _, path = quick_run
    for record in json.loads(path.read_text(encoding="utf-8"))["cases"]:
        assert record["name"] in STATED_TOLERANCE, f"no stated tolerance for {record['name']}"
        assert 0.0 <= record["agreement"] <= STATED_TOLERANCE[record["name"]], record
        if record["best_agreement"] is not None:  # the plain competitor computes the same thing
            assert 0.0 <= record["best_agreement"] <= STATED_TOLERANCE[record["name"]], record


def test_every_registered_case_has_a_stated_tolerance():
    assert {case.name for case in bench.CASES} <= set(STATED_TOLERANCE)


def test_side_by_side_rotates_the_order_and_extends_only_a_fast_case_when_asked():
    order = []
    paths = {name: (lambda name=name: order.append(name) or name) for name in "abc"}
    side = bench_core.measure_side_by_side(paths, 3)
    assert order == list("abc" "bca" "cab")  # no path always first
    assert {name: (t.runs, result) for name, (t, result) in side.items()} == {n: (3, n) for n in "abc"}
    order.clear()
    side = bench_core.measure_side_by_side(paths, 3, extend=True)  # microseconds a call: every round allowed
    assert len(order) == 3 * bench_core.MAX_ROUNDS and all(t.runs == bench_core.MAX_ROUNDS for t, _ in side.values())

    def slow():  # 60 ms of CPU a call on any machine: MIN_CPU_S after about 9 rounds
        start = time.process_time()
        while time.process_time() - start < 0.06:
            pass
    runs = bench_core.measure_side_by_side({"slow": slow}, 2, extend=True)["slow"][0].runs
    assert 2 <= runs < bench_core.MAX_ROUNDS
    with pytest.raises(ValueError, match="paths"):
        bench_core.measure_side_by_side({}, 3)


def test_bench_help_states_the_extension_rule_of_the_code(capsys):
    with pytest.raises(SystemExit):
        cli.main(["bench", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"{bench_core.MIN_CPU_S:g} CPU-s (up to {bench_core.MAX_ROUNDS} runs and " \
        f"{bench_core.ROUNDS_BUDGET_S:g} CPU-s for the case)" in text


def test_measure_takes_medians_and_returns_the_last_result():
    calls = []

    def work():
        calls.append(None)
        sum(range(20000 * len(calls)))  # the 3rd of 5 calls takes the median time
        return len(calls)

    timing, result = bench.measure(work, 5)
    assert result == 5 and len(calls) == 5 and timing.cpu_s >= 0 and timing.wall_s > 0
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="repeats"):
            bench.measure(work, bad)


def test_peak_memory_sees_numpy_buffers():
    n = 2_000_000  # 16 MB of float64
    assert bench.peak_memory(lambda: np.ones(n).sum()) >= 8 * n
    assert bench.peak_memory(lambda: None) < 8 * n / 100


def test_write_json_replaces_the_file_whole(tmp_path):
    path = tmp_path / "out.json"
    path.write_text("old content that is not JSON", encoding="utf-8")
    result = bench.CaseResult(name="x", work=10, unit="thing", package=bench.Timing(1.0, 1.5),
                              best=bench.Timing(2.0, 2.5), naive=None, floor=None, agreement=0.0,
                              tolerance=0.0, metric="none")
    bench.write_json(path, [result], {"cpu_count": 1})
    assert json.loads(path.read_text(encoding="utf-8")) == {
        "machine": {"cpu_count": 1},
        "cases": [{"name": "x", "unit": "thing", "work": 10.0, "agreement": 0.0,
                   "best_agreement": None, "tolerance": 0.0,
                   "package": {"cpu_s": 1.0, "wall_s": 1.5, "runs": None},
                   "best": {"cpu_s": 2.0, "wall_s": 2.5, "runs": None},
                   "naive": None, "floor": None, "vs_best": 2.0, "vs_naive": None,
                   "budget_s": None, "others": {}}]}
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]  # no temporary left behind


def test_unknown_case_names_are_rejected():
    with pytest.raises(ValueError, match="unknown case"):
        bench.run(quick=True, names=["no_such_case"], out=lambda line: None)


def test_derive_subcommand_is_unchanged_by_bench():
    args = cli.build_parser().parse_args(["derive", "--check"])
    assert args.check is True and args.command == "derive"
    args = cli.build_parser().parse_args(["bench", "--quick", "--json", "x.json"])
    assert args.quick is True and str(args.json) == "x.json" and args.command == "bench"


def test_plain_element_matrices_equal_the_generated_ones_across_blocks():
    # the quick run's 10^4 elements fit one block; this walks several (the last one partial)
    from trilayer.generated import beam_element
    from trilayer.runtime.bench import plain

    rng = np.random.default_rng(3)
    length, rho_a, EI = (rng.uniform(0.5, 2.0, 50) for _ in range(3))
    mass, stiffness = plain.element_matrices(EI, rho_a, length, block=16)
    np.testing.assert_allclose(mass, beam_element.element_mass(length, rho_a), rtol=1e-14)
    np.testing.assert_allclose(stiffness, beam_element.element_stiffness(EI, length), rtol=1e-14)


@pytest.mark.parametrize("bad", [0.0, -1.0, np.inf, np.nan])
@pytest.mark.parametrize("which", ["EI", "rho_a", "length"])
def test_checked_plain_element_matrices_refuse_what_the_generated_ones_refuse(which, bad):
    # the bench's "best plain" element matrices make the package's argument checks: same work
    from trilayer.generated import beam_element
    from trilayer.runtime.bench import plain

    args = {name: np.full(40, 1.5) for name in ("EI", "rho_a", "length")}
    args[which][17] = bad
    with pytest.raises(ValueError, match=which):
        plain.element_matrices(args["EI"], args["rho_a"], args["length"], check=True)
    with pytest.raises(ValueError, match=which):
        if which == "EI":
            beam_element.element_stiffness(args["EI"], args["length"])
        else:
            beam_element.element_mass(args["length"], args["rho_a"])
    with np.errstate(all="ignore"):  # unchecked: no error, whatever comes out
        mass, _ = plain.element_matrices(args["EI"], args["rho_a"], args["length"])
    assert mass.shape == (4, 4, 40)
