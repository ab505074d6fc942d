"""The command line: answers at once, one line per error, clean ends on interrupts."""

from __future__ import annotations

import pathlib
import signal
import subprocess
import sys
import time

import numpy
import pytest

from trilayer.runtime import atomic

from _fs import fill, run_cli, snapshot
from trilayer.runtime.report import reproduce

ROOT = pathlib.Path(__file__).resolve().parent.parent











def test_a_failing_stage_is_one_line_naming_the_stage(tmp_path, monkeypatch):
    def failing_build(p, *, progress=print, params_source="", **options):
        progress("model: FEM Tables 4 and 5")
        raise numpy.linalg.LinAlgError("Eigenvalues did not converge")

    monkeypatch.setattr(reproduce, "build", failing_build)
    out = tmp_path / "report"
    code, stdout, stderr = run_cli(["reproduce", "--out", str(out)])
    assert code == 1 and len(stderr.strip().splitlines()) == 1
    assert "'model: FEM Tables 4 and 5' failed" in stderr and "LinAlgError" in stderr and "--debug" in stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []
    with pytest.raises(numpy.linalg.LinAlgError):
        run_cli(["reproduce", "--out", str(out), "--debug"])


def test_bench_json_into_a_missing_folder_fails_before_the_benchmark(tmp_path):
    start = time.process_time()
    code, out, err = run_cli(["bench", "--json", str(tmp_path / "missing" / "b.json")])
    assert code == 2 and "does not exist" in err and time.process_time() - start < 2


def test_bench_unknown_case_is_one_line(tmp_path):
    code, out, err = run_cli(["bench", "--case", "nope"])
    assert code == 2 and "unknown case" in err and len(err.strip().splitlines()) == 1


def test_version_and_help_answer_without_heavy_imports():
    probe = ("import sys, types; m = types.ModuleType('trilayer'); m.__path__ = [%r]; "
             "sys.modules['trilayer'] = m; from trilayer.runtime import cli\n"
             "try:\n    cli.main(sys.argv[1:])\nexcept SystemExit: pass\n"
             "heavy = sorted(n for n in ('sympy', 'scipy', 'control', 'matplotlib', 'numpy') if n in sys.modules)\n"
             "print('HEAVY', heavy)") % str(ROOT)
    for argv in (["--version"], ["--help"], ["reproduce", "--bogus"], ["bench", "--repeats", "0"]):
        proc = subprocess.run([sys.executable, "-c", probe, *argv], capture_output=True, text=True,
                              timeout=60)
        assert "HEAVY []" in proc.stdout, (argv, proc.stdout, proc.stderr)
    proc = subprocess.run([sys.executable, "-c", probe, "--version"], capture_output=True, text=True)
    from trilayer.runtime import __version__
    assert f"trilayer {__version__}" in proc.stdout


def _spawn_reproduce(out: pathlib.Path) -> subprocess.Popen:
    code = ("import sys, types; m = types.ModuleType('trilayer'); m.__path__ = [%r]; "
            "sys.modules['trilayer'] = m; from trilayer.runtime import cli; "
            "sys.exit(cli.main(sys.argv[1:]))") % str(ROOT)
    return subprocess.Popen([sys.executable, "-c", code, "reproduce", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupt_ends_with_one_line_and_leaves_nothing(tmp_path, signum, status):
    out = tmp_path / "report"
    atomic.write_folder(out, fill({"report.html": "earlier"}))
    before = snapshot(out)
    proc = _spawn_reproduce(out)
    # wait until the computation has started (its first progress line), then interrupt
    line = proc.stdout.readline()
    assert "trilayer reproduce" in line, (line, proc.stderr.read() if proc.poll() is not None else "")
    time.sleep(1.0)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    assert len(err.strip().splitlines()) == 1 and ("interrupted" in err or "terminated" in err), err
    assert snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]
