"""Session-wide fixtures: the paper's control problem and its automatic design, computed once
per test run and shared by every test module that needs them (the notebooks included: the
design is saved to a JSON file whose path ``saved_design`` puts into ``TRILAYER_DESIGN_JSON``,
which the ``qft_actuator`` notebook reads instead of designing again)."""

import json

import pytest


@pytest.fixture(scope="session")
def actuator_problem():
    """The paper's control problem with the full dense check (128 vertices + 500 random)."""
    from trilayer.runtime.paper import actuator_control as ac

    return ac.problem()


@pytest.fixture(scope="session")
def actuator_design(actuator_problem):
    """``automatic_design(actuator_problem)``, designed once per session."""
    from trilayer.runtime.paper import actuator_control as ac

    return ac.automatic_design(actuator_problem)


@pytest.fixture(scope="session")
def saved_design(actuator_design, tmp_path_factory):
    """Path of a JSON file with the session's automatic design (``actuator_control.load_design``
    reads it back)."""

    def zpk(c):
        return {"zeros": [[float(z.real), float(z.imag)] for z in c.zeros],
                "poles": [[float(p.real), float(p.imag)] for p in c.poles], "gain": float(c.gain)}

    path = tmp_path_factory.mktemp("design") / "design.json"
    path.write_text(json.dumps({"controller": zpk(actuator_design.controller),
                                "prefilter": zpk(actuator_design.prefilter)}), encoding="utf-8")
    return path
