"""Prediction matrices of the MPC for one DoF: Z (12) and Υ.

Per DoF the augmented system (11) is ``x[k+1] = Ā x[k] + B̄ μ[k]ᵀ γ[k]`` with
``μ[k] = [u[k]; 1]`` (D+1) and ``γ[k] = [λ[k]; λ̃[k]]`` (D+1). Over a window of P steps,
``ΔX = Φ x[k] + Z Γ`` (12) are the residuals ``x[k+p] - R[k+p] λ[k+p]`` (p = 0..P) and
``X = Φ₁ x[k] + Υ Γ`` the predicted states (p = 1..P), with ``Φ`` from :func:`state_powers`.
Shapes: R (P+1, D, 2), u (P+1, D), Ā (2, 2), B̄ (2,).
"""

from __future__ import annotations

import numpy as np


def mu_vectors(u: np.ndarray) -> np.ndarray:
    """``μ = [u; 1]`` along the last axis: (..., D) -> (..., D+1)."""
    u = np.asarray(u, dtype=float)
    return np.concatenate([u, np.ones((*u.shape[:-1], 1))], axis=-1)


def state_powers(A_d: np.ndarray, P: int, *, start: int = 0) -> np.ndarray:
    """Stacked powers ``[Ā^start; …; Ā^P]``, shape (2 (P - start + 1), 2)."""
    out = [np.linalg.matrix_power(A_d, p) for p in range(start, P + 1)]
    return np.vstack(out)


def _input_blocks(u: np.ndarray, A_d: np.ndarray, B_d: np.ndarray) -> np.ndarray:
    """``Ā^{p-1-j} B̄ μ[j]ᵀ`` for p = 1..P, j < p as (P, P+1, 2, D+1) (zero for j ≥ p)."""
    mu = mu_vectors(u)  # (P+1, D+1)
    P1, D1 = mu.shape
    P = P1 - 1
    powB = np.empty((max(P, 1), 2))  # Ā^i B̄
    v = np.asarray(B_d, dtype=float).copy()
    for i in range(P):
        powB[i] = v
        v = A_d @ v
    out = np.zeros((P, P1, 2, D1))
    for p in range(1, P + 1):
        for j in range(p):
            out[p - 1, j] = np.outer(powB[p - 1 - j], mu[j])
    return out


def prediction_Z(R: np.ndarray, u: np.ndarray, A_d: np.ndarray, B_d: np.ndarray) -> np.ndarray:
    """The matrix Z of (12) for one DoF: ``ΔX = [Ā⁰; …; Ā^P] x[k] + Z Γ``.

    Args:
        R: Reference states over the window, (P+1, D, 2) (``R[p]ᵀ`` is the paper's R[k+p]).
        u: Forcing values over the window, (P+1, D).
        A_d: Ā (2, 2).
        B_d: B̄ (2,).

    Returns:
        Z of shape (2 (P+1), (D+1)(P+1)).
    """
    R = np.asarray(R, dtype=float)
    P1, D, _ = R.shape
    blocks = np.zeros((P1, P1, 2, D + 1))
    blocks[1:] = _input_blocks(u, A_d, B_d)
    for p in range(P1):
        blocks[p, p, :, :D] = -R[p].T
    return blocks.transpose(0, 2, 1, 3).reshape(2 * P1, P1 * (D + 1))


def prediction_upsilon(u: np.ndarray, A_d: np.ndarray, B_d: np.ndarray) -> np.ndarray:
    """The matrix Υ of Sec. 5.3 for one DoF: ``[x[k+1]; …; x[k+P]] = [Ā; …; Ā^P] x[k] + Υ Γ``.

    Args:
        u: Forcing values over the window, (P+1, D).
        A_d: Ā (2, 2).
        B_d: B̄ (2,).

    Returns:
        Υ of shape (2P, (D+1)(P+1)).
    """
    blocks = _input_blocks(u, A_d, B_d)
    P, P1, _, D1 = blocks.shape
    return blocks.transpose(0, 2, 1, 3).reshape(2 * P, P1 * D1)
