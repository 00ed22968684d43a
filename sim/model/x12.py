"""The slots of the controllers' 12-state x12 = [η; ν]: world NED position [m], zyx Euler angles [rad], body
FRD linear [m/s] and angular [rad/s] velocities. Code indexes x12 by these names, not by bare numbers."""

NORTH, EAST, DOWN, ROLL, PITCH, YAW, SURGE, SWAY, HEAVE, ROLL_RATE, PITCH_RATE, YAW_RATE = range(12)
POS = slice(NORTH, DOWN + 1)  # x, y, z: the position, world NED [m]
ETA = slice(NORTH, YAW + 1)  # the pose: position and Euler angles
NU = slice(SURGE, YAW_RATE + 1)  # the body FRD velocities
