"""The 3D scene of one vehicle: its mesh, thruster arrows, trail and the current, in the viewer frame.

Everything it draws comes in world NED / body FRD and goes through `gcs.web.frames`.
"""

from collections import deque

import numpy as np
import trimesh
import viser

from gcs.web.frames import attitude_to_viewer, position_to_viewer, vector_to_viewer
from gcs.web.meshes import thruster_geometry, vehicle_length_m, vehicle_mesh
from sim.vehicle import Vehicle

__all__ = ["TARGET_RGB", "VehicleScene", "target_marker"]

TARGET_RGB = (226, 40, 226)  # the target ring's magenta: the browser tests find the target on screen by it
FORWARD_RGB = np.array([40, 170, 255])  # thruster pushing along its direction
REVERSE_RGB = np.array([235, 60, 60])  # pushing against it
IDLE_RGB = np.array([150, 150, 150])
CURRENT_RGB = (60, 220, 200)
TRAIL_RGB = (255, 255, 255)
TRAIL_POINTS = 300
TRAIL_MIN_STEP = 0.02  # of the vehicle length: closer points are not added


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

    def __init__(self, scene: viser.SceneApi, sysid: int, vehicle: Vehicle):
        self.scene, self.sysid, self.vehicle = scene, sysid, vehicle
        self.length_m = vehicle_length_m(vehicle)
        self.root = f"/vehicles/{sysid}"
        self.body = scene.add_frame(f"{self.root}/body", show_axes=False)
        scene.add_mesh_trimesh(f"{self.root}/body/mesh", vehicle_mesh(vehicle))
        scene.add_label(
            f"{self.root}/body/label", f"sysid {sysid}", position=(0.0, 0.0, -0.6 * self.length_m)
        )
        self._positions, self._directions = thruster_geometry(vehicle)
        self._rating_n = vehicle.thrusters.rating_n
        self._trail: deque = deque(maxlen=TRAIL_POINTS)
        self.position_viewer = np.zeros(3)

    def show(self, pos_ned_m: np.ndarray, quat: np.ndarray, thrust_n, current_ned_m_s) -> None:
        """Draw the vehicle at pos_ned_m [m] with attitude quat (body → NED), its thrusters' commands
        thrust_n [N] and the water current [m/s] (None: unknown)."""
        self.position_viewer = position_to_viewer(pos_ned_m)
        self.body.position = self.position_viewer
        self.body.wxyz = attitude_to_viewer(quat)
        self._show_thrust(np.asarray(thrust_n, float))
        if current_ned_m_s is not None:
            self._show_current(np.asarray(current_ned_m_s, float))
        self._extend_trail()

    def _show_thrust(self, thrust_n: np.ndarray) -> None:
        if thrust_n.shape != self._rating_n.shape:
            return
        command = np.clip(thrust_n / self._rating_n, -1.5, 1.5)
        # A thruster's arrow is the force it puts on the vehicle, body FRD, 0.5 L long at its rating.
        ends = self._positions + self._directions * (0.5 * self.length_m * command)[:, None]
        weight = np.clip(np.abs(command), 0.0, 1.0)[:, None]
        hue = np.where(command[:, None] >= 0, FORWARD_RGB, REVERSE_RGB)
        colors = (IDLE_RGB + weight * (hue - IDLE_RGB)).astype(np.uint8)
        self.scene.add_arrows(
            f"{self.root}/body/thrust",
            np.stack([self._positions, ends], axis=1),
            colors,
            **_arrow_style(self.length_m),
        )

    def _show_current(self, current_ned_m_s: np.ndarray) -> None:
        # Drawn above the vehicle, 1 L long per m/s, in world axes.
        start = self.position_viewer + np.array([0.0, 0.0, 0.8 * self.length_m])
        end = start + vector_to_viewer(current_ned_m_s) * self.length_m
        self.scene.add_arrows(
            f"/current/{self.sysid}", np.array([[start, end]]), CURRENT_RGB, **_arrow_style(self.length_m)
        )

    def _extend_trail(self) -> None:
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
