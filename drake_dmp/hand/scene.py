"""The grasping scene: a table, one of the two cylinders, and a Meshcat camera that frames them.

World frame (shared with :mod:`drake_dmp.hand.plant`): z up, the table top is the plane z = 0,
the hand is mounted "handshake" style at :data:`drake_dmp.hand.plant.MOUNT_POSE` with its palm
facing +x and its fingers pointing to -y. A cylinder stands upright (axis along z) on the
table in front of the palm, at a position (x, y) that depends on the grasp: power grasps put it
against the palm, precision grasps in front of the fingertips (the arm's job in the paper).
The grasp library stores that position with every final configuration
(:meth:`drake_dmp.hand.grasps.Grasp.object_position`).

Files: ``models/scene/table.sdf``, ``cylinder_large.sdf`` (65 mm diameter) and
``cylinder_small.sdf`` (33 mm), all 160 mm tall, registered as ``package://drake_dmp/scene/``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RigidBody

from drake_dmp.hand.plant import configure_parser

__all__ = [
    "BACKGROUND_COLOR",
    "CYLINDERS",
    "DEFAULT_OBJECT_POSITION",
    "TABLE_HEIGHT",
    "Cylinder",
    "add_scene",
    "object_pose",
    "set_camera",
]

#: Plain background of the Meshcat view set by :func:`set_camera` (RGB in [0, 1]).
BACKGROUND_COLOR = (0.22, 0.26, 0.32)

#: Height of the table top in the world frame, m.
TABLE_HEIGHT = 0.0


@dataclass(frozen=True)
class Cylinder:
    """One of the two grasp objects.

    Attributes:
        name: ``"large"`` or ``"small"``.
        diameter: m.
        height: m.
        mass: kg.
        url: ``package://`` URL of its SDF.
    """

    name: str
    diameter: float
    height: float
    mass: float
    url: str

    @property
    def radius(self) -> float:
        """Radius, m."""
        return 0.5 * self.diameter


#: The two cylinders of the paper (Sec. 6): 65 mm and 33 mm diameter.
CYLINDERS: dict[str, Cylinder] = {
    "large": Cylinder("large", 0.065, 0.16, 0.15, "package://drake_dmp/scene/cylinder_large.sdf"),
    "small": Cylinder("small", 0.033, 0.16, 0.08, "package://drake_dmp/scene/cylinder_small.sdf"),
}

#: Default (x, y) of the cylinder's axis on the table, m: in front of the palm.
DEFAULT_OBJECT_POSITION = (0.06, -0.09)


def _cylinder(name: str) -> Cylinder:
    if name not in CYLINDERS:
        raise ValueError(f"object must be one of {sorted(CYLINDERS)}; got {name!r}")
    return CYLINDERS[name]


def object_pose(object: str, position: tuple[float, float] | np.ndarray) -> RigidTransform:
    """Pose of the cylinder standing upright on the table with its axis at (x, y).

    Args:
        object: ``"large"`` or ``"small"``.
        position: (x, y) of the axis in the world frame, m.

    Raises:
        ValueError: If ``object`` is unknown or ``position`` is not two finite numbers.
    """
    cylinder = _cylinder(object)
    xy = np.asarray(position, dtype=float)
    if xy.shape != (2,) or not np.all(np.isfinite(xy)):
        raise ValueError(f"position must be finite (x, y); got {position!r}")
    return RigidTransform([xy[0], xy[1], TABLE_HEIGHT + 0.5 * cylinder.height])


def add_scene(
    plant: MultibodyPlant,
    *,
    object: str = "large",
    position: tuple[float, float] | np.ndarray | None = None,
    parser: Parser | None = None,
) -> RigidBody:
    """Adds the table (welded) and a cylinder (free body resting on it) to a plant.

    Call before ``plant.Finalize()``. The cylinder's default pose is upright on the table;
    change it later with ``plant.SetFloatingBaseBodyPoseInWorldFrame(context, body, X_WO)``
    and ``X_WO = object_pose(object, (x, y))``.

    Args:
        plant: The plant (the hand may or may not be in it already).
        object: ``"large"`` (65 mm) or ``"small"`` (33 mm).
        position: (x, y) of the cylinder's axis, m; default :data:`DEFAULT_OBJECT_POSITION`.
        parser: Parser to use (one is made for ``plant`` if None).

    Returns:
        The cylinder's body.
    """
    cylinder = _cylinder(object)
    X_WO = object_pose(object, DEFAULT_OBJECT_POSITION if position is None else position)
    if parser is None:
        parser = Parser(plant)
    configure_parser(parser)
    (table,) = parser.AddModels(url="package://drake_dmp/scene/table.sdf")
    plant.WeldFrames(
        plant.world_frame(),
        plant.GetFrameByName("table", table),
        RigidTransform([0.1, 0.0, TABLE_HEIGHT]),
    )
    (instance,) = parser.AddModels(url=cylinder.url)
    body = plant.GetBodyByName(f"cylinder_{object}", instance)
    plant.SetDefaultFloatingBaseBodyPose(body, X_WO)
    return body


def set_camera(
    meshcat: Meshcat,
    *,
    target: tuple[float, float, float] | np.ndarray = (0.04, -0.08, 0.1),
    distance: float = 0.19,
    azimuth_deg: float = -100.0,
    elevation_deg: float = 35.0,
    tidy: bool = True,
) -> None:
    """Points Meshcat's camera at the hand and the object.

    The camera looks from the fingertips' side (-y) and above (default azimuth -100 degrees
    from +x, elevation 35 degrees) at the point between the palm and the grasp's cylinder,
    from 0.19 m, so the fingers are seen wrapping the cylinder rather than hidden behind it;
    hand and cylinder fill a large part of the view (``tests/test_grasping.py`` renders the
    HTML replay in a headless browser and checks it). Meshcat's camera orbits around
    ``target``.

    Args:
        meshcat: The Meshcat instance.
        target: Point looked at, world frame, m (default: between palm and cylinder).
        distance: Camera distance from the target, m.
        azimuth_deg: Direction of the camera from the target, around +z from +x, degrees.
        elevation_deg: Camera height above the horizontal through the target, degrees.
        tidy: Hide Meshcat's grid and axes and use a plain background (the hand is white,
            the default background light grey).

    Raises:
        ValueError: If ``distance`` is not positive.
    """
    if not distance > 0:
        raise ValueError(f"distance must be > 0; got {distance}")
    target = np.asarray(target, dtype=float)
    azimuth, elevation = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
    direction = np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )
    if tidy:
        meshcat.SetProperty("/Grid", "visible", False)
        meshcat.SetProperty("/Axes", "visible", False)
        for side in ("top_color", "bottom_color"):
            meshcat.SetProperty("/Background", side, list(BACKGROUND_COLOR))
    meshcat.SetCameraPose(target + distance * direction, target)
