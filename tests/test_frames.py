import numpy as np
import pymap3d
import pytest

from frames import (
    GeodeticOrigin,
    az_el_from_direction,
    direction_from_az_el,
    rotation_from_rpy,
    rpy_from_rotation,
    wrap_angle,
)


def test_az_el_convention_and_round_trip():
    # CONTRACT.md 1: az positive right, el positive up, FRD body frame
    np.testing.assert_allclose(direction_from_az_el(0, 0), [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(direction_from_az_el(np.pi / 2, 0), [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(direction_from_az_el(0, np.pi / 2), [0, 0, -1], atol=1e-15)
    rng = np.random.default_rng(3)
    az = rng.uniform(-np.pi, np.pi, 100)
    el = rng.uniform(-1.5, 1.5, 100)
    u = direction_from_az_el(az, el)
    np.testing.assert_allclose(np.linalg.norm(u, axis=-1), 1.0)
    az2, el2 = az_el_from_direction(u)
    np.testing.assert_allclose(wrap_angle(az2 - az), 0, atol=1e-12)
    np.testing.assert_allclose(el2, el, atol=1e-12)


def test_rotation_is_orthonormal_and_inverts():
    rng = np.random.default_rng(4)
    for _ in range(20):
        rpy = (rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3))
        R = rotation_from_rpy(*rpy)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(rotation_from_rpy(*rpy_from_rotation(R)), R, atol=1e-12)
    # yaw 90 deg: body forward points east
    np.testing.assert_allclose(rotation_from_rpy(0, 0, np.pi / 2) @ [1, 0, 0], [0, 1, 0],
                               atol=1e-15)
    # pitch up 10 deg: body forward has negative down component
    assert (rotation_from_rpy(0, np.deg2rad(10), 0) @ [1, 0, 0])[2] < 0


def test_geodesy_round_trip_and_independent_check():
    origin = GeodeticOrigin(30.2849, -97.7341, 250.0)
    rng = np.random.default_rng(5)
    ned = rng.uniform(-5000, 5000, (50, 3))
    ned[:, 2] = rng.uniform(-2000, 200, 50)
    lat, lon, alt = origin.to_geodetic(ned)
    np.testing.assert_allclose(origin.to_ned(lat, lon, alt), ned, atol=1e-6)
    # Independent: the ECEF distance between origin and each point equals the NED norm.
    x0 = np.array(pymap3d.geodetic2ecef(origin.lat_deg, origin.lon_deg, origin.alt_m))
    x = np.stack(pymap3d.geodetic2ecef(lat, lon, alt), axis=-1)
    np.testing.assert_allclose(np.linalg.norm(x - x0, axis=-1), np.linalg.norm(ned, axis=-1),
                               rtol=1e-9)
    # 1 km north is about 1/111 deg of latitude; straight up adds altitude
    lat1, lon1, alt1 = origin.to_geodetic([1000.0, 0, 0])
    assert float(lat1) - origin.lat_deg == pytest.approx(1000 / 110_850, rel=2e-3)
    assert float(lon1) == pytest.approx(origin.lon_deg, abs=1e-9)
    _, _, alt_up = origin.to_geodetic([0, 0, -100.0])
    assert float(alt_up) == pytest.approx(350.0, abs=1e-6)


def test_geoid_undulation_keeps_amsl_consistent():
    a = GeodeticOrigin(52.0, 5.3, 10.0, geoid_undulation_m=0.0)
    b = GeodeticOrigin(52.0, 5.3, 10.0, geoid_undulation_m=45.0)
    la, lo, al = a.to_geodetic([2000.0, 1000.0, -300.0])
    lb, lob, alb = b.to_geodetic([2000.0, 1000.0, -300.0])
    assert float(al) == pytest.approx(310.0, abs=0.5) and float(alb) == pytest.approx(310.0,
                                                                                       abs=0.5)
    assert float(la) == pytest.approx(float(lb), abs=1e-6)


def test_origin_validation():
    with pytest.raises(ValueError, match="lat_deg"):
        GeodeticOrigin(95.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="alt_m"):
        GeodeticOrigin(10.0, 0.0, float("nan"))
