# d-Cluster-RTSP scenario for the pipe cells: a ball flies in from the side, crosses in front of
# the pipes and leaves (scripted, constant speed).
obstacle:
  model: scripted
  shape: {type: sphere, radius: 0.1}
  speed: 0.2
  waypoints: [[0.6, -1.2, 0.6], [0.6, 0.0, 0.45], [0.6, 1.2, 0.6]]
sensing_period_s: 0.05
