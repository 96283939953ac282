"""Magnetometer: WMM against NOAA's published test values, rotation into body axes, errors."""

from __future__ import annotations

import math
import statistics

import pytest

from dynamics.sensors import MagConfig, MagModel, NoiseStreams, ned_to_body
from hil.session.magnetic_field import mag_at_site, wmm_field_ned

# NOAA/NCEI WMM2025 test values (WMM2025_TEST_VALUES.txt), nT:
# (year, height km, lat, lon, X, Y, Z)
WMM2025_TEST = [
    (2025.0, 0.0, 80.0, 0.0, 6521.6, 145.9, 54791.5),
    (2025.0, 0.0, 0.0, 120.0, 39677.8, -109.6, -10580.2),
]


@pytest.mark.parametrize("year, h_km, lat, lon, x, y, z", WMM2025_TEST)
def test_wmm_field_matches_published_test_values(year, h_km, lat, lon, x, y, z):
    n, e, d = wmm_field_ned(lat, lon, h_km * 1000.0, year)
    assert (n * 1e5, e * 1e5, d * 1e5) == pytest.approx((x, y, z), abs=0.2)


def test_wmm_out_of_lifespan_is_a_clear_error():
    with pytest.raises(ValueError, match="World Magnetic Model"):
        wmm_field_ned(45.0, 0.0, 0.0, 1999.0)


def test_rotation_of_a_known_vector():
    b_ned = (0.2, 0.0, 0.4)
    # level, nose north: body = NED
    assert ned_to_body((1.0, 0.0, 0.0, 0.0), b_ned) == pytest.approx(b_ned, abs=1e-15)
    # yaw 90 deg (nose east): north field appears on body -y (to the left)
    c = math.sqrt(0.5)
    assert ned_to_body((c, 0.0, 0.0, c), b_ned) == pytest.approx((0.0, -0.2, 0.4), abs=1e-15)
    # vertical on the pad (pitch +90 deg, nose up): body x = -down, body z = north
    assert ned_to_body((c, 0.0, c, 0.0), b_ned) == pytest.approx((-0.4, 0.0, 0.2), abs=1e-15)


def test_hard_and_soft_iron_and_noise():
    cfg = MagConfig(
        noise_gauss=0.0,
        hard_iron_gauss=(0.01, -0.02, 0.03),
        soft_iron=((1.1, 0.0, 0.0), (0.0, 0.9, 0.05), (0.0, 0.0, 1.0)),
    )
    m = MagModel(cfg, NoiseStreams(1), (0.2, 0.1, 0.4))
    s = m.sample(0.0, (1.0, 0.0, 0.0, 0.0))
    assert (s.mx, s.my, s.mz) == pytest.approx(
        (1.1 * 0.2 + 0.01, 0.9 * 0.1 + 0.05 * 0.4 - 0.02, 0.4 + 0.03), abs=1e-15
    )
    m = MagModel(MagConfig(), NoiseStreams(2), (0.2, 0.0, 0.4))
    xs = [m.sample(k / 100, (1.0, 0.0, 0.0, 0.0)).mx for k in range(4000)]
    assert statistics.pstdev(xs) == pytest.approx(MagConfig().noise_gauss, rel=0.06)


def test_at_site_uses_configured_vector_or_wmm():
    fixed = mag_at_site(
        MagConfig(field_ned_gauss=(0.3, 0.0, 0.3)), NoiseStreams(0), 80.0, 0.0, 0.0, 2025.0
    )
    assert fixed.field_ned == (0.3, 0.0, 0.3)
    wmm = mag_at_site(MagConfig(), NoiseStreams(0), 80.0, 0.0, 0.0, 2025.0)
    assert wmm.field_ned[2] == pytest.approx(0.547915, abs=2e-6)


def test_bad_soft_iron_rejected():
    with pytest.raises(ValueError, match="soft_iron"):
        MagConfig(soft_iron=((1.0, 0.0), (0.0, 1.0)))
