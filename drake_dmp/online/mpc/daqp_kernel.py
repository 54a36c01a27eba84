"""DAQP kernels of the condensed MPC QP: row scaling, kept models with cold retries, softening.

The condensed formulation (:mod:`drake_dmp.online.mpc.condensed`) solves many small dense
QPs ``min ½ yᵀH y + fᵀy  s.t.  lo ≤ y_b ≤ hi (simple bounds first), lo ≤ A y ≤ hi`` with
DAQP (dual active set, exact). Bounds at ±:data:`~drake_dmp.online.qp.INF_BOUND` are absent.
"""

from __future__ import annotations

import logging
import time
from functools import cache

import daqp
import numpy as np

from drake_dmp.model import checks
from drake_dmp.online.qp import INF_BOUND

logger = logging.getLogger(__name__)


@cache
def daqp_setting_names() -> tuple[str, ...]:
    """The names of DAQP's settings (``daqp.Model().settings``; DAQP ignores other names)."""
    model = daqp.Model()
    H, f = np.eye(1), np.zeros(1)
    model.setup(H, f, np.zeros((0, 1)), np.ones(1), -np.ones(1), np.zeros(1, dtype=np.intc))
    return tuple(model.settings)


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

    @staticmethod
    def checked_settings(settings: dict, tikhonov: float, retry_tikhonov: float) -> dict:
        """DAQP ``settings``, each a known name with a finite real value; else an error.

        Also checks the condensed formulation's own ``tikhonov`` and ``retry_tikhonov``
        (finite, >= 0).

        Raises:
            ValueError: For a name DAQP does not have (DAQP would ignore it silently) or a
                non-finite or negative value.
            TypeError: For a value that is not a real number.
        """
        for name, value in (("tikhonov", tikhonov), ("retry_tikhonov", retry_tikhonov)):
            checks.real_number(f"backend_options[{name!r}]", value, minimum=0.0)
        names = daqp_setting_names()
        for name, value in settings.items():
            if name not in names:
                raise ValueError(
                    f"backend_options: DAQP has no setting {name!r}; its settings are"
                    f" {list(names)} (and tikhonov, retry_tikhonov, fast_kernel of the"
                    " condensed formulation)"
                )
            checks.real_number(f"backend_options[{name!r}]", value)
        return dict(settings)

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
        problem is retried cold (:func:`retry_cold`). A solve counts only if its point meets
        the bounds and rows within :data:`CHECK_TOL` (:func:`violation`), whatever DAQP's
        exitflag (-6 here: "optimal" but off its rows).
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
        n_bounds = len(hi) - A.shape[0]
        if flag in (1, 2) and violation(x, A, hi, lo, n_bounds) <= CHECK_TOL:
            lam = np.asarray(info["lam"])
            ws[key] = np.where(lam > 0, 1, np.where(lam < 0, 3, 0)).astype(np.intc)
            return x, flag, (time.perf_counter() - t0) * 1e3
        if flag in (1, 2):  # "optimal" but off its rows: ill-conditioned, not solved
            logger.debug("DAQP exitflag %d with violation %.2g: retried", flag, violation(
                x, A, hi, lo, n_bounds))  # fmt: skip
            flag = -6
        ws.pop(key, None)  # next time cold
        x = retry_cold(H, f, A, hi, lo, scale, n_bounds=n_bounds, settings=self.settings, dHf=dHf)
        ms = (time.perf_counter() - t0) * 1e3
        return (x, 1, ms) if x is not None else (None, flag, ms)


#: Largest violation (unit-norm rows, simple bounds) of a DAQP solution that is accepted.
CHECK_TOL = 1e-8
#: DAQP's proximal-point regularisation in the robust retry.
RETRY_EPS_PROX = 1e-6


def violation(x, A, hi, lo, n_bounds) -> float:
    """Largest violation of ``lo ≤ x_b ≤ hi`` (simple bounds) and ``lo ≤ A x ≤ hi`` (inf if NaN).

    Bounds at ±INF_BOUND are absent. DAQP's exitflag 1 does not guarantee this: on the
    ill-conditioned problems that need a large λ̃ (Hessian condition ~1e11: 2ν on λ̃
    against the Tikhonov term on the non-unique λ) it returned "optimal" points 1e-4..4e-3
    off their bounds.
    """
    z = np.concatenate([x[:n_bounds], A @ x])
    # absent bounds (±INF_BOUND) can never be the largest violation of a finite z
    v = float(np.maximum(lo - z, z - hi).max(initial=0.0))
    return v if np.isfinite(v) else np.inf


def retry_cold(H, f, A, hi, lo, scale, *, n_bounds, settings, dHf=None):
    """Cold one-shot DAQP solves of a failed problem (see :meth:`DaqpProblem.solve`).

    First the robust solve: the objective scaled by ``1 / max(1, ‖f‖∞)`` and DAQP's
    proximal iterations (``eps_prox`` :data:`RETRY_EPS_PROX`). DAQP's zero and dual
    tolerances are absolute, and with ``|f|`` up to 1e8 and a Hessian condition of 1e11
    it reported feasible problems infeasible (exitflag -1, e.g. |λ̃*| ≈ 1.1e3) or
    "optimal" points off their rows; scaled and proximal it solved every such problem of
    the stress set to 1e-11. Then the older attempts: ``retry_tikhonov`` (``dHf``: the
    change of H and f), unscaled rows, DAQP's default tolerance. A retry counts only if
    its solution meets the rows within :data:`CHECK_TOL` (unit-norm rows) and the
    original (unscaled) rows within 1e-8.
    """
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
    it = settings["iter_limit"]
    s = 1.0 / max(1.0, float(np.max(np.abs(f), initial=0.0)))
    Hr, fr = (H, f) if dHf is None else (H - dHf[0], f - dHf[1])
    attempts = (
        (H * s, f * s, A, lo, hi, {"primal_tol": tol, "eps_prox": RETRY_EPS_PROX}),
        (Hr, fr, A0, lo0, hi0, {"primal_tol": tol}),
        (Hr, fr, A, lo, hi, {"primal_tol": 1e-6}),
        (Hr, fr, A0, lo0, hi0, {"primal_tol": 1e-6}),
    )
    for Hk, fk, Ak, lk, hk, opts in attempts:
        x, _f, flag, _i = daqp.solve(Hk, fk, Ak, hk, lk, sense, iter_limit=it, **opts)
        if flag not in (1, 2) or not np.all(np.isfinite(x)):
            continue
        viol = max(violation(x, A, hi, lo, n_bounds), violation(x, A0, hi0, lo0, n_bounds))
        if viol <= CHECK_TOL:
            logger.debug("DAQP retry solved (%s, violation %.2g)", opts, viol)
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


def row_classes(Hc, Ec, act, qlim):
    """Position bounds (F, P) from the limits and the single-DoF rows; the coupled groups.

    Args:
        Hc: Coupling rows (P, C, F) in shifted coordinates, ``h q + e ≤ 0``.
        Ec: Their offsets (P, C).
        act: Active slots (P, C).
        qlim: Shifted position limits (F, 2), or None.

    Returns:
        ``(qlo, qhi, groups, multi)``: bounds (F, P) (±INF_BOUND: none), the groups of DoF
        joined by active rows with several non-zero components (:func:`dof_components`),
        and the mask (P, C) of those rows.
    """
    P, _C, F = Hc.shape
    qlo = np.full((F, P), -INF_BOUND)
    qhi = np.full((F, P), INF_BOUND)
    if qlim is not None:
        qlo[:] = qlim[:, :1]
        qhi[:] = qlim[:, 1:]
    groups: list[tuple[int, ...]] = []
    multi = np.zeros(act.shape, dtype=bool)
    if act.any():
        nz = (Hc != 0) & act[..., None]  # (P, C, F)
        cnt = nz.sum(axis=-1)
        single = cnt == 1
        if single.any():
            p, c = np.nonzero(single)
            f = np.argmax(nz[p, c], axis=-1)
            h = Hc[p, c, f]
            b = -Ec[p, c] / h  # h q + e ≤ 0
            up = h > 0
            np.minimum.at(qhi, (f[up], p[up]), b[up])
            np.maximum.at(qlo, (f[~up], p[~up]), b[~up])
        multi = cnt > 1
        if multi.any():
            groups = dof_components(F, nz[multi])
    return qlo, qhi, groups, multi
