"""The Shadow hand application (Sec. 6 of the paper): model, scene, grasps, primitives.

- :mod:`~drake_dmp.hand.names`: joint and finger names (no pydrake).
- :mod:`~drake_dmp.hand.assets`: the gymnasium-robotics model converted for Drake (no pydrake).
- :mod:`~drake_dmp.hand.plant`: the hand in a ``MultibodyPlant`` (couplers, gains, filters).
- :mod:`~drake_dmp.hand.scene`: table, cylinders, camera.
- :mod:`~drake_dmp.hand.grasps`: the grasp data (``models/grasps.yaml``) reader (no pydrake).
- :mod:`~drake_dmp.hand.grasp_ik`: grasp configurations by inverse kinematics.
- :mod:`~drake_dmp.hand.regenerate`: rewrite ``grasps.yaml`` from the IK.
- :mod:`~drake_dmp.hand.demonstrations`: glove-like synthetic grasp demonstrations.
- :mod:`~drake_dmp.hand.primitives`: the grasp primitives, learned and cached.
- :mod:`~drake_dmp.hand.squeeze`: fingertip squeeze increments along the contact normals.
- :mod:`~drake_dmp.hand.systems`: the hand's LeafSystems (command, measurement, approach,
  banded closed-loop DMP).
"""
