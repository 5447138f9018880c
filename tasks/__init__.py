"""Task layers on top of the planners (Cluster-RTSP, DA-TPP)."""
