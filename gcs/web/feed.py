"""What the web ground station hears on the Zenoh bus: every vehicle's latest samples and a plot history.

Subscribes to `tidehold/*/autopilot/control`, `.../autopilot/status` and `tidehold/*/sim/truth`. The Zenoh
callbacks only decode and append (a few µs); the page's update loop reads the results. A payload that does not
decode, or is not well formed (`well_formed`: a system id 1..255 agreeing with its key, a shipped preset as
its vehicle, arrays of the schema's lengths, a finite pose), is counted and dropped: the bus is open to
anyone who can reach it, and a sample naming a file as its vehicle must not make the page read that file.
"""

import math
import threading
from collections import deque
from dataclasses import dataclass, field

import msgspec
import numpy as np
import zenoh

from gcs.bus_tools import decode_sample
from sim.model.kinematics import quat_from_euler
from sim.model.vehicle import preset_names
from sim.model.x12 import ETA
from sim.wire.bus import key, sysid_of
from sim.wire.schemas import (
    CONTROL_TOPIC,
    STATUS_TOPIC,
    TRUTH_TOPIC,
    ControlSample,
    StatusSample,
    TruthSample,
)

__all__ = ["BusFeed", "VehicleFeed", "well_formed"]

HISTORY = 600  # control samples kept per vehicle for the plots
PRESETS = frozenset(preset_names())
MAX_THRUSTERS = 8  # HIL_ACTUATOR_CONTROLS carries the thrusters in 16 channels; the presets have 8


def _lengths_ok(*pairs) -> bool:
    return all(len(values) == n for values, n in pairs)


def well_formed(sysid: int | None, sample) -> bool:
    """Whether a decoded sample on key `tidehold/<sysid>/...` is one the page can draw."""
    if sysid is None or not 1 <= sysid <= 255:
        return False
    if isinstance(sample, StatusSample):
        return sample.sysid == sysid and sample.vehicle in PRESETS and len(sample.thrust_rating_n) <= 16
    if isinstance(sample, ControlSample):
        s = sample
        return _lengths_ok(
            (s.x12, 12), (s.target_ned_m, 3), (s.error, 12), (s.x_delta, 12), (s.x_eps, 12), (s.tau, 6),
            (s.tau_delta, 6), (s.tau_eps, 6),
        ) and len(s.thrust_n) <= MAX_THRUSTERS
    if isinstance(sample, TruthSample):
        s = sample
        return (
            _lengths_ok((s.pos_ned_m, 3), (s.quat, 4), (s.nu_body, 6), (s.current_ned_m_s, 3))
            and all(map(math.isfinite, [*s.pos_ned_m, *s.quat]))
            and len(s.thrust_n) <= MAX_THRUSTERS
        )
    return False


@dataclass
class VehicleFeed:
    """One system id's samples: the latest of each kind and the recent control steps (oldest first)."""

    sysid: int
    status: StatusSample | None = None
    control: ControlSample | None = None
    truth: TruthSample | None = None
    history: deque = field(default_factory=lambda: deque(maxlen=HISTORY))
    received: int = 0
    lost: int = 0  # gaps in the control sequence numbers

    def pose(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(position world NED [m], attitude quaternion body → NED): the truth, else the autopilot's x12."""
        if self.truth is not None:
            return np.array(self.truth.pos_ned_m), np.array(self.truth.quat)
        if self.control is not None and np.all(np.isfinite(self.control.x12[ETA])):
            x = self.control.x12
            return np.array(x[:3]), quat_from_euler(*x[3:6])
        return None


class BusFeed:
    """The subscriptions of the web GCS on an open Zenoh session."""

    def __init__(self, session: zenoh.Session):
        self.vehicles: dict[int, VehicleFeed] = {}
        self.bad_payloads = 0
        self._lock = threading.Lock()
        self._subscribers = [
            session.declare_subscriber(key("*", topic), self._on_sample)
            for topic in (CONTROL_TOPIC, STATUS_TOPIC, TRUTH_TOPIC)
        ]

    def close(self) -> None:
        for s in self._subscribers:
            s.undeclare()

    def sysids(self) -> list[int]:
        return sorted(self.vehicles)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        sysid = sysid_of(str(sample.key_expr))
        try:
            decoded = decode_sample(sample.payload.to_bytes())
        except msgspec.MsgspecError:
            self.bad_payloads += 1
            return
        if not well_formed(sysid, decoded):
            self.bad_payloads += 1
            return
        with self._lock:
            feed = self.vehicles.get(sysid)
            if feed is None:
                feed = self.vehicles[sysid] = VehicleFeed(sysid)
        feed.received += 1
        if isinstance(decoded, ControlSample):
            if feed.control is not None and decoded.seq > feed.control.seq + 1:
                feed.lost += decoded.seq - feed.control.seq - 1
            feed.control = decoded
            feed.history.append(decoded)
        elif isinstance(decoded, StatusSample):
            feed.status = decoded
        elif isinstance(decoded, TruthSample):
            feed.truth = decoded
