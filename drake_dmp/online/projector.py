"""The projector QP (10): the state projected onto the convex hull of the reference states.

For one DoF with state ``x`` (2,) and reference states ``R = [x_1 … x_D]`` (2, D), the
weights λ (D,) solve

    minimise  ‖x - R λ‖²_H + κ lᵀλ   subject to  1ᵀλ = 1,  λ ≥ 0,

with ``l_d = ‖x - x_d‖₂`` and ``H`` (2, 2) symmetric positive semidefinite. The F DoF are
independent problems, solved together.

Exact solver (:func:`project`): the residual lives in the plane, so the optimal point
``y = H^½ R λ`` is unique and the optimal weights form the optimal face of an LP with three
equality rows (``1ᵀλ = 1``, ``H^½ R λ = y``); one of its vertices has at most three
non-zero weights, and on that support the equality-constrained QP has a unique solution.
Enumerating every support of size 1, 2 and 3, solving its KKT system and keeping the best
feasible candidate is therefore exact (no tolerances, no iterations), and it is
vectorised over the F DoF and all supports: ``D + C(D,2) + C(D,3)`` small solves per DoF
(14 for D = 4, 41 for D = 6). :func:`project_qp` solves the same problem with a backend
of :mod:`drake_dmp.online.qp`, as the reference path and for tests.

Array conventions follow :mod:`drake_dmp.online.references`: ``x`` (F, 2), ``R`` (F, D, 2).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations

import numpy as np
import scipy.sparse as sp

_FEAS_TOL = 1e-10  # relative tolerance on negative candidate weights


#: Default κ of the distance term (the paper's Table 3); the one home of this default.
DEFAULT_KAPPA = 1e-6


@dataclass(frozen=True)
class ProjectionResult:
    """Solution of (10) for F DoF.

    Attributes:
        weights: λ (F, D), on the simplex.
        residual: Δx = x - R λ (F, 2) (9).
        objective: ‖Δx‖²_H + κ lᵀλ per DoF (F,).
        distances: l (F, D), ``‖x - x_d‖₂``.
    """

    weights: np.ndarray
    residual: np.ndarray
    objective: np.ndarray
    distances: np.ndarray


def check_weight_matrix(H: np.ndarray | None, name: str = "H") -> np.ndarray:
    """Validate a (2, 2) symmetric PSD weight matrix; ``None`` gives the identity."""
    if H is None:
        return np.eye(2)
    H = np.asarray(H, dtype=float)
    if H.shape != (2, 2) or not np.all(np.isfinite(H)):
        raise ValueError(f"{name} must be a finite (2, 2) matrix; got shape {H.shape}")
    if not np.allclose(H, H.T, rtol=0, atol=1e-12 * max(1.0, np.abs(H).max())):
        raise ValueError(f"{name} must be symmetric; got {H.tolist()}")
    if np.linalg.eigvalsh(H).min() < -1e-12 * max(1.0, np.abs(H).max()):
        raise ValueError(
            f"{name} must be positive semidefinite; got eigenvalues {np.linalg.eigvalsh(H)}"
        )
    return 0.5 * (H + H.T)


def _check_kappa(kappa: float) -> float:
    kappa = float(kappa)
    if not (np.isfinite(kappa) and kappa >= 0):
        raise ValueError(f"kappa must be a finite number >= 0; got {kappa}")
    return kappa


def _as_problem(x: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    x = np.asarray(x, dtype=float)
    R = np.asarray(R, dtype=float)
    single = x.ndim == 1
    if single:
        x, R = x[None], R[None]
    if x.ndim != 2 or x.shape[1] != 2:
        raise ValueError(f"x must have shape (F, 2) or (2,); got {x.shape}")
    if R.ndim != 3 or R.shape[0] != x.shape[0] or R.shape[2] != 2 or R.shape[1] < 1:
        raise ValueError(
            f"R must have shape (F, D, 2) = ({x.shape[0]}, D, 2) (or (D, 2) for one DoF); "
            f"got {R.shape if not single else R.shape[1:]}"
        )
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(R))):
        raise ValueError("x and R must be finite")
    return x, R, single


@lru_cache(maxsize=64)
def _supports(n_demos: int) -> tuple[np.ndarray, ...]:
    return tuple(
        np.array(list(combinations(range(n_demos), m)), dtype=int).reshape(-1, m)
        for m in range(1, min(3, n_demos) + 1)
    )


def project(
    x: np.ndarray, R: np.ndarray, *, H: np.ndarray | None = None, kappa: float = 0.0
) -> ProjectionResult:
    """Solve (10) exactly for every DoF by support enumeration (see the module docstring).

    Args:
        x: States (F, 2), or (2,) for one DoF.
        R: Reference states (F, D, 2), or (D, 2) for one DoF.
        H: Weight matrix (2, 2), symmetric PSD (default identity).
        kappa: Weight κ ≥ 0 of the distance term.

    Returns:
        The solution; for one-DoF input the arrays keep a leading axis of length 1.
    """
    H = check_weight_matrix(H)
    kappa = _check_kappa(kappa)
    x, R, _ = _as_problem(x, R)
    F, D, _ = R.shape
    dist = np.linalg.norm(x[:, None, :] - R, axis=-1)  # (F, D)
    scale2 = max(1.0, float(np.abs(R).max()), float(np.abs(x).max())) ** 2
    tiny = 1e-13 * scale2 * max(1.0, float(np.abs(H).max()))
    kl = kappa * dist
    best_obj = np.full(F, np.inf)
    best_lam = np.zeros((F, D))
    rows = np.arange(F)
    for S in _supports(D):
        m = S.shape[1]
        RS = R[:, S, :]  # (F, n_sup, m, 2)
        lS = kl[:, S]  # (F, n_sup, m)
        w = x[:, None, :] - RS[:, :, -1, :]  # x - r_last, (F, n_sup, 2)
        if m == 1:
            lam = np.ones(RS.shape[:3])
            ok = np.ones(lam.shape[:2], dtype=bool)
        else:
            # λ = (t_1 .. t_{m-1}, 1 - Σt), y = r_last + M t: min ‖w - M t‖²_H + dlᵀt
            M = RS[:, :, :-1, :] - RS[:, :, -1:, :]  # (F, n_sup, m-1, 2): rows δ_j
            dl = lS[..., :-1] - lS[..., -1:]
            MH = M @ H  # (F, n_sup, m-1, 2)
            Q = np.einsum("fsji,fski->fsjk", MH, M)  # MᵀHM, (m-1, m-1)
            b = np.einsum("fsji,fsi->fsj", MH, w) - 0.5 * dl
            if m == 2:
                det = Q[..., 0, 0]
                ok = det > tiny
                t = (b[..., 0] / np.where(ok, det, 1.0))[..., None]
            else:
                det = Q[..., 0, 0] * Q[..., 1, 1] - Q[..., 0, 1] * Q[..., 1, 0]
                tr = Q[..., 0, 0] + Q[..., 1, 1]
                ok = det > tiny * np.maximum(tr, tiny)
                dd = np.where(ok, det, 1.0)
                t = np.stack(
                    [
                        (Q[..., 1, 1] * b[..., 0] - Q[..., 0, 1] * b[..., 1]) / dd,
                        (Q[..., 0, 0] * b[..., 1] - Q[..., 1, 0] * b[..., 0]) / dd,
                    ],
                    axis=-1,
                )
            lam = np.concatenate([t, 1.0 - t.sum(axis=-1, keepdims=True)], axis=-1)
            ok &= np.all(lam >= -_FEAS_TOL, axis=-1)
            lam = np.clip(lam, 0.0, None)
            lam /= np.maximum(lam.sum(axis=-1, keepdims=True), 1e-300)
        # exact objective of every (clipped, renormalised) candidate
        res = x[:, None, :] - np.einsum("fsm,fsmi->fsi", lam, RS)
        obj = np.einsum("fsi,ij,fsj->fs", res, H, res) + np.einsum("fsm,fsm->fs", lam, lS)
        obj = np.where(ok, obj, np.inf)
        j = np.argmin(obj, axis=1)
        oj = obj[rows, j]
        better = oj < best_obj
        if np.any(better):
            fb = rows[better]
            best_obj[fb] = oj[better]
            best_lam[fb] = 0.0
            best_lam[fb[:, None], S[j[better]]] = lam[fb, j[better]]
    residual = x - np.einsum("fd,fdi->fi", best_lam, R)
    return ProjectionResult(best_lam, residual, best_obj, dist)


def projection_qp(
    x: np.ndarray, R: np.ndarray, *, H: np.ndarray | None = None, kappa: float = 0.0
) -> tuple[sp.csc_matrix, np.ndarray, sp.csc_matrix, np.ndarray, np.ndarray]:
    """The F problems (10) as one block-diagonal QP ``½zᵀPz + qᵀz, l ≤ Az ≤ u``, z = vec(λ).

    Returns:
        ``(P, q, A, l, u)`` in the convention of :mod:`drake_dmp.online.qp` (P upper triangle).
    """
    H = check_weight_matrix(H)
    kappa = _check_kappa(kappa)
    x, R, _ = _as_problem(x, R)
    F, D, _ = R.shape
    HR = R @ H
    G = np.einsum("fdi,fei->fde", HR, R)
    g = np.einsum("fdi,fi->fd", HR, x)
    dist = np.linalg.norm(x[:, None, :] - R, axis=-1)
    P = sp.triu(sp.block_diag([2.0 * G[f] for f in range(F)]), format="csc")
    q = (kappa * dist - 2.0 * g).ravel()
    A = sp.vstack([sp.kron(sp.eye(F), np.ones((1, D))), sp.eye(F * D)], format="csc")
    lo = np.r_[np.ones(F), np.zeros(F * D)]
    hi = np.r_[np.ones(F), np.full(F * D, np.inf)]
    return P, q, A, lo, hi


def project_qp(
    x: np.ndarray,
    R: np.ndarray,
    *,
    H: np.ndarray | None = None,
    kappa: float = 0.0,
    backend: str = "clarabel",
) -> ProjectionResult:
    """Solve (10) with a :mod:`~drake_dmp.online.qp` backend (reference; new workspace per call).

    Raises:
        RuntimeError: If the backend does not report success.
    """
    from drake_dmp.online.qp import make_qp_solver

    x2, R2, _ = _as_problem(x, R)
    F, D, _ = R2.shape
    solver = make_qp_solver(backend)
    solver.setup(*projection_qp(x2, R2, H=H, kappa=kappa))
    res = solver.solve()
    if not res.ok:
        raise RuntimeError(f"projection QP with backend {backend!r} failed: {res.raw_status}")
    lam = res.x.reshape(F, D)
    Hm = check_weight_matrix(H)
    residual = x2 - np.einsum("fd,fdi->fi", lam, R2)
    dist = np.linalg.norm(x2[:, None, :] - R2, axis=-1)
    obj = np.einsum("fi,ij,fj->f", residual, Hm, residual) + float(kappa) * np.sum(
        lam * dist, axis=1
    )
    return ProjectionResult(lam, residual, obj, dist)
