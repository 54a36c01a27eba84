"""Drake ``MathematicalProgram`` formulations: reference and alternative solver paths.

- :mod:`~drake_dmp.mathprog.fit`: the fit (6) s.t. (5) through SNOPT/IPOPT.
- :mod:`~drake_dmp.mathprog.qp`: QP backends through ``MathematicalProgram`` (OSQP, Clarabel).
"""
