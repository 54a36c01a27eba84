"""Configuration of the transformation system and the basis constraints.

Notation (Krug & Dimitrov 2015, Sec. 4 and Table 1): the transformation system (2) is
``q̈ = α/τ² q + β/τ q̇ + u(s)/τ²`` with the phase ``ṡ = 1/τ`` (1); the forcing term is a
sum of N Gaussian basis functions (3) whose centres ``c`` and widths ``σ`` obey the
constraints (5): ``σ_n ≤ σ̂ (1 - c_n)``, ``0 ≤ c_n ≤ 1`` and ``c_n - c_{n-1} ≥ Δc``, with
``σ̂ = sqrt(-0.5 / log ε)`` so that every basis function is at most ``ε`` at ``s = 1``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, fields
from typing import Any


@dataclass(frozen=True)
class DmpConfig:
    """Fixed parameters of a generalized DMP (defaults: the paper's Table 1).

    Attributes:
        alpha: Stiffness coefficient α of (2); negative.
        beta: Damping coefficient β of (2); negative. α = -132.5, β = -23 is (nearly)
            critically damped.
        epsilon: Upper bound ε on every basis function at ``s = 1`` (GAS constraint).
        delta_c: Minimum distance Δc between neighbouring centres.
        min_width: Floor on the basis widths. ``None`` ties it to the sample spacing,
            ``1 / (M - 1)`` for M samples. Without a floor the fit (6) drives the last
            basis function to a spike near ``s = 1`` whose weight blows up the reproduced
            motion (see DESIGN.md); this is our addition to the paper's constraints (5).
        ridge: Relative ridge (Tikhonov) weight ρ of the weight fits, our addition: the
            weights minimise ``‖Φ w - y‖² + λ ‖w‖²`` with ``λ = ρ ‖Φ₀‖_F² / N`` (Φ₀ the
            fixed-basis matrix of the same problem, so ρ is free of units and of M). Without
            it the optimised centres of some LASA shapes pile up at the minimum spacing
            with weights that cancel each other, up to 4e4 (N = 5) and 2e7 (N = 15) times
            the largest forcing value; with the default 3e-7 at most 63 times (N = 5, 9,
            15), while the LASA benchmark's mean position MSE of the optimised fit goes
            from 0.799 to 0.821 mm² at N = 5 and from 0.116 to 0.115 at N = 9 (1e-6 bounds
            the weights to 33 times but costs 15 % at N = 9; 1e-7 lets them reach 104).
            ``0`` is the paper's plain least squares.
    """

    alpha: float = -132.5
    beta: float = -23.0
    epsilon: float = 1e-4
    delta_c: float = 0.05
    min_width: float | None = None
    ridge: float = 3e-7

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None and f.name == "min_width":
                continue
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise TypeError(
                    f"DmpConfig.{f.name} must be a real number; got {type(value).__name__} "
                    f"{value!r}"
                )
        for name in ("alpha", "beta"):
            value = getattr(self, name)
            if not math.isfinite(value) or value >= 0:
                raise ValueError(f"DmpConfig.{name} must be a finite negative number; got {value}")
        if not 0 < self.epsilon < 1:
            raise ValueError(f"DmpConfig.epsilon must be in (0, 1); got {self.epsilon}")
        if not 0 <= self.delta_c < 1:
            raise ValueError(f"DmpConfig.delta_c must be in [0, 1); got {self.delta_c}")
        if not (math.isfinite(self.ridge) and 0 <= self.ridge < 1):
            raise ValueError(f"DmpConfig.ridge must be in [0, 1); got {self.ridge}")
        if self.min_width is not None and not 0 < self.min_width < self.sigma_hat:
            raise ValueError(
                f"DmpConfig.min_width must be in (0, sigma_hat={self.sigma_hat:.4g}); "
                f"got {self.min_width}"
            )

    @property
    def sigma_hat(self) -> float:
        """Width σ̂ of a basis function centred at 0 whose value at ``s = 1`` is ε."""
        return math.sqrt(-0.5 / math.log(self.epsilon))

    def width_floor(self, n_samples: int) -> float:
        """Return the lower bound on the widths for ``n_samples`` samples per demonstration."""
        if self.min_width is not None:
            return self.min_width
        return 1.0 / max(n_samples - 1, 1)

    def to_dict(self) -> dict[str, Any]:
        """Return the configuration as a JSON-serialisable dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DmpConfig:
        """Build a configuration from :meth:`to_dict` output; unknown keys are an error."""
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(
                f"unknown DmpConfig keys {sorted(unknown)}; expected a subset of {sorted(known)}"
            )
        return cls(**data)
