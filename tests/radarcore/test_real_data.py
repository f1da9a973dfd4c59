"""The published metric and CFAR on the shipped real data reproduce the conventions doc's
measured figures (1,045 frames: every 10th frame from 40 of the 12 test trajectories)."""

import pytest

from radarcore.data import Predictions, RadarHDDataset
from radarhd.evaluate import EvalPlan, evaluate, select_frames
from radarhd.report import cfar_comparison, summarise_rows

METRIC_TOL_M = 0.0005  # the doc gives millimetres; the implementation is deterministic
RATIO_TOL = 0.005
EXPECTED = {  # method: (frames, Chamfer median, MHD median, points per lidar point)
    "original": (1045, 0.293, 0.212, 2.60),
    "cfar_1dB": (1045, 0.658, 0.762, 5.32),
    "cfar_5dB": (1045, 0.641, 0.634, 2.05),
    "cfar_8dB": (1045, 0.670, 0.565, 0.80),
}


@pytest.fixture(scope="module")
def real_report(shared_data):
    dataset = RadarHDDataset.open(shared_data / "radarhd_dataset5" / "test")
    preds = Predictions.open(shared_data / "radarhd_original_pred")
    frames = select_frames(dataset, [preds], start=40, every=10)
    rows = evaluate(EvalPlan(dataset, frames, {"original": preds}, [1.0, 5.0, 8.0]), workers=2)
    return summarise_rows(rows)


@pytest.mark.shared
@pytest.mark.parametrize("method", list(EXPECTED))
def test_metric_reproduces_the_measured_figures(real_report, method):
    frames, chamfer, mhd, ratio = EXPECTED[method]
    stats = real_report[method]
    assert stats.frames == frames
    assert stats.chamfer_median_m == pytest.approx(chamfer, abs=METRIC_TOL_M)
    assert stats.mhd_median_m == pytest.approx(mhd, abs=METRIC_TOL_M)
    assert stats.pred_points_per_label_point == pytest.approx(ratio, abs=RATIO_TOL)


@pytest.mark.shared
def test_best_cfar_ratios(real_report):
    comparison = cfar_comparison(real_report)["ratios"]["original"]
    assert comparison["chamfer_best_cfar_over_method"] == pytest.approx(2.19, abs=RATIO_TOL)
    assert comparison["mhd_best_cfar_over_method"] == pytest.approx(2.67, abs=RATIO_TOL)


@pytest.mark.shared
def test_real_training_set_reads_from_tars(shared_data):
    dataset = RadarHDDataset.open(shared_data / "radarhd_dataset5" / "train", trajectories=["112"])
    assert len(dataset.frames["112"]) == 613  # MANIFEST.json
    assert dataset.radar("112", 612).shape == (256, 64) and dataset.lidar("112", 0).shape == (256, 512)
