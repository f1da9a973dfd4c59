"""The sign convention, on real data and through the synthetic chain."""

import numpy as np
import pytest

from radarapps.analysis.statistics import orientation_check
from radarcore.data import RadarHDDataset
from radarcore.geometry import points_to_polar_image
from radarsim.propagation.paths import point_target_paths
from radarsim.radar.antenna import awr1843boost, isotropic_pattern
from radarsim.radar.config import RadarConfig
from radarsim.radar.dsp import frame_to_radarhd_image
from radarsim.radar.synthesis import ReceiverOptions, Synthesizer


@pytest.mark.shared
def test_real_radar_and_lidar_agree_unmirrored(shared_data):
    check = orientation_check(RadarHDDataset.open(shared_data / "radarhd_dataset5" / "train"), every=40)
    assert check.frames > 300
    assert check.correlation_unmirrored > check.correlation_mirrored + 0.02
    assert check.unmirrored_wins > 0.8


@pytest.mark.parametrize("y", [2.0, -2.0])
def test_synthetic_target_lands_on_the_same_side_in_radar_and_lidar(y):
    config = RadarConfig()
    synth = Synthesizer(config, awr1843boost(pattern=isotropic_pattern()),
                        ReceiverOptions(thermal_noise=False, leakage_db=None))
    radar = frame_to_radarhd_image(synth.frame(point_target_paths([[5.0, y, 0.0]], 1.0, config.wavelength_m)))
    lidar = points_to_polar_image(np.array([5.0]), np.array([y]), np.array([1.0]), 512)
    radar_col = np.unravel_index(np.argmax(radar), radar.shape)[1]
    lidar_col = np.nonzero(lidar)[1][0]
    assert (radar_col > 31.5) == (y > 0) and (lidar_col > 255.5) == (y > 0)
    assert abs(radar_col * 8 + 4 - lidar_col) <= 8  # same azimuth within one radar column
