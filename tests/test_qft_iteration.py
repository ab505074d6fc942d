"""iterate_loop_shaping's restarts near the seed (qft.iteration), and restart_near itself."""

import control
import numpy as np
import pytest

from trilayer.runtime import qft
from trilayer.runtime.qft import iteration

PLANTS = [control.tf([k], [1.0, a]) for k in (1.0, 3.0) for a in (1.0, 2.0)]
OMEGA = np.array([0.3, 1.0, 3.0])
SPECS = [qft.robust_stability(1.3), qft.output_disturbance(0.5, (0.0, 1.0))]


def _bounds_at(w):
    points = np.array([[complex(np.squeeze(p(1j * x))) for x in w] for p in PLANTS])
    return qft.bounds(points, PLANTS[0], SPECS, w, np.arange(-360.0, 0.1, 5.0))


def _shape(monkeypatch, **kw):
    """iterate_loop_shaping on a first-order family, recording every shape_loop call's start."""
    starts = []
    real = iteration.shape_loop

    def recording(bounds, nominal, structure=None, **options):
        starts.append((structure, options["seed"]))
        return real(bounds, nominal, structure, **options)

    monkeypatch.setattr(iteration, "shape_loop", recording)
    lines = []
    out = qft.iterate_loop_shaping(_bounds_at, PLANTS[0], PLANTS, SPECS, OMEGA, n_starts=1, maxiter=300,
                                   max_rounds=1, progress=lines.append, **kw)
    return out, starts, lines


def test_a_refused_loop_is_shaped_again_from_a_restart_near_the_seed(monkeypatch):
    seen = []

    def accept(G):
        seen.append(G)
        return len(seen) > 1

    out, starts, lines = _shape(monkeypatch, restarts=3, accept=accept, seed=5)
    # (max_rounds=1: one shape_loop call per attempt) on this machine the first restart is
    # accepted; on any path, every attempt after the first is a restart
    assert out.loop.feasible and out.passed and 1 <= out.restarts == len(starts) - 1
    assert out.loop.controller == seen[-1] and len(seen) >= 2
    # the first attempt from shape_loop's default structure, the restart next to it
    default = qft.default_structure(OMEGA.min(), max(OMEGA.max(), 10 * OMEGA.min()), plant=PLANTS[0])
    assert starts[:2] == [(None, 5), (qft.restart_near(default, 6), 6)]
    assert any("restart 1 of 3, near the seed (perturbation seed 6)" in line for line in lines), lines


def test_no_restart_unless_asked(monkeypatch):
    out, starts, _ = _shape(monkeypatch, accept=lambda G: False)
    assert out.restarts == 0 and len(starts) == 1


def test_restarts_end_after_the_last_one(monkeypatch):
    out, starts, lines = _shape(monkeypatch, restarts=2, accept=lambda G: False)
    assert out.restarts == 2 and [s for _, s in starts] == [0, 1, 2]
    assert sum("not accepted" in line for line in lines) == 2


def test_restart_arguments_are_checked():
    with pytest.raises(ValueError, match="restarts"):
        qft.iterate_loop_shaping(_bounds_at, PLANTS[0], PLANTS, SPECS, OMEGA, restarts=-1)
    with pytest.raises(TypeError, match="accept"):
        qft.iterate_loop_shaping(_bounds_at, PLANTS[0], PLANTS, SPECS, OMEGA, accept=3)
    with pytest.raises(TypeError, match="Controller"):
        qft.restart_near("G", 1)


def test_restart_near_moves_every_free_parameter_a_little_and_is_deterministic():
    """A restart keeps the structure and moves each free parameter by about RESTART_SCALE in the
    refinement's log coordinates; the same seed gives the same start, another seed another."""
    G = qft.Controller((qft.Gain(3.0), qft.Integrator(1), qft.RealZero(2.0), qft.ComplexZero(20.0, 0.1),
                        qft.RealPole(300.0)))
    a, b, c = qft.restart_near(G, 1), qft.restart_near(G, 1), qft.restart_near(G, 2)
    assert a == b and a != c
    assert [type(e) for e in a.elements] == [type(e) for e in G.elements]
    moved = np.concatenate([ea.to_params() - e.to_params() for ea, e in zip(a.elements, G.elements)])
    assert moved.size == 5 and np.all(moved != 0)
    assert np.all(np.abs(moved) < 6 * qft.RESTART_SCALE)
    # fixed elements (shape_loop's ``fixed``, negative indices too) stay as they are
    kept = qft.restart_near(G, 1, fixed=(2, -1))
    assert kept.elements[2] == G.elements[2] and kept.elements[4] == G.elements[4]
    assert kept.elements[3] != G.elements[3] and kept.elements[0] != G.elements[0]
