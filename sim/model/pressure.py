"""The depth sensor's physics: the absolute pressure of the water column over the vehicle.

One function for every side: the sim packs it into HIL_SENSOR (`sim.hil`), the tests check the wire against
it.
The sensor is at CO. Above the surface (depth < 0, by at most half the hull's height: the plant's hull loses
its buoyancy as it emerges) the formula carries on, as ArduSub SITL's `AP_Baro::SimpleUnderWaterAtmosphere`
does.
"""

SEA_LEVEL_PRESSURE_HPA = 1013.25
WATER_DENSITY_KG_M3 = 1025.0  # sea water


def pressure_hpa(depth_m: float, gravity_m_s2: float) -> float:
    """Absolute pressure at depth_m below the surface [hPa] under the preset's gravity_m_s2:
    1013.25 + ρ g depth / 100."""
    return SEA_LEVEL_PRESSURE_HPA + WATER_DENSITY_KG_M3 * gravity_m_s2 * depth_m / 100.0
