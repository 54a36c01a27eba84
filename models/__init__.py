"""Robot and scene descriptions and grasp data (installed as ``drake_dmp.models``)."""
