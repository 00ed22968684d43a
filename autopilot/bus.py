"""The autopilot's publisher on the Zenoh state bus: a component of the process loop (docs/internals.md).

After every control step it puts a `ControlSample` on `tidehold/<sysid>/autopilot/control`; on the wall-clock
timer a `StatusSample` on `.../autopilot/status` at 2 Hz. Both publishers are declared once with congestion
control DROP: a put only queues bytes for Zenoh's own threads and never waits for a subscriber, so a slow or
absent ground station cannot slow the control loop (benchmarks/bench_bus.py measures it).
"""

import math
import sys
import time
from collections.abc import Callable

import zenoh

from autopilot.app import Component
from autopilot.telemetry import control_sample
from sim.wire.bus import BusError, Listened, encode, endpoints_from_args, exposure_warning, key, open_session
from sim.wire.schemas import CONTROL_TOPIC, STATUS_TOPIC, StatusSample

__all__ = ["STATUS_PERIOD_S", "BusPublisher", "open_bus"]

STATUS_PERIOD_S = 0.5


class BusPublisher(Component):
    """Publishes one autopilot's control steps and status.

    Parameters
    ----------
    session : an open Zenoh session; the publisher closes it with itself
    core : the AutopilotCore to read
    sysid : MAVLink system id, the `<sysid>` of the keys
    """

    def __init__(self, session: zenoh.Session, core, sysid: int):
        self.session = session
        self.core = core
        self.sysid = sysid
        drop = zenoh.CongestionControl.DROP
        self._control = session.declare_publisher(key(sysid, CONTROL_TOPIC), congestion_control=drop)
        self._status = session.declare_publisher(key(sysid, STATUS_TOPIC), congestion_control=drop)
        self._listened = Listened(self._control)
        self.seq = 0  # control samples published
        self.steps = 0  # control steps, published or not (nobody subscribed)
        self._last_frame_s: float | None = None
        self._next_status_s = -math.inf
        self.refused: Callable[[], dict[str, int]] = dict  # refused packets by reason (the GCS link's)

    def after_control_step(self, now_s: float) -> None:
        period_us = 0.0 if self._last_frame_s is None else (now_s - self._last_frame_s) * 1e6
        self._last_frame_s = now_s
        self.steps += 1
        if not self._listened.now:  # nobody listens: spare the step its sample
            return
        loop_us = (time.monotonic() - now_s) * 1e6
        self._control.put(encode(control_sample(self.seq, self.core, loop_us, period_us)))
        self.seq += 1

    def on_timer(self, now_s: float) -> None:
        if now_s >= self._next_status_s:
            self._next_status_s = now_s + STATUS_PERIOD_S
            self._status.put(encode(self.status(now_s)))

    def status(self, now_s: float) -> StatusSample:
        """The status sample at wall time now_s (`time.monotonic()`)."""
        core, s = self.core, self.core.settings
        frame_age_s = math.inf if self._last_frame_s is None else now_s - self._last_frame_s
        return StatusSample(
            sysid=self.sysid,
            vehicle=core.vehicle.name,
            time_usec=int(core.time_usec),
            mode=core.mode.value,
            armed=bool(core.armed),
            controller=core.controller_name,
            failsafes=[] if core.failsafe is None else [core.failsafe],
            sim_frame_age_s=frame_age_s,
            frames=self.steps,
            thrust_rating_n=core.vehicle.thrusters.rating_n.tolist(),
            control_rate_hz=float(core.vehicle.control_rate_hz),
            params={
                "LQR_R": s.r_weight,
                "SMC_C": s.smc_c,
                "SMC_RHO": s.smc_rho,
                "SMC_BLAYER": s.smc_boundary_layer,
                "COC_DET_LOG10": math.log10(s.coc_det_threshold),
                "CTRL_BLEND_S": core.blend_s,
            },
            refused=self.refused(),
        )

    def close(self) -> None:
        self._listened.undeclare()
        self._control.undeclare()
        self._status.undeclare()
        self.session.close()


def open_bus(args, core, sysid: int) -> BusPublisher | None:
    """The bus publisher of the autopilot process from its --zenoh-* options
    (`sim.wire.bus.add_zenoh_arguments`).

    With the default endpoint already taken (another autopilot on this instance number) the autopilot runs
    without the bus and says so: flying matters more than telemetry. A session asked for explicitly that
    cannot open raises BusError.
    """
    endpoints = endpoints_from_args(args, "autopilot", args.instance)
    warning = exposure_warning(endpoints)
    if warning:
        print(f"tidehold-autopilot: {warning}", file=sys.stderr)
    try:
        session = open_session(endpoints)
    except BusError as error:
        if args.zenoh_listen or args.zenoh_config:
            raise
        print(
            f"tidehold-autopilot: no state bus ({error}); give another --instance or --zenoh-listen",
            file=sys.stderr,
            flush=True,
        )
        return None
    return BusPublisher(session, core, sysid)
