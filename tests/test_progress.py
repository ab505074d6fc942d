"""trilayer.runtime.progress: heartbeat lines name the stage and its progress, and stop cleanly."""

import time

import pytest

from trilayer.runtime import progress


def test_heartbeat_lines_name_the_stage_its_progress_and_the_outer_stage():
    lines = []
    with progress.heartbeat("control", interval=0.02, out=lines.append):
        with progress.heartbeat("verification", interval=0.02, out=lines.append) as beat:
            progress.report(0.4, "step simulation")
            time.sleep(0.2)
            assert beat.fraction == 0.4 and beat.note == "step simulation"
    n = len(lines)
    assert any(line.strip().startswith("control / verification: 40 % (step simulation) [") for line in lines)
    assert any(line.strip().startswith("control: [") for line in lines)
    time.sleep(0.1)
    assert len(lines) == n  # nothing after the stages ended


def test_report_without_a_heartbeat_is_a_no_op():
    progress.report(0.5, "nothing listens")  # must not raise


def test_fraction_is_clipped_and_bad_arguments_are_named():
    beat = progress.Heartbeat("x", interval=1.0, out=lambda line: None)
    beat.update(3.0)
    assert beat.fraction == 1.0
    with pytest.raises(ValueError, match="interval"):
        progress.Heartbeat("x", interval=0)
    with pytest.raises(ValueError, match="stage"):
        progress.Heartbeat("")
