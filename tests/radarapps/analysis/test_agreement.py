"""Paired agreement between radar images: closed forms on images with isolated peaks."""

import numpy as np
import pytest

from radarapps.analysis.agreement import AgreementSummary, cfar_points, frame_agreement
from radarcore.geometry import RANGE_GRID_M

RANGE_BIN_M = RANGE_GRID_M[1] - RANGE_GRID_M[0]


def peaks_image(rows, cols, floor=60, peak=220, seed=0, noise=5):
    rng = np.random.default_rng(seed)
    image = rng.integers(floor - noise, floor + noise + 1, (256, 64)).astype(np.uint8)
    image[rows, cols] = peak
    return image


ROWS, COLS = np.array([60, 120, 180]), np.array([10, 32, 50])


def test_an_image_agrees_with_itself():
    image = peaks_image(ROWS, COLS)
    values = frame_agreement(image, image)
    assert values["chamfer_m"] == 0.0 and values["mhd_m"] == 0.0
    assert values["image_corr"] == pytest.approx(1.0) and values["range_corr"] == pytest.approx(1.0)


def test_peaks_moved_by_k_range_bins_are_k_bins_apart():
    """Isolated CFAR detections moved radially by k bins: every nearest neighbour is the moved peak,
    k·Δr away (to within a Cartesian grid cell of the published conversion, 2 cm)."""
    k = 5
    real, moved = peaks_image(ROWS, COLS), peaks_image(ROWS + k, COLS, seed=1)
    assert len(cfar_points(real)) > 3  # the peaks were detected
    values = frame_agreement(real, moved)
    assert values["chamfer_m"] == pytest.approx(k * RANGE_BIN_M, abs=0.02)
    assert values["mhd_m"] == pytest.approx(k * RANGE_BIN_M, abs=0.02)
    assert values["image_corr"] < 0.1  # the peaks no longer overlap


def test_range_profile_correlation_ignores_azimuth():
    real, turned = peaks_image(ROWS, COLS, noise=0), peaks_image(ROWS, (COLS + 7) % 64, noise=0)
    values = frame_agreement(real, turned)
    assert values["range_corr"] == pytest.approx(1.0) and values["image_corr"] < 0.01


def test_summary_drops_nans_and_gives_quartiles():
    rows = [{"chamfer_m": v, "mhd_m": v, "image_corr": v, "range_corr": v} for v in (1.0, 2.0, 3.0, 4.0, np.nan)]
    summary = AgreementSummary.of(rows)
    assert summary.frames == 5 and summary.median["chamfer_m"] == 2.5
    assert summary.iqr["mhd_m"] == pytest.approx((1.75, 3.25))
