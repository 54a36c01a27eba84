"""DAQP kernels of the condensed MPC QP: row scaling, kept models with cold retries, softening.

The condensed formulation (:mod:`drake_dmp.online.mpc.condensed`) solves many small dense
QPs ``min ½ yᵀH y + fᵀy  s.t.  lo ≤ y_b ≤ hi (simple bounds first), lo ≤ A y ≤ hi`` with
DAQP (dual active set, exact). Bounds at ±:data:`~drake_dmp.online.qp.INF_BOUND` are absent.
"""

from __future__ import annotations

import logging
import time

import daqp
import numpy as np

from drake_dmp.online.qp import INF_BOUND

logger = logging.getLogger(__name__)


def normalise_rows(A, lo, hi, n_bounds):
    """Scale the general rows ``lo ≤ A y ≤ hi`` to unit norm (batched over leading axes).

    The position rows carry B̄-sized coefficients (1e-5): unscaled, DAQP reported feasible
    problems that need a large λ̃ as infeasible (exitflag -1, seen in closed-loop grasps).
    Bounds at ±INF_BOUND stay there; ``lo``/``hi`` hold the ``n_bounds`` simple bounds first
    (scaled in place). Returns the scaled A and the row scales.
    """
    norm = np.sqrt(np.einsum("...ij,...ij->...i", A, A))
    sc = np.where(norm > 0, 1.0 / np.where(norm > 0, norm, 1.0), 1.0)
    A = A * sc[..., None]
    for b in (lo, hi):
        g = b[..., n_bounds:]
        g[...] = np.where(np.abs(g) >= INF_BOUND, g, g * sc)
    return A, sc


class DaqpProblem:
    """One kept ``daqp.Model`` for a fixed group of DoF, with the last data it was given."""

    def __init__(self, dofs: tuple[int, ...], settings: dict) -> None:
        self.dofs = dofs
        self.settings = settings
        self.model = None
        self.H = self.A = None  # last matrices passed (skip unchanged refactorisations)

    def solve(
        self, key, ws, H, f, A, hi, lo, *, new_H=None, new_A=None,
        scale=None, dHf=None,
    ):  # fmt: skip
        """Set up or update the kept model and solve: ``(y or None, flag, ms)``.

        The solve starts from the working set ``ws[key]`` (cold when absent) and leaves the
        new one there (from the signs of the multipliers; cold after a failure), so the
        result depends on the data and ``ws`` only, never on what the kept model saw
        before (it is passed explicitly, which overrides DAQP's own warm start).
        ``new_H``/``new_A``: whether H/A differ from the last ones given to this model
        (None: compare); unchanged ones keep their factorisation. ``scale``: the row
        scales of :func:`normalise_rows`. When the solve fails (DAQP can cycle or report
        infeasible on the feasible but badly scaled problems that need a large λ̃), the
        problem is retried cold with ``retry_tikhonov`` (``dHf``: the change of H and f),
        with the unscaled rows and then with DAQP's default tolerance; a retry counts only
        if its solution meets the original rows within 1e-8 (absolute) and λ ≥ -1e-7.
        """
        t0 = time.perf_counter()
        sense = ws.get(key)
        if sense is None or len(sense) != len(hi):
            sense = np.zeros(len(hi), dtype=np.intc)
        if self.model is None:
            self.model = daqp.Model()
            self.model.setup(H, f, A, hi, lo, sense)
            st = self.model.settings
            st.update(self.settings)
            self.model.settings = st
            self.H, self.A = H, A
        else:
            kw = {"f": f, "bupper": hi, "blower": lo, "sense": sense}
            if new_H is None:
                new_H = not np.array_equal(H, self.H)
            if new_A is None:
                new_A = not np.array_equal(A, self.A)
            if new_H:
                kw["H"] = self.H = H
            if new_A:
                kw["A"] = self.A = A
            self.model.update(**kw)
        x, _fval, flag, info = self.model.solve()
        if flag in (1, 2) and np.isfinite(x).all():
            lam = np.asarray(info["lam"])
            ws[key] = np.where(lam > 0, 1, np.where(lam < 0, 3, 0)).astype(np.intc)
            return x, flag, (time.perf_counter() - t0) * 1e3
        ws.pop(key, None)  # next time cold
        if dHf is not None:
            H, f = H - dHf[0], f - dHf[1]
        x = retry_cold(
            H, f, A, hi, lo, scale, n_bounds=len(hi) - A.shape[0], settings=self.settings
        )
        ms = (time.perf_counter() - t0) * 1e3
        return (x, 1, ms) if x is not None else (None, flag, ms)


def retry_cold(H, f, A, hi, lo, scale, *, n_bounds, settings):
    """Cold one-shot DAQP solves of a failed problem (see :meth:`DaqpProblem.solve`)."""
    if scale is None:
        scale = np.ones(A.shape[0])
    gl, gh = lo[n_bounds:], hi[n_bounds:]
    big = (np.abs(gl) >= INF_BOUND, np.abs(gh) >= INF_BOUND)
    A0 = A / scale[:, None]
    lo0, hi0 = lo.copy(), hi.copy()
    lo0[n_bounds:] = np.where(big[0], gl, gl / scale)
    hi0[n_bounds:] = np.where(big[1], gh, gh / scale)
    sense = np.zeros(len(hi), dtype=np.intc)
    tol = settings["primal_tol"]
    for Ak, lk, hk, ptol in ((A0, lo0, hi0, tol), (A, lo, hi, 1e-6), (A0, lo0, hi0, 1e-6)):
        x, _f, flag, _i = daqp.solve(
            H, f, Ak, hk, lk, sense, primal_tol=ptol, iter_limit=settings["iter_limit"]
        )
        if flag not in (1, 2) or not np.all(np.isfinite(x)):
            continue
        v = A0 @ x
        viol = max(
            float(np.max(np.where(big[0], 0.0, lo0[n_bounds:] - v), initial=0.0)),
            float(np.max(np.where(big[1], 0.0, v - hi0[n_bounds:]), initial=0.0)),
        )
        if viol <= 1e-8 and np.min(x[:n_bounds], initial=0.0) >= -1e-7:
            logger.debug("DAQP retry solved (primal_tol %g, violation %.2g)", ptol, viol)
            return np.asarray(x, dtype=float)
    return None


def soften_rows(H, f, A, lo, hi, n_bounds, soft, penalty):
    """Soften the rows ``soft`` of ``lo ≤ A y ≤ hi`` (after ``n_bounds`` simple bounds).

    Each finite side of a softened row becomes its own one-sided row with a free slack
    ``t``: ``a y + t ≤ hi`` (or ``≥ lo``), cost ``penalty/2 t²``. Rows are scaled to unit
    norm (as in the hard QP) with the slack rescaled along, so the slack's coefficient is
    1 and its cost ``penalty/2 (t'/sc)²``. Returns the data ``(H, f, A, lo, hi)``.
    """
    gl, gh = lo[n_bounds:], hi[n_bounds:]
    keep = ~soft
    up = soft & (gh < INF_BOUND)
    dn = soft & (gl > -INF_BOUND)
    n_up, n_dn = int(up.sum()), int(dn.sum())
    ns = n_up + n_dn
    A2 = np.concatenate([A[keep], A[up], A[dn]])
    lo2 = np.concatenate([lo[:n_bounds], gl[keep], np.full(n_up, -INF_BOUND), gl[dn]])
    hi2 = np.concatenate([hi[:n_bounds], gh[keep], gh[up], np.full(n_dn, INF_BOUND)])
    A2, sc = normalise_rows(A2, lo2, hi2, n_bounds)
    n, nk = A.shape[1], int(keep.sum())
    A3 = np.zeros((A2.shape[0], n + ns))
    A3[:, :n] = A2
    A3[nk + np.arange(ns), n + np.arange(ns)] = 1.0
    H3 = np.zeros((n + ns, n + ns))
    H3[:n, :n] = H
    H3[n + np.arange(ns), n + np.arange(ns)] = penalty / sc[nk:] ** 2
    return H3, np.concatenate([f, np.zeros(ns)]), A3, lo2, hi2


def dof_components(F: int, rows: np.ndarray) -> list[tuple[int, ...]]:
    """Connected components (size ≥ 2) of the DoF joined by rows (R, F) of a nonzero mask."""
    parent = list(range(F))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for r in rows:
        dofs = np.flatnonzero(r)
        a = root(int(dofs[0]))
        for d in dofs[1:]:
            b = root(int(d))
            if b != a:
                parent[b] = a
    comp: dict[int, list[int]] = {}
    for i in range(F):
        comp.setdefault(root(i), []).append(i)
    return sorted(tuple(c) for c in comp.values() if len(c) > 1)
