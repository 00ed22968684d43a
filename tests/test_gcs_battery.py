"""The battery the autopilot reports is its vehicle preset's: bluerov2-heavy's 4S pack, drained by its
thrusters; paper-auv has none, and the link says so as ArduPilot does with no battery monitor (BATT_MONITOR =
0): SYS_STATUS with the battery present but neither enabled nor healthy, voltage 0, current and remaining -1,
and no BATTERY_STATUS. On the wire: a ground-station link in this process streaming to a UDP socket."""

import socket
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.core import AutopilotCore
from autopilot.gcs_link.battery import Battery
from autopilot.gcs_link.link import GcsLink, LinkConfig
from autopilot.params import params_for_core
from sim.model.vehicle import load_vehicle

BATTERY_BIT = mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
TICKS = 3  # on_timer calls 1.1 s apart: each 1 Hz stream is due at every one


def streamed(vehicle: str) -> list:
    """The messages a link for `vehicle` sends to a ground station over TICKS timer ticks."""
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    core = AutopilotCore(load_vehicle(vehicle), "lqr")
    core.control_step(0, np.zeros(12))
    params, _ = params_for_core(core)
    link = GcsLink(core, params, LinkConfig(targets=(gcs.getsockname(),)), time.monotonic())
    try:
        start_s = time.monotonic()
        for tick in range(TICKS):
            core.time_usec = tick * 1_100_000
            link.on_timer(start_s + 1.1 * tick)
    finally:
        link.close()
    gcs.setblocking(False)  # loopback datagrams are in the socket once sendto returns
    parser, messages = mavlink.MAVLink(None), []
    while True:
        try:
            data = gcs.recv(65536)
        except BlockingIOError:
            break
        messages += parser.parse_buffer(data) or []
    gcs.close()
    return messages


def of_type(messages: list, kind: str) -> list:
    return [m for m in messages if m.get_type() == kind]


def test_bluerov2_reports_its_presets_pack_in_sys_status_and_battery_status():
    messages = streamed("bluerov2-heavy")
    status = of_type(messages, "SYS_STATUS")
    assert len(status) == TICKS
    s = status[-1]
    for bits in (
        s.onboard_control_sensors_present,
        s.onboard_control_sensors_enabled,
        s.onboard_control_sensors_health,
    ):
        assert bits & BATTERY_BIT
    assert (s.voltage_battery, s.current_battery, s.battery_remaining) == (16800, 60, 100)  # full, idle 0.6 A
    batteries = of_type(messages, "BATTERY_STATUS")
    assert len(batteries) == TICKS
    b = batteries[-1]
    assert (b.voltages[0], b.voltages[1], b.current_battery, b.battery_remaining) == (16800, 0xFFFF, 60, 100)


def test_paper_auv_reports_no_battery_monitor_as_ardupilot_does():
    messages = streamed("paper-auv")
    status = of_type(messages, "SYS_STATUS")
    assert len(status) == TICKS
    s = status[-1]
    assert s.onboard_control_sensors_present & BATTERY_BIT
    assert not s.onboard_control_sensors_enabled & BATTERY_BIT
    assert not s.onboard_control_sensors_health & BATTERY_BIT
    assert (s.voltage_battery, s.current_battery, s.battery_remaining) == (0, -1, -1)
    assert of_type(messages, "BATTERY_STATUS") == []
    assert len(of_type(messages, "ATTITUDE")) >= TICKS  # the other streams flow


def test_the_pack_drains_by_the_presets_curve():
    """One T200 at full thrust for 60 s: 0.6 A idle + 17 A, 293.3 mAh of 18 Ah, the voltage 1.6 % of the
    way from 16.8 V to 13.6 V; at a quarter thrust (0.25^1.5 = 1/8) 2.125 A more than idle."""
    vehicle = load_vehicle("bluerov2-heavy")
    rating = vehicle.thrusters.rating_n
    battery = Battery(vehicle.battery)
    battery.update(0, np.zeros(8), rating)
    battery.update(60_000_000, np.r_[rating[0], np.zeros(7)], rating)
    assert battery.current_a == pytest.approx(17.6)
    assert battery.consumed_mah == pytest.approx(17.6 * 60 / 3.6)
    assert battery.remaining_pct == 98
    assert battery.voltage_v == pytest.approx(16.8 - 3.2 * 17.6 * 60 / 3.6 / 18000)
    battery.update(60_000_000, np.r_[0.25 * rating[0], np.zeros(7)], rating)
    assert battery.current_a == pytest.approx(0.6 + 17.0 / 8)
