"""One hour of a weather file (EPW or TMY3, read with pvlib) as inputs of the Perez sky.

EPW rows are hour-ending: hour H (1..24) covers H−1:00 to H:00 local standard time. The sun is
placed at the middle of the hour (H − 0.5), as Radiance's ``epw2wea``/``gendaylit`` workflows do.
"""
from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from pathlib import Path

from sky_models.errors import InputError
from sky_models.sun import SunPosition, sun_position_from_site


@dataclass(frozen=True)
class WeatherHour:
    """The Perez inputs of one weather-file hour.

    Attributes
    ----------
    when : datetime
        Middle of the hour, local standard time with its offset.
    latitude_deg, longitude_deg, elevation_m : float
        Site from the file header.
    dhi, dni : float
        Diffuse horizontal and direct normal irradiance [W/m²].
    dew_point : float or None
        Dew-point temperature [°C].
    sun : SunPosition
        Sun position at ``when`` (NREL SPA).
    """

    when: _dt.datetime
    latitude_deg: float
    longitude_deg: float
    elevation_m: float
    dhi: float
    dni: float
    dew_point: float | None
    sun: SunPosition

    @property
    def day_of_year(self) -> int:
        return self.when.timetuple().tm_yday


def _parse_date(date) -> tuple[int | None, int, int]:
    """(year or None, month, day) of ``date``: a date, ``YYYY-MM-DD``, ``MM-DD`` or ``MM/DD``."""
    if isinstance(date, _dt.date):
        return date.year, date.month, date.day
    text = str(date).strip()
    for fmt in ("%Y-%m-%d", "%m-%d", "%m/%d"):
        try:
            d = _dt.datetime.strptime(text, fmt)
            return (d.year if fmt == "%Y-%m-%d" else None), d.month, d.day
        except ValueError:
            continue
    raise InputError(f"date {date!r} is not YYYY-MM-DD or MM-DD")


def read_weather_hour(path, date, hour: int) -> WeatherHour:
    """Read the record of ``date`` (month and day) and ``hour`` (1..24, hour-ending) from a file.

    Parameters
    ----------
    path : str or Path
        An ``.epw`` (EnergyPlus) or ``.csv`` (TMY3) file.
    date : str or date
        ``YYYY-MM-DD`` or ``MM-DD``: the record is found by month and day (typical-year files
        mix years); the year, where given, dates the sun's position (else 2001, a common year).
    hour : int
        Hour-ending 1..24 in local standard time.
    """
    import pvlib

    p = Path(path)
    if not p.is_file():
        raise InputError(f"weather file {str(p)!r} not found")
    try:
        h = int(hour)
    except (TypeError, ValueError):
        raise InputError(f"hour must be an integer 1..24, got {hour!r}") from None
    if h != hour or not 1 <= h <= 24:
        raise InputError(f"hour must be an integer 1..24 (hour-ending), got {hour!r}")
    given_year, month, day = _parse_date(date)
    try:
        if p.suffix.lower() == ".epw":
            data, meta = pvlib.iotools.read_epw(p)
            sel = data[(data["month"] == month) & (data["day"] == day) & (data["hour"] == h)]
            lat, lon, elev, tz = meta["latitude"], meta["longitude"], meta["altitude"], meta["TZ"]
            dew_col = "temp_dew"
        else:
            data, meta = pvlib.iotools.read_tmy3(p, map_variables=True)
            idx = data.index - _dt.timedelta(hours=1)  # hour-ending -> start of the hour
            sel = data[(idx.month == month) & (idx.day == day) & (idx.hour == h - 1)]
            lat, lon, elev, tz = meta["latitude"], meta["longitude"], meta["altitude"], meta["TZ"]
            dew_col = "temp_dew"
    except InputError:
        raise
    except Exception as exc:  # pvlib raises many kinds on a malformed file
        raise InputError(f"cannot read weather file {str(p)!r}: {exc}") from None
    if len(sel) == 0:
        raise InputError(f"weather file {p.name!r} has no record for {month:02d}-{day:02d} hour {h}")
    row = sel.iloc[0]
    tzinfo = _dt.timezone(_dt.timedelta(hours=float(tz)))
    year = 2001 if given_year is None else given_year   # 2001: a common year, as typical-year files are
    when = _dt.datetime(year, month, day, tzinfo=tzinfo) + _dt.timedelta(hours=h - 0.5)
    dhi, dni = float(row["dhi"]), float(row["dni"])
    dew = float(row[dew_col]) if dew_col in row.index else None
    if dew is not None and not -90 < dew < 70:
        dew = None  # EPW missing value (99.9)
    sun = sun_position_from_site(float(lat), float(lon), float(elev), when)
    return WeatherHour(when, float(lat), float(lon), float(elev), dhi, dni, dew, sun)
