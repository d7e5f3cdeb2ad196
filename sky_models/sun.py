"""The sun: its position (pvlib's NREL SPA or given angles) and its direct normal illuminance.

References
----------
Reda, I., Andreas, A. (2004). Solar position algorithm for solar radiation applications.
Solar Energy 76(5), 577–589. https://doi.org/10.1016/j.solener.2003.12.003
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime

import numpy as np

from sky_models.errors import InputError


def check_finite(name: str, value, unit: str = "") -> float:
    """Return ``value`` as a float, or raise InputError if it is not a finite number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {v}{(' ' + unit) if unit else ''}")
    return v


@dataclass(frozen=True)
class SunPosition:
    """Sun position in the world frame (docs/design.md §4).

    Parameters
    ----------
    altitude_deg : float
        Altitude above the horizon [°], -90..90.
    azimuth_deg : float
        Azimuth clockwise from north (N 0, E 90, S 180, W 270) [°]; normalised to [0, 360).
    """

    altitude_deg: float
    azimuth_deg: float

    def __post_init__(self):
        alt = check_finite("sun altitude", self.altitude_deg, "°")
        az = check_finite("sun azimuth", self.azimuth_deg, "°")
        if not -90.0 <= alt <= 90.0:
            raise InputError(f"sun altitude must be within -90..90°, got {alt}°")
        object.__setattr__(self, "altitude_deg", alt)
        object.__setattr__(self, "azimuth_deg", az % 360.0)

    @property
    def zenith_deg(self) -> float:
        """Zenith angle θ = 90° − altitude [°]."""
        return 90.0 - self.altitude_deg

    @property
    def direction(self) -> np.ndarray:
        """Unit vector (3,) towards the sun: (cos alt sin az, cos alt cos az, sin alt)."""
        alt = math.radians(self.altitude_deg)
        az = math.radians(self.azimuth_deg)
        return np.array(
            [math.cos(alt) * math.sin(az), math.cos(alt) * math.cos(az), math.sin(alt)],
            dtype=np.float64,
        )

    @property
    def above_horizon(self) -> bool:
        """True when the sun's altitude is > 0°."""
        return self.altitude_deg > 0.0


@dataclass(frozen=True)
class Sun:
    """The sun as one directional light (docs/design.md §2).

    Parameters
    ----------
    position : SunPosition
    direct_normal_illuminance : float or None
        Direct normal illuminance [lx]; None when neither the model nor the user gives one.
    angular_diameter_deg : float
        Apparent diameter of the solar disc [°] (0.533° by default).
    """

    position: SunPosition
    direct_normal_illuminance: float | None
    angular_diameter_deg: float = 0.533

    def __post_init__(self):
        if self.direct_normal_illuminance is not None:
            ev = check_finite("sun direct normal illuminance", self.direct_normal_illuminance, "lx")
            if ev < 0:
                raise InputError(f"sun direct normal illuminance must be >= 0 lx, got {ev} lx")
            object.__setattr__(self, "direct_normal_illuminance", ev)
        dia = check_finite("sun angular diameter", self.angular_diameter_deg, "°")
        if not 0 < dia < 10:
            raise InputError(f"sun angular diameter must be within (0, 10)°, got {dia}°")


def sun_position_from_site(
    latitude_deg: float,
    longitude_deg: float,
    elevation_m: float,
    when: datetime,
    *,
    pressure_pa: float | None = None,
    temperature_c: float = 12.0,
    delta_t_s: float | None = None,
    refraction: bool = True,
) -> SunPosition:
    """Sun position from a site and a time-zone-aware time, by pvlib's NREL SPA.

    Parameters
    ----------
    latitude_deg : float
        Latitude, north positive [°].
    longitude_deg : float
        Longitude, east positive [°].
    elevation_m : float
        Site elevation above sea level [m].
    when : datetime.datetime
        Time-zone-aware local time (a naive datetime is refused).
    pressure_pa : float, optional
        Air pressure for the refraction correction [Pa]; default from the elevation
        (``pvlib.atmosphere.alt2pres``).
    temperature_c : float
        Air temperature for the refraction correction [°C].
    delta_t_s : float or None
        TT − UT [s]; None (default) lets pvlib estimate it from the date.
    refraction : bool
        True (default) returns the apparent (refracted) altitude, as a daylighting tool sees the
        sun; False the true topocentric altitude.

    Returns
    -------
    SunPosition

    References
    ----------
    Reda & Andreas (2004), https://doi.org/10.1016/j.solener.2003.12.003; pvlib
    ``solarposition.spa_python``.

    Examples
    --------
    >>> from datetime import datetime, timedelta, timezone
    >>> t = datetime(2003, 10, 17, 12, 30, 30, tzinfo=timezone(timedelta(hours=-7)))
    >>> p = sun_position_from_site(39.742476, -105.1786, 1830.14, t, pressure_pa=82000,
    ...                            temperature_c=11, delta_t_s=67)
    >>> round(p.zenith_deg, 4), round(p.azimuth_deg, 4)
    (50.1116, 194.3402)
    """
    import pandas as pd
    import pvlib

    lat = check_finite("latitude", latitude_deg, "°")
    lon = check_finite("longitude", longitude_deg, "°")
    elev = check_finite("elevation", elevation_m, "m")
    if not -90 <= lat <= 90:
        raise InputError(f"latitude must be within -90..90°, got {lat}°")
    if not -180 <= lon <= 360:
        raise InputError(f"longitude must be within -180..180°, got {lon}°")
    if not isinstance(when, datetime):
        raise InputError(f"time must be a datetime, got {when!r}")
    if when.tzinfo is None or when.utcoffset() is None:
        raise InputError(
            f"time {when.isoformat()} has no time-zone offset; give one, e.g. 2024-06-21T12:00+02:00"
        )
    pressure = pvlib.atmosphere.alt2pres(elev) if pressure_pa is None else check_finite(
        "pressure", pressure_pa, "Pa")
    temp = check_finite("temperature", temperature_c, "°C")
    kwargs = {}
    if delta_t_s is not None:
        kwargs["delta_t"] = check_finite("delta_t", delta_t_s, "s")
    times = pd.DatetimeIndex([pd.Timestamp(when)])
    sp = pvlib.solarposition.spa_python(
        times, lat, lon, altitude=elev, pressure=pressure, temperature=temp, **kwargs)
    zen = float(sp["apparent_zenith" if refraction else "zenith"].iloc[0])
    az = float(sp["azimuth"].iloc[0])
    return SunPosition(altitude_deg=90.0 - zen, azimuth_deg=az)


def utc_offset_note(longitude_deg: float, offset_hours: float, tolerance_hours: float = 3.5) -> str | None:
    """A note when a local time's UTC offset lies far from the site's mean solar time, else None.

    Mean solar time runs longitude / 15° hours ahead of UTC (the equation of time moves the sun by
    at most ±16 min about it); civil time zones, summer time included, keep within about 3 h of
    it (Kashgar, 76° E on UTC+8: 2.9 h; Nome, 165° W on Alaska's summer UTC−8: 3.0 h). A larger
    gap is most likely an offset left at another place's value, which moves the sun by as many
    hours (or a time given in UTC on purpose). Compared modulo a day (UTC+14 at 157° W).
    """
    lon = check_finite("longitude", longitude_deg, "°")
    offset = check_finite("UTC offset", offset_hours, "h")
    solar = lon / 15.0
    gap = (offset - solar + 12.0) % 24.0 - 12.0
    if abs(gap) <= tolerance_hours:
        return None
    return (f"UTC offset {offset:+.2f} h is {abs(gap):.1f} h from mean solar time at longitude {lon:.2f}° "
            f"({solar:+.1f} h): check the offset" + (" (right if the time is meant in UTC)" if offset == 0 else ""))


#: Mean Earth radius [km] (IUGG), for the great-circle distance between two places.
EARTH_RADIUS_KM = 6371.0


def distance_km(latitude_a: float, longitude_a: float, latitude_b: float, longitude_b: float) -> float:
    """Great-circle distance between two places on a sphere of ``EARTH_RADIUS_KM`` [km] (haversine)."""
    phi_a, phi_b = math.radians(latitude_a), math.radians(latitude_b)
    d_phi, d_lambda = phi_b - phi_a, math.radians(longitude_b - longitude_a)
    h = math.sin(d_phi / 2) ** 2 + math.cos(phi_a) * math.cos(phi_b) * math.sin(d_lambda / 2) ** 2
    return 2.0 * EARTH_RADIUS_KM * math.asin(min(1.0, math.sqrt(h)))


def place_note(latitude_deg: float, longitude_deg: float, site_latitude_deg: float, site_longitude_deg: float,
               source: str, tolerance_km: float = 50.0,
               consequence: str = "the sun stands as it does there, not over the scene") -> str | None:
    """A note when the place a sun or sky was computed for (``source``: e.g. "weather file x.epw")
    lies more than ``tolerance_km`` from the scene's site, else None: the sun, and a weather file's
    sky, are then another place's (50 km moves the sun by about 0.5°)."""
    d = distance_km(latitude_deg, longitude_deg, site_latitude_deg, site_longitude_deg)
    if d <= tolerance_km:
        return None
    return (f"the place of the {source} (latitude {latitude_deg:.4f}°, longitude {longitude_deg:.4f}°) is "
            f"{d:,.0f} km from the scene's [site] (latitude {site_latitude_deg:.4f}°, longitude "
            f"{site_longitude_deg:.4f}°): {consequence}")


def in_time_zone(text: str, zone: str) -> str:
    """``text`` (ISO 8601) as a time with an offset: a time without one is the local clock time in
    ``zone`` (an IANA name, e.g. "Europe/Copenhagen": summer time applies), the offset written out.

    A time that already has an offset is returned as given. A clock time the zone skips (the hour
    clocks go forward) is refused; in the repeated hour (clocks go back) the first is taken.
    """
    from datetime import timezone
    from zoneinfo import ZoneInfo

    try:
        t = datetime.fromisoformat(str(text).strip().replace("Z", "+00:00"))
    except ValueError:
        raise InputError(f"time {text!r} is not ISO 8601 (e.g. 2024-06-21T12:00 or 2024-06-21T12:00+02:00)") from None
    if t.tzinfo is not None:
        return str(text).strip()
    local = t.replace(tzinfo=ZoneInfo(zone))
    if local.astimezone(timezone.utc).astimezone(ZoneInfo(zone)).replace(tzinfo=None) != t:
        raise InputError(f"time {text!r} does not exist in {zone} (the clocks skip it); give an offset")
    return local.isoformat()


def day_of_year(text: str) -> int:
    """The day of year (1..366) of an ISO 8601 local time with an offset (``parse_time``): the
    date of the extraterrestrial irradiance in a Perez sky's brightness Δ."""
    return parse_time(text).timetuple().tm_yday


def parse_time(text: str) -> datetime:
    """Parse an ISO 8601 time with an offset (``2024-06-21T12:00+02:00``); naive times refused."""
    try:
        t = datetime.fromisoformat(str(text).strip().replace("Z", "+00:00"))
    except ValueError:
        raise InputError(f"time {text!r} is not ISO 8601 (e.g. 2024-06-21T12:00+02:00)") from None
    if t.tzinfo is None:
        raise InputError(f"time {text!r} has no time-zone offset (e.g. 2024-06-21T12:00+02:00)")
    return t
