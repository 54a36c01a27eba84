"""Online motion generation (Sec. 5 of the paper).

- :mod:`~drake_dmp.online.references`: reference states R[k] and forcing terms over a window.
- :mod:`~drake_dmp.online.projector`: the convex-combination QP (10).
- :mod:`~drake_dmp.online.generalization`: the implicit DS (8), :func:`generalize`.
- :mod:`~drake_dmp.online.obstacles`: convex obstacles and the ray-cast LP (16).
- :mod:`~drake_dmp.online.qp`: the QP backend protocol (OSQP, DAQP) with a never-raise contract.
- :mod:`~drake_dmp.online.mpc`: the receding-horizon MPC (11)-(15).

Pure numpy/scipy; never imports pydrake (the Drake QP backends are in :mod:`drake_dmp.mathprog`).
"""
