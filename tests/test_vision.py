import math

import numpy as np
import pytest

from vision import CameraModel, DetectorSettings, SyntheticDetector, frame_times


def test_projection_and_inverse():
    cam = CameraModel()
    assert cam.focal_px == pytest.approx(1920.0)
    col, row, vis = cam.project(np.array([1.0, 0.0, 0.0]))
    assert vis and (col, row) == pytest.approx(cam.centre)
    col, row, vis = cam.project(np.array([1.0, 1.0, 0.0]))  # 45 deg right: the image edge
    assert col == pytest.approx(cam.centre[0] + 1920.0)
    assert not vis
    u = np.array([1.0, 0.3, -0.2])
    u /= np.linalg.norm(u)
    c, r, v = cam.project(u)
    assert v and r < cam.centre[1]  # above the horizon is up in the image
    np.testing.assert_allclose(cam.direction(c, r), u, atol=1e-12)
    assert not cam.project(np.array([-1.0, 0.1, 0.0]))[2]  # behind
    tilted = CameraModel(mounting_rpy_rad=(0.0, math.radians(20), 0.0))
    up = np.array([math.cos(math.radians(20)), 0.0, -math.sin(math.radians(20))])
    assert tilted.project(up)[:2] == pytest.approx(tilted.centre)


def test_bearing_covariance_matches_pixel_noise():
    cam = CameraModel()
    rng = np.random.default_rng(0)
    c0, r0 = 2900.0, 700.0
    sig = 0.8
    az0, el0, cov = cam.bearing(c0, r0, sig**2)
    n = 20000
    d = cam.direction(c0 + sig * rng.standard_normal(n), r0 + sig * rng.standard_normal(n))
    samples = np.column_stack([np.arctan2(d[:, 1], d[:, 0]),
                               np.arctan2(-d[:, 2], np.hypot(d[:, 0], d[:, 1]))])
    emp = np.cov(samples.T)
    # whitened by the predicted covariance, the sample covariance is the identity
    w = np.linalg.inv(np.linalg.cholesky(cov))
    np.testing.assert_allclose(w @ emp @ w.T, np.eye(2), atol=4 * math.sqrt(2 / n))


def test_detector_field_of_view_size_and_false_alarms():
    det = SyntheticDetector(settings=DetectorSettings(false_alarm_rate=0.0), seed=1)
    behind = {"a": np.array([-500.0, 0.0, 0.0])}
    outside = {"a": np.array([100.0, 300.0, 0.0])}  # 71 deg right
    assert det.frame(0.0, behind, {"a": 10.0}) == []
    assert det.frame(0.0, outside, {"a": 10.0}) == []
    near = {"a": np.array([200.0, 20.0, -10.0])}
    hits = [len(det.frame(0.0, near, {"a": 10.0})) for _ in range(200)]
    assert np.mean(hits) == pytest.approx(0.97, abs=0.04)  # 96 px: pd_max
    far = {"a": np.array([2000.0, 0.0, 0.0])}
    p = DetectorSettings().p_detect(0.4 * 1920 / 2000)
    hits = [len(det.frame(0.0, far, {"a": 0.4})) for _ in range(2000)]
    assert np.mean(hits) == pytest.approx(p, abs=0.01)
    d = det.frame(1.5, near, {"a": 10.0})[0]
    assert d.truth_id == "a" and d.t_s == 1.5
    assert d.az_rad == pytest.approx(math.atan2(20, 200), abs=3e-3)
    fa = SyntheticDetector(settings=DetectorSettings(false_alarm_rate=2.0), seed=2)
    counts = [len(fa.frame(0.0, {}, {})) for _ in range(3000)]
    assert np.mean(counts) == pytest.approx(2.0, abs=0.1)
    assert np.var(counts) == pytest.approx(2.0, abs=0.2)  # Poisson
    assert len(frame_times(CameraModel(), 0.0, 2.0)) == 30


def test_the_reported_size_is_a_whole_pixel_box_with_its_relative_error():
    """The box is in whole pixels, at least one, its log error spread ``size_sigma_frac``
    (a 96 px target: rounding adds little); its draws come from a stream of their own, so
    the detections and bearings of a seed are those without the size error."""
    near = {"a": np.array([200.0, 20.0, -10.0])}
    true_px = 10.0 * CameraModel().focal_px / float(np.linalg.norm(near["a"]))
    runs = {}
    for frac in (0.15, 0.0):
        det = SyntheticDetector(settings=DetectorSettings(false_alarm_rate=0.5,
                                                          size_sigma_frac=frac), seed=4)
        runs[frac] = [det.frame(k / 15, near, {"a": 10.0}) for k in range(3000)]
    sizes = np.array([d.size_px for f in runs[0.15] for d in f if d.truth_id])
    assert np.all(sizes == np.rint(sizes)) and sizes.min() >= 1.0
    assert np.std(np.log(sizes / true_px)) == pytest.approx(0.15, abs=0.01)
    assert np.mean(np.log(sizes / true_px)) == pytest.approx(0.0, abs=0.01)
    assert all(d.size_px == np.rint(true_px) for f in runs[0.0] for d in f if d.truth_id)
    for a, b in zip(runs[0.15], runs[0.0], strict=True):
        assert [(d.az_rad, d.el_rad, d.score) for d in a] == [(d.az_rad, d.el_rad, d.score)
                                                              for d in b]
    far = SyntheticDetector(seed=5)
    tiny = [d.size_px for _ in range(3000)
            for d in far.frame(0.0, {"a": np.array([1000.0, 0.0, 0.0])}, {"a": 0.5})]
    assert set(tiny) <= {1.0, 2.0, 3.0} and 1.0 in tiny  # 1.5 px: boxes of 1-2 px


def test_settings_are_validated():
    with pytest.raises(ValueError, match="hfov_deg"):
        CameraModel(hfov_deg=200.0)
    with pytest.raises(ValueError, match="pd_max"):
        DetectorSettings(pd_max=0.0)
    with pytest.raises(ValueError, match="size_sigma_frac"):
        DetectorSettings(size_sigma_frac=-0.1)
