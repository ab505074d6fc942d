"""The shape of the QFT room: one namespace, no private imports, python-control citizenship."""

from __future__ import annotations

import ast
import pathlib
import types

import control
import numpy as np
import pytest

from trilayer.runtime import qft

ROOT = pathlib.Path(__file__).resolve().parent.parent
QFT = ROOT / "runtime" / "qft"


def _imports(path: pathlib.Path) -> list[tuple[int, int, str, tuple[str, ...]]]:
    """(line, level, module, names) of every import statement of a file."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            out.append((node.lineno, node.level, node.module or "", tuple(a.name for a in node.names)))
        elif isinstance(node, ast.Import):
            out += [(node.lineno, 0, a.name, ()) for a in node.names]
    return out


def _package_dir(module: str, level: int, path: pathlib.Path) -> pathlib.Path | None:
    """Folder of the trilayer package an import refers to (None outside trilayer)."""
    if level:
        base = path.parent
        for _ in range(level - 1):
            base = base.parent
        return base.joinpath(*module.split(".")) if module else base
    if module == "trilayer" or module.startswith("trilayer."):
        parts = module.split(".")[1:]
        mapping = {"runtime": "runtime", "derive": "derive", "generated": "generated"}
        if not parts:
            return ROOT
        return ROOT.joinpath(mapping.get(parts[0], parts[0]), *parts[1:])
    return None


@pytest.mark.parametrize("folder", ["runtime", "derive"])
def test_no_module_imports_an_underscore_name_from_another_trilayer_module(folder):
    bad = []
    for path in sorted((ROOT / folder).rglob("*.py")):
        for line, level, module, names in _imports(path):
            target = _package_dir(module, level, path)
            if target is None:
                continue
            for name in names:
                # dunders (__version__) are public; an underscore module is private too
                # (generated/ re-exports its manifest's public names)
                private = name.startswith("_") and not (name.startswith("__") and name.endswith("__"))
                if private:
                    bad.append(f"{path.relative_to(ROOT)}:{line}: from {'.' * level}{module} import {name}")
    assert not bad, "private names imported across modules:\n" + "\n".join(bad)


def test_qft_imports_nothing_outside_qft():
    bad = []
    for path in sorted(QFT.glob("*.py")):
        for line, level, module, _ in _imports(path):
            if level > 1 or (level == 0 and (module == "trilayer" or module.startswith("trilayer."))
                             and not module.startswith("trilayer.runtime.qft")):
                bad.append(f"{path.name}:{line}: {'.' * level}{module}")
    assert not bad, "qft must import only qft (and third-party packages):\n" + "\n".join(bad)


def test_every_exported_name_exists_and_none_is_a_submodule_name():
    assert len(qft.__all__) == len(set(qft.__all__)), "duplicate names in qft.__all__"
    missing = [name for name in qft.__all__ if not hasattr(qft, name)]
    assert not missing
    submodules = {p.stem for p in QFT.glob("*.py") if p.stem != "__init__"}
    assert {m.__name__.rsplit(".", 1)[1] for m in qft.MODULES} == submodules, "a module is missing from MODULES"
    assert not submodules & set(qft.__all__)
    for module in qft.MODULES:
        assert isinstance(module, types.ModuleType)
        assert set(module.__all__) <= set(qft.__all__)
        for name in module.__all__:
            assert getattr(qft, name) is getattr(module, name), name
    # no function shadows its module: the module stays importable by its dotted name
    import trilayer.runtime.qft.horowitz as horowitz

    assert isinstance(horowitz, types.ModuleType) and callable(horowitz.bounds)


def test_workflow_names_are_in_the_namespace():
    for name in ("grid_template", "robust_stability", "StepSpec", "bounds", "shape_loop", "Controller", "Gain",
                 "design_prefilter", "check_design", "simulate_family", "closed_loop_family",
                 "closed_loop_response", "closed_loop_stability", "iterate_loop_shaping", "plot_bounds"):
        assert name in qft.__all__, name


@pytest.fixture(scope="module")
def designed():
    """A controller designed by shape_loop for a first-order family (fast)."""
    plants = [control.tf([k], [1.0, a]) for k in (1.0, 3.0) for a in (1.0, 2.0)]
    omega = np.array([0.3, 1.0, 3.0])
    points = np.array([[complex(np.squeeze(p(1j * w))) for w in omega] for p in plants])
    specs = [qft.robust_stability(1.3), qft.output_disturbance(0.5, (0.0, 1.0))]
    bset = qft.bounds(points, plants[0], specs, omega, np.arange(-360.0, 0.1, 5.0))
    res = qft.shape_loop(bset.combined, plants[0], n_starts=1, maxiter=300)
    return res.controller, plants[0]


def test_control_feedback_of_a_designed_controller(designed):
    G, P0 = designed
    T = control.feedback(G * P0, 1)
    assert isinstance(T, control.TransferFunction)
    w = np.logspace(-2, 2, 50)
    L = G.at_omega(w) * np.squeeze(P0(1j * w))
    np.testing.assert_allclose(np.squeeze(T(1j * w)), L / (1 + L), rtol=1e-9)
    ss = control.feedback(G * control.ss(P0), 1)
    assert isinstance(ss, control.StateSpace)
    np.testing.assert_allclose(np.squeeze(ss(1j * w)), L / (1 + L), rtol=1e-8)
    np.testing.assert_allclose(np.squeeze((P0 * G)(1j * w)), L, rtol=1e-9)
    np.testing.assert_allclose(np.squeeze((G + P0)(1j * w)), G.at_omega(w) + np.squeeze(P0(1j * w)), rtol=1e-9)
    np.testing.assert_allclose(np.squeeze(control.feedback(G, P0)(1j * w)), G.at_omega(w) / (1 + L), rtol=1e-9)


def test_controller_evaluates_at_complex_s_like_python_control(designed):
    G, _ = designed
    s = np.array([0.5 + 2.0j, -3.0 + 1.0j, 10j])
    np.testing.assert_allclose(G(s), np.squeeze(G.to_tf()(s)), rtol=1e-10)
    np.testing.assert_allclose(G(s), np.squeeze(G.to_ss()(s)), rtol=1e-8)
    assert isinstance(G(1.0 + 1.0j), complex)
    np.testing.assert_allclose(G.at_omega([2.0]), G(np.array([2j])))
    again = qft.Controller.from_tf(G.to_tf())
    np.testing.assert_allclose(again(s), G(s), rtol=1e-9)
    assert f"gain={G.gain:.6g}" in repr(G)


def test_nominal_plant_inputs(designed):
    _, P0 = designed
    omega = np.array([0.5, 2.0])
    points = np.array([[complex(np.squeeze(P0(1j * w))) for w in omega]])
    specs = [qft.robust_stability(1.3)]
    phases = np.arange(-360.0, 0.1, 10.0)
    a = qft.bounds(points, P0, specs, omega, phases)
    b = qft.bounds(points, points[0], specs, omega, phases)
    for x, y in zip(a.combined, b.combined):
        np.testing.assert_array_equal(x.intervals, y.intervals)
    with pytest.raises(TypeError, match="nominal"):
        qft.bounds(points, "P0", specs, omega, phases)
    with pytest.raises(TypeError, match="plant"):
        qft.shape_loop(a.combined, points[0])


def test_weights_may_be_improper_systems():
    # a disturbance weight with more zeros than poles (the textbook's W_d): evaluated from zpk
    w_d = control.tf(0.02 * np.array([1, 64, 748, 2400]), [1, 14.4, 169])
    omega = np.array([0.1, 1.0, 10.0])
    np.testing.assert_allclose(qft.output_disturbance(w_d).weight(omega), np.abs(np.squeeze(w_d(1j * omega))),
                               rtol=1e-12)
    with pytest.raises(ValueError, match="improper"):
        qft.lti_frequency_response(control.tf([1.0, 0.0], [1.0]), omega)  # systems stay proper
