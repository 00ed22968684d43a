"""The autopilot's `ControlSample` of one control step on the state bus (schema in `sim.wire.schemas`)."""

import numpy as np

from sim.wire.schemas import ControlSample

_ZEROS6, _ZEROS12 = [0.0] * 6, [0.0] * 12


def control_sample(seq: int, core, loop_us: float, period_us: float) -> ControlSample:
    """The sample of the step `core` (an `AutopilotCore`) just made."""
    step = core.last_step  # a ControlStep, or None when no controller ran
    target = core.target
    common = dict(
        seq=seq,
        time_usec=int(core.time_usec),
        mode=core.mode.value,
        armed=bool(core.armed),
        controller=core.controller_name,
        x12=core.x12.tolist(),
        target_ned_m=np.asarray(target.pos_ned_m).tolist(),
        target_yaw_rad=float(target.yaw_rad),
        thrust_n=core.thrust_n.tolist(),
        loop_us=loop_us,
        period_us=period_us,
    )
    if step is None:
        return ControlSample(
            **common,
            error=_ZEROS12,
            x_delta=_ZEROS12,
            x_eps=_ZEROS12,
            tau_delta=_ZEROS6,
            tau_eps=_ZEROS6,
            tau=_ZEROS6,
            j_k=0.0,
            det=0.0,
            active=False,
            controller_ran=False,
        )
    return ControlSample(
        **common,
        error=(step.x_delta + step.x_eps).tolist(),
        x_delta=step.x_delta.tolist(),
        x_eps=step.x_eps.tolist(),
        tau_delta=step.tau_delta.tolist(),
        tau_eps=step.tau_eps.tolist(),
        tau=step.tau.tolist(),
        j_k=float(step.j_k),
        det=float(step.det),
        active=bool(step.active),
        controller_ran=True,
        disturbance=step.disturbance.tolist(),
        weight=step.weight.tolist(),
    )
