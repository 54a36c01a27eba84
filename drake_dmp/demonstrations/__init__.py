"""Demonstrations in (Sec. 3 and 6 of the paper): recordings, preprocessing, loaders, data sets.

- :mod:`~drake_dmp.demonstrations.recordings`: :class:`Demonstration`,
  :class:`DemonstrationSet`, :class:`ProcessedDemonstrations`.
- :mod:`~drake_dmp.demonstrations.preprocessing`: segmentation, smoothing, differentiation,
  time rescaling, goal shift, resampling.
- :mod:`~drake_dmp.demonstrations.io`: CSV and NPZ loaders.
- :mod:`~drake_dmp.demonstrations.synthetic`: minimum-jerk demonstrations.
- :mod:`~drake_dmp.demonstrations.lasa`: the LASA handwriting data set, read offline.

Pure numpy/scipy; never imports pydrake.
"""
