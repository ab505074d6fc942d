"""Batched frequency responses of a state-space plant family: :class:`FamilyEvaluator`.

Modal sums from one batched eigen-decomposition, checked against their own rounding bound and
recomputed by direct solves (block by block) where the bound is too large.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np


if TYPE_CHECKING:
    from .plant_families import StateSpaceFamily

__all__ = ["FamilyEvaluator"]


class FamilyEvaluator:
    """``P_i(s)`` of every member at member-specific points: modal sums, checked, else solved.

    The fast path is the partial-fraction sum ``P_i(s) = sum_k r_ik / (s - lambda_ik) + D_i``
    from one batched eigen-decomposition.  It loses accuracy where the terms cancel (well above
    the poles of a plant with relative degree > 1, the sum of ``r_k/s`` terms is ``O(1/s^d)``),
    and for members with ill-conditioned eigenvectors.  Its rounding error is bounded by
    ``eps cond(V) sum_k |r_k/(s - lambda_k)|``; every point where that bound exceeds
    ``1e-11 |P|`` is first retried in a shifted form, and only where that fails too recomputed
    by a direct solve of ``(sI - A) x = B`` (batched over the selected points, block by block:
    see ``blocks``), so every value is accurate to about 1e-11 relative.

    The shifted form of order ``d`` (``1 <= d <= MAX_SHIFT``) splits off the first ``d`` Markov
    parameters ``M_j = C A^j B``, computed directly from the matrices:

    ``P(s) = D + sum_{j<d} M_j / s^(j+1) + s^-d sum_k r_k lambda_k^d / (s - lambda_k)``

    (exact: ``sum_k r_k lambda_k^j = M_j``).  Its last sum is the modal sum of
    ``(A, A^d B, C)``, so it has the same kind of rounding bound,
    ``eps cond(V) sum_k |r_k lambda_k^d / (s - lambda_k)| / |s|^d``, plus the rounding of the
    products ``M_j`` (``(j + 1) n eps (|C| |A|^j |B|) / |s|^(j+1)``).  Well above the poles
    (where the plain sum cancels to ``O(1/s^rd)``, ``rd`` the relative degree) the terms of the
    shifted sum fall off as ``(lambda/s)^d``: for the actuator the order 2 form is trusted at
    every point the plain sum is not, so no point needs a direct solve.

    Parameters
    ----------
    family : StateSpaceFamily
        The plant family.
    output : int
        Output row evaluated (0: the controlled output).
    """

    _RTOL = 1e-11
    #: Highest order of the shifted modal sums tried before a direct solve.
    MAX_SHIFT = 4
    _SUM_CHUNK = 1 << 17  # complex elements per temporary (modal sums, point batches): in cache

    def __init__(self, family: StateSpaceFamily, output: int = 0) -> None:
        a, b, c, d = family.batch_first()
        self.a, self.b, self.c = a, b[:, :, 0], c[:, output, :]
        self.d = d[:, output, 0]
        m, n = a.shape[0], a.shape[1]
        self.lam = np.zeros((m, n), complex)
        self.res = np.zeros((m, n), complex)
        self.cond = np.full(m, np.inf)
        self.markov = self.markov_abs = np.zeros((m, 0))
        if n == 0:
            return
        lam, vec = np.linalg.eig(a)
        cond = np.linalg.cond(vec)
        good = np.isfinite(cond) & (cond < 1e8)
        self.lam = lam.astype(complex)  # eig returns a real array when every eigenvalue is real
        self.cond = np.where(good, cond, np.inf)
        if np.any(good):
            wb = np.linalg.solve(vec[good], self.b[good].astype(complex)[..., None])[..., 0]
            cv = np.einsum("mn,mnk->mk", self.c[good], vec[good])
            self.res[good] = cv * wb
        self.markov, self.markov_abs = _markov(self.a, self.b, self.c, self.MAX_SHIFT)

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        """Responses at ``j omega``.

        Parameters
        ----------
        omega : numpy.ndarray
            ``(n_omega,)`` (shared by all members) or ``(m, k)`` (member-specific), rad/s.

        Returns
        -------
        numpy.ndarray
            Complex ``(m, n_omega)`` or ``(m, k)``.
        """
        omega = np.asarray(omega, dtype=float)
        m, n = self.a.shape[0], self.a.shape[1]
        s = 1j * (np.broadcast_to(omega, (m,) + omega.shape[-1:]) if omega.ndim == 1 else omega)
        out = np.empty(s.shape, complex)
        bound = np.empty(s.shape)
        seen = np.any(self.res != 0, axis=0)  # modes with a zero residue in every member add 0
        res, lam = self.res[:, seen], self.lam[:, seen]
        step = max(1, self._SUM_CHUNK // max(1, m * n))
        for start in range(0, s.shape[1], step):  # chunks of frequencies, all members at once
            sk = s[:, start:start + step]
            with np.errstate(divide="ignore", invalid="ignore"):
                terms = res[:, :, None] / (sk[:, None, :] - lam[:, :, None])
            out[:, start:start + step] = terms.sum(axis=1) + self.d[:, None]
            bound[:, start:start + step] = np.abs(terms).sum(axis=1)
        eps = np.finfo(float).eps
        with np.errstate(invalid="ignore", over="ignore"):
            suspect = ~(eps * self.cond[:, None] * bound <= self._RTOL * np.abs(out))
        if n and np.any(suspect):
            rows, cols = np.nonzero(suspect)
            per = max(1, self._SUM_CHUNK // n)  # (per, n) temporaries: they stay in cache
            for start in range(0, rows.size, per):  # the selected points, batched
                r, k = rows[start:start + per], cols[start:start + per]
                value, trusted = self._shifted(r, s[r, k], res[r], lam[r])
                out[r, k] = value
                r, k = r[~trusted], k[~trusted]
                if r.size:
                    x = self._solve(r, s[r, k])
                    out[r, k] = np.einsum("pn,pn->p", self.c[r], x) + self.d[r]
        return out

    def _shifted(self, r: np.ndarray, s: np.ndarray, res: np.ndarray, lam: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """The shifted modal sums of orders ``1..MAX_SHIFT`` at points ``p`` (members ``r``,
        points ``s``, the members' residues and poles ``(p, n)``): per point the value of the
        lowest order whose rounding bound is below ``_RTOL |P|``, and whether one was."""
        eps = np.finfo(float).eps
        n = self.a.shape[1]
        value = np.zeros(s.shape, complex)
        trusted = np.zeros(s.shape, bool)
        left = np.arange(s.size)  # points not trusted yet
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            terms = res / (s[:, None] - lam)
            ratio = lam / s[:, None]
            poly = self.d[r].astype(complex)
            poly_err = np.zeros(s.shape)
            inv = 1.0 / s
            power = np.ones(s.shape, complex)
            for order in range(1, self.markov.shape[1] + 1):
                power = power * inv
                poly = poly + self.markov[r, order - 1] * power
                poly_err = poly_err + order * n * eps * self.markov_abs[r, order - 1] * np.abs(power)
                terms = terms * ratio
                val = poly + terms.sum(axis=1)
                err = eps * self.cond[r] * np.abs(terms).sum(axis=1) + poly_err
                new = err <= self._RTOL * np.abs(val)
                value[left[new]] = val[new]
                trusted[left[new]] = True
                keep = ~new
                if not keep.any():
                    break
                left, r, inv, power, poly, poly_err = (x[keep] for x in (left, r, inv, power, poly, poly_err))
                terms, ratio = terms[keep], ratio[keep]
        return value, trusted

    @property
    def blocks(self) -> list[np.ndarray]:
        """State index sets of the diagonal blocks of ``A`` in block-triangular order.

        The strongly connected components of the sparsity pattern shared by all members, sorted
        topologically: ``(sI - A) x = B`` is then solved block by block, each block depending
        only on earlier ones.  A dense ``A`` is one block (a plain solve); a modal plant such as
        the actuator's (admittance block driving 2x2 beam-mode blocks) splits into blocks of
        size 1 to 3, so a point costs O(nnz) instead of O(n^3).
        """
        if getattr(self, "_blocks", None) is None:
            self._blocks = _triangular_blocks(self.a)
        return self._blocks

    @property
    def _block_data(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """Per block the output depends on, for all members: its states, the earlier states it
        reads, its diagonal block ``(m, k, k)``, its coupling to those states ``(m, k, c)`` and
        its ``B`` rows (the states of the other blocks stay 0: ``C`` is 0 there)."""
        if getattr(self, "_blocks_data", None) is None:
            pattern = np.any(self.a != 0, axis=0)
            needed = np.any(self.c != 0, axis=0)  # states the output sees, directly or not
            data = []
            for blk in self.blocks[::-1]:  # later blocks first: they name what earlier ones feed
                if not np.any(needed[blk]):
                    continue  # e.g. the actuator current's states for the displacement output
                inside = np.zeros(pattern.shape[0], bool)
                inside[blk] = True
                deps = np.flatnonzero(np.any(pattern[blk], axis=0) & ~inside)
                needed[deps] = True
                data.append((blk, deps, self.a[:, blk[:, None], blk[None, :]],
                             self.a[:, blk[:, None], deps[None, :]], self.b[:, blk]))
            self._blocks_data = data[::-1]
        return self._blocks_data

    def _solve(self, r: np.ndarray, s: np.ndarray) -> np.ndarray:
        """``x = (s_p I - A_{r_p})^-1 B_{r_p}`` for points ``p`` (members ``r``, points ``s``)."""
        x = np.zeros((r.size, self.a.shape[1]), complex)
        for blk, deps, diag_all, coup_all, b_all in self._block_data:
            rhs = b_all[r].astype(complex)
            if deps.size:  # earlier blocks only (the shared pattern's nonzero columns)
                rhs += np.einsum("pkc,pc->pk", coup_all[r], x[:, deps])
            diag = diag_all[r]
            if blk.size == 1:
                with np.errstate(divide="ignore", invalid="ignore"):
                    x[:, blk] = rhs / (s[:, None] - diag[:, :, 0])
            elif blk.size == 2:  # closed form keeps the many 2x2 mode blocks cheap
                m11, m12 = s - diag[:, 0, 0], -diag[:, 0, 1]
                m21, m22 = -diag[:, 1, 0], s - diag[:, 1, 1]
                det = m11 * m22 - m12 * m21
                with np.errstate(divide="ignore", invalid="ignore"):
                    x[:, blk[0]] = (m22 * rhs[:, 0] - m12 * rhs[:, 1]) / det
                    x[:, blk[1]] = (m11 * rhs[:, 1] - m21 * rhs[:, 0]) / det
            else:
                mat = s[:, None, None] * np.eye(blk.size) - diag
                try:
                    x[:, blk] = np.linalg.solve(mat, rhs[:, :, None])[..., 0]
                except np.linalg.LinAlgError:  # s is a pole: report inf, callers raise on it
                    x[:, blk] = np.inf
        return x


def _markov(a: np.ndarray, b: np.ndarray, c: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Markov parameters ``C A^j B`` and their rounding scales ``|C| |A|^j |B|``, ``j < count``,
    of ``a (m, n, n)``, ``b (m, n)``, ``c (m, n)``: each ``(m, count)``."""
    vec, vec_abs, absa = b.astype(float), np.abs(b).astype(float), np.abs(a)
    markov, scale = [np.zeros((a.shape[0], 0))], [np.zeros((a.shape[0], 0))]
    for _ in range(count):
        markov.append(np.einsum("mn,mn->m", c, vec)[:, None])
        scale.append(np.einsum("mn,mn->m", np.abs(c), vec_abs)[:, None])
        vec = np.einsum("mij,mj->mi", a, vec)
        vec_abs = np.einsum("mij,mj->mi", absa, vec_abs)
    return np.concatenate(markov, axis=1), np.concatenate(scale, axis=1)


def _triangular_blocks(a: np.ndarray) -> list[np.ndarray]:
    """Strongly connected components of the shared sparsity of ``a (m, n, n)``, ordered so that
    block ``i`` only needs the solution of blocks before it."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    pattern = np.any(a != 0, axis=0)
    n = pattern.shape[0]
    n_comp, labels = connected_components(csr_matrix(pattern | np.eye(n, dtype=bool)), directed=True,
                                          connection="strong")
    needs = [set() for _ in range(n_comp)]  # component -> components it reads from
    for i, j in zip(*np.nonzero(pattern)):
        if labels[i] != labels[j]:
            needs[labels[i]].add(labels[j])
    order, done = [], set()
    while len(order) < n_comp:  # Kahn's algorithm on the condensation (a DAG)
        ready = [c for c in range(n_comp) if c not in done and needs[c] <= done]
        order.extend(ready)
        done.update(ready)
    return [np.flatnonzero(labels == c) for c in order]
