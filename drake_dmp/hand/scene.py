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
from pydrake.geometry import Meshcat, MeshcatAnimation, Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RigidBody

from drake_dmp.hand.plant import configure_parser

__all__ = [
    "BACKGROUND_COLOR",
    "CYLINDERS",
    "DEFAULT_OBJECT_POSITION",
    "FIELD_OF_VIEW_DEG",
    "RUN_COLORS",
    "TABLE_HEIGHT",
    "Cylinder",
    "add_scene",
    "camera_direction",
    "frame_points",
    "label_runs",
    "object_pose",
    "set_camera",
]

#: Vertical field of view of the Meshcat camera set by :func:`set_camera`, degrees (the
#: horizontal one is at least as wide in a landscape window).
FIELD_OF_VIEW_DEG = 60.0
#: Colours of the run markers of :func:`label_runs` (run 1, 2, ...), RGB in [0, 1].
RUN_COLORS = ((0.2, 0.85, 0.25), (0.2, 0.5, 1.0), (0.95, 0.75, 0.1), (0.9, 0.3, 0.9))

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


def camera_direction(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Unit vector from the target to the camera (azimuth around +z from +x, elevation)."""
    azimuth, elevation = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
    return np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )


def frame_points(
    points: np.ndarray,
    *,
    azimuth_deg: float = -100.0,
    elevation_deg: float = 35.0,
    fov_deg: float = FIELD_OF_VIEW_DEG,
    margin: float = 1.15,
) -> tuple[np.ndarray, float]:
    """``(target, distance)`` of a camera that sees every point, from the given direction.

    The target is the centre of the points' bounding box; the distance is the smallest at
    which every point lies inside the view cone of half-angle ``fov_deg / 2`` (vertically
    and horizontally, so any landscape window shows them), with the lateral offsets
    enlarged by ``margin``.

    Args:
        points: (K, 3) world points, m.
        azimuth_deg: Camera direction from the target, around +z from +x, degrees.
        elevation_deg: Camera height above the horizontal, degrees.
        fov_deg: Field of view, degrees.
        margin: Factor on the points' offsets from the view axis (> 1 leaves a border).

    Raises:
        ValueError: If ``points`` is not a non-empty finite (K, 3) array.
    """
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"points must have shape (K, 3) with K >= 1; got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ValueError("points must be finite")
    target = 0.5 * (points.min(axis=0) + points.max(axis=0))
    back = camera_direction(azimuth_deg, elevation_deg)
    right = np.cross(back, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, back)
    r = points - target
    tan = np.tan(0.5 * np.deg2rad(fov_deg))
    lateral = np.maximum(np.abs(r @ right), np.abs(r @ up)) * margin
    return target, float(np.max(r @ back + lateral / tan))


def label_runs(
    meshcat: Meshcat,
    animation: MeshcatAnimation,
    segments: list[tuple[float, float]],
    *,
    position: tuple[float, float, float] | np.ndarray,
    spacing: float = 0.018,
) -> None:
    """Marks which run plays: run i shows i coloured balls in a row, only during its time.

    Args:
        meshcat: The Meshcat instance.
        animation: The recording the runs play in (its ``visible`` keyframes are set).
        segments: ``(t_start, t_end)`` of each run, s.
        position: World position of the first ball, m.
        spacing: Distance between the balls, m (along +x).
    """
    fps = animation.frames_per_second()
    position = np.asarray(position, dtype=float)
    for i, (t0, t1) in enumerate(segments):
        path = f"/run_labels/run_{i + 1}"
        color = RUN_COLORS[i % len(RUN_COLORS)]
        for j in range(i + 1):
            ball = f"{path}/ball_{j}"
            meshcat.SetObject(ball, Sphere(0.006), Rgba(*color, 1.0))
            meshcat.SetTransform(ball, RigidTransform(position + np.array([j * spacing, 0.0, 0.0])))
        meshcat.SetProperty(path, "visible", i == 0)
        for frame, visible in ((0, i == 0), (round(t0 * fps), True)):
            animation.SetProperty(frame, path, "visible", visible)
        animation.SetProperty(round(t1 * fps) - 1, path, "visible", True)
        if i + 1 < len(segments):
            animation.SetProperty(round(t1 * fps), path, "visible", False)


def set_camera(
    meshcat: Meshcat,
    *,
    target: tuple[float, float, float] | np.ndarray = (0.04, -0.08, 0.1),
    distance: float = 0.19,
    azimuth_deg: float = -100.0,
    elevation_deg: float = 35.0,
    fov_deg: float = FIELD_OF_VIEW_DEG,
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
        fov_deg: Vertical field of view, degrees (:func:`frame_points` assumes it).
        tidy: Hide Meshcat's grid and axes and use a plain background (the hand is white,
            the default background light grey).

    Raises:
        ValueError: If ``distance`` is not positive.
    """
    if not distance > 0:
        raise ValueError(f"distance must be > 0; got {distance}")
    target = np.asarray(target, dtype=float)
    direction = camera_direction(azimuth_deg, elevation_deg)
    if tidy:
        meshcat.SetProperty("/Grid", "visible", False)
        meshcat.SetProperty("/Axes", "visible", False)
        for side in ("top_color", "bottom_color"):
            meshcat.SetProperty("/Background", side, list(BACKGROUND_COLOR))
    meshcat.SetCamera(Meshcat.PerspectiveCamera(fov=fov_deg))
    meshcat.SetCameraPose(target + distance * direction, target)
