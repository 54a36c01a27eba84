"""The Franka Panda arm: assets converted from gymnasium-robotics, plant, task-space control."""
