"""Summaries, the CFAR comparison, the files beside a JSON report and the example frames picture
(radarhd.report)."""

from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from radarcore.cfar import CfarWindow, cfar_radar_image, detections_to_lidar_image
from radarcore.geometry import (
    CART_X_GRID_M,
    CART_Y_GRID_M,
    LIDAR_AZIMUTH_BINS,
    LIDAR_SHAPE,
    MAX_RANGE_M,
    RADAR_SHAPE,
    points_to_polar_image,
    polar_image_to_points,
    polar_to_cartesian,
)
from radarcore.metrics import FrameScore, label_image, point_cloud_distances, summarise
from radarhd.report import (
    LABEL_RGB,
    PRED_RGB,
    MethodSummary,
    cfar_comparison,
    examples_figure,
    examples_limits,
    plot_examples,
    report_paths,
    summaries_json,
    summarise_rows,
)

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


class _Frames:
    """A dataset stand-in: the same radar and lidar image for every frame."""

    def __init__(self, radar: np.ndarray, lidar: np.ndarray):
        self._radar, self._lidar = radar, lidar

    def radar(self, traj: str, frame: int) -> np.ndarray:
        return self._radar

    def lidar(self, traj: str, frame: int) -> np.ndarray:
        return self._lidar


class _Prediction:
    def __init__(self, image: np.ndarray):
        self._image = image

    def image(self, traj: str, frame: int) -> np.ndarray:
        return self._image


def _example_frame() -> tuple[_Frames, np.ndarray]:
    """A lidar wall at x = 4 m (y from -3 to 3 m), a radar image of noise and a prediction of random
    pixels: sure ones (200), faint ones that the metric keeps (2, 3) and ones it drops (1)."""
    rng = np.random.default_rng(5)
    y = np.linspace(-3.0, 3.0, 400)
    lidar = points_to_polar_image(np.full_like(y, 4.0), y, np.ones_like(y), LIDAR_AZIMUTH_BINS)
    pred = np.zeros(LIDAR_SHAPE, np.uint8)
    rows, cols = rng.integers(0, LIDAR_SHAPE[0], 1500), rng.integers(0, LIDAR_SHAPE[1], 1500)
    pred[rows, cols] = rng.choice(np.array([1, 2, 3, 200], np.uint8), 1500)
    pred[90:100, 250:262] = 200  # a blob on the wall
    radar = rng.integers(0, 256, RADAR_SHAPE).astype(np.uint8)
    return _Frames(radar, lidar), pred


def _scored_cells(image: np.ndarray) -> np.ndarray:
    """``[256 x, 512 y]`` bool: the Cartesian cells of the points the metric scores for ``image``."""
    scored = polar_to_cartesian(image) > 1
    rows, cols = np.nonzero(scored)
    assert sorted(map(tuple, polar_image_to_points(image))) == sorted(
        zip(CART_X_GRID_M[rows], CART_Y_GRID_M[cols], strict=True))
    return scored


def _colour_at(ax, pixels: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """``[n, 3]`` the picture's colour at the centres of ``cells`` ([256 x, 512 y] bool): metres →
    figure pixels through the panel's data transform (PNG rows count from the top)."""
    rows, cols = np.nonzero(cells)
    disp = ax.transData.transform(np.stack([CART_Y_GRID_M[cols], CART_X_GRID_M[rows]], axis=1))
    return pixels[np.floor(pixels.shape[0] - disp[:, 1]).astype(int), np.floor(disp[:, 0]).astype(int)]


def _on_cells(ax, pixels: np.ndarray, rgb: tuple[int, int, int], cells: np.ndarray) -> np.ndarray:
    """``[n]`` bool for each pixel of colour ``rgb`` inside the panel: whether it lies on one of
    ``cells`` (figure pixels → metres → the cell holding the pixel's centre; a centre on the edge
    between two cells, ±1e-6 cell, may belong to either)."""
    height = pixels.shape[0]
    pix_r, pix_c = np.nonzero((pixels == rgb).all(axis=2))
    centres = np.stack([pix_c + 0.5, height - pix_r - 0.5], axis=1).reshape(-1, 2)
    box = ax.get_window_extent()
    centres = centres[(centres[:, 0] > box.x0) & (centres[:, 0] < box.x1)
                      & (centres[:, 1] > box.y0) & (centres[:, 1] < box.y1)]
    y_m, x_m = ax.transData.inverted().transform(centres).T
    row = (x_m - CART_X_GRID_M[0]) / (CART_X_GRID_M[1] - CART_X_GRID_M[0]) + 0.5
    col = (y_m - CART_Y_GRID_M[0]) / (CART_Y_GRID_M[1] - CART_Y_GRID_M[0]) + 0.5
    found = np.zeros(len(centres), bool)
    for dr in (-1e-6, 1e-6):
        for dc in (-1e-6, 1e-6):
            r, c = np.floor(row + dr).astype(int), np.floor(col + dc).astype(int)
            inside = (r >= 0) & (r < cells.shape[0]) & (c >= 0) & (c < cells.shape[1])
            found[inside] |= cells[r[inside], c[inside]]
    return found


def _assert_panel_shows(ax, pixels: np.ndarray, label: np.ndarray, image: np.ndarray) -> None:
    """Every cell of the points the metric scores for ``image`` shows in the prediction colour, every
    prediction-coloured pixel of the panel lies on such a cell, and the label's cells show where no
    prediction covers them."""
    scored = _scored_cells(image)
    assert scored.any() and (_colour_at(ax, pixels, scored) == PRED_RGB).all()
    on_scored = _on_cells(ax, pixels, PRED_RGB, scored)
    assert len(on_scored) >= scored.sum() and on_scored.all()
    assert (label & ~scored).any() and (_colour_at(ax, pixels, label & ~scored) == LABEL_RGB).all()


def test_example_picture_draws_exactly_the_scored_points(tmp_path):
    from PIL import Image

    dataset, pred = _example_frame()
    cfar = detections_to_lidar_image(cfar_radar_image(dataset.radar("7", 40), 5.0, CfarWindow()))
    fig = examples_figure(dataset, [("7", 40)], {"net": _Prediction(pred)}, cfar_threshold_db=5.0, count=1)
    path = tmp_path / "examples.png"
    fig.savefig(path)  # as plot_examples saves it
    pixels = np.asarray(Image.open(path).convert("RGB"))
    radar_ax, net_ax, cfar_ax = fig.axes
    label = _scored_cells(label_image(dataset.lidar("7", 40)))
    _assert_panel_shows(net_ax, pixels, label, pred)
    _assert_panel_shows(cfar_ax, pixels, label, cfar)
    # nothing below the metric's cut is drawn: pixels of value 1 are in the image, not in the picture
    dropped = polar_to_cartesian(pred) == 1
    assert dropped.any() and not (_colour_at(net_ax, pixels, dropped) == PRED_RGB).all(axis=1).any()
    # the radar panel shows the label but no prediction
    assert len(_on_cells(radar_ax, pixels, PRED_RGB, np.ones(LIDAR_SHAPE, bool))) == 0
    assert (_colour_at(radar_ax, pixels, label) == LABEL_RGB).all()
    # each method's title carries that frame's scores
    label_points = polar_image_to_points(label_image(dataset.lidar("7", 40)))
    for ax, image, name in ((net_ax, pred, "net"), (cfar_ax, cfar, "CFAR 5 dB")):
        d = point_cloud_distances(label_points, polar_image_to_points(image))
        assert ax.get_title().startswith(f"{name}: Chamfer {d.chamfer_m:.3f} m, MHD {d.mhd_m:.3f} m")
    # one extent in metres for every panel, the whole field of view, large enough to see a wall
    limits = examples_limits()
    (left, right), (bottom, top) = limits
    assert left > MAX_RANGE_M and right < -MAX_RANGE_M and bottom < 0 and top > MAX_RANGE_M
    assert fig.dpi >= 100
    for ax in fig.axes:
        assert (ax.get_xlim(), ax.get_ylim()) == limits
        assert ax.get_xlabel().endswith("[m]") and ax.get_ylabel().endswith("[m]")
        assert ax.get_window_extent().width / fig.dpi >= 3


def test_plot_examples_writes_the_figure(tmp_path):
    from PIL import Image

    dataset, pred = _example_frame()
    path = tmp_path / "sub" / "r_examples.png"
    plot_examples(dataset, [("7", 40), ("7", 41)], {"net": _Prediction(pred)}, path)
    with Image.open(path) as image:
        assert image.size[0] >= 2 * 3 * 100 and image.size[1] >= 2 * 2 * 100  # 2 frames × (radar, net)
