"""The 3D scene of one vehicle: its mesh, thruster arrows, trail and the current, in the viewer frame.

Everything it draws comes in world NED / body FRD and goes through `gcs.web.frames`.
"""

from collections import deque

import numpy as np
import trimesh
import viser

from gcs.web.frames import attitude_to_viewer, position_to_viewer, vector_to_viewer
from gcs.web.meshes import thruster_geometry, vehicle_length_m, vehicle_mesh
from sim.model.vehicle import VehicleModel

__all__ = ["TARGET_RGB", "VehicleScene", "target_marker"]

TARGET_RGB = (226, 40, 226)  # the target ring's magenta: the browser tests find the target on screen by it
FORWARD_RGB = np.array([40, 170, 255])  # thruster pushing along its direction
REVERSE_RGB = np.array([235, 60, 60])  # pushing against it
IDLE_RGB = np.array([150, 150, 150])
CURRENT_RGB = (60, 220, 200)
TRAIL_RGB = (255, 255, 255)
TRAIL_POINTS = 300
TRAIL_MIN_STEP = 0.05  # of the vehicle length: closer points are not added
CURRENT_LENGTHS_PER_M_S = 4.0
VISIBLE_CHANGE = 0.01  # of a thruster's rating, or m/s of current: smaller changes are not re-sent


def _arrow_style(length_m: float) -> dict:
    return dict(shaft_radius=0.012 * length_m, head_radius=0.03 * length_m, head_length=0.07 * length_m)


def target_marker(length_m: float) -> trimesh.Trimesh:
    """A horizontal ring around the target (it stays visible around a vehicle hovering there) and a tick
    pointing along the target heading, in the target's body frame (FRD) [m]."""
    ring = trimesh.creation.torus(
        major_radius=0.75 * length_m, minor_radius=0.03 * length_m, major_sections=48, minor_sections=8
    )
    tick = trimesh.creation.box([0.35 * length_m, 0.05 * length_m, 0.05 * length_m])
    tick.apply_translation([0.95 * length_m, 0.0, 0.0])
    marker = trimesh.util.concatenate([ring, tick])
    marker.visual.face_colors = np.array([*TARGET_RGB, 255], np.uint8)
    return marker


class VehicleScene:
    """The scene nodes of vehicle `sysid` under /vehicles/<sysid>."""

    def __init__(self, scene: viser.SceneApi, sysid: int, vehicle: VehicleModel):
        self.scene, self.sysid, self.vehicle = scene, sysid, vehicle
        self.length_m = vehicle_length_m(vehicle)
        self.root = f"/vehicles/{sysid}"
        self.body = scene.add_frame(f"{self.root}/body", show_axes=False)
        scene.add_mesh_trimesh(f"{self.root}/body/mesh", vehicle_mesh(vehicle), cast_shadow=False,
                               receive_shadow=False)
        scene.add_label(
            f"{self.root}/body/label", f"sysid {sysid}", position=(0.0, 0.0, -0.6 * self.length_m)
        )
        self._positions, self._directions = thruster_geometry(vehicle)
        self._rating_n = vehicle.thrusters.rating_n
        self._trail: deque = deque(maxlen=TRAIL_POINTS)
        self._current_node = scene.add_frame(f"/current/{sysid}", show_axes=False)
        self._command: np.ndarray | None = None  # what the arrows show now
        self._current: np.ndarray | None = None
        self.position_viewer = np.zeros(3)

    def show_pose(self, pos_ned_m: np.ndarray, quat: np.ndarray) -> None:
        """Draw the vehicle at pos_ned_m [m], world NED, with attitude quat (body → NED)."""
        self.position_viewer = position_to_viewer(pos_ned_m)
        self.body.position = self.position_viewer
        self.body.wxyz = attitude_to_viewer(quat)
        self._current_node.position = self.position_viewer + np.array([0.0, 0.0, 0.8 * self.length_m])

    def show_forces(self, thrust_n, current_ned_m_s) -> None:
        """Thruster arrows for the commands thrust_n [N] and the current arrow [m/s, world NED] (None:
        unknown); each re-sent to the browser only when it changed visibly."""
        thrust_n = np.asarray(thrust_n, float)
        if thrust_n.shape == self._rating_n.shape:
            command = np.clip(thrust_n / self._rating_n, -1.5, 1.5)
            if self._command is None or np.max(np.abs(command - self._command)) > VISIBLE_CHANGE:
                self._command = command
                self._show_thrust(command)
        if current_ned_m_s is not None:
            current = np.asarray(current_ned_m_s, float)
            if self._current is None or np.max(np.abs(current - self._current)) > VISIBLE_CHANGE:
                self._current = current
                self._show_current(current)

    def _show_thrust(self, command: np.ndarray) -> None:
        # A thruster's arrow is the force it puts on the vehicle, body FRD: 0.6 L long at its rating, and
        # as √|command| so that hovering's small commands still show.
        scaled = np.sign(command) * np.sqrt(np.abs(command))
        ends = self._positions + self._directions * (0.6 * self.length_m * scaled)[:, None]
        weight = np.clip(np.abs(scaled), 0.0, 1.0)[:, None]
        hue = np.where(command[:, None] >= 0, FORWARD_RGB, REVERSE_RGB)
        colors = (IDLE_RGB + weight * (hue - IDLE_RGB)).astype(np.uint8)
        self.scene.add_arrows(
            f"{self.root}/body/thrust",
            np.stack([self._positions, ends], axis=1),
            colors,
            **_arrow_style(self.length_m),
        )

    def _show_current(self, current_ned_m_s: np.ndarray) -> None:
        # Drawn above the vehicle in world axes, CURRENT_LENGTHS_PER_M_S vehicle lengths per m/s.
        end = vector_to_viewer(current_ned_m_s) * CURRENT_LENGTHS_PER_M_S * self.length_m
        self.scene.add_arrows(
            f"/current/{self.sysid}/arrow", np.array([[np.zeros(3), end]]), CURRENT_RGB,
            **_arrow_style(self.length_m),
        )

    def extend_trail(self) -> None:
        """Add the vehicle's position to its trail (when it moved) and redraw the trail."""
        p = self.position_viewer
        if self._trail and np.linalg.norm(p - self._trail[-1]) < TRAIL_MIN_STEP * self.length_m:
            return
        self._trail.append(p.copy())
        if len(self._trail) >= 2:
            points = np.array(self._trail)
            segments = np.stack([points[:-1], points[1:]], axis=1)
            self.scene.add_line_segments(
                f"/trail/{self.sysid}", segments, TRAIL_RGB, thickness=0.01 * self.length_m
            )
