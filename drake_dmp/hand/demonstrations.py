"""Human-like grasp demonstrations for the Shadow hand (paper Sec. 6, Fig. 6 and 8).

The paper recorded each of the nine grasp types with a CyberGlove at 30 Hz, mapped the glove
to the hand's 20 controlled DoF, and used D = 4 demonstrations per DoF and grasp: {65 mm,
33 mm cylinder} x {open, closed start}. We do not have those recordings, so this module
generates recordings with the same structure, then runs them through the same preprocessing
as recorded data (:meth:`drake_dmp.demonstrations.recordings.DemonstrationSet.preprocess`, M = 100).

Model of one recording (all times in seconds, angles in rad):

- **Profile.** Each DoF follows a minimum-jerk profile (the classic model of human
  point-to-point reaching, Flash & Hogan 1985) from its start to the grasp's final
  configuration on that object (:meth:`drake_dmp.hand.grasps.Grasp.final`).
- **Closed start.** From a closed hand a human first opens to a pre-shape aperture and then
  closes on the object: the profile passes through the via point
  ``pre = final + a (open - final)`` (``a`` = :attr:`GloveConfig.preshape_aperture`, larger
  for the large cylinder) at :attr:`GloveConfig.preshape_time` of the motion. This is the
  "fundamentally different dynamics" that the online convex combination (8) blends with the
  direct closing motions of the open starts.
- **Timing.** Every finger (wrist, ff, mf, rf, lf, th) starts with its own offset and has
  its own duration (seeded normal jitter); joints of one finger get a smaller extra jitter.
- **Start and noise.** The start is the library's ``open`` / ``closed`` configuration plus a
  small seeded offset; Gaussian sensor noise is added to the sampled angles. Everything
  stays inside the joint limits.
- **Sampling.** Like the glove: 30 Hz (:attr:`GloveConfig.sample_rate`), with rest before and
  after the motion so that segmentation has something to cut.

Demonstration order within a grasp (:data:`DEMO_ORDER`) follows the paper's Fig. 8:
d = 0 large/closed, 1 small/closed, 2 large/open, 3 small/open.

The third start, ``pronated`` (:meth:`drake_dmp.hand.grasps.GraspLibrary.start`), is never
demonstrated; it is used to test generalisation.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from dataclasses import asdict, dataclass

import numpy as np

from drake_dmp.demonstrations.recordings import (
    Demonstration,
    DemonstrationSet,
    ProcessedDemonstrations,
)
from drake_dmp.demonstrations.synthetic import minimum_jerk_state
from drake_dmp.hand.grasps import GraspLibrary, load_grasps
from drake_dmp.hand.names import CONTROLLED_DOF_NAMES

__all__ = [
    "DEMO_ORDER",
    "GloveConfig",
    "all_grasp_demonstrations",
    "controlled_limits",
    "grasp_demonstrations",
    "preprocess_grasp_demos",
]

#: (object, start) of demonstration d = 0..3 of every grasp (paper Fig. 8 order).
DEMO_ORDER: tuple[tuple[str, str], ...] = (
    ("large", "closed"),
    ("small", "closed"),
    ("large", "open"),
    ("small", "open"),
)

#: Finger of each controlled DoF (timing groups): WR, FF, MF, RF, LF, TH.
_FINGER_OF = tuple(name[:2] for name in CONTROLLED_DOF_NAMES)


@dataclass(frozen=True)
class GloveConfig:
    """How the synthetic glove recordings are made (see the module docstring).

    Attributes:
        sample_rate: Samples per second (CyberGlove in the paper: 30 Hz).
        open_duration: Mean motion duration from the open start, s.
        closed_duration: Mean motion duration from the closed start (open, then close), s.
        preshape_time: Fraction of the closed-start motion at which the pre-shape is passed.
        preshape_aperture: {object: a}: the pre-shape lies the fraction ``a`` of the way from
            the final configuration back to the open hand.
        finger_offset_std: Standard deviation of each finger's start offset, s.
        joint_offset_std: Extra per-joint start offset within a finger, s.
        duration_spread: Relative standard deviation of each finger's duration.
        start_jitter: Standard deviation of the offset added to the start configuration, rad.
        noise_std: Standard deviation of the sensor noise on every sample, rad.
        rest_before: Rest recorded before the earliest finger moves, s.
        rest_after: Rest recorded after the last finger stops, s.
        limit_margin: Distance kept from the joint limits, rad.
        n_samples: Samples M after preprocessing (paper: 100).
        window_length: Savitzky-Golay window (samples) of the preprocessing; 11 samples at
            30 Hz is a 0.37 s window, enough to differentiate twice through the noise.
        velocity_threshold: Segmentation threshold (fraction of the peak speed). The
            preprocessing default (2 %) is below the speed of the sensor noise at rest here
            (the maximum over 20 noisy DoF is 2-3 % of the peak, more at the
            smoothing window's edge), so it would not cut.
    """

    sample_rate: float = 30.0
    open_duration: float = 1.0
    closed_duration: float = 1.4
    preshape_time: float = 0.45
    preshape_aperture: tuple[tuple[str, float], ...] = (("large", 0.8), ("small", 0.65))
    finger_offset_std: float = 0.04
    joint_offset_std: float = 0.01
    duration_spread: float = 0.06
    start_jitter: float = 0.015
    noise_std: float = 0.001
    rest_before: float = 0.3
    rest_after: float = 0.4
    limit_margin: float = 0.005
    n_samples: int = 100
    window_length: int = 11
    velocity_threshold: float = 0.05

    def __post_init__(self) -> None:
        positive = ("sample_rate", "open_duration", "closed_duration")
        for name in positive:
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"GloveConfig.{name} must be > 0; got {value}")
        nonneg = (
            "finger_offset_std",
            "joint_offset_std",
            "duration_spread",
            "start_jitter",
            "noise_std",
            "rest_before",
            "rest_after",
            "limit_margin",
        )
        for name in nonneg:
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"GloveConfig.{name} must be >= 0; got {value}")
        if not 0 < self.preshape_time < 1:
            raise ValueError(
                f"GloveConfig.preshape_time must be in (0, 1); got {self.preshape_time}"
            )
        for obj, a in self.preshape_aperture:
            if not 0 <= a <= 1:
                raise ValueError(
                    f"GloveConfig.preshape_aperture[{obj!r}] must be in [0, 1]; got {a}"
                )

    def aperture(self, object: str) -> float:
        """Pre-shape aperture ``a`` for ``object``."""
        table = dict(self.preshape_aperture)
        if object not in table:
            raise ValueError(f"object must be one of {sorted(table)}; got {object!r}")
        return table[object]

    def to_dict(self) -> dict:
        """JSON-serialisable form (used in cache keys)."""
        return asdict(self)


@functools.cache
def controlled_limits() -> tuple[np.ndarray, np.ndarray]:
    """Position limits (lower, upper), each (20,), of the controlled DoF, from the hand model.

    Builds a throw-away plant once (cached); J1 upper limits are the coupled ones
    (see :class:`drake_dmp.hand.plant.ShadowHand`).
    """
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.framework import DiagramBuilder

    from drake_dmp.hand.plant import add_shadow_hand

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap"), builder
    )
    hand = add_shadow_hand(plant, scene_graph)
    lower, upper = hand.position_lower.copy(), hand.position_upper.copy()
    lower.setflags(write=False)
    upper.setflags(write=False)
    return lower, upper


def _recording(
    start: np.ndarray,
    goal: np.ndarray,
    via: np.ndarray | None,
    config: GloveConfig,
    duration: float,
    rng: np.random.Generator,
    lower: np.ndarray,
    upper: np.ndarray,
) -> Demonstration:
    """One glove recording of all 20 DoF from ``start`` to ``goal`` (optionally via ``via``)."""
    fingers = sorted(set(_FINGER_OF))
    finger_offset = dict(
        zip(fingers, rng.normal(0.0, config.finger_offset_std, len(fingers)), strict=True)
    )
    finger_scale = dict(
        zip(
            fingers,
            np.clip(rng.normal(1.0, config.duration_spread, len(fingers)), 0.7, 1.3),
            strict=True,
        )
    )
    onset = np.array([finger_offset[f] for f in _FINGER_OF])
    onset += rng.normal(0.0, config.joint_offset_std, len(onset))
    onset -= onset.min()
    durations = duration * np.array([finger_scale[f] for f in _FINGER_OF])
    total = config.rest_before + float(np.max(onset + durations)) + config.rest_after
    dt = 1.0 / config.sample_rate
    times = np.arange(int(np.ceil(total / dt)) + 1) * dt
    q = np.empty((len(times), len(start)))
    for f in range(len(start)):
        local = times - config.rest_before - onset[f]
        kwargs = {}
        if via is not None and abs(via[f] - start[f]) + abs(via[f] - goal[f]) > 1e-9:
            kwargs = {"via_points": [[via[f]]], "via_times": [config.preshape_time * durations[f]]}
        q[:, f] = minimum_jerk_state(
            local, [start[f]], [goal[f]], duration=float(durations[f]), **kwargs
        )[0][:, 0]
    q += rng.normal(0.0, config.noise_std, q.shape)
    q = np.clip(q, lower, upper)
    return Demonstration(times, q)


def grasp_demonstrations(
    grasp: str,
    *,
    library: GraspLibrary | None = None,
    config: GloveConfig | None = None,
    seed: int = 0,
) -> DemonstrationSet:
    """The D = 4 raw glove recordings of one grasp (order :data:`DEMO_ORDER`).

    Args:
        grasp: Grasp key or display name (see :data:`drake_dmp.hand.grasps.GRASP_TYPES`).
        library: Grasp library (default: the packaged one).
        config: Recording model (default :class:`GloveConfig`).
        seed: Seed; the generator of a grasp is seeded by ``(seed, grasp index)``.

    Returns:
        Four demonstrations of the 20 controlled DoF, sampled at ``config.sample_rate``.

    Raises:
        ValueError: If ``grasp`` is unknown.
    """
    library = load_grasps() if library is None else library
    config = GloveConfig() if config is None else config
    g = library.grasp(grasp)
    rng = np.random.default_rng([int(seed), library.names.index(g.key)])
    lower, upper = controlled_limits()
    lo, hi = lower + config.limit_margin, upper - config.limit_margin
    demos = []
    for obj, start_name in DEMO_ORDER:
        goal = np.clip(g.final(obj), lower, upper)
        start = np.clip(
            library.start(start_name) + rng.normal(0.0, config.start_jitter, len(goal)), lo, hi
        )
        via, duration = None, config.open_duration
        if start_name == "closed":
            a = config.aperture(obj)
            via = np.clip(goal + a * (library.start("open") - goal), lo, hi)
            duration = config.closed_duration
        demos.append(_recording(start, goal, via, config, duration, rng, lower, upper))
    return DemonstrationSet(demos, dof_names=CONTROLLED_DOF_NAMES)


def preprocess_grasp_demos(
    demos: DemonstrationSet, config: GloveConfig | None = None
) -> ProcessedDemonstrations:
    """The paper's preprocessing (segment, smooth, differentiate, rescale, shift, M samples)."""
    config = GloveConfig() if config is None else config
    return demos.preprocess(
        n_samples=config.n_samples,
        window_length=config.window_length,
        velocity_threshold=config.velocity_threshold,
    )


def all_grasp_demonstrations(
    grasps: Iterable[str] | None = None,
    *,
    library: GraspLibrary | None = None,
    config: GloveConfig | None = None,
    seed: int = 0,
) -> dict[str, ProcessedDemonstrations]:
    """Preprocessed demonstrations of several grasps (default: all nine), keyed by grasp key."""
    library = load_grasps() if library is None else library
    keys = library.names if grasps is None else tuple(library.grasp(g).key for g in grasps)
    return {
        key: preprocess_grasp_demos(
            grasp_demonstrations(key, library=library, config=config, seed=seed), config
        )
        for key in keys
    }
