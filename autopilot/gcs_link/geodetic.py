"""Local NED ↔ geodetic coordinates about the origin (params ORIGIN_LAT, ORIGIN_LON, ORIGIN_ALT_M).

A flat-earth (tangent plane) approximation on the WGS-84 radii of curvature at the origin: exact enough over
the few kilometres a hovering vehicle covers (error grows with the square of the distance, < 1 cm at 1 km).
"""

import math
from dataclasses import dataclass

import numpy as np

WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3


@dataclass(frozen=True)
class Origin:
    """The geodetic position of local NED (0, 0, 0): latitude, longitude [deg], altitude AMSL [m]."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def _radii_m(self) -> tuple[float, float]:
        """Meridian and prime-vertical radii of curvature at the origin's latitude [m]."""
        s = math.sin(math.radians(self.lat_deg))
        w = math.sqrt(1.0 - WGS84_E2 * s * s)
        return WGS84_A_M * (1.0 - WGS84_E2) / w**3, WGS84_A_M / w

    def to_geodetic(self, pos_ned_m: np.ndarray) -> tuple[float, float, float]:
        """(lat [deg], lon [deg], alt AMSL [m]) of a local NED position."""
        r_m, r_n = self._radii_m()
        lat = self.lat_deg + math.degrees(pos_ned_m[0] / r_m)
        lon = self.lon_deg + math.degrees(pos_ned_m[1] / (r_n * math.cos(math.radians(self.lat_deg))))
        return lat, lon, self.alt_m - float(pos_ned_m[2])

    def to_ned(self, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
        """Local NED position [m] of a geodetic position (altitude AMSL)."""
        r_m, r_n = self._radii_m()
        north = math.radians(lat_deg - self.lat_deg) * r_m
        east = math.radians(lon_deg - self.lon_deg) * r_n * math.cos(math.radians(self.lat_deg))
        return np.array([north, east, self.alt_m - alt_m])
