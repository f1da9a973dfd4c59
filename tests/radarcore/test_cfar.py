import numpy as np
import pytest

from radarcore.cfar import (
    RADAR_IMAGE_SPAN_DB,
    CfarWindow,
    ca_cfar,
    cfar_radar_image,
    detections_to_lidar_image,
    radar_image_to_power_db,
    training_mean_power,
)

MEAN_RTOL = 1e-10


def training_mean_loop(p, w: CfarWindow):
    """Plain-loop reference: clamp indices (edge replication), average the ring outside the guard."""
    n_r, n_a = p.shape
    out = np.zeros_like(p)
    gr, ga = w.guard_range, w.guard_azimuth
    orr, oa = gr + w.train_range, ga + w.train_azimuth
    for i in range(n_r):
        for j in range(n_a):
            total, count = 0.0, 0
            for di in range(-orr, orr + 1):
                for dj in range(-oa, oa + 1):
                    if abs(di) <= gr and abs(dj) <= ga:
                        continue
                    total += p[min(max(i + di, 0), n_r - 1), min(max(j + dj, 0), n_a - 1)]
                    count += 1
            out[i, j] = total / count
    return out


@pytest.mark.parametrize("window", [CfarWindow(), CfarWindow(1, 0, 3, 1), CfarWindow(0, 2, 0, 3),
                                    CfarWindow(3, 3, 2, 2)])
def test_training_mean_matches_loop(np_rng, window):
    p = np_rng.random((17, 11)) * 10
    assert np.allclose(training_mean_power(p, window), training_mean_loop(p, window), rtol=MEAN_RTOL)


def test_detections_match_loop(np_rng):
    image = np.where(np_rng.random((40, 16)) > 0.5, np_rng.integers(1, 256, (40, 16)), 0).astype(np.uint8)
    power_db = radar_image_to_power_db(image)
    lin = 10 ** (power_db / 10)
    noise = training_mean_loop(lin, CfarWindow())
    for t in (1.0, 4.0, 8.0):
        expected = (lin > noise * 10 ** (t / 10)) & (image > 0)
        assert np.array_equal(cfar_radar_image(image, t), expected)
    sweep = cfar_radar_image(image, np.array([1.0, 4.0, 8.0]))
    assert sweep.shape == (3, 40, 16)
    assert np.array_equal(sweep[1], cfar_radar_image(image, 4.0))


def test_image_to_power_scale():
    assert radar_image_to_power_db(np.array([[255]]))[0, 0] == pytest.approx(20 * np.log10(20))
    assert RADAR_IMAGE_SPAN_DB == pytest.approx(26.0206, abs=1e-4)


def test_isolated_target_detected_and_threshold_monotonic():
    power = np.zeros((64, 32))
    power[30, 10] = 20.0  # 20 dB over a 0 dB floor
    assert ca_cfar(power, 10.0)[30, 10]
    assert ca_cfar(power, 10.0).sum() == 1
    assert not ca_cfar(power, 25.0).any()
    counts = [ca_cfar(power + np.random.default_rng(0).random(power.shape), t).sum() for t in (0.5, 1, 2, 4)]
    assert counts == sorted(counts, reverse=True)


def test_lidar_resolution_image():
    det = np.zeros((256, 64), bool)
    det[5, 3] = True
    img = detections_to_lidar_image(det)
    assert img.shape == (256, 512) and img.dtype == np.uint8
    assert np.array_equal(np.nonzero(img[5])[0], np.arange(24, 32)) and img[5, 24] == 255


def test_bad_window():
    with pytest.raises(ValueError, match="guard_range"):
        CfarWindow(guard_range=-1)
    with pytest.raises(ValueError, match="training cell"):
        CfarWindow(train_range=0, train_azimuth=0)
