"""Perez all-weather sky luminance model, with the Perez 1990 luminous efficacy models.

Relative luminance (Perez, Seals, Michalsky 1993, eq. 1):

.. math::

    l_v(\\zeta, \\gamma) = [1 + a\\,\\exp(b/\\cos\\zeta)]\\,[1 + c\\,\\exp(d\\gamma) + e\\cos^2\\gamma]

with ζ the zenith angle of the sky element and γ its angle to the sun. The coefficients follow
x = x₁(ε) + x₂(ε) Z + Δ [x₃(ε) + x₄(ε) Z] for x in a..e in each of the 8 sky-clearness bins,
except in bin 1 (ε < 1.065), where

.. math::

    c = \\exp\\left[(\\Delta (c_1 + c_2 Z))^{c_3}\\right] - c_4, \\qquad
    d = -\\exp[\\Delta (d_1 + d_2 Z)] + d_3 + \\Delta d_4.

Sky clearness and brightness (Perez et al. 1990, eqs. 1 and 2):

.. math::

    \\varepsilon = \\frac{(D_h + I)/D_h + \\kappa Z^3}{1 + \\kappa Z^3}, \\quad \\kappa = 1.041,
    \\qquad \\Delta = D_h\\, m / I_0,

with Z the solar zenith angle [rad], I the direct normal irradiance, m the relative optical air
mass (Kasten 1966) and I₀ = 1367 W/m² × the eccentricity correction (Spencer 1971). The absolute
level: L_v = l_v · D_v / ∫ l_v cos ζ dΩ with D_v = D_h · (diffuse luminous efficacy), so the sky's
unobstructed horizontal illuminance equals D_v. The sun's direct normal illuminance is
I · (direct luminous efficacy) (Perez 1990 Table 4).

Notes
-----
Where the published formula cannot be evaluated, this implementation does what Radiance's
``perezlum.cal`` does: cos ζ is floored at 0.01 (the gradation explodes at the horizon when b > 0),
and a negative l_v (possible for some (ε, Δ, Z) outside the data) is set to 0. Radiance's
``gendaylit`` additionally clips Δ to [0.01, 0.6], ε to [1, 12.01) and raises Δ to 0.2 in bins
2–5; this module applies none of those silently: ε and Δ are used as given.

References
----------
Perez, R., Seals, R., Michalsky, J. (1993). All-weather model for sky luminance distribution —
preliminary configuration and validation. Solar Energy 50(3), 235–245, Table 1.
https://doi.org/10.1016/0038-092X(93)90017-I
Perez, R., Ineichen, P., Seals, R., Michalsky, J., Stewart, R. (1990). Modeling daylight
availability and irradiance components from direct and global irradiance. Solar Energy 44(5),
271–289, Table 4. https://doi.org/10.1016/0038-092X(90)90055-H
Kasten, F. (1966). A new table and approximation formula for the relative optical air mass.
Arch. Meteorol. Geophys. Bioklimatol. B14, 206–223.
"""
from __future__ import annotations

import math

import numpy as np

from sky_models.base import SkyModel, angle_to_sun
from sky_models.errors import InputError
from sky_models.quadrature import hemisphere_cosine_integral
from sky_models.sun import Sun, check_finite

#: Upper bounds of the 8 sky-clearness (ε) bins (Perez 1990 Table 1; Perez 1993); the last is ∞.
EPSILON_BIN_EDGES = (1.065, 1.230, 1.500, 1.950, 2.800, 4.500, 6.200)

#: Perez 1993 Table 1: per ε bin, rows a, b, c, d, e, each (x1, x2, x3, x4).
PEREZ_1993_COEFFICIENTS = np.array([
    [[1.3525, -0.2576, -0.2690, -1.4366], [-0.7670, 0.0007, 1.2734, -0.1233],
     [2.8000, 0.6004, 1.2375, 1.0000], [1.8734, 0.6297, 0.9738, 0.2809],
     [0.0356, -0.1246, -0.5718, 0.9938]],
    [[-1.2219, -0.7730, 1.4148, 1.1016], [-0.2054, 0.0367, -3.9128, 0.9156],
     [6.9750, 0.1774, 6.4477, -0.1239], [-1.5798, -0.5081, -1.7812, 0.1080],
     [0.2624, 0.0672, -0.2190, -0.4285]],
    [[-1.1000, -0.2515, 0.8952, 0.0156], [0.2782, -0.1812, -4.5000, 1.1766],
     [24.7219, -13.0812, -37.7000, 34.8438], [-5.0000, 1.5218, 3.9229, -2.6204],
     [-0.0156, 0.1597, 0.4199, -0.5562]],
    [[-0.5484, -0.6654, -0.2672, 0.7117], [0.7234, -0.6219, -5.6812, 2.6297],
     [33.3389, -18.3000, -62.2500, 52.0781], [-3.5000, 0.0016, 1.1477, 0.1062],
     [0.4659, -0.3296, -0.0876, -0.0329]],
    [[-0.6000, -0.3566, -2.5000, 2.3250], [0.2937, 0.0496, -5.6812, 1.8415],
     [21.0000, -4.7656, -21.5906, 7.2492], [-3.5000, -0.1554, 1.4062, 0.3988],
     [0.0032, 0.0766, -0.0656, -0.1294]],
    [[-1.0156, -0.3670, 1.0078, 1.4051], [0.2875, -0.5328, -3.8500, 3.3750],
     [14.0000, -0.9999, -7.1406, 7.5469], [-3.4000, -0.1078, -1.0750, 1.5702],
     [-0.0672, 0.4016, 0.3017, -0.4844]],
    [[-1.0000, 0.0211, 0.5025, -0.5119], [-0.3000, 0.1922, 0.7023, -1.6317],
     [19.0000, -5.0000, 1.2438, -1.9094], [-4.0000, 0.0250, 0.3844, 0.2656],
     [1.0468, -0.3788, -2.4517, 1.4656]],
    [[-1.0500, 0.0289, 0.4260, 0.3590], [-0.3250, 0.1156, 0.7781, 0.0025],
     [31.0625, -14.5000, -46.1148, 55.3750], [-7.2312, 0.4050, 13.3500, 0.6234],
     [1.5000, -0.6426, 1.8564, 0.5636]],
])

#: Perez 1990 Table 4, diffuse luminous efficacy [lm/W]: per bin (a, b, c, d) in
#: a + b W + c cos Z + d ln Δ.
PEREZ_1990_DIFFUSE_EFFICACY = np.array([
    [97.24, -0.46, 12.00, -8.91], [107.22, 1.15, 0.59, -3.95], [104.97, 2.96, -5.53, -8.77],
    [102.39, 5.59, -13.95, -13.90], [100.71, 5.94, -22.75, -23.74], [106.42, 3.83, -36.15, -28.83],
    [141.88, 1.90, -53.24, -14.03], [152.23, 0.35, -45.27, -7.98],
])

#: Perez 1990 Table 4, direct luminous efficacy [lm/W]: per bin (a, b, c, d) in
#: max(0, a + b W + c exp(5.73 Z − 5) + d Δ).
PEREZ_1990_DIRECT_EFFICACY = np.array([
    [57.20, -4.55, -2.98, 117.12], [98.99, -3.46, -1.21, 12.38], [109.83, -4.90, -1.71, -8.81],
    [110.34, -5.84, -1.99, -4.56], [106.36, -3.97, -1.75, -6.16], [107.19, -1.25, -1.51, -26.73],
    [105.75, 0.77, -1.26, -34.44], [101.18, 1.58, -1.10, -8.29],
])

#: Perez 1990 Table 4, global luminous efficacy [lm/W]: per bin (a, b, c, d) in
#: a + b W + c cos Z + d ln Δ.
PEREZ_1990_GLOBAL_EFFICACY = np.array([
    [96.63, -0.47, 11.50, -9.16], [107.54, 0.79, 1.79, -1.19], [98.73, 0.70, 4.40, -6.95],
    [92.72, 0.56, 8.36, -8.31], [86.73, 0.98, 7.10, -10.94], [88.34, 1.39, 6.06, -7.60],
    [78.63, 1.47, 4.93, -11.37], [99.65, 1.86, -4.46, -3.15],
])

KAPPA = 1.041
SOLAR_CONSTANT = 1367.0  # [W/m²], as in Perez et al. 1990 and Radiance gendaylit


def epsilon_bin(epsilon: float) -> int:
    """Index 0..7 of the sky-clearness bin holding ``epsilon`` (bin 1 of the paper is index 0)."""
    return int(np.searchsorted(EPSILON_BIN_EDGES, epsilon, side="right"))


def relative_air_mass(zenith_deg: float) -> float:
    """Kasten (1966) relative optical air mass m = 1/(cos Z + 0.15 (93.885 − Z)^−1.253) [-].

    Computed through ``pvlib.atmosphere.get_relative_airmass(model='kasten1966')``.
    """
    import pvlib

    return float(pvlib.atmosphere.get_relative_airmass(min(zenith_deg, 90.0), model="kasten1966"))


def irradiance_limit_notes(dhi: float, dni: float, sun_zenith_deg: float, day_of_year: float) -> list[str]:
    """Where DHI, DNI or the global horizontal irradiance pass the BSRN "physically possible" limits
    (Long & Shi 2008, from Long & Dutton 2002): DNI ≤ S_a, DHI ≤ 0.95 S_a μ₀^1.2 + 50 W/m²,
    GHI = DHI + DNI μ₀ ≤ 1.5 S_a μ₀^1.2 + 100 W/m², with S_a the extraterrestrial irradiance of the
    day and μ₀ = cos Z. Such inputs are most likely a unit or column mix-up; the sky is still built."""
    s_a = extraterrestrial_irradiance(day_of_year)
    mu = max(0.0, math.cos(math.radians(sun_zenith_deg)))
    notes = []
    if dni > s_a:
        notes.append(f"dni {dni:g} W/m² exceeds the extraterrestrial irradiance {s_a:.0f} W/m² of day "
                     f"{day_of_year:g}: no atmosphere passes that (BSRN limit)")
    limit = 0.95 * s_a * mu ** 1.2 + 50.0
    if dhi > limit:
        notes.append(f"dhi {dhi:g} W/m² exceeds the BSRN physically possible limit {limit:.0f} W/m² for the sun "
                     f"{90.0 - sun_zenith_deg:.2f}° high: check the inputs (units, columns)")
    ghi, limit = dhi + dni * mu, 1.5 * s_a * mu ** 1.2 + 100.0
    if ghi > limit:
        notes.append(f"the global horizontal irradiance dhi + dni cos Z = {ghi:.0f} W/m² exceeds the BSRN "
                     f"physically possible limit {limit:.0f} W/m² for the sun {90.0 - sun_zenith_deg:.2f}° high")
    return notes


def extraterrestrial_irradiance(day_of_year: float) -> float:
    """Extraterrestrial normal irradiance I₀ [W/m²]: 1367 W/m² × Spencer (1971) eccentricity.

    Computed through ``pvlib.irradiance.get_extra_radiation(method='spencer')``.
    """
    import pvlib

    return float(pvlib.irradiance.get_extra_radiation(
        float(day_of_year), solar_constant=SOLAR_CONSTANT, method="spencer"))


def sky_clearness(dhi: float, dni: float, sun_zenith_deg: float) -> float:
    """Perez sky clearness ε (Perez 1990 eq. 1) from DHI and DNI [W/m²] and the solar zenith [°]."""
    z3 = KAPPA * math.radians(sun_zenith_deg) ** 3
    return ((dhi + dni) / dhi + z3) / (1.0 + z3)


def sky_brightness(dhi: float, sun_zenith_deg: float, day_of_year: float) -> float:
    """Perez sky brightness Δ = D_h m / I₀ (Perez 1990 eq. 2) [-]."""
    return dhi * relative_air_mass(sun_zenith_deg) / extraterrestrial_irradiance(day_of_year)


def irradiances_from_clearness_brightness(epsilon: float, delta: float, sun_zenith_deg: float,
                                          day_of_year: float) -> tuple[float, float]:
    """Invert ε and Δ: (DHI, DNI) [W/m²] = (Δ I₀ / m, D_h (ε − 1)(1 + κ Z³))."""
    dhi = delta * extraterrestrial_irradiance(day_of_year) / relative_air_mass(sun_zenith_deg)
    dni = dhi * (epsilon - 1.0) * (1.0 + KAPPA * math.radians(sun_zenith_deg) ** 3)
    return dhi, dni


def precipitable_water_from_dew_point(dew_point_c: float) -> float:
    """Atmospheric precipitable water W = exp(0.07 T_d − 0.075) [cm] (Perez 1990, after Wright 1989)."""
    return math.exp(0.07 * dew_point_c - 0.075)


def diffuse_luminous_efficacy(epsilon, delta, sun_zenith_deg, precipitable_water) -> float:
    """Perez 1990 diffuse luminous efficacy a + b W + c cos Z + d ln Δ [lm/W] (Table 4)."""
    a, b, c, d = PEREZ_1990_DIFFUSE_EFFICACY[epsilon_bin(epsilon)]
    return float(a + b * precipitable_water + c * math.cos(math.radians(sun_zenith_deg))
                 + d * math.log(delta))


def direct_luminous_efficacy(epsilon, delta, sun_zenith_deg, precipitable_water) -> float:
    """Perez 1990 direct luminous efficacy max(0, a + b W + c exp(5.73 Z − 5) + d Δ) [lm/W], Z in rad."""
    a, b, c, d = PEREZ_1990_DIRECT_EFFICACY[epsilon_bin(epsilon)]
    value = (a + b * precipitable_water + c * math.exp(5.73 * math.radians(sun_zenith_deg) - 5.0)
             + d * delta)
    return float(max(0.0, value))


def global_luminous_efficacy(epsilon, delta, sun_zenith_deg, precipitable_water) -> float:
    """Perez 1990 global luminous efficacy a + b W + c cos Z + d ln Δ [lm/W] (Table 4)."""
    a, b, c, d = PEREZ_1990_GLOBAL_EFFICACY[epsilon_bin(epsilon)]
    return float(a + b * precipitable_water + c * math.cos(math.radians(sun_zenith_deg))
                 + d * math.log(delta))


def perez_coefficients(epsilon: float, delta: float, sun_zenith_rad: float) -> tuple[float, ...]:
    """The five coefficients (a, b, c, d, e) of the Perez 1993 model for ε, Δ and Z [rad]."""
    k = epsilon_bin(epsilon)
    x = PEREZ_1993_COEFFICIENTS[k]
    z = sun_zenith_rad
    lin = x[:, 0] + x[:, 1] * z + delta * (x[:, 2] + x[:, 3] * z)
    a, b, c, d, e = (float(v) for v in lin)
    if k == 0:
        c = math.exp((delta * (x[2, 0] + x[2, 1] * z)) ** x[2, 2]) - x[2, 3]
        d = -math.exp(delta * (x[3, 0] + x[3, 1] * z)) + x[3, 2] + delta * x[3, 3]
    return a, b, c, d, e


def relative_luminance_perez(cos_zeta, gamma, coefficients) -> np.ndarray:
    """Perez 1993 eq. 1, l_v = [1 + a exp(b / cos ζ)] [1 + c exp(dγ) + e cos²γ] (cos ζ ≥ 0.01, l_v ≥ 0)."""
    a, b, c, d, e = coefficients
    cz = np.maximum(np.asarray(cos_zeta, dtype=np.float64), 0.01)
    g = np.asarray(gamma, dtype=np.float64)
    lv = (1.0 + a * np.exp(b / cz)) * (1.0 + c * np.exp(d * g) + e * np.cos(g) ** 2)
    return np.maximum(lv, 0.0)


class PerezAllWeatherSky(SkyModel):
    """Perez all-weather sky, absolute via the Perez 1990 luminous efficacies.

    Parameters
    ----------
    sun : Sun
        Its position is used; its direct normal illuminance, if not None, overrides the model's.
    dhi, dni : float, optional
        Diffuse horizontal and direct normal irradiance [W/m²].
    epsilon, delta : float, optional
        Sky clearness ε and brightness Δ, instead of ``dhi``/``dni``.
    day_of_year : float
        Day of the year 1..366, for the extraterrestrial irradiance.
    precipitable_water : float, optional
        Atmospheric precipitable water W [cm] (default 2 cm); or ``dew_point`` [°C].
    diffuse_illuminance : float, optional
        Overrides the diffuse horizontal illuminance from the efficacy model [lx].
    """

    name = "perez"
    requires_sun = True
    #: the kink of the luminance where cos ζ reaches its floor 0.01 [rad]
    theta_breaks = (math.acos(0.01),)

    def __init__(self, sun: Sun, *, dhi=None, dni=None, epsilon=None, delta=None,
                 day_of_year=172, precipitable_water=None, dew_point=None,
                 diffuse_illuminance=None):
        if sun is None:
            raise InputError("the Perez sky needs a sun position")
        alt = sun.position.altitude_deg
        if alt <= 0:
            raise InputError(
                f"the sun is below the horizon (altitude {alt:.3f}°); the Perez sky needs it above")
        zen = sun.position.zenith_deg
        doy = check_finite("day_of_year", day_of_year)
        if not 1 <= doy <= 366:
            raise InputError(f"day_of_year must be within 1..366, got {doy}")
        given = {"dhi": dhi, "dni": dni, "epsilon": epsilon, "delta": delta,
                 "day_of_year": day_of_year, "precipitable_water": precipitable_water,
                 "dew_point": dew_point, "diffuse_illuminance": diffuse_illuminance}
        by_irr = dhi is not None or dni is not None
        by_par = epsilon is not None or delta is not None
        if by_irr == by_par:
            raise InputError("Perez sky: give either dhi and dni [W/m²], or epsilon and delta")
        if by_irr:
            if dhi is None or dni is None:
                raise InputError("Perez sky: give both dhi and dni [W/m²]")
            dhi = check_finite("dhi", dhi, "W/m²")
            dni = check_finite("dni", dni, "W/m²")
            if dhi <= 0:
                raise InputError(
                    f"dhi must be > 0 W/m² for the Perez sky (got {dhi}); night or missing data?")
            if dni < 0:
                raise InputError(f"dni must be >= 0 W/m², got {dni}")
            eps = sky_clearness(dhi, dni, zen)
            dlt = sky_brightness(dhi, zen, doy)
        else:
            if epsilon is None or delta is None:
                raise InputError("Perez sky: give both epsilon and delta")
            eps = check_finite("epsilon", epsilon)
            dlt = check_finite("delta", delta)
            if eps < 1.0:
                raise InputError(f"sky clearness epsilon must be >= 1, got {eps}")
            if dlt <= 0:
                raise InputError(f"sky brightness delta must be > 0, got {dlt}")
            dhi, dni = irradiances_from_clearness_brightness(eps, dlt, zen, doy)
        if dew_point is not None and precipitable_water is not None:
            raise InputError("Perez sky: give precipitable_water or dew_point, not both")
        if dew_point is not None:
            w = precipitable_water_from_dew_point(check_finite("dew_point", dew_point, "°C"))
        else:
            w = 2.0 if precipitable_water is None else check_finite(
                "precipitable_water", precipitable_water, "cm")
        if w < 0:
            raise InputError(f"precipitable_water must be >= 0 cm, got {w}")
        self.epsilon, self.delta, self.dhi, self.dni, self.precipitable_water = eps, dlt, dhi, dni, w
        self.notes = irradiance_limit_notes(dhi, dni, zen, doy)
        self.epsilon_bin = epsilon_bin(eps) + 1
        self.diffuse_efficacy = diffuse_luminous_efficacy(eps, dlt, zen, w)
        self.direct_efficacy = direct_luminous_efficacy(eps, dlt, zen, w)
        if diffuse_illuminance is not None:
            dv = check_finite("diffuse_illuminance", diffuse_illuminance, "lx")
            if dv < 0:
                raise InputError(f"diffuse_illuminance must be >= 0 lx, got {dv}")
        else:
            dv = max(0.0, dhi * self.diffuse_efficacy)
        self.diffuse_illuminance = dv
        self.coefficients = perez_coefficients(eps, dlt, math.radians(zen))
        self._sun_dir = sun.position.direction
        integral = hemisphere_cosine_integral(self.relative_luminance, self._sun_dir,
                                              theta_breaks=self.theta_breaks)
        if not integral > 0:
            raise InputError(f"the Perez sky for ε = {eps:.4g}, Δ = {dlt:.4g} has no positive luminance")
        self.normalisation = dv / integral  # [cd/m²] per unit of l_v
        ev = sun.direct_normal_illuminance
        if ev is None:
            ev = dni * self.direct_efficacy
        sun = Sun(sun.position, ev, sun.angular_diameter_deg)
        params = {k: float(v) for k, v in given.items() if v is not None}
        super().__init__(sun, params)

    #: Units of ``derived``'s quantities (the others are pure numbers).
    derived_units = {"dhi": "W/m²", "dni": "W/m²", "precipitable_water": "cm", "diffuse_efficacy": "lm/W",
                     "direct_efficacy": "lm/W", "diffuse_illuminance": "lx"}

    @property
    def derived(self) -> dict:
        """Quantities computed from the inputs: ε, Δ, bin, DHI, DNI [W/m²], W [cm], efficacies
        [lm/W], diffuse horizontal illuminance [lx], coefficients (a, b, c, d, e)."""
        return {"epsilon": self.epsilon, "delta": self.delta, "epsilon_bin": self.epsilon_bin,
                "dhi": self.dhi, "dni": self.dni, "precipitable_water": self.precipitable_water,
                "diffuse_efficacy": self.diffuse_efficacy, "direct_efficacy": self.direct_efficacy,
                "diffuse_illuminance": self.diffuse_illuminance,
                "coefficients": list(self.coefficients)}

    def relative_luminance(self, d: np.ndarray) -> np.ndarray:
        """l_v of Perez 1993 eq. 1 for unit directions d (..., 3) [-]."""
        gamma = angle_to_sun(d, self._sun_dir)
        return relative_luminance_perez(d[..., 2], gamma, self.coefficients)

    def _luminance_upper(self, d: np.ndarray) -> np.ndarray:
        return self.normalisation * self.relative_luminance(d)
