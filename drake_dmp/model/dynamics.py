"""The transformation system (2), its discretisation and accurate integration.

A single DoF has the state ``x = [q, q̇]`` (shifted so that the goal is 0) and obeys
``ẋ = A x + B u(s)`` with ``A = [[0, 1], [α/τ², β/τ]]``, ``B = [0, 1/τ²]`` and the phase
``s = t / τ`` (1). In normalised time (``τ = 1``) the learned primitives are τ-free;
a motion of duration ``τ`` has ``q(t) = q̄(t/τ)`` and ``q̇(t) = q̄'(t/τ) / τ``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.linalg

from drake_dmp.model.config import DmpConfig

# 3-point Gauss-Legendre nodes/weights on [0, 1] for the convolution integral of a step.
#: 3-point Gauss-Legendre nodes and weights on [0, 1] (integration of the forcing term).
GL_NODES = 0.5 + 0.5 * np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])
GL_WEIGHTS = np.array([5.0, 8.0, 5.0]) / 18.0


def system_matrices(config: DmpConfig, tau: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Return the continuous ``A`` (2, 2) and ``B`` (2,) of (2) for the duration ``tau``."""
    if not tau > 0:
        raise ValueError(f"tau must be positive; got {tau}")
    with np.errstate(over="ignore", under="ignore"):
        tau2 = float(np.float64(tau) ** 2)  # (no OverflowError: inf, caught below)
    if not (np.isfinite(tau2) and tau2 > 0 and np.isfinite(config.alpha / tau2)):
        raise ValueError(
            f"tau (the motion duration) must be a positive number whose square and 1/square"
            f" are finite floats; got {tau}"
        )
    A = np.array([[0.0, 1.0], [config.alpha / tau2, config.beta / tau]])
    B = np.array([0.0, 1.0 / tau2])
    return A, B


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: ``x[k+1] = Ā x[k] + B̄ u[k]``.

    Args:
        A: Continuous system matrix (n, n).
        B: Continuous input matrix (n,) or (n, m).
        dt: Time step.

    Returns:
        ``(Ā, B̄)`` with ``B̄`` the same shape as ``B``.
    """
    if not dt > 0:
        raise ValueError(f"dt must be positive; got {dt}")
    B2 = B.reshape(A.shape[0], -1)
    n, m = B2.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B2
    with np.errstate(all="ignore"):
        E = scipy.linalg.expm(block * dt)
    if not np.all(np.isfinite(E)):
        raise ValueError(
            f"dt = {dt} s is too long for these dynamics: the discretised system overflows"
            " (use a control period shorter than the motion duration)"
        )
    return E[:n, :n], E[:n, n:].reshape(B.shape)


def zoh_step(x: np.ndarray, drive: np.ndarray, A_d: np.ndarray, B_d: np.ndarray) -> np.ndarray:
    """One exact zero-order-hold step of (2)/(11) for F DoF: ``x[k+1] = Ā x[k] + B̄ drive[k]``.

    Args:
        x: States (F, 2) (shifted positions, velocities per second).
        drive: The held input of each DoF (F,): ``u[k]ᵀλ[k] + λ̃[k]``.
        A_d: Ā (2, 2) of :func:`zoh`.
        B_d: B̄ (2,).

    Returns:
        x[k+1] (F, 2).
    """
    return x @ A_d.T + drive[:, None] * B_d


def simulate(
    forcing: Callable[[np.ndarray], np.ndarray],
    x0: np.ndarray,
    t_end: float,
    *,
    config: DmpConfig,
    step: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate independent systems ``ẋ = A x + B u(t)`` in normalised time (τ = 1).

    The homogeneous part is exact (matrix exponential); the convolution with the forcing
    term is a 3-point Gauss-Legendre rule per step, so the error is O(step⁶) in the
    forcing's derivatives. Use ``step`` well below the narrowest basis width.

    Args:
        forcing: Maps phases (S,) to forcing values (S, K) for K independent systems.
        x0: Initial states, shape (K, 2): ``[q̄, q̄']``.
        t_end: Final normalised time (> 0).
        config: The system's α and β.
        step: Upper bound on the integration step.

    Returns:
        ``(t, x)`` with grid ``t`` (S,) from 0 to ``t_end`` and states ``x`` (S, K, 2).
    """
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    n_steps = max(1, int(np.ceil(t_end / step)))
    h = t_end / n_steps
    A, B = system_matrices(config)
    Ad = scipy.linalg.expm(A * h)
    # Input vectors of the quadrature nodes: w_j h e^{A h (1 - θ_j)} B.
    Gj = np.stack(
        [
            w * h * scipy.linalg.expm(A * h * (1 - th)) @ B
            for th, w in zip(GL_NODES, GL_WEIGHTS, strict=True)
        ]
    )
    t = np.linspace(0.0, t_end, n_steps + 1)
    nodes = (t[:-1, None] + h * GL_NODES[None, :]).ravel()
    u = np.asarray(forcing(nodes), dtype=float).reshape(n_steps, 3, -1)  # (steps, 3, K)
    drive = np.einsum("sjk,jn->skn", u, Gj)  # (steps, K, 2)
    x = np.empty((n_steps + 1, x0.shape[0], 2))
    x[0] = x0
    AdT = Ad.T
    for k in range(n_steps):
        x[k + 1] = x[k] @ AdT + drive[k]
    return t, x


def hermite_resample(t: np.ndarray, x: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of states ``x`` (S, K, 2) = [q, q̇] onto ``t_query``.

    Returns positions (Q, K) and velocities (Q, K) stacked as (Q, K, 2); the velocity
    is the derivative of the interpolating cubic.
    """
    t_query = np.clip(np.asarray(t_query, dtype=float), t[0], t[-1])
    i = np.clip(np.searchsorted(t, t_query, side="right") - 1, 0, len(t) - 2)
    h = (t[i + 1] - t[i])[:, None]
    r = ((t_query - t[i]) / (t[i + 1] - t[i]))[:, None]
    q0, v0 = x[i, :, 0], x[i, :, 1]
    q1, v1 = x[i + 1, :, 0], x[i + 1, :, 1]
    h00 = 2 * r**3 - 3 * r**2 + 1
    h10 = r**3 - 2 * r**2 + r
    h01 = -2 * r**3 + 3 * r**2
    h11 = r**3 - r**2
    q = h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1
    dh00 = (6 * r**2 - 6 * r) / h
    dh10 = 3 * r**2 - 4 * r + 1
    dh01 = (-6 * r**2 + 6 * r) / h
    dh11 = 3 * r**2 - 2 * r
    v = dh00 * q0 + dh10 * v0 + dh01 * q1 + dh11 * v1
    return np.stack([q, v], axis=-1)
