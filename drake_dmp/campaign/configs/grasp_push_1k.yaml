# Issue 8's grasp campaign: 1,000 grasps (9 types x 2 cylinders x 3 starts, each joint of
# the start perturbed by up to 0.05 rad) in open or closed loop, with 0-2 pushes of a random
# finger joint by 0.1-0.4 rad at 0.1-1.2 s.
name: grasp_push_1k
kind: grasp
trials: 1000
seed: 2026
grasp:
  objects: [large, small]
  starts: [open, closed, pronated]
  modes: [open-loop, closed-loop]
  start_noise: 0.05
  n_pushes: [0, 2]
  push_time: [0.1, 1.2]
  push_size: [0.1, 0.4]
