"""Gaussian basis functions of the forcing term (3) and their constraints (5).

Shapes: ``s`` is a phase vector (M,), ``centers`` and ``widths`` are (N,); the basis
matrix ``Φ`` is (M, N) with ``Φ[m, n] = exp(-0.5 (s_m - c_n)² / σ_n²)``.
"""

from __future__ import annotations

import numpy as np

from drake_dmp.model.config import DmpConfig


def gaussian_basis(s: np.ndarray, centers: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Evaluate the N Gaussian basis functions at the phases ``s``.

    Args:
        s: Phases, any shape (S...).
        centers: Centres c, shape (N,).
        widths: Widths σ, shape (N,).

    Returns:
        Array of shape (S..., N).
    """
    s = np.asarray(s, dtype=float)[..., None]  # pragma: no mutate (s - centers is float anyway)
    return np.exp(-0.5 * ((s - centers) / widths) ** 2)


def basis_jacobians(
    s: np.ndarray, centers: np.ndarray, widths: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``Φ`` and its element-wise derivatives with respect to c and σ, each (M, N)."""
    z = (np.asarray(s, dtype=float)[:, None] - centers) / widths  # as in gaussian_basis
    phi = np.exp(-0.5 * z**2)
    d_center = phi * z / widths  # φ (s - c) / σ²
    d_width = d_center * z  # φ (s - c)² / σ³
    return phi, d_center, d_width


def max_centers(config: DmpConfig, n_samples: int) -> float:
    """Largest admissible centre: where the width bound σ̂(1 - c) meets the width floor."""
    return 1.0 - config.width_floor(n_samples) / config.sigma_hat


def fixed_basis(
    n_basis: int, config: DmpConfig, n_samples: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's initial guess: equidistant centres, widths on the constraint σ = σ̂(1 - c).

    The centres span ``[0, c_max]`` where ``c_max`` keeps the last width on the floor
    (a centre at 1 would need a zero width).

    Raises:
        ValueError: If ``n_basis < 1`` or the centres cannot be ``delta_c`` apart.
    """
    if int(n_basis) != n_basis or n_basis < 1:
        raise ValueError(f"n_basis must be a positive integer; got {n_basis!r}")
    n_basis = int(n_basis)
    c_max = max_centers(config, n_samples)
    if n_basis == 1:
        centers = np.array([0.5 * c_max])
    else:
        spacing = c_max / (n_basis - 1)
        if spacing < config.delta_c:
            limit = int(c_max / config.delta_c) + 1 if config.delta_c > 0 else n_basis
            raise ValueError(
                f"n_basis={n_basis} basis functions cannot be delta_c={config.delta_c} apart "
                f"on [0, {c_max:.3f}]; use n_basis <= {limit} or a smaller delta_c"
            )
        centers = np.linspace(0.0, c_max, n_basis)
    widths = config.sigma_hat * (1.0 - centers)
    return centers, widths


def linear_constraints(
    n_basis: int, config: DmpConfig, n_samples: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """The constraints (5) plus the width floor as ``G @ p <= g`` for ``p = [c; σ]``.

    Returns:
        ``(G, g)`` with ``G`` of shape (K, 2N).
    """
    n = n_basis
    eye = np.eye(n)
    zeros = np.zeros((n, n))
    rows = [
        np.hstack([config.sigma_hat * eye, eye]),  # σ + σ̂ c ≤ σ̂
        np.hstack([-eye, zeros]),  # -c ≤ 0
        np.hstack([eye, zeros]),  # c ≤ 1
        np.hstack([zeros, -eye]),  # -σ ≤ -σ_min
    ]
    rhs = [
        np.full(n, config.sigma_hat),
        np.zeros(n),
        np.ones(n),
        np.full(n, -config.width_floor(n_samples)),
    ]
    if n > 1:  # pragma: no mutate (n >= 1 adds an empty (0, 2) block: equivalent)
        order = np.zeros((n - 1, 2 * n))
        idx = np.arange(n - 1)
        order[idx, idx] = 1.0
        order[idx, idx + 1] = -1.0  # c_{n-1} - c_n ≤ -Δc
        rows.append(order)
        rhs.append(np.full(n - 1, -config.delta_c))
    return np.vstack(rows), np.concatenate(rhs)


def constraint_violation(
    centers: np.ndarray, widths: np.ndarray, config: DmpConfig, n_samples: int = 100
) -> float:
    """Largest violation of (5) and the width floor (0 when feasible)."""
    G, g = linear_constraints(len(centers), config, n_samples)
    return float(max(0.0, np.max(G @ np.concatenate([centers, widths]) - g)))
