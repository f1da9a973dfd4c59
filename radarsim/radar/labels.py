"""Multipath (ghost) labels: for each RadarHD radar pixel, the share of its energy that arrived
after more than one bounce. No real dataset has this; it makes ghost handling measurable.

The single-bounce and multi-bounce paths are synthesised separately (noise-free, same frame
time); per heatmap bin the share is |H_multi|² / (|H_single|² + |H_multi|²), written to the
pixels of the bins that the radar image keeps, with the image's own binning and write order.
"""

from __future__ import annotations

import numpy as np

from radarcore.geometry import RADAR_AZIMUTH_BINS, points_to_polar_image
from radarsim.propagation.paths import Paths
from radarsim.radar.config import AWR1843_RADARHD, RadarConfig
from radarsim.radar.dsp import RADARHD_AZIMUTH_TX, radarhd_kept_bins, range_azimuth_heatmap
from radarsim.radar.synthesis import Synthesizer


def split_signals(synth: Synthesizer, paths: Paths, frame_start_s: float = 0.0,
                  azimuth_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free first-loop signals ``[chirp, rx, sample]`` of the single- and the multi-bounce
    paths; they add up to the signal of all paths, so a frame costs one synthesis and still gets
    its labels. ``azimuth_only``: only the chirps of the TX that form the azimuth row
    (``RADARHD_AZIMUTH_TX``, all the RadarHD image and labels read) are synthesised, the others
    (the elevation TX) stay zero: a third less work when the raw ADC cube is not kept."""
    single = paths.bounces <= 1
    count = int(single.sum())
    if single[:count].all():  # the tracer's order, single-bounce paths first: slices, not copies
        parts = (paths.select(slice(0, count)), paths.select(slice(count, None)))
    else:
        parts = (paths.select(single), paths.select(~single))
    loop = synth.chirp_indices("first_loop")
    chirps = loop[np.isin(synth.config.chirp_tx()[loop], RADARHD_AZIMUTH_TX)] if azimuth_only else loop
    signals = []
    for part in parts:
        signal = np.zeros((len(loop), synth.config.rx_channels, synth.config.adc_samples), dtype=np.complex128)
        signal[chirps] = synth.signal(part, chirps, frame_start_s)
        signals.append(signal)
    return tuple(signals)


def share_from_signals(single: np.ndarray, multi: np.ndarray, config: RadarConfig = AWR1843_RADARHD) -> np.ndarray:
    """``[64 azimuth, adc_samples range]`` share of multi-bounce energy in [0, 1] (0 where no energy)."""
    p_single = range_azimuth_heatmap(single, config) ** 2
    p_multi = range_azimuth_heatmap(multi, config) ** 2
    total = p_single + p_multi
    return np.divide(p_multi, total, out=np.zeros_like(total), where=total > 0)


def multipath_share_heatmap(synth: Synthesizer, paths: Paths, frame_start_s: float = 0.0) -> np.ndarray:
    """``[64 azimuth, adc_samples range]`` share of multi-bounce energy of a frame's paths."""
    return share_from_signals(*split_signals(synth, paths, frame_start_s), synth.config)


def multipath_label_image(heatmap: np.ndarray, share: np.ndarray, config: RadarConfig = AWR1843_RADARHD) -> np.ndarray:
    """RadarHD-shaped ``[256, 64]`` uint8 label: share × 255 at the pixels the radar image of
    ``heatmap`` (made with ``config``) fills (0 elsewhere)."""
    k, n, x, y = radarhd_kept_bins(heatmap, config)
    if len(k) == 0:
        return np.zeros((256, RADAR_AZIMUTH_BINS), dtype=np.uint8)
    return points_to_polar_image(x, y, share[k, n], RADAR_AZIMUTH_BINS)
