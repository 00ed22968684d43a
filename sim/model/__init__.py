"""The plant model: vehicle presets, kinematics, rigid-body dynamics, thrusters, sensors. Pure: no I/O."""
