"""The simulated rover's own frames: east/north metres around a point ⇄ WGS84, with pymap3d.

The vehicle side converts positions itself instead of borrowing the ground side's
``rover_nfs.geodesy``: were one of the two wrong (a swapped axis, a sign, a datum), the
simulated rover would drive somewhere else than the ground station believes, and the
end-to-end tests, which compare the rover's own track with the map, would see it.

Points are on the ellipsoid at the origin's height (a field is flat to within its own
height, and GPS reports it so), not on the tangent plane, which rises 7.8 m above the
ellipsoid 10 km out: :meth:`EnuFrame.to_latlon` solves for the up component that puts the
point at the origin's height.
"""

from __future__ import annotations

import pymap3d

__all__ = ["EnuFrame"]


class EnuFrame:
    """East/north metres around (``lat_deg``, ``lon_deg``, ``alt_m``), WGS84.

    >>> frame = EnuFrame(-35.363262, 149.165237, 584.0)
    >>> lat, lon = frame.to_latlon(100.0, -50.0)
    >>> [round(v, 6) for v in frame.to_local(lat, lon)]
    [100.0, -50.0]
    """

    def __init__(self, lat_deg: float, lon_deg: float, alt_m: float = 0.0) -> None:
        if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
            raise ValueError(f"origin ({lat_deg!r}, {lon_deg!r}) is not a latitude, longitude")
        self.lat_deg = float(lat_deg)
        self.lon_deg = float(lon_deg)
        self.alt_m = float(alt_m)

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(east_m, north_m) of a point at the origin's height."""
        east, north, _up = pymap3d.geodetic2enu(lat_deg, lon_deg, self.alt_m, self.lat_deg,
                                                self.lon_deg, self.alt_m, deg=True)
        return float(east), float(north)

    def to_latlon(self, east_m: float, north_m: float) -> tuple[float, float]:
        """(lat_deg, lon_deg) of the point east/north of the origin, at the origin's height."""
        up_m = 0.0
        for _ in range(3):  # the height error shrinks a thousandfold a step
            lat, lon, alt = pymap3d.enu2geodetic(east_m, north_m, up_m, self.lat_deg,
                                                 self.lon_deg, self.alt_m, deg=True)
            up_m -= float(alt) - self.alt_m
        return float(lat), float(lon)
