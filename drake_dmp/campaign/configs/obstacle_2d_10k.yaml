# Issue 8's 2-D campaign: 10,000 random scenarios around the planar demonstrations.
# 1-3 convex polygons (3-7 hull points, radius 0.04-0.18) centred on random points of the
# demonstrations' paths, 30 % of them moving (0.05-0.4 units/s, arriving on the path when
# the demonstration does); starts on 0.8-1.2 x the unit circle, 95-185 deg, outside; P 5-10.
name: obstacle_2d_10k
kind: obstacle_2d
trials: 10000
seed: 2026
obstacle_2d:
  n_obstacles: [1, 3]
  n_vertices: [3, 7]
  radius: [0.04, 0.18]
  path_fraction: [0.15, 0.8]
  center_jitter: 0.05
  moving_probability: 0.3
  speed: [0.05, 0.4]
  horizon: [5, 10]
  start_radius: [0.8, 1.2]
  start_angle_deg: [95.0, 185.0]
  duration: 1.0
  t_end: 1.5
  goal_tolerance: 0.01
  resolve_fallbacks: true
