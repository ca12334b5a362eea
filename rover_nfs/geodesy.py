"""Local east/north metres ⇄ WGS84 latitude/longitude around a fixed origin.

Units: latitudes and longitudes in degrees, altitudes and distances in metres, x east and
y north. The maths is pymap3d's exact ellipsoidal ENU transform (WGS84), so round trips are
exact to well under a millimetre within tens of kilometres of the origin.

This module imports nothing else from the package; maps, missions and the simulated rover all
use it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

# pymap3d is imported where a conversion runs: it pulls in dateutil and takes about 40 ms to
# import, which every one-shot ``rover-nfs plan`` of a map in local metres would pay for
# nothing.

__all__ = ["GeoOrigin", "LocalFrame", "distance_m"]


@dataclass(frozen=True, slots=True)
class GeoOrigin:
    """The geographic point that local (0, 0) stands for."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.lat_deg) and -90.0 <= self.lat_deg <= 90.0):
            raise ValueError(
                f"origin latitude must be within [-90, 90] degrees, got {self.lat_deg!r}"
            )
        if not (np.isfinite(self.lon_deg) and -180.0 <= self.lon_deg <= 180.0):
            raise ValueError(
                f"origin longitude must be within [-180, 180] degrees, got {self.lon_deg!r}"
            )
        if not np.isfinite(self.alt_m):
            raise ValueError(f"origin altitude must be finite, got {self.alt_m!r}")


FloatArray = npt.NDArray[np.float64]


class LocalFrame:
    """A tangent-plane frame (east, north) in metres around ``origin``.

    >>> frame = LocalFrame(GeoOrigin(52.0, 5.0, 10.0))
    >>> lat, lon = frame.to_latlon(100.0, 0.0)
    >>> x, y = frame.to_local(lat, lon)
    >>> round(float(x), 6), round(float(y), 6)
    (100.0, 0.0)
    """

    def __init__(self, origin: GeoOrigin) -> None:
        self.origin = origin

    def to_latlon(
        self, x_east_m: float | FloatArray, y_north_m: float | FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Local metres to (lat_deg, lon_deg); scalars or arrays, on the origin's height.

        A point of the map lies on the ellipsoid at the origin's height, not on the tangent
        plane (which rises 7.8 m above it 10 km out), so the up component is solved for: a
        few Newton steps make the inverse :meth:`to_local` exact to the micrometre.
        """
        import pymap3d

        o = self.origin
        up_m: float | FloatArray = 0.0
        for _ in range(3):
            lat, lon, alt = pymap3d.enu2geodetic(
                x_east_m, y_north_m, up_m, o.lat_deg, o.lon_deg, o.alt_m, deg=True
            )
            up_m = up_m - (alt - o.alt_m)
        return lat, lon

    def to_local(
        self, lat_deg: float | FloatArray, lon_deg: float | FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """(lat_deg, lon_deg) on the origin's height to local (x_east_m, y_north_m)."""
        import pymap3d

        o = self.origin
        east, north, _up = pymap3d.geodetic2enu(
            lat_deg, lon_deg, o.alt_m, o.lat_deg, o.lon_deg, o.alt_m, deg=True
        )
        return east, north


def distance_m(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """The geodesic distance between two points on the WGS84 ellipsoid (Vincenty, pymap3d).

    Unlike the local frame's tangent plane, this holds for points anywhere on Earth: it is what
    says how far a vehicle is from a map on the other side of the world.

    >>> round(distance_m(52.0, 5.0, 52.0, 5.0), 3)
    0.0
    >>> round(distance_m(0.0, 0.0, 0.0, 1.0) / 1000.0, 1)
    111.3
    """
    from pymap3d.vincenty import vdist

    metres, _azimuth = vdist(lat1_deg, lon1_deg, lat2_deg, lon2_deg)
    return float(metres)
