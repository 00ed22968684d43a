"""The MAVLink ground-station side of the autopilot: `link.GcsLink`, a component of the process loop.

Nothing is imported here, so that ground tools can use the light modules (identities, mission items, signing)
without loading the link and the autopilot core.
"""
