"""The hemicube's texel geometry against closed forms (sky_models/hemicube.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sky_models.discretisation import element_geometry
from sky_models.errors import InputError
from sky_models.hemicube import check_resolution, hemicube, polygon_vector_solid_angle
from sky_models.registry import create_sky_model
from sky_models.sun import SunPosition


@pytest.mark.parametrize("resolution", [16, 64, 512])
def test_texels_tile_the_hemisphere(resolution):
    """Σ ΔΩ = 2π, Σ Φ = (0, 0, π) (the hemisphere's solid angle and cosine integral), every
    texel's vector solid angle points at its centre and is shorter than its solid angle."""
    cube = hemicube(resolution)
    assert len(cube) == 3 * resolution ** 2
    assert cube.solid_angles.sum() == pytest.approx(2 * math.pi, rel=1e-12)
    np.testing.assert_allclose(cube.vector_solid_angles.sum(axis=0), [0.0, 0.0, math.pi], atol=1e-12)
    length = np.linalg.norm(cube.vector_solid_angles, axis=1)
    assert np.all(length <= cube.solid_angles * (1 + 1e-12))
    cosine = np.einsum("ij,ij->i", cube.vector_solid_angles, cube.directions) / length
    assert cosine.min() > 1 - 1e-5
    assert np.all(cube.directions[:, 2] > 0)


@pytest.mark.parametrize("tilt_deg", [0.0, 30.0, 60.0, 90.0, 135.0])
def test_a_tilted_plane_sees_the_isotropic_tilt_factor(tilt_deg):
    """Σ max(0, n·Φ_t) over the upper hemisphere = π (1 + cos β) / 2 for a plane tilted by β."""
    cube = hemicube(256)
    b = math.radians(tilt_deg)
    n = np.array([math.sin(b), 0.0, math.cos(b)])
    seen = np.maximum(0.0, cube.vector_solid_angles @ n).sum()
    # texels the plane cuts count by their vector's sign only: a texel's width of cosine ~ 1e-5
    assert seen == pytest.approx(math.pi * (1 + math.cos(b)) / 2, rel=2e-4, abs=2e-4)


def test_lamberts_formula_on_an_octant():
    """The octant x, y, z > 0: ∫ ω dΩ = (π/4, π/4, π/4) (each component a quarter of a hemisphere's
    cosine integral π)."""
    octant = np.eye(3)[None]
    np.testing.assert_allclose(polygon_vector_solid_angle(octant)[0], [math.pi / 4] * 3, rtol=1e-12)


def test_element_index_bins_texels_into_their_elements():
    """Each texel's centre lies inside the element it is binned into, and the texels' solid angles
    per element add up to the element's (to the texels along its edges)."""
    cube = hemicube(256)
    tb, pb, solid, _, _ = element_geometry(10.0, 10.0)
    index = cube.element_index(10.0, 10.0)
    theta = np.arccos(cube.directions[:, 2])
    phi = np.mod(np.arctan2(cube.directions[:, 0], cube.directions[:, 1]), 2 * math.pi)
    assert np.all((theta >= tb[index, 0] - 1e-12) & (theta <= tb[index, 1] + 1e-12))
    assert np.all((phi >= pb[index, 0] - 1e-12) & (phi <= pb[index, 1] + 1e-12))
    binned = np.bincount(index, weights=cube.solid_angles, minlength=len(solid))
    np.testing.assert_allclose(binned, solid, rtol=0.05)


def test_finer_hemicubes_take_the_luminance_of_their_finest_blocks():
    """Past ``finest`` texels a side, a texel's luminance is that of the coarser texel holding it;
    a uniform sky is uniform either way."""
    model = create_sky_model("cie", SunPosition(35.0, 160.0), cie_type=12)
    fine, coarse = hemicube(256), hemicube(64)
    parent = fine.parent_index(coarse)
    # the parent holds the child: their directions are within a coarse texel of each other
    assert np.arccos(np.clip(np.einsum("ij,ij->i", fine.directions, coarse.directions[parent]), -1, 1)).max() \
        < math.radians(2.0 * 90.0 / 64)
    np.testing.assert_array_equal(fine.luminance(model, finest=64), coarse.luminance(model)[parent])
    uniform = create_sky_model("uniform", luminance=1234.0)
    np.testing.assert_allclose(fine.luminance(uniform, finest=64), 1234.0)


@pytest.mark.parametrize("bad", [0, 3, 8192, 1.5, "a", None])
def test_resolutions_are_powers_of_two_in_range(bad):
    with pytest.raises(InputError, match="per-receiver map resolution must be"):
        check_resolution(bad)


def test_a_good_resolution_is_returned():
    assert check_resolution(512) == 512
