"""The coupling rows of each MPC step: fixed half-spaces, obstacle faces and extra rows.

Every prediction step has the same ``C = len(constraints) + (2 if swept else 1)
len(obstacles) + n_extra`` slots (the formulations' sparsity is fixed at construction);
an inactive slot has zero coefficients. :class:`ConstraintSlots` builds them per step in
shifted coordinates (``q - goal``) and keeps two pure caches: the fixed constraints'
activity for blocks of steps, and, when only fixed constraints exist, the read-only slots
of the last activity pattern (shared by the steps with the same pattern).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from drake_dmp.online.mpc.faces import face_rows
from drake_dmp.online.mpc.types import StateConstraint
from drake_dmp.online.obstacles import Polytope

#: Steps whose fixed-constraint activity :meth:`ConstraintSlots.activity` computes at once.
ACTIVITY_BLOCK = 256


class ConstraintSlots:
    """The slots (P, C, F) of every step (module docstring).

    Args:
        constraints: Fixed half-spaces with activity intervals (checked by the controller).
        obstacles: Checked obstacles.
        n_extra: Slots per step for the rows passed to each step.
        P: Preview window (steps).
        dt: Control period (s).
        goal: (F,) goal of the shifted coordinates.
        swept: Two slots per obstacle (the face of t and, swept, of t+1).
        margin: Clearance of the obstacle rows.
    """

    def __init__(
        self,
        constraints: Sequence[StateConstraint],
        obstacles: Sequence[Polytope],
        n_extra: int,
        *,
        P: int,
        dt: float,
        goal: np.ndarray,
        swept: bool,
        margin: float,
    ) -> None:
        F = goal.shape[0]
        self.constraints, self.obstacles, self.n_extra = tuple(constraints), obstacles, n_extra
        self.P, self.F, self.dt, self.goal = P, F, dt, goal
        self.swept, self.margin = swept, margin
        self.per_obstacle = 2 if swept else 1
        self.C = len(self.constraints) + self.per_obstacle * len(obstacles) + n_extra
        self._window_steps = np.arange(P)
        self._fixed = (  # the constraints as arrays: normals, offsets, t_start, t_end - 1e-12
            np.array([c.normal for c in self.constraints]).reshape(-1, F),
            np.array([c.offset for c in self.constraints], dtype=float),
            np.array([c.t_start for c in self.constraints], dtype=float) - 1e-12,
            np.array([c.t_end for c in self.constraints], dtype=float) - 1e-12,
        )
        self._fixed_last = None  # (run of activity, slots) of the last rows() (fixed only)
        self._activity_block = None  # (k0, activity (K, P, Cf), run index (K,))
        self._runs = 0  # run indices handed out so far (unique per object)
        self._reported = None  # (Hc, Ec, act) of the last step and its reported rows

    @property
    def segment_slots(self) -> tuple[int, ...]:
        """The slots of the swept faces (the face of t+1 on the sample at t), if swept."""
        if not self.swept:
            return ()
        c = len(self.constraints)
        return tuple(c + 2 * o + 1 for o in range(len(self.obstacles)))

    def check_extra(self, extra):
        """The extra rows ``(H (P, n_extra, F), E (P, n_extra))`` checked, or None."""
        if extra is None:
            return None
        if self.n_extra == 0:
            raise ValueError("extra_constraints given but n_extra_constraints is 0")
        Hx, Ex = (np.asarray(a, dtype=float) for a in extra)
        want = ((self.P, self.n_extra, self.F), (self.P, self.n_extra))
        if (Hx.shape, Ex.shape) != want or not (
            np.all(np.isfinite(Hx)) and np.all(np.isfinite(Ex))
        ):
            raise ValueError(
                f"extra_constraints must be finite with shapes {want}; got {(Hx.shape, Ex.shape)}"
            )
        return Hx, Ex

    def activity(self, k):
        """Activity (P, Cf) of the fixed constraints over the window of step k, and its run.

        Computed for blocks of steps at once (the same arithmetic per step); steps of one
        block with the same activity as the step before share a run index.
        """
        blk = self._activity_block
        if blk is None or not blk[0] <= k < blk[0] + len(blk[2]):
            _cn, _co, cs, ce = self._fixed
            ks = np.arange(k, k + ACTIVITY_BLOCK)
            t = (ks[:, None] + 1 + self._window_steps) * self.dt  # (K, P)
            on = (t[..., None] >= cs) & (t[..., None] < ce)  # (K, P, Cf)
            new_run = np.r_[True, np.any(on[1:] != on[:-1], axis=(1, 2))]
            run = self._runs + np.cumsum(new_run)
            self._runs = int(run[-1]) + 1
            blk = self._activity_block = (k, on, run)
        return blk[1][k - blk[0]], int(blk[2][k - blk[0]])

    def rows(self, k, extra, faces):
        """Slots (P, C, F), offsets (P, C) in shifted coordinates and the active mask."""
        P, C, F = self.P, self.C, self.F
        c = len(self.constraints)
        only_fixed = not self.obstacles and extra is None and c == C
        if c:
            cn, co, _cs, _ce = self._fixed
            on, run = self.activity(k)  # (P, Cf)
            last = self._fixed_last
            if only_fixed and last is not None and last[0] == run:
                return last[1]  # the same slots as the last call (read-only arrays)
        Hc, Ec, act = np.zeros((P, C, F)), np.zeros((P, C)), np.zeros((P, C), dtype=bool)
        if c:
            Hc[:, :c] = np.where(on[..., None], cn, 0.0)
            Ec[:, :c] = np.where(on, co, 0.0)
            act[:, :c] = on
        if self.obstacles:  # per obstacle: the face of t (and, swept, the face of t+1)
            n_o = self.per_obstacle * len(self.obstacles)
            Hc[:, c : c + n_o], Ec[:, c : c + n_o], act[:, c : c + n_o] = face_rows(
                self.obstacles, faces, k, P, self.dt, swept=self.swept, margin=self.margin
            )
            c += n_o
        if extra is not None:
            Hx, Ex = extra
            on = np.any(Hx != 0, axis=-1)
            Hc[:, c:] = Hx
            Ec[:, c:] = np.where(on, Ex, 0.0)
            act[:, c:] = on
        Ec = Ec + Hc @ self.goal  # to shifted coordinates
        if only_fixed and c:
            for a in (Hc, Ec, act):
                a.setflags(write=False)
            self._fixed_last = (run, (Hc, Ec, act))
        return Hc, Ec, act

    def reported(self, Hc, Ec, act):
        """The step's rows as :class:`MpcStep` reports them: normals, absolute offsets, mask.

        Offsets back to absolute coordinates, ``hᵀq + (e_s - hᵀg)``, zero where inactive.
        The read-only slots of fixed constraints (:meth:`rows`) give read-only rows, shared
        by the steps with the same slots.
        """
        last = self._reported
        if last is not None and last[0] is Hc and last[1] is Ec and last[2] is act:
            return last[3]
        rows = (Hc.copy(), np.where(act, Ec - Hc @ self.goal, 0.0), act.copy())
        if not (Hc.flags.writeable or Ec.flags.writeable or act.flags.writeable):
            for a in rows:
                a.setflags(write=False)
            self._reported = (Hc, Ec, act, rows)
        return rows
