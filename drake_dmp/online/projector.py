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

import time
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations

import numpy as np
import scipy.sparse as sp

from drake_dmp.compiled import compiled, writable
from drake_dmp.model import checks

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
    H = checks.real_array(name, H, finite=False)  # (the message below names the shape)
    if H.shape != (2, 2) or not np.all(np.isfinite(H)):
        raise ValueError(f"{name} must be a finite (2, 2) matrix; got shape {H.shape}")
    if not np.allclose(H, H.T, rtol=0, atol=1e-12 * max(1.0, np.abs(H).max())):
        raise ValueError(f"{name} must be symmetric; got {H.tolist()}")
    if np.linalg.eigvalsh(H).min() < -1e-12 * max(1.0, np.abs(H).max()):
        raise ValueError(
            f"{name} must be positive semidefinite; got eigenvalues {np.linalg.eigvalsh(H)}"
        )
    return 0.5 * (H + H.T)


_IDENTITY = np.eye(2)
_IDENTITY.setflags(write=False)
_CHECKED: dict[bytes, np.ndarray] = {}  # validated weight matrices by value (a pure cache)


def _checked_weight_matrix(H: np.ndarray) -> np.ndarray:
    """:func:`check_weight_matrix`, remembered for the last few matrices (a pure cache)."""
    H = checks.floats("H", H)
    key = H.tobytes() if H.shape == (2, 2) else None
    out = _CHECKED.get(key) if key is not None else None
    if out is None:
        out = check_weight_matrix(H)
        out.setflags(write=False)
        if key is not None:
            if len(_CHECKED) >= 16:
                _CHECKED.clear()
            _CHECKED[key] = out
    return out


def _check_kappa(kappa: float) -> float:
    kappa = float(kappa)
    if not (np.isfinite(kappa) and kappa >= 0):
        raise ValueError(f"kappa must be a finite number >= 0; got {kappa}")
    return kappa


def _as_problem(x: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    x, R = checks.floats("x", x), checks.floats("R", R)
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
def _support_table(n_demos: int) -> np.ndarray:
    """Every support of :func:`_supports` in its order as rows ``(i, j, last)`` (-1: unused)."""
    padded = {1: lambda s: [-1, -1, s[0]], 2: lambda s: [s[0], -1, s[1]], 3: list}
    rows = [padded[S.shape[1]](sup) for S in _supports(n_demos) for sup in S.tolist()]
    table = np.array(rows, dtype=np.int64).reshape(-1, 3)
    table.setflags(write=False)
    return table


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

    Runs the compiled kernel (:func:`support_kernel`, numba) when numba is available and
    :func:`project_numpy` otherwise; both give the same result to rounding.

    Args:
        x: States (F, 2), or (2,) for one DoF.
        R: Reference states (F, D, 2), or (D, 2) for one DoF.
        H: Weight matrix (2, 2), symmetric PSD (default identity).
        kappa: Weight κ ≥ 0 of the distance term.

    Returns:
        The solution; for one-DoF input the arrays keep a leading axis of length 1.
    """
    return project_timed(x, R, H=H, kappa=kappa)[0]


def project_timed(
    x: np.ndarray, R: np.ndarray, *, H: np.ndarray | None = None, kappa: float = 0.0
) -> tuple[ProjectionResult, tuple[float, float, float]]:
    """:func:`project` and the wall time of its sections ``(setup, solve, unpack)`` in ms.

    Setup: argument checks and output arrays; solve: the kernel (the whole computation on
    the numpy path); unpack: the result.
    """
    t0 = time.perf_counter()
    kernel = compiled(support_kernel)
    if kernel is None:
        out = project_numpy(x, R, H=H, kappa=kappa)
        return out, (0.0, (time.perf_counter() - t0) * 1e3, 0.0)
    H = _IDENTITY if H is None else _checked_weight_matrix(H)
    kappa = float(kappa)
    if not (kappa >= 0 and kappa < np.inf):  # NaN fails too
        _check_kappa(kappa)  # raises the error naming the argument
    x, R = writable(checks.floats("x", x)), writable(checks.floats("R", R))
    if x.ndim == 1:
        x, R = x[None], R[None]
    if not (
        x.ndim == 2 and x.shape[1] == 2 and R.ndim == 3 and R.shape[0] == x.shape[0]
        and R.shape[2] == 2 and R.shape[1] >= 1
    ):  # fmt: skip
        _as_problem(x, R)  # raises the error naming the argument
    F, D = R.shape[0], R.shape[1]
    lam, dist = np.empty((F, D)), np.empty((F, D))
    residual, obj = np.empty((F, 2)), np.empty(F)
    t1 = time.perf_counter()
    finite = kernel(x, R, H, kappa, _support_table(D), lam, obj, residual, dist)
    t2 = time.perf_counter()
    if not finite:
        raise ValueError("x and R must be finite")
    result = ProjectionResult(lam, residual, obj, dist)
    t3 = time.perf_counter()
    return result, ((t1 - t0) * 1e3, (t2 - t1) * 1e3, (t3 - t2) * 1e3)


def warm_up() -> None:
    """Compile (or load) the projector's kernel now rather than in a first simulation step."""
    project(np.zeros((1, 2)), np.zeros((1, 2, 2)))


def project_numpy(
    x: np.ndarray, R: np.ndarray, *, H: np.ndarray | None = None, kappa: float = 0.0
) -> ProjectionResult:
    """:func:`project` vectorised with numpy over the DoF and the supports (no numba)."""
    H = check_weight_matrix(H)
    kappa = _check_kappa(kappa)
    x, R, _ = _as_problem(x, R)
    F, D, _ = R.shape
    dist = np.linalg.norm(x[:, None, :] - R, axis=-1)  # (F, D)
    # degeneracy threshold relative to the data's own scale (none floored at 1: a motion
    # in micrometres blended as the same motion in millimetres, DEFAULT_KAPPA scaled)
    big = max(float(np.abs(R).max()), float(np.abs(x).max()))
    hmax = float(np.abs(H).max())
    tiny = 1e-13 * (big if big > 0 else 1.0) ** 2 * (hmax if hmax > 0 else 1.0)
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


def support_kernel(x, R, H, kappa, supports, lam, obj, residual, dist):
    """Support enumeration of :func:`project` as loops (numba-compilable); False if not finite.

    The same arithmetic as :func:`project_numpy`, DoF by DoF and support by support in the
    order of :func:`_supports` (a strictly better candidate replaces the best one), writing
    λ (F, D), the objective (F,), the residual (F, 2) and the distances (F, D) in place.
    """
    F, D = R.shape[0], R.shape[1]
    big = 0.0
    for f in range(F):
        for i in range(2):
            v = x[f, i]
            if not np.isfinite(v):
                return False
            big = max(big, abs(v))
            for d in range(D):
                v = R[f, d, i]
                if not np.isfinite(v):
                    return False
                big = max(big, abs(v))
    big = big if big > 0 else 1.0
    hmax = max(abs(H[0, 0]), abs(H[0, 1]), abs(H[1, 0]), abs(H[1, 1]))
    tiny = 1e-13 * big * big * (hmax if hmax > 0 else 1.0)
    h00, h01, h10, h11 = H[0, 0], H[0, 1], H[1, 0], H[1, 1]
    kl = np.empty(D)
    for f in range(F):
        x0, x1 = x[f, 0], x[f, 1]
        for d in range(D):
            a, b = x0 - R[f, d, 0], x1 - R[f, d, 1]
            dist[f, d] = np.sqrt(a * a + b * b)
            kl[d] = kappa * dist[f, d]
        best = np.inf
        b0 = b1 = b2 = -1
        w0 = w1 = w2 = 0.0
        for n in range(supports.shape[0]):
            i, j, last = supports[n, 0], supports[n, 1], supports[n, 2]
            m = 1 if i < 0 else (2 if j < 0 else 3)
            rl0, rl1 = R[f, last, 0], R[f, last, 1]
            wa, wb = x0 - rl0, x1 - rl1
            l0 = l1 = 0.0
            ok = True
            if m == 1:
                l2 = 1.0
            elif m == 2:
                m0, m1 = R[f, i, 0] - rl0, R[f, i, 1] - rl1
                p0, p1 = m0 * h00 + m1 * h10, m0 * h01 + m1 * h11
                q = p0 * m0 + p1 * m1
                bb = (p0 * wa + p1 * wb) - 0.5 * (kl[i] - kl[last])
                ok = q > tiny
                t0 = bb / q if ok else bb
                l0, l2 = t0, 1.0 - t0
            else:
                m00, m01 = R[f, i, 0] - rl0, R[f, i, 1] - rl1
                m10, m11 = R[f, j, 0] - rl0, R[f, j, 1] - rl1
                p00, p01 = m00 * h00 + m01 * h10, m00 * h01 + m01 * h11
                p10, p11 = m10 * h00 + m11 * h10, m10 * h01 + m11 * h11
                q00, q01 = p00 * m00 + p01 * m01, p00 * m10 + p01 * m11
                q10, q11 = p10 * m00 + p11 * m01, p10 * m10 + p11 * m11
                c0 = (p00 * wa + p01 * wb) - 0.5 * (kl[i] - kl[last])
                c1 = (p10 * wa + p11 * wb) - 0.5 * (kl[j] - kl[last])
                det = q00 * q11 - q01 * q10
                tr = q00 + q11
                ok = det > tiny * max(tr, tiny)
                dd = det if ok else 1.0
                l0 = (q11 * c0 - q01 * c1) / dd
                l1 = (q00 * c1 - q10 * c0) / dd
                l2 = 1.0 - (l0 + l1)
            if m > 1:
                ok = ok and l0 >= -_FEAS_TOL and l2 >= -_FEAS_TOL
                ok = ok and (m == 2 or l1 >= -_FEAS_TOL)
                if not ok:
                    continue
                l0, l1, l2 = max(l0, 0.0), max(l1, 0.0), max(l2, 0.0)
                s = max((l0 + l1) + l2 if m == 3 else l0 + l2, 1e-300)
                l0, l1, l2 = l0 / s, l1 / s, l2 / s
            # exact objective of the (clipped, renormalised) candidate
            r0, r1 = x0 - l2 * rl0, x1 - l2 * rl1
            o = l2 * kl[last]
            if m > 1:
                r0 -= l0 * R[f, i, 0]
                r1 -= l0 * R[f, i, 1]
                o += l0 * kl[i]
            if m > 2:
                r0 -= l1 * R[f, j, 0]
                r1 -= l1 * R[f, j, 1]
                o += l1 * kl[j]
            o += r0 * (h00 * r0 + h01 * r1) + r1 * (h10 * r0 + h11 * r1)
            if o < best:
                best = o
                b0, b1, b2 = i, j, last
                w0, w1, w2 = l0, l1, l2
        for d in range(D):
            lam[f, d] = 0.0
        if b0 >= 0:
            lam[f, b0] = w0
        if b1 >= 0:
            lam[f, b1] = w1
        lam[f, b2] = w2
        obj[f] = best
        r0, r1 = x0, x1
        for d in range(D):
            r0 -= lam[f, d] * R[f, d, 0]
            r1 -= lam[f, d] * R[f, d, 1]
        residual[f, 0], residual[f, 1] = r0, r1
    return True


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
