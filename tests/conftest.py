"""Session-wide fixtures: the paper's control problem and its automatic design, and the QFT
gallery's designs, computed once per test run and shared by every test module that needs them
(the notebooks included: the actuator design is saved to a JSON file whose path ``saved_design``
puts into ``TRILAYER_DESIGN_JSON``, which the ``qft_actuator`` notebook reads instead of designing
again; the gallery designs likewise through ``saved_gallery`` and ``TRILAYER_GALLERY_JSON``).

The suite runs on two pytest-xdist workers (``addopts`` in pyproject.toml): "once per run" then
means once for both workers (:func:`once_per_run`: the first worker to ask computes the value
under a file lock in the run's shared temporary folder and pickles it, the other reads it), and
the test files that cost the most CPU are scheduled first (:data:`HEAVY_FIRST`), so that the two
workers finish together.
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
from collections.abc import Callable
from typing import Any

import pytest

#: Test files (or single tests, as node ids below tests/) in decreasing order of their CPU
#: seconds in a serial run of the suite (quiet machine, ``--durations``); they are handed to the
#: xdist workers first (longest processing time first), everything else after them in collection
#: order. An entry missing here only costs balance, never correctness.
HEAVY_FIRST = ("test_reproduce.py", "test_qft_gallery.py", "test_bench.py", "test_generated.py",
               "test_actuator_control.py", "test_qft_loopshape.py", "test_certify.py",
               "test_shaping_page.py", "test_notebooks.py::test_notebook_executes[closed_forms.ipynb]",
               "test_buildable.py", "test_report_browser.py", "test_robustness_api.py",
               "test_notebooks.py::test_notebook_executes")

#: Tests that are independent of each other and of any module-scoped fixture, each long enough to
#: be scheduled on its own (a notebook run in a fresh kernel), rather than with its whole file.
ON_THEIR_OWN = ("test_notebooks.py::test_notebook_executes",)

#: Tests scheduled with another file (same worker, after that file's tests): the notebooks that
#: read a design which those tests compute, so that no worker waits on the other's file lock.
GROUP_WITH = {"test_notebooks.py::test_notebook_executes[qft_gallery.ipynb]": "test_qft_gallery.py",
              "test_notebooks.py::test_notebook_executes[qft_actuator.ipynb]": "test_actuator_control.py"}


def _under_tests(item: pytest.Item) -> str:
    return item.nodeid.split("tests/", 1)[-1]


def _rank(item: pytest.Item) -> int:
    node = _under_tests(item)
    return next((i for i, prefix in enumerate(HEAVY_FIRST) if node.startswith(prefix)), len(HEAVY_FIRST))


def _group(item: pytest.Item) -> str:
    node = _under_tests(item)
    if node in GROUP_WITH:
        return GROUP_WITH[node]
    return node if any(node.startswith(prefix) for prefix in ON_THEIR_OWN) else item.path.name


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Order the heavy tests first and group the tests for ``--dist loadgroup``: one group per
    file (a module-scoped fixture is then computed by one worker only), except :data:`ON_THEIR_OWN`
    and :data:`GROUP_WITH`. The order inside a file is kept (the sort is stable); a group's tests
    run in this order."""
    items.sort(key=_rank)
    for item in items:
        item.add_marker(pytest.mark.xdist_group(_group(item)))


#: The BLAS thread settings this process started with (``threadpool_info()``), which ``trilayer
#: reproduce`` uses; None outside an xdist worker, where nothing is changed.
_DEFAULT_THREADS: list[dict[str, Any]] | None = None
_ONE_THREAD: Any = None


def pytest_configure(config: pytest.Config) -> None:
    """On an xdist worker: one BLAS thread, here and in every child process (notebook kernels,
    the CLI and bench subprocesses). Two workers fill the two cores; a second BLAS thread per
    worker only competes with the other worker (OpenBLAS threads spin while they wait: up to 2x
    the CPU seconds of a test measured under load). The results do not depend on it (the loop
    shaper runs on one thread anyway; test_actuator_control checks the actuator's design with one
    thread against the session's). The defaults stay recorded for :func:`reproduce_threads`."""
    global _DEFAULT_THREADS, _ONE_THREAD
    if os.environ.get("PYTEST_XDIST_WORKER") is None:
        return
    import numpy  # noqa: F401  (load both BLAS libraries, numpy's and scipy's, before limiting)
    import scipy.linalg  # noqa: F401
    import threadpoolctl

    _DEFAULT_THREADS = threadpoolctl.threadpool_info()
    _ONE_THREAD = threadpoolctl.threadpool_limits(limits=1, user_api="blas")
    os.environ["OPENBLAS_NUM_THREADS"] = "1"


@contextlib.contextmanager
def reproduce_threads():
    """The BLAS threads a plain ``trilayer reproduce`` runs with (the library defaults) for the
    ``with`` block; a no-op outside an xdist worker."""
    if _DEFAULT_THREADS is None:
        yield
        return
    import threadpoolctl

    saved = os.environ.pop("OPENBLAS_NUM_THREADS", None)
    try:
        with threadpoolctl.threadpool_limits(limits=_DEFAULT_THREADS):
            yield
    finally:
        if saved is not None:
            os.environ["OPENBLAS_NUM_THREADS"] = saved


#: Workers for a run of the suite (the development machine and CI have two cores).
WORKERS = 2


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """``-n auto`` (pyproject.toml): :data:`WORKERS` workers, or none (this process) when the run
    names a single test file or tests of one file; ``PYTEST_XDIST_AUTO_NUM_WORKERS`` overrides."""
    if os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS"):
        return int(os.environ["PYTEST_XDIST_AUTO_NUM_WORKERS"])
    files = {str(arg).split("::")[0] for arg in config.args}
    return 0 if len(files) == 1 and next(iter(files)).endswith(".py") else WORKERS


def once_per_run(tmp_path_factory: pytest.TempPathFactory, name: str, compute: Callable[[], Any]) -> Any:
    """``compute()``, evaluated once per test run even with several xdist workers.

    Without xdist this is ``compute()``. Under xdist the workers share the parent of their base
    temporary folders: the first worker to ask holds a file lock there while it computes and
    writes the pickled value (cloudpickle: problems and results hold lambdas); a worker that asks
    later (or waits on the lock) reads the pickle. The pickle lives in this run's temporary
    folder only, so nothing is reused across runs.
    """
    if os.environ.get("PYTEST_XDIST_WORKER") is None:
        return compute()
    import pickle

    import cloudpickle
    from filelock import FileLock

    path = pathlib.Path(tmp_path_factory.getbasetemp().parent) / f"{name}.pickle"
    with FileLock(f"{path}.lock"):
        if path.is_file():
            return pickle.loads(path.read_bytes())
        value = compute()
        staging = path.with_suffix(".partial")
        staging.write_bytes(cloudpickle.dumps(value))
        staging.replace(path)
        return value


def _zpk(c: Any) -> dict[str, Any]:
    return {"zeros": [[float(z.real), float(z.imag)] for z in c.zeros],
            "poles": [[float(p.real), float(p.imag)] for p in c.poles], "gain": float(c.gain)}


@pytest.fixture(scope="session")
def actuator_problem():
    """The paper's control problem with the full dense check (128 vertices + 500 random)."""
    from trilayer.runtime.paper import actuator_control as ac

    return ac.problem()


@pytest.fixture(scope="session")
def actuator_design(actuator_problem, tmp_path_factory):
    """``automatic_design(actuator_problem)``, designed once per test run, with the BLAS threads
    of a plain ``trilayer reproduce`` (the library defaults, also on an xdist worker): the test
    that designs with one thread compares its design with this one."""
    from trilayer.runtime.paper import actuator_control as ac

    def design():
        with reproduce_threads():
            return ac.automatic_design(actuator_problem)

    return once_per_run(tmp_path_factory, "actuator_design", design)


@pytest.fixture(scope="session")
def saved_design(actuator_design, tmp_path_factory):
    """Path of a JSON file with the session's automatic design (``actuator_control.load_design``
    reads it back)."""
    path = tmp_path_factory.mktemp("design") / "design.json"
    path.write_text(json.dumps({"controller": _zpk(actuator_design.controller),
                                "prefilter": _zpk(actuator_design.prefilter)}), encoding="utf-8")
    return path


def _gallery_designs() -> dict[str, Any]:
    from trilayer.runtime.qft import gallery

    return {name: gallery.gallery_design(gallery.gallery_problem(name)) for name in gallery.GALLERY}


@pytest.fixture(scope="session")
def gallery_designs(tmp_path_factory):
    """``{name: gallery_design(gallery_problem(name))}`` for every gallery problem, designed once
    per test run."""
    return once_per_run(tmp_path_factory, "gallery_designs", _gallery_designs)


@pytest.fixture(scope="session")
def saved_gallery(gallery_designs, tmp_path_factory):
    """Path of a JSON file ``{name: {"controller": zpk, "feasible": bool, "cpu_s": float}}`` of the
    session's gallery designs (the ``qft_gallery`` notebook reads it from
    ``TRILAYER_GALLERY_JSON``)."""
    path = tmp_path_factory.mktemp("gallery") / "gallery.json"
    path.write_text(json.dumps({name: {"controller": _zpk(d.result.controller), "feasible": bool(d.result.feasible and d.family_passed),
                                       "cpu_s": float(d.cpu_s)} for name, d in gallery_designs.items()}),
                    encoding="utf-8")
    return path
