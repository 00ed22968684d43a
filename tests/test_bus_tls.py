"""docs/bus.md's TLS recipe, as written there: certificates made with openssl, the vehicle's router and the
laptop's client opened from the two configuration files through `sim.wire.bus` (real Zenoh sessions in this
process). The laptop, holding a certificate of the bus's CA, gets the vehicle's samples over mutual TLS; a
client with no certificate and a plain-TCP client are not let in."""

import json
import shutil
import subprocess
import time

import pytest
from sitl_support import free_tcp_port

from gcs.web.feed import BusFeed
from sim.wire.bus import BusError, ZenohEndpoints, encode, key, open_session
from sim.wire.schemas import StatusSample

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl command")

# docs/bus.md, "Closing the bus with TLS", with 127.0.0.1 for the vehicle computer's address
CERTIFICATES = """
openssl req -x509 -newkey rsa:2048 -nodes -keyout bus-ca.key -out bus-ca.pem -days 365 -subj /CN=tidehold-bus
printf 'subjectAltName=IP:127.0.0.1\\nextendedKeyUsage=serverAuth\\n' > bus-vehicle.ext
printf 'extendedKeyUsage=clientAuth\\n' > bus-laptop.ext
for host in vehicle laptop; do
  openssl req -newkey rsa:2048 -nodes -keyout bus-$host.key -out bus-$host.csr -subj /CN=$host
  openssl x509 -req -in bus-$host.csr -CA bus-ca.pem -CAkey bus-ca.key -CAcreateserial -days 365 \\
    -extfile bus-$host.ext -out bus-$host.pem
done
"""
NO_SCOUTING = {"multicast": {"enabled": False}, "gossip": {"enabled": False}}


def vehicle_config(d, port: int) -> dict:
    tls = {"listen_certificate": f"{d}/bus-vehicle.pem", "listen_private_key": f"{d}/bus-vehicle.key",
           "root_ca_certificate": f"{d}/bus-ca.pem", "enable_mtls": True}
    return {"mode": "router", "listen": {"endpoints": [f"tls/127.0.0.1:{port}"]}, "scouting": NO_SCOUTING,
            "transport": {"link": {"tls": tls}}}


def laptop_config(d, endpoint: str, certificate: bool = True) -> dict:
    tls = {"root_ca_certificate": f"{d}/bus-ca.pem"}
    if certificate:
        tls |= {"enable_mtls": True, "connect_certificate": f"{d}/bus-laptop.pem",
                "connect_private_key": f"{d}/bus-laptop.key"}
    connect = {"endpoints": [endpoint], "timeout_ms": 2000}
    return {"mode": "client", "connect": connect, "scouting": NO_SCOUTING,
            "transport": {"link": {"tls": tls}}}


def session(path, config: dict):
    path.write_text(json.dumps(config))  # JSON is JSON5
    return open_session(ZenohEndpoints(config_file=path))


def test_the_tls_recipe_lets_in_only_the_certified_laptop(tmp_path):
    subprocess.run(["sh", "-e", "-c", CERTIFICATES], cwd=tmp_path, check=True, capture_output=True)
    port = free_tcp_port()
    router = session(tmp_path / "vehicle.json5", vehicle_config(tmp_path, port))
    laptop = session(tmp_path / "laptop.json5", laptop_config(tmp_path, f"tls/127.0.0.1:{port}"))
    feed = BusFeed(laptop)
    try:
        status = StatusSample(
            sysid=3, vehicle="bluerov2-heavy", time_usec=0, mode="GUIDED", armed=True, controller="lqr",
            failsafes=[], sim_frame_age_s=0.0, frames=1, thrust_rating_n=[1.0] * 8, control_rate_hz=50.0,
            params={},
        )
        publisher = router.declare_publisher(key(3, "autopilot/status"))
        deadline = time.monotonic() + 30.0
        while 3 not in feed.vehicles and time.monotonic() < deadline:
            publisher.put(encode(status))
            time.sleep(0.05)  # a publishing period: the feed's table is the condition
        assert 3 in feed.vehicles
        for endpoint, certificate in ((f"tls/127.0.0.1:{port}", False), (f"tcp/127.0.0.1:{port}", False)):
            with pytest.raises(BusError, match="Unable to connect"):
                session(tmp_path / "intruder.json5", laptop_config(tmp_path, endpoint, certificate))
    finally:
        feed.close()
        laptop.close()
        router.close()
