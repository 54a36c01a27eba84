"""The DMP model (Sec. 2 of the paper): parameters, basis, dynamics, learned primitives.

- :mod:`~drake_dmp.model.config`: :class:`DmpConfig`, the paper's Table 1 defaults.
- :mod:`~drake_dmp.model.basis`: Gaussian basis (3) and the constraints (5).
- :mod:`~drake_dmp.model.dynamics`: transformation system (2), its exact zero-order-hold step.
- :mod:`~drake_dmp.model.primitives`: :class:`PrimitiveSet` (the learned data) and
  :class:`Trajectory`.

Pure numpy/scipy; never imports pydrake.
"""
