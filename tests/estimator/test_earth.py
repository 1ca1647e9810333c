"""WGS84 earth model at known points, and its round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from alphanav.estimator import earth


def test_radii_at_equator_and_pole() -> None:
    r_m, r_n = earth.radii(0.0)
    assert r_n == pytest.approx(earth.A, abs=1e-6)
    assert r_m == pytest.approx(6335439.327, abs=1e-3)
    r_m, r_n = earth.radii(math.pi / 2)
    assert r_m == pytest.approx(earth.A**2 / earth.B, abs=1e-3)
    assert r_n == pytest.approx(earth.A**2 / earth.B, abs=1e-3)


def test_normal_gravity_known_values() -> None:
    assert earth.gravity_magnitude(0.0, 0.0) == pytest.approx(9.7803253359, abs=1e-9)
    assert earth.gravity_magnitude(math.pi / 2, 0.0) == pytest.approx(9.8321849378, abs=1e-9)
    # 45 deg: GRS80 publishes 9.806199203 m/s^2; WGS84's equatorial gravity is 1.44e-6 m/s^2 lower than
    # GRS80's, and Somigliana's formula carries that difference through almost unchanged.
    assert earth.gravity_magnitude(math.radians(45.0), 0.0) == pytest.approx(9.806199203 - 1.44e-6, abs=2e-7)
    # free-air gradient near the surface is about -3.086e-6 s^-2
    dg = earth.gravity_magnitude(0.7, 100.0) - earth.gravity_magnitude(0.7, 0.0)
    assert dg / 100.0 == pytest.approx(-3.086e-6, rel=0.01)


def test_llh_to_ecef_known_points() -> None:
    np.testing.assert_allclose(earth.llh_to_ecef(0.0, 0.0, 0.0), [earth.A, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(
        earth.llh_to_ecef(math.radians(45.0), 0.0, 0.0), [4517590.87884893, 0.0, 4487348.40886592], atol=1e-6
    )
    np.testing.assert_allclose(earth.llh_to_ecef(math.pi / 2, 0.0, 0.0)[2], earth.B, atol=1e-6)


@given(
    lat=st.floats(-math.pi / 2, math.pi / 2),
    lon=st.floats(-math.pi, math.pi),
    h=st.floats(-1000.0, 50_000.0),
)
def test_llh_ecef_round_trip(lat: float, lon: float, h: float) -> None:
    lat2, lon2, h2 = earth.ecef_to_llh(earth.llh_to_ecef(lat, lon, h))
    assert abs(lat2 - lat) * earth.A < 1e-6
    if abs(lat) < math.pi / 2 - 1e-9:  # longitude is undefined at the poles
        assert abs(math.remainder(lon2 - lon, 2 * math.pi)) * earth.A * math.cos(lat) < 1e-6
    assert h2 == pytest.approx(h, abs=1e-6)


def test_rates() -> None:
    lat = math.radians(32.0)
    w = earth.omega_ie_n(lat)
    assert np.linalg.norm(w) == pytest.approx(earth.OMEGA_IE)
    assert w[2] < 0  # Earth rate points up at northern latitudes, so its down component is negative
    r_m, r_n = earth.radii(lat)
    np.testing.assert_allclose(
        earth.omega_en_n(lat, 100.0, np.array([10.0, 0.0, 0.0])), [0.0, -10.0 / (r_m + 100.0), 0.0]
    )
    east = earth.omega_en_n(lat, 0.0, np.array([0.0, 10.0, 0.0]))
    np.testing.assert_allclose(east, [10.0 / r_n, 0.0, -10.0 * math.tan(lat) / r_n])


def test_ned_offset_and_displace_are_inverse() -> None:
    lat0, lon0, h0 = math.radians(32.7), math.radians(35.0), 200.0
    d = np.array([1234.5, -987.6, -50.0])
    lat, lon, h = earth.displace(lat0, lon0, h0, d)
    np.testing.assert_allclose(earth.ned_offset(lat0, lon0, h0, lat, lon, h), d, atol=1e-7)
    # a small north step matches the meridian radius
    r_m, _ = earth.radii(lat0)
    lat1, _, _ = earth.displace(lat0, lon0, h0, np.array([1.0, 0.0, 0.0]))
    assert (lat1 - lat0) * (r_m + h0) == pytest.approx(1.0, rel=1e-6)
