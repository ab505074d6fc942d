"""``trilayer verify``: a design checked on N members drawn from its uncertainty box, in chunks.

Members are points of the unit cube mapped onto the box (Eq. (11) coefficients x tip mass,
:class:`~trilayer.runtime.model.plant_box.ActuatorBox`): a scrambled Sobol sequence
(:class:`scipy.stats.qmc.Sobol`, member ``k`` is the ``k``-th point whatever the chunking) or
pseudo-random points (chunk ``i`` drawn from ``numpy.random.default_rng([seed, i])``). Each chunk
is checked on its own (:func:`check_chunk`: the package's plant path
:meth:`~trilayer.runtime.model.plant.PlantFamily.response` on a frequency grid, each spec over its
band), so memory is bounded by the chunk size; chunks run in this process by default or on a Dask
cluster (``scheduler="tcp://..."`` or ``workers=N`` for a ``LocalCluster``), with the same members
and the same worst cases either way (the merge is order independent: ties go to the lower member
index). The per-member values are sampled, not certified: see :mod:`trilayer.runtime.qft.certify`.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sys
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["VerifyProblem", "ChunkResult", "VerifyResult", "problem_from_design", "check_chunk", "verify",
           "main", "SAMPLINGS"]

#: Ways to draw members.
SAMPLINGS = ("sobol", "random")
_KINDS = ("stability", "output_disturbance", "input_disturbance", "control_effort", "sensor_noise")


@dataclasses.dataclass(frozen=True)
class VerifyProblem:
    """What a worker needs (picklable): the box, the controller and the specs.

    Parameters
    ----------
    box : ActuatorBox
        The uncertain family.
    zeros, poles : numpy.ndarray
        Of the controller ``G``.
    gain : float
        zpk gain of ``G``.
    specs : tuple of (str, str, float, float, float)
        ``(label, kind, limit, omega_min, omega_max)``.
    omega : numpy.ndarray
        The frequency grid (rad/s).
    """

    box: Any
    zeros: np.ndarray
    poles: np.ndarray
    gain: float
    specs: tuple[tuple[str, str, float, float, float], ...]
    omega: np.ndarray


@dataclasses.dataclass(frozen=True)
class ChunkResult:
    """Worst case of each spec over one chunk.

    Parameters
    ----------
    index : int
        Chunk number.
    n : int
        Members checked.
    worst : dict
        ``{label: (value, member, omega)}`` (``member`` the global member index).
    cpu_s : float
        CPU seconds of the worker.
    """

    index: int
    n: int
    worst: dict[str, tuple[float, int, float]]
    cpu_s: float


@dataclasses.dataclass(frozen=True)
class VerifyResult:
    """Worst case per spec over all members.

    Parameters
    ----------
    n_members : int
    worst : dict
        ``{label: {"value", "limit", "passed", "member", "omega", "parameters"}}``.
    cpu_s : float
        CPU seconds summed over the chunks (every worker).
    wall_s : float
        Wall-clock seconds of the whole run.
    sampling : str
    seed : int
    chunk_size : int
    """

    n_members: int
    worst: dict[str, dict[str, Any]]
    cpu_s: float
    wall_s: float
    sampling: str
    seed: int
    chunk_size: int

    @property
    def passed(self) -> bool:
        """Every spec holds on every member checked."""
        return all(v["passed"] for v in self.worst.values())

    def to_json(self) -> dict[str, Any]:
        """JSON-serialisable form.

        Returns
        -------
        dict
        """
        return {"n_members": self.n_members, "sampling": self.sampling, "seed": self.seed,
                "chunk_size": self.chunk_size, "cpu_s": self.cpu_s, "wall_s": self.wall_s,
                "members_per_cpu_s": self.n_members / self.cpu_s if self.cpu_s > 0 else None,
                "worst": self.worst}


def problem_from_design(design: Mapping[str, Any], n_omega: int = 400) -> VerifyProblem:
    """The verification problem of a design.json mapping (``trilayer reproduce``'s schema).

    Parameters
    ----------
    design : mapping
        ``controller`` (zpk), ``tip_mass_range_kg``, ``disturbance_band_rad_s``, ``alpha``,
        ``output_unit`` and ``checks`` (``required`` of ``robust_stability``,
        ``output_disturbance``, ``input_disturbance``).
    n_omega : int
        Points of the log frequency grid over ``1e-2 .. 2e5`` rad/s (the band ends are added).

    Returns
    -------
    VerifyProblem
    """
    from trilayer.runtime.model import params
    from trilayer.runtime.model.plant_box import ActuatorBox
    from trilayer.runtime.paper.tables import eq11

    if not isinstance(design, Mapping):
        raise TypeError(f"design must be a mapping (design.json), got {type(design).__name__}")
    try:
        ctrl, checks = design["controller"], design["checks"]
        zeros = np.array([complex(a, b) for a, b in ctrl["zeros"]], dtype=complex)
        poles = np.array([complex(a, b) for a, b in ctrl["poles"]], dtype=complex)
        gain = float(ctrl["gain"])
        tip = tuple(float(x) for x in design["tip_mass_range_kg"])
        band = tuple(float(x) for x in design["disturbance_band_rad_s"])
        limits = {k: float(checks[k]["required"]) for k in ("robust_stability", "output_disturbance",
                                                             "input_disturbance")}
        alpha, unit = float(design["alpha"]), str(design["output_unit"])
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"design: not a trilayer design.json mapping ({type(error).__name__}: {error})") from None
    p = params.paper()
    if alpha != p.alpha:
        p = dataclasses.replace(p, alpha=alpha)
    n_omega = int(n_omega)
    if n_omega < 2:
        raise ValueError(f"n_omega must be >= 2, got {n_omega}")
    omega = np.unique(np.concatenate([np.geomspace(1e-2, 2e5, n_omega), band]))
    specs = (("robust_stability", "stability", limits["robust_stability"], 0.0, np.inf),
             ("output_disturbance", "output_disturbance", limits["output_disturbance"], *band),
             ("input_disturbance", "input_disturbance", limits["input_disturbance"], *band))
    return VerifyProblem(ActuatorBox(p, eq11(), tip, units=unit), zeros, poles, gain, specs, omega)


def _unit_points(d: int, start: int, n: int, sampling: str, seed: int, index: int) -> np.ndarray:
    if sampling == "sobol":
        from scipy.stats import qmc

        engine = qmc.Sobol(d, scramble=True, seed=seed)
        if start:
            engine.fast_forward(start)
        with warnings.catch_warnings():  # chunks need not be powers of 2: the points are the same
            warnings.simplefilter("ignore", UserWarning)
            return engine.random(n)
    return np.random.default_rng([seed, index]).random((n, d))


def check_chunk(problem: VerifyProblem, index: int, chunk_size: int, n_total: int, sampling: str = "sobol",
                seed: int = 0) -> ChunkResult:
    """Check members ``[index * chunk_size, ...)`` (at most ``n_total`` in all) on every spec.

    Parameters
    ----------
    problem : VerifyProblem
    index : int
        Chunk number, >= 0.
    chunk_size : int
        Members per chunk.
    n_total : int
        Members of the whole study.
    sampling : {"sobol", "random"}
    seed : int
        Seed of the scrambling or of the random points.

    Returns
    -------
    ChunkResult
    """
    t0 = time.process_time()
    start = index * chunk_size
    n = max(0, min(chunk_size, n_total - start))
    box = problem.box
    x = box.sample(_unit_points(len(box.names), start, n, sampling, seed, index))
    w = problem.omega
    P = box.family(x).response(w)                                       # (n, n_omega)
    s = 1j * w
    G = np.full(s.shape, complex(problem.gain))
    for z in problem.zeros:
        G = G * (s - z)
    for p in problem.poles:
        G = G / (s - p)
    L = P * G
    S = 1.0 / (1.0 + L)
    worst = {}
    for label, kind, limit, lo, hi in problem.specs:
        f = {"stability": L * S, "sensor_noise": L * S, "output_disturbance": S, "input_disturbance": P * S,
             "control_effort": G * S}[kind]
        band = (w >= lo) & (w <= hi)
        mag = np.abs(f[:, band])
        k = int(np.argmax(mag))                                        # first maximum: lowest member
        i, j = divmod(k, mag.shape[1])
        worst[label] = (float(mag[i, j]), start + i, float(w[band][j]))
    return ChunkResult(index, n, worst, time.process_time() - t0)


def _merge(best: dict[str, tuple[float, int, float]], chunk: ChunkResult) -> dict[str, tuple[float, int, float]]:
    out = dict(best)
    for label, (v, i, w) in chunk.worst.items():
        old = out.get(label)
        if old is None or v > old[0] or (v == old[0] and i < old[1]):
            out[label] = (v, i, w)
    return out


class _Heartbeat:
    """A progress line at most every ``every`` seconds (and at the end)."""

    def __init__(self, n_total: int, stream: Any, every: float = 2.0) -> None:
        self.n_total, self.stream, self.every = n_total, stream, every
        self.t0 = self.last = time.perf_counter()
        self.done = 0

    def __call__(self, n: int, best: Mapping[str, tuple[float, int, float]], final: bool = False) -> None:
        self.done += n
        now = time.perf_counter()
        if self.stream is None or (not final and now - self.last < self.every):
            return
        self.last = now
        rate = self.done / max(now - self.t0, 1e-9)
        worst = ", ".join(f"{k} {v[0]:.5g}" for k, v in best.items())
        bar = "#" * int(30 * self.done / max(self.n_total, 1))
        print(f"verify [{bar:<30}] {self.done}/{self.n_total} members, {rate:.0f}/s; worst: {worst}",
              file=self.stream, flush=True)


def verify(problem: VerifyProblem, n_members: int, *, chunk_size: int = 2000, sampling: str = "sobol",
           seed: int = 0, scheduler: str | None = None, workers: int | None = None, client: Any = None,
           progress: Any = None) -> VerifyResult:
    """Check a design on ``n_members`` members of its box, in chunks, here or on Dask.

    Parameters
    ----------
    problem : VerifyProblem
        See :func:`problem_from_design`.
    n_members : int
        Members, >= 1.
    chunk_size : int
        Members per chunk (bounds the memory: about ``chunk_size x n_omega`` complex values
        per temporary).
    sampling : {"sobol", "random"}
        How members are drawn.
    seed : int
        Seed of the Sobol scrambling or of the random points.
    scheduler : str, optional
        Address of a Dask scheduler (``"tcp://host:8786"``).
    workers : int, optional
        Start a ``dask.distributed.LocalCluster`` of this many single-threaded worker processes
        (from a script, call it under ``if __name__ == "__main__":``: the workers are spawned).
    client : dask.distributed.Client, optional
        An existing client (takes precedence).
    progress : file-like, optional
        Where the heartbeat goes (default none).

    Returns
    -------
    VerifyResult
    """
    if isinstance(n_members, bool) or int(n_members) != n_members or n_members < 1:
        raise ValueError(f"n_members must be an integer >= 1, got {n_members!r}")
    if isinstance(chunk_size, bool) or int(chunk_size) != chunk_size or chunk_size < 1:
        raise ValueError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    if sampling not in SAMPLINGS:
        raise ValueError(f"sampling must be one of {SAMPLINGS}, got {sampling!r}")
    if workers is not None and (int(workers) != workers or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    n_members, chunk_size = int(n_members), int(chunk_size)
    n_chunks = -(-n_members // chunk_size)
    beat = _Heartbeat(n_members, progress)
    t0 = time.perf_counter()
    best: dict[str, tuple[float, int, float]] = {}
    cpu = 0.0
    args = (chunk_size, n_members, sampling, int(seed))
    if client is None and scheduler is None and workers is None:
        for i in range(n_chunks):
            chunk = check_chunk(problem, i, *args)
            best, cpu = _merge(best, chunk), cpu + chunk.cpu_s
            beat(chunk.n, best)
    else:
        for chunk in _dask_chunks(problem, n_chunks, args, scheduler, workers, client):
            best, cpu = _merge(best, chunk), cpu + chunk.cpu_s
            beat(chunk.n, best)
    beat(0, best, final=True)
    return _result(problem, best, n_members, cpu, time.perf_counter() - t0, sampling, int(seed), chunk_size)


def _dask_chunks(problem: VerifyProblem, n_chunks: int, args: tuple, scheduler: str | None, workers: int | None,
                 client: Any):
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ModuleNotFoundError as error:
        raise ModuleNotFoundError(f"Dask is needed for --scheduler/--workers ({error}); install it with: "
                                  "pip install 'trilayer[dask]'") from None
    own = []
    if client is None:
        if scheduler is not None:
            client = Client(scheduler)
        else:
            cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
            own.append(cluster)
        own.insert(0, client)
    try:
        shared = client.scatter(problem, broadcast=True)
        futures = [client.submit(check_chunk, shared, i, *args, pure=False) for i in range(n_chunks)]
        for future in as_completed(futures):
            yield future.result()
            future.release()
    finally:
        for thing in own:
            thing.close()


def _result(problem: VerifyProblem, best: Mapping[str, tuple[float, int, float]], n: int, cpu: float, wall: float,
            sampling: str, seed: int, chunk_size: int) -> VerifyResult:
    limits = {label: limit for label, _, limit, _, _ in problem.specs}
    d = len(problem.box.names)
    worst = {}
    for label, (v, i, w) in best.items():
        chunk, offset = divmod(i, chunk_size)
        u = _unit_points(d, chunk * chunk_size, offset + 1, sampling, seed, chunk)[offset]
        x = problem.box.sample(u[None])[0]
        worst[label] = {"value": v, "limit": limits[label], "passed": bool(v <= limits[label]), "member": int(i),
                        "omega": w, "parameters": problem.box.parameters_of(x)}
    return VerifyResult(n, worst, cpu, wall, sampling, seed, chunk_size)


# --------------------------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------------------------

def main(args: Any) -> int:
    """Handler of ``trilayer verify``: 0 if every spec holds on every member, 1 if not, 2 on bad input.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed ``trilayer verify`` arguments.

    Returns
    -------
    int
    """
    path = pathlib.Path(args.design)
    try:
        design = json.loads(path.read_text())
        problem = problem_from_design(design, n_omega=args.n_omega)
    except (OSError, ValueError, TypeError) as error:
        print(f"trilayer verify: error: {path}: {error}", file=sys.stderr)
        return 2
    if args.json is not None and args.json.exists() and args.json.is_dir():
        print(f"trilayer verify: error: --json {args.json} is a folder", file=sys.stderr)
        return 2
    try:
        result = verify(problem, args.members, chunk_size=args.chunk, sampling=args.sampling, seed=args.seed,
                        scheduler=args.scheduler, workers=args.workers, progress=None if args.quiet else sys.stderr)
    except ModuleNotFoundError as error:
        print(f"trilayer verify: error: {error}", file=sys.stderr)
        return 2
    for label, v in result.worst.items():
        params = ", ".join(f"{k}={x:.6g}" for k, x in v["parameters"].items())
        print(f"{label}: worst {v['value']:.6g} (limit {v['limit']:.6g}, {'ok' if v['passed'] else 'FAILS'}) "
              f"at omega={v['omega']:.6g} rad/s, member {v['member']} ({params})")
    print(f"{result.n_members} members ({result.sampling}, seed {result.seed}) in {result.wall_s:.1f} s, "
          f"{result.cpu_s:.1f} CPU-s: {result.n_members / max(result.cpu_s, 1e-9):.0f} members per CPU-s")
    if args.json is not None:
        from trilayer.runtime import atomic

        atomic.write_text(args.json, json.dumps(result.to_json(), indent=1))
    return 0 if result.passed else 1
