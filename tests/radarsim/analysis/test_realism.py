"""The realism measures: the two-sample classifier test and the knobs behind domain randomisation."""

import math

import numpy as np
import pytest

from radarhd.data import RadarHDDataset, write_png
from radarsim.analysis.realism import realism_distance, two_sample_test, wilson_interval
from radarsim.dataset.config import GenerateConfig


def _radar_dataset(root, trajectories, frames, row_of_blob, seed):
    """Noise images; with ``row_of_blob`` a bright band at that range row (a visible domain cue)."""
    rng = np.random.default_rng(seed)
    for traj in trajectories:
        for i in range(frames):
            radar = (rng.random((256, 64)) * 120).astype(np.uint8)
            if row_of_blob is not None:
                radar[row_of_blob:row_of_blob + 6] = 250
            write_png(root / "radar" / f"R_{traj}_{i}.png", radar)
            write_png(root / "lidar" / f"L_{traj}_{i}.png", np.zeros((256, 512), np.uint8))
    return RadarHDDataset.open(root)


def test_wilson_interval_closed_form():
    low, high = wilson_interval(50, 100)
    half = 1.96 * math.sqrt(0.25 / 100 + 1.96**2 / (4 * 100**2)) / (1 + 1.96**2 / 100)
    assert (low, high) == pytest.approx((0.5 - half, 0.5 + half), abs=1e-12)


def test_two_sample_test_separates_domains_and_not_one_domain(tmp_path):
    real = _radar_dataset(tmp_path / "real", ["1", "2"], 60, None, seed=1)
    same = _radar_dataset(tmp_path / "same", ["3", "4"], 60, None, seed=2)
    other = _radar_dataset(tmp_path / "other", ["5", "6"], 60, 100, seed=3)
    separated = two_sample_test(real, other, steps=150)
    assert separated["accuracy"] > 0.95 and separated["test_frames"] == 120
    assert separated["test_trajectories"] == {"real": ["2"], "synthetic": ["6"]}
    null = two_sample_test(real, same, steps=150)
    low, high = null["interval"]
    assert low < 0.5 + 0.1 and null["accuracy"] < 0.65  # same distribution: no better than chance (±CI)
    assert high - low < 0.25
    with pytest.raises(ValueError, match="two trajectories"):
        two_sample_test(real, _radar_dataset(tmp_path / "one", ["7"], 10, None, seed=4))


def test_realism_distance_is_zero_for_identical_statistics():
    same = {"radar_nonzero_log10_emd": 0.0, "radar_range_emd_m": 0.0, "radar_histogram_total_variation": 0.0}
    assert realism_distance(same) == 0.0
    assert realism_distance({**same, "radar_nonzero_log10_emd": 1.0}) == pytest.approx(2.0)


def test_knobs_override_then_randomise_per_trajectory():
    config = GenerateConfig(out="unused", trajectories=3, overrides={"office.clutter": 0.5},
                            randomise={"office.roughness_scale": (0.5, 2.0), "radar.noise_figure_db": (12, 18),
                                       "receiver.channel_phase_rms_deg": (0, 30)})
    draws = [config.knobs(k) for k in range(3)]
    assert all(d["office"]["clutter"] == 0.5 for d in draws)
    rough = [d["office"]["roughness_scale"] for d in draws]
    assert all(0.5 <= r <= 2.0 for r in rough) and len(set(rough)) == 3
    assert all(12 <= d["radar"]["noise_figure_db"] <= 18 for d in draws)
    assert config.knobs(1) == draws[1]  # seeded: a rerun draws the same
    assert GenerateConfig(out="unused", trajectories=3, seed=1, randomise=config.randomise).knobs(1) != draws[1]
    with pytest.raises(ValueError, match="unknown knob"):
        GenerateConfig(out="unused", overrides={"office.colour": 1.0})
    with pytest.raises(ValueError, match="low"):
        GenerateConfig(out="unused", randomise={"office.clutter": (0.9, 0.1)})
