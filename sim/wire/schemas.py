"""The samples on the Zenoh state bus: typed, versioned, msgpack-encoded (docs/bus.md).

`tidehold/<sysid>/sim/truth` carries one `TruthSample` per sim step (the plant's ground truth);
`tidehold/<sysid>/autopilot/control` one `ControlSample` per control step, `.../autopilot/status` one
`StatusSample` at 2 Hz. Each struct encodes as a msgpack array whose first element is its tag (schema name and
version): a field is only ever appended, with a default, within a version; anything else bumps the version.
World NED, body FRD, SI; time is the sim's `time_usec`.
"""

import msgspec

CONTROL_TOPIC = "autopilot/control"
STATUS_TOPIC = "autopilot/status"


class ControlSample(msgspec.Struct, array_like=True, tag="control/1", frozen=True):
    """One control step as the autopilot saw and answered it.

    seq : control steps published since the process started (0, 1, 2, … with no gaps)
    time_usec : sim time of the state frame [µs]
    mode, armed, controller : the core's mode name, arming and controller name at this step
    x12 : (12,) the state [x, y, z (world NED, m), φ, θ, ψ (rad), u, v, w (body FRD, m/s), p, q, r (rad/s)]
    target_ned_m : (3,) hover target, world NED [m]; target_yaw_rad : its heading [rad]
    error : (12,) e = x_δ + x_ε, the controller's error in the target's heading frame (zeros: controller idle)
    x_delta, x_eps : (12,) COC's split of e into the disturbance part (SMC) and the hovering part (LQR)
    tau_delta, tau_eps, tau : (6,) the sub-controllers' and the total body FRD wrench [N, N·m]
    thrust_n : (n,) thruster commands [N]
    j_k : COC's transition cost J_k; det : det(L_window); active : COC's disturbance branch on
    controller_ran : False when no controller ran (disarmed, failsafe, MANUAL): the internals are then zero
    loop_us : wall time from the state frame's arrival to this sample (the control step and its answer) [µs]
    period_us : wall time since the previous control step's frame arrived [µs] (0 for the first)
    disturbance : (6,) `coc`'s estimate d̂ of the disturbance wrench, body FRD [N, N·m] (zeros for others)
    weight : (6,) `coc`'s per-axis activation w ∈ [0, 1]: the share of d̂ it compensates (zeros for others)
    """

    seq: int
    time_usec: int
    mode: str
    armed: bool
    controller: str
    x12: list[float]
    target_ned_m: list[float]
    target_yaw_rad: float
    error: list[float]
    x_delta: list[float]
    x_eps: list[float]
    tau_delta: list[float]
    tau_eps: list[float]
    tau: list[float]
    thrust_n: list[float]
    j_k: float
    det: float
    active: bool
    controller_ran: bool
    loop_us: float
    period_us: float
    disturbance: list[float] = msgspec.field(default_factory=lambda: [0.0] * 6)
    weight: list[float] = msgspec.field(default_factory=lambda: [0.0] * 6)


class StatusSample(msgspec.Struct, array_like=True, tag="status/1", frozen=True):
    """The autopilot's health and configuration, at 2 Hz.

    sysid : MAVLink system id; vehicle : preset name (the ground station draws its shape from it)
    time_usec : sim time of the last state frame [µs]; mode, armed, controller : as in ControlSample
    failsafes : active failsafes, e.g. ["sim link lost"] (empty: healthy)
    sim_frame_age_s : wall time since the last state frame [s] (inf before the first); frames : control
        steps so far
    thrust_rating_n : (n,) each thruster's rating [N] (command 1.0 on the HIL link)
    control_rate_hz : the preset's control rate; params : a summary of the tuning (name → value)
    refused : packets the ground-station link refused, by reason (e.g. "signing: replay": count)
    """

    sysid: int
    vehicle: str
    time_usec: int
    mode: str
    armed: bool
    controller: str
    failsafes: list[str]
    sim_frame_age_s: float
    frames: int
    thrust_rating_n: list[float]
    control_rate_hz: float
    params: dict[str, float]
    refused: dict[str, int] = {}


TRUTH_TOPIC = "sim/truth"


class TruthSample(msgspec.Struct, array_like=True, tag="truth/1", frozen=True):
    """The plant after one sim step.

    seq : sim steps published since the process started; time_usec : sim time of this state [µs]
    pos_ned_m : (3,) position, world NED [m]; quat : (4,) attitude body FRD → NED [w, x, y, z]
    nu_body : (6,) body FRD velocity [u, v, w (m/s), p, q, r (rad/s)]
    current_ned_m_s : (3,) water velocity over the step, world NED [m/s]
    disturbance_body : (6,) the environment's wrench on the vehicle over the step, body FRD [N, N·m]: the
        explicit wrench of the paper's drag model, or for a current acting through the relative velocity the
        equivalent M (ν̇ − ν̇ in still water) at the step's start
    thrust_n : (n,) thruster forces produced at the end of the step, after lag and saturation [N]
    armed : the autopilot's actuator frame said armed
    """

    seq: int
    time_usec: int
    pos_ned_m: list[float]
    quat: list[float]
    nu_body: list[float]
    current_ned_m_s: list[float]
    disturbance_body: list[float]
    thrust_n: list[float]
    armed: bool
