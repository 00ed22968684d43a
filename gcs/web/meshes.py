"""Vehicle meshes of their real shape, in body FRD [m], built with trimesh from the preset.

The presets carry mass, volume and thruster geometry but no outline, so each known preset's outline is given
here with its source; its other dimensions come from the preset (the thruster positions, the displaced volume
∇ = B / (ρ g)). An unknown preset is drawn as a box around its thrusters.
"""

import math

import numpy as np
import trimesh

from sim.model.vehicle import VehicleModel

__all__ = ["HULL_RGB", "thruster_geometry", "vehicle_length_m", "vehicle_mesh"]

HULL_RGB = (245, 196, 20)  # the hull's yellow: the browser tests find the vehicle on screen by it
FRAME_RGB = (40, 40, 46)
THRUSTER_RGB = (70, 70, 80)
TUBE_RGB = (170, 200, 225)
WATER_DENSITY_KG_M3 = 1000.0

# The paper's AUV: L = 6 m (Find_AB.m:29 non-dimensionalises with r3 = ρ L³ / 2, L = 6).
PAPER_AUV_LENGTH_M = 6.0
# BlueROV2 frame (Blue Robotics BlueROV2 technical details): 457 × 338 × 254 mm; the Heavy's vertical
# thrusters sit outside it (575 mm overall width). T200 thruster: 100 mm diameter, 113 mm long.
BLUEROV2_FRAME_M = (0.457, 0.338, 0.254)
T200_DIAMETER_M, T200_LENGTH_M = 0.100, 0.113


def _coloured(mesh: trimesh.Trimesh, rgb) -> trimesh.Trimesh:
    mesh.visual.face_colors = np.array([*rgb, 255], np.uint8)
    return mesh


def _along(mesh: trimesh.Trimesh, direction, centre) -> trimesh.Trimesh:
    """`mesh` (built along +z) turned to point along `direction` and moved to `centre`."""
    T = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], np.asarray(direction, float))
    T[:3, 3] = centre
    mesh.apply_transform(T)
    return mesh


def _displaced_volume_m3(vehicle: VehicleModel) -> float:
    return vehicle.buoyancy_n / (WATER_DENSITY_KG_M3 * vehicle.gravity_m_s2)


def _torpedo(length_m: float, diameter_m: float) -> trimesh.Trimesh:
    """A Myring-like hull along body x: elliptic nose (20 % of L), cylinder, conical tail (30 %)."""
    r, nose, tail = diameter_m / 2, 0.2 * length_m, 0.3 * length_m
    s = np.linspace(0.0, 1.0, 16)
    x_nose = length_m / 2 - nose * (1 - s)  # tip at +L/2
    r_nose = r * np.sqrt(np.clip(1 - (1 - s) ** 2, 0.0, 1.0))
    x_tail = -length_m / 2 + tail * s
    r_tail = r * (0.08 + 0.92 * np.sin(0.5 * math.pi * s))
    x = np.concatenate([x_tail, x_nose[::-1]])[::-1]
    radius = np.concatenate([r_tail, r_nose[::-1]])[::-1]
    profile = np.column_stack([np.maximum(radius, 1e-3), x])  # (radius, height) for revolve about z
    hull = trimesh.creation.revolve(profile, sections=48)
    return _along(hull, [1.0, 0.0, 0.0], [0.0, 0.0, 0.0])


def _thruster(position, direction, diameter_m: float, length_m: float) -> trimesh.Trimesh:
    duct = trimesh.creation.annulus(
        r_min=0.38 * diameter_m, r_max=diameter_m / 2, height=length_m, sections=24
    )
    hub = trimesh.creation.cylinder(radius=0.2 * diameter_m, height=0.9 * length_m, sections=12)
    return _coloured(_along(trimesh.util.concatenate([duct, hub]), direction, position), THRUSTER_RGB)


def _strut(a, b, width_m: float) -> trimesh.Trimesh:
    """A thin plate from point a to point b (pods mounted away from the hull)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.linalg.norm(b - a))
    plate = trimesh.creation.box([width_m, width_m / 4, length])
    return _coloured(_along(plate, b - a, (a + b) / 2), FRAME_RGB)


def _paper_auv(vehicle: VehicleModel) -> list[trimesh.Trimesh]:
    length = PAPER_AUV_LENGTH_M
    # Hull diameter from the displaced volume: a Myring hull fills ~0.7 of its enclosing cylinder.
    diameter = math.sqrt(_displaced_volume_m3(vehicle) / (0.7 * math.pi / 4 * length))
    parts = [_coloured(_torpedo(length, diameter), HULL_RGB)]
    size = 0.25 * diameter
    for p, d in zip(vehicle.thrusters.position_m, _directions(vehicle), strict=True):
        radial = math.hypot(p[1], p[2])
        if radial > diameter / 2:  # on a pod: a strut out to it from the hull's surface
            root = p * np.array([1.0, diameter / 2 / radial, diameter / 2 / radial])
            parts.append(_strut(root, p, 0.4 * size))
        parts.append(_thruster(p, d, size, 1.2 * size))
    return parts


def _bluerov2(vehicle: VehicleModel) -> list[trimesh.Trimesh]:
    length, width, height = BLUEROV2_FRAME_M
    panel = 0.012  # the HDPE side panels' thickness
    parts = []
    for side in (-1.0, 1.0):
        plate = trimesh.creation.box([length, panel, height])
        plate.apply_translation([0.0, side * (width / 2 - panel / 2), 0.0])
        parts.append(_coloured(plate, FRAME_RGB))
    foam = trimesh.creation.box([0.9 * length, width - 2 * panel, 0.3 * height])  # buoyancy block on top
    foam.apply_translation([0.0, 0.0, -height / 2 + 0.15 * height])
    parts.append(_coloured(foam, HULL_RGB))
    tube = trimesh.creation.cylinder(radius=0.05, height=0.8 * length, sections=32)  # electronics enclosure
    parts.append(_coloured(_along(tube, [1.0, 0.0, 0.0], [0.0, 0.0, 0.03]), TUBE_RGB))
    for p, d in zip(vehicle.thrusters.position_m, _directions(vehicle), strict=True):
        parts.append(_thruster(p, d, T200_DIAMETER_M, T200_LENGTH_M))
    return parts


def _box_around_thrusters(vehicle: VehicleModel) -> list[trimesh.Trimesh]:
    p = vehicle.thrusters.position_m
    extent = np.maximum(p.max(axis=0) - p.min(axis=0), 0.1)
    body = trimesh.creation.box(0.8 * extent)
    body.apply_translation((p.max(axis=0) + p.min(axis=0)) / 2)
    size = 0.15 * float(extent.min())
    return [_coloured(body, HULL_RGB)] + [
        _thruster(q, d, size, size) for q, d in zip(p, _directions(vehicle), strict=True)
    ]


def _directions(vehicle: VehicleModel) -> np.ndarray:
    return vehicle.thrusters.allocation[:3].T


BUILDERS = {"paper-auv": _paper_auv, "bluerov2-heavy": _bluerov2}


def vehicle_mesh(vehicle: VehicleModel) -> trimesh.Trimesh:
    """The vehicle's shape in body FRD [m], hull in HULL_RGB, thrusters at their mounting points."""
    return trimesh.util.concatenate(BUILDERS.get(vehicle.name, _box_around_thrusters)(vehicle))


def vehicle_length_m(vehicle: VehicleModel) -> float:
    """The vehicle's longest extent [m] (scales arrows, trail and the camera's distance)."""
    return float(np.max(vehicle_mesh(vehicle).extents))


def thruster_geometry(vehicle: VehicleModel) -> tuple[np.ndarray, np.ndarray]:
    """Where the thrusters sit in body FRD [m] (n, 3) and where they push, (n, 3) unit vectors."""
    return vehicle.thrusters.position_m, _directions(vehicle)
