"""Noise-free synthesisers and point targets shared by the radar tests (imported, not collected)."""

import numpy as np

from radarsim.propagation.paths import point_target_paths
from radarsim.radar.antenna import awr1843boost, isotropic_pattern
from radarsim.radar.config import RadarConfig
from radarsim.radar.synthesis import ReceiverOptions, Synthesizer

CONFIG = RadarConfig()


def clean(**kw) -> Synthesizer:
    """No noise, quantisation, leakage or IF filter, isotropic elements: the bare signal model."""
    options = ReceiverOptions(thermal_noise=False, quantize=False, leakage_db=None, if_highpass=False, **kw)
    return Synthesizer(CONFIG, awr1843boost(pattern=isotropic_pattern()), options)


def target(x, y, z=0.0, rcs=1.0, velocity=None):
    """One point scatterer at (x, y, z) [m] with RCS [m²] and velocity [m/s]."""
    return point_target_paths([[x, y, z]], rcs, CONFIG.wavelength_m, None if velocity is None else [velocity])


def polar(r, az_deg):
    return r * np.cos(np.radians(az_deg)), r * np.sin(np.radians(az_deg))


def expected_pixel(x, y):
    """RadarHD image row and column of a sensor-frame point (conventions doc §7 bins)."""
    r, az = np.hypot(x, y), np.degrees(np.arctan2(y, x))
    return np.searchsorted(np.linspace(0, 10.8, 256), r), np.searchsorted(np.linspace(-90, 90, 64), az)
