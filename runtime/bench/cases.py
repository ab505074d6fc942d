"""The benchmark cases: each times the package, the best plain code and the naive peer on one work.

The model cases are here, the QFT cases in :mod:`.cases_qft`; :data:`CASES` registers both.

See :mod:`trilayer.runtime.bench.core` for what is measured and how; the best plain code is in
:mod:`trilayer.runtime.bench.plain`. Sizes in the summaries are the full run's; ``--quick``
shrinks them for the tests.
"""

from __future__ import annotations

import pathlib
import subprocess
import sys
import tempfile
import time

import numpy

from trilayer.runtime.bench import plain
from trilayer.runtime.bench.cases_qft import QFT_CASES
from trilayer.runtime.bench.members import family_gain, paper_family, python_control_member
from trilayer.runtime.bench.core import (Case, CaseResult, Timing, max_rel, measure,
                                         measure_side_by_side, peak_memory)

__all__ = ["CASES", "IN_FRESH_INTERPRETER"]


# --------------------------------------------------------------------------------------------
# case: plant-family frequency response
# --------------------------------------------------------------------------------------------


def _case_family_response(quick: bool, repeats: int) -> CaseResult:
    import control

    n_members, n_omega, n_ref = (500, 100, 20) if quick else (10**4, 500, 200)
    family = paper_family(n_members)
    omega = numpy.logspace(-2, 4, n_omega)
    sample = numpy.linspace(0, n_members - 1, n_ref).round().astype(int)
    beam, gain = family.beam, family_gain(family)

    def package() -> numpy.ndarray:
        return family.response(omega)

    def best() -> numpy.ndarray:
        return plain.family_response(family.num, family.den, gain, beam.omega.T,
                                     beam.damping_ratio.T, beam.residues.T, omega)

    def naive() -> numpy.ndarray:
        out = numpy.empty((sample.size, omega.size), complex)
        for row, i in enumerate(sample):
            response = control.frequency_response(python_control_member(family, int(i)), omega)
            out[row] = response.complex.reshape(-1)
        return out

    side = measure_side_by_side({"package": package, "best": best, "floor": lambda: plain.modal_arithmetic_floor(
        n_members, beam.omega.shape[0], omega)}, repeats, extend=not quick)
    (package_t, P), (best_t, P_best), (floor_t, _) = side["package"], side["best"], side["floor"]
    naive_t, P_ref = measure(naive, max(1, repeats // 2))
    scaling = []
    for n in ((1000, 10**4) if not quick else (100, 500)):
        sub = family.subset(numpy.arange(n))
        for k in ((50, 500) if not quick else (20, 100)):
            w = numpy.logspace(-2, 4, k)
            timing, _ = measure(lambda: sub.response(w), repeats)
            scaling.append((f"{n:>6} members x {k:>4} frequencies", timing.cpu_s))
    return CaseResult(
        name="family_response", work=n_members * n_omega, unit="member x frequency",
        package=package_t, best=best_t, naive=naive_t.scaled(n_members / sample.size),
        floor=floor_t, agreement=max_rel(P[sample], P_ref), tolerance=1e-10,
        best_agreement=max_rel(P_best[sample], P_ref),
        metric="max relative difference on the naive path's members",
        peak_memory_bytes=peak_memory(package), scaling=tuple(scaling),
        note=f"Eq. (11) box x tip mass 0..30 mg, 6 elements (12 modes), {n_members} random "
             f"members x {n_omega} frequencies (1e-2..1e4 rad/s). Best plain: Horner for Y/s, the modal "
             "sum as a complex reciprocal per member, mode and frequency and an einsum over the "
             "modes, in chunks of 256 members. Naive: "
             "per member control.tf(Y/s) * control.ss(modal sum) and control.frequency_response, "
             f"on {sample.size} members spread over the family, extrapolated per member. Floor: "
             "one complex division and addition per mode, member and frequency. FEM and family "
             "construction excluded from all paths.")


# --------------------------------------------------------------------------------------------
# case: generated element matrices
# --------------------------------------------------------------------------------------------

def _case_element_matrices(quick: bool, repeats: int) -> CaseResult:
    # the naive peer needs the derive extra (sympy), which the runtime itself never imports
    from trilayer.derive.emit import lambdified
    from trilayer.generated import beam_element

    n = 10**4 if quick else 10**6
    rng = numpy.random.default_rng(4)
    length = rng.uniform(1e-3, 5e-3, n)
    rho_a = rng.uniform(1e-4, 1e-3, n)
    EI = rng.uniform(1e-6, 1e-5, n)
    mass = lambdified("beam_element", "element_mass")
    stiffness = lambdified("beam_element", "element_stiffness")

    def package() -> tuple[numpy.ndarray, numpy.ndarray]:
        return beam_element.element_mass(length, rho_a), beam_element.element_stiffness(EI, length)

    def naive() -> tuple[numpy.ndarray, numpy.ndarray]:
        return numpy.asarray(mass(length, rho_a)[0]), numpy.asarray(stiffness(EI, length)[0])

    side = measure_side_by_side({
        "package": package, "best": lambda: plain.element_matrices(EI, rho_a, length, check=True),
        "unchecked": lambda: plain.element_matrices(EI, rho_a, length),
        "naive": naive, "floor": lambda: plain.write_floor(n)}, repeats, extend=not quick)
    (package_t, (M, K)), (best_t, (M_best, K_best)) = side["package"], side["best"]
    (naive_t, (M_ref, K_ref)), (floor_t, _) = side["naive"], side["floor"]
    return CaseResult(
        name="element_matrices", work=n, unit="element (mass + stiffness 4x4)",
        package=package_t, best=best_t, naive=naive_t, floor=floor_t,
        others=(("unchecked", side["unchecked"][0]),),
        agreement=max(max_rel(M, M_ref), max_rel(K, K_ref)), tolerance=1e-13,
        best_agreement=max(max_rel(M_best, M_ref), max_rel(K_best, K_ref)),
        metric="max relative entry difference from sympy.lambdify",
        peak_memory_bytes=peak_memory(package),
        note="package: generated code, each matrix an exact 16 x 3 coefficient matrix times the "
             "monomial stack (rho_a l, rho_a l^2, rho_a l^3; EI/l, EI/l^2, EI/l^3), every entry written "
             "in place from its nonzero coefficients (numpy.multiply(out=), no BLAS) in 16384-element "
             "blocks, each argument checked finite and > 0 block by block (its min and max, on the block "
             "in cache before its arithmetic; element_mass and element_stiffness each check length); "
             "best plain: the same checks (once per argument, before the arithmetic), then the textbook matrices rho_a l/420 [[156, 22 l, ...]] and "
             "EI/l^3 [[12, 6 l, ...]], each distinct entry written in place (numpy.multiply(out=)) "
             "and its mirror copied, in the same blocks; unchecked: that plain code without the "
             "checks (not the same work: bad arguments come out as NaN or negative mass); "
             "naive: sympy.lambdify(modules='numpy') of the same expressions "
             "(trilayer.derive.emit.lambdified; lambdify time not counted); floor: writing the 32 n "
             "output floats once")


#: ``python -c`` program running ``trilayer ARGS`` with the ``trilayer`` package of *this* process
#: (installed or a bare checkout registered by ``conftest.py``): its folders are passed on.
IN_FRESH_INTERPRETER = (
    "import sys, types; package = types.ModuleType('trilayer'); "
    f"package.__path__ = {list(__import__('trilayer').__path__)!r}; "
    "sys.modules['trilayer'] = package; from trilayer.runtime.cli import main; "
    "sys.exit(main(sys.argv[1:]))")


def _case_derive(quick: bool, repeats: int) -> CaseResult:
    """``trilayer derive`` into a temporary folder, in a fresh interpreter; budget 60 s."""
    import resource

    from trilayer.derive.emit import GENERATED_DIR

    budget = 60.0
    with tempfile.TemporaryDirectory(prefix="trilayer-bench-derive-") as tmp:
        out = pathlib.Path(tmp) / "generated"
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", IN_FRESH_INTERPRETER, "derive", "--out",
                               str(out)], capture_output=True, text=True, timeout=10 * budget)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode != 0:
            raise RuntimeError(f"trilayer derive failed ({proc.returncode}):\n{proc.stdout}"
                               f"{proc.stderr}")
        fresh = {p.name: p.read_bytes() for p in out.glob("*.py")}
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    current = {p.name: p.read_bytes() for p in GENERATED_DIR.glob("*.py")}
    differing = sorted(set(fresh) ^ set(current) | {k for k in fresh.keys() & current.keys()
                                                    if fresh[k] != current[k]})
    return CaseResult(
        name="derive_wall_time", work=len(fresh), unit="generated file",
        package=Timing(cpu, wall), best=None, naive=None, floor=None,
        agreement=float(len(differing)), tolerance=0.0,
        metric="number of regenerated files that differ from generated/", budget_s=budget,
        note="one run of `trilayer derive --out TMP` in a fresh interpreter (imports included), "
             "CPU time of the child process; the budget is 60 s of wall time"
             + (f"; differing: {differing}" if differing else ""))


# --------------------------------------------------------------------------------------------
# case: batched FEM eigen-solutions
# --------------------------------------------------------------------------------------------

def _assemble_loop(Ke: numpy.ndarray, Me: numpy.ndarray, n: int) -> tuple[numpy.ndarray, ...]:
    """Textbook assembly of ``n`` equal elements, clamped root removed."""
    N = 2 * (n + 1)
    K, M = numpy.zeros((N, N)), numpy.zeros((N, N))
    for e in range(n):
        dofs = slice(2 * e, 2 * e + 4)
        K[dofs, dofs] += Ke
        M[dofs, dofs] += Me
    return K[2:, 2:], M[2:, 2:]


def _case_fem_eigen(quick: bool, repeats: int) -> CaseResult:
    import scipy.linalg

    from trilayer.generated import beam_element
    from trilayer.runtime.model import fem, params

    p = params.paper()
    n_elements = 6
    n = 200 if quick else 10**4
    tip_mass = numpy.random.default_rng(5).uniform(0.0, 40e-6, n)
    ell = p.length / n_elements
    K, M0 = _assemble_loop(beam_element.element_stiffness(p.EI, ell),
                           beam_element.element_mass(ell, p.rho_a), n_elements)
    tip = numpy.zeros_like(M0)
    tip[-2:, -2:] = beam_element.tip_mass_matrix(ell, 1.0)[2:, 2:]  # per kg, on the last node

    def package() -> numpy.ndarray:
        return fem.natural_frequencies(p.EI, p.rho_a, p.length, n_elements, tip_mass=tip_mass).T

    def naive() -> numpy.ndarray:
        out = numpy.empty((n, 2 * n_elements))
        for i, m in enumerate(tip_mass):
            out[i], _ = scipy.linalg.eigh(K, M0 + m * tip)  # eigenpairs: the modal model needs shapes
        return numpy.sqrt(out) / (2 * numpy.pi)

    side = measure_side_by_side({"package": package, "best": lambda: plain.tip_mass_eigen(K, M0, tip, tip_mass),
                                 "naive": naive}, repeats, extend=not quick)
    (package_t, f), (best_t, (f_best, _)), (naive_t, f_ref) = side["package"], side["best"], side["naive"]
    return CaseResult(
        name="fem_eigen", work=n, unit="tip mass (12 eigenpairs, 6 elements)",
        package=package_t, best=best_t, naive=naive_t, floor=None,
        agreement=max_rel(f, f_ref), tolerance=1e-9, best_agreement=max_rel(f_best, f_ref),
        metric="max relative difference of the natural frequencies from scipy.linalg.eigh",
        peak_memory_bytes=peak_memory(package),
        note="every path computes eigenvalues and mass-normalised eigenvectors (the modal model "
             "needs the shapes). Best plain: K = R R^T once, then one batched numpy.linalg.eigh "
             "of R^-1 (M0 + m T) R^-T for all tip masses; naive: K, M assembled once by a "
             "textbook loop, then per tip mass scipy.linalg.eigh(K, M0 + m T); the package path "
             "includes its FEM assembly and solves the secular equation of the rank-one tip "
             "mass in the unloaded modal basis (its eigenpairs agree with mpmath to ~2e-15, "
             "the batched eigh's to ~3e-11: tests/test_fem.py)")


# --------------------------------------------------------------------------------------------
# case: sampled verification throughput (trilayer verify)
# --------------------------------------------------------------------------------------------


# cases: the QFT gallery, one design each (issue "QFT for any plant": < 10 CPU-s each)
# --------------------------------------------------------------------------------------------


#: Every benchmark case, in the order they run.
CASES: tuple[Case, ...] = (
    Case("family_response", "plant-family frequency response, 10^4 members x 500 frequencies",
         _case_family_response),
    Case("element_matrices", "generated element matrices for 10^6 elements", _case_element_matrices),
    Case("derive_wall_time", "`trilayer derive` full regeneration into a temp dir (< 60 s)",
         _case_derive),
    Case("fem_eigen", "batched FEM eigen-solutions (shapes included) for 10^4 tip masses",
         _case_fem_eigen),
) + QFT_CASES
