"""TI DCA1000EVM raw ``.bin`` captures for xWR16xx/18xx (complex, 2 LVDS lanes).

Layout: little-endian int16 words in groups of four, ``I0 I1 Q0 Q1`` → samples ``I0+jQ0``,
``I1+jQ1``; within a chirp, RX0's samples, then RX1's…; chirps in transmission order (loop 0's TX
sequence, then loop 1's…: chirp ``loop · n_tx + k`` is the loop's k-th TX); frames one after
another. One frame is what OpenRadar's ``DCA1000.organize(raw_frame, loops · n_tx, rx, samples)``
reshapes to ``[chirp, rx, sample]``, and ``words_to_cube`` the same; ``radarsim generate
--write-bin full`` writes every loop of every frame, ``--write-bin first`` the first loop of each.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def cube_to_words(cube: np.ndarray) -> np.ndarray:
    """``[frame, chirp, rx, sample]`` integer-valued complex → int16 words in DCA1000 order."""
    if cube.ndim != 4:
        raise ValueError(f"ADC cube must be [frame, chirp, rx, sample], got shape {cube.shape}")
    flat = np.asarray(cube).reshape(-1)
    if len(flat) % 2:
        raise ValueError("the DCA1000 interleaving needs an even number of samples")
    re, im = np.round(flat.real), np.round(flat.imag)
    if min(re.min(initial=0), im.min(initial=0)) < -32768 or max(re.max(initial=0), im.max(initial=0)) > 32767:
        raise ValueError("ADC codes exceed int16; quantise the cube first")
    words = np.empty((len(flat) // 2, 4), dtype="<i2")
    words[:, 0], words[:, 1] = re[0::2], re[1::2]
    words[:, 2], words[:, 3] = im[0::2], im[1::2]
    return words.reshape(-1)


def words_to_cube(words: np.ndarray, chirps_per_frame: int, rx: int, samples: int,
                  frames: int | None = None) -> np.ndarray:
    """int16 words → ``[frame, chirp, rx, sample]`` complex64; ``frames`` (when the profile says
    how many, frameCfg's numFrames) must then match exactly."""
    words = np.asarray(words, dtype="<i2")
    per_frame = chirps_per_frame * rx * samples * 2
    if len(words) == 0:
        raise ValueError("the capture is empty")
    if len(words) % 4 or len(words) % per_frame:
        raise ValueError(f"{len(words)} int16 words are not whole frames of {chirps_per_frame} chirps × {rx} RX × "
                         f"{samples} samples ({per_frame} words a frame; {len(words) / per_frame:.2f} frames)")
    if frames and len(words) // per_frame != frames:
        raise ValueError(f"{len(words) // per_frame} frames of {chirps_per_frame} chirps, but the profile's frameCfg "
                         f"says {frames} frames of {chirps_per_frame} chirps "
                         f"({len(words) * chirps_per_frame // per_frame / frames:g} chirps a frame would fit)")
    groups = words.reshape(-1, 4).astype(np.float32)
    flat = np.empty(groups.shape[0] * 2, dtype=np.complex64)
    flat[0::2] = groups[:, 0] + 1j * groups[:, 2]
    flat[1::2] = groups[:, 1] + 1j * groups[:, 3]
    return flat.reshape(-1, chirps_per_frame, rx, samples)


def write_bin(path: str | Path, cube: np.ndarray, append: bool = False) -> None:
    """Write (or append) frames ``[frame, chirp, rx, sample]`` as a DCA1000 ``.bin``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("ab" if append else "wb") as f:
        f.write(cube_to_words(cube).tobytes())


def read_bin(path: str | Path, chirps_per_frame: int, rx: int = 4, samples: int = 512,
             frames: int | None = None) -> np.ndarray:
    """Read a DCA1000 ``.bin`` → ``[frame, chirp, rx, sample]`` complex64 ADC codes."""
    path = Path(path)
    try:
        words = np.fromfile(path, dtype="<i2")
    except OSError as exc:
        raise ValueError(f"{path}: cannot read ({exc})") from exc
    try:
        return words_to_cube(words, chirps_per_frame, rx, samples, frames)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}; check the chirps per frame, RX and samples of the capture") from exc


def read_capture(path: str | Path, config) -> np.ndarray:
    """Read a DCA1000 ``.bin`` recorded with the profile ``config`` (a ``RadarConfig``): its
    chirps per frame, RX, samples and, when frameCfg gives one, frame count."""
    return read_bin(path, config.chirps_per_frame, config.rx_channels, config.adc_samples,
                    config.frames_per_capture or None)


def sidecar_cfg(capture: str | Path) -> Path:
    """The profile written beside a capture: ``<name>.bin`` → ``<name>.cfg``."""
    return Path(capture).with_suffix(".cfg")
