"""Polish an approximate solution of a convex QP to an exact active-set one, and certify it.

The QP is ``min ½zᵀQz + bᵀz`` subject to ``S z = s`` and ``G z ≤ h`` (Q positive
semi-definite). :func:`polish` takes an approximate solution (an interior-point one),
guesses the active set ``W`` (rows within ``activity`` of their bound) and solves the
equality-constrained KKT system

    [Q  Cᵀ] [z]   [-b]        C = [S; G_W],  d = [s; h_W]
    [C  0 ] [ν] = [ d]

(by LU, or by the pseudo-inverse when a singular Q makes it singular; dependent active
rows are left out of W); a row of ``W`` with a negative multiplier leaves it, a violated
row outside ``W`` enters (a primal-dual active-set step; after ``block`` steps, or a
cycle, one change per step, and after a cycle of those the multipliers in double-double),
until the point is primal and dual feasible or ``max_iter`` steps are spent. The last KKT
solution is then refined in double-double arithmetic (the point held as ``hi + lo``,
residuals by compensated dot products, Ogita-Rump-Oishi "Dot2"): the interior point's λ̃
is good to ~1e-4 on the problems with J ~ 1e10, a double-precision KKT solve to the
residual ε·|terms| (multipliers up to 1e8 there), the
refined one to ~ε² |terms|.

The certificate (:class:`Certificate`) bounds the distance to the optimum along the
coordinates in which the objective is strongly convex: if ``Q ⪰ 2m·diag(1 on the
coordinates K)`` and the other coordinates lie in a set of diameter ``c`` (both given by
the caller), then for the optimum z* (any one: its K coordinates are unique)

    m ‖z_K - z*_K‖² ≤ -δ + ‖r_⊥‖ c + ‖r_K‖ ‖z_K - z*_K‖,

with ``r = Qz + b + Sᵀy + G_Wᵀμ₊`` the stationarity residual at the multipliers clipped to
``μ₊ = max(μ, 0)`` (inflated by a bound on its rounding error) and ``δ = yᵀ(Sz - s) +
μ₊ᵀ(G_W z - h_W)``; so ``‖z_K - z*_K‖ ≤ t`` for the positive root t, and ``½zᵀQz + bᵀz`` is
above its minimum by at most ``-δ + ‖r_⊥‖ c + ‖r_K‖ t``. (Weak duality: z* is feasible
and μ₊ ≥ 0, so the Lagrangian at z* is at most the objective there, and at z it is a
convex quadratic with gradient r.) This assumes z feasible; its largest violation is
reported (``violation``) and is required to be at most ``feasibility``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

EPS = np.finfo(float).eps
_SPLIT = 134217729.0  # 2^27 + 1 (Veltkamp)


def _two_sum(a, b):
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


def _two_prod(a, b):
    p = a * b
    ca, cb = _SPLIT * a, _SPLIT * b
    ah, bh = ca - (ca - a), cb - (cb - b)
    al, bl = a - ah, b - bh
    return p, al * bl - (((p - ah * bh) - al * bh) - ah * bl)


def dot2(M: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``M @ v`` by error-free products and a pairwise error-free summation, with its bound.

    Every product is split exactly into ``p + e`` (Dekker) and the products are summed in
    pairs by error-free additions (Knuth), level by level; only the captured errors are
    summed plainly. Returns ``(value, bound)``: the rows' dot products (as accurate as in
    twice the working precision, then rounded) and ``|value - exact| ≤ bound`` per row
    (``2ε|value| + 2γ_n² Σ|M_ij v_j|``, γ_n = nε/(1 - nε), the Dot2 bound, which holds
    a fortiori for the pairwise order).
    """
    P, E = _two_prod(M, v[None, :])
    err = E.sum(axis=1)
    while P.shape[1] > 1:
        if P.shape[1] % 2:
            P = np.hstack([P, np.zeros((P.shape[0], 1))])
        P, e = _two_sum(P[:, 0::2], P[:, 1::2])
        err += e.sum(axis=1)
    out = P[:, 0] + err
    n = M.shape[1]
    gamma = n * EPS / (1.0 - n * EPS)
    return out, 2.0 * EPS * np.abs(out) + 2.0 * gamma**2 * (np.abs(M) @ np.abs(v))


@dataclass(frozen=True)
class Certificate:
    """What :func:`polish` proved about its point.

    Attributes:
        certified: Primal feasible within ``feasibility``, dual feasible within ``accept``.
        z: The polished point (rounded to double; its rounding is in the bounds).
        iterations: Active-set steps taken.
        violation: Largest ``G z - h`` (≥ 0) and ``|S z - s|``.
        min_multiplier: Most negative multiplier of an active row (before clipping).
        strong_bound: Bound t on ``‖z_K - z*_K‖`` (module docstring), inf when not certified.
        objective_bound: Bound on ``½zᵀQz + bᵀz`` minus its minimum, inf when not certified.
        n_active: Rows of G in the final active set.
    """

    certified: bool
    z: np.ndarray
    iterations: int
    violation: float
    min_multiplier: float
    strong_bound: float
    objective_bound: float
    n_active: int


def _inverse(K):
    """``x ↦ K⁻¹ x`` by LU, or by the pseudo-inverse when K is singular (a singular Q)."""
    import scipy.linalg as sl

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            lu = sl.lu_factor(K, check_finite=False)
        return lambda x: sl.lu_solve(lu, x, check_finite=False)
    except (sl.LinAlgError, sl.LinAlgWarning, ValueError):
        Kp = np.linalg.pinv(K, rcond=1e-14)
        return lambda x: Kp @ x


def dot2_hilo(M, hi, lo):
    """``M (hi + lo)`` (lo ≪ hi): Dot2 on hi, plain on lo; ``(value, bound)``."""
    value, bound = dot2(M, hi)
    return value + M @ lo, bound + 2.0 * M.shape[1] * EPS * (np.abs(M) @ np.abs(lo))


def _refine(K, rhs, inv, steps=4, exact=True):
    """``K x = rhs`` refined from ``x = inv(rhs)``: ``(hi, lo)``, in double-double if exact."""
    hi, lo = inv(rhs), np.zeros(len(rhs))
    M = np.hstack([rhs[:, None], K])
    for _ in range(steps):
        if exact:
            r = dot2_hilo(M, np.concatenate([[-1.0], hi]), np.concatenate([[0.0], lo]))[0]
        else:
            r = K @ hi - rhs
        hi, lo = _two_sum(hi, lo - inv(r))
    return hi, lo


def _independent(S, G, rows, tol=1e-9):
    """The rows (in order) of G linearly independent of S and of the rows kept before."""
    basis = np.linalg.qr(S.T)[0] if len(S) else np.zeros((G.shape[1], 0))
    keep = []
    for i in rows:
        v = G[i] - basis @ (basis.T @ G[i])
        v -= basis @ (basis.T @ v)  # twice is enough (Kahan)
        nv = float(np.linalg.norm(v))
        if nv > tol:
            keep.append(i)
            basis = np.column_stack([basis, v / nv])
    return np.array(keep, dtype=np.intp)


def polish(
    Q: np.ndarray,
    b: np.ndarray,
    S: np.ndarray,
    s: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
    z0: np.ndarray,
    *,
    strong: np.ndarray,
    strong_modulus: float,
    other_diameter: float,
    activity: float = 1e-6,
    feasibility: float = 1e-11,
    dual: float = 1e-13,
    max_iter: int = 200,
    block: int = 20,
    accept: float = 1e-10,
) -> Certificate:
    """Polish ``z0`` to a KKT point of the QP (module docstring) and certify it.

    Args:
        Q: Objective Hessian (n, n), symmetric PSD.
        b: Objective gradient at 0 (n,).
        S: Equality rows (ne, n).
        s: Their right-hand sides.
        G: Inequality rows ``G z ≤ h`` (unit norm, so that tolerances are distances).
        h: Their bounds.
        z0: Approximate solution (n,).
        strong: Boolean mask (n,) of the coordinates K with ``Q ⪰ 2m diag(K)``.
        strong_modulus: That m.
        other_diameter: Diameter c of the feasible set along the other coordinates.
        activity: Rows with ``h - G z0 ≤ activity`` start active.
        feasibility: Largest violation of a row accepted as feasible.
        dual: A multiplier below ``-dual max(1, max |μ|)`` leaves the active set.
        max_iter: Active-set steps.
        block: Steps that change every offending row at once (then one per step).
        accept: Most negative multiplier of the last point certified, relative to ``max(1,
            max |μ|)`` (degenerate rows cycle at ~1e-13): it is clipped to 0, and what that
            costs is in the residual r, so in the bounds.
    """
    n, ne = len(b), len(s)
    if not strong_modulus > 0.0:
        raise ValueError(f"strong_modulus must be > 0; got {strong_modulus!r}")
    shapes = {"Q": (Q.shape, (n, n)), "S": (S.shape, (ne, n)), "G": (G.shape, (len(h), n))}
    shapes |= {"z0": (np.shape(z0), (n,)), "strong": (np.shape(strong), (n,))}
    for name, (got, want) in shapes.items():
        if got != want:
            raise ValueError(f"{name} must have shape {want} (from b, s, h); got {got}")
    slack0 = h - G @ z0
    near = np.flatnonzero(slack0 <= activity)
    W = _independent(S, G, near[np.argsort(slack0[near])])
    seen = set()
    it = 0
    exact = False  # double-double multipliers: after the steps in double cycled
    for it in range(1, max_iter + 1):
        C = np.vstack([S, G[W]])
        K = np.block([[Q, C.T], [C, np.zeros((len(C), len(C)))]])
        inv = _inverse(K)
        rhs = np.concatenate([-b, s, h[W]])
        hi, lo = _refine(K, rhs, inv, steps=3 if exact else 2, exact=exact)
        z, mu = hi[:n], hi[n + ne :]
        out = np.setdiff1d(np.arange(len(h)), W)
        slack = G[out] @ z - h[out]
        tol = (1e-3 * EPS if exact else dual) * max(1.0, float(np.abs(mu).max(initial=0.0)))
        neg = mu < -tol
        enter = out[slack > feasibility]
        if not neg.any() and not enter.size:
            break
        key = (exact, tuple(sorted(W)))
        if key in seen and exact:  # cycling with exact multipliers: give up
            break
        if key in seen and it > block:  # cycling in double (noise in small multipliers)
            exact = True
        if key in seen:  # cycling of the block steps: go on one change at a time
            block = min(block, it)
        seen.add(key)
        if it <= block:  # every violated row enters, every negative multiplier leaves
            order = enter[np.argsort(-slack[slack > feasibility])]
            W = _independent(S, G, [*W[~neg], *order])
        elif enter.size:  # then one change per step: the most violated row enters
            W = _independent(S, G, [*W, out[int(np.argmax(slack))]])
        else:  # or the most negative multiplier leaves
            W = np.delete(W, int(np.argmin(mu)))
    hi, lo = _refine(K, rhs, inv)
    z_hi, z_lo = hi[:n], lo[:n]
    y_hi, y_lo = hi[n : n + ne], lo[n : n + ne]
    mu, mu_lo = hi[n + ne :], lo[n + ne :]
    zh, zl = np.concatenate([z_hi, [-1.0]]), np.concatenate([z_lo, [0.0]])
    eq, eq_err = dot2_hilo(np.hstack([S, s[:, None]]), zh, zl)  # S z - s
    ineq, in_err = dot2_hilo(np.hstack([G, h[:, None]]), zh, zl)  # G z - h
    viol = max(float(np.abs(eq).max(initial=0.0)), float(ineq.max(initial=0.0)), 0.0)
    min_mu = float(mu.min(initial=0.0))
    ok = viol <= feasibility and min_mu >= -accept * max(1.0, float(np.abs(mu).max(initial=0.0)))
    z = z_hi + z_lo
    if not ok:
        return Certificate(False, z, it, viol, min_mu, np.inf, np.inf, len(W))
    keep = mu > 0.0
    mu_hi, mu_lo = np.where(keep, mu, 0.0), np.where(keep, mu_lo, 0.0)
    GW = G[W]
    # r = Qz + b + Sᵀy + G_Wᵀμ₊, each factor in two parts
    r, r_err = dot2_hilo(
        np.hstack([Q, b[:, None], S.T, GW.T]),
        np.concatenate([z_hi, [1.0], y_hi, mu_hi]),
        np.concatenate([z_lo, [0.0], y_lo, mu_lo]),
    )
    r_abs = np.abs(r) + r_err
    y, mup = y_hi + y_lo, mu_hi + mu_lo
    act_res, act_err = ineq[W], in_err[W]
    delta = float(y @ eq + mup @ act_res)
    delta_err = float(np.abs(y) @ eq_err + mup @ act_err) + 4.0 * EPS * (
        float(np.abs(y) @ np.abs(eq) + mup @ np.abs(act_res))
    )
    rk = float(np.linalg.norm(r_abs[strong]))
    ro = float(np.linalg.norm(r_abs[~strong]))
    rest = max(0.0, -delta + delta_err + ro * other_diameter)
    m = float(strong_modulus)
    t = (rk + np.sqrt(rk**2 + 4.0 * m * rest)) / (2.0 * m)
    # z rounded to double moves the strong coordinates by at most |z_lo| + ε|z|
    t_out = t + float(np.linalg.norm(np.abs(z_lo[strong]) + EPS * np.abs(z[strong])))
    return Certificate(True, z, it, viol, min_mu, t_out, rest + rk * float(t), len(W))
