import numpy as np
import pytest

from radarapps.experiments.ghosts import ghost_metrics


def test_ghost_metrics_on_a_hand_made_frame():
    lidar = np.zeros((256, 512), np.uint8)
    lidar[100, 200:260] = 255  # a wall segment at 4.2 m
    pred = lidar.copy()
    pred[180, 300:310] = 200  # ten ghost pixels at 7.6 m, far from any lidar point
    label = np.zeros((256, 64), np.uint8)
    label[180, 300 // 8:310 // 8 + 1] = 230  # the ghosts' radar pixels are 90 % multipath
    m = ghost_metrics(lidar, pred, label)
    assert m["ghost_rate"] == pytest.approx(10 / 70)
    assert m["ghosts_on_multipath"] == 1.0
    assert m["recall"] == 1.0
    half = pred.copy()
    half[100, 200:230] = 0  # the prediction misses half the wall
    # recalled: the 30 kept pixels, and the missed ones within 0.3 m (chord) of column 230
    r = np.linspace(0, 10.8, 256)[100]
    step = np.radians(180 / 511)
    near = sum(2 * r * np.sin(k * step / 2) <= 0.3 for k in range(1, 31))
    assert ghost_metrics(lidar, half, label)["recall"] == pytest.approx((30 + near) / 60)


def test_empty_prediction():
    lidar = np.zeros((256, 512), np.uint8)
    lidar[50, 10] = 255
    m = ghost_metrics(lidar, np.zeros_like(lidar), np.zeros((256, 64), np.uint8))
    assert m == {"ghost_rate": 0.0, "ghosts_on_multipath": 0.0, "recall": 0.0, "pred_points": 0}


def test_stress_evaluation_applies_the_probability_cut_to_the_network(tmp_path):
    """A network that outputs p = 0.3 everywhere: raw, every pixel is a point and recall is 1; with
    the cut 0.5 the prediction is empty and so is its recall."""
    import math

    import torch

    from radarapps.experiments.ghosts import evaluate_dataset
    from radarcore.data import write_png
    from radarcore.layout import MULTIPATH_DIR, frame_path
    from radarhd.models import UNetConfig, build_model
    from tests.conftest import write_tiny_dataset

    root = tmp_path / "labelled"
    write_tiny_dataset(root, {"900": 46})
    for frame in range(46):
        write_png(frame_path(root, MULTIPATH_DIR, "900", frame), np.zeros((256, 64), np.uint8))
    model = build_model(UNetConfig(history=4, width=4, head_width=4, head_convs=1)).eval()
    with torch.no_grad():
        model.outc.weight.zero_()
        model.outc.bias.fill_(math.log(0.3 / 0.7))
    raw = evaluate_dataset(root, 5.0, model, every=2)["network"]
    cut = evaluate_dataset(root, 5.0, model, every=2, probability_cut=0.5)["network"]
    assert raw["frames"] == cut["frames"] == 21  # frames 4, 6, …, 44
    assert raw["recall"] == 1.0 and cut["recall"] == 0.0 and cut["ghost_rate"] == 0.0
