"""The ``trilayer`` command line: ``derive``, ``reproduce``, ``bench``, ``shape``, ``verify`` and ``frontier``.

Only this module is imported to parse the command line: every sub-command's module (sympy for
``derive``, the model and QFT for ``reproduce`` and ``bench``) is imported when that command runs,
so ``trilayer --help``, ``--version`` and argument errors answer at once. An interrupt (Ctrl-C,
SIGINT) or SIGTERM ends every command with one line and exit status 130 or 143; output folders
are then left as they were (see :mod:`trilayer.runtime.atomic`).
"""

from __future__ import annotations

import argparse
import pathlib
import signal
import sys
from collections.abc import Callable

from trilayer.runtime import __version__

__all__ = ["DEFAULT_REPORT_FOLDER", "Terminated", "build_parser", "main"]

#: Default output folder of ``trilayer reproduce`` (relative to the working directory).
DEFAULT_REPORT_FOLDER = "trilayer-report"


class Terminated(BaseException):
    """Raised in the main thread on SIGTERM, so that ``finally`` blocks clean up as on Ctrl-C."""


def _derive(args: argparse.Namespace) -> int:
    try:
        from trilayer.derive import emit
    except ModuleNotFoundError as error:  # sympy is the optional ``derive`` extra
        print(f"trilayer derive needs sympy ({error}); install it with: pip install 'trilayer[derive]'",
              file=sys.stderr)
        return 2
    return emit.run(args)


def _reproduce(args: argparse.Namespace) -> int:
    from trilayer.runtime.report import reproduce

    return reproduce.main(args)


def _bench(args: argparse.Namespace) -> int:
    from trilayer.runtime import bench

    return bench.main(args)


def _shape(args: argparse.Namespace) -> int:
    from trilayer.runtime.paper import shaping

    return shaping.main(args)


def _verify(args: argparse.Namespace) -> int:
    from trilayer.runtime import verify

    return verify.main(args)


def _add_verify(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser("verify", help="check a design.json on N members drawn from its uncertainty box",
                                 description="Sampled study: the design's closed-loop specs on N members of the "
                                             "Eq. (11) x tip-mass box (Sobol or random), in chunks, here or on Dask.")
    parser.add_argument("design", metavar="DESIGN.json", help="a design.json written by trilayer reproduce")
    parser.add_argument("-n", "--members", type=_positive_int, default=10**4, metavar="N",
                        help="members drawn from the box (default 10000)")
    parser.add_argument("--chunk", type=_positive_int, default=2000, metavar="C",
                        help="members per chunk: bounds the memory (default 2000)")
    parser.add_argument("--sampling", choices=("sobol", "random"), default="sobol",
                        help="scrambled Sobol points (default) or seeded pseudo-random points")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sampling (default 0)")
    parser.add_argument("--n-omega", type=_positive_int, default=400, metavar="K",
                        help="log-spaced frequencies over 1e-2..2e5 rad/s (default 400)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="run the chunks on this Dask scheduler (tcp://...)")
    where.add_argument("--workers", type=_positive_int, metavar="N",
                       help="run the chunks on a local Dask cluster of N worker processes")
    parser.add_argument("--json", type=pathlib.Path, default=None, metavar="FILE",
                        help="also write the worst cases as JSON to FILE")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.set_defaults(handler=_verify)


def _frontier(args: argparse.Namespace) -> int:
    from trilayer.runtime.report import buildable_sections

    return buildable_sections.frontier_main(args)


def _add_frontier(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser("frontier", help="the cost-of-feedback frontier under the hardware limits",
                                 description="Least noise amplification of a stable controller meeting "
                                             "the disturbance band at each demand, for the plant and the "
                                             "[hardware] table of --params (about 15 CPU-s).")
    parser.add_argument("--params", default=None, metavar="FILE",
                        help="TOML parameter file with an optional [hardware] table (see "
                             "trilayer.runtime.model.hardware); default: the paper and the documented defaults")
    parser.add_argument("--json", type=pathlib.Path, default=None, metavar="FILE",
                        help="also write the frontier as JSON to FILE (checked before the run)")
    parser.set_defaults(handler=_frontier)


def _add_derive(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser("derive", help="regenerate (or --check) the emitted code in generated/",
                                 description="Derive every closed form with sympy and emit generated/.")
    parser.add_argument("--check", action="store_true",
                        help="verify that generated/ is current instead of writing it; exit 1 if not")
    parser.add_argument("--out", type=pathlib.Path, default=None, metavar="DIR",
                        help="folder to write or check (default: the package's generated/); an "
                             "existing folder must be empty or one that trilayer derive wrote")
    parser.set_defaults(handler=_derive)


def _add_reproduce(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser("reproduce", help="recompute the paper and write a self-contained report",
                                 description="Recompute the paper's model, tables, figures, errata and "
                                             "robust control design; write report.html, figures/, "
                                             "tables/, errata.json and design.json into --out.")
    parser.add_argument("--out", default=DEFAULT_REPORT_FOLDER, metavar="DIR",
                        help=f"output folder, replaced only when complete (default "
                             f"./{DEFAULT_REPORT_FOLDER}); an existing folder must be empty or an "
                             "earlier report with nothing added or changed: anything else is "
                             "refused, never deleted")
    parser.add_argument("--params", default=None, metavar="FILE",
                        help="TOML parameter file (see trilayer.runtime.model.params.load); default: "
                             "the paper's Tables 1 and 3")
    parser.add_argument("--notebooks", action="store_true",
                        help="also execute the notebooks (source checkout) and publish them as "
                             "notebooks/*.html linked from the report (opt-in: costs their run time; "
                             "needs the notebooks extra)")
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback when a stage fails (default: one line)")
    parser.add_argument("--certify", action="store_true",
                        help="also certify both designs over the whole uncertainty box and every frequency "
                             "(about 140 CPU-s for both designs; design.json gains the certified verdicts)")
    parser.add_argument("--blas-threads", type=_positive_int, default=1, metavar="N",
                        help="BLAS threads (default 1: the job's matrices are small, so more threads "
                             "cost CPU time without saving wall time; the results do not depend on it)")
    parser.set_defaults(handler=_reproduce)


def _add_bench(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser("bench", help="benchmark the package against reference implementations",
                                 description="Time each case against a reference on the same work.")
    parser.add_argument("--json", metavar="FILE", type=pathlib.Path,
                        help="also write the results as JSON to FILE (checked before the run)")
    parser.add_argument("--quick", action="store_true",
                        help="small sizes (seconds, for tests), not for figures")
    parser.add_argument("--case", action="append", metavar="NAME",
                        help="run only this case (repeatable; unknown names are listed)")
    parser.add_argument("--repeats", type=_positive_int, default=None, metavar="K",
                        help="timed runs per path, median reported (default 5; 3 with --quick); a full run "
                             "times a fast case further, until each path has 0.5 CPU-s (up to 41 runs "
                             "and 15 CPU-s for the case)")
    parser.add_argument("--profile", action="store_true",
                        help="instead: profile one `trilayer reproduce` into a temporary folder "
                             "and print the top of cProfile, sorted by cumulative time")
    parser.set_defaults(handler=_bench)


def _add_shape(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser("shape", help="write the interactive QFT loop-shaping page (one HTML file)",
                                 description="Write one self-contained HTML page (no server, no network) "
                                             "to shape the controller in the browser: Nichols chart with "
                                             "the QFT bounds, draggable poles, zeros and gain, bound "
                                             "violations and closed-loop envelopes; export as JSON "
                                             "(Controller.from_json) or a python-control expression.")
    parser.add_argument("source", nargs="?", default="actuator", metavar="DESIGN.json|PROBLEM",
                        help="a design.json of trilayer reproduce, a controller JSON exported by the "
                             "page, or a problem name: actuator (alias paper; the paper's problem "
                             "from its Eq. (40)/(41) design; default) or a QFT gallery problem "
                             "(horowitz_sidi, toolbox_ex1, ...: see trilayer.runtime.qft.gallery)")
    parser.add_argument("--out", default="shaping.html", metavar="FILE",
                        help="HTML file to write, whole or not at all (default ./shaping.html)")
    parser.add_argument("--params", default=None, metavar="FILE",
                        help="TOML parameter file of the model (default: the paper's Tables 1 and 3)")
    parser.add_argument("--members", type=_positive_int, default=40, metavar="N",
                        help="random family members besides the box vertices in the closed-loop "
                             "envelopes (default 40)")
    parser.add_argument("--points", type=_positive_int, default=400, metavar="N",
                        help="log-spaced frequencies of the loop and envelopes, 1e-3..2e5 rad/s, "
                             "plus the design frequencies (default 400)")
    parser.set_defaults(handler=_shape)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text[:40]!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``trilayer`` with every sub-command (imports nothing heavy).

    Returns
    -------
    argparse.ArgumentParser
        parsed arguments carry ``handler``, the function that runs the chosen command.
    """
    parser = argparse.ArgumentParser(
        prog="trilayer",
        description="Models and robust QFT control of fast trilayer polypyrrole bending actuators.")
    parser.add_argument("--version", action="version", version=f"trilayer {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_derive(commands)
    _add_reproduce(commands)
    _add_bench(commands)
    _add_shape(commands)
    _add_verify(commands)
    _add_frontier(commands)
    return parser


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated(signum)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``trilayer`` console script.

    Parameters
    ----------
    argv : list of str, optional
        the arguments after ``trilayer``; default ``sys.argv[1:]``.

    Returns
    -------
    int
        exit status: 0 success, 1 a failed check, 2 a usage or input error, 130 interrupted,
        143 terminated.
    """
    args = build_parser().parse_args(argv)
    handler: Callable[[argparse.Namespace], int] = args.handler
    previous = signal.getsignal(signal.SIGTERM)
    try:
        signal.signal(signal.SIGTERM, _raise_terminated)
    except ValueError:  # not the main thread (e.g. called from a worker): keep the default
        previous = None
    try:
        return handler(args)
    except KeyboardInterrupt:
        print(f"trilayer {args.command}: interrupted; nothing half-written was left behind",
              file=sys.stderr, flush=True)
        return 130
    except Terminated:
        print(f"trilayer {args.command}: terminated; nothing half-written was left behind",
              file=sys.stderr, flush=True)
        return 143
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
