"""`tidehold-gcs web`: the browser ground station (viser), http://127.0.0.1:8080 by default (instance 0).

The page draws every vehicle heard on the Zenoh bus (mesh, thruster arrows by command, trail, current),
the selected vehicle's target as a ring with a gizmo, live plots of the pose errors, the thrusts and COC's
split of the error, and commands the selected vehicle over MAVLink like any ground station (arm, mode,
controller, hover target). The scene refreshes at 30 Hz, the plots at 10 Hz.
"""

import logging
import math
import threading
import time

import numpy as np
import viser
import viser.uplot

from gcs.client import VehicleLink
from gcs.web import replies
from gcs.web.feed import BusFeed, VehicleFeed
from gcs.web.frames import position_from_viewer, position_to_viewer, yaw_from_viewer, yaw_to_viewer
from gcs.web.replies import Reply
from gcs.web.scene import VehicleScene, target_marker
from sim.model.vehicle import load_vehicle
from sim.wire.names import CONTROLLERS, Mode

__all__ = ["FRAME_RATE_HZ", "WebGcs"]

log = logging.getLogger(__name__)

FRAME_RATE_HZ = 30.0
PLOT_EVERY = 3  # frames per plot refresh (10 Hz)
FORCES_EVERY = 3  # frames per thruster and current arrow refresh (10 Hz)
TRAIL_EVERY = 15  # frames per trail refresh (2 Hz)
STATUS_EVERY = 15  # frames per status text refresh (2 Hz)
PLOT_WINDOW = 500  # control steps shown
X_SECONDS = {"x": {"time": False}}  # the x axis is sim time in seconds, not a date
PLOT_PANEL_WIDTH_PX = 380
SEABED_LENGTHS = 40  # the seabed grid's side, in vehicle lengths
POSE_AXES = ("x", "y", "z", "φ", "θ", "ψ")
PLOT_COLORS = ("#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4", "#f032e6", "#bfef45")
NO_VEHICLE = "(none yet)"


def _series(labels, colors=PLOT_COLORS, dashed=()) -> tuple:
    x = viser.uplot.Series(label="t − now [s]")
    return (
        x,
        *(
            viser.uplot.Series(
                label=label,
                stroke=colors[i % len(colors)],
                width=1.5,
                **({"dash": [6, 4]} if i in dashed else {}),
            )
            for i, label in enumerate(labels)
        ),
    )


class WebGcs:
    """The page's state and its refresh; `run_forever` updates it at FRAME_RATE_HZ until `stop`."""

    def __init__(self, server: viser.ViserServer, feed: BusFeed, link: VehicleLink):
        self.server, self.feed, self.link = server, feed, link
        self.scenes: dict[int, VehicleScene] = {}
        self.selected: int | None = None
        self._target_edited = False  # the user moved the target: show theirs, not the vehicle's
        self._frame = 0
        self.frame_rate_hz = 0.0
        self._stop = threading.Event()
        server.gui.configure_theme(control_width="large", dark_mode=True, show_share_button=False)
        server.scene.set_up_direction("+z")
        self._build_gui()
        self._gizmo = server.scene.add_transform_controls(
            "/target", scale=1.0, disable_sliders=True, depth_test=False, visible=False
        )
        self._gizmo_marker = None
        self._gizmo.on_update(self._on_gizmo)
        self._seabed = None
        server.on_client_connect(lambda client: self._aim_camera(client))

    # ---- GUI ----------------------------------------------------------------------------------------------

    def _build_gui(self) -> None:
        gui = self.server.gui
        gui.add_markdown("**Tidehold** ground station")
        self.vehicle_menu = gui.add_dropdown("Vehicle", (NO_VEHICLE,), initial_value=NO_VEHICLE)
        self.vehicle_menu.on_update(lambda _: self._select(self._menu_sysid()))
        # Buttons first, texts that change after them: a button that moves cannot be clicked.
        with gui.add_folder("Commands (MAVLink)"):
            self.arm_button = gui.add_button("Arm", color="red")
            self.disarm_button = gui.add_button("Disarm")
            self.mode_menu = gui.add_dropdown("Mode", ("GUIDED",), initial_value="GUIDED")
            self.mode_button = gui.add_button("Set mode")
            self.controller_menu = gui.add_dropdown("Controller", CONTROLLERS, initial_value=CONTROLLERS[-1])
            self.controller_button = gui.add_button("Set controller")
            self.north = gui.add_number("North [m]", 0.0, step=0.01)
            self.east = gui.add_number("East [m]", 0.0, step=0.01)
            self.down = gui.add_number("Down [m]", 0.0, step=0.01)
            self.yaw = gui.add_number("Yaw [deg]", 0.0, min=-180.0, max=180.0, step=0.1)
            self.go_button = gui.add_button("Go", color="green")
            self.center_button = gui.add_button("Center view")
        self.reply_md = gui.add_markdown("Reply: –")
        self.status_md = gui.add_markdown("waiting for vehicles on the bus …")
        for number in (self.north, self.east, self.down, self.yaw):
            number.on_update(self._on_target_number)
        self.arm_button.on_click(lambda _: self._request(lambda s: replies.arm(self.link, s, True)))
        self.disarm_button.on_click(lambda _: self._request(lambda s: replies.arm(self.link, s, False)))
        self.mode_button.on_click(lambda _: self._request(self._set_mode))
        self.controller_button.on_click(
            lambda _: self._request(
                lambda s: replies.set_controller(self.link, s, self.controller_menu.value)
            )
        )
        self.go_button.on_click(lambda _: self._request(self._go))
        self.center_button.on_click(lambda event: self._aim_camera(event.client))
        plots = gui.add_panel()  # docked on the left: plots and commands in view together
        with plots.add_tab("Live plots (Zenoh)"):
            self.error_plot = gui.add_uplot(
                (np.zeros(1),) * 7,
                _series([f"e_{a}" for a in POSE_AXES]),
                title="pose error [m, rad]",
                scales=X_SECONDS,
                aspect=1.9,
            )
            self.thrust_plot = gui.add_uplot(
                (np.zeros(1),) * 9,
                _series([f"F{i}" for i in range(1, 9)]),
                title="thruster commands [N]",
                scales=X_SECONDS,
                aspect=1.9,
            )
            self.split_axis = gui.add_dropdown("COC split of", POSE_AXES, initial_value="z")
            self.split_plot = gui.add_uplot(
                (np.zeros(1),) * 4,
                _series(
                    ["x_δ (disturbance)", "x_ε (hovering)", "e"],
                    ("#f58231", "#4363d8", "#aaaaaa"),
                    dashed=(2,),
                ),
                title="COC: e = x_δ + x_ε",
                scales=X_SECONDS,
                aspect=1.9,
            )
            self.estimate_plot = gui.add_uplot(
                (np.zeros(1),) * 5,
                _series(
                    ["d̂ (estimate)", "w·d̂ (compensated)", "τ_δ (SMC branch)", "τ_ε (LQR branch)"],
                    ("#f58231", "#e6194b", "#911eb4", "#4363d8"),
                    dashed=(0,),
                ),
                title="coc on that axis: disturbance estimate and branches [N, N·m]",
                scales=X_SECONDS,
                aspect=1.9,
            )
        plots.dock_left()
        plots.set_width(PLOT_PANEL_WIDTH_PX)

    def _menu_sysid(self) -> int | None:
        value = self.vehicle_menu.value
        return None if value == NO_VEHICLE else int(value.split()[0])

    def _request(self, make) -> None:
        """Run a MAVLink request for the selected vehicle and show its reply."""
        if self.selected is None:
            self._show_reply(Reply(False, "no vehicle selected"))
            return
        self.reply_md.content = "Reply: … waiting"
        self._show_reply(make(self.selected))

    def _show_reply(self, reply: Reply) -> None:
        self.reply_md.content = f"Reply: **{'done' if reply.ok else 'refused'}** · {reply.text}"

    def _set_mode(self, sysid: int) -> Reply:
        v = self.link.vehicles.get(sysid)
        if v is None:
            return Reply(False, f"vehicle {sysid} not heard on MAVLink")
        mode = next((m for m in v.identity.modes if v.identity.mode_name(m) == self.mode_menu.value), None)
        if mode is None:
            return Reply(False, f"unknown mode {self.mode_menu.value}")
        return replies.set_mode(self.link, sysid, mode)

    def _target_ned(self) -> tuple[np.ndarray, float]:
        return (
            np.array([self.north.value, self.east.value, self.down.value], float),
            math.radians(self.yaw.value),
        )

    def _go(self, sysid: int) -> Reply:
        pos, yaw = self._target_ned()
        reply = replies.go_to(self.link, sysid, tuple(pos), yaw)
        if reply.ok:
            self._target_edited = False
        return reply

    def _on_target_number(self, event) -> None:
        if event.client is None:  # set by the refresh, not typed
            return
        self._target_edited = True
        pos, yaw = self._target_ned()
        self._place_gizmo(pos, yaw)

    def _on_gizmo(self, _) -> None:
        self._target_edited = True
        pos = position_from_viewer(np.array(self._gizmo.position))
        self._set_target_numbers(pos, yaw_from_viewer(self._gizmo.wxyz))

    def _set_target_numbers(self, pos_ned_m, yaw_rad: float) -> None:
        self.north.value, self.east.value, self.down.value = (round(float(x), 3) for x in pos_ned_m)
        self.yaw.value = round(math.degrees(yaw_rad), 2)

    def _place_gizmo(self, pos_ned_m, yaw_rad: float) -> None:
        self._gizmo.position = position_to_viewer(pos_ned_m)
        self._gizmo.wxyz = yaw_to_viewer(yaw_rad)

    # ---- selection and camera -----------------------------------------------------------------------------

    def _select(self, sysid: int | None) -> None:
        if sysid == self.selected or sysid not in self.scenes:
            return
        self.selected = sysid
        self._target_edited = False
        scene = self.scenes[sysid]
        L = scene.length_m
        self._gizmo.scale = 1.2 * L
        if self._gizmo_marker is not None:
            self._gizmo_marker.remove()
        self._gizmo_marker = self.server.scene.add_mesh_trimesh(
            "/target/marker", target_marker(L), cast_shadow=False, receive_shadow=False
        )
        self._gizmo.visible = True
        ident = self.link.vehicles.get(sysid)
        names = (
            [ident.identity.mode_name(m) for m in ident.identity.modes] if ident else [m.name for m in Mode]
        )
        self.mode_menu.options = names
        pose = self.feed.vehicles[sysid].pose()
        below = np.zeros(3) if pose is None else pose[0].copy()
        below[2] += 2 * L
        if self._seabed is not None:
            self._seabed.remove()
        # A seabed grid two vehicle lengths below where the vehicle was first seen, cells of half a length.
        self._seabed = self.server.scene.add_grid(
            "/seabed",
            width=SEABED_LENGTHS * L,
            height=SEABED_LENGTHS * L,
            cell_size=0.5 * L,
            section_size=5 * L,
            position=position_to_viewer(below),
            cell_color=(60, 90, 110),
            section_color=(90, 140, 170),
            plane_color=(10, 30, 45),
            plane_opacity=0.6,
            shadow_opacity=0.0,
        )
        for client in self.server.get_clients().values():
            self._aim_camera(client)

    def _aim_camera(self, client) -> None:
        if client is None or self.selected is None:
            return
        scene = self.scenes[self.selected]
        L, p = scene.length_m, scene.position_viewer
        with client.atomic():
            client.camera.up_direction = (0.0, 0.0, 1.0)
            client.camera.position = p + L * np.array([-2.6, -3.0, 1.9])
            client.camera.look_at = p

    # ---- refresh ------------------------------------------------------------------------------------------

    def run_forever(self) -> None:
        """Refresh at FRAME_RATE_HZ until `stop`; `frame_rate_hz` is what it achieved over the last second."""
        period = 1.0 / FRAME_RATE_HZ
        next_s = rate_start_s = time.monotonic()
        rate_start_frame = self._frame
        while not self._stop.is_set():
            try:
                self.refresh()
            except Exception:  # one bad frame must not take the page down
                log.exception("refresh failed")
            now = time.monotonic()
            if now - rate_start_s >= 1.0:
                self.frame_rate_hz = (self._frame - rate_start_frame) / (now - rate_start_s)
                rate_start_s, rate_start_frame = now, self._frame
            next_s += period
            if next_s - now < -period:  # fell behind (a loaded machine): skip frames rather than rush them
                next_s = now
            self._stop.wait(max(next_s - now, 0.0))

    def stop(self) -> None:
        self._stop.set()

    def refresh(self) -> None:
        """One frame: new vehicles, poses, arrows, target, status, and every PLOT_EVERY frames the plots."""
        self._frame += 1
        with self.server.atomic():
            for sysid, feed in list(self.feed.vehicles.items()):
                self._refresh_vehicle(sysid, feed)
            if self.selected is None and self.scenes:
                self._select(min(self.scenes))
            if self.selected is not None:
                self._refresh_selected(self.feed.vehicles[self.selected])

    def _refresh_vehicle(self, sysid: int, feed: VehicleFeed) -> None:
        scene = self.scenes.get(sysid)
        if scene is None:
            if feed.status is None:
                return  # its preset comes with the status
            try:
                vehicle = load_vehicle(feed.status.vehicle)
            except (ValueError, OSError):
                return
            scene = self.scenes[sysid] = VehicleScene(self.server.scene, sysid, vehicle)
            self.vehicle_menu.options = [f"{s} · {self.scenes[s].vehicle.name}" for s in sorted(self.scenes)]
        pose = feed.pose()
        if pose is None:
            return
        scene.show_pose(*pose)
        if self._frame % FORCES_EVERY == 0 and feed.control is not None:
            scene.show_forces(feed.control.thrust_n, feed.truth.current_ned_m_s if feed.truth else None)
        if self._frame % TRAIL_EVERY == 0:
            scene.extend_trail()

    def _refresh_selected(self, feed: VehicleFeed) -> None:
        c = feed.control
        if c is not None and not self._target_edited:
            self._place_gizmo(c.target_ned_m, c.target_yaw_rad)
            self._set_target_numbers(c.target_ned_m, c.target_yaw_rad)
        if self._frame % PLOT_EVERY == 0:
            self._refresh_plots(feed)
        if self._frame % STATUS_EVERY == 0:
            self.status_md.content = self._status_text(feed)
            label = f"{feed.sysid} · {self.scenes[feed.sysid].vehicle.name}"
            if self.vehicle_menu.value != label:
                self.vehicle_menu.value = label

    def _status_text(self, feed: VehicleFeed) -> str:
        v = self.link.vehicles.get(feed.sysid)
        if v is None:
            mavlink_line = "MAVLink: **not heard** (is the autopilot streaming to this GCS?)"
        else:
            age = time.monotonic() - v.heartbeat_s
            state = "OK" if self.link.alive(feed.sysid) else "**LOST**"
            mavlink_line = (
                f"MAVLink: {state}, heartbeat {age:.1f} s ago · **{'ARMED' if v.armed else 'disarmed'}**"
                f" · mode **{v.mode_name()}**"
            )
        lines = [mavlink_line]
        if feed.status is not None:
            s = feed.status
            failsafes = ", ".join(s.failsafes) if s.failsafes else "none"
            lines.append(
                f"controller **{s.controller}** · failsafes: {failsafes} · sim frame "
                f"{s.sim_frame_age_s:.2f} s ago"
            )
        if feed.control is not None:
            c = feed.control
            x = c.x12
            lines.append(
                f"t = {c.time_usec * 1e-6:.2f} s · NED {x[0]:.2f} {x[1]:.2f} {x[2]:.2f} m · "
                f"ψ {math.degrees(x[5]):.1f}° · step {c.loop_us:.0f} µs · lost {feed.lost} · "
                f"scene {self.frame_rate_hz:.0f} Hz"
            )
        return "  \n".join(lines)

    def _refresh_plots(self, feed: VehicleFeed) -> None:
        history = list(feed.history)[-PLOT_WINDOW:]
        if len(history) < 2:
            return
        # Seconds before the latest step: the x axis ends at 0, so viser keeps the whole window in view.
        t = (np.array([c.time_usec for c in history]) - history[-1].time_usec) * 1e-6
        error = np.array([c.error[:6] for c in history])
        thrust = np.array([c.thrust_n for c in history])
        axis = POSE_AXES.index(self.split_axis.value)
        x_delta = np.array([c.x_delta[axis] for c in history])
        x_eps = np.array([c.x_eps[axis] for c in history])
        self.error_plot.data = (t, *error.T)
        if thrust.shape[1] == len(self.thrust_plot.data) - 1:
            self.thrust_plot.data = (t, *thrust.T)
        self.split_plot.data = (t, x_delta, x_eps, error[:, axis])
        estimate = np.array([(c.disturbance[axis], c.weight[axis] * c.disturbance[axis],
                              c.tau_delta[axis], c.tau_eps[axis]) for c in history])
        self.estimate_plot.data = (t, *estimate.T)
