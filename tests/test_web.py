"""The web ground station in a real headless Chromium (Debian's, driven by Playwright) against a real SITL.

sim + autopilot + `tidehold-gcs web` run as processes on free ports; a separate pymavlink ground station
checks what the page's buttons did to the vehicle. The vehicle is found on screen by its hull's yellow and the
target ring by its magenta: when the vehicle holds the target (LOCAL_POSITION_NED says so) the two are drawn
at the same place, and before it moves there they are apart.

Set TIDEHOLD_WEB_SCREENSHOT=docs/web-gcs.png to save the page for the README.
"""

import functools
import os
import re
import shutil
import urllib.request
from pathlib import Path
from types import SimpleNamespace

import matplotlib.image
import numpy as np
import pytest
from gcs_support import Client, armed, mavlink
from sitl_support import ROOT, free_tcp_port, free_udp_port, start, stop, wait_until

playwright = pytest.importorskip("playwright.sync_api")
pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("chromium") is None, reason="needs Debian's chromium (see dev.py)"),
]

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = [  # software WebGL that renders headless (see docs/bus.md)
    "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
    "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
    "--disable-sync",
]
VIEWPORT = {"width": 1400, "height": 800}
SCENE_LEFT_PX, SCENE_WIDTH_PX, SCENE_TOP_PX, SCENE_BOTTOM_PX = 400, 1000, 20, 80  # see scene_pixels
MIN_PIXELS = 30
TIMEOUT_MS = 90_000  # software rendering: 4-7 frames per second on a loaded machine
TIMEOUT_S = TIMEOUT_MS / 1000
POSHOLD, GUIDED = 16, 4  # ArduSub custom modes




@pytest.fixture(scope="module")
def sitl():
    sim_port, web_mavlink_port, api_port = free_udp_port(), free_udp_port(), free_udp_port()
    http_port, endpoint = free_tcp_port(), f"tcp/127.0.0.1:{free_tcp_port()}"
    vehicle = ["--vehicle", "bluerov2-heavy"]
    processes = [
        start("autopilot", *vehicle, "--sim-port", str(sim_port), "--gcs-port", str(web_mavlink_port),
              "--api-port", str(api_port), "--zenoh-listen", endpoint, "--arm-on-start",
              "--mode", "POSITION_HOLD"),
        start("sim", *vehicle, "--scenario", "hover", "--port", str(sim_port), "--zenoh-connect", endpoint),
        start("gcs", "web", "--port", str(http_port), "--mavlink-port", str(web_mavlink_port),
              "--zenoh-connect", endpoint),
    ]
    url = f"http://127.0.0.1:{http_port}"
    client = None
    try:
        printed = functools.partial(_printed_url, processes[2])
        page_url = wait_until(printed, TIMEOUT_S, "the web GCS URL", tuple(processes))
        assert page_url.startswith(f"{url}/?token=")
        wait_until(lambda: _serves(url), TIMEOUT_S, "the web GCS serving", tuple(processes))
        client = Client(api_port, timeout_s=TIMEOUT_S)
        yield SimpleNamespace(url=url, page_url=page_url, client=client, processes=processes)
    finally:
        if client is not None:
            client.close()
        for p in processes:
            stop(p)


def _printed_url(process) -> str | None:
    """The page's URL with its access token, as `tidehold-gcs web` prints it on start."""
    found = re.search(r"http://\S+\?token=\S+", os.pread(process.log.fileno(), 1 << 16, 0).decode())
    return found and found.group(0)


def _serves(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=2) as response:
            return response.status == 200
    except OSError:
        return False


@pytest.fixture(scope="module")
def web(sitl):
    """The page in headless Chromium, and every URL it requested."""
    requests: list[str] = []
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_FLAGS)
        page = browser.new_page(viewport=VIEWPORT)
        page.on("request", lambda r: requests.append(r.url))
        page.goto(sitl.page_url)
        page.get_by_role("button", name="Arm", exact=True).wait_for(timeout=TIMEOUT_MS)
        wait_for_text(page, "MAVLink: OK")  # a vehicle selected, its heartbeat heard
        yield SimpleNamespace(page=page, requests=requests)
        browser.close()


def wait_for_text(page, text: str) -> None:
    try:
        page.wait_for_function("t => document.body.innerText.includes(t)", arg=text, timeout=TIMEOUT_MS)
    except playwright.TimeoutError:
        raise AssertionError(f"{text!r} not on the page within {TIMEOUT_S} s; {shown(page)}") from None


def shown(page) -> str:
    """What the page shows (the vehicle's state line and its messages among it): a failure's clues."""
    return "the page shows:\n" + page.evaluate("document.body.innerText")[-2000:]


def choose(page, label: str, option: str) -> None:
    page.get_by_role("combobox", name=label).click(timeout=TIMEOUT_MS)
    page.get_by_role("option", name=option, exact=True).click(timeout=TIMEOUT_MS)


def click(page, name: str) -> None:
    page.get_by_role("button", name=name, exact=True).click(timeout=TIMEOUT_MS)


def scene_pixels(page) -> np.ndarray:
    """The 3D canvas as an (h, w, 3) float array in 0..255: between the plots docked left and the control
    panel, above the axes widget in the corner."""
    path = Path(os.environ.get("TMPDIR", "/tmp")) / f"tidehold-web-{os.getpid()}.png"
    page.screenshot(path=str(path))
    rgb = matplotlib.image.imread(path)[..., :3] * 255.0
    path.unlink()
    return rgb[SCENE_TOP_PX:-SCENE_BOTTOM_PX, SCENE_LEFT_PX:SCENE_WIDTH_PX]


def hull_pixels(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x, y [px] of the pixels with the hull's yellow hue, lit or shaded (red and green well above blue)."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    ys, xs = np.nonzero((r > 90) & (r - b > 60) & (g > 0.55 * r) & (g < 0.95 * r) & (b < 0.45 * r))
    return xs, ys


def ring_pixels(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x, y [px] of the pixels with the target ring's magenta hue (red and blue well above green)."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    mask = (r > 80) & (b > 80) & (g < 0.5 * np.minimum(r, b)) & (np.abs(r - b) < 0.35 * np.maximum(r, b))
    ys, xs = np.nonzero(mask)
    return xs, ys


def vehicle_in_ring(rgb: np.ndarray) -> float | None:
    """Where the vehicle's centroid is drawn relative to the target ring's ellipse on screen: 0 at its centre,
    1 on the ring (None when either is not visible enough to tell)."""
    (hx, hy), (rx, ry) = hull_pixels(rgb), ring_pixels(rgb)
    if len(hx) < MIN_PIXELS or len(rx) < MIN_PIXELS:
        return None
    (x0, x1), (y0, y1) = np.percentile(rx, [1, 99]), np.percentile(ry, [1, 99])
    a, b = max((x1 - x0) / 2, 1.0), max((y1 - y0) / 2, 1.0)
    return float(np.hypot((hx.mean() - (x0 + x1) / 2) / a, (hy.mean() - (y0 + y1) / 2) / b))


def heartbeat(client: Client, condition) -> mavlink.MAVLink_heartbeat_message:
    """The first autopilot heartbeat from now on meeting `condition`. The backlog goes first: the client
    reads nothing while the browser works, and its oldest heartbeats can date from before the arm on start."""
    client.drain()
    return client.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and condition(m), TIMEOUT_S)


# ---- the tests (in this order: they share one vehicle) ---------------------------------------------------


def test_the_page_loads_without_external_requests_and_draws_the_scene(web, sitl):
    page = web.page
    external = [u for u in web.requests if not u.startswith((sitl.url, "ws://127.0.0.1", "blob:", "data:"))]
    assert external == [], f"external requests: {external}"
    assert web.requests[0].startswith(sitl.url)

    def drawn():
        rgb = scene_pixels(page)
        colours = len(np.unique(rgb.reshape(-1, 3), axis=0))
        return (rgb,) if rgb.std() > 15 and colours > 200 and len(hull_pixels(rgb)[0]) > MIN_PIXELS else None

    click(page, "Center view")
    (rgb,) = wait_until(drawn, TIMEOUT_S, "a scene with the vehicle in it")
    assert rgb.mean() > 5  # not a black canvas


def test_refused_requests_show_their_reason_and_change_nothing(web, sitl):
    page = web.page
    choose(page, "Mode", "AUTO")
    click(page, "Set mode")
    wait_for_text(page, "AUTO: no mission loaded")  # COMMAND_ACK DENIED and the vehicle's STATUSTEXT
    page.get_by_label("North [m]").fill("12.5")
    page.get_by_label("North [m]").press("Enter")
    click(page, "Go")
    wait_for_text(page, "Setpoint ignored: not in GUIDED")
    m = heartbeat(sitl.client, lambda m: True)
    assert m.custom_mode == POSHOLD and armed(m)


def test_disarm_and_arm_on_the_page_reach_the_vehicle(web, sitl):
    page = web.page
    click(page, "Disarm")
    heartbeat(sitl.client, lambda m: not armed(m))
    wait_for_text(page, "Disarm: ACCEPTED")
    click(page, "Arm")
    heartbeat(sitl.client, armed)
    wait_for_text(page, "Arm: ACCEPTED")


def test_the_controller_selector_sets_the_parameter(web, sitl):
    page = web.page
    choose(page, "Controller", "lqr")
    click(page, "Set controller")
    wait_for_text(page, "Controller lqr: accepted")
    client = sitl.client
    client.drain()  # the streams that queued while the browser worked (a full socket buffer drops datagrams)

    def read_ctrl_type():
        client.mav.param_request_read_send(client.sysid, 1, b"CTRL_TYPE", -1)
        try:
            return client.wait("PARAM_VALUE", lambda m: m.param_id == "CTRL_TYPE", 5.0)
        except AssertionError:
            return None  # asked again: a UDP request may be lost

    m = wait_until(read_ctrl_type, TIMEOUT_S, "PARAM_VALUE CTRL_TYPE")
    assert m.param_value == 0.0  # CONTROLLERS.index("lqr"), as ArduSub encodes integers (a cast)


def test_go_moves_the_vehicle_where_the_page_draws_it(web, sitl):
    page = web.page
    choose(page, "Mode", "GUIDED")
    click(page, "Set mode")
    heartbeat(sitl.client, lambda m: m.custom_mode == GUIDED and armed(m))
    start = sitl.client.wait("LOCAL_POSITION_NED", timeout_s=TIMEOUT_S)
    target = np.array([start.x + 0.5, start.y - 0.3, start.z + 0.2])
    click(page, "Center view")
    for label, value in zip(("North [m]", "East [m]", "Down [m]"), target, strict=True):
        page.get_by_label(label).fill(f"{value:.3f}")
        page.get_by_label(label).press("Enter")

    def apart():  # the ring moved to the typed target; the vehicle has not
        where = vehicle_in_ring(scene_pixels(page))
        return where is not None and where > 1.3

    wait_until(apart, TIMEOUT_S, "the target ring drawn away from the vehicle")
    click(page, "Go")
    wait_for_text(page, "target set")

    def there():
        p = sitl.client.wait("LOCAL_POSITION_NED", timeout_s=TIMEOUT_S)
        return np.linalg.norm([p.x - target[0], p.y - target[1], p.z - target[2]]) < 0.05

    try:
        wait_until(there, TIMEOUT_S, "LOCAL_POSITION_NED at the target")
    except AssertionError as e:
        raise AssertionError(f"{e}; {shown(page)}") from None

    def together():  # the vehicle is drawn where it is: in the middle of the ring drawn at the target
        where = vehicle_in_ring(scene_pixels(page))
        return where is not None and where < 0.6

    wait_until(together, TIMEOUT_S, "the vehicle drawn at the target ring")
    shot = os.environ.get("TIDEHOLD_WEB_SCREENSHOT")
    if shot:
        page.locator(".mantine-Notification-closeButton").click(timeout=TIMEOUT_MS)  # "software WebGL"
        page.screenshot(path=str(ROOT / shot))


def test_the_processes_are_still_running(sitl):
    assert all(p.poll() is None for p in sitl.processes), [stop(p) for p in sitl.processes]
