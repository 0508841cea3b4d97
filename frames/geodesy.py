"""WGS84 local-NED <-> geodetic conversions about a scenario origin, via pymap3d.

Altitudes are AMSL (CONTRACT.md 1). pymap3d works in heights above the ellipsoid; the
geoid undulation ``N`` at the origin (``geoid_undulation_m``, HAE = AMSL + N) is treated as
constant over the scenario area. The error that leaves is the geoid slope, typically under
1 m over 10 km, far below the tracker's altitude errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymap3d


@dataclass(frozen=True)
class GeodeticOrigin:
    """The WGS84 point whose tangent plane is the world NED frame."""

    lat_deg: float
    lon_deg: float
    alt_m: float  # AMSL
    geoid_undulation_m: float = 0.0

    def __post_init__(self) -> None:
        for key in ("lat_deg", "lon_deg", "alt_m", "geoid_undulation_m"):
            v = getattr(self, key)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise ValueError(f"origin {key} must be a finite number, got {v!r}")
        if not -90.0 <= self.lat_deg <= 90.0:
            raise ValueError(f"origin lat_deg must be in [-90, 90], got {self.lat_deg}")
        if not -180.0 <= self.lon_deg <= 360.0:
            raise ValueError(f"origin lon_deg must be in [-180, 360], got {self.lon_deg}")

    @property
    def _h0(self) -> float:
        return self.alt_m + self.geoid_undulation_m

    def to_geodetic(self, ned_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Local NED (..., 3) in metres -> (lat_deg, lon_deg, alt_m AMSL)."""
        ned = np.asarray(ned_m, dtype=float)
        lat, lon, h = pymap3d.ned2geodetic(ned[..., 0], ned[..., 1], ned[..., 2],
                                           self.lat_deg, self.lon_deg, self._h0)
        lon = (np.asarray(lon) + 180.0) % 360.0 - 180.0
        return np.asarray(lat), lon, np.asarray(h) - self.geoid_undulation_m

    def to_ned(self, lat_deg, lon_deg, alt_m) -> np.ndarray:
        """(lat_deg, lon_deg, alt_m AMSL) -> local NED (..., 3) in metres."""
        n, e, d = pymap3d.geodetic2ned(lat_deg, lon_deg,
                                       np.asarray(alt_m, dtype=float) + self.geoid_undulation_m,
                                       self.lat_deg, self.lon_deg, self._h0)
        return np.stack([np.asarray(n), np.asarray(e), np.asarray(d)], axis=-1)
