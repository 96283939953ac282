"""The Earth's field at the pad from the World Magnetic Model (``pygeomag``, offline).

WMM takes height above the WGS-84 ellipsoid; a pad altitude above mean sea level is used
as is (geoid separations of tens of metres change the field by well under 0.1 nT).
PX4's EKF2_MAG_CHECK compares the magnetometer with its own table of this model for the
GPS position, so a made-up vector would fail that check.
"""

from __future__ import annotations

from dynamics.sensors import MagConfig, MagModel, NoiseStreams

NT_PER_GAUSS = 1.0e5
Vec3 = tuple[float, float, float]


def wmm_field_ned(lat_deg: float, lon_deg: float, alt_m: float, decimal_year: float) -> Vec3:
    """Earth field (north, east, down) in gauss from the World Magnetic Model.

    Raises ValueError if the date is outside the model's lifespan.
    """
    from pygeomag import GeoMag  # imported here: only pad set-up needs it

    gm = GeoMag()
    try:
        r = gm.calculate(glat=lat_deg, glon=lon_deg, alt=alt_m / 1000.0, time=decimal_year)
    except Exception as exc:  # pygeomag raises bare Exception for dates out of range
        raise ValueError(
            f"World Magnetic Model cannot evaluate {decimal_year!r} at "
            f"({lat_deg!r}, {lon_deg!r}): {exc}"
        ) from exc
    return (r.x / NT_PER_GAUSS, r.y / NT_PER_GAUSS, r.z / NT_PER_GAUSS)


def mag_at_site(
    config: MagConfig,
    streams: NoiseStreams,
    lat_deg: float,
    lon_deg: float,
    alt_m: float,
    decimal_year: float,
    name: str = "mag",
) -> MagModel:
    """The configured fixed field if any, else the WMM field at the pad on the date."""
    f = config.field_ned_gauss
    if f is None:
        f = wmm_field_ned(lat_deg, lon_deg, alt_m, decimal_year)
    return MagModel(config, streams, f, name)
