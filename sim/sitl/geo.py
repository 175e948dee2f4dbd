"""Local NED metres <-> WGS-84 latitude/longitude around the EKF origin (flat earth; fine for an arena)."""
from __future__ import annotations

import math

EARTH_RADIUS_M = 6378137.0


def ned_to_latlon(north_m: float, east_m: float, origin_lat_deg: float,
                  origin_lon_deg: float) -> tuple[float, float]:
    lat_deg = origin_lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
    lon_deg = origin_lon_deg + math.degrees(
        east_m / (EARTH_RADIUS_M * math.cos(math.radians(origin_lat_deg))))
    return lat_deg, lon_deg


def latlon_to_ned(lat_deg: float, lon_deg: float, origin_lat_deg: float,
                  origin_lon_deg: float) -> tuple[float, float]:
    north_m = math.radians(lat_deg - origin_lat_deg) * EARTH_RADIUS_M
    east_m = (math.radians(lon_deg - origin_lon_deg)
              * EARTH_RADIUS_M * math.cos(math.radians(origin_lat_deg)))
    return north_m, east_m
