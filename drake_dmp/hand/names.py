"""Names of the Shadow hand's joints, controlled DoF and fingers (no pydrake).

Joints keep the MJCF names (``robot0:FFJ3``); the short names used throughout the project
drop the ``robot0:`` prefix. The 20 controlled DoF are the actuated joints, in actuator
order. J3 is finger abduction, J2 the MCP flexion, J1 the PIP flexion and J0 the (coupled,
unactuated) DIP flexion, which follows J1.
"""

from __future__ import annotations

#: Prefix of every joint, body and geometry name in the MJCF.
JOINT_PREFIX = "robot0:"

#: The 24 joints of the hand (short names), in MJCF tree order.
JOINT_NAMES: tuple[str, ...] = (
    "WRJ1", "WRJ0",
    "FFJ3", "FFJ2", "FFJ1", "FFJ0",
    "MFJ3", "MFJ2", "MFJ1", "MFJ0",
    "RFJ3", "RFJ2", "RFJ1", "RFJ0",
    "LFJ4", "LFJ3", "LFJ2", "LFJ1", "LFJ0",
    "THJ4", "THJ3", "THJ2", "THJ1", "THJ0",
)  # fmt: skip

#: The 20 controlled DoF (short names), in the MJCF's actuator order.
CONTROLLED_DOF_NAMES: tuple[str, ...] = tuple(
    n for n in JOINT_NAMES if not (n.endswith("J0") and n[:2] in ("FF", "MF", "RF", "LF"))
)

#: Finger keys and the body that carries each fingertip's collision capsule.
FINGERS: dict[str, str] = {
    "th": "thdistal",
    "ff": "ffdistal",
    "mf": "mfdistal",
    "rf": "rfdistal",
    "lf": "lfdistal",
}

#: The approach "arm" (optional, see :func:`add_shadow_hand`): one vertical prismatic joint
#: between the world and the hand mount; its position is the mount's height above
#: :data:`MOUNT_POSE`, m.
ARM_JOINT_NAME = "ARMZ"
