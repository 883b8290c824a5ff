"""What viewers draw: the robot's link frames (tf), the live Foxglove view, the scene of a walk."""
