"""Measuring and reporting: CPU and wall medians, three paths side by side, the JSON file.

Every case times, in one process and on the same inputs, up to three ways of doing the same
work and reports each one's median CPU time (``time.process_time``: all threads of this
process, so machine load from other processes cancels) and wall time:

* **package** - this package's code;
* **best plain** - the best plain numpy/scipy code a competent user would write for the work
  (:mod:`trilayer.runtime.bench.plain`): the bar the package must clear (``vs_best >= 1``);
* **naive** - one python-control or scipy object or call per member, as a user without any
  batching would write it (run on a stated subset of members where it is too slow, and
  extrapolated linearly per member: it is a loop over members by construction);

plus, where one is meaningful, an arithmetic or memory-bandwidth **floor**. Ratios are of CPU
medians. Agreement of the package with the reference results is checked against each case's
tolerance (exit status 1 if out); speed is reported, never asserted.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import sys
import time
import tracemalloc
from collections.abc import Callable, Sequence
from typing import Any

import numpy

from trilayer.runtime import atomic

__all__ = ["Timing", "CaseResult", "Case", "measure", "measure_side_by_side", "peak_memory", "max_rel", "machine",
           "format_result", "write_json", "run_cases", "main", "MIN_CPU_S", "MAX_ROUNDS",
           "ROUNDS_BUDGET_S"]


@dataclasses.dataclass(frozen=True)
class Timing:
    """Median CPU and wall seconds of one path, for the whole work.

    Parameters
    ----------
    cpu_s : float
        median CPU time (``time.process_time``), s.
    wall_s : float
        median wall time (``time.perf_counter``), s.
    runs : int or None
        how many timed runs the medians are of (None: one measurement made otherwise, e.g. a
        subprocess).
    """

    cpu_s: float
    wall_s: float
    runs: int | None = None

    def scaled(self, factor: float) -> Timing:
        """The same timing extrapolated by ``factor`` (a subset run scaled to the whole work)."""
        return Timing(self.cpu_s * factor, self.wall_s * factor, self.runs)

    def as_json(self) -> dict[str, float | int | None]:
        """``{"cpu_s": ..., "wall_s": ..., "runs": ...}``."""
        return {"cpu_s": self.cpu_s, "wall_s": self.wall_s, "runs": self.runs}


@dataclasses.dataclass(frozen=True)
class CaseResult:
    """The outcome of one benchmark case.

    Parameters
    ----------
    name : str
        case name (stable: it is the key in the JSON file).
    work : float
        number of work units (``unit``) in the whole work.
    unit : str
        what one work unit is, e.g. ``"member x frequency"``.
    package : Timing
        the package path.
    best : Timing or None
        the best plain numpy/scipy code (:mod:`trilayer.runtime.bench.plain`), if the case has one.
    naive : Timing or None
        the naive per-member peer (python-control, scipy, sympy), extrapolated if ``note`` says so.
    floor : Timing or None
        an arithmetic or memory-bandwidth floor for the same sizes, where meaningful.
    agreement : float
        largest difference between the package's and the reference results (see ``metric``).
    tolerance : float
        the largest ``agreement`` the case accepts; also applied to ``best_agreement``.
    metric : str
        how ``agreement`` is measured.
    best_agreement : float or None
        the same measure between the best plain code's result and the reference: the plain
        competitor must compute the same thing.
    peak_memory_bytes : int or None
        peak traced memory of one package run, bytes; ``None`` when not traced.
    budget_s : float or None
        a time budget the package path must meet instead of a peer (``derive``, the QFT
        gallery designs).
    budget_clock : {"wall", "CPU"}
        which of the package's times ``budget_s`` applies to.
    note : str
        anything needed to read the figures (sizes, subsets, what each path does).
    scaling : tuple of (str, float) pairs
        optional scaling rows ``(label, CPU seconds)`` of the package path.
    others : tuple of (str, Timing) pairs
        further paths timed beside the others, shown for context and not compared (e.g. the
        best plain code without the argument checks the package and ``best`` make).
    """

    name: str
    work: float
    unit: str
    package: Timing
    best: Timing | None
    naive: Timing | None
    floor: Timing | None
    agreement: float
    tolerance: float
    metric: str
    best_agreement: float | None = None
    peak_memory_bytes: int | None = None
    budget_s: float | None = None
    budget_clock: str = "wall"
    note: str = ""
    scaling: tuple[tuple[str, float], ...] = ()
    others: tuple[tuple[str, Timing], ...] = ()

    @property
    def vs_best(self) -> float | None:
        """``best.cpu_s / package.cpu_s``: >= 1 means the package is at least as fast."""
        return None if self.best is None else self.best.cpu_s / self.package.cpu_s

    @property
    def vs_naive(self) -> float | None:
        """``naive.cpu_s / package.cpu_s``."""
        return None if self.naive is None else self.naive.cpu_s / self.package.cpu_s

    @property
    def agrees(self) -> bool:
        """Package and best plain code both within ``tolerance`` of the reference."""
        return bool(self.agreement <= self.tolerance
                    and (self.best_agreement is None or self.best_agreement <= self.tolerance))

    def as_json(self) -> dict[str, Any]:
        """The JSON record of the case: exactly the keys of the ``--json`` schema."""
        def timing(t: Timing | None) -> dict[str, float] | None:
            return None if t is None else t.as_json()

        return {"name": self.name, "unit": self.unit, "work": float(self.work),
                "agreement": self.agreement, "best_agreement": self.best_agreement,
                "tolerance": self.tolerance, "package": timing(self.package),
                "best": timing(self.best), "naive": timing(self.naive), "floor": timing(self.floor),
                "vs_best": self.vs_best, "vs_naive": self.vs_naive, "budget_s": self.budget_s,
                "others": {label: t.as_json() for label, t in self.others}}


@dataclasses.dataclass(frozen=True)
class Case:
    """A benchmark case: ``run(quick, repeats)`` returns a :class:`CaseResult`.

    Parameters
    ----------
    name : str
        the case's key.
    summary : str
        one line: the work and the peers.
    run : callable
        ``run(quick, repeats) -> CaseResult``.
    """

    name: str
    summary: str
    run: Callable[[bool, int], CaseResult]


#: A full run keeps timing a fast case until each of its paths has this much CPU time in all...
MIN_CPU_S = 0.5
#: ... in at most this many interleaved rounds ...
MAX_ROUNDS = 41
#: ... and while the case's rounds have taken less than this much CPU time in all.
ROUNDS_BUDGET_S = 15.0


def measure(fn: Callable[[], Any], repeats: int) -> tuple[Timing, Any]:
    """Median CPU and wall time of ``repeats`` calls of ``fn``, and the last result.

    Parameters
    ----------
    fn : callable
        the work, without arguments.
    repeats : int
        number of timed calls, >= 1.

    Returns
    -------
    timing : Timing
    result : object
        what the last call returned.
    """
    return measure_side_by_side({"fn": fn}, repeats)["fn"]


def measure_side_by_side(paths: dict[str, Callable[[], Any]], repeats: int,
                         extend: bool = False) -> dict[str, tuple[Timing, Any]]:
    """:func:`measure` for several paths, their runs interleaved (A B C, B C A, C A B, ...).

    On a shared machine the load drifts; interleaving exposes every path to the same drift, so
    their ratio holds where separate blocks of runs would not, and rotating the order puts no
    path always first (after the previous case, or after the slowest path). With ``extend``, a
    fast case gets more rounds than ``repeats``: while some path has less than
    :data:`MIN_CPU_S` of CPU time in all, up to :data:`MAX_ROUNDS` rounds and
    :data:`ROUNDS_BUDGET_S` CPU-s (five runs of a 20 ms path are at the mercy of a few
    milliseconds of noise).

    Parameters
    ----------
    paths : dict of str to callable
        the works to compare, without arguments.
    repeats : int
        timed calls of each, >= 1 (at least).
    extend : bool
        add rounds to a fast case (``trilayer bench`` does, except with ``--quick``); else
        exactly ``repeats`` rounds.

    Returns
    -------
    dict of str to (Timing, object)
        each path's median timing (with its number of runs) and its last result.
    """
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
    if not paths:
        raise ValueError("paths must name at least one path to time")
    names = list(paths)
    cpu = {name: [] for name in names}
    wall = {name: [] for name in names}
    results: dict[str, Any] = {}
    rounds = 0
    while rounds < repeats or (extend and rounds < MAX_ROUNDS and sum(map(sum, cpu.values())) < ROUNDS_BUDGET_S
                               and min(map(sum, cpu.values())) < MIN_CPU_S):
        k = rounds % len(names)
        for name in names[k:] + names[:k]:
            c0, w0 = time.process_time(), time.perf_counter()
            results[name] = paths[name]()
            cpu[name].append(time.process_time() - c0)
            wall[name].append(time.perf_counter() - w0)
        rounds += 1
    return {name: (Timing(statistics.median(cpu[name]), statistics.median(wall[name]), rounds), results[name])
            for name in names}


def peak_memory(fn: Callable[[], Any]) -> int:
    """Peak memory traced by :mod:`tracemalloc` (numpy buffers included) during one call, bytes.

    Parameters
    ----------
    fn : callable
        the work, without arguments.

    Returns
    -------
    int
    """
    was_tracing = tracemalloc.is_tracing()
    if not was_tracing:
        tracemalloc.start()
    tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0]
    try:
        fn()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        if not was_tracing:
            tracemalloc.stop()
    return max(0, peak - base)


def max_rel(result: numpy.ndarray, reference: numpy.ndarray, floor: float = 0.0) -> float:
    """``max |a - b| / max(|b|, floor)`` elementwise: the largest relative difference.

    Parameters
    ----------
    result, reference : numpy.ndarray
        arrays of one shape.
    floor : float
        smallest denominator.

    Returns
    -------
    float
    """
    a, b = numpy.asarray(result), numpy.asarray(reference)
    if a.shape != b.shape:
        raise ValueError(f"result shape {a.shape} differs from reference {b.shape}")
    scale = numpy.maximum(numpy.abs(b), floor)
    return float(numpy.max(numpy.abs(a - b) / scale))


def machine() -> dict[str, Any]:
    """What the figures were measured on: platform, CPUs, library versions and the BLAS in use.

    Returns
    -------
    dict
        ``blas`` lists the thread pools ``threadpoolctl`` finds (library, version, threads).
    """
    import control
    import scipy
    import threadpoolctl

    blas = [{key: info.get(key) for key in ("internal_api", "version", "num_threads",
                                            "threading_layer", "architecture")}
            for info in threadpoolctl.threadpool_info()]
    return {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(), "python": platform.python_version(),
            "numpy": numpy.__version__, "scipy": scipy.__version__, "control": control.__version__,
            "blas": blas, "load_average_1min": os.getloadavg()[0]}


def _seconds(x: float) -> str:
    return f"{x * 1e3:.3g} ms" if x < 1 else f"{x:.3g} s"


def format_result(result: CaseResult) -> str:
    """The lines ``trilayer bench`` prints for one case.

    Parameters
    ----------
    result : CaseResult

    Returns
    -------
    str
    """
    lines = [f"  {'':<11} {'CPU':>10} {'wall':>10} {'runs':>5}   throughput (CPU)"]
    for label, timing in (("package", result.package), ("best plain", result.best),
                          ("naive", result.naive), ("floor", result.floor), *result.others):
        if timing is not None:
            runs = "" if timing.runs is None else str(timing.runs)
            lines.append(f"  {label:<11} {_seconds(timing.cpu_s):>10} {_seconds(timing.wall_s):>10} {runs:>5}   "
                         f"{result.work / max(timing.cpu_s, 1e-12):.4g} {result.unit}/s")
    if result.budget_s is not None:
        lines.append(f"  {'budget':<11} {_seconds(result.budget_s):>21} ({result.budget_clock})")
    ratios = []
    if result.vs_best is not None:
        ratios.append(f"package vs best plain {result.vs_best:.3g}x (target >= 1)")
    if result.vs_naive is not None:
        ratios.append(f"vs naive {result.vs_naive:.3g}x")
    if result.floor is not None:
        ratios.append(f"{result.package.cpu_s / max(result.floor.cpu_s, 1e-12):.3g}x the floor")
    for label, timing in result.others:
        ratios.append(f"vs {label} {timing.cpu_s / result.package.cpu_s:.3g}x")
    if ratios:
        lines.append("  " + "; ".join(ratios))
    status = "ok" if result.agrees else "OUT OF TOLERANCE"
    best = "" if result.best_agreement is None else f", best plain {result.best_agreement:.3g}"
    lines.append(f"  agreement {result.agreement:.3g}{best} <= {result.tolerance:g} [{status}] "
                 f"({result.metric})")
    if result.peak_memory_bytes is not None:
        lines.append(f"  peak memory of the package path: {result.peak_memory_bytes / 2**20:.1f} MiB")
    for label, seconds in result.scaling:
        lines.append(f"    {label:<40} {_seconds(seconds):>10} CPU")
    if result.note:
        lines.append(f"  note: {result.note}")
    return "\n".join(lines)


def write_json(path: str | os.PathLike, results: Sequence[CaseResult],
               machine_info: dict[str, Any]) -> None:
    """Write the ``--json`` file whole (a temporary file in the same folder, then a rename).

    Parameters
    ----------
    path : str or os.PathLike
        the file.
    results : sequence of CaseResult
    machine_info : dict
        from :func:`machine`.
    """
    document = {"machine": machine_info, "cases": [r.as_json() for r in results]}
    atomic.write_text(path, json.dumps(document, indent=2, allow_nan=False) + "\n")


def run_cases(cases: Sequence[Case], quick: bool = False, repeats: int | None = None,
              names: Sequence[str] | None = None,
              out: Callable[[str], None] = print) -> list[CaseResult]:
    """Run benchmark cases and print a report, a progress line per case.

    Parameters
    ----------
    cases : sequence of Case
        the registered cases.
    quick : bool, optional
        small sizes (for the tests), not for figures.
    repeats : int, optional
        timed runs per path (default 5, or 3 with ``quick``); the median is reported.
    names : sequence of str, optional
        run only these cases (default: all).
    out : callable, optional
        where the lines go.

    Returns
    -------
    list of CaseResult
    """
    repeats = (3 if quick else 5) if repeats is None else repeats
    known = {case.name: case for case in cases}
    unknown = sorted(set(names or ()) - set(known))
    if unknown:
        raise ValueError(f"unknown case(s) {unknown}; expected some of {list(known)}")
    selected = [case for case in cases if not names or case.name in names]
    results = []
    for i, case in enumerate(selected, 1):
        out(f"[{i}/{len(selected)}] {case.name}: {case.summary}{' (quick sizes)' if quick else ''}")
        start = time.perf_counter()
        result = case.run(quick, repeats)
        results.append(result)
        out(format_result(result))
        out(f"  ({time.perf_counter() - start:.1f} s for the case)")
    return results


def _profile() -> None:
    """Profile one ``trilayer reproduce`` into a temporary folder; print the top of cProfile."""
    import cProfile
    import pstats
    import tempfile

    from trilayer.runtime.report import reproduce

    with tempfile.TemporaryDirectory(prefix="trilayer-profile-") as tmp:
        profiler = cProfile.Profile()
        profiler.enable()
        try:
            reproduce.run(os.path.join(tmp, "report"))
        finally:
            profiler.disable()
    print("cProfile of one `trilayer reproduce`, sorted by cumulative time:")
    pstats.Stats(profiler, stream=sys.stdout).sort_stats("cumulative").print_stats(40)


def main(args: argparse.Namespace, cases: Sequence[Case]) -> int:
    """Carry out ``trilayer bench`` with parsed arguments.

    Parameters
    ----------
    args : argparse.Namespace
        ``json``, ``quick``, ``case``, ``repeats``, ``profile`` (see ``trilayer bench --help``).
    cases : sequence of Case
        the registered cases.

    Returns
    -------
    int
        0, 1 if a case is out of tolerance, 2 for a usage error.
    """
    if args.repeats is not None and args.repeats < 1:
        print(f"trilayer bench: error: --repeats must be >= 1, got {args.repeats}", file=sys.stderr)
        return 2
    unknown = sorted(set(args.case or ()) - {case.name for case in cases})
    if unknown:
        print(f"trilayer bench: error: --case: unknown case(s) {unknown}; expected some of "
              f"{[case.name for case in cases]}", file=sys.stderr)
        return 2
    if args.json is not None:
        try:  # before the benchmark, so that its results are not lost at the end
            atomic.check_file_target(args.json)
        except atomic.TargetError as error:
            print(f"trilayer bench: error: --json {error}", file=sys.stderr)
            return 2
    if getattr(args, "profile", False):
        _profile()
        return 0
    info = machine()
    blas = ", ".join(f"{b['internal_api']} {b['version']} ({b['num_threads']} threads)"
                     for b in info["blas"]) or "none found"
    print(f"trilayer bench on {info['platform']}, {info['cpu_count']} CPU(s), BLAS: {blas}, load "
          f"average {info['load_average_1min']:.2f}; medians of interleaved runs ({args.repeats or (3 if args.quick else 5)} "
          f"by default{'' if args.quick else f'; a fast case more, until each path has {MIN_CPU_S:g} CPU-s'}; "
          "the runs column gives each path's count), ratios of CPU time", flush=True)
    results = run_cases(cases, quick=args.quick, repeats=args.repeats, names=args.case,
                        out=lambda line: print(line, flush=True))
    try:
        import resource  # POSIX only
    except ImportError:
        pass
    else:
        peak_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux
        print(f"peak resident memory of the whole run (all paths): {peak_rss:.0f} MiB")
    if args.json is not None:
        write_json(args.json, results, info)
        print(f"wrote {args.json}")
    bad = [r.name for r in results if not r.agrees]
    if bad:
        print(f"out of tolerance: {bad}", file=sys.stderr)
        return 1
    return 0
