"""Offline learning (Sec. 4 of the paper).

- :mod:`~drake_dmp.learning.learn`: :func:`learn`, demonstrations to a :class:`PrimitiveSet`.
- :mod:`~drake_dmp.learning.fit`: the constrained nonlinear least squares (6) s.t. (5) of one
  DoF by variable projection and SLSQP, and the trajectory-level refinement.

The MathematicalProgram formulation of the same fit is :mod:`drake_dmp.mathprog.fit`.
Pure numpy/scipy; never imports pydrake.
"""
