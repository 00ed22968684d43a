"""The simulated sensors on the GCS wire (real sim and autopilot processes, the HIL link through a relay that
sees every datagram of the sim): SCALED_PRESSURE carries what the sim's HIL_SENSOR measured, not a pressure
made up from the state, and SYS_STATUS's IMU and depth-sensor bits turn unhealthy within the timeout when
HIL_SENSOR stops coming (the relay drops it, or the sim is paused), and healthy again when it is back."""

import os
import signal
import time

import numpy as np
import pytest
from gcs_support import Client, mavlink
from sitl_support import (
    LossyRelay,
    autopilot_args,
    free_tcp_port,
    free_udp_port,
    read_csv,
    sim_args,
    start,
    stop_all,
    wait_until,
)

from autopilot.hil import SENSOR_TIMEOUT_S
from sim.model.pressure import pressure_hpa
from sim.model.vehicle import load_vehicle
from sim.scenario import HOVER_TARGET
from sim.wire.fastpath import HIL_SENSOR, SENSOR_PRESSURE, SENSOR_TEMPERATURE, SENSOR_TIME

VEHICLE = "bluerov2-heavy"
MEASURED = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
)
STATED = mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_AHRS
LATENCY_S = 1.0  # the timeout's slack on the wire: 20 Hz SYS_STATUS, the loop's timer, a loaded machine


def start_sitl(log, relay: LossyRelay, sim_port: int, zenoh_port: int, *sim_extra: str):
    """A sim on sim_port (its ground truth logged in `log`) and an autopilot reaching it through `relay`;
    (sim, autopilot, gcs_port)."""
    gcs_port = free_udp_port()
    sim = start("sim", *sim_args(sim_port, log, zenoh_port, "--vehicle", VEHICLE, *sim_extra))
    autopilot = start(
        "autopilot",
        *autopilot_args(
            relay.port, log, HOVER_TARGET[:3], zenoh_port, "--vehicle", VEHICLE, "--controller", "lqr"
        ),
        "--gcs-port",
        str(gcs_port),
    )
    return sim, autopilot, gcs_port


def sensor_bits(status) -> tuple[int, int, int]:
    """SYS_STATUS's (present, enabled, health) of the measured sensors."""
    return (
        status.onboard_control_sensors_present & MEASURED,
        status.onboard_control_sensors_enabled & MEASURED,
        status.onboard_control_sensors_health & MEASURED,
    )


def test_scaled_pressure_is_what_the_sims_noisy_depth_sensor_measured(tmp_path):
    sim_port, zenoh_port = free_udp_port(), free_tcp_port()
    relay = LossyRelay(sim_port, 0.0)
    measured = {}  # time_usec → (abs_pressure, temperature) of the sim's HIL_SENSOR

    def watch(data: bytes) -> None:
        values = HIL_SENSOR.unpack(data)
        if values is not None:
            measured[values[SENSOR_TIME]] = values[SENSOR_PRESSURE], values[SENSOR_TEMPERATURE]

    relay.watch = watch
    sim, autopilot, gcs_port = start_sitl(
        tmp_path,
        relay,
        sim_port,
        zenoh_port,
        "--sensor-noise",
        "preset",
        "--speedup",
        "10",
        "--duration",
        "60",
    )
    samples = []
    try:
        gcs = Client(gcs_port)
        try:
            ack = gcs.command(
                mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_SCALED_PRESSURE, 20000
            )
            assert ack.result == mavlink.MAV_RESULT_ACCEPTED
            while len(samples) < 30:
                samples.append(gcs.wait("SCALED_PRESSURE", timeout_s=10))
        finally:
            gcs.close()
        wait_until(lambda: sim.poll() is not None, 60, "the sim's end", (sim, autopilot))
    finally:
        relay.close()
        stop_all(sim, autopilot)
    header, truth = read_csv(tmp_path / "plant.csv")
    time_ms = np.round(truth[:, header.index("t")] * 1000).astype(int)
    true_depth_m = dict(zip(time_ms, truth[:, header.index("z")], strict=True))
    gravity_m_s2 = load_vehicle(VEHICLE).gravity_m_s2
    off_truth_hpa = []
    for m in samples:
        assert (m.press_abs, m.temperature) == (measured[m.time_boot_ms * 1000][0], 1500), m
        assert measured[m.time_boot_ms * 1000][1] == 15.0
        off_truth_hpa.append(m.press_abs - pressure_hpa(true_depth_m[m.time_boot_ms], gravity_m_s2))
    # Bar30 noise, 2 mm white: ≈ 0.2 hPa; a pressure of the true depth would be off by less than float32's
    # rounding, 1e-3 hPa.
    assert 0.05 < np.abs(off_truth_hpa).max() < 5.0, off_truth_hpa


@pytest.fixture(scope="module")
def through_relay(tmp_path_factory):
    log = tmp_path_factory.mktemp("sensors")
    sim_port, zenoh_port = free_udp_port(), free_tcp_port()
    relay = LossyRelay(sim_port, 0.0)
    sim, autopilot, gcs_port = start_sitl(log, relay, sim_port, zenoh_port)
    try:
        gcs = Client(gcs_port)
        try:
            ack = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_SYS_STATUS, 50000)
            assert ack.result == mavlink.MAV_RESULT_ACCEPTED
            yield sim, relay, gcs
        finally:
            gcs.close()
    finally:
        relay.close()
        stop_all(sim, autopilot)


def wait_sensors(gcs: Client, healthy: bool, timeout_s: float):
    """The first SYS_STATUS whose measured sensors are all healthy (or none is)."""
    return gcs.wait("SYS_STATUS", lambda m: sensor_bits(m)[2] == (MEASURED if healthy else 0), timeout_s)


def test_the_measured_sensors_are_present_enabled_and_healthy_while_hil_sensor_flows(through_relay):
    _, _, gcs = through_relay
    status = wait_sensors(gcs, True, 30)
    assert sensor_bits(status) == (MEASURED, MEASURED, MEASURED)
    imu = gcs.wait("RAW_IMU")
    assert -1100 < imu.zacc < -900  # mG: hovering, the accelerometer reads minus g


def test_hil_sensor_lost_while_the_state_flows_makes_only_the_sensors_unhealthy(through_relay):
    _, relay, gcs = through_relay
    wait_sensors(gcs, True, 30)
    sensor_id = HIL_SENSOR.id.to_bytes(3, "little")
    relay.drop = lambda data: data[7:10] == sensor_id
    t0 = time.monotonic()
    try:
        status = wait_sensors(gcs, False, SENSOR_TIMEOUT_S + LATENCY_S)
        assert time.monotonic() - t0 > 0.25  # not before a timeout (the last reading may precede t0 a little)
        assert sensor_bits(status)[:2] == (MEASURED, MEASURED)  # still there, as the sim has them
        assert status.onboard_control_sensors_health & STATED == STATED  # the state frames still flow
        gcs.drain()
        assert gcs.absent("SCALED_PRESSURE", duration_s=1.0) and gcs.absent("RAW_IMU", duration_s=0.5)
    finally:
        relay.drop = lambda data: False
    wait_sensors(gcs, True, 5)
    gcs.wait("SCALED_PRESSURE", timeout_s=5)


def test_a_paused_sim_makes_the_sensors_unhealthy_within_the_timeout_and_healthy_again(through_relay):
    sim, _, gcs = through_relay
    wait_sensors(gcs, True, 30)
    os.kill(sim.pid, signal.SIGSTOP)
    t0 = time.monotonic()
    try:
        status = wait_sensors(gcs, False, SENSOR_TIMEOUT_S + LATENCY_S)
        assert time.monotonic() - t0 > 0.25  # not before a timeout
        assert sensor_bits(status)[:2] == (MEASURED, MEASURED)
    finally:
        os.kill(sim.pid, signal.SIGCONT)
    wait_sensors(gcs, True, 10)
