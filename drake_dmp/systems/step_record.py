"""The abstract state of :class:`~drake_dmp.systems.DmpMpcController`: its last update."""

from __future__ import annotations

from dataclasses import dataclass

from drake_dmp.online.mpc import MpcMemory


@dataclass(frozen=True)
class StepRecord:
    """The controller's abstract state: the last step's update (see the class).

    Drake runs unrestricted updates before discrete ones, so the plant's update at t_k
    sees the memory the controller's update at t_k just wrote; the step at k is then
    recomputed from ``before`` (its own input memory), or, when its inputs ``key`` are
    unchanged, ``value`` is reused bitwise. A later step starts from ``after``.

    Attributes:
        k: Step index of that update (-1: none yet).
        before: The memory step k started from.
        after: The memory it left (the next step starts from it).
        key: Step k's inputs ``(x, R, u, constraints)``.
        value: Step k's cached outputs.
    """

    k: int = -1
    before: MpcMemory | None = None
    after: MpcMemory | None = None
    key: tuple = ()
    value: dict | None = None

    def __deepcopy__(self, memo: dict) -> StepRecord:
        """The record itself: it is never modified (each update makes a new one)."""
        return self
