# A quick check of the whole pipeline: 8 random 2-D obstacle trials (about 10 s).
name: smoke
kind: obstacle_2d
trials: 8
seed: 7
obstacle_2d:
  n_obstacles: [1, 3]
  horizon: [5, 10]
