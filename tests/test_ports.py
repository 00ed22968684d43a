"""The port table (sim.wire.ports): instance 0 keeps the ports users have, no two instances share a port, and
the launcher hands each child its instance's ports from the table."""

import pytest

from sim.launcher import child_commands, parse_args
from sim.wire.ports import API, GCS, HIL, PORTS, WEB_HTTP, WEB_MAVLINK, ZENOH

LAST_INSTANCE = 254  # MAVLink system id 255
EPHEMERAL_LOW = 32768  # Linux's first port for bind(0) (ip_local_port_range), IANA's is 49152


def test_instance_0_keeps_the_ports_users_have():
    assert {name: (p.protocol, p.of(0)) for name, p in PORTS.items()} == {
        "hil": ("udp", 4560),
        "gcs": ("udp", 14550),
        "api": ("udp", 14540),
        "web-mavlink": ("udp", 14551),
        "web-http": ("tcp", 8080),
        "zenoh": ("tcp", 7447),
    }


def test_no_two_instances_share_a_port():
    """Every (protocol, port) of every instance 0..254 belongs to one port of one instance; all are valid
    ports below the range the OS hands out for port 0, so a free port picked that way is no instance's."""
    owner: dict[tuple[str, int], tuple[str, int]] = {}
    for instance in range(LAST_INSTANCE + 1):
        for name, p in PORTS.items():
            key = (p.protocol, p.of(instance))
            assert key not in owner, f"{name} of instance {instance} is {owner[key]}: {key}"
            owner[key] = (name, instance)
    assert len(owner) == len(PORTS) * (LAST_INSTANCE + 1)
    assert min(port for _, port in owner) >= 1 and max(port for _, port in owner) < EPHEMERAL_LOW


def after(command: list[str], flag: str) -> str:
    return command[command.index(flag) + 1]


@pytest.mark.parametrize("instance", [0, 1, 7])
def test_the_launcher_gives_each_child_its_instance_ports(instance):
    commands = child_commands(parse_args(["--instance", str(instance)]))
    sim, autopilot, web = commands["sim"], commands["autopilot"], commands["web GCS"]
    zenoh = f"tcp/127.0.0.1:{ZENOH.of(instance)}"
    assert after(sim, "--port") == after(autopilot, "--sim-port") == str(HIL.of(instance))
    assert after(sim, "--zenoh-connect") == after(autopilot, "--zenoh-listen") == zenoh
    assert after(web, "--zenoh-connect") == zenoh
    assert after(autopilot, "--gcs-port") == str(GCS.of(instance))
    assert after(autopilot, "--api-port") == str(API.of(instance))
    assert after(autopilot, "--extra-port") == after(web, "--mavlink-port") == str(WEB_MAVLINK.of(instance))
    assert after(web, "--port") == str(WEB_HTTP.of(instance))


def test_a_port_flag_wins_over_the_instance_rule():
    commands = child_commands(parse_args(["--instance", "3", "--gcs-port", "14550", "--headless"]))
    assert after(commands["autopilot"], "--gcs-port") == "14550"  # PX4's layout: one GCS port for all
    assert after(commands["autopilot"], "--api-port") == str(API.of(3))
