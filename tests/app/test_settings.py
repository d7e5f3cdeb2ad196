"""Settings: the scene's site as the default place, Perez day of year from the local time, sun requested."""
from __future__ import annotations

from app.settings import Settings
from render.scene import Site


def test_fill_site_only_where_the_settings_name_no_place():
    s = Settings()
    s.sun.source, s.sun.local_time = "site", "2024-06-21T13:00+02:00"
    s.fill_site(Site(55.6761, 12.5683, 5.0, "Europe/Copenhagen"))
    assert (s.sun.latitude_deg, s.sun.longitude_deg, s.sun.elevation_m) == (55.6761, 12.5683, 5.0)
    s.fill_site(Site(10.0, 10.0, 1.0, "UTC"))
    assert s.sun.latitude_deg == 55.6761


def test_perez_day_of_year_follows_the_local_time():
    s = Settings()
    s.sky.model, s.sky.parameters = "perez", {"dhi": 100.0, "dni": 500.0}
    s.sun.source, s.sun.latitude_deg, s.sun.longitude_deg = "site", 55.68, 12.57
    s.sun.local_time = "2024-03-01T12:00+01:00"
    assert s.sky_model().parameters["day_of_year"] == 61
    s.sky.parameters["day_of_year"] = 200
    assert s.sky_model().parameters["day_of_year"] == 200


def test_sun_without_illuminance_is_left_out_unless_requested():
    s = Settings()  # CIE overcast, default angles, no illuminance
    model = s.sky_model()
    assert not s.sun_requested(model) and s.sun_light(model) is None
    assert s.sun_light(model, requested=True) is not None
    s.sun.direct_normal_illuminance = 70000.0
    assert s.sun_requested(model) and s.sun_light(model).direct_normal_illuminance == 70000.0


def test_settings_file_errors_name_the_file(tmp_path):
    import json

    import pytest

    from app.settings import Settings
    from sky_models.errors import InputError

    path = tmp_path / "s.json"
    data = Settings().to_dict()
    data["sky"]["model"] = "unifrom"
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match=r"s\.json: unknown sky model 'unifrom'"):
        Settings.load(path)


def test_refine_levels_are_saved_checked_and_default_for_old_files(tmp_path):
    import json

    import pytest

    from app.settings import REFINE_LEVELS, Settings
    from sky_models.errors import InputError

    path = tmp_path / "s.json"
    settings = Settings()
    settings.accuracy.refine_levels = 1
    settings.save(path)
    assert Settings.load(path).accuracy.refine_levels == 1
    assert [e.dtheta_deg for e in Settings.load(path).refined_sky_elements()] == [2.5]   # 5° → one level
    data = json.loads(path.read_text())
    del data["accuracy"]["refine_levels"]                 # a file written before the setting existed
    path.write_text(json.dumps(data))
    assert Settings.load(path).accuracy.refine_levels == REFINE_LEVELS
    for bad in (4, -1, 1.5, True):
        data["accuracy"]["refine_levels"] = bad
        path.write_text(json.dumps(data))
        with pytest.raises(InputError, match="refine_levels must be an integer from 0 to 3"):
            Settings.load(path)


def test_a_file_with_a_bad_sky_parameter_or_time_is_refused_on_load(tmp_path):
    """Refused when read (the app's panels would show another value, and the render fail later)."""
    import json

    import pytest

    from app.settings import Settings
    from sky_models.errors import InputError

    path = tmp_path / "s.json"
    for change, message in ((lambda d: d["sky"]["parameters"].update(cie_type=99), r"cie_type must be one of 1\.\.15"),
                            (lambda d: d["sky"]["parameters"].update(diffuse_illuminance=-5.0), r"outside the valid range"),
                            (lambda d: d["sun"].update(local_time="not a time"), r"not a time")):
        data = Settings().to_dict()
        change(data)
        path.write_text(json.dumps(data))
        with pytest.raises(InputError, match=message):
            Settings.load(path)


def test_a_settings_file_rewritten_is_read_again(tmp_path):
    """Settings.load gives each caller its own settings, and a file rewritten (other bytes of the
    same length) its new ones."""
    from app.settings import Settings

    path = tmp_path / "s.json"
    first = Settings()
    first.accuracy.dtheta_deg = 5.0
    first.save(path)
    a = Settings.load(path)
    a.accuracy.dphi_deg = 45.0                              # the caller's copy, not the cache
    assert Settings.load(path).accuracy.dphi_deg == first.accuracy.dphi_deg
    path.write_text(path.read_text().replace('"dtheta_deg": 5.0', '"dtheta_deg": 9.0'))   # same length
    assert Settings.load(path).accuracy.dtheta_deg == 9.0
