"""Two-dimensional cell-averaging CFAR (conventions doc, section 5), NumPy only.

The same functions run on RadarHD radar images (real ``dataset_5`` or simulated) and on
range–azimuth power heatmaps computed from raw I/Q by ``radarsim.radar.dsp``: the detector takes
power in dB over ``[range, azimuth]``, whatever produced it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: dB span of a RadarHD radar image: 10·log10 of magnitudes >= 5 % of the peak, i.e. at most
#: 20·log10(20) dB of power, min–max normalised to 0…255.
RADAR_IMAGE_SPAN_DB = 20 * np.log10(20.0)
DEFAULT_THRESHOLDS_DB = tuple(float(t) for t in range(1, 9))


@dataclass(frozen=True)
class CfarWindow:
    """Guard and training cells on each side of the cell under test."""

    guard_range: int = 2
    guard_azimuth: int = 1
    train_range: int = 4
    train_azimuth: int = 2

    def __post_init__(self) -> None:
        for name in ("guard_range", "guard_azimuth", "train_range", "train_azimuth"):
            if getattr(self, name) < 0:
                raise ValueError(f"CFAR {name} must be >= 0, got {getattr(self, name)}")
        if self.train_range == 0 and self.train_azimuth == 0:
            raise ValueError("CFAR needs at least one training cell (train_range or train_azimuth > 0)")


def radar_image_to_power_db(radar_image: np.ndarray) -> np.ndarray:
    """Relative power [dB] of a RadarHD radar image, ``[range, azimuth]``: v → 26.02·v/255,
    empty pixels at the 0 dB floor."""
    return RADAR_IMAGE_SPAN_DB * np.asarray(radar_image, dtype=np.float64) / 255.0


def _box_sum(padded: np.ndarray, half_r: int, half_a: int, shape: tuple[int, int]) -> np.ndarray:
    """Sum over the (2·half_r+1) × (2·half_a+1) box centred on every cell of ``shape``, from an
    array padded by ``(pad_r, pad_a)`` on each side, via a summed-area table."""
    pad_r = (padded.shape[-2] - shape[0]) // 2
    pad_a = (padded.shape[-1] - shape[1]) // 2
    sat = np.zeros(padded.shape[:-2] + (padded.shape[-2] + 1, padded.shape[-1] + 1))
    sat[..., 1:, 1:] = padded.cumsum(-2).cumsum(-1)
    r0 = pad_r - half_r
    a0 = pad_a - half_a
    r1 = r0 + 2 * half_r + 1
    a1 = a0 + 2 * half_a + 1
    n_r, n_a = shape
    return (sat[..., r1:r1 + n_r, a1:a1 + n_a] - sat[..., r0:r0 + n_r, a1:a1 + n_a]
            - sat[..., r1:r1 + n_r, a0:a0 + n_a] + sat[..., r0:r0 + n_r, a0:a0 + n_a])


def training_mean_power(power_linear: np.ndarray, window: CfarWindow) -> np.ndarray:
    """Mean linear power of each cell's training cells, edges replicated.

    Args:
        power_linear: ``[..., range, azimuth]`` linear power.
    Returns:
        same shape: mean over the training ring (outer box minus guard box, the cell included
        in the guard box).
    """
    outer_r = window.guard_range + window.train_range
    outer_a = window.guard_azimuth + window.train_azimuth
    shape = power_linear.shape[-2:]
    pad = [(0, 0)] * (power_linear.ndim - 2) + [(outer_r, outer_r), (outer_a, outer_a)]
    padded = np.pad(power_linear, pad, mode="edge")
    outer = _box_sum(padded, outer_r, outer_a, shape)
    guard = _box_sum(padded, window.guard_range, window.guard_azimuth, shape)
    n_train = (2 * outer_r + 1) * (2 * outer_a + 1) - (
        (2 * window.guard_range + 1) * (2 * window.guard_azimuth + 1))
    return (outer - guard) / n_train


def ca_cfar(power_db: np.ndarray, threshold_db: float | np.ndarray,
            window: CfarWindow = CfarWindow(), valid: np.ndarray | None = None) -> np.ndarray:
    """Cell-averaging CFAR detections.

    Args:
        power_db: ``[..., range, azimuth]`` power [dB].
        threshold_db: scalar, or ``[t]`` to sweep several thresholds at once.
        window: guard / training cells per side.
        valid: ``[..., range, azimuth]`` bool, cells allowed to detect (for RadarHD images: the
            non-zero pixels); all cells when None.
    Returns:
        bool detections, ``[..., range, azimuth]``, or ``[t, ..., range, azimuth]`` for a sweep.
    """
    power_linear = 10.0 ** (np.asarray(power_db, dtype=np.float64) / 10.0)
    noise = training_mean_power(power_linear, window)
    thresholds = np.asarray(threshold_db, dtype=np.float64)
    factor = 10.0 ** (thresholds / 10.0)
    factor = factor.reshape(factor.shape + (1,) * power_linear.ndim)
    detections = power_linear > noise * factor
    if valid is not None:
        detections &= valid
    return detections


def cfar_radar_image(radar_image: np.ndarray, threshold_db: float | np.ndarray,
                     window: CfarWindow = CfarWindow()) -> np.ndarray:
    """CFAR on a RadarHD radar image ``[256, 64]`` uint8 → bool detections (see ``ca_cfar``)."""
    return ca_cfar(radar_image_to_power_db(radar_image), threshold_db, window,
                   valid=np.asarray(radar_image) > 0)


def detections_to_lidar_image(detections: np.ndarray, azimuth_bins: int = 512) -> np.ndarray:
    """Repeat each azimuth column of ``[..., 256, a]`` detections up to ``azimuth_bins`` columns,
    value 255, so CFAR output goes through the published metric like a prediction."""
    repeat = azimuth_bins // detections.shape[-1]
    if repeat * detections.shape[-1] != azimuth_bins:
        raise ValueError(f"{detections.shape[-1]} columns do not divide {azimuth_bins}")
    return np.repeat(detections, repeat, axis=-1).astype(np.uint8) * 255
