"""The realism measures: the two-sample classifier test and the knobs behind domain randomisation."""

import numpy as np
import pytest

from radarapps.analysis.realism import bootstrap_over_trajectories, realism_distance, two_sample_test
from radarcore.data import RadarHDDataset, write_png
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


@pytest.mark.parametrize("classifier", ["features", "cnn"])
def test_two_sample_test_separates_domains_and_not_one_domain(tmp_path, classifier):
    real = _radar_dataset(tmp_path / "real", ["1", "2", "3"], 40, None, seed=1)
    same = _radar_dataset(tmp_path / "same", ["4", "5", "6"], 40, None, seed=2)
    other = _radar_dataset(tmp_path / "other", ["7", "8", "9"], 40, 100, seed=3)
    separated = two_sample_test(real, other, every=1, classifier=classifier, steps=80, bootstrap=300)
    assert separated["accuracy"] > 0.95 and separated["folds"] == 3
    assert separated["test_frames"] == 6 * 39  # every frame with a predecessor, each scored once
    null = two_sample_test(real, same, every=1, classifier=classifier, steps=80, bootstrap=300)
    low, high = null["interval"]
    assert low <= 0.5 <= high and null["accuracy"] < 0.65  # same distribution: no better than chance
    with pytest.raises(ValueError, match="two trajectories"):
        two_sample_test(real, _radar_dataset(tmp_path / "one", ["10"], 10, None, seed=4))


def test_bootstrap_interval_resamples_trajectories_not_frames():
    """Two walks per class, one told apart perfectly and one never: 50 % balanced accuracy over
    400 frames. A frame-level (Wilson) interval would be ±5 %; over trajectories it is [0, 1]."""
    correct = {(1, "a"): np.ones(100, bool), (1, "b"): np.zeros(100, bool),
               (0, "c"): np.ones(100, bool), (0, "d"): np.zeros(100, bool)}
    low, high = bootstrap_over_trajectories(correct, {k: k[0] for k in correct}, 2000, seed=0)
    assert low == pytest.approx(0.0, abs=1e-12) and high == pytest.approx(1.0, abs=1e-12)
    uniform = {k: np.ones(100, bool) for k in correct}
    assert bootstrap_over_trajectories(uniform, {k: k[0] for k in correct}, 200, seed=0) == (1.0, 1.0)


def test_realism_distance_is_zero_for_identical_statistics():
    same = {"radar_nonzero_log10_emd": 0.0, "radar_range_emd_m": 0.0, "radar_histogram_total_variation": 0.0,
            "structure_log10_emd": 0.0, "placement_emd": 0.0}
    assert realism_distance(same) == 0.0
    assert realism_distance({**same, "radar_nonzero_log10_emd": 1.0}) == pytest.approx(2.0)
    assert realism_distance({**same, "structure_log10_emd": 1.0}) == pytest.approx(2.0)
    assert realism_distance({**same, "placement_emd": 0.5}) == pytest.approx(1.0)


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
