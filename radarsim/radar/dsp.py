"""Radar signal processing as pure, vectorised NumPy functions (no torch): range, Doppler and
azimuth FFTs, heatmaps, the RadarHD radar image (conventions doc §7, steps 1–9) and CFAR point
clouds through ``radarcore.cfar`` (the project's one CFAR).

Axis names: ``chirp`` (transmission order in a frame), ``loop`` (TDM repetitions), ``tx``,
``rx``, ``virtual`` (azimuth virtual channels), ``sample`` (fast time), ``range``, ``doppler``,
``azimuth``.
"""

from __future__ import annotations

import numpy as np

from radarcore.cfar import CfarWindow, ca_cfar
from radarcore.geometry import MAX_RANGE_M, RADAR_AZIMUTH_BINS, points_to_polar_image
from radarsim.radar.config import AWR1843_RADARHD, RadarConfig

#: end of the range axis of RadarHD's 512-point range FFT for its own profile (the code's ``MAX_RANGE``) [m]
RADARHD_FFT_MAX_RANGE_M = 21.59
RADARHD_AZIMUTH_TX = (0, 2)  #: TX whose virtual elements form RadarHD's azimuth row, in row order
RADARHD_AZIMUTH_FFT = 64  #: zero-padded azimuth FFT length
RADARHD_MIN_RANGE_BIN = 6  #: bins below this (TX leakage, DC) are dropped
RADARHD_MAGNITUDE_FRACTION = 0.05  #: keep bins >= 5 % of the frame's peak magnitude
RADARHD_MAX_AZIMUTH_DEG = 70.0
#: CFAR window for 64-bin azimuth heatmaps: the 8-element main lobe spans ±8 bins at 8× zero
#: padding, so the azimuth guard must cover it or a target masks itself.
HEATMAP_CFAR_WINDOW = CfarWindow(guard_range=2, guard_azimuth=8, train_range=4, train_azimuth=4)


def range_axis_m(config: RadarConfig = AWR1843_RADARHD) -> np.ndarray:
    """Range of every bin of the ``adc_samples``-point range FFT [m] (conventions §7 step 5).

    Bin n sits at n · fs · c / (2 S N). RadarHD's own profile keeps the original's axis,
    ``linspace(0, 21.59, 512)`` (0.2 % long: its ``MAX_RANGE`` literal with the end point on the
    last bin), so that synthetic images bin exactly as the real ones were binned."""
    if _samples_like_radarhd(config):
        return np.linspace(0, RADARHD_FFT_MAX_RANGE_M, config.adc_samples)
    return np.arange(config.adc_samples) * config.range_bin_m


def _samples_like_radarhd(config: RadarConfig) -> bool:
    reference = AWR1843_RADARHD
    return (config.adc_samples == reference.adc_samples
            and np.isclose(config.sample_rate_hz, reference.sample_rate_hz, rtol=1e-9, atol=0)
            and np.isclose(config.slope_hz_per_s, reference.slope_hz_per_s, rtol=1e-9, atol=0))


def tx_ids(tx_order: tuple[int, ...]) -> tuple[int, ...]:
    """The TX a profile transmits on, in id order: the tx axis of ``split_tdm``'s output."""
    if len(set(tx_order)) != len(tx_order):
        raise ValueError(f"chirp TX order {list(tx_order)} repeats a TX; TDM-MIMO needs one chirp per TX per loop")
    return tuple(sorted(tx_order))


def check_radarhd_array(config: RadarConfig) -> None:
    """Raise ``ValueError`` unless the profile's virtual array contains RadarHD's 8-element
    azimuth row (TX0 and TX2, four RX each)."""
    ids = tx_ids(config.tx_order)
    missing = [t for t in RADARHD_AZIMUTH_TX if t not in ids]
    if missing or config.rx_channels < 4:
        raise ValueError(f"the profile transmits on TX {list(ids)} with {config.rx_channels} RX, so its virtual array "
                         f"lacks RadarHD's 8-element azimuth row (TX0 and TX2 with RX0-RX3); enable them in the "
                         f".cfg: channelCfg 15 5 0 (TX0, TX2) or 15 7 0 (all three), and a chirpCfg for each TX")


def split_tdm(frame_cube: np.ndarray, tx_order: tuple[int, ...]) -> np.ndarray:
    """``[chirp, rx, sample]`` → ``[loop, tx, rx, sample]`` with tx in id order (``tx_ids``)."""
    n_tx = len(tx_ids(tx_order))
    if frame_cube.shape[0] % n_tx:
        raise ValueError(f"{frame_cube.shape[0]} chirps are not whole loops of {n_tx} TX")
    loops = frame_cube.reshape(frame_cube.shape[0] // n_tx, n_tx, *frame_cube.shape[1:])
    return loops[:, np.argsort(tx_order)]


def azimuth_virtual_channels(loop_cube: np.ndarray, tx_order: tuple[int, ...] = (0, 1, 2),
                             azimuth_tx: tuple[int, ...] = RADARHD_AZIMUTH_TX) -> np.ndarray:
    """``[..., tx, rx, sample]`` (tx in id order, as ``split_tdm`` returns) → ``[..., virtual, sample]``:
    TX0's RX then TX2's RX (step 1), whichever other TX the profile uses."""
    ids = tx_ids(tx_order)
    if any(t not in ids for t in azimuth_tx):
        raise ValueError(f"azimuth row needs TX {list(azimuth_tx)} but the profile transmits on TX {list(ids)}")
    selected = loop_cube[..., [ids.index(t) for t in azimuth_tx], :, :]
    return selected.reshape(*selected.shape[:-3], -1, selected.shape[-1])


def range_fft(samples: np.ndarray, n: int | None = None, window: np.ndarray | None = None) -> np.ndarray:
    """FFT over the last (sample) axis → range bins; no window by default, as RadarHD."""
    if window is not None:
        samples = samples * window
    return np.fft.fft(samples, n=n, axis=-1)


def doppler_fft(range_profiles: np.ndarray, axis: int = 0, window: np.ndarray | None = None) -> np.ndarray:
    """FFT over the loop axis, ``fftshift``-ed so that the centre bin is zero velocity."""
    if window is not None:
        shape = [1] * range_profiles.ndim
        shape[axis] = -1
        range_profiles = range_profiles * window.reshape(shape)
    return np.fft.fftshift(np.fft.fft(range_profiles, axis=axis), axes=axis)


def azimuth_fft(virtual_range: np.ndarray, n: int = RADARHD_AZIMUTH_FFT, axis: int = -2) -> np.ndarray:
    """Zero-padded FFT over the virtual-channel axis, ``fftshift``-ed (step 3, before ``|·|``)."""
    return np.fft.fftshift(np.fft.fft(virtual_range, n=n, axis=axis), axes=axis)


def range_azimuth_heatmap(frame_cube: np.ndarray, config: RadarConfig = AWR1843_RADARHD, loop: int = 0) -> np.ndarray:
    """RadarHD's heatmap of one loop: ``|azimuth FFT(range FFT)|``, ``[64 azimuth, adc_samples range]``.

    Args:
        frame_cube: ``[chirp, rx, sample]`` ADC samples of one frame (at least one loop) of ``config``.
    """
    _check_cube(frame_cube, config)
    n_tx = len(config.tx_order)
    loops = split_tdm(frame_cube[: n_tx * (loop + 1)], config.tx_order)
    virtual = azimuth_virtual_channels(loops[loop], config.tx_order)  # (8, sample)
    return np.abs(azimuth_fft(range_fft(virtual)))


def _check_cube(frame_cube: np.ndarray, config: RadarConfig) -> None:
    if frame_cube.ndim != 3 or frame_cube.shape[1:] != (config.rx_channels, config.adc_samples):
        raise ValueError(f"frame cube of shape {frame_cube.shape} does not match the profile's [chirp, "
                         f"{config.rx_channels} rx, {config.adc_samples} sample]")
    if frame_cube.shape[0] < len(config.tx_order):
        raise ValueError(f"frame cube has {frame_cube.shape[0]} chirps, less than one TDM loop "
                         f"({len(config.tx_order)} chirps)")


def range_doppler_heatmap(frame_cube: np.ndarray, config: RadarConfig = AWR1843_RADARHD) -> np.ndarray:
    """Power summed over all TX·RX channels, ``[doppler, range]`` (Doppler centre = 0 m/s)."""
    _check_cube(frame_cube, config)
    loops = split_tdm(frame_cube, config.tx_order)  # (loop, tx, rx, sample)
    spectrum = doppler_fft(range_fft(loops), axis=0)
    return (np.abs(spectrum) ** 2).sum(axis=(1, 2))


def doppler_velocities_m_per_s(loops: int, loop_time_s: float, wavelength_m: float) -> np.ndarray:
    """Radial velocity of each (fftshift-ed) Doppler bin [m/s], positive = receding."""
    return np.fft.fftshift(np.fft.fftfreq(loops, d=loop_time_s)) * wavelength_m / 2


def heatmap_points(heatmap: np.ndarray, config: RadarConfig = AWR1843_RADARHD
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sensor-frame coordinates of every bin of a ``[64, adc_samples]`` heatmap of ``config``
    (step 5): x, y, range [m]."""
    n_az, n_range = heatmap.shape
    if n_range != config.adc_samples:
        raise ValueError(f"heatmap has {n_range} range bins but the profile samples {config.adc_samples} per chirp; "
                         f"pass the RadarConfig the heatmap was made with")
    ranges = range_axis_m(config)
    sin_theta = -2 * np.linspace(-0.5, 0.5, n_az)
    x = ranges[None, :] * np.sqrt(1 - sin_theta[:, None] ** 2)
    y = ranges[None, :] * sin_theta[:, None]
    return x, y, ranges


def radarhd_kept_bins(heatmap: np.ndarray, config: RadarConfig = AWR1843_RADARHD
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Heatmap bins that reach a RadarHD radar image (steps 4–7): azimuth bin k, range bin n and
    their sensor-frame x, y [m], in row-major (k, n) order as the original loops."""
    if heatmap.ndim != 2:
        raise ValueError(f"heatmap must be [azimuth, range], got shape {heatmap.shape}")
    magnitude = np.asarray(heatmap, dtype=np.float64)
    peak = magnitude[:, RADARHD_MIN_RANGE_BIN:].max()
    keep = magnitude >= RADARHD_MAGNITUDE_FRACTION * peak
    keep[:, :RADARHD_MIN_RANGE_BIN] = False
    x, y, _ = heatmap_points(magnitude, config)
    r = np.sqrt(x**2 + y**2)
    azimuth_deg = np.degrees(np.arctan2(y, x))
    keep &= (r > 0) & (r <= MAX_RANGE_M) & (np.abs(azimuth_deg) <= RADARHD_MAX_AZIMUTH_DEG) & (magnitude > 0)
    k, n = np.nonzero(keep)
    return k, n, x[k, n], y[k, n]


def radarhd_radar_image(heatmap: np.ndarray, config: RadarConfig = AWR1843_RADARHD) -> np.ndarray:
    """The RadarHD radar image of a ``[64 azimuth, adc_samples range]`` magnitude heatmap of
    ``config`` (steps 4–9).

    Returns ``[256 range, 64 azimuth]`` uint8. The weakest kept point normalises to 0 and
    vanishes, as in the original.
    """
    k, n, x, y = radarhd_kept_bins(heatmap, config)
    if len(k) == 0:
        return np.zeros((256, RADAR_AZIMUTH_BINS), dtype=np.uint8)
    intensity = 10 * np.log10(np.asarray(heatmap, dtype=np.float64)[k, n])
    span = intensity.max() - intensity.min()
    normalised = (intensity - intensity.min()) / span if span > 0 else np.zeros_like(intensity)
    return points_to_polar_image(x, y, normalised, RADAR_AZIMUTH_BINS)


def frame_to_radarhd_image(frame_cube: np.ndarray, config: RadarConfig = AWR1843_RADARHD) -> np.ndarray:
    """ADC samples of one frame ``[chirp, rx, sample]`` of ``config`` → RadarHD radar image
    ``[256, 64]`` uint8. The one bridge from raw I/Q (synthetic or real) to RadarHD images; every
    axis comes from the profile (range bins, TX order, which TX form the azimuth row)."""
    return radarhd_radar_image(range_azimuth_heatmap(frame_cube, config), config)


def heatmap_cfar_points(heatmap: np.ndarray, threshold_db: float, window: CfarWindow | None = None,
                        min_range_bin: int = RADARHD_MIN_RANGE_BIN, config: RadarConfig = AWR1843_RADARHD
                        ) -> np.ndarray:
    """CFAR detections on a ``[64 azimuth, adc_samples range]`` magnitude heatmap → points ``[n, 2]`` (x, y) [m]
    within RadarHD's field of view. Uses ``radarcore.cfar.ca_cfar`` on power in dB over
    ``[range, azimuth]``."""
    power_db = 20 * np.log10(np.maximum(np.asarray(heatmap, dtype=np.float64), 1e-30)).T  # (range, azimuth)
    valid = np.zeros_like(power_db, dtype=bool)
    valid[min_range_bin:] = True
    detections = ca_cfar(power_db, threshold_db, window or HEATMAP_CFAR_WINDOW, valid=valid).T  # (azimuth, range)
    x, y, _ = heatmap_points(heatmap, config)
    r = np.hypot(x, y)
    keep = detections & (r <= MAX_RANGE_M) & (np.abs(np.degrees(np.arctan2(y, x))) <= RADARHD_MAX_AZIMUTH_DEG)
    return np.stack([x[keep], y[keep]], axis=1)
