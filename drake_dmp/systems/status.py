"""Codes on the ``status`` output port of :class:`~drake_dmp.systems.DmpMpcController`.

Status codes on the ``status`` output (element 0; element 1 is the main QP's status):

====  ==========================  ====================================================
code  MpcStatus / QpStatus        meaning
====  ==========================  ====================================================
0     SOLVED / solved             the hard-constrained QP (14)/(15) was solved
1     FALLBACK_SHIFTED            QP failed; previous plan shifted by one step
2     FALLBACK_SOFT               QP failed; constraints softened by penalised slacks
3     FALLBACK_PROJECTOR          both failed; projector DS (8) (λ from (10), λ̃ = 0)
4     INVALID_INPUT               non-finite state input; λ uniform, λ̃ = 0, the state
                                  is held (no NaN leaves the controller)
5     BLOCKED                     solved, but no progress toward the goal for
                                  ``blocked_time`` while an imposed row binds
====  ==========================  ====================================================

QP status codes (element 1): 0 solved, 1 solved inaccurate, 2 infeasible, 3 max_iter,
4 failed, -1 none (invalid input).
"""

from drake_dmp.online.mpc import MpcStatus
from drake_dmp.online.qp import QpStatus

STATUS_CODES = {
    MpcStatus.SOLVED: 0,
    MpcStatus.FALLBACK_SHIFTED: 1,
    MpcStatus.FALLBACK_SOFT: 2,
    MpcStatus.FALLBACK_PROJECTOR: 3,
    MpcStatus.BLOCKED: 5,
}
INVALID_INPUT = 4
QP_CODES = {
    QpStatus.SOLVED: 0,
    QpStatus.SOLVED_INACCURATE: 1,
    QpStatus.INFEASIBLE: 2,
    QpStatus.MAX_ITER: 3,
    QpStatus.FAILED: 4,
}
