"""Local NED ↔ geodetic coordinates about the origin (params ORIGIN_LAT, ORIGIN_LON, ORIGIN_ALT_M).

North and east are those of the WGS-84 tangent plane at the origin, through Earth-centred Earth-fixed
coordinates (pymap3d's `geodetic2ned`, < 1 mm at any distance a vehicle covers). Down is the altitude below
the origin's, as ArduPilot's `Location` takes it and as the sim's flat world has it (depth 0 is the surface
everywhere), not the tangent plane's down, which leaves the surface by the Earth's curvature (d²/2R: 7.8 cm
at 1 km). Altitudes count as heights above the ellipsoid: the origin's altitude is the only reference.
"""

import math
from dataclasses import dataclass

import numpy as np

WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3
LATITUDE_ITERATIONS = 6  # the fixed point gains a factor e² (~7e-3) each: 6 reach 1e-13 rad, < 1 µm
ALTITUDE_ITERATIONS = 3  # each divides the altitude error by ~1e8 at 10 km


def _ecef_m(lat_rad: float, lon_rad: float, h_m: float) -> tuple[float, float, float]:
    s = math.sin(lat_rad)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)  # prime-vertical radius of curvature
    r = (n + h_m) * math.cos(lat_rad)
    return r * math.cos(lon_rad), r * math.sin(lon_rad), (n * (1.0 - WGS84_E2) + h_m) * s


def _geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    """(lat [rad], lon [rad], height [m]) of an ECEF point."""
    p = math.hypot(x, y)
    lat = math.atan2(z, p * (1.0 - WGS84_E2))
    for _ in range(LATITUDE_ITERATIONS):
        s = math.sin(lat)
        n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)
        lat = math.atan2(z + WGS84_E2 * n * s, p)
    s = math.sin(lat)
    h = p * math.cos(lat) + z * s - WGS84_A_M * math.sqrt(1.0 - WGS84_E2 * s * s)  # valid at the poles too
    return lat, math.atan2(y, x), h


@dataclass(frozen=True)
class Origin:
    """The geodetic position of local NED (0, 0, 0): latitude, longitude [deg], altitude AMSL [m]."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def _frame(self) -> tuple[tuple[float, float, float], tuple[tuple[float, ...], ...]]:
        """The origin in ECEF [m] and the rows of the ECEF -> (north, east, tangent-plane down) rotation."""
        lat, lon = math.radians(self.lat_deg), math.radians(self.lon_deg)
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        rows = ((-sl * co, -sl * so, cl), (-so, co, 0.0), (-cl * co, -cl * so, -sl))
        return _ecef_m(lat, lon, self.alt_m), rows

    def to_geodetic(self, pos_ned_m: np.ndarray) -> tuple[float, float, float]:
        """(lat [deg], lon [deg], alt AMSL [m]) of a local NED position."""
        north, east, down = (float(v) for v in pos_ned_m[:3])
        alt = self.alt_m - down
        o, rows = self._frame()
        plane_down = down  # the tangent plane's down of the point at altitude `alt`, found by iteration
        for _ in range(ALTITUDE_ITERATIONS):
            ned = (north, east, plane_down)
            x, y, z = (o[i] + sum(rows[k][i] * ned[k] for k in range(3)) for i in range(3))
            lat, lon, h = _geodetic(x, y, z)
            plane_down += h - alt
        return math.degrees(lat), math.degrees(lon), alt

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
        """Local NED position [m] of a geodetic position (altitude AMSL)."""
        o, rows = self._frame()
        p = _ecef_m(math.radians(lat_deg), math.radians(lon_deg), alt_m)
        d = [p[i] - o[i] for i in range(3)]
        north, east = (sum(r[i] * d[i] for i in range(3)) for r in rows[:2])
        return np.array([north, east, self.alt_m - alt_m])
