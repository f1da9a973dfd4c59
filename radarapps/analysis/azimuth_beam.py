"""Which virtual array a capture's radar images behave as (``radarsim azimuth-beam``): the mean
azimuth profile of each frame's brightest row (values relative to the brightest pixel, ±12 columns
around it) per trajectory, and the receiver settings whose images give the nearest profile.

The reference profiles come from the RadarHD image chain itself (``azimuth_fft`` →
``radarhd_radar_image``) on frames of random point targets (one at the frame's peak, 15 weaker ones
0–30 dB down at random ranges and azimuths within ±60°, a faint noise floor) seen by the eight
virtual channels with TX2's gain ``g`` [dB] and a per-channel mismatch of ``p``° / ``a`` dB rms drawn
per frame. The fit is a grid search (root-mean-square difference of the profiles).

On the shipped data (measured 2026-12-16): every training walk and test walks 117–139 match TX2
≥ 20 dB down (a four-element row); test walks 227–250 an eight-element row.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from radarapps.analysis.run_record import environment
from radarapps.analysis.statistics import strongest_return
from radarcore.data import RadarHDDataset
from radarsim.radar.dsp import azimuth_fft, radarhd_radar_image, range_fft

HALF = 12  #: columns each side of the peak
TX2_GAINS_DB = (0.0, -6.0, -14.0, -20.0, -40.0)
PHASES_DEG = (0.0, 10.0, 20.0, 47.0)
GAINS_DB = (0.0, 1.0, 2.0)


def peak_row_profile(radar: np.ndarray) -> np.ndarray | None:
    """The brightest pixel's row, ``HALF`` columns each side, divided by its value (None near an edge)."""
    row, column = np.unravel_index(int(np.argmax(radar)), radar.shape)
    if radar[row, column] == 0 or not HALF <= column < radar.shape[1] - HALF:
        return None
    return radar[row, column - HALF: column + HALF + 1].astype(float) / float(radar[row, column])


def dataset_profiles(path: Path | str, frames_per_trajectory: int) -> dict[str, dict]:
    """Per trajectory: the mean ``peak_row_profile`` of about ``frames_per_trajectory`` evenly
    spaced frames, the median lobe width of their brightest pixel [columns] and the frames used."""
    ds = RadarHDDataset.open(path)
    out, no_lidar = {}, np.zeros((256, 512), np.uint8)  # the lobe needs no lidar
    for traj, frames in ds.frames.items():
        picks = frames[:: max(1, len(frames) // frames_per_trajectory)]
        radars = [ds.radar(traj, f) for f in picks]
        profiles = [p for p in map(peak_row_profile, radars) if p is not None]
        lobes = [strongest_return(r, no_lidar)["peak_lobe_columns"] for r in radars]
        out[traj] = {"profile": np.mean(profiles, axis=0), "lobe_columns_median": float(np.nanmedian(lobes)),
                     "frames": len(profiles)}
    return out


def model_profile(tx2_gain_db: float, phase_deg: float, gain_db: float, frames: int, seed: int) -> np.ndarray:
    """The mean ``peak_row_profile`` of ``frames`` random point-target frames (module doc) with
    TX2's gain [dB] and the channels' phase [deg] and gain [dB] mismatch rms."""
    rng = np.random.default_rng(seed)
    samples, element = np.arange(512), np.arange(8)
    profiles = []
    while len(profiles) < frames:
        weights = np.r_[np.ones(4), np.full(4, 10 ** (tx2_gain_db / 20))]
        weights = (weights * 10 ** (rng.normal(0, gain_db, 8) / 20)
                   * np.exp(1j * np.radians(rng.normal(0, phase_deg, 8))))
        channels = 1e-3 * (rng.normal(size=(8, 512)) + 1j * rng.normal(size=(8, 512)))
        for amplitude in np.r_[1.0, 10 ** (-rng.uniform(0, 30, 15) / 20)]:
            u, bin_ = np.sin(np.radians(rng.uniform(-60, 60))), rng.uniform(30, 250)
            channels += (amplitude * weights[:, None] * np.exp(1j * np.pi * element[:, None] * u)
                         * np.exp(2j * np.pi * (bin_ * samples / 512 + rng.random())))
        profile = peak_row_profile(radarhd_radar_image(np.abs(azimuth_fft(range_fft(channels)))))
        if profile is not None:
            profiles.append(profile)
    return np.mean(profiles, axis=0)


def azimuth_beam(datasets: Sequence[Path | str], frames: int = 60, model_frames: int = 200,
                 progress: Callable[[str], None] | None = None) -> dict:
    """The report: the model grid (``TX2_GAINS_DB`` × ``PHASES_DEG`` × ``GAINS_DB``, each profile
    from ``model_frames`` frames) and per trajectory of ``datasets`` (``frames`` frames each) its
    profile, lobe width, nearest grid point and nearest with TX2 on (0 dB)."""
    grid = {key: model_profile(*key, model_frames, seed=1)
            for key in itertools.product(TX2_GAINS_DB, PHASES_DEG, GAINS_DB)}
    report = {"grid": {"tx2_gain_db": TX2_GAINS_DB, "phase_rms_deg": PHASES_DEG, "gain_rms_db": GAINS_DB},
              "trajectories": {}}
    for path in datasets:
        for traj, entry in dataset_profiles(path, frames).items():
            errors = {key: float(np.sqrt(np.mean((entry["profile"] - p) ** 2))) for key, p in grid.items()}
            best = min(errors, key=errors.get)
            eight = min((k for k in errors if k[0] == 0.0), key=errors.get)
            report["trajectories"][traj] = {
                "dataset": str(path), "frames": entry["frames"], "lobe_columns_median": entry["lobe_columns_median"],
                "profile": entry["profile"].round(3).tolist(),
                "best": {"tx2_gain_db": best[0], "phase_rms_deg": best[1], "gain_rms_db": best[2],
                         "rms": errors[best]},
                "best_with_tx2_on": {"phase_rms_deg": eight[1], "gain_rms_db": eight[2], "rms": errors[eight]}}
            if progress:
                progress(f"{traj}: lobe {entry['lobe_columns_median']:.0f} columns; nearest TX2 {best[0]:g} dB, "
                         f"{best[1]:g}° / {best[2]:g} dB rms (profile rms {errors[best]:.3f}); with TX2 on at best "
                         f"{eight[1]:g}° / {eight[2]:g} dB (rms {errors[eight]:.3f})")
    return {"benchmark": "azimuth_beam", "environment": environment(), **report}
