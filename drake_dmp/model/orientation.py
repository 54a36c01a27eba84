"""Unit quaternions for orientation primitives: checks, sign continuity, log/exp, tangent charts.

Conventions (Drake's): a quaternion is ``[w, x, y, z]`` (scalar first), shape (..., 4), Hamilton
product, active rotation; ``q`` and ``-q`` are the same rotation. A rotation vector
``r = θ a`` (angle θ in radians about the unit axis a), shape (..., 3).

- ``exp(r) = [cos(θ/2), sin(θ/2) a]`` and ``log(q)`` its inverse on the shortest arc
  (``w ≥ 0`` is chosen first, so ``log(q) = log(-q)`` and ``|log(q)| ≤ π``).
- Goal-relative tangent encoding: an orientation q is written in the chart centred on a goal
  orientation g as ``r = log(g⁻¹ ⊗ q)`` (the rotation still to go, in the goal's frame), and
  mapped back by ``q = g ⊗ exp(r)``. At the goal ``r = 0``, so a DMP in tangent coordinates
  has its attractor at the goal, and the three tangent coordinates are learned, blended (10)
  and predicted (11)-(15) exactly like joint positions. The chart is one-to-one for rotations
  of less than π away from the goal; a recorded motion that turns through π relative to its
  goal is kept continuous by :func:`unwrap_tangent` (its |r| then exceeds π before the
  crossing), while a single new start is taken on the shortest arc, |r| ≤ π.

Pure numpy; no pydrake.
"""

from __future__ import annotations

import numpy as np

from drake_dmp.model import checks

#: Rotation angles below this (rad) use the Taylor series of sin(θ/2)/θ.
_SMALL_ANGLE = 1e-8


def check_quaternions(quaternions: np.ndarray, *, name: str = "quaternions") -> np.ndarray:
    """Validate quaternions and return them normalised to unit length.

    Lengths from 1e-12 up to the largest finite floats are accepted (the norm is taken
    after scaling by the largest component, so 1e200 does not overflow).

    Args:
        quaternions: Shape (..., 4), ``[w, x, y, z]``; any non-zero length.
        name: Argument name for the error messages.

    Returns:
        The unit quaternions (a new float array).

    Raises:
        TypeError: For non-real entries (strings, complex numbers, None).
        ValueError: For a wrong shape, non-finite entries, or a (numerically) zero quaternion
            (norm below 1e-12); the message names the first offending index.
    """
    q = checks.real_array(name, quaternions, finite=False)
    if q.ndim == 0 or q.shape[-1] != 4:
        raise ValueError(f"{name} must have shape (..., 4) = [w, x, y, z]; got {q.shape}")
    bad = ~np.all(np.isfinite(q), axis=-1)
    if np.any(bad):
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"{_indexed(name, index)} is {q[index].tolist()}; expected finite numbers "
            f"({int(bad.sum())} non-finite quaternion(s))"
        )
    with np.errstate(over="ignore", under="ignore"):
        norm = np.asarray(np.linalg.norm(q, axis=-1))
    extreme = ~((norm > 1e-150) & (norm < 1e150))  # the squares over- or underflow
    if np.any(extreme):
        big = np.max(np.abs(q[extreme]), axis=-1, keepdims=True)
        scaled = q[extreme] / np.where(big > 0, big, 1.0)
        norm[extreme] = big[..., 0] * np.linalg.norm(scaled, axis=-1)
    zero = norm < 1e-12
    if np.any(zero):
        index = tuple(int(i) for i in np.argwhere(zero)[0])
        raise ValueError(
            f"{_indexed(name, index)} is {q[index].tolist()} (norm {norm[index]:.3g}); expected "
            "a non-zero quaternion"
        )
    return q / norm[..., None]


def check_quaternion(quaternion: np.ndarray, *, name: str = "quaternion") -> np.ndarray:
    """One quaternion of shape exactly (4,) ``[w, x, y, z]``, normalised (see check_quaternions)."""
    q = check_quaternions(quaternion, name=name)
    if q.shape != (4,):
        raise ValueError(f"{name} must have shape (4,) = [w, x, y, z]; got {q.shape}")
    return q


def _indexed(name: str, index: tuple[int, ...]) -> str:
    return f"{name}{list(index)}" if index else name


def make_continuous(quaternions: np.ndarray) -> np.ndarray:
    """Flip signs along a sequence so that consecutive quaternions have ``q[k]·q[k-1] ≥ 0``.

    The first sample keeps its sign. Recorders often switch between q and -q (the same
    rotation); differentiating such a sequence would see a jump.

    Args:
        quaternions: Unit quaternions (T, 4).

    Returns:
        The sign-continuous sequence (T, 4) (a new array).
    """
    q = np.array(quaternions, dtype=float)
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"quaternions must have shape (T, 4); got {q.shape}")
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0, -1.0, 1.0))])
    return q * flips[:, None]


def multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of (..., 4) arrays (broadcast)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def conjugate(q: np.ndarray) -> np.ndarray:
    """``q*`` (the inverse of a unit quaternion), shape (..., 4)."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def exp_map(r: np.ndarray) -> np.ndarray:
    """Unit quaternion of the rotation vector r (..., 3): ``[cos(θ/2), sin(θ/2) r/θ]``."""
    r = np.asarray(r, dtype=float)
    if r.ndim == 0 or r.shape[-1] != 3:
        raise ValueError(f"r must have shape (..., 3); got {r.shape}")
    theta = np.linalg.norm(r, axis=-1, keepdims=True)
    small = theta < _SMALL_ANGLE
    safe = np.where(small, 1.0, theta)
    factor = np.where(small, 0.5 - theta**2 / 48.0, np.sin(0.5 * theta) / safe)
    return np.concatenate([np.cos(0.5 * theta), factor * r], axis=-1)


def log_map(q: np.ndarray) -> np.ndarray:
    """Rotation vector (..., 3) of quaternions (..., 4), on the shortest arc (``|r| ≤ π``).

    The branch: ``w ≥ 0`` is chosen first, so ``log(q) = log(-q)`` for every q. At a half
    turn (``w = 0`` exactly) r and -r are the same rotation; the one whose first non-zero
    component of ``[x, y, z]`` is positive is returned (again the same for q and -q). Near a
    half turn the map is discontinuous (r jumps to about -r as w changes sign), as any
    logarithm of SO(3) must be; :func:`unwrap_tangent` makes a sequence continuous.

    The result does not depend on the length of q (any positive multiple gives the same r,
    from 1e-300 to 1e300); the zero quaternion gives r = 0.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim == 0 or q.shape[-1] != 4:
        raise ValueError(f"q must have shape (..., 4); got {q.shape}")
    big = np.max(np.abs(q), axis=-1, keepdims=True)
    q = q / np.where(big > 0, big, 1.0)  # scale-free: no overflow or underflow in the norms
    v = q[..., 1:]
    first = np.take_along_axis(v, np.argmax(v != 0, axis=-1)[..., None], axis=-1)
    flip = (q[..., :1] < 0) | ((q[..., :1] == 0) & (first < 0))
    q = np.where(flip, -q, q)  # w >= 0: the shortest arc, log(q) = log(-q)
    w, v = q[..., :1], q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    theta = 2.0 * np.arctan2(s, w)
    small = s < _SMALL_ANGLE * w  # θ/2 = atan(s/w) = (s/w)(1 - (s/w)²/3 + ...): error < 1e-16
    large = ~small & (s > 0)  # neither: the zero quaternion, r = 0
    factor = np.where(small, 2.0 / np.where(small, w, 1.0), 0.0)
    factor = np.where(large, theta / np.where(large, s, 1.0), factor)
    return factor * v


def unwrap_tangent(r: np.ndarray) -> np.ndarray:
    """Make a sequence of rotation vectors (T, 3) continuous, keeping the last one.

    A rotation vector r with angle θ = |r| and axis a describes the same rotation as
    ``(θ + 2πn) a`` for every integer n. Going backwards from the last sample, each sample
    takes the n that puts it nearest to its successor, so a motion that passes through a
    half turn relative to the chart's centre is not cut at π (where :func:`log_map` jumps):
    its tangent coordinates then exceed π in norm before the crossing. ``exp_map`` of the
    result gives the same rotations. Consecutive samples must be less than a half turn
    apart (as for :func:`make_continuous`; a recording's are much closer).

    Args:
        r: Rotation vectors (T, 3), e.g. ``to_tangent(quaternions, goal)``.

    Returns:
        The continuous sequence (T, 3) (a new array; the last row unchanged).
    """
    r = np.array(r, dtype=float)
    if r.ndim != 2 or r.shape[1] != 3:
        raise ValueError(f"r must have shape (T, 3); got {r.shape}")
    theta = np.linalg.norm(r, axis=1)
    for k in range(len(r) - 2, -1, -1):
        nxt = r[k + 1]
        if theta[k] > _SMALL_ANGLE:
            axis = r[k] / theta[k]
        elif np.linalg.norm(nxt) > 0:
            axis = nxt / np.linalg.norm(nxt)
        else:
            continue
        n = np.round((axis @ nxt - theta[k]) / (2.0 * np.pi))
        if n != 0:
            r[k] = r[k] + 2.0 * np.pi * n * axis
    return r


def to_tangent(quaternions: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Goal-relative tangent coordinates ``r = log(g⁻¹ ⊗ q)`` (..., 3) of unit quaternions."""
    return log_map(multiply(conjugate(goal), quaternions))


def from_tangent(r: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_tangent`: ``q = g ⊗ exp(r)`` (..., 4)."""
    return multiply(goal, exp_map(r))


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, in [0, π]) between orientations a and b (..., 4), sign-blind."""
    d = multiply(conjugate(a), b)
    return 2.0 * np.arctan2(np.linalg.norm(d[..., 1:], axis=-1), np.abs(d[..., 0]))


def slerp(q0: np.ndarray, q1: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation on the shortest arc: ``q0 ⊗ exp(s log(q0⁻¹ ⊗ q1))``.

    Args:
        q0: Unit quaternion (4,) at s = 0.
        q1: Unit quaternion (4,) at s = 1.
        s: Interpolation parameters (S,) (any reals; 0 and 1 give q0 and q1's rotation).

    Returns:
        Unit quaternions (S, 4).
    """
    s = checks.real_array("s", s)
    return from_tangent(np.multiply.outer(s, to_tangent(q1, q0)), q0)


def mean_quaternion(quaternions: np.ndarray) -> np.ndarray:
    """Sign-blind average of unit quaternions (N, 4) (Markley et al. 2007).

    The unit eigenvector of ``Σ q qᵀ`` with the largest eigenvalue (it minimises the sum of
    squared chordal distances on SO(3)); returned with ``w ≥ 0``.
    """
    q = check_quaternions(quaternions).reshape(-1, 4)
    if len(q) == 0:
        raise ValueError("quaternions is empty; expected at least one quaternion to average")
    _, vectors = np.linalg.eigh(q.T @ q)
    mean = vectors[:, -1]
    return mean if mean[0] >= 0 else -mean
