"""Members of the paper's plant family for the benchmarks, and the same member built by python-control.

Shared by the model cases (:mod:`.cases`) and the QFT cases (:mod:`.cases_qft`).
"""

from __future__ import annotations

from typing import Any

import numpy

__all__ = ["paper_family", "python_control_member", "family_gain"]


def paper_family(n_members: int, units: str = "m") -> Any:
    """Eq. (11) admittance box x tip mass in [0, 30] mg, 6 elements, random members (seeded)."""
    from trilayer.runtime.model import params, plant
    from trilayer.runtime.paper.tables import TIP_MASS_RANGE, eq11

    return plant.family(params.paper(), eq11(), tip_mass=TIP_MASS_RANGE, n_elements=6,
                        sampling="random", n_samples=n_members, seed=7, units=units)


def python_control_member(family: Any, i: int) -> Any:
    """Member ``i`` built from python-control objects, as a user without the package would.

    ``P = k g (Y/s) H``: ``Y/s`` as ``control.tf`` (Eq. 11 has a zero at the origin, so the
    trailing zero coefficient is dropped) and the modal sum ``H`` as a ``control.ss`` of 2x2
    modal blocks, connected in series by python-control.
    """
    import control

    num, den = family.num[i], family.den[i]
    charge = control.tf(num[:-1], den)
    beam = family.beam
    w, zeta, r = beam.omega[:, i], beam.damping_ratio[:, i], beam.residues[:, i]
    m = w.size
    A = numpy.zeros((2 * m, 2 * m))
    B = numpy.zeros((2 * m, 1))
    C = numpy.zeros((1, 2 * m))
    for j in range(m):  # x1 = eta, x2 = eta'
        A[2 * j, 2 * j + 1] = 1.0
        A[2 * j + 1, 2 * j], A[2 * j + 1, 2 * j + 1] = -w[j] ** 2, -2 * zeta[j] * w[j]
        B[2 * j + 1, 0], C[0, 2 * j] = 1.0, r[j]
    modes = control.ss(A, B, C, numpy.zeros((1, 1)))
    return family_gain(family) * (modes * charge)


def family_gain(family: Any) -> float:
    """The static factor ``k g`` of the members: output unit per metre times the moment gain."""
    from trilayer.runtime.model.plant import UNITS

    return UNITS[family.units] * family.moment_gain
