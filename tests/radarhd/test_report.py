"""Summaries, the CFAR comparison and the files beside a JSON report (radarhd.report)."""

from dataclasses import fields
from pathlib import Path

import pytest

from radarhd.evaluate import FrameScore
from radarhd.metrics import summarise
from radarhd.report import MethodSummary, cfar_comparison, report_paths, summaries_json, summarise_rows

RATIO_TOL = 1e-12


def _rows() -> list[FrameScore]:
    return [FrameScore("7", 40, "net", 0.2, 0.1, 10, 20), FrameScore("7", 40, "cfar_3dB", 0.6, 0.3, 10, 40),
            FrameScore("7", 41, "net", 0.4, 0.3, 10, 30), FrameScore("7", 41, "cfar_3dB", 0.8, 0.9, 10, 10),
            FrameScore("7", 40, "cfar_5dB", 0.5, 0.8, 10, 5), FrameScore("7", 41, "cfar_5dB", 0.5, 0.8, 10, 5)]


def test_summaries_keep_the_json_keys_and_method_order():
    summary = summarise_rows(_rows())
    assert list(summary) == ["net", "cfar_3dB", "cfar_5dB"]
    assert [f.name for f in fields(MethodSummary)] == list(summarise([1.0], [1.0], [1], [1]))
    assert summaries_json(summary)["net"] == {"frames": 2, "chamfer_median_m": pytest.approx(0.3),
                                              "chamfer_mean_m": pytest.approx(0.3),
                                              "chamfer_p90_m": pytest.approx(0.38),
                                              "mhd_median_m": pytest.approx(0.2), "mhd_mean_m": pytest.approx(0.2),
                                              "mhd_p90_m": pytest.approx(0.28), "pred_points_per_label_point": 2.5}


def test_cfar_comparison_picks_the_best_threshold_per_metric():
    comparison = cfar_comparison(summarise_rows(_rows()))
    assert comparison["best_cfar_chamfer"] == "cfar_5dB" and comparison["best_cfar_mhd"] == "cfar_3dB"
    assert comparison["ratios"]["net"]["chamfer_best_cfar_over_method"] == pytest.approx(0.5 / 0.3, abs=RATIO_TOL)
    assert comparison["ratios"]["net"]["mhd_best_cfar_over_method"] == pytest.approx(0.6 / 0.2, abs=RATIO_TOL)
    assert cfar_comparison(summarise_rows(_rows()[:1])) == {}


def test_report_paths_put_the_csv_and_plot_beside_the_json():
    assert report_paths(Path("out/r.json")) == [Path("out/r.json"), Path("out/r_frames.csv"), Path("out/r_cdf.png")]
    assert report_paths(None) == [] and report_paths(None, Path("a.csv")) == [Path("a.csv")]
