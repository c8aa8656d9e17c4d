"""The virtual robot: the robot's parts as 3D geometry (:mod:`.geometry`), for the
viewer that verifies a program off-line."""
