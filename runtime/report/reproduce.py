"""``trilayer reproduce``: the paper, recomputed by the package, as one self-contained report.

Every number in the report is computed here by the package's own modules, never typed in:

* **Model** - the admittance (:mod:`trilayer.runtime.model.admittance`: exact vs series, Table 2 and the
  identification of its parameters, the Eq. (10) coefficients as printed vs derived, the Eq. (11)
  intervals vs the package's Golubev procedure) and the mechanics (:mod:`trilayer.runtime.model.fem`:
  Tables 4 and 5, convergence vs the analytic cantilever), with the Fig. 4, 5, 9, 10 and 12
  equivalents;
* **Control** - the robust control problem and the paper's vs the automatic QFT design, spec by
  spec (:mod:`trilayer.runtime.paper.actuator_control`, :mod:`trilayer.runtime.report.figures_control`);
* **Errata** - the symbolic and numeric findings together (:func:`trilayer.runtime.paper.errata.collect`).

The folder is written by :class:`trilayer.runtime.report.html.Report`, whole or not at all. A parameter
file given with ``--params`` is read and validated before any heavy work, so a broken or missing
file costs nothing and leaves an earlier report untouched.

Layout of the output folder::

    report.html      self-contained (figures embedded)
    figures/*.png    fig04_admittance, fig05_interval_admittance, fig09_mode_shapes, ...
    tables/*.csv     table2, table4, table5, eq10, eq11, design_comparison, cost_of_feedback, ...
    errata.json      [{"where", "what", "printed", "derived", "consequence", "kind"}, ...]
    design.json      the automatic design (schema of ``actuator_control.design_json``)
"""

from __future__ import annotations

import argparse
import gc
import importlib.metadata
import os
import pathlib
import platform
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy
import threadpoolctl

from trilayer.generated import DERIVE_SOURCES_SHA256, SYMPY_VERSION
from trilayer.runtime.model import identification, params
from trilayer.runtime.model.params import Parameters
from trilayer.runtime import atomic, progress as _progress
from trilayer.runtime.cli import DEFAULT_REPORT_FOLDER
from trilayer.runtime.paper import errata
from trilayer.runtime.report import (buildable_sections, certified_sections, control_sections, distributed_sections,
                                     model_sections)
from trilayer.runtime.report.control_sections import ControlResults
from trilayer.runtime.report.html import Report

__all__ = ["main", "run", "build", "load_parameters", "ReproduceError", "DEFAULT_OUT",
           "QUICK_N_RANDOM", "FULL_N_RANDOM"]

#: Default output folder (relative to the working directory).
DEFAULT_OUT = DEFAULT_REPORT_FOLDER
#: Random interior members of the plant family in a full run (the issue asks for >= 500).
FULL_N_RANDOM = 500
#: A reduced sampling for development tools (``figures_timing``); ``reproduce`` itself always
#: verifies on the full sampling (its former ``--quick`` saved little once the run took seconds).
QUICK_N_RANDOM = 50

_PROG = "trilayer reproduce"


class ReproduceError(Exception):
    """A user error found before any heavy work (bad parameter file, unusable output folder)."""


# --------------------------------------------------------------------------------------------
# command line


def main(args: argparse.Namespace) -> int:
    """Handler of ``trilayer reproduce``: 0 on success, 2 on a user error, 1 if a stage fails.

    Every failure is one line on stderr: a user error (bad parameter file, unusable output
    folder) before any work, or the stage that failed and the likely cause; ``args.debug``
    re-raises instead, for the traceback.
    """
    tick = _Progress(_N_STAGES)
    try:
        # one BLAS thread by default: measured 55.9 against 63.3 CPU-s for the whole run with
        # OpenBLAS's 2 threads, with the same design.json up to one last-digit difference
        with threadpoolctl.threadpool_limits(getattr(args, "blas_threads", 1), user_api="blas"):
            run(args.out, params_file=args.params, progress=tick,
                notebooks=getattr(args, "notebooks", False), certify=getattr(args, "certify", False))
    except ReproduceError as error:
        print(f"{_PROG}: error: {_one_line(str(error))}", file=sys.stderr, flush=True)
        return 2
    except (ArithmeticError, ValueError, numpy.linalg.LinAlgError, RecursionError, MemoryError) as error:
        if getattr(args, "debug", False):
            raise
        print(f"{_PROG}: error: the stage '{tick.stage}' failed ({type(error).__name__}: "
              f"{_one_line(str(error))[:300]}); the parameters are probably outside the range in "
              "which that stage is well conditioned; rerun with --debug for the traceback",
              file=sys.stderr, flush=True)
        return 1
    return 0


def _short(stage: str) -> str:
    """A stage's name for heartbeat and timing lines: up to its first comma or parenthesis."""
    return stage.split(",")[0].split(" (")[0].split(";")[0][:60]


def _one_line(text: str) -> str:
    return " ".join(text.split())


def load_parameters(params_file: str | os.PathLike | None) -> Parameters:
    """The parameter set of a run: :func:`params.paper` or a validated TOML file.

    Raises
    ------
    ReproduceError
        If the file is missing, unreadable, malformed or has bad values (the message names the
        file and the problem).
    """
    if params_file is None:
        return params.paper()
    path = pathlib.Path(params_file)
    if not path.is_file():
        raise ReproduceError(f"{path}: parameter file not found" if not path.exists()
                             else f"{path}: is not a file")
    try:
        return params.load(path)
    except (ValueError, TypeError) as error:  # already "path: what is wrong"
        raise ReproduceError(str(error)) from None
    except OSError as error:
        raise ReproduceError(f"{path}: cannot read the parameter file: {error.strerror}") from None


def _check_out(out: str | os.PathLike) -> pathlib.Path:
    """Refuse, before any work, an output folder that cannot be written or is not trilayer's."""
    try:
        return atomic.check_folder_target(out)
    except atomic.TargetError as error:
        raise ReproduceError(f"--out {error}") from None


class _Progress:
    """One line per stage on stdout, flushed, with the time since the start; a heartbeat
    (:mod:`trilayer.runtime.progress`) every 5 s inside each stage; the CPU seconds of every
    finished stage in ``cpu`` (stage -> s) and at the start of the next line."""

    def __init__(self, n_stages: int, stream: Any = None) -> None:
        self.n, self.k, self.t0 = n_stages, 0, time.perf_counter()
        self.stream = sys.stdout if stream is None else stream
        self.stage = "reading the parameters"
        self.cpu: dict[str, float] = {}
        self._cpu0 = time.process_time()
        self._beat: _progress.Heartbeat | None = None

    def __call__(self, stage: str) -> None:
        done = self.finish()
        # the earlier stages' results live to the end of the run: move them out of the cyclic
        # garbage collector's generations (CPython's gc.freeze) so that its full collections
        # inside this stage do not scan them again (about 7 % of the figure rendering);
        # thawed at the end of run()
        gc.freeze()
        self.k += 1
        self.stage = stage
        print(f"{_PROG}: [{self.k}/{self.n}] {stage} (t = {self.elapsed():.1f} s{done})",
              file=self.stream, flush=True)
        self._beat = _progress.Heartbeat(_short(stage),
                                         out=lambda line: print(line, file=self.stream, flush=True))
        self._beat.start()

    def finish(self) -> str:
        """End the current stage: stop its heartbeat, record its CPU seconds; returns
        ``"; previous stage x.x CPU-s"`` (empty before the first stage)."""
        if self._beat is not None:
            self._beat.stop()
            self._beat = None
        now = time.process_time()
        cpu, self._cpu0 = now - self._cpu0, now
        if self.k == 0:
            return ""
        self.cpu[self.stage] = self.cpu.get(self.stage, 0.0) + cpu
        return f"; previous stage {cpu:.1f} CPU-s"

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0


def run(out: str | os.PathLike = DEFAULT_OUT, *, params_file: str | os.PathLike | None = None,
        progress: Callable[[str], None] | None = None, notebooks: bool = False,
        certify: bool = False) -> pathlib.Path:
    """Compute everything and write the report folder ``out`` (replaced only when complete).

    Parameters
    ----------
    out : str or os.PathLike
        output folder.
    params_file : str or os.PathLike, optional
        TOML parameter file; default the paper's parameters.
    progress : callable, optional
        called with one line per stage; default prints to stdout (with a heartbeat every 5 s
        and the CPU seconds of each stage).
    notebooks : bool
        also execute the notebooks and publish them as ``notebooks/*.html``, linked from the
        report (:mod:`trilayer.runtime.report.notebooks`; costs their own run time).
    certify : bool
        also certify the designs over the whole box (opt-in, see
        :mod:`trilayer.runtime.report.certified_sections`).

    Returns
    -------
    pathlib.Path
        the written folder.

    Raises
    ------
    ReproduceError
        For a bad parameter file or output folder, before any heavy work.
    """
    p = load_parameters(params_file)
    try:
        hardware = buildable_sections.load_hardware(params_file)
    except (ValueError, TypeError) as error:  # already "path: [hardware] what is wrong"
        raise ReproduceError(str(error)) from None
    path = _check_out(out)
    tick = _Progress(_N_STAGES) if progress is None else progress
    try:
        report = build(p, progress=tick, notebooks=notebooks, certify=certify, hardware=hardware,
                       params_source="the paper's Tables 1 and 3 (trilayer.runtime.model.params.paper)"
                       if params_file is None else f"the file {params_file}")
        tick(f"writing {path}")
        report.write(path)
    except atomic.TargetError as error:  # another run started writing there meanwhile
        raise ReproduceError(f"--out {error}") from None
    finally:
        if isinstance(tick, _Progress):
            tick.finish()  # stops the heartbeat, also when a stage fails
            gc.unfreeze()
    if isinstance(tick, _Progress):
        print(f"{_PROG}: wrote {path.resolve()} in {tick.elapsed():.1f} s, "
              f"{time.process_time():.1f} CPU-s in all (" + "; ".join(
                  f"{_short(stage)} {cpu:.1f}" for stage, cpu in tick.cpu.items())
              + ")", flush=True)
    return path


# --------------------------------------------------------------------------------------------
# the report


_N_STAGES = 9  # 3 control stages, the buildable design, Golubev + errata, model sections,
#                certified verification, distributed-parameter plant, writing


def build(p: Parameters, *, progress: Callable[[str], None] = print,
          params_source: str = "", notebooks: bool = False, certify: bool = False,
          hardware: tuple[Any, str] | None = None) -> Report:
    """All sections of the report, computed with ``p`` (nothing is written).

    Parameters
    ----------
    p : Parameters
    progress : callable
        called once per stage with a short description.
    params_source : str
        where ``p`` came from (stated in the report).
    notebooks : bool
        add the executed notebooks (see :func:`run`).
    certify : bool
        run the certified verification (opt-in).
    hardware : (Hardware, str), optional
        the hardware limits and their source
        (:func:`trilayer.runtime.report.buildable_sections.load_hardware`; default the defaults).

    Returns
    -------
    Report
    """
    t0 = time.perf_counter()
    control = _control_results(p, progress)
    progress("control: the buildable design under the hardware limits, the cost-of-feedback frontier")
    built = buildable_sections.compute(control, *(hardware or buildable_sections.load_hardware(None)))
    progress("admittance: Golubev interval model; the errata list, symbolic and numeric")
    golubev = identification.golubev(p)
    findings = errata.collect(p, golubev_result=golubev)
    report = Report("trilayer: the paper, reproduced")
    report.text("Modelling and robust control of a fast trilayer polypyrrole (PPy/PVDF/PPy) bending "
                "actuator, recomputed from its equations by the trilayer package. Every number and "
                "figure below is computed now; where the paper's printed value differs, the report "
                "says so and why (see Errata).")
    control_sections.summary(report, control, findings)
    buildable_sections.glance(report, control, built)
    progress("model: exact vs series, Table 2 and identification, Eq. (10), Eq. (11), FEM Tables 4 "
             "and 5, Figs. 4, 5, 9, 10, 12; rendering every figure")
    model_sections.admittance_section(report, p, golubev)
    model_sections.fem_section(report, p, golubev)
    control_sections.control_section(report, control)
    buildable_sections.section(report, control, built)
    # the stages other issues added, each with its own progress line (and so its own CPU seconds)
    progress("certified verification over the whole box" + ("" if certify else " (opt-in: --certify; not run)"))
    certified_sections.section(report, control, certify)  # also design.json's "certified" entry
    progress("distributed-parameter plant: exact beam vs FEM, its QFT design, large deflection")
    distributed_sections.section(report, p, control)  # design.json's "distributed" entry
    model_sections.errata_section(report, findings)
    if notebooks:
        _notebooks_section(report, control)
    _provenance_section(report, p, params_source, time.perf_counter() - t0, control.notes,
                        getattr(progress, "cpu", {}))
    return report


def _notebooks_section(report: Report, control: ControlResults) -> None:
    """Execute and publish the notebooks; ``qft_actuator`` reads this run's automatic design
    (``TRILAYER_DESIGN_JSON``) instead of designing it again."""
    import json
    import tempfile

    from trilayer.runtime.report import notebooks as nb

    design = control.designs["automatic"]

    old = os.environ.get("TRILAYER_DESIGN_JSON")
    with tempfile.TemporaryDirectory(prefix="trilayer-design-") as tmp:
        path = pathlib.Path(tmp) / "design.json"
        path.write_text(json.dumps({"controller": design.controller.zpk_dict(),
                                    "prefilter": design.prefilter.zpk_dict()}), encoding="utf-8")
        os.environ["TRILAYER_DESIGN_JSON"] = str(path)
        try:
            pages = nb.render(progress=lambda line: print(f"    {line}", flush=True))
        finally:
            if old is None:
                os.environ.pop("TRILAYER_DESIGN_JSON", None)
            else:
                os.environ["TRILAYER_DESIGN_JSON"] = old
    nb.notebooks_section(report, pages)


def _control_results(p: Parameters, progress: Callable[[str], None]) -> ControlResults:
    """The control problem, both designs, their evaluations and figures (3 stages)."""
    from trilayer.runtime.paper import actuator_control as ac

    progress("control: plant family, dense sampling, the paper's Eq. (40)/(41) on it")
    prob = ac.problem(p, n_random=FULL_N_RANDOM)
    paper = ac.paper_design()
    evaluations = {"paper": ac.evaluate(prob, paper)}

    progress("control: automatic QFT design (bounds, loop shaping, prefilter)")
    automatic = ac.automatic_design(prob, progress=lambda line: print(f"    {line}", flush=True))
    designs = {"paper": paper, "automatic": automatic}

    progress("control: automatic design on the dense sampling, distributed-parameter check, figures")
    evaluations["automatic"] = ac.evaluate(prob, automatic)
    distributed = {name: ac.distributed_check(design, p) for name, design in designs.items()}
    notes, figures = [], None
    try:
        from trilayer.runtime.report import figures_control
    except ModuleNotFoundError as error:
        notes.append(f"the control figures (trilayer.runtime.report.figures_control is not available: {error})")
    else:
        figures = figures_control.figures(prob, designs, evaluations)
    return ControlResults(prob, designs, evaluations, distributed, figures, tuple(notes))


def _version() -> str:
    try:
        return importlib.metadata.version("trilayer")
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"


def _provenance_section(report: Report, p: Parameters, params_source: str,
                        seconds: float, notes: Sequence[str], cpu: dict[str, float]) -> None:
    import control
    import scipy

    report.heading("How this was computed")
    report.text(
        f"trilayer {_version()} (Python {platform.python_version()}, numpy {numpy.__version__}, "
        f"scipy {scipy.__version__}, python-control {control.__version__}; BLAS: "
        + ", ".join(f"{pool.get('internal_api')} {pool.get('version')} with {pool.get('num_threads')} "
                    f"thread(s)" for pool in threadpoolctl.threadpool_info()
                    if pool.get("user_api") == "blas") + "). The closed forms in "
        f"trilayer.generated were emitted by sympy {SYMPY_VERSION} from the derive/ "
        f"sources with SHA-256 {DERIVE_SOURCES_SHA256}; the runtime never imports sympy. "
        f"Parameters: {params_source or 'given by the caller'}; "
        f"sampling: {FULL_N_RANDOM} random family members and the vertices. Computed in "
        f"{seconds:.1f} s" + ("" if not cpu else " (CPU seconds per stage: " + "; ".join(
            f"{_short(stage)} {t:.1f}" for stage, t in cpu.items()) + ")")
        + "; rerun with: trilayer reproduce [--out DIR] [--params FILE].")
    report.table("parameters", "Parameter set of this run (SI units)", ["name", "value", "unit",
                                                                         "meaning"],
                 [[name, getattr(p, name), info["unit"], info["doc"]]
                  for name, info in params.FIELD_INFO.items()])
    for note in notes:
        report.text(f"Not included: {note}.")
