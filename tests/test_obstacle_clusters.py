"""Obstacles that overlap or nearly touch, gone round as one (clusters.py, cluster_rows.py).

The closed-loop cases are a V of two thin bars on the planar problem's diagonal path, its
notch opening toward the start: going round each bar separately, the state runs into the
notch and stops there (BLOCKED, 0.79 from the goal, measured with the clusters switched
off); on the cluster's hull it goes round the V to the goal. Clusters are an option of
DmpMpc (``clusters=True``), off by default: with them a T of two boxes
(``test_mpc_mutants::test_wall_whose_top_way_is_shut_is_rounded_below``) held the state
against its hull, BLOCKED, where going round each box reaches the goal.
"""

import dataclasses

import numpy as np
import pytest
from planar import GOAL, start_state

from drake_dmp.online.clusters import (
    GAP,
    HullFace,
    clusters_outside,
    obstacle_clusters,
    obstacle_gap,
)
from drake_dmp.online.mpc import DmpMpc, MpcStatus
from drake_dmp.online.mpc.cluster_rows import attach_hull_rows, recheck_hulls
from drake_dmp.online.mpc.faces import PUSH, Support, cast_faces, polygon_vertices
from drake_dmp.online.obstacles import Polytope

APEX = np.array([0.55, 0.55])
NOTCH = APEX - 0.12 * np.array([1.0, 1.0])  # inside the V's hull, outside both bars


def bar(a, b, width=0.03, velocity=None):
    """A thin rectangle of half width ``width`` round the segment a→b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = (b - a) / np.linalg.norm(b - a)
    n = width * np.array([-d[1], d[0]])
    return Polytope.from_vertices_2d(np.array([a + n, b + n, b - n, a - n]), velocity=velocity)


def vee(gap=0.0, spread=0.5, length=0.3, velocity=None):
    """Two bars from APEX back toward the start, ``spread`` rad apart; with ``gap`` > 0 the
    second moved across the path until the slit between them is ``gap`` wide (else they
    overlap at the apex)."""
    axes = [np.array([np.cos(a), np.sin(a)]) for a in 1.25 * np.pi + np.array([1, -1]) * spread / 2]
    across = axes[1] - axes[0]

    def pair(shift):
        tips = (APEX, APEX + shift * across)
        return [bar(t, t + length * u, velocity=velocity) for t, u in zip(tips, axes, strict=True)]

    if gap <= 0.0:
        return pair(0.0)
    lo, hi = 0.0, 1.0
    for _ in range(60):  # bisection on the shift
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if obstacle_gap(*pair(mid)) < gap else (lo, mid)
    return pair(hi)


def _distance_by_sampling(a, b, n=400):
    """The least distance between the boundaries of two polygons from dense samples."""

    def boundary(p):
        V = polygon_vertices(p)
        c = V.mean(axis=0)
        V = V[np.argsort(np.arctan2(*(V - c).T[::-1]))]
        s = np.linspace(0, 1, n)[:, None]
        return np.vstack([V[i] + s * (V[(i + 1) % len(V)] - V[i]) for i in range(len(V))])

    A, B = boundary(a), boundary(b)
    return np.min(np.linalg.norm(A[:, None] - B[None], axis=2))


def test_gap_is_the_distance_between_the_polygons_and_negative_when_they_overlap():
    a = Polytope.regular_polygon([0.0, 0.0], 0.2, 5, rotation=0.3)
    for center in ([0.5, 0.1], [0.3, -0.35], [0.45, 0.45]):
        b = Polytope.regular_polygon(center, 0.15, 4, rotation=0.1)
        assert obstacle_gap(a, b) == pytest.approx(_distance_by_sampling(a, b), abs=2e-4)
        assert obstacle_gap(a, b) > 0.0
    assert obstacle_gap(a, Polytope.box([0.1, -0.1], [0.5, 0.1])) < 0.0
    unit = Polytope.box([0.0, 0.0], [1.0, 1.0])
    touching = Polytope.box([1.0, 0.2], [2.0, 0.5])
    assert obstacle_gap(unit, touching) == pytest.approx(0.0, abs=1e-9)


def test_clusters_join_overlapping_and_nearly_touching_obstacles_transitively():
    a = Polytope.box([0.0, 0.0], [1.0, 1.0])
    b = Polytope.box([1.0 + 0.5 * GAP, 0.0], [2.0, 1.0])  # a slit narrower than GAP
    c = Polytope.box([1.5, 0.5], [3.0, 2.0])  # overlaps b only
    far = Polytope.box([1.0 + 2 * GAP, 5.0], [2.0, 6.0])
    (cluster,) = obstacle_clusters([a, far, b, c])
    assert cluster.members == (0, 2, 3)
    # the hull contains every member's vertices and has the union's outer vertices
    for ob in (a, b, c):
        assert np.all(cluster.hull.face_residuals(ob.vertices()) <= 1e-9)
    assert {tuple(v) for v in np.round(cluster.hull.vertices(), 9)} >= {(0.0, 0.0), (3.0, 2.0)}
    # a gap of 2 GAP is open; with a margin it closes (both shapes inflated by it)
    apart = Polytope.box([1.0 + 2 * GAP, 0.0], [2.0, 1.0])
    assert obstacle_clusters([a, apart]) == ()
    assert obstacle_clusters([a, apart], margin=0.6 * GAP)[0].members == (0, 1)


def test_bad_cluster_arguments_are_named():
    box = Polytope.box([0.0, 0.0], [1.0, 1.0])
    with pytest.raises(TypeError, match=r"obstacles\[1\] must be a Polytope; got str"):
        obstacle_clusters([box, "box"])
    with pytest.raises(ValueError, match="margin must be"):
        obstacle_clusters([box], margin=-1.0)
    with pytest.raises(ValueError, match="gap must be"):
        obstacle_clusters([box], gap=-0.1)
    with pytest.raises(TypeError, match="gap must be"):
        obstacle_clusters([box], gap="wide")


def test_only_obstacles_moving_together_are_clustered():
    v = np.array([0.2, 0.0])
    a, b = vee(velocity=v)
    (cluster,) = obstacle_clusters([a, b])
    assert np.array_equal(cluster.hull.velocity, v)
    slit = vee(gap=0.5 * GAP, velocity=v)
    assert 0.0 < obstacle_gap(*slit) < GAP
    assert obstacle_clusters(slit)[0].members == (0, 1)
    other = vee()[1]  # static: the gap changes with time
    assert obstacle_clusters([a, other]) == ()
    box3 = Polytope.box(np.zeros(3), np.ones(3))
    assert obstacle_clusters([box3, Polytope.box(np.full(3, 0.5), np.full(3, 2.0))]) == ()


def test_a_slit_the_state_passes_stays_open(primitives):
    """A 2 mm slit at the apex (twice GAP): not clustered, and the state goes through it
    (its closest approach to the apex is the bars' half width) without entering a bar."""
    bars = vee(gap=2e-3)
    assert obstacle_clusters(bars) == ()
    mpc = DmpMpc(primitives, dt=0.01, horizon=8, goal=GOAL, obstacles=bars)
    q = mpc.run(start_state(primitives, 0), 150).trajectory.positions
    assert np.linalg.norm(q[-1] - GOAL) < 0.01
    assert np.min(np.linalg.norm(q - APEX, axis=1)) < 0.035
    assert all(np.min(b.signed_distance(q)) >= -1e-6 for b in bars)


def test_a_state_in_the_notch_keeps_the_members_own_rows():
    (cluster,) = obstacle_clusters(vee())
    assert clusters_outside([cluster], np.array([0.0, 0.0]), 0.0) == (cluster,)
    assert clusters_outside([cluster], NOTCH, 0.0) == ()


def test_each_member_keeps_a_row_that_separates_it():
    """Cast toward the notch: each bar the ray hits gets a row, now the hull's (a face
    index of the bar before), and each bar lies on that row's obstacle side."""
    bars = vee()
    clusters = obstacle_clusters(bars)
    q, qdot = np.array([0.3, 0.3]), np.array([1.0, 1.0])  # down the notch
    x = np.column_stack([q, qdot])
    for choice in ("goal_aware", "release", "silhouette"):
        own = [{}, {}]
        cast_faces(bars, 5, 0.01, x, GOAL, own, choice)
        faces = [dict(f) for f in own]
        attach_hull_rows(bars, clusters, 5, 0.01, x, GOAL, faces, choice)
        assert all(5 in f for f in own)  # the ray down the notch hits both bars
        for o, ob in enumerate(bars):
            row = faces[o][5]
            assert isinstance(row, HullFace | Support)
            n, b = np.array(row.normal), row.offset
            assert np.all(ob.vertices() @ n - b <= 1e-9)  # the bar on the obstacle side
            assert n @ NOTCH - b < 0.0  # the notch shut off
            assert n @ q - b > (-PUSH if isinstance(row, Support) else 0.0)  # (turned lines)
        assert faces != own
    paper = [{5: 0}, {5: 1}]
    attach_hull_rows(bars, clusters, 5, 0.01, x, GOAL, paper, "paper")
    assert paper == [{5: 0}, {5: 1}]  # the paper's hit faces are never replaced


def test_a_plan_into_the_notch_gets_the_hull_row_at_the_recheck():
    bars = vee()
    clusters = obstacle_clusters(bars)
    notch = NOTCH
    assert not any(b.contains(notch) for b in bars)
    x = np.column_stack([[0.2, 0.2], [1.0, 1.0]])
    plan = np.linspace([0.3, 0.3], notch, 4)  # q[k+1..k+4], the first outside the hull
    X = np.zeros((2, 4, 2))
    X[..., 0] = (plan - GOAL).T
    faces = [{}, {}]
    assert recheck_hulls(clusters, GOAL, 0.01, 0, x, X, faces, "release")
    assert set(faces[1]) == set()  # the first member carries it
    (_t, row), *_ = sorted(faces[0].items())
    n = np.array(row.normal)
    assert n @ notch - row.offset < 0.0 < n @ plan[0] - row.offset
    assert not recheck_hulls(clusters, GOAL, 0.01, 0, x, X[:, :1], faces, "release")


def _run(primitives, obstacles, clustered=True, n=150):
    mpc = DmpMpc(primitives, dt=0.01, horizon=8, goal=GOAL, obstacles=obstacles, clusters=clustered)
    roll = mpc.run(start_state(primitives, 0), n)
    q = roll.trajectory.positions
    depth = max(-float(np.min(ob.signed_distance(q))) for ob in obstacles)
    return float(np.linalg.norm(q[-1] - GOAL)), roll.statuses, depth


def test_the_state_goes_round_a_vee_instead_of_into_its_notch(primitives):
    bars = vee()
    distance, statuses, depth = _run(primitives, bars)
    assert distance < 0.01
    assert MpcStatus.BLOCKED not in statuses
    assert depth <= 1e-6
    stuck, statuses, depth = _run(primitives, bars, clustered=False)
    assert stuck > 0.5
    assert MpcStatus.BLOCKED in statuses
    assert depth <= 1e-6


@pytest.mark.parametrize(("trial", "was"), [(263, 0.647), (2003, 0.307)])
def test_campaign_trials_that_stopped_in_a_notch_reach_the_goal(trial, was):
    """``obstacle_2d_10k`` trials with two touching static polygons: going round each one
    the state stopped in the notch between them (BLOCKED, ``was`` from the goal, measured
    on main 9cf6cf6 by the same replay); round their hull it reaches the goal."""
    from drake_dmp.campaign import example_config, load_config
    from drake_dmp.campaign.engine import run_trial

    config = load_config(example_config("obstacle_2d_10k"))
    config = dataclasses.replace(
        config, obstacle_2d=dataclasses.replace(config.obstacle_2d, clusters=True)
    )
    row = run_trial(config, trial)
    assert row["reached"]
    assert row["steps_blocked"] == 0
    assert row["n_penetrating_samples"] == 0
    assert row["n_clipping_segments"] == 0
    assert row["fallback_steps"] == 0


def test_clusters_are_an_option_off_by_default(primitives):
    bars = vee()
    assert DmpMpc(primitives, dt=0.01, horizon=8, goal=GOAL, obstacles=bars)._clusters == ()
    on = DmpMpc(primitives, dt=0.01, horizon=8, goal=GOAL, obstacles=bars, clusters=True)
    assert on._clusters[0].members == (0, 1)
    with pytest.raises(TypeError, match="clusters must be a bool; got str"):
        DmpMpc(primitives, dt=0.01, horizon=8, goal=GOAL, obstacles=bars, clusters="yes")
