"""The sim's HIL_SENSOR in the autopilot, in process: the HIL link keeps the reading of the frame it
stepped (parsed on the fast path or by pymavlink), lets it go stale without one, and the GCS link's sensor
messages and SYS_STATUS bits say what it measured and whether it is good. The HilLink is fed the sim's own
encoder's datagrams, at the wall-clock times given."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega
from pymavlink.dialects.v20 import common as mavlink

from autopilot.core import AutopilotCore
from autopilot.gcs_link import health, streams
from autopilot.hil import SENSOR_TIMEOUT_S, HilLink
from sim.hil import StateFrameEncoder
from sim.model.pressure import pressure_hpa
from sim.model.vehicle import load_vehicle
from sim.plant import PlantState
from sim.wire.datagram import pack

VEHICLE = load_vehicle("bluerov2-heavy")
SIM = ("127.0.0.1", 9)  # never sent to: the frames are handed to on_datagram
DT_USEC = round(1e6 / VEHICLE.control_rate_hz)
SPECIFIC_FORCE = np.array([0.5, -0.25, -9.8])  # m/s², body FRD
STATE = PlantState.from_eta(np.array([1.0, 2.0, 10.0, 0, 0, 0]), np.array([0, 0, 0, 0.01, -0.02, 0.03]))
MEASURED = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
)


@pytest.fixture
def link():
    core = AutopilotCore(VEHICLE, "lqr")
    hil = HilLink(core, SIM, lambda now_s: None)
    yield core, hil, StateFrameEncoder(1, VEHICLE.gravity_m_s2)
    hil.close()


def step(hil, encoder, k: int, now_s: float, state=STATE, specific_force=SPECIFIC_FORCE) -> bytes:
    """Frame k (ODOMETRY, then HIL_SENSOR) at wall time now_s; returns its HIL_SENSOR datagram."""
    hil.on_datagram(None, encoder.odometry(k * DT_USEC, state), SIM, now_s)
    sensor = encoder.sensor(k * DT_USEC, state, specific_force)
    hil.on_datagram(None, sensor, SIM, now_s + 1e-4)
    return sensor


def health_bits(core) -> int:
    return health.sensors(core)[2]


def test_the_reading_of_the_stepped_frame_is_what_the_sim_measured(link):
    core, hil, encoder = link
    assert core.sensors is None and not health_bits(core) & MEASURED  # nothing before the first frame
    step(hil, encoder, 0, 0.0)
    r = core.sensors
    assert r.time_usec == core.time_usec == 0
    np.testing.assert_allclose(r.accel_body_m_s2, SPECIFIC_FORCE, rtol=1e-6)  # float32 on the wire
    np.testing.assert_allclose(r.gyro_body_rad_s, [0.01, -0.02, 0.03], rtol=1e-6)
    assert r.abs_pressure_hpa == pytest.approx(pressure_hpa(10.0, VEHICLE.gravity_m_s2), rel=1e-7)
    assert (r.temperature_c, r.pressure_alt_m) == (15.0, -10.0)
    assert health_bits(core) & MEASURED == MEASURED
    ctx = SimpleNamespace(core=core)
    pressure = streams.scaled_pressure(ctx)
    assert (pressure.press_abs, pressure.temperature) == (pytest.approx(r.abs_pressure_hpa), 1500)
    assert streams.scaled_pressure2(ctx).press_abs == pressure.press_abs
    imu = streams.raw_imu(ctx)
    assert (imu.xacc, imu.yacc, imu.zacc) == (51, -25, -999)  # mG of 9.80665 m/s²
    assert (imu.xgyro, imu.ygyro, imu.zgyro) == (10, -20, 30)  # mrad/s
    scaled = streams.scaled_imu(ctx)
    assert (scaled.zacc, scaled.zgyro) == (-999, 30)


def test_a_frame_that_comes_whole_in_one_datagram_is_parsed_by_pymavlink(link):
    core, hil, encoder = link
    both = encoder.odometry(0, STATE) + encoder.sensor(0, STATE, SPECIFIC_FORCE)  # no fast path for two
    hil.on_datagram(None, both, SIM, 0.0)
    assert core.sensors is not None and core.sensors.pressure_alt_m == -10.0


def test_a_reading_of_another_time_than_the_stepped_frame_is_dropped(link):
    core, hil, encoder = link
    late = step(hil, encoder, 0, 0.0)
    deeper = PlantState.from_eta(np.array([1.0, 2.0, 12.0, 0, 0, 0]), np.zeros(6))
    step(hil, encoder, 1, 0.02, deeper)
    hil.on_datagram(None, late, SIM, 0.03)  # a late copy of frame 0's
    hil.on_datagram(None, encoder.sensor(2 * DT_USEC, STATE, SPECIFIC_FORCE), SIM, 0.04)  # ahead of its frame
    assert core.sensors.time_usec == DT_USEC and core.sensors.pressure_alt_m == -12.0


def test_no_reading_for_the_timeout_makes_the_sensors_stale_and_unhealthy_until_the_next(link):
    core, hil, encoder = link
    step(hil, encoder, 0, 0.0)
    step(hil, encoder, 1, 0.02)
    hil.on_timer(0.02 + SENSOR_TIMEOUT_S * 0.9)
    assert core.sensors is not None
    hil.on_timer(0.03 + SENSOR_TIMEOUT_S)
    assert core.sensors is None and not health_bits(core) & MEASURED
    ctx = SimpleNamespace(core=core)
    assert streams.scaled_pressure(ctx) is None and streams.raw_imu(ctx) is None
    step(hil, encoder, 2, 1.0)
    assert health_bits(core) & MEASURED == MEASURED


def test_a_slow_paced_sim_is_not_stale_between_its_frames(link):
    core, hil, encoder = link
    step(hil, encoder, 0, 0.0)
    step(hil, encoder, 1, 1.0)  # 1 frame per second of wall time
    hil.on_timer(1.0 + 2.5)
    assert core.sensors is not None
    hil.on_timer(1.0 + 3.1)
    assert core.sensors is None


def test_a_restarted_sim_s_old_reading_is_not_kept(link):
    core, hil, encoder = link
    for k in range(5):
        step(hil, encoder, k, 0.02 * k)
    hil.on_datagram(None, encoder.odometry(0, STATE), SIM, 0.2)  # the sim's first step again
    assert hil.plant_resets == 1 and core.sensors is None


@pytest.mark.parametrize(
    ("field", "unhealthy"),
    [
        ("accel", mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL),
        ("gyro", mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO),
        ("pressure", mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE),
    ],
)
def test_a_non_finite_measurement_makes_its_sensor_unhealthy_and_is_not_sent(link, field, unhealthy):
    core, hil, encoder = link
    hil.on_datagram(None, encoder.odometry(0, STATE), SIM, 0.0)
    m = mavlink.MAVLink_hil_sensor_message(
        0,
        math.nan if field == "accel" else 0.5,
        -0.25,
        -9.8,
        math.inf if field == "gyro" else 0.01,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        math.nan if field == "pressure" else 1100.0,
        0.0,
        -9.0,
        15.0,
        0x1A3F,
    )
    hil.on_datagram(None, pack(mavlink.MAVLink(None, 1, 1), m), SIM, 0.001)
    assert health_bits(core) & MEASURED == MEASURED & ~unhealthy
    ctx = SimpleNamespace(core=core)
    builder = streams.scaled_pressure if field == "pressure" else streams.raw_imu
    assert builder(ctx) is None
    assert health.sensors(core)[0] & unhealthy  # still present


def test_a_failed_depth_sensor_sends_no_pressure_and_no_depth_from_its_time_on():
    """--depth-sensor-fails-at: from the given sim time HIL_SENSOR's fields_updated lacks the pressure bits
    (values 0) and ODOMETRY's z is NaN, MAVLink's unknown; the rest of the frame is unchanged. The autopilot
    then reads no pressure (the depth sensor unhealthy, no SCALED_PRESSURE, the IMU still good) and holds the
    last known depth, which its telemetry carries, the EKF's vertical position flag cleared."""
    core = AutopilotCore(VEHICLE, "lqr")
    hil = HilLink(core, SIM, lambda now_s: None)
    encoder = StateFrameEncoder(1, VEHICLE.gravity_m_s2, depth_sensor_fails_usec=2 * DT_USEC)
    try:
        ctx = SimpleNamespace(core=core)
        for k in (0, 1):
            sensor = mavlink.MAVLink(None).parse_char(step(hil, encoder, k, 0.02 * k))
            assert sensor.fields_updated & mavlink.HIL_SENSOR_UPDATED_ABS_PRESSURE
            assert health_bits(core) & MEASURED == MEASURED and core.depth_known
        deeper = PlantState.from_eta(np.array([1.0, 2.0, 12.0, 0, 0, 0]), np.array([0, 0, 0.5, 0, 0, 0]))
        odometry = mavlink.MAVLink(None).parse_char(encoder.odometry(2 * DT_USEC, deeper))
        assert math.isnan(odometry.z) and (odometry.x, odometry.y, odometry.vz) == (1.0, 2.0, 0.5)
        sensor = mavlink.MAVLink(None).parse_char(step(hil, encoder, 2, 0.04, deeper))
        pressure_bits = (
            mavlink.HIL_SENSOR_UPDATED_ABS_PRESSURE
            | mavlink.HIL_SENSOR_UPDATED_PRESSURE_ALT
            | mavlink.HIL_SENSOR_UPDATED_TEMPERATURE
        )
        assert sensor.fields_updated & pressure_bits == 0 and sensor.abs_pressure == 0.0
        assert sensor.fields_updated & mavlink.HIL_SENSOR_UPDATED_XACC
        r = core.sensors
        assert math.isnan(r.abs_pressure_hpa) and math.isnan(r.pressure_alt_m) and math.isnan(r.temperature_c)
        bits = health_bits(core)
        assert not bits & mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        assert bits & mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL and bits & mavlink.MAV_SYS_STATUS_SENSOR_GPS
        assert not bits & mavlink.MAV_SYS_STATUS_PREARM_CHECK  # arming refused without a depth
        assert streams.scaled_pressure(ctx) is None and streams.raw_imu(ctx) is not None
        assert not core.depth_known and core.x12[2] == 10.0  # the last known depth, held
        assert streams.local_position_ned(ctx).z == 10.0
        assert not streams.ekf_status_report(ctx).flags & ardupilotmega.EKF_POS_VERT_ABS
    finally:
        hil.close()
