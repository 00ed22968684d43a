"""Names both sides of a link use: the autopilot's modes and its controllers (the values of `CTRL`)."""

import enum

CONTROLLERS = ("lqr", "smc", "coc-paper", "coc")


class Mode(enum.Enum):
    """The autopilot's modes; the GCS identities map them to ArduSub or PX4 mode numbers."""

    MANUAL = "MANUAL"  # pilot input → body wrench, no controller
    STABILIZE = "STABILIZE"  # attitude held; pilot forces and yaw moment
    DEPTH_HOLD = "DEPTH_HOLD"  # attitude and depth held; pilot surge/sway forces, yaw moment, depth rate
    POSITION_HOLD = "POSITION_HOLD"  # the pose where the mode was entered
    GUIDED = "GUIDED"  # the GCS's target
    AUTO = "AUTO"  # the mission's waypoints
    CIRCLE = "CIRCLE"  # round a centre ahead, facing it (ArduSub's CIRCLE)
    SURFACE = "SURFACE"  # up to the surface, attitude held, the pilot's surge, sway and yaw (ArduSub's)

    @property
    def pilot(self) -> bool:
        """Whether the pilot's sticks act in this mode (in POSITION_HOLD they move the held pose, in SURFACE
        all but the throttle act)."""
        return self in (Mode.MANUAL, Mode.STABILIZE, Mode.DEPTH_HOLD, Mode.POSITION_HOLD, Mode.SURFACE)
