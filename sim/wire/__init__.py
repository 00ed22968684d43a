"""What the processes and the ground station share: MAVLink framing, signing, tlog, names, ports, bus."""
