"""Thin Drake systems around the numeric core (each docstring opens with its port block)."""

from drake_dmp.systems.canonical import CanonicalSystem
from drake_dmp.systems.dmp_bank import DmpBank
from drake_dmp.systems.generalized_dmp import GeneralizedDmp
from drake_dmp.systems.mpc_controller import DmpMpcController
from drake_dmp.systems.obstacle_extractor import ObstacleConstraintExtractor
from drake_dmp.systems.projector import ConvexCombinationProjector

__all__ = [
    "CanonicalSystem",
    "ConvexCombinationProjector",
    "DmpBank",
    "DmpMpcController",
    "GeneralizedDmp",
    "ObstacleConstraintExtractor",
]
