"""The MAVLink ground-station side of the autopilot: `GcsLink`, a component of the process loop."""

from autopilot.gcs_link.link import COMPONENT_ID, GcsLink, LinkConfig

__all__ = ["COMPONENT_ID", "GcsLink", "LinkConfig"]
