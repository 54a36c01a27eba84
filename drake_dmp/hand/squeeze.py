"""Squeeze increments: joint steps that move each contact fingertip along its contact normal."""

from __future__ import annotations

import logging

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from drake_dmp.hand.names import CONTROLLED_DOF_NAMES, FINGERS, JOINT_PREFIX

_log = logging.getLogger(__name__)


def fingertip_normal_increments(
    plant, hand, object_body, plant_context, q_final: np.ndarray, fingers
) -> tuple[np.ndarray, np.ndarray]:
    """Joint increments that move each contact fingertip along its contact normal.

    For each contact fingertip at the final configuration: the closest points between its
    distal capsule and the object, the contact normal n (object to fingertip) and the
    translational Jacobian J of the fingertip's closest point over that finger's flexion
    joints (controlled DoF, J0 through the coupler; abduction J3/LFJ4 excluded, all thumb
    joints). ``-Jᵀn / |Jᵀn|²`` is the least-norm increment per metre towards the object.

    Args:
        plant: Finalized plant.
        hand: :class:`drake_dmp.hand.plant.ShadowHand`.
        object_body: The cylinder's body.
        plant_context: A plant context (of a diagram with the SceneGraph) with the object at
            its grasp pose and the arm (if any) at 0; the hand positions are overwritten.
        q_final: Final configuration (20,).
        fingers: Contact fingertip keys.

    Returns:
        ``(per_metre, gaps)``: shape (K, 20) increments per metre of motion into the object
        and the K fingertips' signed distances, m.
    """
    instance = hand.model_instance
    plant.SetPositions(plant_context, instance, hand.to_positions(q_final))
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    inspector = query.inspector()
    (object_id,) = plant.GetCollisionGeometriesForBody(object_body)
    per_metre, gaps = np.zeros((len(fingers), len(CONTROLLED_DOF_NAMES))), np.zeros(len(fingers))
    for k, finger in enumerate(fingers):
        body = plant.GetBodyByName(JOINT_PREFIX + FINGERS[finger], instance)
        (tip_id,) = plant.GetCollisionGeometriesForBody(body)
        r = query.ComputeSignedDistancePairClosestPoints(tip_id, object_id)
        # nhat_BA_W points from B to A.
        if r.id_A == tip_id:
            p_GC, normal = r.p_ACa, np.asarray(r.nhat_BA_W)
        else:
            p_GC, normal = r.p_BCb, -np.asarray(r.nhat_BA_W)
        p_BC = inspector.GetPoseInFrame(tip_id) @ p_GC
        J = plant.CalcJacobianTranslationalVelocity(
            plant_context, JacobianWrtVariable.kV, body.body_frame(), p_BC,
            plant.world_frame(), plant.world_frame(),
        )  # fmt: skip
        J_hand = np.column_stack([plant.GetVelocitiesFromArray(instance, row) for row in J]).T
        J_c = J_hand @ hand.coupling  # 3 x 20 controlled DoF
        prefix = finger.upper()
        mask = np.array(
            [
                n.startswith(prefix) and (prefix == "TH" or n[2:] not in ("J3", "J4"))
                for n in CONTROLLED_DOF_NAMES
            ]
        )
        grad = J_c[:, mask].T @ normal  # d(normal distance)/dq
        gaps[k] = r.distance
        if np.any(grad):
            per_metre[k, mask] = -grad / (grad @ grad)
        _log.debug("%s: gap %.2e m, |dn/dq| %.3f m/rad", finger, r.distance, np.linalg.norm(grad))
    return per_metre, gaps


def _capped(rows: np.ndarray, distances: np.ndarray, max_step: float) -> np.ndarray:
    """Σ_k rows[k] distances[k], each finger's step scaled to at most ``max_step`` per joint."""
    total = np.zeros(rows.shape[1])
    for row, d in zip(rows, distances, strict=True):
        step = row * d
        largest = np.abs(step).max(initial=0.0)
        total += step if largest <= max_step else step * (max_step / largest)
    return total


def squeeze_increment(
    plant,
    hand,
    object_body,
    plant_context,
    q_final: np.ndarray,
    fingers,
    depth: float,
    *,
    clearance: float = 0.0,
    max_step: float = 0.04,
) -> tuple[np.ndarray, np.ndarray]:
    """The pre-grasp clearance and the squeeze Δq (20,) of the contact ``fingers``.

    See :func:`fingertip_normal_increments`. The clearance moves each contact fingertip
    ``clearance`` away from the object along the normal (held during the approach), the
    squeeze moves it its remaining gap plus ``depth`` into it (the paper's "empiric small
    increment", Sec. 6.2). Each finger's step is scaled down to at most ``max_step`` per joint
    (a fingertip whose joints hardly move it along the normal would otherwise get a large
    increment); the squeezed configuration is clipped to the joint limits.

    Returns:
        ``(open_offset, squeeze)``, each (20,), rad, relative to ``q_final``.
    """
    rows, gaps = fingertip_normal_increments(
        plant, hand, object_body, plant_context, q_final, fingers
    )
    opening = _capped(rows, np.full(len(gaps), -float(clearance)), max_step)
    squeeze = _capped(rows, np.maximum(gaps, 0.0) + depth, max_step)
    squeeze = np.clip(q_final + squeeze, hand.position_lower, hand.position_upper) - q_final
    opening = np.clip(q_final + opening, hand.position_lower, hand.position_upper) - q_final
    return opening, squeeze
