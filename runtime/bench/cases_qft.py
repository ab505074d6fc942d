"""The QFT benchmark cases: bounds, tracking bounds, closed-loop simulation, verify, the gallery.

Each times the package, the best plain code (:mod:`trilayer.runtime.bench.plain`) and the naive
peer on one work (see :mod:`trilayer.runtime.bench.core`); the model cases and the registry
:data:`~trilayer.runtime.bench.cases.CASES` are in :mod:`.cases`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy

from trilayer.runtime.bench import plain
from trilayer.runtime.bench.core import Case, CaseResult, measure, measure_side_by_side, peak_memory
from trilayer.runtime.bench.members import family_gain, paper_family, python_control_member

__all__ = ["QFT_CASES"]


def _example1(omega: numpy.ndarray, n_side: int) -> tuple[numpy.ndarray, numpy.ndarray]:
    """QFT toolbox Example 1, ``P = k/((s+a)(s+b))``, k in [1,10], a in [1,5], b in [20,30].

    Returns the template of an ``n_side**3`` parameter grid, complex ``(n_side**3, n_omega)``, and
    the nominal (k, a, b) = (1, 1, 20) response, ``(n_omega,)``.
    """
    k, a, b = numpy.meshgrid(numpy.linspace(1, 10, n_side), numpy.linspace(1, 5, n_side),
                             numpy.linspace(20, 30, n_side), indexing="ij")
    s = 1j * omega
    k, a, b = (x.reshape(-1, 1) for x in (k, a, b))
    return k / ((s + a) * (s + b)), 1.0 / ((s + 1.0) * (s + 20.0))


#: Specifications of the bounds case: name and constant weight W (linear magnitude).
_BOUND_SPECS = (("stability", 1.2), ("output_disturbance", 2.0), ("input_disturbance", 0.1),
                ("control_effort", 10.0))


def _brute_force_allowed(template: numpy.ndarray, nominal: complex, spec: str, weight: float,
                         phases_deg: numpy.ndarray, mag_db: numpy.ndarray) -> numpy.ndarray:
    """The spec evaluated for every template point at every Nichols-grid node: (n_mag, n_phase).

    ``L0 = 10**(mag/20) exp(j phase)``; plant ``i`` sees ``L_i = L0 P_i / P0`` and the controller
    ``G = L0 / P0``. Chunked over phases to bound the memory.
    """
    out = numpy.empty((mag_db.size, phases_deg.size), bool)
    ratio = (template / nominal)[:, None, None]
    for start in range(0, phases_deg.size, 8):
        ph = phases_deg[start:start + 8]
        L0 = 10.0 ** (mag_db[:, None] / 20.0) * numpy.exp(1j * numpy.deg2rad(ph))[None, :]
        L = L0[None] * ratio                                       # (n_points, n_mag, n_phase)
        if spec == "stability":
            value = numpy.abs(L / (1 + L))
        elif spec == "output_disturbance":
            value = numpy.abs(1 / (1 + L))
        elif spec == "input_disturbance":
            value = numpy.abs(template[:, None, None] / (1 + L))
        elif spec == "control_effort":
            value = numpy.abs((L0 / nominal)[None] / (1 + L))
        else:
            raise ValueError(f"unknown spec {spec!r}")
        out[:, start:start + 8] = numpy.all(value <= weight, axis=0)
    return out


def _grid_disagreement(intervals: numpy.ndarray, allowed: numpy.ndarray,
                       mag_db: numpy.ndarray) -> float:
    """Largest distance, dB, from a grid node where a bound and the brute force differ to a bound edge.

    Both decide the same inequality at the same nodes, so they can differ only at nodes next to
    the exact boundary; a disagreement farther than one grid step from every interval end of the
    bound would be an error of the bound. ``intervals`` is the :class:`Bound` layout
    ``(n_phase, n_intervals, 2)``.
    """
    m = mag_db[:, None, None]
    decided = numpy.any((intervals[None, :, :, 0] <= m) & (m <= intervals[None, :, :, 1]), axis=-1)
    rows, cols = numpy.nonzero(decided != allowed)
    if rows.size == 0:
        return 0.0
    ends = intervals[cols]                                           # (n_bad, n_intervals, 2)
    finite = numpy.where(numpy.isfinite(ends), ends, numpy.nan)
    distance = numpy.nanmin(numpy.abs(finite - mag_db[rows, None, None]).reshape(rows.size, -1),
                            axis=1)
    return float(numpy.max(numpy.nan_to_num(distance, nan=numpy.inf)))


def _case_bounds(quick: bool, repeats: int) -> CaseResult:
    from trilayer.runtime import qft

    n_side, n_omega, n_phase = (5, 8, 72) if quick else (10, 40, 360)
    omega = numpy.logspace(-1, 2, n_omega)
    template, nominal = _example1(omega, n_side)
    phases = numpy.linspace(-360.0, 0.0, n_phase, endpoint=False)
    step = 0.25
    mag_db = numpy.arange(-50.0, 50.0 + step / 2, step)
    subset = numpy.array([0, n_omega - 1])  # the lowest and the highest frequency

    def package() -> list:
        return [qft.bound(template[:, k], nominal[k], spec, weight, phases).intervals
                for k in range(n_omega) for spec, weight in _BOUND_SPECS]

    def best() -> list:
        return [plain.bounds_at_frequency(template[:, k], nominal[k], spec, weight, phases)
                for k in range(n_omega) for spec, weight in _BOUND_SPECS]

    def naive() -> list:
        return [_brute_force_allowed(template[:, k], nominal[k], spec, weight, phases, mag_db)
                for k in subset for spec, weight in _BOUND_SPECS]

    side = measure_side_by_side({"package": package, "best": best}, repeats, extend=not quick)
    (package_t, result), (best_t, result_best) = side["package"], side["best"]
    naive_t, brute = measure(naive, max(1, repeats // 2))
    n_specs = len(_BOUND_SPECS)

    def disagreement(intervals: list) -> float:
        chosen = [intervals[k * n_specs + j] for k in subset for j in range(n_specs)]
        return max(_grid_disagreement(iv, allowed, mag_db) for iv, allowed in zip(chosen, brute))

    # the comparison is not vacuous: count the magnitude steps where the brute force flips
    flips = sum(int(numpy.count_nonzero(numpy.diff(allowed, axis=0))) for allowed in brute)
    n_points = template.shape[0]
    return CaseResult(
        name="bounds", work=n_points * n_phase * n_omega * n_specs,
        unit="point x phase x frequency x spec", package=package_t, best=best_t,
        naive=naive_t.scaled(n_omega / subset.size), floor=None,
        agreement=disagreement(result), tolerance=step, best_agreement=disagreement(result_best),
        metric="max distance (dB) from a grid node where the bound and the brute force differ "
               "to the nearest bound edge", peak_memory_bytes=peak_memory(package),
        note=f"QFT toolbox Example 1 template ({n_points} points, {n_side}^3 grid of k, a, b), "
             f"{n_omega} frequencies, {n_phase} phases, specs {[s for s, _ in _BOUND_SPECS]}. "
             "Best plain: per point and phase the closed-form quadratic in |L0|, the envelope of "
             "the allowed intervals and the sorted union of the forbidden ones (exact, "
             "vectorised over points and phases). Naive: every spec for every template point on "
             f"a {step} dB x {360 / n_phase:g} deg Nichols grid ({mag_db.size} magnitudes, "
             f"-50..50 dB), vectorised numpy, on {subset.size} of the {n_omega} frequencies and "
             f"extrapolated per frequency; its grids hold {flips} allowed/forbidden crossings")


def _case_tracking(quick: bool, repeats: int) -> CaseResult:
    from trilayer.runtime import qft

    n, n_phase = (200, 37) if quick else (1000, 145)
    rng = numpy.random.default_rng(11)
    # a non-convex template (a crescent over 200 deg of relative phase, as a resonance makes)
    template = (1.0 + 0.5 * rng.random(n)) * numpy.exp(1j * numpy.deg2rad(rng.uniform(-100, 100, n)))
    phases = numpy.linspace(-360.0, 0.0, n_phase)
    delta = 6.0

    def package() -> numpy.ndarray:
        return qft.tracking_bound(template, 1.0 + 0j, delta, phases).intervals

    def best() -> list:
        return plain.tracking_every_pair(template, 1.0 + 0j, delta, phases)

    side = measure_side_by_side({"package": package, "best": best}, max(1, repeats // 2), extend=not quick)
    (package_t, allowed), (best_t, forbidden) = side["package"], side["best"]

    def disagreement() -> float:
        # the package's allowed intervals are the complement of the merged forbidden ones:
        # compare the finite edges of both, phase by phase (dB)
        worst = 0.0
        for p, f in enumerate(forbidden):
            edges_f = numpy.sort(f[numpy.isfinite(f)])
            iv = allowed[p][allowed[p, :, 0] < allowed[p, :, 1]]
            edges_a = numpy.sort(iv[numpy.isfinite(iv)])
            if edges_f.size != edges_a.size:
                return math.inf
            worst = max(worst, float(numpy.abs(edges_f - edges_a).max(initial=0.0)))
        return worst

    return CaseResult(
        name="tracking_bound", work=n * n_phase, unit="point x phase",
        package=package_t, best=best_t, naive=None, floor=None,
        agreement=disagreement(), tolerance=1e-9, best_agreement=0.0,
        metric="max difference (dB) of the bound edges from the every-pair union",
        peak_memory_bytes=peak_memory(package),
        note=f"one {n}-point non-convex template (a crescent over 200 deg of relative phase), "
             f"{n_phase} phases, 6 dB spread. Best plain: the union of the forbidden intervals "
             f"of all n (n - 1) = {n * (n - 1)} ordered pairs (the textbook pair quadratics), "
             "vectorised over the pairs of each phase; it is the reference. Package: the same "
             "pair formula on the pairs (nearest, farthest) of P0/P along each phase ray only, "
             "which cover that union exactly")


def _case_simulation(quick: bool, repeats: int) -> CaseResult:
    import control

    from trilayer.runtime import qft

    n = 20 if quick else 500
    rng = numpy.random.default_rng(3)
    k, a, b = rng.uniform(1, 10, n), rng.uniform(1, 5, n), rng.uniform(20, 30, n)
    # P = k/((s+a)(s+b)) in controllable form, batch last
    A = numpy.zeros((2, 2, n))
    A[0, 1], A[1, 0], A[1, 1] = 1.0, -a * b, -(a + b)
    B = numpy.zeros((2, 1, n))
    B[1, 0] = 1.0
    C = numpy.zeros((1, 2, n))
    C[0, 0] = k
    D = numpy.zeros((1, 1, n))
    G = control.tf([40.0, 80.0], [1.0, 0.0]) * control.tf([1.0, 10.0], [1.0, 100.0])  # PI x lead
    F = control.tf([25.0], [1.0, 10.0, 25.0])
    t = numpy.linspace(0.0, 3.0, 1501)

    def package() -> numpy.ndarray:
        loops = qft.closed_loop_family((A, B, C, D), G, F)
        return qft.simulate_family(loops, t, reference=1.0).output

    def best() -> numpy.ndarray:
        return plain.closed_loop_step((A, B, C), plain.ss_arrays(G), plain.ss_arrays(F), t)

    def naive() -> numpy.ndarray:
        out = numpy.empty((n, t.size))
        for i in range(n):
            P = control.ss(A[..., i], B[..., i], C[..., i], D[..., i])
            loop = F * control.feedback(G * P, 1)
            out[i] = control.forced_response(loop, T=t, U=numpy.ones_like(t)).outputs
        return out

    side = measure_side_by_side({"package": package, "best": best}, repeats, extend=not quick)
    (package_t, y), (best_t, y_best) = side["package"], side["best"]
    naive_t, y_ref = measure(naive, max(1, repeats // 2))
    scale = numpy.max(numpy.abs(y_ref))
    return CaseResult(
        name="closed_loop_simulation", work=n * t.size, unit="member x time step",
        package=package_t, best=best_t, naive=naive_t, floor=None,
        agreement=float(numpy.max(numpy.abs(y - y_ref)) / scale), tolerance=1e-6,
        best_agreement=float(numpy.max(numpy.abs(y_best - y_ref)) / scale),
        metric="max |y - y_ref| / max |y_ref| (of the step-response amplitude)",
        peak_memory_bytes=peak_memory(package),
        note=f"QFT toolbox Example 1 members (random k, a, b), PI-lead controller and a "
             f"second-order prefilter, unit step reference, {t.size} samples over 3 s; every path "
             "includes the closed-loop assembly. Best plain: the closed loop assembled block by "
             "block for all members, one batched scipy.linalg.expm for the exact step "
             "discretisation, the step-invariant recursion (one batched matrix-vector product "
             "per step). Naive: per member control.ss, F * control.feedback(G P, 1), "
             "control.forced_response")


def _case_simulation_paper(quick: bool, repeats: int) -> CaseResult:
    import control

    from trilayer.runtime import qft
    from trilayer.runtime.paper.tables import EQ40, EQ41

    n, n_t, n_ref = (10, 201, 3) if quick else (500, 1001, 50)
    family = paper_family(n, units="mm")
    plant_arrays = family.to_statespace_arrays()
    G, F = control.tf(*EQ40), control.tf(*EQ41)
    t = numpy.linspace(0.0, 1.0, n_t)
    loops = qft.closed_loop_family(plant_arrays, G, F)
    sample = numpy.linspace(0, n - 1, n_ref).round().astype(int)

    def package() -> numpy.ndarray:
        return qft.simulate_family(qft.closed_loop_family(plant_arrays, G, F), t,
                                        reference=1.0).output

    def best() -> numpy.ndarray:
        # the controller as a cascade of second-order sections (control.ss of the raw Eq. 40
        # coefficients spans 1e13), balanced
        return plain.closed_loop_step(plant_arrays, plain.sos_ss_arrays(*EQ40), plain.ss_arrays(F), t)

    def naive() -> numpy.ndarray:
        out = numpy.empty((sample.size, t.size))
        for row, i in enumerate(sample):
            member = loops.member(int(i))[0, 0]  # reference -> output
            out[row] = control.forced_response(member, T=t, U=numpy.ones_like(t)).outputs
        return out

    side = measure_side_by_side({"package": package, "best": best}, repeats, extend=not quick)
    (package_t, y), (best_t, y_best) = side["package"], side["best"]
    naive_t, y_ref = measure(naive, max(1, repeats // 2))
    scale = numpy.max(numpy.abs(y_ref))
    # Tolerance: not the 1e-6 of a well-conditioned loop. Eq. (40) has G(inf)/G(0) ~ 1e11, so any
    # double-precision state-space form of this loop carries ~eps * 1e11 ~ 1e-5 of the amplitude
    # (measured against the exact mpmath step of one member: batched 1.7e-5, forced_response
    # 3.5e-5); two correct simulators differ by that much, hence 1e-4.
    return CaseResult(
        name="closed_loop_simulation_paper", work=n * n_t, unit="member x time step",
        package=package_t, best=best_t, naive=naive_t.scaled(n / sample.size), floor=None,
        agreement=float(numpy.max(numpy.abs(y[sample] - y_ref)) / scale), tolerance=1e-4,
        best_agreement=float(numpy.max(numpy.abs(y_best[sample] - y_ref)) / scale),
        metric="max |y - y_ref| / max |y_ref| (of the step-response amplitude)",
        peak_memory_bytes=peak_memory(package),
        note=f"the paper's loop: {n} random members of the Eq. (11) x 0..30 mg family (mm/V, 27 "
             f"states), Eq. (40) controller, Eq. (41) prefilter, unit step, {n_t} samples over 1 "
             "s; package and best plain include the closed-loop assembly. Best plain: as in "
             "closed_loop_simulation, with the controller realised as a balanced cascade of "
             "second-order sections (scipy.signal.tf2sos). Naive: control.forced_response of each member's closed loop as "
             f"assembled by the package (ClosedLoopFamily.member), on {sample.size} members, "
             "extrapolated per member (python-control's own F * feedback(G P, 1) with G, F "
             "TransferFunctions becomes a 30th-order TransferFunction whose forced_response is "
             "NaN).")


def _case_verify(quick: bool, repeats: int) -> CaseResult:
    import control

    from trilayer.runtime import verify
    from trilayer.runtime.paper import actuator_control as ac

    n, n_ref = (1000, 1) if quick else (2 * 10**4, 5)
    prob = ac.problem(n_random=0)
    G = ac.paper_design().controller
    doc = {"output_unit": prob.output_unit, "alpha": prob.alpha, "tip_mass_range_kg": list(prob.tip_mass_range),
           "disturbance_band_rad_s": list(prob.disturbance_band),
           "controller": {"zeros": [[z.real, z.imag] for z in G.zeros], "poles": [[p.real, p.imag] for p in G.poles],
                          "gain": float(G.gain)},
           "checks": {k: {"required": v} for k, v in (("robust_stability", 1.1), ("output_disturbance", 0.1),
                                                      ("input_disturbance", 0.1))}}
    problem = verify.problem_from_design(doc)
    w = problem.omega

    def package() -> float:
        return verify.verify(problem, n, chunk_size=2000).worst["robust_stability"]["value"]

    def naive() -> float:  # python-control objects per member, same members and grid
        x = problem.box.sample(verify._unit_points(len(problem.box.names), 0, n_ref, "sobol", 0, 0))
        fam = problem.box.family(x)
        Gz = control.zpk(problem.zeros, problem.poles, problem.gain)
        worst = 0.0
        for i in range(n_ref):
            T = control.feedback(python_control_member(fam, i) * Gz, 1)
            worst = max(worst, float(numpy.abs(numpy.squeeze(T(1j * w))).max()))
        return worst

    def best() -> float:  # the same members, chunk by chunk; modal response + closed loop in plain numpy
        s = 1j * w
        Gw = problem.gain * numpy.prod(s[:, None] - numpy.asarray(problem.zeros)[None, :], axis=1) \
            / numpy.prod(s[:, None] - numpy.asarray(problem.poles)[None, :], axis=1)
        worst: dict[str, float] = {}
        for start in range(0, n, 2000):
            m = min(2000, n - start)
            fam = problem.box.family(problem.box.sample(verify._unit_points(len(problem.box.names), start, m,
                                                                            "sobol", 0, start // 2000)))
            beam = fam.beam
            P = plain.family_response(fam.num, fam.den, family_gain(fam), beam.omega.T, beam.damping_ratio.T,
                                      beam.residues.T, w)
            S = 1.0 / (1.0 + P * Gw[None, :])
            by_kind = {"stability": 1.0 - S, "output_disturbance": S, "input_disturbance": P * S}
            for label, kind, _, lo, hi in problem.specs:
                value = float(numpy.abs(by_kind[kind][:, (w >= lo) & (w <= hi)]).max())
                worst[label] = max(worst.get(label, 0.0), value)
        return worst["robust_stability"]

    side = measure_side_by_side({"package": package, "best": best}, repeats, extend=not quick)
    (pkg_t, pkg_worst), (best_t, best_worst) = side["package"], side["best"]
    naive_t, ref = measure(naive, 1)
    ref_pkg = verify.check_chunk(problem, 0, n_ref, n_ref).worst["robust_stability"][0]
    return CaseResult(
        name="verify_throughput", work=n, unit="member (3 specs on 400 frequencies)",
        package=pkg_t, best=best_t, naive=naive_t.scaled(n / n_ref), floor=None,
        agreement=abs(ref_pkg - ref) / ref, tolerance=1e-5,  # python-control: Eq. (40) spans 13 decades
        best_agreement=abs(best_worst - pkg_worst) / pkg_worst,
        metric="relative difference of the worst |T| of the first members from python-control",
        note=f"trilayer verify in-process (Sobol members of Eq. (11) x [0, 30] mg, the Eq. (40) controller, "
             f"chunks of 2000): {n / pkg_t.cpu_s:.0f} members per CPU-s (one core); naive: python-control "
             f"per member (feedback of a tf x ss series), {n_ref} members extrapolated to {n}; best plain: the same "
             f"members, plain modal response and closed loop per chunk, the same three specs")


#: CPU budget of one gallery design (templates, bounds, loop shaping rounds, family checks).
GALLERY_BUDGET_S = 10.0


def _gallery_case(name: str) -> Callable[[bool, int], CaseResult]:
    def run(quick: bool, repeats: int) -> CaseResult:
        from trilayer.runtime.qft import gallery

        prob = gallery.gallery_problem(name)
        timing, d = measure(lambda: gallery.gallery_design(prob), 1 if quick else repeats)
        check = gallery.gallery_verify(prob, d.result.controller, n_random=200 if quick else 2000)
        excess = max(max(check.worst.values()) - 1.0, 0.0) + check.unstable_members
        if not d.result.feasible:
            excess = max(excess, 1.0)  # an infeasible verdict counts as a failed case
        return CaseResult(
            name=f"gallery_{name}", work=1, unit="design", package=timing, best=None, naive=None,
            floor=None, agreement=float(excess), tolerance=0.0,
            metric="max(worst |f(L)|/W - 1, 0) over the brute-force dense check + unstable members "
                   "(1 if shape_loop says infeasible)",
            budget_s=GALLERY_BUDGET_S, budget_clock="CPU",
            note=f"{prob.title}: qft.gallery_design (grid templates, bounds, iterate_loop_shaping with "
                 f"default settings), checked by qft.gallery_verify on {check.n_members} members x "
                 f"{check.n_omega} frequencies ({check.method}); controller order "
                 f"{d.result.controller.poles.size}, high-frequency gain "
                 f"{d.result.controller.high_frequency_gain:.3g}")
    return run


#: The QFT cases, in the order they run (after the model cases of :data:`.cases.CASES`).
QFT_CASES: tuple[Case, ...] = (
    Case("bounds", "QFT bounds, 1000-point template x 360 phases x 40 frequencies x 4 specs",
         _case_bounds),
    Case("tracking_bound", "QFT tracking bound, 1000-point non-convex template x 145 phases",
         _case_tracking),
    Case("closed_loop_simulation", "closed-loop step responses of 500 members (QFT toolbox "
         "Example 1)", _case_simulation),
    Case("closed_loop_simulation_paper", "closed-loop step responses of 500 members of the "
         "paper's loop (Eq. 11 x tip mass, Eq. 40, Eq. 41)", _case_simulation_paper),
    Case("verify_throughput", "trilayer verify: members per CPU-s of a sampled study (Eq. 11 x tip mass, "
         "Eq. 40), vs python-control per member", _case_verify),
) + tuple(Case(f"gallery_{name}", f"QFT gallery design '{name}' end to end (< {GALLERY_BUDGET_S:g} CPU-s)",
               _gallery_case(name))
          for name in ("horowitz_sidi", "toolbox_ex1", "flexible", "unstable", "nonminimum_phase", "delay",
                       "interval"))
