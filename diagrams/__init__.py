"""Composed Drake diagrams: 2-D obstacle MPC, LASA, Shadow hand grasping."""
