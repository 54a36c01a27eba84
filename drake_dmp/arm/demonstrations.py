"""Constructed pose demonstrations for the Panda: LASA shapes drawn on a vertical plane.

The positions are the human LASA handwriting demonstrations (7 per shape, 2-D, mm), scaled
so that the 7 demonstrations together span :data:`SHAPE_SIZE` (0.3 m) and placed on the
vertical plane ``x = PLANE_X`` in front of the robot: LASA ``x`` becomes the world ``y``
(to the robot's left), LASA ``y`` the world ``z`` (up), the joint bounding box centred at
:data:`SHAPE_CENTER`. The *orientations are constructed* (LASA has none): the tool points at
the plane, pitched down (end-effector z axis ``(cos 0.6, 0, -sin 0.6)``,
:data:`TOOL_ORIENTATION`) at the goal, and
each demonstration starts tilted by 0.5-1 x ``max_tilt`` about a random axis and turns to
the goal orientation along the shortest arc with minimum-jerk timing over its duration.

World frame: the Panda's base at the origin, z up, x forward. Units: m, s, rad.
"""

from __future__ import annotations

import numpy as np

from drake_dmp.demonstrations.lasa import load_lasa
from drake_dmp.demonstrations.poses import PoseDemonstration, PoseDemonstrationSet
from drake_dmp.demonstrations.synthetic import minimum_jerk_slerp
from drake_dmp.model import checks
from drake_dmp.model.orientation import exp_map, multiply

#: The drawing plane x = PLANE_X (m).
PLANE_X = 0.5
#: Centre (y, z) of the shapes' bounding box on the plane (m).
SHAPE_CENTER = (0.0, 0.55)
#: Largest side of the bounding box of all 7 demonstrations (m).
SHAPE_SIZE = 0.3
#: Downward tilt (rad) of the tool from the horizontal. With the tool horizontal (pointing
#: straight at the plane) the lower part of the shape needs joint 6 beyond its limit
#: (2.1127 rad); tilted 0.6 rad down, the corners and centre of a 0.4 m square around the
#: shape centre are reachable by IK with joint 6 at most 1.79 rad.
TOOL_PITCH = 0.6
#: Tool orientation at the goal ``[w, x, y, z]``: the end-effector frame with z along world +x,
#: y along world -y (the fingers close along y_E, so the 0.2 m wide hand stays parallel to the
#: plane) and x up, then pitched down by TOOL_PITCH about world y: z_E = (cos 0.6, 0, -sin 0.6).
TOOL_ORIENTATION = multiply(
    exp_map(np.array([0.0, TOOL_PITCH, 0.0])), [0.0, np.sqrt(0.5), 0.0, np.sqrt(0.5)]
)


def lasa_to_plane(positions: np.ndarray, scale: float, center: np.ndarray) -> np.ndarray:
    """Map LASA 2-D positions (T, 2) in mm to world points (T, 3) on the drawing plane."""
    p = np.asarray(positions, dtype=float)
    yz = np.asarray(SHAPE_CENTER) + scale * (p - center)
    return np.column_stack([np.full(len(p), PLANE_X), yz])


def arm_demonstrations(shape: str, *, max_tilt: float = 0.4, seed: int = 0) -> PoseDemonstrationSet:
    """The 7 LASA demonstrations of ``shape`` as end-effector pose demonstrations.

    Args:
        shape: LASA shape name (e.g. ``"Sshape"``).
        max_tilt: Largest start tilt (rad) of the constructed orientations.
        seed: Seed of the tilt axes and angles.

    Returns:
        7 pose demonstrations (positions on the plane, constructed orientations).
    """
    max_tilt = checks.real_number("max_tilt", max_tilt, minimum=0.0, what="rad")
    if max_tilt >= np.pi:
        raise ValueError(f"max_tilt must be in [0, π) rad; got {max_tilt}")
    seed = checks.integer("seed", seed, minimum=0)
    demos = load_lasa(shape)
    scale, center = _placement(demos)
    rng = np.random.default_rng(seed)
    out = []
    for demo in demos:
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        tilt = max_tilt * rng.uniform(0.5, 1.0)
        start = multiply(TOOL_ORIENTATION, exp_map(tilt * axis))
        q = minimum_jerk_slerp(demo.times, start, TOOL_ORIENTATION, duration=demo.duration)
        out.append(PoseDemonstration(demo.times, lasa_to_plane(demo.positions, scale, center), q))
    return PoseDemonstrationSet(out, ends_at_rest=False)  # LASA ends in motion


def shape_placement(shape: str) -> tuple[float, np.ndarray]:
    """``(scale m/mm, LASA bounding-box centre (2,) mm)`` used for ``shape``."""
    return _placement(load_lasa(shape))


def _placement(demos) -> tuple[float, np.ndarray]:
    P = np.vstack([demo.positions for demo in demos])
    lo, hi = P.min(axis=0), P.max(axis=0)
    return SHAPE_SIZE / float(np.max(hi - lo)), 0.5 * (lo + hi)
