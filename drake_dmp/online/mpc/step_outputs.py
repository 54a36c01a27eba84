"""A solved step's outputs from its plan, and the SOLVED check of the plan, in one call.

:func:`step_outputs` returns what :meth:`~drake_dmp.online.mpc.DmpMpc.step` reports from
the plan Γ (F, P+1, D+1) and its predicted states X (F, P, 2) (shifted): the applied
weights λ[k] and λ̃[k], the exact next state ``x[k+1] = Ā x[k] + B̄ (u[k]ᵀλ[k] + λ̃[k])``,
the planned ``x[k+1+P]`` (the ray cast (16) and the systems' prediction output use it),
the predicted states (P, F, 2) and the plan (P+1, F, D+1), positions absolute. With numba
one compiled pass (:func:`~drake_dmp.online.mpc.plan_loops.step_outputs_loops`) also
gives the SOLVED check's largest violation and the smallest weight, so that a plain solved
step makes no further numpy call (some twenty calls of 1-3 µs each before);
:func:`step_outputs_numpy` is the same in numpy (the tests compare the two).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from drake_dmp.compiled import compiled, read_only, writable
from drake_dmp.model.dynamics import zoh_step
from drake_dmp.online.mpc.plan_loops import OUTPUT_HELPERS, step_outputs_loops
from drake_dmp.online.mpc.types import MpcSpec

_NO_LIMITS = np.zeros((0, 2))


class StepOutputs(NamedTuple):
    """Outputs of a solved step (see the module), absolute positions."""

    weights: np.ndarray
    aux: np.ndarray
    next_state: np.ndarray
    end_state: np.ndarray
    predicted_states: np.ndarray
    plan: np.ndarray


def step_outputs_numpy(spec: MpcSpec, xs, u, G, X) -> StepOutputs:
    """:func:`step_outputs` in numpy (the outputs only)."""
    D, P, goal = spec.D, spec.P, spec.goal
    lam0, aux0 = G[:, 0, :D], G[:, 0, D]
    drive = (u[0] * lam0).sum(axis=1) + aux0
    x_next = zoh_step(xs, drive, spec.A_d, spec.B_d)
    drive_end = (u[P] * G[:, P, :D]).sum(axis=1) + G[:, P, D]
    x_end = zoh_step(X[:, -1], drive_end, spec.A_d, spec.B_d)
    pred = X.transpose(1, 0, 2).copy()  # (P, F, 2)
    pred[..., 0] += goal
    x_next[:, 0] += goal
    x_end[:, 0] += goal  # (a new array: zoh_step's)
    return StepOutputs(lam0.copy(), aux0.copy(), x_next, x_end, pred, G.transpose(1, 0, 2).copy())


def step_outputs(spec: MpcSpec, xs, u, Hc, Ec, act, G, X):
    """``(outputs, worst, min λ)``, or None without numba (then use the numpy paths).

    ``worst``: the largest violation of :func:`~drake_dmp.online.mpc.checks.plan_worst`
    (inf with a NaN); ``min λ``: the smallest weight of the plan (the clip of
    :func:`~drake_dmp.online.mpc.checks.clip_weights` applies below -1e-12). The states
    agree with :func:`step_outputs_numpy`'s to rounding (numpy's ``x Āᵀ`` is a BLAS
    product, with fused multiply-adds on this machine; plain products and sums here).
    """
    loops = compiled(step_outputs_loops, OUTPUT_HELPERS)
    if loops is None:
        return None
    F, D, P = spec.F, spec.D, spec.P
    out = StepOutputs(
        np.empty((F, D)), np.empty(F), np.empty((F, 2)), np.empty((F, 2)),
        np.empty((P, F, 2)), np.empty((P + 1, F, D + 1)),
    )  # fmt: skip
    plim, vlim = spec.position_limits, spec.velocity_limits
    worst, low = loops(
        read_only(Hc), read_only(Ec), read_only(act, np.bool_), writable(G), writable(X),
        spec.goal, _NO_LIMITS if plim is None else plim, _NO_LIMITS if vlim is None else vlim,
        D, xs, read_only(u), spec.A_d, spec.B_d, *out,
    )  # fmt: skip
    return out, worst, low
