"""The sim's ground truth on the Zenoh bus: `tidehold/<sysid>/sim/truth`, one `TruthSample` per sim step.

What the plant really did, for ground stations, recorders and tests: the pose and velocities after the step,
the current, the environment's wrench and the thruster forces actually produced (after lag and saturation).
World NED, body FRD, SI.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import zenoh

from sim.model.dynamics import VehicleDynamics
from sim.model.kinematics import rotation_from_quat
from sim.model.vehicle import VehicleModel
from sim.wire.bus import Listened, SessionLater, ZenohEndpoints, encode, key
from sim.wire.schemas import TRUTH_TOPIC, TruthSample

if TYPE_CHECKING:  # for annotations only: the ground tools import the schema without the plant (scipy)
    from sim.plant import Environment, Plant, PlantState

__all__ = ["TruthPublisher", "disturbance_wrench"]

def disturbance_wrench(dyn: VehicleDynamics, plant: Plant, env: Environment, start: PlantState) -> np.ndarray:
    """The environment's wrench on the vehicle over the step that began at `start`, body FRD [N, N·m]."""
    wrench = plant.tau_env.copy()
    if env.coupling == "relative-velocity" and np.any(env.current_ned_m_s):
        current_body = rotation_from_quat(start.quat).T @ env.current_ned_m_s
        wrench += dyn.current_wrench(start.nu_body.tolist(), current_body.tolist())
    return wrench


class TruthPublisher:
    """A step observer of the sim loop (`sim.__main__.simulate`): publishes the plant's truth after each step
    on `tidehold/<sysid>/sim/truth`, congestion control DROP (the sim never waits for a slow subscriber).

    Its session opens in the background (the sim starts before the autopilot's router): steps made before it
    is open, or while no subscriber matches the key, are not published, and `seq` counts the published ones.
    """

    def __init__(self, endpoints: ZenohEndpoints, sysid: int, vehicle: VehicleModel):
        self._key = key(sysid, TRUTH_TOPIC)
        self._dyn = VehicleDynamics(vehicle)
        self._publisher: zenoh.Publisher | None = None
        self._listened: Listened | None = None
        self._seq = 0
        self._session = SessionLater(endpoints, self._declare)

    def _declare(self, session: zenoh.Session) -> None:
        self._publisher = session.declare_publisher(
            self._key, congestion_control=zenoh.CongestionControl.DROP
        )
        self._listened = Listened(self._publisher)

    def __call__(
        self, plant: Plant, env: Environment, start: PlantState, thrust_command_n, armed: bool
    ) -> None:
        """Publish the step `plant` just made from `start` under `env`; nothing while nobody subscribes (the
        sample costs the lockstep's busiest side tens of µs a step)."""
        if self._listened is None or not self._listened.now:
            return
        s = plant.state
        sample = TruthSample(
            seq=self._seq,
            time_usec=round(s.t_s * 1e6),
            pos_ned_m=s.pos_ned_m.tolist(),
            quat=s.quat.tolist(),
            nu_body=s.nu_body.tolist(),
            current_ned_m_s=np.asarray(env.current_ned_m_s, float).tolist(),
            disturbance_body=disturbance_wrench(self._dyn, plant, env, start).tolist(),
            thrust_n=plant.thrusters.thrust_n.tolist(),
            armed=bool(armed),
        )
        self._publisher.put(encode(sample))
        self._seq += 1

    def close(self) -> None:
        self._session.close()
