# d-Cluster-RTSP scenario: a quadrotor-sized box on a seeded random walk in front of the KR6 of
# cells A-D (thesis Fig. 7.7), kept 0.35 m from the base axis so that the arm can always move away.
obstacle:
  model: random_walk
  shape: {type: box, size: [0.3, 0.3, 0.1]}
  speed: 0.25
  region: {low: [0.5, -0.6, 0.05], high: [1.0, 0.6, 0.9]}
  seed: 0
sensing_period_s: 0.05
