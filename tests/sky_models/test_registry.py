"""The registry: schemas, validation, replay from parameters, doctests of the modules."""
from __future__ import annotations

import doctest
import importlib
import json
import math

import numpy as np
import pytest

from sky_models.errors import InputError
from sky_models.registry import SKY_MODELS, ModelSpec, ParameterSpec, create_sky_model
from sky_models.sun import SunPosition

SUN = SunPosition(35, 210)
CASES = {
    "uniform": {"luminance": 500.0},
    "cie": {"cie_type": 7, "zenith_luminance": 4000.0},
    "cie-overcast": {"diffuse_illuminance": 12000.0},
    "perez": {"dhi": 150.0, "dni": 400.0, "day_of_year": 30, "dew_point": 5.0},
    "preetham": {"turbidity": 4.0},
}


def test_schema_complete():
    assert set(SKY_MODELS) == {"uniform", "cie", "cie-overcast", "perez", "preetham"}
    for name, spec in SKY_MODELS.items():
        assert isinstance(spec, ModelSpec) and spec.name == name and spec.reliability_note
        for p in spec.parameters:
            assert isinstance(p, ParameterSpec)
            assert p.cli_flag.startswith("--") and p.description and p.label
            if p.default is not None:
                assert p.minimum <= p.default <= p.maximum
    assert SKY_MODELS["cie"].parameter("cie_type").choices == tuple(range(1, 16))
    assert SKY_MODELS["preetham"].has_colour


@pytest.mark.parametrize("name", list(CASES))
def test_replay_from_parameters(name):
    m = create_sky_model(name, SUN, **CASES[name])
    again = create_sky_model(name, SUN, **json.loads(json.dumps(m.parameters)))
    d = np.array([[0, 0, 1.0], [0.5, -0.5, 0.7], [-0.9, 0.1, 0.05]])
    np.testing.assert_array_equal(m.luminance(d), again.luminance(d))
    assert m.name == name
    assert m.sun.position == SUN
    assert (m.rgb(d) is None) == (not SKY_MODELS[name].has_colour)


@pytest.mark.parametrize("name,params,msg", [
    ("hosek", {}, "unknown sky model 'hosek'"),
    ("uniform", {"luminance": math.nan}, "finite"),
    ("uniform", {"luminance": math.inf}, "finite"),
    ("uniform", {"luminance": "bright"}, "must be a number"),
    ("uniform", {"colour": 3}, "unknown parameter 'colour'"),
    ("preetham", {"turbidity": 12}, "outside the valid range 2..10"),
])
def test_bad_input(name, params, msg):
    with pytest.raises(InputError, match=msg):
        create_sky_model(name, SUN, **params)


def test_sun_illuminance_validation():
    with pytest.raises(InputError, match="sun illuminance"):
        create_sky_model("uniform", SUN, sun_illuminance=math.nan)
    with pytest.raises(InputError, match="sun illuminance"):
        create_sky_model("uniform", SUN, sun_illuminance=-1)
    m = create_sky_model("cie", SUN, sun_illuminance=70000, cie_type=12)
    assert m.sun.direct_normal_illuminance == 70000
    assert create_sky_model("cie", SUN, cie_type=12).sun.direct_normal_illuminance is None


@pytest.mark.parametrize("module", ["sky_models.sun", "sky_models.cie_general_sky"])
def test_doctests(module):
    result = doctest.testmod(importlib.import_module(module))
    assert result.failed == 0 and result.attempted > 0


@pytest.mark.parametrize("name, parameters, sunny", [
    ("cie", {"cie_type": 1}, False), ("cie", {"cie_type": 3}, False), ("cie", {"cie_type": 5}, False),
    ("cie", {"cie_type": 2}, True), ("cie", {"cie_type": 12}, True), ("cie", {}, False),   # default type 1
    ("cie-overcast", {}, False), ("uniform", {}, False), ("perez", {}, True), ("preetham", {}, True),
    ("no-such-sky", {}, False),
])
def test_which_skies_depend_on_the_sun(name, parameters, sunny):
    """CIE S 011: types 1, 3 and 5 have no scattering indicatrix term (c = e = 0): the sun's place does
    not enter them; every other type, Perez and Preetham are skies with a sun in them."""
    from sky_models.registry import sky_depends_on_sun

    assert sky_depends_on_sun(name, parameters) is sunny
